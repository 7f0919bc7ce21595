"""The PIL plant's ground (quadgen.pil.driver.GroundContact) on its own: a vehicle standing on a
slope is held there (no motion, no rotation, attitude the slope's) until the thrust along the
ground's normal beats the weight's share m g cos(slope); a step that ends below the plane is put
back on it (no tunnelling) and stands again."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadgen.codegen import model
from quadgen.codegen.model.params import load_config
from quadgen.pil.driver import GroundContact, PilError

SLOPE = 4.0


@pytest.fixture(scope="module")
def quad():
    return load_config().quad


def _rotors_for_thrust(quad, thrust):
    """Four equal rotor speeds giving `thrust` N (U1 = 4 b w^2)."""
    return np.full(4, math.sqrt(thrust / (4 * quad["b"])))


def _state(quad, thrust, **kw):
    xp = np.zeros(model.NX + 4)
    xp[12:16] = _rotors_for_thrust(quad, thrust)
    for i, v in kw.items():
        xp[int(i[1:])] = v
    return xp


def test_the_vehicle_stands_on_the_slope_nose_up(quad):
    g = GroundContact(quad, SLOPE)
    phi, theta, _ = g.attitude(0.3)
    # the body z axis (third column of eq. 9's rotation) is the ground's normal, which leans
    # toward -x for a ground rising toward +x (nose up)
    R = np.array(model.rotation_body_to_inertial(phi, theta, 0.0), dtype=float)
    assert R[:, 2] == pytest.approx([-math.sin(math.radians(SLOPE)), 0.0, math.cos(math.radians(SLOPE))])
    assert R[2, 0] > 0                                        # the nose (body x) points up


def test_below_the_weight_share_nothing_moves(quad):
    g, alloc = GroundContact(quad, SLOPE), np.array(model.allocation_matrix(quad, load_config().frame), dtype=float)
    weight_n = quad["m"] * quad["g"] * math.cos(math.radians(SLOPE))
    before = _state(quad, 0.0, x6=0.0, x7=-math.radians(SLOPE), x8=0.2)
    after = _state(quad, 0.999 * weight_n, x0=0.01, x2=-0.002, x5=-0.3, x7=0.1, x10=2.0, x11=-1.0)
    assert g.apply(before, after, alloc, np.zeros(6), grounded=True)
    assert np.all(after[0:6] == before[0:6]) and np.all(after[9:12] == 0.0)
    assert tuple(after[6:9]) == (0.0, -math.radians(SLOPE), 0.2)          # the slope's attitude, yaw kept


def test_thrust_above_the_weight_share_lifts_off_and_the_step_flies(quad):
    g, alloc = GroundContact(quad, SLOPE), np.array(model.allocation_matrix(quad, load_config().frame), dtype=float)
    weight_n = quad["m"] * quad["g"] * math.cos(math.radians(SLOPE))
    before = _state(quad, 0.0, x7=-math.radians(SLOPE))
    after = _state(quad, 1.001 * weight_n, x2=1e-6, x5=1e-3, x7=-0.07)
    flown = after.copy()
    assert not g.apply(before, after, alloc, np.zeros(6), grounded=True)
    assert np.all(after == flown)
    # an external force pressing the vehicle down along the normal keeps it on the ground
    down = np.array([0.0, 0.0, -0.01 * weight_n, 0.0, 0.0, 0.0]) / math.cos(math.radians(SLOPE))
    assert g.apply(before, flown.copy(), alloc, down, grounded=True)


def test_a_step_ending_below_the_ground_is_a_touchdown(quad):
    g, alloc = GroundContact(quad, SLOPE), np.array(model.allocation_matrix(quad, load_config().frame), dtype=float)
    before = _state(quad, 1.0, x0=0.5, x2=0.05, x5=-1.0)
    after = _state(quad, 1.0, x0=0.5, x2=0.0, x5=-1.0, x6=0.1, x9=1.0)      # under the plane z = x tan(slope)
    assert g.apply(before, after, alloc, np.zeros(6), grounded=False)
    assert after[0:3] @ g.normal == pytest.approx(0.0, abs=1e-12)           # on the plane, not in it
    assert np.all(after[3:6] == 0.0) and np.all(after[9:12] == 0.0)
    above = _state(quad, 1.0, x0=0.5, x2=0.05)
    assert not g.apply(before, above.copy(), alloc, np.zeros(6), grounded=False)


@pytest.mark.parametrize("slope", [31.0, -31.0, float("nan")])
def test_a_slope_beyond_what_a_vehicle_stands_on_is_refused(quad, slope):
    with pytest.raises(PilError, match=r"ground slope .* is outside \+-30 deg"):
        GroundContact(quad, slope)
