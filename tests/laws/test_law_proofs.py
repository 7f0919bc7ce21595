"""Proof by substitution: each law put into the model gives exactly its designed error dynamics.

For every law and channel, the law's CasADi step (symbolic) is substituted into the model's
symbolic accelerations; the residual against the designed closed loop is a CasADi expression that
must vanish identically. It is evaluated at random points of the envelope where no guard (tilt
clamp, thrust floor, integrator clamp) is active: a residual that is not identically zero shows up
far above the 1e-9 tolerance at almost every such point.
    - backstepping: V = c1/2 chi^2 + e1^2/2 + e2^2/2 has dV/dt = -k1 e1^2 - k2 e2^2
    - sliding mode: V = s^2/2 has dV/dt = -K s^2 - Q s sat(s/boundary), s = c e + de + lambda chi
    - FL + LQI: the channel is the double integrator xi'' = v with v = -K [xi - xi_d, dxi - dxi_d, z]
Attitude references are held constant between ticks (their derivatives are zero in the law);
the position channels assume the attitude loop has reached its references (phi = phi_d, theta = theta_d).
"""
import math

import casadi as ca
import numpy as np
import pytest

from quadgen.codegen import model

from quadgen.codegen.laws import registry
from quadgen.codegen.laws import MEMORY_NAMES
from quadgen.codegen.laws.cascade import ROTOR_MEMORY

ATTITUDE = {"phi": (6, 3), "theta": (7, 4), "psi": (8, 5)}  # state index, memory index
POSITION = {"x": (0, 0, "xy"), "y": (1, 1, "xy"), "z": (2, 2, "z")}  # state, memory, gain key
N_POINTS = 300


def designed_residual(law, ch_key, e, de, ddref, chi, acc):
    """Residual of the designed closed loop for one channel (zero when the proof holds)."""
    if law.name == "backstepping":
        k1, k2, c1 = law.channel_gains[ch_key]
        e2 = de + k1 * e + c1 * chi
        de2 = ddref + k1 * de + c1 * e - acc
        vdot = c1 * chi * e + e * de + e2 * de2
        return vdot - (-k1 * e**2 - k2 * e2**2)
    if law.name == "smc":
        c, K, Q, lam = law.channel_gains[ch_key]
        b = law.config.law_gains("smc")["boundary"]
        s = c * e + de + lam * chi
        sdot = c * de + ddref - acc + lam * e
        return s * sdot - (-K * s**2 - Q * s * ca.fmin(ca.fmax(s / b, -1), 1))
    K = law.extra["lqi"][ch_key].K_discrete
    v = ddref - (K[0] * (-e) + K[1] * (-de) + K[2] * chi)
    return acc - v


def random_points(law, rng, n):
    X = np.zeros((n, 12))
    X[:, 0:3] = rng.uniform(-0.5, 0.5, (n, 3))
    X[:, 3:6] = rng.uniform(-0.5, 0.5, (n, 3))
    X[:, 6:9] = rng.uniform(-0.3, 0.3, (n, 3))
    X[:, 9:12] = rng.uniform(-1.0, 1.0, (n, 3))
    ref = rng.uniform(-0.5, 0.5, (n, 12))
    q = law.config.quad
    mem = np.column_stack([rng.uniform(-0.2, 0.2, (n, 6)), rng.uniform(q["omega_min"] ** 2, q["omega_max"] ** 2, (n, 4))])
    return X, ref, mem


def symbols():
    return ca.SX.sym("X", 12), ca.SX.sym("r", 12), ca.SX.sym("m", len(MEMORY_NAMES))


def rotor_sum(mem, frame):
    """Omega_r of the rotor speeds last commanded (the memory's w2_1..w2_4)."""
    return model.gyro_speed(ca.sqrt(mem[ROTOR_MEMORY]), frame)


def assert_residual_vanishes(law, X, ref, mem, res, cmd, acc, seed):
    """Evaluate the residual at random points; keep those where no guard is active (tilt clamp
    on phi_d/theta_d, thrust floor on z''), require most points kept and the residual ~ 0."""
    fn = ca.Function("res", [X, ref, mem], [res, cmd[4], cmd[5], acc[5]])
    outs = fn.map(N_POINTS)(*(v.T for v in random_points(law, np.random.default_rng(seed), N_POINTS)))
    vals = np.column_stack([np.asarray(o).ravel() for o in outs])
    tilt = math.radians(law.config.controller["max_tilt_deg"])
    q, ctl = law.config.quad, law.config.controller
    thrust_floor = -q["g"] * (1 - ctl["min_thrust_ratio"])  # z'' when the 1/U1 guard is active
    free = ((np.abs(vals[:, 1]) < tilt * 0.99) & (np.abs(vals[:, 2]) < tilt * 0.99)
            & (vals[:, 3] > thrust_floor + 1e-6))
    assert free.sum() > N_POINTS // 2
    assert np.max(np.abs(vals[free, 0])) < 1e-9


