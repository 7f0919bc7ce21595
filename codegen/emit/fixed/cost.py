"""A static estimate of the AVR cycles of a fixed-point statement list (FixedEmitter.stmts),
counted on the tree: helper calls by name, constant shifts by kind and count, adds and selects by
the width of the statement they are in.

Only used to choose between allocations that all meet the error bounds (allocation.cheapest):
it needs the right order, not exact counts. Weights from the simavr PC profile of the smc step
(avr-gcc 5.4 -O2, helpers inlined, operand moves included).
"""
from __future__ import annotations

from quadgen.codegen.emit.fixed.stmt import BinOp, Call, Cast, Expr, Let, Lit, Paren, Select, Shift, Stmt, children, exprs

HELPER_CYCLES = {"qg_mulk": 70, "qg_mulf": 80, "qg_sqf": 63, "qg_mul24": 71, "qg_sq24": 49, "qg_mulw": 58, "qg_mul": 22,
                 "qg_lut": 55, "qg_span": 12, "qg_sat_shl": 10, "qg_shr_in": 20}
ADD_CYCLES = 4     # an int32 add or subtract
SELECT_CYCLES = 8  # an int32 compare and select
ADD16_CYCLES, SELECT16_CYCLES = 2, 5  # ... in a statement defining an int16 signal (or temp)


def shift_cycles(n: int) -> int:
    """A constant int32 shift by n (qg_asr / qg_shl): byte moves, then single steps (4 cycles
    each), or for n % 8 in {6, 7} a byte move the other way and one or two steps back."""
    r = n % 8
    moves = 2 * (n // 8)
    if r >= 6:
        return moves + (9 if r == 7 else 14)
    return moves + 4 * r


def shift16_cycles(n: int) -> int:
    """A constant int16 shift (QG_ASR16 / QG_SHL16): avr-gcc's inline steps, a byte move from 8."""
    return 2 * n if n < 8 else 3 + 2 * (n - 8)


def _min_literal(e: Lit) -> bool:
    """The most negative value of its width: spelled as a subtraction, `(-2147483647L - 1)`."""
    return e.bits > 0 and e.value == -(1 << (e.bits - 1))


def _nesting(e: Expr) -> int:
    """How deep parentheses nest in e as printed (calls, shifts, casts and explicit ones)."""
    inner = max((_nesting(c) for c in children(e)), default=0)
    if isinstance(e, (Call, Shift, Paren)):
        return 1 + inner
    if isinstance(e, Cast):
        return max(1, inner)
    if isinstance(e, Lit):
        return 1 if _min_literal(e) else 0
    return inner


# The weights were fitted with this count of shifts, and the allocations chosen with it: a shift
# whose operand nests parentheses more than one deep (a shift of a parenthesised sum of shifts) is
# not counted, nor a shift of the same width inside the operand of one that is.
SHIFT_OPERAND_NESTING = 1


def _cycles(e: Expr, short: bool, counted: frozenset[bool]) -> int:
    t = type(e)
    c = 0
    if t is Call:
        c = HELPER_CYCLES.get(e.fn, 0)
    elif t is BinOp and e.op in ("+", "-") or t is Lit and _min_literal(e):
        c = ADD16_CYCLES if short else ADD_CYCLES
    elif t is Select:
        c = SELECT16_CYCLES if short else SELECT_CYCLES
    elif t is Shift and e.wide not in counted and _nesting(e.operand) <= SHIFT_OPERAND_NESTING:
        c = shift_cycles(e.n) if e.wide else shift16_cycles(e.n)
        counted = counted | {e.wide}
    for x in children(e):
        c += _cycles(x, short, counted)
    return c


def estimate(stmts: list[Stmt]) -> int:
    total = 0
    for s in stmts:
        short = isinstance(s, Let) and s.const and s.ctype == "int16_t"
        total += sum(_cycles(e, short, frozenset()) for e in exprs(s))
    return total
