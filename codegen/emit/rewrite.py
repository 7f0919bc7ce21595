"""Cheaper equivalents on the instruction list, applied before either back end (the ATmega2560 has
no FPU: fdiv ~500 cycles vs fmul ~150, cosf ~1,700 vs sqrtf ~500).

- x / c (c a constant)   -> x * (1/c)          (1/c rounded once: within one ulp of x / c)
- cos(asin(y))           -> sqrt(1 - y*y)      (exact identity on asin's domain [-1, 1])
The host-compiled tests compare the result against the untouched CasADi Function.
"""
from __future__ import annotations

from dataclasses import replace

from .walk import Const, Instr, Op, Output, Program


def strength_reduce(prog: Program) -> Program:
    defs: dict[int, Instr] = {}
    body: list[Instr] = []
    fresh = max((i.out for i in prog.body if not isinstance(i, Output)), default=-1) + 1

    def new(instr_factory) -> int:
        nonlocal fresh
        instr = instr_factory(fresh)
        fresh += 1
        body.append(instr)
        defs[instr.out] = instr
        return instr.out

    for ins in prog.body:
        if isinstance(ins, Op) and ins.op == "div" and isinstance(defs.get(ins.args[1]), Const) \
                and defs[ins.args[1]].value != 0.0:
            inv = new(lambda k: Const(k, 1.0 / defs[ins.args[1]].value))
            ins = Op(ins.out, "mul", (ins.args[0], inv))
        elif isinstance(ins, Op) and ins.op == "cos" and isinstance(defs.get(ins.args[0]), Op) \
                and defs[ins.args[0]].op == "asin":
            y = defs[ins.args[0]].args[0]
            one = new(lambda k: Const(k, 1.0))
            ysq = new(lambda k: Op(k, "sq", (y,)))
            diff = new(lambda k: Op(k, "sub", (one, ysq)))
            ins = Op(ins.out, "sqrt", (diff,))
        body.append(ins)
        if not isinstance(ins, Output):
            defs[ins.out] = ins
    return replace(prog, body=tuple(body))

