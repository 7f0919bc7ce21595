"""Interpolated tables (sin, cos, 1/cos, asin, 1/x, sqrt, 1/sqrt, sqrt(1 - y^2), 1/sqrt(1 - y^2))
over an analysed input range.

A table covers [lo, lo + span), span = 2^n input LSBs (so the cell index and the 16-bit fraction
inside the cell are the two halves of one shift of x - lo), with 2^bits cells and int32 entries
whose format is chosen so that consecutive entries differ by less than 2^15: the interpolation
is one 16 x 16 multiply of that difference whose high half is the correction, no shift. Beyond the
analysed hi the entries continue f linearly (C1), so every cell that meets [lo, hi] interpolates
a function whose |f''| is bounded by max |f''| on [lo, hi]. Stated error bound: h^2/8 max|f''|
+ entry rounding + the interpolation multiply's truncation + the 2^-16-cell fraction truncation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from quadgen.codegen.emit.fixed.qformat import frac_bits

FUNCS = {
    # name: (f, f', |f''|) as numpy callables
    "sin": (np.sin, np.cos, lambda x: np.abs(np.sin(x))),
    "cos": (np.cos, lambda x: -np.sin(x), lambda x: np.abs(np.cos(x))),
    "asin": (np.arcsin, lambda x: 1.0 / np.sqrt(1.0 - x * x), lambda x: np.abs(x) / (1.0 - x * x) ** 1.5),
    "recip": (lambda x: 1.0 / x, lambda x: -1.0 / (x * x), lambda x: 2.0 / np.abs(x) ** 3),
    "qsin": (lambda r: np.sin(np.pi / 2 * r), lambda r: np.pi / 2 * np.cos(np.pi / 2 * r),
             lambda r: (np.pi / 2) ** 2 * np.abs(np.sin(np.pi / 2 * r))),  # quarter wave, r in [0, 1]
    "sqrt": (np.sqrt, lambda x: 0.5 / np.sqrt(x), lambda x: 0.25 * x ** -1.5),
    "sqrt1msq": (lambda y: np.sqrt(1.0 - y * y), lambda y: -y / np.sqrt(1.0 - y * y),
                 lambda y: (1.0 - y * y) ** -1.5),  # sqrt(1 - y^2), y inside (-1, 1)
    # the reciprocal forms (rewrite.reciprocal_fusions): 1/cos x for |x| < pi/2, 1/sqrt x, 1/sqrt(1 - y^2)
    "sec": (lambda x: 1.0 / np.cos(x), lambda x: np.sin(x) / np.cos(x) ** 2,
            lambda x: (2.0 - np.cos(x) ** 2) / np.abs(np.cos(x)) ** 3),
    "rsqrt": (lambda x: x ** -0.5, lambda x: -0.5 * x ** -1.5, lambda x: 0.75 * x ** -2.5),
    "rsqrt1msq": (lambda y: (1.0 - y * y) ** -0.5, lambda y: y * (1.0 - y * y) ** -1.5,
                  lambda y: (1.0 + 2.0 * y * y) * (1.0 - y * y) ** -2.5),
}
MIN_BITS, MAX_BITS = 4, 12
DENSE = 8193


@dataclass(frozen=True)
class Table:
    func: str
    lo: float
    hi: float            # analysed range end (the table spans further)
    in_frac: int         # input signal's fractional bits
    span_bits: int       # table spans 2^span_bits input LSBs
    bits: int            # 2^bits cells
    frac: int            # entries' fractional bits (int32)
    entries: tuple[int, ...]
    method_error: float  # absolute, everything but the input's own error
    slope: float         # max |f'| on [lo, hi]
    fmax: float

    @property
    def cells(self) -> int:
        return 1 << self.bits

    @property
    def step(self) -> float:
        return 2.0 ** (self.span_bits - self.in_frac) / self.cells


def _max_on(fn, lo: float, hi: float) -> float:
    return float(np.max(fn(np.linspace(lo, hi, DENSE))))


def max_abs(func: str, lo: float, hi: float) -> float:
    """max |f| on [lo, hi] (a table's fmax)."""
    f = FUNCS[func][0]
    return _max_on(lambda x: np.abs(f(x)), lo, hi)


def span_bits(lo: float, hi: float, in_frac: int) -> int:
    """n of the table over [lo, hi]: it spans 2^n input LSBs from lo."""
    return max(MIN_BITS, math.ceil(math.log2(max((hi - lo) * 2.0 ** in_frac, 2.0))))


@lru_cache(maxsize=4096)
def make_table(func: str, lo: float, hi: float, in_frac: int, target: float, max_bits: int = MAX_BITS) -> Table:
    """The smallest table of at most 2^max_bits cells whose method error is below `target` (else the largest).
    Memoised (a Table is immutable): the analysis emits each function hundreds of times and asks for
    the same tables each time (uncached, building them was ~87 % of its time)."""
    f, d1, d2 = FUNCS[func]
    n = span_bits(lo, hi, in_frac)
    curv = _max_on(d2, lo, hi)
    slope = _max_on(lambda x: np.abs(d1(x)), lo, hi)
    fmax = max_abs(func, lo, hi)
    top = frac_bits(fmax + slope * 2.0 ** (n - in_frac), 30)
    for bits in range(MIN_BITS, min(max_bits, n) + 1):
        h = 2.0 ** (n - in_frac) / (1 << bits)
        grid = lo + h * np.arange((1 << bits) + 1)
        inside = np.minimum(grid, hi)
        values = f(inside) + d1(np.full_like(grid, hi)) * (grid - inside)  # C1 linear continuation beyond hi
        frac = top
        while True:  # the finest format whose entry differences fit the int16 of a cell
            entries = tuple(int(round(v)) for v in values * 2.0 ** frac)
            if max(abs(b - a) for a, b in zip(entries, entries[1:])) < 2 ** 15:
                break
            frac -= 1
        err = (h * h / 8.0 * curv + 2.0 ** -(frac + 1) + 2.0 ** -frac + slope * h * 2.0 ** -16
               + slope * 2.0 ** -in_frac)  # the clamp of x - lo to 2^n - 1
        if err <= target:
            break
    return Table(func, float(lo), float(hi), in_frac, n, bits, frac, entries, err, slope, fmax)


def check_table(t: Table) -> float:
    """Measured worst error of the interpolated table against f on [lo, hi] (report, tests)."""
    f = FUNCS[t.func][0]
    x = np.linspace(t.lo, t.hi, 40001)
    pos = (x - t.lo) / t.step
    idx = np.minimum(pos.astype(int), t.cells - 1)
    e = np.asarray(t.entries, dtype=float) * 2.0 ** -t.frac
    approx = e[idx] + (e[idx + 1] - e[idx]) * (pos - idx)
    return float(np.max(np.abs(approx - f(x))))
