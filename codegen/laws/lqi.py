"""LQI gains for the feedback-linearised channels (chapter eq. 33-39), with python-control.

Each channel, once linearised, is a double integrator xi'' = nu. In error coordinates
x = [xi - xi_d, dxi - dxi_d, z] with z' = r - y = -(xi - xi_d) (eq. 37), the augmented system
(eq. 38) is A = [[0,1,0],[0,0,0],[-1,0,0]], B = [0,1,0]^T and u = -K x (eq. 39).
The controller runs at a fixed rate with a forward-Euler integrator, so the gains flown are those
of the matching discrete system (dlqr with Q*Ts, R*Ts); the continuous gains are kept to compare.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from quadgen.errors import ConfigError

A_CONT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
B_CONT = np.array([[0.0], [1.0], [0.0]])


def discrete_augmented(ts: float) -> tuple[np.ndarray, np.ndarray]:
    """The augmented channel as the controller sees it: exact ZOH of the double integrator,
    forward-Euler integral of the error (what the generated code does)."""
    A = np.array([[1.0, ts, 0.0], [0.0, 1.0, 0.0], [-ts, 0.0, 1.0]])
    B = np.array([[ts * ts / 2.0], [ts], [0.0]])
    return A, B


@dataclass(frozen=True)
class LqiDesign:
    channel: str
    K_continuous: np.ndarray  # [k_e, k_de, k_z] of u = -K x, continuous
    K_discrete: np.ndarray    # the same for the controller rate
    poles_discrete: np.ndarray

    @property
    def nu_gains(self) -> tuple[float, float, float]:
        """Gains of nu = ddref + g_e e + g_de de + g_int chi with e = ref - actual, chi = z."""
        k_e, k_de, k_z = self.K_discrete
        return float(k_e), float(k_de), float(-k_z)


def detectable(A: np.ndarray, Q: np.ndarray) -> bool:
    """(A, Q^1/2) detectable (PBH) for a diagonal Q: every mode of A on or outside the unit circle is seen by Q.
    Without it dlqr's closed loop keeps that mode on the circle; whether the solver then raises or
    returns a pole a rounding inside it depends on the library version (a zero integral weight
    passed the pole check with scipy 1.17 / python-control 0.10.2), so it is checked here."""
    n = A.shape[0]
    C = np.diag(np.sqrt(np.diag(Q)))
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1.0 - 1e-9 and np.linalg.matrix_rank(np.vstack([A - lam * np.eye(n), C]), tol=1e-9) < n:
            return False
    return True


def design_channel(channel: str, weights: dict, ts: float) -> LqiDesign:
    Q = np.diag(weights["Q"])
    R = np.array([[weights["R"]]])
    A_d, B_d = discrete_augmented(ts)
    if not detectable(A_d, Q):
        raise ConfigError(f"[gains.fl_lqi] {channel}: LQI design leaves a mode that Q does not weight undamped "
                          "(the pair is not detectable); raise q_e and q_int")
    try:
        K_c, _, _ = control.lqr(A_CONT, B_CONT, Q, R)
        K_d, _, poles = control.dlqr(A_d, B_d, Q * ts, R * ts)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ConfigError(
            f"[gains.fl_lqi] {channel}: LQI design failed ({exc}); Q must weight the integral "
            "(q_int > 0) and the error (q_e > 0) so the pair is detectable"
        ) from None
    if not (np.all(np.isfinite(K_d)) and np.all(np.abs(poles) < 1.0)):
        raise ConfigError(f"[gains.fl_lqi] {channel}: LQI design gives an unstable loop; raise q_e and q_int")
    return LqiDesign(channel, np.ravel(K_c), np.ravel(K_d), np.asarray(poles))


def design_all(gains: dict, ts: float) -> dict[str, LqiDesign]:
    return {channel: design_channel(channel, weights, ts) for channel, weights in gains.items()}