@pytest.mark.parametrize("law_name", ["backstepping", "smc", "fl-lqi"])
@pytest.mark.parametrize("channel", list(ATTITUDE))
def test_attitude_channel_closed_loop(laws, law_name, channel):
    attitude_closed_loop(laws[law_name], channel, designed_residual)


@pytest.mark.parametrize("law_name", ["backstepping", "smc", "fl-lqi"])
@pytest.mark.parametrize("axis", list(POSITION))
def test_position_channel_closed_loop(laws, law_name, axis):
    position_closed_loop(laws[law_name], axis, designed_residual)


def attitude_closed_loop(law, channel, residual):
    X, ref, mem = symbols()
    cmd, _ = law.step(X, ref, mem)
    acc = model.dynamics(X, cmd[:4], rotor_sum(mem, law.config.frame), law.config.quad)
    i_state, i_mem = ATTITUDE[channel]
    angle_ref = {"phi": cmd[4], "theta": cmd[5], "psi": ref[3]}[channel]
    e, de = angle_ref - X[i_state], -X[i_state + 3]
    res = residual(law, channel, e, de, 0.0, mem[i_mem], acc[i_state + 3])
    assert_residual_vanishes(law, X, ref, mem, res, cmd, acc, seed=1)


def position_closed_loop(law, axis, residual):
    X, ref, mem = symbols()
    cmd, _ = law.step(X, ref, mem)
    # The attitude loop has converged: fly the model at the commanded attitude.
    X_at = ca.vertcat(X[:6], cmd[4], cmd[5], X[8:])
    cmd_at, _ = law.step(X_at, ref, mem)
    acc = model.dynamics(X_at, cmd_at[:4], rotor_sum(mem, law.config.frame), law.config.quad)
    i_state, i_mem, key = POSITION[axis]
    e = ref[i_state] - X[i_state]
    de = ref[4 + i_state] - X[3 + i_state]
    res = residual(law, key, e, de, ref[8 + i_state], mem[i_mem], acc[3 + i_state])
    assert_residual_vanishes(law, X, ref, mem, res, cmd, acc, seed=2)


def nu_residual(law, ch_key, e, de, ddref, chi, acc):
    """The channel's acceleration in the closed loop against the nu its design asks for."""
    rec = registry.record(law.name)
    built = rec.channels(law.config.law_gains(law.name), law.dt)
    design = built[0] if isinstance(built, tuple) else built
    return acc - design.virtual_accel(ch_key, e, de, ddref, chi)


CHANNEL_DESIGNS = [r.name for r in registry.records() if r.channels is not None]


@pytest.mark.parametrize("law_name", [*CHANNEL_DESIGNS, "example (a user's file)"])
@pytest.mark.parametrize("channel", [*ATTITUDE, *POSITION])
def test_every_channel_design_gives_each_channel_its_nu(laws, config, example_law, law_name, channel):
    """For any channel design in the registry (and one from a user's file): the model's closed loop
    with the cascade built around it has exactly the design's nu on every channel."""
    from quadgen.codegen.laws import build_law
    law = laws[law_name] if law_name in laws else build_law(str(example_law), config)
    check = attitude_closed_loop if channel in ATTITUDE else position_closed_loop
    check(law, channel, nu_residual)


@pytest.fixture(scope="module")
def integral_smc(config):
    """SMC with an integral sliding surface on every channel (lambda > 0)."""
    import copy

    from quadgen.codegen.laws import build_law
    cfg = copy.deepcopy(config)
    for ch, lam in (("z", 1.0), ("xy", 0.3), ("phi", 2.0), ("theta", 2.0), ("psi", 0.5)):
        cfg.gains["smc"][ch] = tuple(cfg.gains["smc"][ch][:3]) + (lam,)
    return build_law("smc", cfg)


@pytest.mark.parametrize("channel", [*ATTITUDE, *POSITION])
def test_integral_sliding_surface_closed_loop(integral_smc, channel):
    """With s = c e + de + lambda chi the reaching law still holds exactly (chi' = e)."""
    test = attitude_closed_loop if channel in ATTITUDE else position_closed_loop
    test(integral_smc, channel, designed_residual)
