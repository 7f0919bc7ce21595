"""The quadcopter model of the chapter (eq. 9-12), written once in CasADi.

Everything else (the laws' inversions, the simulator plant, the emitted mixer) is derived from
the functions here. Functions accept a parameter mapping whose values are floats or CasADi
symbols, so the same expressions serve the controller (numeric constants baked in) and the
simulated "true" plant (parameters as inputs, for Monte Carlo mismatch without recompiling).

Deviations from the printed equations are listed in docs/errata.md (E1-E3 concern this file).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Union

import casadi as ca

Scalar = Union[float, ca.SX, ca.MX]

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")
INPUT_NAMES = ("U1", "U2", "U3", "U4")
NX = len(STATE_NAMES)
IDX = {name: i for i, name in enumerate(STATE_NAMES)}


def rotation_body_to_inertial(phi: Scalar, theta: Scalar, psi: Scalar) -> ca.SX:
    """Eq. 9: the Z-Y-X rotation from the body frame to the inertial frame."""
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cp * ct, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        ca.horzcat(sp * ct, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        ca.horzcat(-st, sf * ct, cf * ct),
    )


@dataclass(frozen=True)
class Rotor:
    """One rotor of a frame: its number (its place in every w2 vector and ESC output), where it
    sits, which way it turns and the MEGA pin of its ESC signal."""

    number: int                      # 1..4
    position: tuple[float, float]    # (x forward, y left) of its axis, in units of the arm length l
    spin: int                        # +1 clockwise seen from above, -1 counter-clockwise
    pin: int                         # Arduino MEGA digital pin of its ESC signal
    place: str                       # where it sits, in words ("front", "front-right", ...)


@dataclass(frozen=True)
class Frame:
    """A quadrotor layout. The allocation (eq. 12), its inverse (the mixer) and the gyroscopic
    rotor sum Omega_r are all derived from these four rotors.

    Body axes as the chapter's model: x forward, y left, z up. A rotor at (x, y) l with thrust
    b w^2 gives roll torque +y l b w^2 and pitch torque -x l b w^2; a clockwise rotor (seen from
    above, its angular velocity along -z) drags the body counter-clockwise: yaw torque +d w^2.
    Omega_r sums the speeds signed like the yaw torque."""

    name: str
    rotors: tuple[Rotor, ...]

    def row(self, axis: str) -> tuple[float, ...]:
        """The unit coefficients of one row of eq. 12: "roll" (y), "pitch" (-x), "yaw" (spin)."""
        if axis == "roll":
            return tuple(r.position[1] for r in self.rotors)
        if axis == "pitch":
            return tuple(-r.position[0] for r in self.rotors)
        return tuple(float(r.spin) for r in self.rotors)

    def by_pin(self) -> dict[int, Rotor]:
        return {r.pin: r for r in self.rotors}


_H = math.sqrt(0.5)   # an X frame's arm at 45 degrees: its x and y in units of l

FRAMES: dict[str, Frame] = {
    # the chapter's (and OS4's): motor 1 on the x axis, numbered clockwise seen from above
    "plus": Frame("plus", (
        Rotor(1, (1.0, 0.0), +1, 5, "front"),
        Rotor(2, (0.0, -1.0), -1, 2, "right"),
        Rotor(3, (-1.0, 0.0), +1, 3, "back"),
        Rotor(4, (0.0, 1.0), -1, 6, "left"),
    )),
    # the plus frame turned 45 degrees clockwise: the same numbers, spins and pins
    "x": Frame("x", (
        Rotor(1, (_H, -_H), +1, 5, "front-right"),
        Rotor(2, (-_H, -_H), -1, 2, "back-right"),
        Rotor(3, (-_H, _H), +1, 3, "back-left"),
        Rotor(4, (_H, _H), -1, 6, "front-left"),
    )),
}
FRAME_NAMES = tuple(FRAMES)
DEFAULT_FRAME = "plus"


def frame_of(frame: str | Frame) -> Frame:
    return frame if isinstance(frame, Frame) else FRAMES[frame]


def _signed_sum(coefficients, terms):
    """sum(c * t): +-1 as an addition or subtraction and 0 left out, so the plus frame's
    expressions are the plain sums and differences (and its generated C stays as it was)."""
    total = None
    for c, t in zip(coefficients, terms):
        if c == 0:
            continue
        if total is None:
            total = t if c == 1 else -t if c == -1 else c * t
        else:
            total = total + t if c == 1 else total - t if c == -1 else total + c * t
    return total


def allocation_matrix(p: Mapping[str, Scalar], frame: str | Frame):
    """Eq. 12: U = A w^2 (thrust, roll torque, pitch torque, yaw torque) of a frame."""
    f = frame_of(frame)
    b, d, l = p["b"], p["d"], p["l"]

    def entry(c, scale):
        return 0 if c == 0 else scale if c == 1 else -scale if c == -1 else c * scale
    rows = [[b] * 4, [entry(c, b * l) for c in f.row("roll")], [entry(c, b * l) for c in f.row("pitch")],
            [entry(c, d) for c in f.row("yaw")]]
    return ca.vertcat(*(ca.horzcat(*row) for row in rows))


def inputs_from_rotor_speeds(w, p: Mapping[str, Scalar], frame: str | Frame):
    """Eq. 11/12: U1..U4 from the four rotor speeds (rad/s)."""
    return ca.mtimes(allocation_matrix(p, frame), w**2)


def gyro_speed(w, frame: str | Frame) -> Scalar:
    """Omega_r: the rotor speeds signed by their spin (plus: w1 - w2 + w3 - w4)."""
    return _signed_sum(frame_of(frame).row("yaw"), [w[i] for i in range(4)])


def mixer_unsaturated(U, p: Mapping[str, Scalar], frame: str | Frame):
    """Inverse of eq. 12: squared rotor speeds that produce U exactly (may be out of range).

    The rows of eq. 12 are orthogonal in both frames, and within a row every rotor that takes part
    has the same |coefficient| k, so each axis is one quotient U_i / (sum(c^2) / k * b l or d),
    added with the rotor's sign."""
    f = frame_of(frame)
    b, d, l = p["b"], p["d"], p["l"]
    axes = []
    for i, (axis, factors) in enumerate((("roll", (b, l)), ("pitch", (b, l)), ("yaw", (d,)))):
        row = f.row(axis)
        k = max(abs(c) for c in row)
        if any(c != 0 and abs(c) != k for c in row):
            raise ValueError(f"frame {f.name}: the {axis} row {row} is not of one magnitude")
        signs = tuple(0 if c == 0 else int(math.copysign(1, c)) for c in row)
        divisor = sum(c * c for c in row) / k
        for factor in factors:        # (n * b) * l, as the plus frame's U / (2 * b * l) was written
            divisor = divisor * factor
        axes.append((signs, U[i + 1] / divisor))
    thrust = U[0] / (4 * b)
    return ca.vertcat(*(_signed_sum((1,) + tuple(s[j] for s, _ in axes), [thrust] + [q for _, q in axes])
                        for j in range(4)))


