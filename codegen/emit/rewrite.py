"""Cheaper equivalents on the instruction list, applied before either back end (the ATmega2560 has
no FPU: fdiv ~500 cycles vs fmul ~150, cosf ~1,700 vs sqrtf ~500).

- x / c (c a constant)   -> x * (1/c)          (1/c rounded once: within one ulp of x / c)
- cos(asin(y))           -> sqrt(1 - y*y)      (exact identity on asin's domain [-1, 1])
The host-compiled tests compare the result against the untouched CasADi Function.
`table_fusions` and `reciprocal_fusions` (a / b -> a * (1/b) with 1/b in a form that needs no
reciprocal: 1/sqrt, 1/cos, ...) are for the fixed-point back end only (tables make other things
cheap).
"""
from __future__ import annotations

import math
from dataclasses import replace

from quadgen.errors import EmitError

from quadgen.codegen.emit.walk import Const, Instr, Op, Output, Program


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


# reciprocal forms: b's op -> the op of 1/b on the same argument
_RECIPROCAL_OPS = {"sqrt": "rsqrt", "sqrt1msq": "rsqrt1msq", "cos": "sec"}
SEC_MARGIN = 0.05  # sec x only where |x| stays this far (rad) inside pi/2 on x's range


def reciprocal_fusions(prog: Program, inputs: list[tuple]) -> Program:
    """a / b -> a * R(b) and 1/b -> R(b) where R(b), the reciprocal of b, has an exact form that
    needs no reciprocal of b at run time (fixed point: no normalisation of b, no reciprocal table,
    no variable shift; measured ~100 cycles a division on the AVR), from
        R(k) = 1/k     R(sqrt s) = rsqrt(s)     R(sqrt1msq y) = rsqrt1msq(y)     R(p q) = R(p) R(q)
        R(2x) = R(x) / 2     R(-x) = -R(x)
        R(cos x) = sec(x), |x| < pi/2 on x's range     R(fmax(x, k)) = fmin(R(x), 1/k), x, k > 0
    (`inputs`: the ranges per port the checks use, as ranges.ranges takes them). A b without such
    a form keeps its division; what the rewrite leaves unread is dropped. Fixed point only."""
    from quadgen.codegen.emit.ranges import ranges

    try:
        rng = ranges(prog, inputs)
    except EmitError:
        return prog  # a range the emitter refuses (with this message) anyway
    defs = {i.out: i for i in prog.body if not isinstance(i, Output)}
    fresh = max(defs, default=-1) + 1
    body: list[Instr] = []
    made: dict[tuple, int] = {}  # each new form once

    def has_form(v: int) -> bool:
        d = defs[v]
        if isinstance(d, Const):
            return d.value != 0.0
        if not isinstance(d, Op):
            return False
        if d.op == "sqrt":
            return rng[d.args[0]][0] > 0.0
        if d.op == "sqrt1msq":
            return max(abs(x) for x in rng[d.args[0]]) < 1.0
        if d.op == "cos":
            return max(abs(x) for x in rng[d.args[0]]) < math.pi / 2 - SEC_MARGIN
        if d.op == "mul":
            return all(has_form(a) for a in d.args)
        if d.op in ("twice", "neg"):
            return has_form(d.args[0])
        if d.op == "fmax":
            x, k = d.args if isinstance(defs[d.args[1]], Const) else d.args[::-1]
            return isinstance(defs[k], Const) and defs[k].value > 0.0 and rng[x][0] > 0.0 and has_form(x)
        return False

    def new(key: tuple, factory) -> int:
        nonlocal fresh
        if key not in made:
            body.append(factory(fresh))
            made[key] = fresh
            fresh += 1
        return made[key]

    def form(v: int) -> int:
        d = defs[v]
        if isinstance(d, Const):
            return new(("const", 1.0 / d.value), lambda k: Const(k, 1.0 / d.value))
        if d.op in _RECIPROCAL_OPS:
            op = _RECIPROCAL_OPS[d.op]
            return new((op, d.args), lambda k: Op(k, op, d.args))
        if d.op == "mul":
            args = tuple(form(a) for a in d.args)
            return new(("mul", args), lambda k: Op(k, "mul", args))
        if d.op == "neg":
            arg = (form(d.args[0]),)
            return new(("neg", arg), lambda k: Op(k, "neg", arg))
        if d.op == "twice":  # 1/(2x) = (1/x) * 0.5
            args = (form(d.args[0]), new(("const", 0.5), lambda k: Const(k, 0.5)))
            return new(("mul", args), lambda k: Op(k, "mul", args))
        x, c = d.args if isinstance(defs[d.args[1]], Const) else d.args[::-1]  # fmax(x, k)
        args = (form(x), form(c))
        return new(("fmin", args), lambda k: Op(k, "fmin", args))

    for ins in prog.body:
        if isinstance(ins, Op) and ins.op == "div" and has_form(ins.args[1]):
            ins = Op(ins.out, "mul", (ins.args[0], form(ins.args[1])))
        elif isinstance(ins, Op) and ins.op == "inv" and has_form(ins.args[0]):
            ins = Op(ins.out, "assign", (form(ins.args[0]),))
        body.append(ins)
    return replace(prog, body=_live(body))


def _live(body: list[Instr]) -> tuple[Instr, ...]:
    """The instructions an output reads, directly or not (inputs are kept)."""
    need: set[int] = set()
    keep = []
    for ins in reversed(body):
        if isinstance(ins, Output):
            need.add(ins.arg)
        elif isinstance(ins, Op):
            if ins.out not in need:
                continue
            need.update(ins.args)
        elif isinstance(ins, Const) and ins.out not in need:
            continue
        keep.append(ins)
    return tuple(reversed(keep))
