"""The per-channel designs of the chapter's three laws: each maps the tracking error of one
double-integrator channel to the acceleration that channel should have (the virtual input nu).

Conventions (the chapter's): e = ref - actual, de = dref - dactual, chi = integral of e, ddref
the reference acceleration. The cascade (cascade.py) turns nu into U1..U4 or attitude
references by inverting the model; so each law is only the few lines here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import casadi as ca

Expr = ca.SX


@dataclass(frozen=True)
class ChannelDesign:
    """A law's channel rule: nu(e, de, ddref, chi) and whether it integrates chi."""

    name: str
    virtual_accel: Callable[[str, Expr, Expr, Expr, Expr], Expr]
    uses_integrator: bool


def backstepping(gains: Mapping[str, Sequence[float]]) -> ChannelDesign:
    """Integral backstepping (4.1): with V = c1/2 chi^2 + 1/2 e1^2 + 1/2 e2^2 and the virtual
    velocity error e2 = de + k1 e + c1 chi, nu makes dV/dt = -k1 e1^2 - k2 e2^2 (errata E4)."""

    def nu(channel, e, de, ddref, chi):
        k1, k2, c1 = gains[channel]
        e2 = de + k1 * e + c1 * chi
        return ddref + k1 * de + (1.0 + c1) * e + k2 * e2

    return ChannelDesign("backstepping", nu, uses_integrator=True)


def sliding_mode(gains: Mapping[str, object]) -> ChannelDesign:
    """Sliding mode (4.3): s = c e + de + lambda chi and the constant-plus-proportional reaching
    law ds/dt = -K s - Q sw(s), sw = sgn (as printed) or sat(s / boundary) (default).
    lambda = 0 is the chapter's surface; lambda > 0 (an integral sliding surface, not in the
    chapter) removes the steady offset a mismatched model leaves."""
    boundary = float(gains["boundary"])  # type: ignore[arg-type]
    use_sign = gains["switch"] == "sgn"
    integral = any(gains[ch][3] > 0 for ch in ("z", "xy", "phi", "theta", "psi"))  # type: ignore[index]

    def switch(s):
        return ca.sign(s) if use_sign else ca.fmin(ca.fmax(s / boundary, -1.0), 1.0)

    def nu(channel, e, de, ddref, chi):
        c, K, Q, lam = gains[channel]  # type: ignore[misc]
        s = c * e + de + lam * chi
        return ddref + c * de + lam * e + K * s + Q * switch(s)

    return ChannelDesign("smc", nu, uses_integrator=integral)


def lqi(feedback: Mapping[str, Sequence[float]]) -> ChannelDesign:
    """Feedback linearization + LQI (4.2): the linearised channel is a double integrator driven
    by nu; nu = ddref + g_e e + g_de de + g_int chi with gains from lqi.py (discrete design)."""

    def nu(channel, e, de, ddref, chi):
        g_e, g_de, g_int = feedback[channel]
        return ddref + g_e * e + g_de * de + g_int * chi

    return ChannelDesign("fl-lqi", nu, uses_integrator=True)
