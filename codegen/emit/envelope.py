"""Declared input ranges of a law's two step functions (for range analysis and random tests).

State, reference and memory come from the Law (config [envelope], [controller]); the attitude
reference (bench mode) is the tilt limit, the yaw range and the thrust range of the vehicle.
"""
from __future__ import annotations

import math

import numpy as np


def thrust_range(law) -> tuple[float, float]:
    q, c = law.config.quad, law.config.controller
    return c["min_thrust_ratio"] * q["m"] * q["g"], 4.0 * q["b"] * q["omega_max"] ** 2


# Absolute positions only enter the laws as errors (x_d - x), whose range is [envelope]
# max_pos_error; the positions themselves get [envelope] max_position.
POSITIONS = (0, 1, 2)   # x, y, z in the state; x_d, y_d, z_d in the reference


def input_ranges(law) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{vector key: (lo, hi)} for state, reference, attitude_reference, memory."""
    env = {k: (np.array(lo, float), np.array(hi, float)) for k, (lo, hi) in law.envelope().items()}
    reach = law.config.envelope["max_position"]
    for key in ("state", "reference"):
        env[key][0][list(POSITIONS)], env[key][1][list(POSITIONS)] = -reach, reach
    tilt = math.radians(law.config.controller["max_tilt_deg"])
    yaw = law.config.envelope["max_yaw"]
    t_lo, t_hi = thrust_range(law)
    env["attitude_reference"] = (np.array([-tilt, -tilt, -yaw, t_lo]), np.array([tilt, tilt, yaw, t_hi]))
    return {k: (np.asarray(lo, float), np.asarray(hi, float)) for k, (lo, hi) in env.items()}


def difference_ranges(law) -> dict[tuple[str, int, str, int], float]:
    """Declared bounds of input differences: {(vector a, elem, vector b, elem): max |a - b|}."""
    err = law.config.envelope["max_pos_error"]
    return {("reference", i, "state", i): err for i in POSITIONS}


def sample(law, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """n uniform random points (rows) of the declared envelope, rounded to float32: the Law's
    own box, with each reference position = state position + a position error."""
    rng = np.random.default_rng(seed)
    box = input_ranges(law)
    box.update({k: law.envelope()[k] for k in ("state", "reference")})
    pts = {k: rng.uniform(lo, hi, size=(n, np.size(lo))) for k, (lo, hi) in box.items()}
    err = law.config.envelope["max_pos_error"]
    for i in POSITIONS:
        pts["reference"][:, i] = pts["state"][:, i] + rng.uniform(-err, err, size=n)
    return {k: v.astype(np.float32).astype(float) for k, v in pts.items()}


def output_full_scale(law) -> tuple[np.ndarray, np.ndarray]:
    """Physical full scale of (command, memory) elements: U1..U4 from the allocation of the rotor
    range (model eq. 12), phi_d/theta_d the tilt limit, w2 omega_max^2, memory its declared range."""
    import casadi as ca

    from quadgen.codegen.model import allocation_matrix

    q = law.config.quad
    A = np.asarray(ca.DM(allocation_matrix(q, law.config.frame)))
    lo, hi = q["omega_min"] ** 2, q["omega_max"] ** 2
    u_fs = np.sum(np.maximum(np.abs(A * lo), np.abs(A * hi)) * (A != 0), axis=1)
    # rows with mixed signs reach their extreme with w^2 at opposite ends of the range
    mixed = np.any(A > 0, axis=1) & np.any(A < 0, axis=1)
    u_fs[mixed] = np.sum(np.abs(A[mixed]), axis=1) / 2 * (hi - lo)
    tilt = math.radians(law.config.controller["max_tilt_deg"])
    command = np.concatenate([u_fs, [tilt, tilt], [hi] * 4])
    memory = np.asarray(law.envelope()["memory"][1], dtype=float)
    return command, memory