def mixer(U, p: Mapping[str, Scalar], frame: str | Frame):
    """Squared rotor speeds for U, saturated to [omega_min^2, omega_max^2] (what is flown)."""
    w2 = mixer_unsaturated(U, p, frame)
    return ca.fmin(ca.fmax(w2, p["omega_min"] ** 2), p["omega_max"] ** 2)


def inertia_coefficients(p: Mapping[str, Scalar]) -> dict[str, Scalar]:
    """a1..a5 and b1..b3 of the chapter, with a1 and a5 as the model gives them (errata E1, E2)."""
    Ixx, Iyy, Izz, Jr = p["Ixx"], p["Iyy"], p["Izz"], p["Jr"]
    return {
        "a1": (Iyy - Izz) / Ixx,
        "a2": Jr / Ixx,
        "a3": (Izz - Ixx) / Iyy,
        "a4": Jr / Iyy,
        "a5": (Ixx - Iyy) / Izz,
        "b1": 1 / Ixx,
        "b2": 1 / Iyy,
        "b3": 1 / Izz,
    }


def dynamics(X, U, omega_r: Scalar, p: Mapping[str, Scalar], force=None, torque=None):
    """Eq. 10: dX/dt for the 12-state model, with optional external force (N) and torque (N m)."""
    _, _, _, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi = ca.vertsplit(X)
    m, g = p["m"], p["g"]
    c = inertia_coefficients(p)
    R = rotation_body_to_inertial(phi, theta, psi)
    thrust_dir = R[:, 2]
    force = ca.DM.zeros(3) if force is None else force
    torque = ca.DM.zeros(3) if torque is None else torque
    acc = thrust_dir * U[0] / m + force / m - ca.vertcat(0, 0, g)
    # dtheta (a1 dpsi + a2 Omega_r) rather than a1 dtheta dpsi + a2 Omega_r dtheta: the same terms
    # with one product fewer in every law that inverts them (and in the generated C)
    ddphi = dtheta * (c["a1"] * dpsi + c["a2"] * omega_r) + c["b1"] * (U[1] + torque[0])
    ddtheta = dphi * (c["a3"] * dpsi - c["a4"] * omega_r) + c["b2"] * (U[2] + torque[1])
    ddpsi = c["a5"] * dphi * dtheta + c["b3"] * (U[3] + torque[2])
    return ca.vertcat(vx, vy, vz, acc, dphi, dtheta, dpsi, ddphi, ddtheta, ddpsi)


def hover_rotor_speed(p: Mapping[str, float]) -> float:
    return float((p["m"] * p["g"] / (4 * p["b"])) ** 0.5)


# ---- the model's frames and MAVLink's
# The model: world x north, y west, z up; body x toward motor 1, y left, z up; Z-Y-X Euler angles
# (rotation_body_to_inertial). MAVLink (common.xml: MAV_FRAME_LOCAL_NED, ATTITUDE): world NED, body
# FRD (x forward, y right, z down), the same Z-Y-X angle sequence. The two are a half turn about x
# apart, D = diag(MAVLINK_AXIS_SIGNS), so R_mavlink = D R D: a vector or a body rate keeps x and
# negates y and z; roll, pitch, yaw (about x, y, z) take the same signs; a quaternion (w, x, y, z)
# keeps w and negates y and z. The map is its own inverse (D D = I). The firmware's generated
# qg_mav_gen.h and the host tools both use these signs.
MAVLINK_AXIS_SIGNS = (1, -1, -1)


def to_mavlink_vector(v):
    """A model-frame vector (position, velocity, acceleration, body rates) in MAVLink's NED/FRD;
    also the way back."""
    return tuple(s * x for s, x in zip(MAVLINK_AXIS_SIGNS, v))


def to_mavlink_euler(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """The model's Z-Y-X angles as MAVLink's roll, pitch, yaw; also the way back."""
    sx, sy, sz = MAVLINK_AXIS_SIGNS
    return (sx * phi, sy * theta, sz * psi)


def to_mavlink_quat(q):
    """A model-frame attitude quaternion (w, x, y, z) as MAVLink's; also the way back."""
    return (q[0], *to_mavlink_vector(q[1:4]))


def body_rates(phi, theta, dphi, dtheta, dpsi):
    """Z-Y-X Euler angle rates -> body angular rates p, q, r (what a gyro measures), model frame."""
    sf, cf, st, ct = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
    return (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi)
