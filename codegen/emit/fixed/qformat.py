"""Q formats and the error terms of integer arithmetic (shared by the fixed-point analysis and emitter).

Every signal is an int32 `raw` with `frac` fractional bits (value = raw * 2^-frac), chosen so that
|value| * 2^frac < 2^30: one bit of headroom for any add of two aligned signals. Multiplications
use the top 16 bits of each operand (int16 x int16 -> int32), so no 64-bit arithmetic is needed.
"""
from __future__ import annotations

import math

from quadgen.errors import EmitError

HEADROOM_BITS = 30          # |raw| < 2^30
MARGIN = 1.0 + 2.0 ** -6    # ranges are widened by this before choosing a format
OPERAND_SHIFT = 15          # int16 operand = raw >> 15 (|operand| < 2^15)
SHORT_HEADROOM_BITS = 14    # an int16 signal (FixedEmitter's `narrow` set): |raw| < 2^14, so that the
                            # sum of two aligned ones still fits int16 (and AVR's 16-bit int)


class Short(str):
    """A C expression whose value is an int16 raw (shifts on it are 16-bit: QG_ASR16 / QG_SHL16).
    Any other string is an int32 expression; formatting a Short into a larger one gives a plain
    str, which is right: C promotes the int16 value exactly."""


def frac_bits(magnitude: float, limit_bits: int = HEADROOM_BITS) -> int:
    """Largest f with magnitude * MARGIN * 2^f < 2^limit_bits."""
    m = abs(magnitude) * MARGIN
    if m == 0.0:
        return limit_bits - 1
    if not math.isfinite(m):
        raise EmitError(f"range analysis produced a non-finite bound ({magnitude})")
    f = math.floor(limit_bits - math.log2(m))
    while m * 2.0 ** f >= 2.0 ** limit_bits:
        f -= 1
    return f


def lsb(frac: int) -> float:
    return 2.0 ** -frac


def fits(magnitude: float, frac: int, bits: int = 31) -> bool:
    """|value| <= magnitude is representable as a signed `bits+1`-bit raw at `frac`."""
    return magnitude * 2.0 ** frac < 2.0 ** bits


def shift(expr: str, f_from: int, f_to: int, asr: str = "qg_asr", shl: str = "QG_SHL") -> tuple[str, float]:
    """`expr` (raw at f_from) re-expressed at f_to, and the truncation error bound it adds."""
    if f_to == f_from:
        return expr, 0.0
    if f_to < f_from:
        return f"{asr}({expr}, {f_from - f_to})", lsb(f_to)
    return f"{shl}({expr}, {f_to - f_from})", 0.0


def shift16(expr: str, f_from: int, f_to: int) -> tuple[Short, float]:
    """`shift` of an int16 expression, in 16 bits (the result's raw must fit: the caller's format)."""
    out, t = shift(expr, f_from, f_to, "QG_ASR16", "QG_SHL16")
    return Short(out), t


def short_frac(mag: float, err: float, frac: int) -> int:
    """The format of an int16 signal of |value| <= mag with error err, computed at frac."""
    return frac_bits(mag + err + lsb(frac), SHORT_HEADROOM_BITS)


def narrow(expr: str, f_from: int, f_to: int) -> tuple[Short, float]:
    """An int32 (or int16) expression at f_from as an int16 raw at f_to (which it must fit)."""
    if isinstance(expr, Short):
        return shift16(expr, f_from, f_to)
    if f_from - f_to == OPERAND_SHIFT:
        return Short(f"QG_HI15({expr})"), lsb(f_to)
    wide, t = shift(expr, f_from, f_to)
    return Short(f"(int16_t){wide}"), t


def const_raw(value: float, frac: int, bits: int) -> tuple[int, float]:
    """round(value * 2^frac) as a `bits`-wide integer, and its representation error."""
    raw = int(round(value * 2.0 ** frac))
    if abs(raw) >= 2 ** (bits - 1):
        raise EmitError(f"constant {value!r} does not fit int{bits}_t at {frac} fractional bits")
    return raw, abs(value - raw * 2.0 ** -frac)


def int16_const(value: float) -> tuple[int, int, float]:
    """(raw16, frac, error) with the most fractional bits that keep |raw16| < 2^15."""
    frac = frac_bits(value, 15) if value != 0.0 else 0
    raw, err = const_raw(value, frac, 16)
    return raw, frac, err
