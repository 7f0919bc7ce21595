"""How the IMU chip is mounted on the frame: ArduPilot's board rotations (AHRS_ORIENTATION,
libraries/AP_Math/rotations.h), named in lower case.

A rotation "roll_A_pitch_B_yaw_C" turns the board first A degrees about the forward axis, then B
about the right axis, then C about the down axis, in ArduPilot's body frame (x forward, y right,
z down: a positive yaw turns it clockwise seen from above): a vector in the chip's axes becomes
R v = Rz(C) Ry(B) Rx(A) v in the body's. "none" is the chip with its X axis toward the front, its
Y axis to the left and its components up, the model's body frame (x forward, y left, z up); the
same physical rotation in those axes is F R F with F = diag(1, -1, -1).

Only the rotations made of multiples of 45 degrees are offered (ArduPilot's 0..37, 39 and 40);
its 38 (roll 90, pitch 68, yaw 293) and 41 (pitch 7) are left out: their entries are not
+-1, 0, +-sqrt(1/2) and the firmware applies the rotation to the raw counts in integers.
"""
from __future__ import annotations

import math
import re

import numpy as np

# ArduPilot's enum Rotation: value -> name (ROTATION_ prefix dropped, lower case)
ROTATIONS: dict[str, int] = {
    "none": 0, "yaw_45": 1, "yaw_90": 2, "yaw_135": 3, "yaw_180": 4, "yaw_225": 5, "yaw_270": 6,
    "yaw_315": 7, "roll_180": 8, "roll_180_yaw_45": 9, "roll_180_yaw_90": 10, "roll_180_yaw_135": 11,
    "pitch_180": 12, "roll_180_yaw_225": 13, "roll_180_yaw_270": 14, "roll_180_yaw_315": 15,
    "roll_90": 16, "roll_90_yaw_45": 17, "roll_90_yaw_90": 18, "roll_90_yaw_135": 19, "roll_270": 20,
    "roll_270_yaw_45": 21, "roll_270_yaw_90": 22, "roll_270_yaw_135": 23, "pitch_90": 24,
    "pitch_270": 25, "pitch_180_yaw_90": 26, "pitch_180_yaw_270": 27, "roll_90_pitch_90": 28,
    "roll_180_pitch_90": 29, "roll_270_pitch_90": 30, "roll_90_pitch_180": 31, "roll_270_pitch_180": 32,
    "roll_90_pitch_270": 33, "roll_180_pitch_270": 34, "roll_270_pitch_270": 35,
    "roll_90_pitch_180_yaw_90": 36, "roll_90_yaw_270": 37, "pitch_315": 39, "roll_90_pitch_315": 40,
}
ROTATION_NAMES = tuple(ROTATIONS)
H = math.sqrt(0.5)
H_Q16 = 46341                      # round(sqrt(1/2) * 2^16): the firmware's 45-degree factor


def angles(name: str) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in degrees of a rotation's name."""
    if name not in ROTATIONS:
        raise KeyError(name)
    found = dict(re.findall(r"(roll|pitch|yaw)_(\d+)", name))
    return tuple(float(found.get(k, 0)) for k in ("roll", "pitch", "yaw"))  # type: ignore[return-value]


def _clean(m: np.ndarray) -> np.ndarray:
    """Entries snapped to 0, +-1, +-sqrt(1/2) (what they are; cos 90 is 6e-17 in floats)."""
    out = np.zeros_like(m)
    for v in (1.0, H):
        out[np.isclose(m, v, atol=1e-9)] = v
        out[np.isclose(m, -v, atol=1e-9)] = -v
    assert np.allclose(out, m, atol=1e-9), m
    return out


def matrix_frd(name: str) -> np.ndarray:
    """R of the rotation in ArduPilot's axes (x forward, y right, z down): v_body = R v_chip."""
    r, p, y = (math.radians(a) for a in angles(name))
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return _clean(rz @ ry @ rx)


def matrix(name: str) -> np.ndarray:
    """The same rotation in the model's body axes (x forward, y left, z up): v_body = R v_chip."""
    f = np.diag([1.0, -1.0, -1.0])
    return _clean(f @ matrix_frd(name) @ f)


def _row_expression(row: np.ndarray) -> str:
    """One body axis as C on the chip's int32 counts x, y, z: the +-1 terms added, the +-sqrt(1/2)
    ones summed first and scaled once (QG_IMU_H: * H_Q16 >> 16, rounded)."""
    ones, halves = [], []
    for c, v in zip(row, "xyz"):
        if c == 1.0:
            ones.append(f"+ ({v})")
        elif c == -1.0:
            ones.append(f"- ({v})")
        elif c == H:
            halves.append(f"+ ({v})")
        elif c == -H:
            halves.append(f"- ({v})")
    terms = ones + ([f"+ QG_IMU_H({' '.join(halves)})"] if halves else [])
    return " ".join(terms).removeprefix("+ ")


def c_macros(name: str) -> list[tuple[str, str]]:
    """qg_params.h's view of the mounting: the ArduPilot number and the body axes as expressions
    of the chip's (qg_imu.c applies them to the raw counts of every sample)."""
    m = matrix(name)
    out = [("QG_IMU_ROTATION", str(ROTATIONS[name]))]
    out += [(f"QG_IMU_BODY_{axis}(x, y, z)", f"({_row_expression(m[i])})") for i, axis in enumerate("XYZ")]
    return out
