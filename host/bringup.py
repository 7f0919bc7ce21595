"""What the bring-up commands (motor-test, esc-calibrate, level) share: the armed flag from the
board's HEARTBEAT, and a command sent until the board answers it, asked again while it is still
calibrating its gyro (opening the port of a stock MEGA resets it, so the first command lands in
its calibration)."""
from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mavlink

from quadgen.host.runlog import Link

RETRY_S = 0.3                          # a calibrating board asked again after this


def armed(msgs, was: bool = False) -> bool:
    """The armed flag of the last HEARTBEAT among msgs (else `was`)."""
    for m in msgs:
        if m.get_type() == "HEARTBEAT":
            was = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    return was


def command_answer(link: Link, msg, timeout_s: float, is_armed: bool = False, seen: list | None = None) -> int | None:
    """Send the COMMAND_LONG `msg`, heartbeat kept up, until its COMMAND_ACK other than
    "temporarily rejected" of a disarmed board (then asked again every RETRY_S); bounded by
    timeout_s. Returns the MAV_RESULT; the last "temporarily rejected" if only that came; None
    without an answer. `seen`, if given, gets every message read meanwhile, the answer's read in
    full (what the board sent right after its answer is the caller's, not lost)."""
    link.send(msg)
    deadline, retry_at, refused = time.monotonic() + timeout_s, None, None
    while time.monotonic() < deadline:
        link.heartbeat()
        if retry_at is not None and time.monotonic() >= retry_at and link.send(msg):
            retry_at = None
        msgs = [f.msg for f in link.read()]
        if seen is not None:
            seen += msgs
        for m in msgs:
            is_armed = armed([m], is_armed)
            if m.get_type() == "COMMAND_ACK" and m.command == msg.command:
                if m.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and not is_armed:
                    refused, retry_at = m.result, time.monotonic() + RETRY_S
                    continue
                return m.result
        time.sleep(0.01)
    return refused


def keep_up(link: Link, seconds: float, until=lambda: False) -> bool:
    """Heartbeat kept up and the board read for `seconds`, or until until() is true (True then)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        link.heartbeat()
        link.read()
        if until():
            return True
        time.sleep(0.02)
    return False
