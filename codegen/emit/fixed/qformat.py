"""Q formats and the error terms of integer arithmetic (shared by the fixed-point analysis and emitter).

Every signal is an int32 `raw` with `frac` fractional bits (value = raw * 2^-frac), chosen so that
|value| * 2^frac < 2^30: one bit of headroom for any add of two aligned signals. Multiplications
use the top 16 bits of each operand (int16 x int16 -> int32), so no 64-bit arithmetic is needed.
"""
from __future__ import annotations

import math

from quadgen.errors import EmitError

from quadgen.codegen.emit.fixed.stmt import Call, Cast, Expr, Shift, as_short

HEADROOM_BITS = 30          # |raw| < 2^30
MARGIN = 1.0 + 2.0 ** -6    # ranges are widened by this before choosing a format
OPERAND_SHIFT = 15          # int16 operand = raw >> 15 (|operand| < 2^15)
SHORT_HEADROOM_BITS = 14    # an int16 signal (FixedEmitter's `narrow` set): |raw| < 2^14, so that the
                            # sum of two aligned ones still fits int16 (and AVR's 16-bit int);
                            # its expressions are flagged `short` (stmt.Expr)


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


def shift(expr: Expr, f_from: int, f_to: int, bits: int = 32) -> tuple[Expr, float]:
    """`expr` (raw at f_from) re-expressed at f_to (a `bits`-wide shift), and the truncation error
    bound it adds."""
    if f_to == f_from:
        return expr, 0.0
    kind = "asr" if f_to < f_from else "shl"
    if bits == 16:
        kind += "16"
    return Shift(kind, expr, abs(f_from - f_to), short=bits == 16), lsb(f_to) if f_to < f_from else 0.0


def shift16(expr: Expr, f_from: int, f_to: int) -> tuple[Expr, float]:
    """`shift` of an int16 expression, in 16 bits (the result's raw must fit: the caller's format)."""
    out, t = shift(expr, f_from, f_to, 16)
    return as_short(out), t


def short_frac(mag: float, err: float, frac: int) -> int:
    """The format of an int16 signal of |value| <= mag with error err, computed at frac."""
    return frac_bits(mag + err + lsb(frac), SHORT_HEADROOM_BITS)


def narrow(expr: Expr, f_from: int, f_to: int) -> tuple[Expr, float]:
    """An int32 (or int16) expression at f_from as an int16 raw at f_to (which it must fit)."""
    if expr.short:
        return shift16(expr, f_from, f_to)
    if f_from - f_to == OPERAND_SHIFT:
        return Call("QG_HI15", (expr,), short=True), lsb(f_to)
    wide, t = shift(expr, f_from, f_to)
    return Cast("int16_t", wide, short=True), t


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
