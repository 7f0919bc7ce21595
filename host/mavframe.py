"""MAVLink's frames at the host's edge: what the board sends in NED/FRD (ATTITUDE,
ATTITUDE_TARGET) read back into the model's frame and names (the CSV columns), and the model's
setpoints and poses written as MAVLink expects them. The signs are the model's
(quadgen.codegen.model.MAVLINK_AXIS_SIGNS), the same the firmware's generated header uses."""
from __future__ import annotations

import math

# the model's definitions are imported where used: they bring CasADi, which host tools that only
# read a CSV (quadgen plot --live) should not wait for


def quat_from_euler(roll: float, pitch: float, yaw: float) -> list[float]:
    """Z-Y-X Euler angles -> unit quaternion [w, x, y, z] (the same frame)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def euler_from_quat(q) -> tuple[float, float, float]:
    """Unit quaternion [w, x, y, z] -> Z-Y-X Euler angles (the same frame)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def setpoint_quat(phi: float, theta: float, psi: float) -> list[float]:
    """The model's attitude as the quaternion of SET_ATTITUDE_TARGET / ATT_POS_MOCAP (NED/FRD)."""
    from quadgen.codegen.model import to_mavlink_euler
    return quat_from_euler(*to_mavlink_euler(phi, theta, psi))


def attitude_target_model(msg) -> tuple[float, float, float]:
    """ATTITUDE_TARGET's (or SET_ATTITUDE_TARGET's) quaternion as the model's phi, theta, psi."""
    from quadgen.codegen.model import to_mavlink_euler
    return to_mavlink_euler(*euler_from_quat(msg.q))


def attitude_model(msg) -> tuple[float, float, float, float, float, float]:
    """ATTITUDE as the model's phi, theta, psi and Euler angle rates dphi, dtheta, dpsi (the CSV's
    columns): the angles take the frame's signs, the body rates (rollspeed, pitchspeed, yawspeed:
    FRD p, q, r) go to the model's body frame and through the Z-Y-X kinematics."""
    from quadgen.codegen.model.estimator import euler_rates
    from quadgen.codegen.model import to_mavlink_euler, to_mavlink_vector
    phi, theta, psi = to_mavlink_euler(msg.roll, msg.pitch, msg.yaw)
    p, q, r = to_mavlink_vector((msg.rollspeed, msg.pitchspeed, msg.yawspeed))
    dphi, dtheta, dpsi = (float(v) for v in euler_rates(phi, theta, p, q, r))
    return phi, theta, psi, dphi, dtheta, dpsi
