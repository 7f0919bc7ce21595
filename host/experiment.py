"""The chapter's bench experiment as one command: arm, pitch or roll steps, record, disarm, plot.

Profile (setpoints sent as SET_ATTITUDE_TARGET at ``rate_hz``): ``settle`` s at 0, then
``amplitude`` for ``hold`` s, then 0 for ``hold`` s (``repeat`` times). The bench is armed with
COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (param1 = 1) after the first HEARTBEAT, and disarmed
(param1 = 0) at the end, on Ctrl-C and on any error; a board that disarms itself mid-run (a
failsafe) ends the run with the fault named.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from quadgen.errors import QuadgenError
from quadgen.codegen.build.platform import RATE_BUSY_TEXT
from quadgen.host.mavframe import setpoint_quat
from quadgen.host.mavstream import OUR_SYSID
from quadgen.host.runlog import FAULT_BITS, Link, Progress, record, summary

TYPE_MASK_ATTITUDE_ONLY = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                           | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                           | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)


class ExperimentError(QuadgenError):
    pass


def fault_names(mask: int) -> str:
    return ", ".join(n for b, n in FAULT_BITS.items() if mask & b) or "none"


@dataclass
class Profile:
    kind: str           # "pitch-step" | "roll-step"
    amplitude: float    # rad
    hold: float         # s
    settle: float = 1.0
    repeat: int = 1

    @property
    def duration(self) -> float:
        return self.settle + 2 * self.hold * self.repeat

    def setpoint(self, t: float) -> tuple[float, float]:
        """(phi_d, theta_d) at ``t`` seconds after arming."""
        a = 0.0
        if t >= self.settle:
            k = (t - self.settle) / self.hold
            if k < 2 * self.repeat and int(k) % 2 == 0:
                a = self.amplitude
        return (a, 0.0) if self.kind == "roll-step" else (0.0, a)


def arm_command(link: Link, arm: bool):
    return mavlink.MAVLink_command_long_message(OUR_SYSID, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)


class Runner:
    """The on_tick state machine driven by runlog.record."""

    def __init__(self, profile: Profile, rate_hz: float = 25.0, thrust: float = 0.0, arm_timeout: float = 5.0):
        self.p = profile
        self.dt = 1.0 / rate_hz
        self.thrust = thrust
        self.arm_timeout = arm_timeout
        self.state = "arming"
        self.t_arm_req = None
        self.t_armed = None
        self.last_sp = -1e9
        self.last_arm = -1e9
        self.n_acks = 0
        self.hb_at_arm = 0
        self.sent = 0

    def send_setpoint(self, link: Link, phi: float, theta: float, thrust: float | None = None) -> None:
        link.send(mavlink.MAVLink_set_attitude_target_message(0, OUR_SYSID, 1, TYPE_MASK_ATTITUDE_ONLY,
                                                              setpoint_quat(phi, theta, 0.0), 0, 0, 0,
                                                              self.thrust if thrust is None else thrust))
        self.sent += 1

    def __call__(self, link: Link, dec, elapsed: float):
        now = time.monotonic()
        if self.state == "arming":
            if self.t_arm_req is None:
                self.t_arm_req = now
                self.n_acks = len(dec.acks)
            acks = [r for c, r in dec.acks[self.n_acks:] if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM]
            if dec.armed or mavlink.MAV_RESULT_ACCEPTED in acks:
                self.state, self.t_armed = "running", now
                self.hb_at_arm = dec.heartbeats
            else:
                if dec.faults and dec.heartbeats:
                    raise ExperimentError(f"the board reports faults ({fault_names(dec.faults)}): it will not arm; "
                                          f"fix them and retry")
                if now - self.t_arm_req > self.arm_timeout:
                    said = f" (board said: {dec.statustext[-1]})" if dec.statustext else ""
                    advice = "level the bench, check the throttle is zero and the IMU is connected"
                    if RATE_BUSY_TEXT in dec.statustext:
                        # its start-up check is repeating for a busy background: arming waits for it
                        advice = ("the board's start-up rate check was repeating for a busy link: stop any "
                                  "other program writing to the port, or wait longer (--arm-timeout)")
                    refused = sorted({r for r in acks if r != mavlink.MAV_RESULT_ACCEPTED})
                    if refused:
                        names = ", ".join(mavlink.enums["MAV_RESULT"][r].name.replace("MAV_RESULT_", "")
                                          if r in mavlink.enums["MAV_RESULT"] else str(r) for r in refused)
                        said += f" (arm command answered {names})"
                    raise ExperimentError(f"the board did not arm within {self.arm_timeout:g} s{said}: {advice}")
                if now - self.last_arm >= 0.5:
                    # arming needs zero throttle: the board keeps the last setpoint, so one goes just
                    # before each request, not a stream at the setpoint rate while the board is not
                    # armed (that stream competed with its start-up check for the background: a PIL
                    # board slower than real time saw it several times faster and refused its rate)
                    self.send_setpoint(link, 0.0, 0.0, thrust=0.0)
                    link.send(arm_command(link, True))
                    self.last_arm = now
                return None
        t = now - self.t_armed
        if not dec.armed and dec.heartbeats > self.hb_at_arm:
            raise ExperimentError(f"the board disarmed itself {t:.2f} s into the run (faults: "
                                  f"{fault_names(dec.faults)}"
                                  + (f"; board said: {dec.statustext[-1]}" if dec.statustext else "") + ")")
        if t >= self.p.duration:
            return "stop"
        if now - self.last_sp >= self.dt:
            self.send_setpoint(link, *self.p.setpoint(t))
            self.last_sp = now
        return None


def disarm(link: Link, timeout_s: float = 3.0) -> bool:
    """Send the disarm command until the board confirms: a COMMAND_ACK accepting it or a HEARTBEAT
    without the armed flag (bounded: timeout_s, or 50 of the board's usual gaps between frames if
    longer, for a PIL board slower than real time)."""
    deadline = time.monotonic() + max(timeout_s, 50 * link.frame_gap)
    last = -1e9
    while time.monotonic() < deadline:
        now = time.monotonic()
        if now - last >= 0.2:
            try:
                link.send(arm_command(link, False))
            except QuadgenError:
                return False
            last = now
        try:
            frames = link.read()
        except QuadgenError:
            return False
        for f in frames:
            t = f.msg.get_type()
            if t == "HEARTBEAT" and not (f.msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED):
                return True
            if (t == "COMMAND_ACK" and f.msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
                    and f.msg.result == mavlink.MAV_RESULT_ACCEPTED):
                return True
    return False


def run_experiment(port: str, profile: Profile, out_csv: Path, png: Path | None, baud: int = 115200,
                   wait_s: float = 10.0, rate_hz: float = 25.0, thrust: float = 0.0, arm_timeout: float = 5.0,
                   log=print, reset: bool = True):
    from quadgen.host.plot import plot_runs

    link = Link(port, baud, reset=reset)
    runner = Runner(profile, rate_hz, thrust, arm_timeout)
    res = None
    error = None
    try:
        res = record(link, out_csv, Path(out_csv).with_suffix(".tlog"),
                     duration=profile.duration + arm_timeout + 30.0,     # the arming's wait is part of it
                     wait_s=wait_s, progress=Progress(), on_tick=runner)
    except QuadgenError as exc:
        error = exc
    finally:
        try:
            ok = disarm(link)
            # a Ctrl-C while disarming still leaves the disarm commands sent
        finally:
            link.close()
    if runner.state == "arming" and error is None:
        error = ExperimentError("stopped before the board armed")
    log(f"disarm: {'confirmed by the board' if ok else 'NOT confirmed: check the board, unplug the ESCs'}")
    if res is not None:
        log(summary(res))
    if error is not None:
        if Path(out_csv).exists() and isinstance(error, ExperimentError):
            raise ExperimentError(f"{error}; the run so far is in {out_csv}")
        raise error
    if res.reason != "experiment done":
        log(f"run ended early ({res.reason})")
    if png is not None and res.rows > 2:
        metrics = plot_runs([out_csv], png, title=f"{profile.kind} {math.degrees(profile.amplitude):g}° hold "
                                                  f"{profile.hold:g} s")
        log(f"plot: {png}")
        return res, metrics
    return res, None
