"""Interval arithmetic over a Program: an enclosure [lo, hi] of every signal for inputs in a box."""
from __future__ import annotations

import math

import numpy as np

from quadgen.errors import EmitError

from quadgen.codegen.emit.walk import Const, Input, Op, Output, Program

Interval = tuple[float, float]


def _hull(*xs: float) -> Interval:
    return min(xs), max(xs)


def _trig(fn, lo: float, hi: float) -> Interval:
    """Range of sin or cos on [lo, hi]: end points plus the extrema inside."""
    if hi - lo >= 2 * math.pi:
        return -1.0, 1.0
    vals = [fn(lo), fn(hi)]
    phase = 0.0 if fn is math.cos else math.pi / 2  # extrema of fn at phase + k pi
    k = math.ceil((lo - phase) / math.pi)
    while phase + k * math.pi <= hi:
        vals.append(fn(phase + k * math.pi))
        k += 1
    return min(vals), max(vals)


def op_range(op: str, a: Interval, b: Interval | None, where: str) -> Interval:
    (al, ah) = a
    if op == "add":
        return al + b[0], ah + b[1]
    if op == "sub":
        return al - b[1], ah - b[0]
    if op == "mul":
        return _hull(al * b[0], al * b[1], ah * b[0], ah * b[1])
    if op == "div":
        if b[0] <= 0.0 <= b[1]:
            raise EmitError(f"{where}: the range analysis cannot exclude division by zero "
                            f"(denominator in [{b[0]:.6g}, {b[1]:.6g}])")
        return _hull(al / b[0], al / b[1], ah / b[0], ah / b[1])
    if op == "neg":
        return -ah, -al
    if op == "twice":
        return 2 * al, 2 * ah
    if op == "sq":
        return (0.0 if al <= 0.0 <= ah else min(al * al, ah * ah)), max(al * al, ah * ah)
    if op == "fmin":
        return min(al, b[0]), min(ah, b[1])
    if op == "fmax":
        return max(al, b[0]), max(ah, b[1])
    if op == "fabs":
        return (0.0 if al <= 0.0 <= ah else min(abs(al), abs(ah))), max(abs(al), abs(ah))
    if op == "sqrt":
        if al < 0.0:
            raise EmitError(f"{where}: the range analysis cannot exclude sqrt of a negative number ([{al:.6g}, {ah:.6g}])")
        return math.sqrt(al), math.sqrt(ah)
    if op == "sin":
        return _trig(math.sin, al, ah)
    if op == "cos":
        return _trig(math.cos, al, ah)
    if op == "asin":
        if al < -1.0 or ah > 1.0:
            raise EmitError(f"{where}: asin argument may leave [-1, 1] ([{al:.6g}, {ah:.6g}])")
        return math.asin(al), math.asin(ah)
    if op == "sqrt1msq":  # sqrt(1 - a^2)
        if al < -1.0 or ah > 1.0:
            raise EmitError(f"{where}: sqrt(1 - y^2) argument may leave [-1, 1] ([{al:.6g}, {ah:.6g}])")
        sq_lo, sq_hi = op_range("sq", a, None, where)
        return math.sqrt(1.0 - sq_hi), math.sqrt(1.0 - sq_lo)
    if op in ("sec", "rsqrt", "rsqrt1msq"):  # 1/cos, 1/sqrt, 1/sqrt(1 - y^2): the reciprocal of that range
        return op_range("inv", op_range({"sec": "cos", "rsqrt": "sqrt", "rsqrt1msq": "sqrt1msq"}[op], a, None, where),
                        None, where)
    if op == "assign":
        return a
    if op == "inv":
        return op_range("div", (1.0, 1.0), a, where)
    if op in ("sign", "lt", "le", "eq", "ne", "not", "and", "or"):
        return (-1.0 if op == "sign" else 0.0), 1.0
    if op == "if_else_zero":
        return min(0.0, b[0]), max(0.0, b[1])
    raise EmitError(f"{where}: the fixed-point back end does not support {op!r}")


def ranges(prog: Program, inputs: list[tuple[np.ndarray, np.ndarray]]) -> dict[int, Interval]:
    """{value: interval} for `inputs[port] = (lo, hi)` vectors."""
    out: dict[int, Interval] = {}
    for ins in prog.body:
        where = f"{prog.name} v{getattr(ins, 'out', '')}"
        if isinstance(ins, Input):
            lo, hi = inputs[ins.port]
            out[ins.out] = (float(lo[ins.elem]), float(hi[ins.elem]))
        elif isinstance(ins, Const):
            out[ins.out] = (ins.value, ins.value)
        elif isinstance(ins, Op):
            a = out[ins.args[0]]
            b = out[ins.args[1]] if len(ins.args) > 1 else None
            out[ins.out] = op_range(ins.op, a, b, where)
        elif isinstance(ins, Output):
            continue
    return out
