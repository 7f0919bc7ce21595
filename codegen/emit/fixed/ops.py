"""Fixed-point code and error bound of each instruction (one Program -> integer-only statements, stmt.py).

Every signal carries its C name (an int32 raw), its Q format (fractional bits), the interval of
its exact value (range analysis) and an affine error bound |stored - exact| <= alpha + beta*|exact|
(absolute part from quantization, relative part through products, quotients and square roots).
The bounds are sound for inputs inside the declared envelope (the converters clamp to it).
A table read clamps its cell index into the table (qg_span) unless the stored input's proven raw
bounds keep it there (see lookup).

Multiplies come in four precisions, chosen per instruction by `levels` (see cfixed.analyse):
0 = int16 x int16 -> int32, 1 = int32 x int16 (two 16-bit products), 2 = the 24-bit forms of both
operands (eight 8 x 8 products; a constant factor rounded to its 24-bit form), 3 = int32 x int32
(three 16-bit products).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

from quadgen.errors import EmitError

from quadgen.codegen.emit.fixed.luts import MAX_BITS, Table, make_table, max_abs, span_bits
from quadgen.codegen.emit.fixed.qformat import (OPERAND_SHIFT, SHORT_HEADROOM_BITS, const_raw, frac_bits, int16_const, lsb, narrow,
                      shift, shift16, short_frac)
from quadgen.codegen.emit.fixed.stmt import (Assign, BinOp, Call, Cast, Elem, Expr, If, Let, Lit, Name, Neg, Paren, Select,
                                             Shift, Stmt, as_short, as_wide, c_lines, rebuild_stmt, stmt_nodes)
from quadgen.codegen.emit.ranges import Interval, op_range
from quadgen.codegen.emit.walk import Const, Input, Op, Output, Program

LUT_TARGET = 2.0 ** -19  # method error target of tables, relative to max |f| (~2e-6: flash, see cfixed.TABLE_FLASH)
# the quarter-wave table serves every wide-range sin and cos: tighter; the shared sin table of a
# yaw angle spans 8 rad, where 2^11 cells put its method error at the target itself (h^2/8 = 2^-19)
# and the entries' rounding would double it to 2^12 cells (16 KB, past TABLE_FLASH): a little looser
LUT_TARGET_SCALE = {"qsin": 0.1, "sin": 1.25}
# the instructions computed in 16 bits when they define an int16 signal from int16 signals (and
# constants); any other reads its int16 operands widened, except a 16 x 16 product
SHORT_OPS = frozenset({"add", "sub", "neg", "assign", "twice", "mul", "fmin", "fmax"})
SHORT_READERS = SHORT_OPS | {"sq"}  # the instructions that take an int16 operand as it is
WIDE_TRIG_SPAN = math.pi  # sin and cos of an angle range wider than this: one sin table read at x and x + pi/2
                          # (_shared_sin), else by quadrant from one quarter-wave table
MULK_UNITS = 6          # qg_mulk / qg_mulf: truncation bound in units of the result's last place
MUL24_DROP = 127        # qg_mul24 / qg_sq24: raw units of an operand below its 24-bit form (bits 7..30)
TOP_LEVEL = 3           # the most precise product
SHIFT_ADD_TERMS = 3     # constant factors with at most this many signed digits: shifts and adds
RELATIVE_RATIO = 4.0    # a factor's error is carried as relative when its range spans at most this ratio
DIRECT_SQRT_RATIO = 32.0  # sqrt by one direct table when its error is this far below the carried error
DIRECT_SQRT_BITS = 10     # ... of 2^10 cells (4 KB of flash)
# where a table may be widened below its analysed lo so that a read provably needs no clamp
# (open at the ends where f or its curvature is unbounded)
TABLE_DOMAIN = {"asin": (-1.0, 1.0), "sqrt1msq": (-1.0, 1.0), "rsqrt1msq": (-1.0, 1.0), "sqrt": (0.0, math.inf),
                "recip": (0.0, math.inf), "rsqrt": (0.0, math.inf), "sec": (-math.pi / 2, math.pi / 2)}


@dataclass
class Sig:
    name: Expr         # the raw's C expression (a name, an input's element, a negation)
    frac: int
    lo: float
    hi: float
    alpha: float = 0.0  # |stored - exact| <= alpha + beta |exact|
    beta: float = 0.0
    const: float | None = None
    op: str = ""
    stored_lo: float = -math.inf  # a proven lower bound of the stored value (after a clamp)
    src: tuple[int, int] | None = None  # (port, elem) of an input
    full: int | None = None  # a product kept in its natural format: the finer one its raw fits (see finish)
    raws: tuple[int, int] | None = None  # proven bounds of the raw itself (a clamp with constants)
    short: bool = False  # an int16 raw (|raw| < 2^14; FixedEmitter's `narrow` set), else int32

    @property
    def mag(self) -> float:
        return max(abs(self.lo), abs(self.hi))

    @property
    def err(self) -> float:
        """Worst absolute error over the range."""
        return self.alpha + self.beta * self.mag

    def min_abs(self) -> float:
        return 0.0 if self.lo <= 0.0 <= self.hi else min(abs(self.lo), abs(self.hi))


@dataclass
class TableBank:
    """Tables shared by both step functions of a law (identical tables emitted once)."""
    tables: dict[tuple, tuple[str, Table]] = field(default_factory=dict)

    def get(self, func: str, lo: float, hi: float, in_frac: int, bits: int | None = None) -> tuple[str, Table]:
        """The table of func on [lo, hi] at the method error target (or of exactly 2^bits cells)."""
        key = (func, lo, hi, in_frac, bits)
        if key not in self.tables:
            # the target is relative to max |f|: a function of values above 1 needs no finer table
            target = LUT_TARGET * LUT_TARGET_SCALE.get(func, 1.0) * max_abs(func, lo, hi)
            t = make_table(func, lo, hi, in_frac, 0.0 if bits else target, bits or MAX_BITS)
            # the same entries read at another input format (the same cells of value, indexed by
            # a shift one longer or shorter) share one array in flash
            name = next((n for n, u in self.tables.values() if (u.func, u.frac, u.entries) == (func, t.frac, t.entries)),
                        f"qg_lut{len(self.unique())}_{func}")
            self.tables[key] = (name, t)
        return self.tables[key]

    def unique(self) -> list[tuple[str, Table]]:
        """(name, table) of each array in flash, in order of first use."""
        seen: dict[str, Table] = {}
        for n, t in self.tables.values():
            seen.setdefault(n, t)
        return list(seen.items())


def _csd(n: int) -> list[tuple[int, int]]:
    """Canonical signed digits of n >= 0: [(bit position, +1 or -1)], fewest nonzero digits."""
    out, pos = [], 0
    while n:
        if n & 1:
            d = 2 - (n & 3)
            out.append((pos, d))
            n -= d
        n >>= 1
        pos += 1
    return out


def _mulk(name: Expr, k32: int) -> Expr:
    """qg_mulf(name, k32) of a constant k32 (|k32| < 2^30) with its halves split at generation time."""
    kh = ((k32 << 1) & 0xFFFFFFFF) >> 16
    kh = kh - (1 << 16) if kh >= 1 << 15 else kh
    return Call("qg_mulk", (name, Lit(kh), Lit(k32 & 0x7FFF)))


def _shift_raws(raws: tuple[int, int] | None, f_from: int, f_to: int) -> tuple[int, int] | None:
    """Raw bounds through `shift` (QG_SHL multiplies, qg_asr floors: both monotone)."""
    if raws is None or f_to == f_from:
        return raws
    if f_to > f_from:
        return raws[0] << (f_to - f_from), raws[1] << (f_to - f_from)
    return raws[0] >> (f_from - f_to), raws[1] >> (f_from - f_to)


def _clamp_raws(raws: tuple[int, int] | None, k: int, op: str) -> tuple[int, int] | None:
    """Raw bounds of fmax / fmin of a raw in `raws` with the raw constant k."""
    if raws is None:
        return None
    pick = max if op == "fmax" else min
    return pick(raws[0], k), pick(raws[1], k)


def _indexes(raws: tuple[int, int], lo_raw: int, n: int) -> bool:
    """Every raw in `raws` minus lo_raw lies in [0, 2^n - 1] (an int32: no overflow either)."""
    return lo_raw <= raws[0] and raws[1] - lo_raw <= (1 << n) - 1 < 2 ** 31


def _same_sign(a: Sig, b: Sig, sign: int) -> bool:
    """|a + sign*b| = |a| + |b| everywhere on the ranges."""
    bl, bh = (b.lo, b.hi) if sign > 0 else (-b.hi, -b.lo)
    return (a.lo >= 0 and bl >= 0) or (a.hi <= 0 and bh <= 0)


def _widening(s: Stmt) -> Shift | None:
    """The shift of a widened temp of a kept value, or of a table read widened into its signal's
    format (`const int32_t tN = QG_SHL(v, k);`, `vN = QG_SHL(qg_lut(...), k)`), else None."""
    if not (isinstance(s, Let) and s.const and s.ctype == "int32_t" and isinstance(s.expr, Shift) and s.expr.kind == "shl"):
        return None
    x = s.expr.operand
    return s.expr if isinstance(x, Name) or isinstance(x, Call) and x.fn == "qg_lut" else None


def _single_operand_widenings(stmts: list[Stmt], stored: set[Expr]) -> list[Stmt]:
    """A kept value or a table read widened (`tN = QG_SHL(v, k)`, `vN = QG_SHL(qg_lut(...), k)`)
    for one 16 x 16 operand only (`QG_HI15(tN)`, its one reader; not an output, `stored`): the
    operand taken from v in one shift of k + 1 (QG_HI15_SHL), and no tN. Only where k + 1 is byte
    moves or qg_shl's byte trick (0, 6, 7 mod 8): for other k the one longer run of single steps
    measured slower than gcc's own shift of QG_HI15 after QG_SHL. (The table reads: 1/cos of roll
    and pitch and 1/sqrt(1 - y^2), 29-47 cycles a full step.)"""
    reads: dict[str, int] = {}
    hi15: dict[str, int] = {}  # a name read as a 16 x 16 operand -> the statement reading it so
    for i, st in enumerate(stmts):
        for n in stmt_nodes(st):
            if isinstance(n, Name):
                reads[n.id] = reads.get(n.id, 0) + 1
            elif isinstance(n, Call) and n.fn == "QG_HI15" and isinstance(n.args[0], Name):
                hi15[n.args[0].id] = i
    rewrite = {}
    for st in stmts:
        w = _widening(st)
        if (w is not None and (w.n + 1) % 8 in (0, 6, 7) and reads.get(st.dest) == 1 and st.dest in hi15
                and Name(st.dest) not in stored):
            rewrite[st.dest] = Call("QG_HI15_SHL", (w.operand, Lit(w.n)))

    if not rewrite:
        return stmts

    def into(e: Expr) -> Expr:
        if isinstance(e, Call) and e.fn == "QG_HI15" and isinstance(e.args[0], Name) and e.args[0].id in rewrite:
            return rewrite[e.args[0].id]
        return e
    readers = {hi15[t] for t in rewrite}
    return [rebuild_stmt(st, into) if i in readers else st for i, st in enumerate(stmts)
            if not (isinstance(st, Let) and st.dest in rewrite)]


class FixedEmitter:
    """Translate one Program; `stmts` is the body (stmt.py), `outputs` {(port, elem): Sig}."""

    def __init__(self, prog: Program, in_ranges: list[tuple], in_fracs: list[list[int]], bank: TableBank,
                 levels: dict[int, int] | None = None, diffs: dict[tuple, float] | None = None,
                 direct_inputs: bool = False, input_raws: dict[tuple[int, int], tuple[int, int]] | None = None,
                 input_errors: dict[tuple[int, int], float] | None = None, narrow: frozenset[int] = frozenset()):
        """`diffs` {((port, elem), (port, elem)): bound}: declared ranges of input differences a - b.
        `direct_inputs`: every use reads in<port>[<elem>] itself (no local copy), for callers whose
        outputs never alias the inputs: on the AVR gcc then reloads an input from its array instead
        of spilling a copy to the stack (the law: 4-9 % fewer cycles of the attitude step).
        `input_raws` {(port, elem): (lo, hi)}: proven bounds of an input's raw (its writers clamp it);
        a table read straight from an input without them keeps its clamp.
        `input_errors` {(port, elem): error}: what an input's writer may have left in its value (the
        law's memory: its own memory_next, within the budget). Bounds treat inputs as exact; this
        only lets a root of such an input read the direct table the value's own error dwarfs.
        `narrow`: the values stored as int16 signals (see SHORT_OPS); adds, subtractions, clamps and
        shift-adds of int16 signals into one are computed in 16 bits, a 16 x 16 product reads one
        directly, every other reader widens it once (`wide`)."""
        self.prog, self.in_ranges, self.in_fracs, self.bank = prog, in_ranges, in_fracs, bank
        self.direct_inputs = direct_inputs
        self.diffs = diffs or {}
        self.input_raws = input_raws or {}
        self.input_errors = input_errors or {}
        self.unclamped: list[tuple[Table, tuple[int, int], int, int]] = []  # (table, raw bounds, lo raw, n)
        self.levels = levels or {}
        self.sig: dict[int, Sig] = {}
        self.stmts: list[Stmt] = []
        self.outputs: dict[tuple[int, int], Sig] = {}
        self.tmp = 0
        self.failures: list[str] = []
        self.share: dict[int, float] = {}  # products: share of their error due to their own truncation
        self.last_share = 0.0
        self.quadrant_base: dict[Expr, Name] = {}  # angle's C name -> temp holding 2 angle / pi
        self.widened: dict[Expr, Sig] = {}  # a kept product's C name -> the same value at its finer format
        self.narrow = narrow
        self.shortened: dict[Expr, Sig] = {}  # an int32 signal's C name -> the same value as an int16
        self.out_short = False  # the instruction being translated defines an int16 signal

    @property
    def lines(self) -> list[str]:
        """The body as C."""
        return c_lines(self.stmts)

    # --- helpers -------------------------------------------------------------------------
    def where(self, ins) -> str:
        return f"{self.prog.name} v{getattr(ins, 'out', '?')}"

    def define(self, out: int, expr: Expr, frac: int, rng: Interval, alpha: float, beta: float, op: str) -> Sig:
        """v<out> = expr (raw at frac; an int16 expression if flagged `short`). A value in `narrow`
        is stored as an int16 at the finest format its raw fits with SHORT_HEADROOM_BITS (the
        truncation added to its bound); any other is an int32 (a short one widened exactly)."""
        name = f"v{out}"
        short = out in self.narrow
        if short:
            mag = max(abs(rng[0]), abs(rng[1]))
            f16 = short_frac(mag, alpha + beta * mag, frac)
            expr, t = narrow(expr, frac, f16)
            frac, alpha = f16, alpha + t
        else:
            expr = as_wide(expr)
        self.stmts.append(Let(name, "int16_t" if short else "int32_t", expr))
        s = Sig(Name(name), frac, rng[0], rng[1], alpha, beta, op=op, short=short)
        self.sig[out] = s
        return s

    def wide(self, s: Sig) -> Sig:
        """An int16 signal as an int32 at the finest format its raw fits (exact; shared)."""
        if not s.short:
            return s
        if s.name not in self.widened:
            f = self.out_frac(s.mag, s.err)
            name = self.temp(shift(s.name, s.frac, f)[0])
            self.widened[s.name] = Sig(name, f, s.lo, s.hi, s.alpha, s.beta, op=s.op, stored_lo=s.stored_lo,
                                       raws=_shift_raws(s.raws, s.frac, f))
        return self.widened[s.name]

    def short(self, s: Sig) -> Sig:
        """An int32 signal as an int16 at the finest format its raw fits with SHORT_HEADROOM_BITS
        (its truncation added to the bound; shared)."""
        if s.short or s.const is not None:
            return s
        if s.name not in self.shortened:
            f16 = short_frac(s.mag, s.err, s.frac)
            expr, t = narrow(s.name, s.frac, f16)
            self.shortened[s.name] = Sig(self.temp(expr, "int16_t"), f16, s.lo, s.hi, s.alpha + t, s.beta, op=s.op,
                                         stored_lo=s.stored_lo - t, raws=_shift_raws(self.raw_bounds(s), s.frac, f16),
                                         short=True)
        return self.shortened[s.name]

    @staticmethod
    def same_width(a: Sig, expr: Expr) -> Expr:
        """expr built from a's raw alone (its sign or selection): as wide as a."""
        return as_short(expr) if a.short else expr

    def temp(self, expr: Expr, ctype: str = "int32_t") -> Name:
        self.tmp += 1
        name = f"t{self.tmp}"
        self.stmts.append(Let(name, ctype, expr))
        return Name(name)

    @staticmethod
    def out_frac(mag: float, err: float) -> int:
        return frac_bits(mag + err + 1e-300)

    def finish(self, ins, rng, expr: Expr, f_from: int, alpha: float, beta: float, op: str) -> Sig:
        """Re-format `expr` (raw at f_from) to the result's own format and define the signal. A
        product whose format is finer than its natural one stays natural (a left shift adds no
        information): adds and stores align it anyway, and `fine` shifts it once where an operand
        needs every bit (multiplies, tables, roots, reciprocals)."""
        if self.out_short:  # define narrows it straight from f_from (one shift)
            return self.define(ins.out, expr, f_from, rng, alpha, beta, op)
        mag = max(abs(rng[0]), abs(rng[1]))
        f_c = self.out_frac(mag, alpha + beta * mag + lsb(min(f_from, 60)))
        if f_c > f_from and op in ("mul", "sq", "div"):
            sig = self.define(ins.out, expr, f_from, rng, alpha, beta, op)
            sig.full = f_c
            return sig
        expr, t = shift(expr, f_from, f_c)
        return self.define(ins.out, expr, f_c, rng, alpha + t, beta, op)

    def fine(self, s: Sig) -> Sig:
        """s at its finest format (a kept product shifted left once; the shifted copy is shared)."""
        if s.short:
            return self.wide(s)
        if s.full is None or s.const is not None:
            return s
        if s.name not in self.widened:
            name = self.temp(Shift("shl", s.name, s.full - s.frac))
            self.widened[s.name] = Sig(name, s.full, s.lo, s.hi, s.alpha, s.beta, op=s.op, stored_lo=s.stored_lo,
                                       raws=_shift_raws(s.raws, s.frac, s.full))
        return self.widened[s.name]

    def keep(self, out: Sig, a: Sig) -> Sig:
        """`out` has a's raw (up to sign or selection): it can be widened like a."""
        if not out.short:
            out.full = a.full
        return out

    # --- instructions --------------------------------------------------------------------
    def run(self) -> "FixedEmitter":
        for ins in self.prog.body:
            if isinstance(ins, Input):
                lo, hi = self.in_ranges[ins.port]
                f = self.in_fracs[ins.port][ins.elem]
                rng = (float(lo[ins.elem]), float(hi[ins.elem]))
                if self.direct_inputs:
                    sig = self.sig[ins.out] = Sig(Elem(f"in{ins.port}", ins.elem), f, *rng, lsb(f), 0.0, op="input")
                else:
                    sig = self.define(ins.out, Elem(f"in{ins.port}", ins.elem), f, rng, lsb(f), 0.0, "input")
                sig.src = (ins.port, ins.elem)
            elif isinstance(ins, Const):
                self.sig[ins.out] = Sig(Name(""), 0, ins.value, ins.value, const=ins.value, op="const")
            elif isinstance(ins, Op):
                self.op(ins)
            elif isinstance(ins, Output):
                self.outputs[(ins.port, ins.elem)] = self.sig[ins.arg]
        self.stmts = _single_operand_widenings(self.stmts, {s.name for s in self.outputs.values()})
        return self

    def op(self, ins: Op) -> None:
        args = [self.sig[a] for a in ins.args]
        if all(x.const is not None for x in args):
            raise EmitError(f"{self.where(ins)}: constant expression not folded by CasADi ({ins.op})")
        a = args[0]
        b = args[1] if len(args) > 1 else None
        rng = op_range(ins.op, (a.lo, a.hi), (b.lo, b.hi) if b else None, self.where(ins))
        handler = getattr(self, f"op_{ins.op}", None)
        if handler is None:
            raise EmitError(f"{self.where(ins)}: the fixed-point back end does not support {ins.op!r}")
        self.out_short = ins.out in self.narrow
        if ins.op in ("mul", "sq"):
            pass  # products read int16 operands directly (see product)
        elif self.out_short and ins.op in SHORT_OPS:
            args = [self.short(x) for x in args]  # computed in 16 bits
        else:
            args = [self.wide(x) for x in args]  # computed in int32 (narrowed by define if in `narrow`)
        handler(ins, rng, *args)

    # add / sub -----------------------------------------------------------------------------
    def _add(self, ins, rng, a: Sig, b: Sig, sign: int, op: str) -> None:
        if a.const is not None:
            if sign < 0:  # k - b = (-b) + k
                nb = Sig(Paren(Neg(b.name)), b.frac, -b.hi, -b.lo, b.alpha, b.beta, short=b.short)
                self._add(ins, rng, nb, a, +1, op)
                return
            a, b = b, a
        mag = max(abs(rng[0]), abs(rng[1]))
        if b.const is not None:
            k = sign * b.const
            # |a| <= |c| + |k| keeps the relative part; |a| <= max|a| makes it absolute: take the smaller
            if a.beta * a.mag <= a.beta * (abs(k) + mag):
                alpha, beta = a.alpha + a.beta * a.mag, 0.0
            else:
                alpha, beta = a.alpha + a.beta * abs(k), a.beta
            if a.short:  # in 16 bits at the coarser format; define re-formats the sum
                f_w = min(a.frac, frac_bits(k, SHORT_HEADROOM_BITS))
                kraw, kerr = const_raw(k, f_w, 16)
                ea, ta = shift16(a.name, a.frac, f_w)
                self.define(ins.out, Paren(BinOp("+", ea, Lit(kraw)), short=True), f_w, rng, alpha + kerr + ta, beta, op)
                return
            f_c = self.out_frac(mag, alpha + beta * mag + lsb(a.frac))
            f_w = min(a.frac, frac_bits(k))  # |a|, |k| < 2^30 there: the sum fits int32
            kraw, kerr = const_raw(k, f_w, 32)
            ea, ta = shift(a.name, a.frac, f_w)
            self.finish_sum(ins, rng, Paren(BinOp("+", ea, Lit(kraw, 32))), f_w, f_c, alpha + kerr + ta, beta, op)
            return
        declared = self.diffs.get((a.src, b.src)) if sign < 0 and a.src and b.src else None
        if declared is not None:  # a declared difference range: saturate where inputs leave it
            rng = (-declared, declared)
            mag = declared
        if _same_sign(a, b, sign):
            alpha, beta = a.alpha + b.alpha, max(a.beta, b.beta)
        else:
            alpha, beta = a.err + b.err, 0.0
        f_w = min(a.frac, b.frac)  # both < 2^30 (int16: 2^14) there: the sum fits, one shift after it
        if a.short:  # both: in 16 bits, re-formatted by define
            ea, ta = shift16(a.name, a.frac, f_w)
            eb, tb = shift16(b.name, b.frac, f_w)
            expr = Paren(BinOp("+" if sign > 0 else "-", ea, eb), short=True)
            self.define(ins.out, expr, f_w, rng, alpha + ta + tb, beta, op)
            return
        f_c = self.out_frac(mag, alpha + beta * mag + lsb(min(a.frac, b.frac)))
        ea, ta = shift(a.name, a.frac, f_w)
        eb, tb = shift(b.name, b.frac, f_w)
        if declared is not None and f_c > f_w:
            expr = Call("qg_sat_shl", (BinOp("+" if sign > 0 else "-", ea, eb), Lit(f_c - f_w),
                                       Lit(round(declared * 2.0 ** f_w), 32)))
            self.define(ins.out, expr, f_c, rng, alpha + ta + tb, beta, op)
            return
        self.finish_sum(ins, rng, Paren(BinOp("+" if sign > 0 else "-", ea, eb)), f_w, f_c, alpha + ta + tb, beta, op)

    def finish_sum(self, ins, rng, expr: Expr, f_w: int, f_c: int, alpha: float, beta: float, op: str) -> None:
        """A sum (raw at f_w) defined at its format f_c, or narrowed by define in one shift."""
        if not self.out_short:
            expr, tc = shift(expr, f_w, f_c)
            f_w, alpha = f_c, alpha + tc
        self.define(ins.out, expr, f_w, rng, alpha, beta, op)

    def op_add(self, ins, rng, a, b):
        self._add(ins, rng, a, b, +1, "add")

    def op_sub(self, ins, rng, a, b):
        self._add(ins, rng, a, b, -1, "sub")

    def op_neg(self, ins, rng, a):
        self.keep(self.define(ins.out, self.same_width(a, Paren(Neg(a.name))), a.frac, rng, a.alpha, a.beta, "neg"), a)

    def op_assign(self, ins, rng, a):
        self.keep(self.define(ins.out, self.same_width(a, a.name), a.frac, rng, a.alpha, a.beta, "assign"), a)

    def op_twice(self, ins, rng, a):
        # 2a: the same raw read with one fractional bit less (exact), then re-formatted
        self.finish(ins, rng, self.same_width(a, a.name), a.frac - 1, 2 * a.alpha, a.beta, "twice")

    # products ------------------------------------------------------------------------------
    def _operand(self, s: Sig) -> tuple[Expr, int, float]:
        if s.short:
            return s.name, s.frac, 0.0
        return Call("QG_HI15", (s.name,)), s.frac - OPERAND_SHIFT, lsb(s.frac - OPERAND_SHIFT)

    def _shift_add(self, a: Sig, k: float) -> tuple[Expr, int, float, float] | None:
        """a*k as a sum of at most SHIFT_ADD_TERMS shifted copies of a (canonical signed digits of k
        rounded to 32 bits): cheaper than any multiply on the AVR and at least as precise."""
        g = frac_bits(k)
        k32, kerr = const_raw(k, g, 32)
        digits = _csd(abs(k32))
        if len(digits) > SHIFT_ADD_TERMS:
            return None
        if a.short and not self.out_short:
            a = self.wide(a)
        kq = abs(k32) * 2.0 ** -g
        weight = sum(2.0 ** (p - g) for p, _ in digits)
        # the terms' partial sums only need to fit int32 (< 2^31); the result, at most the product's
        # own format (|raw| < 2^30), so that no shift follows the sum when the two agree
        # (an int16 a, only for an int16 result: in 16 bits, at most 2^15 and 2^14)
        bits, head = (15, SHORT_HEADROOM_BITS) if a.short else (31, 30)
        f_w = min(frac_bits((a.mag + a.err) * weight, bits), frac_bits(kq * (a.mag + a.err), head))
        terms, trunc = [], 0
        for p, d in sorted(digits, reverse=True):
            sh = a.frac - f_w - (p - g)
            if sh > head:
                return None
            t, cut = (shift16 if a.short else shift)(a.name, a.frac, a.frac - sh)
            trunc += cut > 0
            terms.append((d if k > 0 else -d, t))
        expr = Neg(terms[0][1]) if terms[0][0] < 0 else terms[0][1]
        for d, t in terms[1:]:
            expr = BinOp("+" if d > 0 else "-", expr, t)
        alpha = kq * a.alpha + trunc * lsb(f_w)
        beta = kq / abs(k) * a.beta + kerr / abs(k)
        return self.same_width(a, Paren(expr)), f_w, alpha, beta

    def product(self, a: Sig, b: Sig, level: int) -> tuple[Expr, int, float, float]:
        """a*b: (expr, frac, alpha, beta) incl. propagation of both operands' errors."""
        if a.const is not None:
            a, b = b, a
        if b.const is not None:
            k = b.const
            m, e = math.frexp(abs(k))
            if m == 0.5:  # a power of two: the raw reinterpreted, exact at any format (no widening first)
                self.last_share = 0.0
                if a.short and not self.out_short:
                    a = self.wide(a)
                return self.same_width(a, a.name if k > 0 else Paren(Neg(a.name))), a.frac - (e - 1), abs(k) * a.alpha, a.beta
        # an int16 operand is read directly: by any product of two signals (16 bits of it are
        # exact), by a constant's 16-bit product (level 0 or 1) and by an int16 shift-add
        direct = b.const is None or level <= 1
        a, b = (x if x.short and direct else self.fine(x) for x in (a, b))
        if b.const is not None:  # k as above
            self.last_share = 1.0 if level < TOP_LEVEL else 0.0
            sa = self._shift_add(a, k)
            if sa is not None:
                self.last_share = 0.0
                return sa
            k16, g, kerr = int16_const(k)
            if level == 0 or a.short:
                x, fx, tx = self._operand(a)
                return Call("qg_mul", (x, Lit(k16))), fx + g, abs(k) * (a.alpha + tx), a.beta + kerr / abs(k)
            if level == 1:
                fr = a.frac + g - OPERAND_SHIFT
                return Call("qg_mulw", (a.name, Lit(k16))), fr, abs(k) * a.alpha + lsb(fr), a.beta + kerr / abs(k)
            g32 = frac_bits(k)
            fr = a.frac + g32 - 30
            k24 = int(round(k * 2.0 ** (g32 - 7))) << 7  # k's 24-bit form: its bits 7..30 exact
            if level == 2 and abs(k24) < 2 ** 30:
                # qg_mul24: a up to MUL24_DROP raw units below its 24-bit form, the product 3 units
                kq = abs(k24) * 2.0 ** -g32
                return (Call("qg_mul24", (a.name, Lit(k24, 32))), fr, kq * (a.alpha + MUL24_DROP * lsb(a.frac))
                        + 3 * lsb(fr), kq / abs(k) * a.beta + abs(k - k24 * 2.0 ** -g32) / abs(k))
            k32, kerr32 = const_raw(k, g32, 32)
            return _mulk(a.name, k32), fr, abs(k) * a.alpha + MULK_UNITS * lsb(fr), a.beta + kerr32 / abs(k)
        if level == 0 or (a.short and b.short):
            xa, fa, qa = self._operand(a)
            xb, fb, qb = self._operand(b)
            expr, fp, qp = Call("qg_mul", (xa, xb)), fa + fb, 0.0
        elif a.short or b.short:  # the int32 one's 32 bits times the int16: exact but for the low half
            w, x = (b, a) if a.short else (a, b)
            fp = w.frac + x.frac - OPERAND_SHIFT
            expr, qa, qb, qp = Call("qg_mulw", (w.name, x.name)), 0.0, 0.0, lsb(fp)
        elif level == 1:  # keep 32 bits of the operand whose truncation would cost more
            if a.mag * lsb(b.frac - OPERAND_SHIFT) >= b.mag * lsb(a.frac - OPERAND_SHIFT):
                xa, fa, qa = self._operand(a)
                expr, fp, qb = Call("qg_mulw", (b.name, xa)), b.frac + fa - OPERAND_SHIFT, 0.0
            else:
                xb, fb, qb = self._operand(b)
                expr, fp, qa = Call("qg_mulw", (a.name, xb)), a.frac + fb - OPERAND_SHIFT, 0.0
            qp = lsb(fp)
        elif level == 2:  # 24-bit operands (each up to MUL24_DROP raw units below), at most 3 units below
            fp = a.frac + b.frac - 30
            expr, qa, qb, qp = Call("qg_mul24", (a.name, b.name)), MUL24_DROP * lsb(a.frac), MUL24_DROP * lsb(b.frac), 3 * lsb(fp)
        else:
            fp = a.frac + b.frac - 30
            expr, qa, qb, qp = Call("qg_mulf", (a.name, b.name)), 0.0, 0.0, MULK_UNITS * lsb(fp)
        alpha, beta = self._propagate(a, b, qa, qb, qp)
        ideal_a, ideal_b = self._propagate(a, b, 0.0, 0.0, 0.0)
        mc = a.mag * b.mag
        total = alpha + beta * mc
        self.last_share = (total - ideal_a - ideal_b * mc) / total if total > 0 else 0.0
        return expr, fp, alpha, beta

    @staticmethod
    def _propagate(a: Sig, b: Sig, qa: float, qb: float, qp: float) -> tuple[float, float]:
        Aa, Ab = a.alpha + qa, b.alpha + qb
        alpha = Aa * Ab + Aa * b.beta * b.mag + Ab * a.beta * a.mag + qp
        beta = a.beta + b.beta + a.beta * b.beta
        # |a| Ab: absolute (Ab max|a|), or relative (Ab/min|b|) |c| when b keeps away from zero
        for x, y, Ay in ((a, b, Ab), (b, a, Aa)):
            if y.min_abs() > 0 and y.mag <= RELATIVE_RATIO * y.min_abs():
                beta += Ay / y.min_abs()
            else:
                alpha += Ay * x.mag
        return alpha, beta

    def op_mul(self, ins, rng, a, b):
        expr, fp, alpha, beta = self.product(a, b, self.levels.get(ins.out, 0))
        self.share[ins.out] = self.last_share
        self.finish(ins, rng, expr, fp, alpha, beta, "mul")

    def op_sq(self, ins, rng, a):
        level = self.levels.get(ins.out, 0)
        a = a if a.short else self.fine(a)
        if level == 0 or a.short:
            x, fx, q = self._operand(a)
            expr, fp, qp = Call("qg_mul", (x, x)), 2 * fx, 0.0
        elif level == 1:
            x, fx, q = self._operand(a)
            expr, fp, qp = Call("qg_mulw", (a.name, x)), a.frac + fx - OPERAND_SHIFT, 0.0
            q, qp = q / 2, lsb(a.frac + fx - OPERAND_SHIFT)  # one of the two factors is truncated
        elif level == 2:
            expr, fp, q, qp = Call("qg_sq24", (a.name,)), 2 * a.frac - 30, MUL24_DROP * lsb(a.frac), 2 * lsb(2 * a.frac - 30)
        else:
            expr, fp, q, qp = Call("qg_sqf", (a.name,)), 2 * a.frac - 30, 0.0, 3 * lsb(2 * a.frac - 30)
        def sq_error(A: float, qp: float) -> tuple[float, float]:
            # 2|a|A <= A (s + |a|^2 / s) = A s + (A / s)|c|: tangent at |a| = s
            s = max(a.min_abs(), min(1.0, a.mag))
            return A * s + A * A + 2 * A * a.beta * a.mag + qp, A / s + 2 * a.beta + a.beta * a.beta

        alpha, beta = sq_error(a.alpha + q, qp)
        ia, ib = sq_error(a.alpha, 0.0)
        total = alpha + beta * a.mag ** 2
        self.share[ins.out] = (total - ia - ib * a.mag ** 2) / total if total > 0 else 0.0
        self.finish(ins, rng, expr, fp, alpha, beta, "sq")

    # min / max / abs -------------------------------------------------------------------------
    def _minmax(self, ins, rng, a: Sig, b: Sig, op: str) -> None:
        if a.const is not None:
            a, b = b, a
        if b.const is not None and self._never_binds(a, b.const, op):
            out = self.keep(self.define(ins.out, self.same_width(a, a.name), a.frac, rng, a.alpha, a.beta, op), a)
            out.stored_lo, out.raws = a.stored_lo, _shift_raws(a.raws, a.frac, out.frac)
            return
        mag = max(abs(rng[0]), abs(rng[1]))
        if b.const is not None:  # a clamp: the error is a's (bounded with |exact| of the result, see report)
            alpha, beta = a.alpha, a.beta
        else:
            alpha, beta = max(a.err, b.err), 0.0
        f_c = self.out_frac(mag, alpha + beta * mag + lsb(a.frac))
        # (int16 signals, only into an int16 result: compared in 16 bits; define re-formats it)
        bits, sh, ctype = (16, shift16, "int16_t") if a.short else (32, shift, "int32_t")
        f_w = min(a.frac, b.frac if b.const is None else frac_bits(b.const, bits - 2))
        ea, ta = sh(a.name, a.frac, f_w)
        if b.const is not None:
            k, kerr = const_raw(b.const, f_w, bits)
            eb, tb = Lit(k, bits), kerr
        else:
            eb, tb = sh(b.name, b.frac, f_w)
        x, y = self.temp(ea, ctype), self.temp(eb, ctype)
        cmp = "<" if op == "fmin" else ">"
        natural = f_c > f_w and not self.out_short  # kept at f_w (a left shift adds no information): `fine` widens it where needed
        f_out = f_w if natural or self.out_short else f_c  # (define narrows it in one shift)
        expr, tc = sh(Paren(Select(Paren(BinOp(cmp, x, y)), x, y)), f_w, f_out)
        out = self.define(ins.out, expr, f_out, rng, alpha + max(ta, tb) + tc, beta, op)
        if natural:
            out.full = f_c
        if b.const is not None:  # the stored value is clamped too (to k's raw, then re-formatted down)
            klo = k * 2.0 ** -f_w - lsb(out.frac if out.short else f_c)
            out.stored_lo = max(a.stored_lo, klo) if op == "fmax" else min(a.stored_lo, klo)
            out.raws = _shift_raws(_clamp_raws(_shift_raws(self.raw_bounds(a), a.frac, f_w), k, op), f_w, out.frac)

    @staticmethod
    def _never_binds(a: Sig, k: float, op: str) -> bool:
        """The clamp of a at k cannot bind, not even for the computed value (a's range widened by its
        error and by the raw grids of a and k): it is dropped, and the code stays bit-identical."""
        margin = a.err + lsb(a.frac) + lsb(frac_bits(k))
        return a.lo - margin > k if op == "fmax" else a.hi + margin < k

    def op_fmin(self, ins, rng, a, b):
        self._minmax(ins, rng, a, b, "fmin")

    def op_fmax(self, ins, rng, a, b):
        self._minmax(ins, rng, a, b, "fmax")

    def op_fabs(self, ins, rng, a):
        self.keep(self.define(ins.out, Paren(Select(Paren(BinOp("<", a.name, Lit(0))), Neg(a.name), a.name)), a.frac, rng, a.alpha, a.beta,
                              "fabs"), a)

    def _normalise(self, expr: Expr, steps: list[int]) -> tuple[Name, Name, int]:
        """m = expr shifted left by k, the sum of the steps s whose threshold 2^(30 - s) m is below
        (in order): (m's name, k's name, the largest k)."""
        self.tmp += 1
        m, k = Name(f"qg_m{self.tmp}"), Name(f"qg_k{self.tmp}")
        self.stmts.append(Let(m.id, "int32_t", expr, const=False))
        self.stmts.append(Let(k.id, "int8_t", Lit(0), const=False))
        for s in steps:
            self.stmts.append(If(BinOp("<", m, Lit(1 << (30 - s), 32)),
                                 (Assign(m, Shift("shl", m, s)), Assign(k, Lit(s), "+="))))
        return m, k, sum(steps)

    # sqrt ----------------------------------------------------------------------------------
    def op_sqrt(self, ins, rng, a):
        """sqrt: when the range keeps away from zero, the raw is normalised into [2^28, 2^30) by even
        constant shifts and sqrt(M), M in [0.25, 1), read from a table (relative-accurate); else the
        bit-by-bit integer square root (absolute, floor)."""
        a = self.fine(a)
        fe = a.frac - (a.frac % 2)
        ea, ta = shift(a.name, a.frac, fe)
        A = a.alpha + ta
        lo = max(a.lo, 0.0)
        mag = max(abs(rng[0]), abs(rng[1]))
        if lo > 0.0 and self._direct_sqrt(ins, rng, a, lo):
            return
        if lo > 2 * (A + a.beta * lo):  # |sqrt x~ - sqrt x| = |x~ - x| / (sqrt x~ + sqrt x)
            den = math.sqrt(lo) + math.sqrt(max(lo - A - a.beta * lo, min(a.stored_lo, lo)))
            alpha, beta = A / den, a.beta / (1.0 + math.sqrt(max(0.0, 1.0 - a.beta - A / lo)))
            texpr, tf, terr, k, ksum = self._even_mantissa("sqrt", ea, (lo - A - a.beta * lo) * 2.0 ** fe)
            beta = beta + 2.0 * terr * (1.0 + beta)  # sqrt(M) >= 0.5: relative <= 2 x absolute
            f_c = self.out_frac(mag, alpha + beta * mag + 2.0 ** -20)
            # sqrt x = sqrt(M) 2^((30 - fe - k)/2): raw at f_c = lut >> (k/2 + tf - f_c - (30 - fe)/2)
            c = tf - f_c - (30 - fe) // 2
            expr = Call("qg_shr_in", (texpr, Cast("int8_t", Paren(BinOp("+", Paren(BinOp(">>", k, Lit(1))), Lit(c)))),
                                      Lit(c), Lit(c + ksum // 2)))
            self.define(ins.out, expr, f_c, rng, alpha + lsb(f_c), beta, "sqrt")
            return
        alpha, beta = math.sqrt(A + a.beta * a.mag), 0.0
        self.finish(ins, rng, Call("qg_isqrt", (ea,)), fe // 2, alpha + lsb(fe // 2), beta, "sqrt")

    def _even_mantissa(self, func: str, expr: Expr, raw_min: float) -> tuple[Expr, int, float, Name, int]:
        """func(M) of expr's raw (at an even format, at least raw_min) normalised into [2^28, 2^30)
        by even constant shifts, M in [0.25, 1) read from func's table: (table expr, its frac, its
        error, the shift's name, the largest shift)."""
        kmax = max(0, math.ceil(28 - math.log2(raw_min)))
        m, k, ksum = self._normalise(expr, [s for s in (16, 8, 4, 2) if s <= kmax + 1])
        mant = Sig(m, 30, 0.25, 1.0)  # normalised: its raw in [2^28, 2^30)
        texpr, tf, terr, _ = self.lookup(func, mant, 0.25, 1.0, raws=(1 << 28, (1 << 30) - 1))
        return texpr, tf, terr, k, ksum

    def op_rsqrt(self, ins, rng, a):
        """1/sqrt(x) (rewrite.reciprocal_fusions): the raw normalised into [2^28, 2^30) by even
        constant shifts as for sqrt, 1/sqrt(M), M in [0.25, 1), read from a table, shifted back."""
        a = self.fine(a)
        fe = a.frac - (a.frac % 2)
        ea, ta = shift(a.name, a.frac, fe)
        lo = max(a.lo, 0.0)
        e_lo = a.alpha + ta + a.beta * lo
        if lo <= e_lo:  # at this precision the bound cannot exclude a zero argument
            self.failures.append(f"{self.where(ins)}: 1/sqrt argument range [{a.lo:.6g}, {a.hi:.6g}] too close to "
                                 f"zero for its error bound ({e_lo:.3g})")
            e_lo = lo / 2
        texpr, tf, terr, k, ksum = self._even_mantissa("rsqrt", ea, (lo - e_lo) * 2.0 ** fe)
        # x~ >= x (1 - e_lo / lo): 1/sqrt(x~) is within a factor 1/sqrt(1 - e_lo / lo) of 1/sqrt(x);
        # the table's absolute error is relative too (1/sqrt(M) >= 1)
        g = 1.0 / math.sqrt(1.0 - e_lo / lo) - 1.0
        beta = g + terr * (1.0 + g)
        mag = max(abs(rng[0]), abs(rng[1]))
        f_c = self.out_frac(mag, beta * mag + 2.0 ** -20)
        # 1/sqrt x = 1/sqrt(M) 2^((k + fe - 30)/2): raw at f_c = lut >> (c - k/2)
        c = tf - f_c + (30 - fe) // 2
        expr = Call("qg_shr_in", (texpr, Cast("int8_t", Paren(BinOp("-", Lit(c), Paren(BinOp(">>", k, Lit(1)))))),
                                  Lit(c - ksum // 2), Lit(c)))
        self.define(ins.out, expr, f_c, rng, lsb(f_c), beta, "rsqrt")

    def _direct_sqrt(self, ins, rng, a: Sig, lo: float) -> bool:
        """sqrt from one table of 2^DIRECT_SQRT_BITS cells over a's own range (shared by every root
        of that range), when its error is within 1/DIRECT_SQRT_RATIO of the error a already carries
        into the root: no normalisation, no run-time shift. Else False."""
        carried = (a.err + self.input_errors.get(a.src, 0.0) + lsb(a.frac)) / (2.0 * math.sqrt(lo))
        t = make_table("sqrt", lo, a.hi, a.frac, 0.0, DIRECT_SQRT_BITS)
        if t.method_error > carried / DIRECT_SQRT_RATIO:
            return False
        expr, fr, err, _ = self.lookup("sqrt", a, lo, a.hi, bits=DIRECT_SQRT_BITS)
        self.finish(ins, rng, expr, fr, err, 0.0, "sqrt")
        return True

    # tables --------------------------------------------------------------------------------
    def raw_bounds(self, a: Sig) -> tuple[int, int] | None:
        """Proven bounds of a's stored raw, or None: an input's from its writers; any other signal's
        from its exact range widened by its error bound and one last place each side (the error
        bound's own float rounding), in exact arithmetic, and from the constants of a clamp it went
        through (`raws`)."""
        if a.src is not None:
            return self.input_raws.get(a.src)
        if a.const is not None or not (math.isfinite(a.lo) and math.isfinite(a.hi)):
            return a.raws
        scale, err = Fraction(2) ** a.frac, Fraction(a.err)
        lo, hi = math.floor((Fraction(a.lo) - err) * scale) - 1, math.ceil((Fraction(a.hi) + err) * scale) + 1
        if a.raws is not None:  # both are proven: their intersection is
            lo, hi = max(lo, a.raws[0]), min(hi, a.raws[1])
        return lo, hi

    def _clamp_free_lo(self, func: str, a: Sig, lo: float, hi: float, raws: tuple[int, int] | None) -> float | None:
        """The table's lo (lo, or lowered to the raw's proven minimum inside func's domain) at which
        every stored raw indexes the table: x - lo_raw in [0, 2^n - 1], checked in integers. Else None."""
        if raws is None:
            return None
        dom_lo, _ = TABLE_DOMAIN.get(func, (-math.inf, math.inf))
        lo_raw, _ = const_raw(lo, a.frac, 32)
        if raws[0] < lo_raw:  # widen by the next power of two of LSBs: nearby reads share one table
            lo_raw -= 1 << (lo_raw - raws[0] - 1).bit_length()
            lo = lo_raw * 2.0 ** -a.frac  # exact: a power-of-two scaling
            if not dom_lo < lo:
                return None
        return lo if _indexes(raws, lo_raw, span_bits(lo, hi, a.frac)) else None

    def _shared_lo(self, func: str, a: Sig, hi: float, bits: int | None, raws: tuple[int, int], lo: float) -> float:
        """The lowest lo of an existing table of func on [.., hi] at a's format that a's raw still
        indexes without a clamp (flash: reads of nearby ranges share one table), else lo."""
        for (f, t_lo, t_hi, t_frac, t_bits), (_, t) in self.bank.tables.items():
            if (f, t_hi, t_frac, t_bits) == (func, hi, a.frac, bits) and t_lo < lo:
                if _indexes(raws, const_raw(t_lo, a.frac, 32)[0], t.span_bits):
                    lo = t_lo
        return lo

    def lookup(self, func: str, a: Sig, lo: float, hi: float, bits: int | None = None,
               raws: tuple[int, int] | None = None) -> tuple[Expr, int, float, Table]:
        """func(a) from a table over [lo, hi] (of 2^bits cells if given): (expr, frac, absolute error
        incl. a's error, table). The index is clamped into the table unless a's raw (bounds `raws`,
        else raw_bounds) provably stays inside it."""
        a = self.fine(a)
        raws = raws or self.raw_bounds(a)
        free_lo = self._clamp_free_lo(func, a, lo, hi, raws)
        if free_lo is not None:
            free_lo = self._shared_lo(func, a, hi, bits, raws, free_lo)
        name, t = self.bank.get(func, lo if free_lo is None else free_lo, hi, a.frac, bits)
        lo_raw, _ = const_raw(t.lo, a.frac, 32)
        n, bits = t.span_bits, t.bits
        if free_lo is None:
            d = self.temp(Call("qg_span", (BinOp("-", a.name, Lit(lo_raw, 32)), Lit((1 << n) - 1, 32))))
        else:
            self.unclamped.append((t, raws, lo_raw, n))  # the table as read here (a shared array's
            # entries may be read at several input formats)
            d = self.temp(BinOp("-", a.name, Lit(lo_raw, 32)))
        # one shift puts the cell index in the high half and the 16-bit fraction in the low half
        cell, _ = shift(d, n - bits - 16, 0)
        err = t.method_error + t.slope * (a.err + lsb(a.frac))  # lo rounded to the input grid
        return Call("qg_lut", (Name(name), cell)), t.frac, err, t

    def _quadrant_trig(self, a: Sig, func: str) -> tuple[Expr, int, float] | None:
        """sin or cos of a wide angle range by quadrant: u = 2a/pi (+1 for cos) + 4, one quarter-wave
        table sin(pi/2 r) on r in [0, 1) read at the fraction of u (mirrored in odd quadrants,
        negated in quadrants 2 and 3). The table is shared by every sin and cos of the law."""
        a = self.fine(a)
        g = frac_bits(2.0 / math.pi)
        k32, kerr = const_raw(2.0 / math.pi, g, 32)
        fu = a.frac + g - 30  # qg_mulk(a, k32) is raw at a.frac + g - 30
        off = 4.0 + (1.0 if func == "cos" else 0.0)
        u_lo, u_hi = 2.0 / math.pi * a.lo + off, 2.0 / math.pi * a.hi + off
        if u_lo < 0.5 or u_hi > 7.5 or not 12 <= fu <= 28 or a.mag * 2.0 ** a.frac >= 2.0 ** 30:
            return None
        u_err = 2.0 / math.pi * a.err + kerr * a.mag + MULK_UNITS * lsb(fu) + lsb(fu)  # + the mirror's lsb
        mask = (1 << fu) - 1
        if a.name not in self.quadrant_base:  # 2a/pi once per angle: sin and cos of it differ by the offset
            self.quadrant_base[a.name] = self.temp(_mulk(a.name, k32))
        u = self.temp(BinOp("+", self.quadrant_base[a.name], Lit(int(off) << fu, 32)))
        q = self.temp(Cast("uint8_t", Shift("asr", u, fu)), "uint8_t")
        low = Paren(BinOp("&", u, Lit(mask, 32)))
        r = self.temp(Select(Paren(BinOp("&", q, Lit(1, suffix="u"))), BinOp("-", Lit(mask, 32), low), low))
        texpr, tf, terr, _ = self.lookup("qsin", Sig(r, fu, 0.0, 1.0), 0.0, 1.0, raws=(0, mask))  # masked
        y = self.temp(texpr)
        return Paren(Select(Paren(BinOp("&", q, Lit(2, suffix="u"))), Neg(y), y)), tf, terr + math.pi / 2 * u_err

    def _shared_sin(self, a: Sig, func: str) -> tuple[Expr, int, float] | None:
        """sin or cos of a wide angle range from one sin table on [lo, hi + pi/2], read at a (sin)
        or at a + pi/2 (cos): sin and cos of an angle share the table, and neither needs the
        quadrant method's product and mirroring. None if a + pi/2 would not fit its raw."""
        a = self.fine(a)
        lo, hi = a.lo, a.hi + math.pi / 2
        raws = self.raw_bounds(a)
        off, off_err = const_raw(math.pi / 2, a.frac, 32)
        if raws is None or raws[1] + off >= 2 ** 31 or (hi + a.err) * 2.0 ** a.frac >= 2.0 ** 31:
            return None
        if func == "cos":
            x = self.temp(BinOp("+", a.name, Lit(off, 32)))
            a = Sig(x, a.frac, a.lo + math.pi / 2, hi, a.alpha + off_err, a.beta)
            raws = (raws[0] + off, raws[1] + off)
        expr, fr, err, _ = self.lookup("sin", a, lo, hi, raws=raws)
        return expr, fr, err

    def _trig(self, ins, rng, a, func):
        wide = func in ("sin", "cos") and a.hi - a.lo > WIDE_TRIG_SPAN
        quad = (self._shared_sin(a, func) or self._quadrant_trig(a, func)) if wide else None
        if quad is not None:
            expr, fr, err = quad
        else:
            expr, fr, err, _ = self.lookup(func, a, a.lo, a.hi)
        self.finish(ins, rng, expr, fr, err, 0.0, func)

    def op_sin(self, ins, rng, a):
        self._trig(ins, rng, a, "sin")

    def op_cos(self, ins, rng, a):
        self._trig(ins, rng, a, "cos")

    def op_asin(self, ins, rng, a):
        self._trig(ins, rng, a, "asin")

    def op_sqrt1msq(self, ins, rng, a):
        self._trig(ins, rng, a, "sqrt1msq")

    def op_sec(self, ins, rng, a):
        self._trig(ins, rng, a, "sec")

    def op_rsqrt1msq(self, ins, rng, a):
        self._trig(ins, rng, a, "rsqrt1msq")

    # reciprocal / division -----------------------------------------------------------------
    def recip(self, b: Sig, where: str) -> Sig:
        """1/b for b of one sign: normalise b's raw into [2^29, 2^30) by a short binary search of
        constant shifts (k), look 1/M up in the shared table on M in [0.5, 1), shift by k."""
        b = self.fine(b)
        neg = b.hi < 0
        lo, hi = (-b.hi, -b.lo) if neg else (b.lo, b.hi)
        e_lo = b.alpha + b.beta * lo
        if lo <= e_lo:  # at this precision the bound cannot exclude a zero denominator
            self.failures.append(f"{where}: denominator range [{b.lo:.6g}, {b.hi:.6g}] too close to zero for its "
                                 f"error bound ({e_lo:.3g})")
            e_lo = lo / 2
        raw_min = (lo - e_lo) * 2.0 ** b.frac
        kmax = max(0, math.ceil(29 - math.log2(raw_min)))
        m, k, ksum = self._normalise(Neg(b.name) if neg else b.name, [s for s in (16, 8, 4, 2, 1) if s <= kmax])
        mant = Sig(m, 30, 0.5, 1.0)  # normalised: its raw in [2^29, 2^30)
        expr, rfrac, terr, t = self.lookup("recip", mant, 0.5, 1.0, raws=(1 << 29, (1 << 30) - 1))
        f_r = self.out_frac(1.0 / lo, 0.0)
        # 1/b = (1/M) 2^(frac_b + k - 30): raw at f_r = R >> (rfrac + 30 - frac_b - f_r - k)
        c = rfrac + 30 - b.frac - f_r
        r = self.temp(Call("qg_shr_in", (expr, Cast("int8_t", Paren(BinOp("-", Lit(c), k))), Lit(c - ksum), Lit(c))))
        rel_tab = terr  # absolute error on 1/M, and 1/M >= 1
        g = b.alpha / (lo - e_lo) + b.beta / (1.0 - b.alpha / lo - b.beta)  # relative error of 1/b~ vs 1/b
        beta = g + rel_tab * (1.0 + g)
        return Sig(Paren(Neg(r)) if neg else r, f_r, -1.0 / lo if neg else 1.0 / hi, -1.0 / hi if neg else 1.0 / lo,
                   lsb(f_r), beta)

    def op_inv(self, ins, rng, a):
        r = self.recip(a, self.where(ins))
        self.define(ins.out, r.name, r.frac, rng, r.alpha, r.beta, "inv")

    def op_div(self, ins, rng, a, b):
        if b.const is not None:
            raise EmitError(f"{self.where(ins)}: division by a constant should have been strength-reduced")
        r = self.recip(b, self.where(ins))
        if a.const is not None and a.const == 1.0:
            self.define(ins.out, r.name, r.frac, rng, r.alpha, r.beta, "div")
            return
        # c = a r: |a| |r err| <= |a| (alpha_r + beta_r |r|) = alpha_r |a| + beta_r |c|
        expr, fp, alpha, beta = self.product(a, r, self.levels.get(ins.out, 0))
        self.share[ins.out] = self.last_share
        self.finish(ins, rng, expr, fp, alpha, beta, "div")

    # comparisons and selection (discontinuous: a flip of the condition costs the whole jump) ----
    def _compare(self, ins, rng, a: Sig, b: Sig, cmp: str) -> None:
        f_w = min(x.frac if x.const is None else frac_bits(x.const) for x in (a, b))
        ea = shift(a.name, a.frac, f_w)[0] if a.const is None else Lit(const_raw(a.const, f_w, 32)[0], 32)
        eb = shift(b.name, b.frac, f_w)[0] if b.const is None else Lit(const_raw(b.const, f_w, 32)[0], 32)
        one = 1 << 29
        sure = (a.hi + a.err < b.lo - b.err) or (a.lo - a.err > b.hi + b.err)
        self.define(ins.out, Paren(Select(Paren(BinOp(cmp, ea, eb)), Lit(one, 32), Lit(0, 32))), 29, rng, 0.0 if sure else 1.0, 0.0, ins.op)

    def op_lt(self, ins, rng, a, b):
        self._compare(ins, rng, a, b, "<")

    def op_le(self, ins, rng, a, b):
        self._compare(ins, rng, a, b, "<=")

    def op_not(self, ins, rng, a):
        self.define(ins.out, Paren(Select(Paren(BinOp("==", a.name, Lit(0))), Lit(1 << 29, 32), Lit(0, 32))), 29, rng, 1.0 if a.err > 0 else 0.0, 0.0, "not")

    def op_if_else_zero(self, ins, rng, c, x):
        if x.const is not None:
            raw, _ = const_raw(x.const, frac_bits(x.const), 32)
            self.define(ins.out, Paren(Select(Paren(BinOp("!=", c.name, Lit(0))), Lit(raw, 32), Lit(0, 32))), frac_bits(x.const), rng,
                        abs(x.const) if c.err > 0 else 0.0, 0.0, "if_else_zero")
            return
        flip = x.mag if c.err > 0 else 0.0
        self.keep(self.define(ins.out, Paren(Select(Paren(BinOp("!=", c.name, Lit(0))), x.name, Lit(0, 32))), x.frac, rng, x.err + flip, 0.0,
                              "if_else_zero"), x)
