"""The model of eq. 9-12: hover equilibrium, hand-worked accelerations, mixer and saturation."""
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadgen.codegen import model


def accel(config, X, w, force=None, torque=None, frame="plus"):
    p = config.quad
    U = model.inputs_from_rotor_speeds(ca.DM(w), p, frame)
    return np.asarray(ca.evalf(model.dynamics(ca.DM(X), U, model.gyro_speed(ca.DM(w), frame), p, force, torque))).ravel()


def test_hover_equilibrium(config):
    w = [model.hover_rotor_speed(config.quad)] * 4
    dX = accel(config, np.zeros(12), w)
    assert np.max(np.abs(dX)) < 1e-12


def test_pitched_thrust_accelerates_forward(config):
    # theta = 10 deg, phi = psi = 0: x'' = sin(theta) U1 / m, z'' = cos(theta) U1 / m - g
    p = config.quad
    theta = math.radians(10.0)
    w = [250.0] * 4
    U1 = 4 * p["b"] * 250.0**2
    X = np.zeros(12)
    X[7] = theta
    dX = accel(config, X, w)
    assert dX[3] == pytest.approx(math.sin(theta) * U1 / p["m"], rel=1e-12)
    assert dX[4] == pytest.approx(0.0, abs=1e-12)
    assert dX[5] == pytest.approx(math.cos(theta) * U1 / p["m"] - p["g"], rel=1e-12)


def test_roll_torque_and_gyroscopic_term(config):
    # w4 > w2 rolls positive: phi'' = l b (w4^2 - w2^2) / Ixx + Jr Omega_r theta' / Ixx + (Iyy-Izz)/Ixx theta' psi'
    p = config.quad
    w = [200.0, 190.0, 200.0, 210.0]
    X = np.zeros(12)
    X[10], X[11] = 0.5, 0.2  # theta', psi'
    omega_r = 200.0 - 190.0 + 200.0 - 210.0
    expected = (p["l"] * p["b"] * (210.0**2 - 190.0**2) + p["Jr"] * omega_r * 0.5
                + (p["Iyy"] - p["Izz"]) * 0.5 * 0.2) / p["Ixx"]
    assert accel(config, X, w)[9] == pytest.approx(expected, rel=1e-12)


def test_yaw_from_drag_difference(config):
    p = config.quad
    w = [205.0, 195.0, 205.0, 195.0]
    expected = p["d"] * (2 * 205.0**2 - 2 * 195.0**2) / p["Izz"]
    assert accel(config, np.zeros(12), w)[11] == pytest.approx(expected, rel=1e-12)


def test_external_force_and_torque(config):
    p = config.quad
    w = [model.hover_rotor_speed(p)] * 4
    dX = accel(config, np.zeros(12), w, ca.DM([0.52, 0, 0]), ca.DM([0, 0, 0.01]))
    assert dX[3] == pytest.approx(0.52 / p["m"])
    assert dX[11] == pytest.approx(0.01 / p["Izz"])


finite_U = st.tuples(st.floats(2.0, 12.0), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.02, 0.02))


@settings(max_examples=200, deadline=None)
@given(finite_U)
def test_mixer_inverts_eq12(config, U):
    p = config.quad
    for frame in model.FRAME_NAMES:
        w2 = model.mixer_unsaturated(ca.DM(U), p, frame)
        back = np.asarray(ca.evalf(ca.mtimes(model.allocation_matrix(p, frame), w2))).ravel()
        assert np.allclose(back, U, rtol=1e-12, atol=1e-12), frame


@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-50, 50), st.floats(-5, 5), st.floats(-5, 5), st.floats(-1, 1)))
def test_mixer_saturates_to_rotor_range(config, U):
    p = config.quad
    w2 = np.asarray(ca.evalf(model.mixer(ca.DM(U), p, "x"))).ravel()
    assert np.all(w2 >= p["omega_min"] ** 2 - 1e-9) and np.all(w2 <= p["omega_max"] ** 2 + 1e-9)
    raw = np.asarray(ca.evalf(model.mixer_unsaturated(ca.DM(U), p, "x"))).ravel()
    inside = (raw > p["omega_min"] ** 2) & (raw < p["omega_max"] ** 2)
    assert np.allclose(w2[inside], raw[inside])


# Each frame as a builder would describe it (x forward, y left, z up; l from the centre to each
# rotor axis; spins seen from above), written here from the words, not read from model.FRAMES.
S = math.sqrt(0.5)
DESCRIBED = {
    "plus": {1: ((1, 0), "cw"), 2: ((0, -1), "ccw"), 3: ((-1, 0), "cw"), 4: ((0, 1), "ccw")},
    "x": {1: ((S, -S), "cw"), 2: ((-S, -S), "ccw"), 3: ((-S, S), "cw"), 4: ((S, S), "ccw")},
}


@pytest.mark.parametrize("frame", sorted(DESCRIBED))
def test_allocation_is_the_torque_of_each_rotor(config, frame):
    """U = sum over rotors of (F, r x F, drag reaction): thrust b w^2 along +z at r = l (x, y, 0);
    a rotor turning clockwise seen from above (angular velocity along -z) is dragged back by the
    air, and its motor pushes the body the other way: +d w^2 about +z."""
    p = config.quad
    A = np.asarray(ca.DM(model.allocation_matrix(p, frame)))
    for number, ((x, y), spin) in DESCRIBED[frame].items():
        r = p["l"] * np.array([x, y, 0.0])
        F = np.array([0.0, 0.0, p["b"]])                  # per unit w^2
        tau = np.cross(r, F)
        yaw = p["d"] * (1 if spin == "cw" else -1)
        np.testing.assert_allclose(A[:, number - 1], [p["b"], tau[0], tau[1], yaw], rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("frame", sorted(DESCRIBED))
def test_gyroscopic_sum_follows_the_spins(frame):
    """Omega_r: the clockwise rotors counted positive (the chapter's w1 - w2 + w3 - w4 on the plus frame)."""
    w = [100.0, 200.0, 400.0, 800.0]
    signs = [1 if DESCRIBED[frame][n][1] == "cw" else -1 for n in (1, 2, 3, 4)]
    assert float(model.gyro_speed(ca.DM(w), frame)) == pytest.approx(sum(s * v for s, v in zip(signs, w)))


def test_x_frame_rolls_right_side_down_on_the_right_pair(config):
    """More thrust on the two left rotors rolls right side down (positive roll about x forward, y left)."""
    h = model.hover_rotor_speed(config.quad)
    left = [h, h, h * 1.05, h * 1.05]            # x: 3 back-left, 4 front-left
    dX = accel(config, np.zeros(12), left, frame="x")
    assert dX[9] > 0 and abs(dX[10]) < 1e-9 * abs(dX[9]) + 1e-12


def test_frame_pins_are_the_firmware_outputs():
    """Every frame's pins are the MEGA's four ESC outputs (qg_esc.h: D5, D2, D3, D6), once each."""
    for frame in model.FRAMES.values():
        assert sorted(r.pin for r in frame.rotors) == [2, 3, 5, 6]
        assert [r.number for r in frame.rotors] == [1, 2, 3, 4]
