"""Bring-up motor test: one motor at a bounded throttle for a bounded time, the board disarmed
(MAV_CMD_DO_MOTOR_TEST, throttle as a percentage). The firmware bounds it again (qg_motortest.c:
at most QG_MOTOR_TEST_MAX_PCT of the ESC range, QG_MOTOR_TEST_MAX_MS long, refused armed, ended
by arming, a fault or a lost heartbeat)."""
from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mavlink

from quadgen.errors import QuadgenError
from quadgen.codegen.build.platform import platform_default
from quadgen.host.runlog import Link

MAX_PERCENT = platform_default("QG_MOTOR_TEST_MAX_PCT")          # the firmware's own bounds
MAX_SECONDS = platform_default("QG_MOTOR_TEST_MAX_MS") / 1000.0
RETRY_S = 0.3                          # a calibrating board asked again after this (as level does)
RESULTS = {1: "temporarily rejected (armed, or its gyro calibration not finished)",
           2: "denied (motor, throttle or time outside the firmware's bounds)", 3: "unsupported (an older firmware)"}


class MotorTestError(QuadgenError):
    pass


def motor_test_command(motor: int, percent: float, seconds: float) -> mavlink.MAVLink_command_long_message:
    """param1 motor (1..4), param2 MOTOR_TEST_THROTTLE_PERCENT, param3 throttle, param4 timeout (s),
    param5 one motor, param6 MOTOR_TEST_ORDER_BOARD (the firmware's numbering)."""
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_MOTOR_TEST, 0, float(motor),
                                                float(mavlink.MOTOR_TEST_THROTTLE_PERCENT), float(percent),
                                                float(seconds), 1.0, float(mavlink.MOTOR_TEST_ORDER_BOARD), 0.0)


def run_motor_test(link: Link, motor: int, percent: float, seconds: float, first: list,
                   timeout_s: float = 5.0) -> None:
    """`first`: the frames wait_heartbeat returned. Refuses an armed board before sending; waits
    (bounded) for the COMMAND_ACK, then keeps the heartbeat up for the test's length. A disarmed
    board that answers "temporarily rejected" is still calibrating its gyro (opening the port of a
    stock MEGA resets it, so the first command lands in its calibration): asked again every
    RETRY_S within timeout_s."""
    armed = _armed(f.msg for f in first)
    if armed:
        raise MotorTestError("the board is armed: disarm it before a motor test (nothing was sent)")
    link.send(motor_test_command(motor, percent, seconds))
    deadline, retry_at, refused = time.monotonic() + timeout_s, None, None
    while time.monotonic() < deadline:
        link.heartbeat()
        if retry_at is not None and time.monotonic() >= retry_at and link.send(motor_test_command(motor, percent, seconds)):
            retry_at = None
        for f in link.read():
            m = f.msg
            armed = _armed([m], armed)
            if m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_DO_MOTOR_TEST:
                if m.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and not armed:
                    refused, retry_at = m.result, time.monotonic() + RETRY_S
                    continue
                if m.result != mavlink.MAV_RESULT_ACCEPTED:
                    raise MotorTestError(f"the board refused the motor test: {RESULTS.get(m.result, m.result)}")
                end = time.monotonic() + seconds
                while time.monotonic() < end:      # the board ends it on its own clock
                    link.heartbeat()
                    link.read()
                    time.sleep(0.02)
                return
        time.sleep(0.01)
    if refused is not None:
        raise MotorTestError(f"the board refused the motor test for {timeout_s:g} s: {RESULTS[refused]}")
    raise MotorTestError(f"no answer to the motor test in {timeout_s:g} s: is this quadgen firmware?")


def _armed(msgs, armed: bool = False) -> bool:
    """The armed flag of the last HEARTBEAT among msgs (else `armed` as it was)."""
    for m in msgs:
        if m.get_type() == "HEARTBEAT":
            armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    return armed
