"""argparse types of the subcommands' numeric options.

A bad number (not a number, nan, inf, out of range) is refused by the parser with the option's name
and the range it takes, exit code 2, before anything is built, opened or written. The library
functions behind the commands keep their own checks for callers from Python.
"""
from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from quadgen.codegen.model.params import CTRL_RATE_RANGE_HZ
from quadgen.codegen.build.platform import BENCH_TRAVEL_DEG


def _plain(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def number(low: float, high: float, *, kind: type = float, low_open: bool = True,
           what: str = "a number") -> Callable[[str], float]:
    """A parser of `kind` values in (low, high] (or [low, high] when not low_open), finite."""
    span = f"{'(' if low_open else '['}{_plain(low)}, {_plain(high)}]"

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            value = None
        inside = value is not None and math.isfinite(value) and (low < value if low_open else low <= value) \
            and value <= high
        if not inside:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what} in {span}: give one in that range")
        return value

    return parse


# Waits for a board or a tool: a positive number of real seconds, up to an hour.
WAIT_SECONDS = number(0, 3600, what="a wait in seconds")
# A flight or a recording: a positive number of simulated (or recorded) seconds, up to a day.
FLIGHT_SECONDS = number(0, 86400, what="a length in seconds")
# The controller's rate, in the range the config loader takes (the plant integrates at 100 us;
# below 100 Hz the simulator's unrolled build runs for minutes).
CTRL_RATE_HZ = number(*CTRL_RATE_RANGE_HZ, low_open=False, what="a rate in Hz")
# The serial link: the USB-serial bridges of MEGA boards run up to 2 Mbaud.
BAUD = number(300, 2_000_000, kind=int, low_open=False, what="a baud rate")
# A step on the test rig, either way, within its travel.
STEP_DEGREES = number(-BENCH_TRAVEL_DEG, BENCH_TRAVEL_DEG, low_open=False, what="an amplitude in degrees")
# Seconds of a profile's phase (0 allowed where the phase may be left out).
PHASE_SECONDS = number(0, 3600, what="a time in seconds")
PHASE_SECONDS_OR_0 = number(0, 3600, low_open=False, what="a time in seconds")


def count(high: int, what: str = "a count") -> Callable[[str], int]:
    """A parser of whole numbers in [1, high]."""
    return number(1, high, kind=int, low_open=False, what=what)


def rotation(text: str) -> str:
    """An IMU mounting: one of ArduPilot's board rotations in lower case ([imu] rotation's names)."""
    from quadgen.codegen.model.params import imu_rotation
    from quadgen.errors import ConfigError
    try:
        return imu_rotation("rotation", text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("rotation: ")) from None
