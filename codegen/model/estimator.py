"""The MEGA firmware's attitude estimator, written once in CasADi.

A complementary filter on the MPU-6050's raw counts: the gyro propagates roll, pitch and yaw
through the Z-Y-X kinematics (body rates -> Euler rates), the accelerometer's gravity direction
pulls roll and pitch back with time constant [estimator] tau_s. Three Functions, emitted by the
law's own numeric back end (codegen/emit/estimator_c.py) into qg_est_gen.c:

- propagate (gyro counts - bias [3], angles [3], ticks [1]) -> (angles_next [3], euler_rates [3])
  every tick; roll and pitch are held within +-angle_max (yaw is wrapped by the firmware);
- accel_angles (accel counts [3]) -> (phi_acc, theta_acc), a background job at acc_rate_hz;
- blend (angles [2], accel angles [2]) -> angles_next [2], when a background result is ready.

The declared input ranges (for the fixed-point analysis and the random tests) come from the
sensor full scales, the tilt limit and the accelerometer gate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

G_MPU = 9.80665          # m/s^2 per g of the MPU-6050 (the firmware's qg_imu.c scale)
MAX_TICKS = 4            # the firmware integrates at most this many ticks at once (after an overrun)
AZ_MIN_G = 0.25          # accelerometer corrections need a_z >= this (tilt below ~75 deg at the gate's top)


def fs_code(full_scale: float, lowest: float) -> int:
    """The MPU-6050 register code 0..3 of a full scale (250/500/1000/2000 deg/s, 2/4/8/16 g)."""
    return int(round(math.log2(full_scale / lowest)))


def gyro_rad_per_count(fs_dps: float) -> float:
    return math.radians(1.0) / (131.0 / 2 ** fs_code(fs_dps, 250.0))


def accel_g_per_count(fs_g: float) -> float:
    return 2 ** fs_code(fs_g, 2.0) / 16384.0


def euler_rates(phi, theta, p, q, r):
    """Body rates (p, q, r) -> Euler angle rates, Z-Y-X (the inverse of model.body_rates)."""
    sf, cf, st, ct = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
    qr = sf * q + cf * r
    # one reciprocal (a division costs ~500 cycles on the AVR) with one use: the yaw rate qr sec
    # is also the roll rate's product with sin(theta) (qr tan = (qr sec) st), so the fixed-point
    # back end emits the reciprocal once and one multiply fewer
    dpsi = qr * (1 / ct)
    return p + dpsi * st, cf * q - sf * r, dpsi


def gravity_angles(ax, ay, az, clamp: float = 1.0):
    """Roll and pitch of the measured specific force (z up): atan2(ay, az) and
    atan2(-ax, sqrt(ay^2 + az^2)) for az > 0, written as asin of normalised components (the
    fixed-point back end has asin and sqrt, not atan2). The asin arguments are held within
    +-clamp: the blend holds the angles within +-angle_max anyway, and a smaller clamp keeps asin's
    table (its slope, hence its cells) small."""
    def asin_clamped(v):
        return ca.asin(ca.fmin(ca.fmax(v, -clamp), clamp))
    yz = ca.sqrt(ay * ay + az * az)
    return asin_clamped(ay / yz), asin_clamped(-ax / ca.sqrt(ax * ax + yz * yz))


@dataclass
class Estimator:
    propagate: ca.Function
    accel_angles: ca.Function
    blend: ca.Function
    ranges: dict[str, list[tuple[list[float], list[float]]]]   # function -> per input port (lo, hi)
    angle_max: float     # rad, roll/pitch held within +-this
    acc_div: int         # ticks between accelerometer corrections
    k: float             # blend weight per correction
    gate: tuple[float, float]          # |a| window in counts
    az_min: float                      # counts
    gyro_scale: float    # rad/s per count
    dt: float
    gyro_fs: int         # MPU-6050 register codes of the full scales
    accel_fs: int
    acc_offset: tuple[int, int, int]   # counts: [estimator] acc_offset, subtracted by the firmware


def build_estimator(config, ctrl_rate: float) -> Estimator:
    est, tilt = config.estimator, math.radians(config.controller["max_tilt_deg"])
    gs, ag = gyro_rad_per_count(est["gyro_fs_dps"]), accel_g_per_count(est["accel_fs_g"])
    dt = 1.0 / ctrl_rate
    acc_div = max(1, int(ctrl_rate // est["acc_rate_hz"]))
    k = min(1.0, acc_div * dt / est["tau_s"])    # first order: the correction period over tau
    # beyond the tilt limit (the firmware's fault) with margin, so the fault still sees the angle
    angle_max = min(1.5 * tilt, math.radians(80.0))

    g, ang, n = ca.SX.sym("gyro", 3), ca.SX.sym("angles", 3), ca.SX.sym("ticks", 1)
    rates = euler_rates(ang[0], ang[1], g[0] * gs, g[1] * gs, g[2] * gs)
    h = n * dt
    nxt = [ca.fmin(ca.fmax(ang[i] + rates[i] * h, -angle_max), angle_max) for i in (0, 1)] + [ang[2] + rates[2] * h]
    propagate = ca.Function("qg_est_propagate", [g, ang, n], [ca.vertcat(*nxt), ca.vertcat(*rates)])

    a = ca.SX.sym("acc", 3)
    accel = ca.Function("qg_est_accel_angles", [a],
                        [ca.vertcat(*gravity_angles(a[0], a[1], a[2], math.sin(angle_max)))])

    x, m = ca.SX.sym("angles", 2), ca.SX.sym("acc_angles", 2)
    mixed = x + k * (m - x)
    blend = ca.Function("qg_est_blend", [x, m], [ca.fmin(ca.fmax(mixed, -angle_max), angle_max)])

    full_g = 32767.0
    top = est["acc_gate"][1] / ag            # counts: no component beyond the gate's top
    az_min = AZ_MIN_G / ag
    ranges = {
        "propagate": [([-full_g] * 3, [full_g] * 3), ([-angle_max, -angle_max, -math.pi], [angle_max, angle_max, math.pi]),
                      ([1.0], [float(MAX_TICKS)])],
        "accel_angles": [([-top, -top, az_min], [top, top, top])],
        "blend": [([-angle_max] * 2, [angle_max] * 2)] * 2,
    }
    gate = (est["acc_gate"][0] / ag, top)
    return Estimator(propagate, accel, blend, ranges, angle_max, acc_div, k, gate, az_min, gs, dt,
                     fs_code(est["gyro_fs_dps"], 250.0), fs_code(est["accel_fs_g"], 2.0),
                     tuple(int(round(v / G_MPU / ag)) for v in est["acc_offset"]))
