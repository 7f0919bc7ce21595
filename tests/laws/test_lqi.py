"""LQI gains (eq. 33-39) from python-control: shapes, Riccati, stability, discrete vs continuous."""
import numpy as np
import pytest

from quadgen.codegen.laws import lqi
from quadgen.errors import ConfigError

CHANNELS = ("z", "xy", "phi", "theta", "psi")


@pytest.mark.parametrize("channel", CHANNELS)
def test_continuous_gain_solves_the_riccati_equation(config, channel):
    import control
    w = config.law_gains("fl-lqi")[channel]
    Q, R = np.diag(w["Q"]), np.array([[w["R"]]])
    K, S, _ = control.lqr(lqi.A_CONT, lqi.B_CONT, Q, R)
    A, B = lqi.A_CONT, lqi.B_CONT
    residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T) @ S + Q  # eq. 36 with dP/dt = 0
    assert np.max(np.abs(residual)) < 1e-8 * max(1.0, np.max(np.abs(Q)))
    design = lqi.design_channel(channel, w, 1e-3)
    assert design.K_continuous.shape == (3,) and design.K_discrete.shape == (3,)
    assert np.allclose(design.K_continuous, np.ravel(np.linalg.solve(R, B.T @ S)))
    assert np.all(np.linalg.eigvals(A - B @ design.K_continuous[None, :]).real < 0)


@pytest.mark.parametrize("channel", CHANNELS)
def test_discrete_gains_match_continuous_at_1khz_and_are_stable(config, channel):
    d = lqi.design_channel(channel, config.law_gains("fl-lqi")[channel], 1e-3)
    assert np.all(np.abs(d.poles_discrete) < 1.0)
    A, B = lqi.discrete_augmented(1e-3)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(A - B @ d.K_discrete[None, :])),
                       np.sort_complex(d.poles_discrete))
    assert np.allclose(d.K_discrete, d.K_continuous, rtol=0.02)


def test_tiny_integral_weight_gives_the_analytic_double_integrator_lqr():
    # With the integral weight tiny, [k_e, k_de] tends to the analytic double-integrator LQR:
    # k_e = sqrt(q1/r), k_de = sqrt(q2/r + 2 sqrt(q1/r)).
    q1, q2 = 16.0, 4.0
    d = lqi.design_channel("z", {"Q": (q1, q2, 1e-10), "R": 1.0}, 1e-4)
    assert d.K_continuous[0] == pytest.approx(np.sqrt(q1), rel=1e-3)
    assert d.K_continuous[1] == pytest.approx(np.sqrt(q2 + 2 * np.sqrt(q1)), rel=1e-3)


def test_undetectable_weights_are_refused_with_the_channel_named():
    with pytest.raises(ConfigError, match=r"\[gains.fl_lqi\] z: .*q_e and q_int"):
        lqi.design_channel("z", {"Q": (100.0, 10.0, 0.0), "R": 1.0}, 1e-3)


@pytest.mark.parametrize("q", [(100.0, 5.0, 1.0), (100.0, 5.0, 0.0), (0.0, 5.0, 1.0), (0.0, 0.0, 1e-10), (1.0, 0.0, 0.0)])
@pytest.mark.parametrize("ts", [1e-4, 1e-3, 1 / 160])
def test_detectability_is_the_integral_weight(q, ts):
    # PBH at the triple eigenvalue 1 of the augmented channel: the columns of [A - I; Q^1/2] for e
    # and de are independent for any ts > 0; z's is [0, 0, 0; 0, 0, sqrt(q_int)]: detectable iff q_int > 0
    # (independent of the solver's rounding, which decides whether dlqr raises or returns)
    assert lqi.detectable(lqi.discrete_augmented(ts)[0], np.diag(q)) == (q[2] > 0)
