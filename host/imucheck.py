"""IMU check: the board's ATTITUDE as MAVLink states it (roll, pitch, yaw about the body's FRD
axes, x forward, y right, z down, Z-Y-X Euler angles as aircraft use them: right side down is
positive roll, nose up positive pitch, a clockwise turn seen from above a positive yaw rate) and
a pose asked of the user judged on it: the one quantity it moves reaches +threshold while the
others stay within half of it (PASS); the wrong sign or another axis beyond threshold, or
nothing within the time, FAIL. A chip mounted other than [imu] rotation says shows as FAIL."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from quadgen.host.runlog import Link


@dataclass(frozen=True)
class Pose:
    name: str
    words: str           # what the user does
    field: str           # the ATTITUDE field it moves, positive
    others: tuple[str, ...]
    threshold: float     # deg, or deg/s for a rate


ANGLES = ("roll", "pitch")
RATES = ("rollspeed", "pitchspeed", "yawspeed")
POSES = {p.name: p for p in (
    Pose("nose-up", "tilt the nose up (front of the frame up)", "pitch", ("roll",), 15.0),
    Pose("right-down", "tilt the right side down", "roll", ("pitch",), 15.0),
    Pose("yaw-cw", "turn the frame clockwise seen from above, level", "yawspeed", ("rollspeed", "pitchspeed"), 20.0),
)}
EXPECT = "nose up: pitch +; right side down: roll +; clockwise turn (from above): yaw rate +"


def degrees(msg) -> dict[str, float]:
    """ATTITUDE's fields in degrees (or deg/s)."""
    return {k: math.degrees(getattr(msg, k)) for k in ("roll", "pitch", "yaw", *RATES)}


def line(d: dict[str, float]) -> str:
    return (f"roll {d['roll']:+6.1f}  pitch {d['pitch']:+6.1f}  yaw {d['yaw']:+6.1f} deg   "
            f"rates {d['rollspeed']:+6.1f} {d['pitchspeed']:+6.1f} {d['yawspeed']:+6.1f} deg/s")


def judge(pose: Pose, d: dict[str, float]) -> str | None:
    """'PASS', a FAIL reason, or None (not yet decided) for one ATTITUDE in degrees."""
    v, t = d[pose.field], pose.threshold
    wrong = [k for k in pose.others if abs(d[k]) >= t]
    if wrong:
        return f"{wrong[0]} moved ({d[wrong[0]]:+.1f}) instead of {pose.field}: the chip is turned; check [imu] rotation"
    if v <= -t:
        return f"{pose.field} went negative ({v:+.1f}): reversed; check [imu] rotation"
    if v >= t and all(abs(d[k]) < t / 2 for k in pose.others):
        return "PASS"
    return None


def watch(link: Link, seconds: float, pose: Pose | None = None, say=print, every_s: float = 0.2) -> str | None:
    """Print the view every every_s for `seconds`; with a pose, until it is judged (returns
    'PASS' or the FAIL reason; None: no ATTITUDE came)."""
    shown, seen, last = 0.0, False, None
    for msg in link.messages(seconds):
        if msg.get_type() != "ATTITUDE":
            continue
        seen, d = True, degrees(msg)
        if time.monotonic() - shown >= every_s:
            say(line(d))
            shown = time.monotonic()
        if pose is not None:
            last = judge(pose, d)
            if last is not None:
                return last
    if pose is not None and seen:
        return f"{pose.field} did not reach +{pose.threshold:g} in {seconds:g} s: hold the pose further, or check the mounting"
    return "viewed" if seen else None
