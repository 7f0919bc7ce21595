"""Cheaper equivalents on the instruction list, applied before either back end (the ATmega2560 has
no FPU: fdiv ~500 cycles vs fmul ~150, cosf ~1,700 vs sqrtf ~500).

- x / c (c a constant)   -> x * (1/c)          (1/c rounded once: within one ulp of x / c)
- cos(asin(y))           -> sqrt(1 - y*y)      (exact identity on asin's domain [-1, 1])
The host-compiled tests compare the result against the untouched CasADi Function.
`table_fusions` is for the fixed-point back end only (tables make other things cheap).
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



def table_fusions(prog: Program) -> Program:
    """sqrt(1 - y*y) -> sqrt1msq(y), one table over y's range (fixed point: no square, no
    normalisation of the root's argument, no run-time shift); the square and the difference are
    dropped when nothing else reads them."""
    defs = {i.out: i for i in prog.body if not isinstance(i, Output)}
    uses: dict[int, int] = {}
    for ins in prog.body:
        for a in (ins.args if isinstance(ins, Op) else (ins.arg,) if isinstance(ins, Output) else ()):
            uses[a] = uses.get(a, 0) + 1

    def op(v: int, name: str) -> Op | None:
        d = defs.get(v)
        return d if isinstance(d, Op) and d.op == name else None

    dead: set[int] = set()
    body: list[Instr] = []
    for ins in prog.body:
        diff = op(ins.args[0], "sub") if isinstance(ins, Op) and ins.op == "sqrt" else None
        one = defs.get(diff.args[0]) if diff else None
        sq = op(diff.args[1], "sq") if diff else None
        if isinstance(one, Const) and one.value == 1.0 and sq is not None:
            ins = Op(ins.out, "sqrt1msq", sq.args)
            if uses[diff.out] == 1:
                dead.add(diff.out)
                if uses[sq.out] == 1:
                    dead.add(sq.out)
        body.append(ins)
    return replace(prog, body=tuple(i for i in body if isinstance(i, Output) or i.out not in dead))
