"""The PID cascade, the baseline the field flies (MultiWii, Crazyflie's controller_pid.c,
ArduPilot's attitude controller), defined as any user defines a law: this file's LAW record.

- position (x, y) and altitude: PID on the position error with the derivative on the measured
  velocity (no derivative kick when the setpoint jumps), the trajectory's velocity and
  acceleration fed forward (as Crazyflie's and ArduPilot's position controllers); x/y give a
  horizontal acceleration turned into roll/pitch references by the small-angle map
  (theta_d = a_forward / g, phi_d = -a_left / g, rotated by the yaw), clamped to the tilt limit;
  z gives the collective thrust, divided by cos(phi) cos(theta) (ArduPilot's angle boost);
- attitude, per axis: angle P into a rate setpoint (clamped to the declared rate range), then a
  rate PID whose derivative is on the measured rate (the last rate kept in memory); the output is
  an angular acceleration times the axis's inertia, so the gains carry over between frames;
- anti-windup: every integrator clamped to [controller] integrator_limit.

No model inversion: no gyroscopic or cross-coupling terms, no exact Euler-angle references.

Memory (QG_NM = 10): the three position integrators, the three rate integrators, the last
measured rates, one spare element (held at 0).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from quadgen.codegen import model
from quadgen.codegen.model.params import non_negative
from quadgen.codegen.laws.registry import FullStep, LawRecord, StepContext
from quadgen.errors import ConfigError

MEMORY = ("int_x", "int_y", "int_z", "int_p", "int_q", "int_r", "last_p", "last_q", "last_r", "spare")
_M = {n: i for i, n in enumerate(MEMORY)}
_X = model.IDX
AXES = (("phi", "dphi", "Ixx"), ("theta", "dtheta", "Iyy"), ("psi", "dpsi", "Izz"))


def gains_of(n: int, names: str):
    """A validator of a list of n gains >= 0 (`names` for the message)."""
    def check(where, value):
        if not isinstance(value, list) or len(value) != n:
            raise ConfigError(f"{where}: expected [{names}] ({n} numbers >= 0), got {value!r}")
        return tuple(non_negative(f"{where}[{i}]", v) for i, v in enumerate(value))
    check.accepts = f"[{names}], each >= 0"  # docs/config.md's words
    return check


SCHEMA = {"xy": gains_of(3, "kp, ki, kd"), "z": gains_of(3, "kp, ki, kd"),
          **{axis: gains_of(4, "kp_angle, kp_rate, ki_rate, kd_rate") for axis in ("phi", "theta", "psi")}}
DEFAULTS = {
    "xy": [8.0, 2.5, 5.0],              # 1/s^2, 1/s^3, 1/s: position error -> horizontal acceleration
    "z": [27.0, 12.0, 10.0],            # the same for the altitude
    "phi": [10.0, 40.0, 20.0, 0.02],    # 1/s (angle -> rate), 1/s, 1/s^2, - (rate -> angular acceleration)
    "theta": [10.0, 40.0, 20.0, 0.02],
    "psi": [6.0, 20.0, 4.0, 0.0],
}


def _clamp(v, lim):
    return ca.fmin(ca.fmax(v, -lim), lim)


def build(ctx: StepContext) -> FullStep:
    q, lim, k = ctx.quad, ctx.limits, ctx.gains
    dt, ilim = lim.dt, lim.integrator_limit
    max_rate = ctx.config.envelope["max_rate"]

    def attitude(X, att, U1, mem):
        """U2..U4 and the rate loop's memory from the attitude references (phi_d, theta_d, psi_d)."""
        torques, ints, lasts = [], [], []
        for i, (angle, rate, inertia) in enumerate(AXES):
            kp_a, kp_r, ki_r, kd_r = k[angle]
            w = X[_X[rate]]
            w_sp = _clamp(kp_a * (att[i] - X[_X[angle]]), max_rate)
            e = w_sp - w
            integ = mem[_M["int_p"] + i]
            d_meas = (w - mem[_M["last_p"] + i]) / dt
            alpha = kp_r * e + ki_r * integ - kd_r * d_meas
            torques.append(q[inertia] * alpha)
            ints.append(_clamp(integ + dt * e, ilim))
            lasts.append(w)
        U = ca.vertcat(U1, *torques)
        return U, ints, lasts

    def finish(X, att_ref, U1, mem, outer):
        U, ints, lasts = attitude(X, att_ref, U1, mem)
        w2 = model.mixer(U, q, ctx.config.frame)
        return ca.vertcat(U, att_ref[0], att_ref[1], w2), ca.vertcat(*outer, *ints, *lasts, mem[_M["spare"]])

    X, ref, mem = ca.SX.sym("state", model.NX), ca.SX.sym("reference", 12), ca.SX.sym("memory", len(MEMORY))
    acc, outer = [], []
    for i, (axis, key) in enumerate((("x", "xy"), ("y", "xy"), ("z", "z"))):
        kp, ki, kd = k[key]
        e = ref[i] - X[_X[axis]]
        integ = mem[_M[f"int_{axis}"]]
        # the reference's velocity and acceleration fed forward; D on the measured velocity
        acc.append(ref[8 + i] + kp * e + ki * integ + kd * (ref[4 + i] - X[_X["v" + axis]]))
        outer.append(_clamp(integ + dt * e, ilim))
    ax, ay, az = acc
    psi = X[_X["psi"]]
    c, s = ca.cos(psi), ca.sin(psi)
    tilt = lim.max_tilt
    theta_d = _clamp((ax * c + ay * s) / q["g"], tilt)
    phi_d = _clamp((ax * s - ay * c) / q["g"], tilt)
    a_up = ca.fmax(az + q["g"], lim.min_thrust_ratio * q["g"])
    boost = ca.fmax(ca.cos(X[_X["phi"]]) * ca.cos(X[_X["theta"]]), lim.min_cos_tilt)
    U1 = q["m"] * a_up / boost
    command, mem_next = finish(X, ca.vertcat(phi_d, theta_d, ref[3]), U1, mem, outer)
    step = ca.Function("pid_step", [X, ref, mem], [command, mem_next],
                       ["state", "reference", "memory"], ["command", "memory_next"])

    Xa, att, mema = ca.SX.sym("state", model.NX), ca.SX.sym("attitude_reference", 4), ca.SX.sym("memory", len(MEMORY))
    att_ref = ca.vertcat(_clamp(att[0], tilt), _clamp(att[1], tilt), att[2])
    command_a, mem_next_a = finish(Xa, att_ref, att[3], mema, [mema[_M["int_x"]], mema[_M["int_y"]], mema[_M["int_z"]]])
    attitude_step = ca.Function("pid_attitude_step", [Xa, att, mema], [command_a, mem_next_a],
                                ["state", "attitude_reference", "memory"], ["command", "memory_next"])

    hi = np.array([ilim] * 6 + [max_rate] * 3 + [1.0])
    return FullStep(step=step, attitude_step=attitude_step, gains={ch: tuple(g) for ch, g in k.items()},
                    memory_names=MEMORY, initial_memory=np.zeros(len(MEMORY)), memory_range=(-hi, hi))


LAW = LawRecord(name="pid", schema=SCHEMA, defaults=DEFAULTS, full_step=build,
                summary="PID cascade (the field's baseline): position/altitude PID [kp, ki, kd] (derivative on the "
                        "measured velocity, trajectory fed forward), per attitude axis angle P into rate PID "
                        "[kp_angle, kp_rate, ki_rate, kd_rate] (derivative on the measured rate)",
                notes={"xy": "position error -> horizontal acceleration", "z": "altitude error -> vertical acceleration",
                       "phi": "roll: angle -> rate setpoint, rate -> angular acceleration",
                       "theta": "pitch: as roll", "psi": "yaw: as roll"})
