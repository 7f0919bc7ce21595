"""The fixed-point back end's statement list: what FixedEmitter produces, what the cost model and
the passes after it (the single-operand widening, the store placement) read, and its one printer.

A statement is a declaration (`Let`: `const int32_t v5 = <expr>;`), an assignment (`Assign`: the
output stores `out0[2] = <expr>;` and the normalisation's `qg_m3 = ...;` / `qg_k3 += 2;`) or a
one-line `If` of assignments. An expression is a tree of names, array elements, literals, helper
calls, constant shifts, binary operators, negations, selections, casts and explicit parentheses
(`Paren`: the emitter states where C needs them and the printer adds none of its own, so the text
is exactly what it states). An expression flagged `short` has an int16 raw as its value (shifts on
it are the 16-bit ones); C promotes such a value exactly inside a larger expression, so the flag
matters only at the top of what a statement defines.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterator

from quadgen.codegen.emit.cnames import int_literal


@dataclass(frozen=True)
class Expr:
    short: bool = field(default=False, kw_only=True, compare=False)  # the value is an int16 raw


@dataclass(frozen=True)
class Name(Expr):
    id: str


@dataclass(frozen=True)
class Elem(Expr):
    """An element of a vector argument: in0[3], out1[2]."""
    array: str
    index: int


@dataclass(frozen=True)
class Lit(Expr):
    """An integer literal: `bits` > 0 spells it as a signed constant of that width (cnames.int_literal:
    an L suffix from 32 bits); else the digits and `suffix` (an 8-bit shift count, `1u`)."""
    value: int
    bits: int = 0
    suffix: str = ""


@dataclass(frozen=True)
class Call(Expr):
    """A runtime helper or macro (qg_mulk, qg_lut, QG_HI15, ...)."""
    fn: str
    args: tuple[Expr, ...]


SHIFTS = {"asr": "qg_asr", "shl": "QG_SHL", "asr16": "QG_ASR16", "shl16": "QG_SHL16"}


@dataclass(frozen=True)
class Shift(Expr):
    """A constant shift: kind "asr" / "shl" (int32), "asr16" / "shl16" (int16)."""
    kind: str
    operand: Expr
    n: int

    @property
    def wide(self) -> bool:
        return self.kind in ("asr", "shl")


@dataclass(frozen=True)
class BinOp(Expr):
    """a op b, printed without parentheses (a `Paren` around it where C needs them)."""
    op: str
    a: Expr
    b: Expr


@dataclass(frozen=True)
class Neg(Expr):
    x: Expr


@dataclass(frozen=True)
class Paren(Expr):
    x: Expr


@dataclass(frozen=True)
class Select(Expr):
    """cond ? a : b"""
    cond: Expr
    a: Expr
    b: Expr


@dataclass(frozen=True)
class Cast(Expr):
    ctype: str
    x: Expr


@dataclass(frozen=True)
class Let:
    """`const <ctype> <dest> = <expr>;` (or without const: a variable the statements after it assign)."""
    dest: str
    ctype: str
    expr: Expr
    const: bool = True


@dataclass(frozen=True)
class Assign:
    """`<dest> <op> <expr>;` (op "=" or "+=")."""
    dest: Expr
    expr: Expr
    op: str = "="


@dataclass(frozen=True)
class If:
    """`if (<cond>) { <body> }` on one line."""
    cond: Expr
    body: tuple[Assign, ...]


Stmt = Let | Assign | If


def as_short(e: Expr) -> Expr:
    return e if e.short else replace(e, short=True)


def as_wide(e: Expr) -> Expr:
    return replace(e, short=False) if e.short else e


_CHILDREN = {Call: lambda e: e.args, Shift: lambda e: (e.operand,), BinOp: lambda e: (e.a, e.b), Neg: lambda e: (e.x,),
             Paren: lambda e: (e.x,), Cast: lambda e: (e.x,), Select: lambda e: (e.cond, e.a, e.b)}


def children(e: Expr) -> tuple[Expr, ...]:
    kids = _CHILDREN.get(type(e))
    return kids(e) if kids else ()


def nodes(e: Expr) -> Iterator[Expr]:
    """Every node of e, e first (depth first, left to right)."""
    stack = [e]
    while stack:
        n = stack.pop()
        yield n
        stack.extend(reversed(children(n)))


def exprs(s: Stmt) -> tuple[Expr, ...]:
    """The top expressions of a statement (an assignment's destination included)."""
    if isinstance(s, Let):
        return (s.expr,)
    if isinstance(s, Assign):
        return (s.dest, s.expr)
    return (s.cond, *(x for a in s.body for x in exprs(a)))


def stmt_nodes(s: Stmt) -> Iterator[Expr]:
    for e in exprs(s):
        yield from nodes(e)


def assigned(s: Stmt) -> list[str]:
    """The names a statement defines or assigns with `=`."""
    if isinstance(s, Let):
        return [s.dest]
    if isinstance(s, Assign):
        return [s.dest.id] if s.op == "=" and isinstance(s.dest, Name) else []
    return [n for a in s.body for n in assigned(a)]


def rebuild(e: Expr, f) -> Expr:
    """e with f applied bottom up (f returns the node to put in place of the one it is given;
    a subtree f leaves alone is kept as it is)."""
    if isinstance(e, Call):
        args = tuple(rebuild(a, f) for a in e.args)
        if any(x is not y for x, y in zip(args, e.args)):
            e = replace(e, args=args)
    elif isinstance(e, Shift):
        x = rebuild(e.operand, f)
        e = e if x is e.operand else replace(e, operand=x)
    elif isinstance(e, BinOp):
        a, b = rebuild(e.a, f), rebuild(e.b, f)
        e = e if a is e.a and b is e.b else replace(e, a=a, b=b)
    elif isinstance(e, (Neg, Paren, Cast)):
        x = rebuild(e.x, f)
        e = e if x is e.x else replace(e, x=x)
    elif isinstance(e, Select):
        c, a, b = rebuild(e.cond, f), rebuild(e.a, f), rebuild(e.b, f)
        e = e if c is e.cond and a is e.a and b is e.b else replace(e, cond=c, a=a, b=b)
    return f(e)


def rebuild_stmt(s: Stmt, f) -> Stmt:
    if isinstance(s, Let):
        return replace(s, expr=rebuild(s.expr, f))
    if isinstance(s, Assign):
        return replace(s, dest=rebuild(s.dest, f), expr=rebuild(s.expr, f))
    return replace(s, cond=rebuild(s.cond, f), body=tuple(rebuild_stmt(a, f) for a in s.body))


# --- the printer ---------------------------------------------------------------------------
def c_expr(e: Expr) -> str:
    if isinstance(e, Name):
        return e.id
    if isinstance(e, Elem):
        return f"{e.array}[{e.index}]"
    if isinstance(e, Lit):
        return int_literal(e.value, e.bits) if e.bits else f"{e.value}{e.suffix}"
    if isinstance(e, Call):
        return f"{e.fn}({', '.join(c_expr(a) for a in e.args)})"
    if isinstance(e, Shift):
        return f"{SHIFTS[e.kind]}({c_expr(e.operand)}, {e.n})"
    if isinstance(e, BinOp):
        return f"{c_expr(e.a)} {e.op} {c_expr(e.b)}"
    if isinstance(e, Neg):
        return f"-{c_expr(e.x)}"
    if isinstance(e, Paren):
        return f"({c_expr(e.x)})"
    if isinstance(e, Select):
        return f"{c_expr(e.cond)} ? {c_expr(e.a)} : {c_expr(e.b)}"
    if isinstance(e, Cast):
        return f"({e.ctype}){c_expr(e.x)}"
    raise TypeError(f"not an expression: {e!r}")


def c_stmt(s: Stmt) -> str:
    if isinstance(s, Let):
        return f"{'const ' if s.const else ''}{s.ctype} {s.dest} = {c_expr(s.expr)};"
    if isinstance(s, Assign):
        return f"{c_expr(s.dest)} {s.op} {c_expr(s.expr)};"
    return f"if ({c_expr(s.cond)}) {{ {' '.join(c_stmt(a) for a in s.body)} }}"


def c_lines(stmts: list[Stmt]) -> list[str]:
    """The statements as C, one a line."""
    return [c_stmt(s) for s in stmts]
