"""Bring-up motor test: one motor at a bounded throttle for a bounded time, the board disarmed
(MAV_CMD_DO_MOTOR_TEST, throttle as a percentage). The firmware bounds it again (qg_motortest.c:
at most QG_MOTOR_TEST_MAX_PCT of the ESC range, QG_MOTOR_TEST_MAX_MS long, refused armed, ended
by arming, a fault or a lost heartbeat)."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from quadgen.errors import QuadgenError
from quadgen.codegen.build.platform import platform_default
from quadgen.host.bringup import armed, command_answer, keep_up
from quadgen.host.runlog import Link

MAX_PERCENT = platform_default("QG_MOTOR_TEST_MAX_PCT")          # the firmware's own bounds
MAX_SECONDS = platform_default("QG_MOTOR_TEST_MAX_MS") / 1000.0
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
    (bounded) for the COMMAND_ACK, asking a calibrating board again (bringup.command_answer),
    then keeps the heartbeat up for the test's length."""
    if armed(f.msg for f in first):
        raise MotorTestError("the board is armed: disarm it before a motor test (nothing was sent)")
    result = command_answer(link, motor_test_command(motor, percent, seconds), timeout_s)
    if result is None:
        raise MotorTestError(f"no answer to the motor test in {timeout_s:g} s: is this quadgen firmware?")
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise MotorTestError(f"the board refused the motor test: {RESULTS.get(result, result)}")
    keep_up(link, seconds)                     # the board ends it on its own clock
