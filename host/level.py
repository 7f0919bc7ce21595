"""Level calibration of a board on its rig: ask the firmware to measure its accelerometer offset
(MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2), read the result, and write it into a config file as
`[estimator] acc_offset` so that the next `quadgen build --params FILE` bakes it in.

The firmware applies the offset at once, answers with COMMAND_ACK, three NAMED_VALUE_FLOAT
acc_off_x/y/z (m/s^2) and a STATUSTEXT, and stores it in its EEPROM (a STATUSTEXT once written),
which every later boot applies over the config's acc_offset; MAV_CMD_PREFLIGHT_STORAGE with
param1 = 2 erases it (`erase_level`). See docs/telemetry.md."""
from __future__ import annotations

import itertools
import math
import re
import time

from pymavlink.dialects.v20 import common as mavlink

from quadgen.errors import QuadgenError
from quadgen.host.bringup import armed, command_answer
from quadgen.host.runlog import Link

NAMES = ("acc_off_x", "acc_off_y", "acc_off_z")
LEVEL_DONE_TEXT = "level calibrated"                   # the firmware's texts (qg_schedule.c)
STORED_TEXT = "level: acc_offset stored in EEPROM"
ERASED_TEXT = "level: EEPROM record erased"


class LevelError(QuadgenError):
    pass


def level_command() -> mavlink.MAVLink_command_long_message:
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_PREFLIGHT_CALIBRATION, 0,
                                                0, 0, 0, 0, 2, 0, 0)


def erase_command() -> mavlink.MAVLink_command_long_message:
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_PREFLIGHT_STORAGE, 0,
                                                2, 0, 0, 0, 0, 0, 0)


def measure_level(link: Link, timeout_s: float = 5.0) -> tuple[float, float, float]:
    """Send the command and wait (bounded) for the three offsets; the board must be disarmed,
    calibrated, still and level. The values are the ones just before the "level calibrated"
    text (a board whose EEPROM holds a record also sends its stored values after its boot).

    Opening the port has just reset a MEGA, so its gyro calibration (~1 s after its boot) may
    still run: a refusal from a disarmed board is asked again (bringup.command_answer) within
    timeout_s, which bounds the answer and the measurement together."""
    deadline = time.monotonic() + timeout_s
    seen: list = []
    result = command_answer(link, level_command(), timeout_s, seen=seen)
    if result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
        if armed(seen):
            raise LevelError("the board refused the level calibration: it is armed; disarm, try again")
        raise LevelError(f"the board kept refusing the level calibration for {timeout_s:g} s (its gyro "
                         "calibration not finished: keep the rig still): try again")
    if result not in (None, mavlink.MAV_RESULT_ACCEPTED):
        raise LevelError(f"the board refused the level calibration (result {result}): is this quadgen firmware?")
    got: dict[str, float] = {}
    for m in itertools.chain(seen, link.messages(deadline - time.monotonic())):
        kind = m.get_type()
        if kind == "STATUSTEXT" and m.text.startswith("level calibration:"):
            raise LevelError(f"the board says \"{m.text}\": keep the rig level and still, try again")
        if kind == "NAMED_VALUE_FLOAT" and m.name in NAMES:
            got[m.name] = float(m.value)
        if kind == "STATUSTEXT" and m.text.startswith(LEVEL_DONE_TEXT) and len(got) == 3:
            return tuple(got[n] for n in NAMES)  # type: ignore[return-value]
    raise LevelError(f"no level calibration result from the board in {timeout_s:g} s "
                     f"(got {sorted(got) or 'nothing'}): is this quadgen firmware?")


def wait_stored(link: Link, timeout_s: float = 2.0) -> bool:
    """After measure_level: True once the board says the offset is in its EEPROM (a write of
    ~40 ms on the chip); False if it does not say so in time (firmware without the EEPROM record)."""
    return any(m.get_type() == "STATUSTEXT" and m.text == STORED_TEXT for m in link.messages(timeout_s))


def erase_level(link: Link, timeout_s: float = 3.0) -> None:
    """MAV_CMD_PREFLIGHT_STORAGE, param1 = 2: the board erases its stored offset (the config's
    acc_offset applies from its next reset). Waits (bounded, bringup.command_answer) for the
    COMMAND_ACK and the text that the erase is written; refused while armed."""
    deadline = time.monotonic() + timeout_s
    seen: list = []
    result = command_answer(link, erase_command(), timeout_s, seen=seen)
    if result is not None and result != mavlink.MAV_RESULT_ACCEPTED:
        raise LevelError(f"the board refused to erase its stored level calibration (result {result}: "
                         "armed, or a firmware without it): disarm, try again")
    if result is not None:
        ack = max(i for i, m in enumerate(seen)          # the text comes after the answer
                  if m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_PREFLIGHT_STORAGE)
        for m in itertools.chain(seen[ack + 1:], link.messages(deadline - time.monotonic())):
            if m.get_type() == "STATUSTEXT" and m.text.startswith(ERASED_TEXT):
                return
    raise LevelError(f"the board did not {'finish the erase' if result is not None else 'answer the erase command'} "
                     f"in {timeout_s:g} s: is this quadgen firmware with the EEPROM record?")


def with_acc_offset(toml_text: str, offset) -> str:
    """The config text with [estimator] acc_offset set (the line replaced, or added to the section,
    or the section appended); comments and everything else kept."""
    if not all(math.isfinite(v) for v in offset):
        raise LevelError(f"acc_offset {offset} is not finite")
    line = "acc_offset = [" + ", ".join(f"{v:.4f}" for v in offset) + "]"
    sections = list(re.finditer(r"(?m)^\[([^\]]+)\][^\n]*$", toml_text))
    for k, sec in enumerate(sections):
        if sec.group(1).strip() != "estimator":
            continue
        end = sections[k + 1].start() if k + 1 < len(sections) else len(toml_text)
        body = toml_text[sec.end():end]
        new, n = re.subn(r"(?m)^acc_offset\s*=\s*\[[^\]]*\]", line, body, count=1)
        if n == 0:
            new = "\n" + line + body
        return toml_text[:sec.end()] + new + toml_text[end:]
    sep = "" if toml_text.endswith("\n") or not toml_text else "\n"
    return toml_text + sep + "\n[estimator]\n" + line + "\n"
