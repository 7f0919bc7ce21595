"""Flight metrics: how well a law tracked, and at what cost. Pure functions of a Flight."""
from __future__ import annotations

import math

import numpy as np

from quadgen.codegen.sim import Flight

CONVERGE_RADIUS = 0.05  # m
CONVERGE_HOLD = 1.0     # s the error must stay inside the radius to count as converged
AXES = ("x", "y", "z")


def position_error(flight: Flight) -> np.ndarray:
    return flight.reference[:, :3] - flight.state[:, :3]


def convergence_time(t: np.ndarray, err_norm: np.ndarray, radius: float = CONVERGE_RADIUS,
                     hold: float = CONVERGE_HOLD) -> float:
    """First time the error enters `radius` and stays inside for `hold` seconds (nan if never)."""
    inside = err_norm < radius
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    need = max(1, int(round(hold / dt)))
    run = 0
    for k, ok in enumerate(inside):
        run = run + 1 if ok else 0
        if run >= need:
            return float(t[k - need + 1])
    return math.nan


def compute_metrics(flight: Flight) -> dict[str, float]:
    t, err = flight.t, position_error(flight)
    after = t > flight.settle_time
    if not after.any():
        after = np.ones_like(t, dtype=bool)
    phi, theta = flight.state[:, 6], flight.state[:, 7]
    tilt = np.degrees(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0)))
    w2 = flight.command[:, 6:10]
    lo, hi = flight.params["omega_min"] ** 2, flight.params["omega_max"] ** 2
    saturated = np.any((w2 <= lo * (1 + 1e-9)) | (w2 >= hi * (1 - 1e-9)), axis=1)
    U = flight.command[:, :4]
    weight = flight.params["m"] * flight.params["g"]
    dt = 1.0 / flight.ctrl_rate
    out: dict[str, float] = {}
    for i, axis in enumerate(AXES):
        out[f"rms_{axis}"] = float(np.sqrt(np.mean(err[after, i] ** 2)))
        out[f"max_{axis}"] = float(np.max(np.abs(err[after, i])))
    out["converge_time"] = convergence_time(t, np.linalg.norm(err, axis=1))
    out["peak_tilt_deg"] = float(np.max(tilt))
    out["saturation_share"] = float(np.mean(saturated))
    # Control effort: thrust deviation from hover and torque magnitudes, RMS over the flight.
    out["effort_thrust_rms"] = float(np.sqrt(np.mean((U[:, 0] - weight) ** 2)))
    out["effort_torque_rms"] = float(np.sqrt(np.mean(np.sum(U[:, 1:] ** 2, axis=1))))
    # Chattering: total variation of U2..U4 per second of flight.
    out["chattering"] = float(np.sum(np.abs(np.diff(U[:, 1:], axis=0))) / (len(t) * dt))
    out["finite"] = float(np.all(np.isfinite(flight.state)) and np.all(np.isfinite(flight.command)))
    return out


GOAL_RMS = 0.05  # m per axis after the transient: the seed scenario's goal


def goal_failures(metrics: dict[str, float], goal_rms: float = GOAL_RMS) -> list[str]:
    """The metrics that miss the seed-scenario goal; empty if the flight is good."""
    failures = []
    if metrics["finite"] != 1.0:
        failures.append("the flight diverged (non-finite state)")
    for axis in AXES:
        rms = metrics[f"rms_{axis}"]
        if not rms < goal_rms:
            failures.append(f"rms_{axis} = {rms * 100:.2f} cm (goal < {goal_rms * 100:.0f} cm)")
    if math.isnan(metrics["converge_time"]):
        failures.append("never converged within 5 cm")
    return failures
