"""What may be put into C: identifiers checked, constants finite and printed to round-trip."""
from __future__ import annotations

import math
import re

import numpy as np

from quadgen.errors import EmitError

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline "
    "int long register restrict return short signed sizeof static struct switch typedef union unsigned "
    "void volatile while _Bool _Complex _Imaginary".split()
)


def c_identifier(name: str, what: str = "identifier") -> str:
    """`name` if it is a valid, non-reserved C identifier; else EmitError."""
    if not isinstance(name, str) or not _IDENT.match(name) or name in _KEYWORDS:
        raise EmitError(f"{what} {name!r} is not a valid C identifier (letters, digits, _; not starting with a digit; not a keyword)")
    return name


def finite(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise EmitError(f"{what} is {value}: refusing to emit a non-finite constant (check the config's parameters and gains)")
    return value


def float_literal(value: float, what: str = "constant") -> str:
    """A C float literal with the shortest digits that round-trip to the same float32 value."""
    value = finite(value, what)
    if abs(value) > float(np.finfo(np.float32).max):
        raise EmitError(f"{what} is {value!r}, which overflows float32: refusing to emit it")
    f32 = np.float32(value)
    text = np.format_float_scientific(f32, unique=True, trim="0") if f32 != 0 and (abs(f32) >= 1e7 or abs(f32) < 1e-4) \
        else np.format_float_positional(f32, unique=True, trim="0")
    assert np.float32(text) == f32
    return f"{text}f"


def int_literal(value: int, bits: int) -> str:
    """A C integer literal of a signed `bits`-wide value (INT32_MIN spelled safely)."""
    lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    if not lo <= value <= hi:
        raise EmitError(f"integer constant {value} does not fit int{bits}_t")
    suffix = "L" if bits > 16 else ""
    suffix = "LL" if bits > 32 else suffix
    if value == lo:
        return f"(-{hi}{suffix} - 1)"
    return f"{value}{suffix}"
