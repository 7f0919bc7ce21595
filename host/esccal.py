"""ESC throttle-range calibration (MAV_CMD_PREFLIGHT_CALIBRATION, param7 = 1, as ArduPilot's
ESC_CALIBRATION and MultiWii's ESC_CALIB): the disarmed board puts every ESC output at the
highest pulse; the user powers the ESCs, waits for their beeps and confirms (the same command
with COMMAND_LONG's confirmation field at 1); the board then holds the lowest pulse while the
ESCs store the range, and stays disarmed. The board bounds every stage on its own clock
(qg_esccal.c): no confirmation within QG_ESC_CAL_WAIT_MS and it goes back to the lowest pulse;
a confirmation after that is refused, so it never starts the highest pulse again."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from quadgen.codegen.build.platform import platform_default
from quadgen.errors import QuadgenError
from quadgen.host.bringup import armed, command_answer, keep_up
from quadgen.host.runlog import Link

WAIT_S = platform_default("QG_ESC_CAL_WAIT_MS") / 1000.0       # the board's own bounds
LOW_S = platform_default("QG_ESC_CAL_LOW_MS") / 1000.0
MARGIN_S = 1.0              # a confirmation is sent no later than this before the board's wait ends
RESULTS = {1: "temporarily rejected (armed, or its gyro calibration not finished)",
           2: "denied (nothing to confirm: the board's wait had ended)", 3: "unsupported (an older firmware)"}


class EscCalibrationError(QuadgenError):
    pass


def esc_calibration_command(confirm: bool = False) -> mavlink.MAVLink_command_long_message:
    """param7 = 1 (ESC calibration), every other sensor 0; confirmation 1 confirms the highest pulse."""
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, int(confirm),
                                                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def run_esc_calibration(link: Link, first: list, confirmed, timeout_s: float = 5.0, say=print) -> None:
    """`first`: the frames wait_heartbeat returned; `confirmed()`: polled (it must not block) while
    the highest pulse is out, true once the user confirms. Raises EscCalibrationError on a refusal,
    no answer or no confirmation in time (the board is then back at the lowest pulse)."""
    if armed(f.msg for f in first):
        raise EscCalibrationError("the board is armed: disarm it before an ESC calibration (nothing was sent)")
    _accepted(link, esc_calibration_command(), timeout_s, "the ESC calibration")
    wait = WAIT_S - MARGIN_S
    say(f"ESC outputs at the highest pulse. Power the ESCs now (props off); when they have beeped, "
        f"press Enter (within {wait:g} s, else the board goes back to the lowest pulse)")
    if not keep_up(link, wait, until=confirmed):
        raise EscCalibrationError(f"no confirmation within {wait:g} s: the board went back to the lowest pulse, "
                                  "the ESCs are not calibrated; run quadgen esc-calibrate again")
    _accepted(link, esc_calibration_command(confirm=True), timeout_s, "the confirmation")
    say(f"ESC outputs at the lowest pulse for {LOW_S:g} s while the ESCs store the range")
    keep_up(link, LOW_S)


def _accepted(link: Link, msg, timeout_s: float, what: str) -> None:
    result = command_answer(link, msg, timeout_s)
    if result is None:
        raise EscCalibrationError(f"no answer to {what} in {timeout_s:g} s: is this quadgen firmware?")
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise EscCalibrationError(f"the board refused {what}: {RESULTS.get(result, result)}")
