"""The cheapest multiply precision levels (and int16 signals) that keep every output's error
bound: an integer programme.

cfixed.analyse finds a feasible allocation greedily (raise the products feeding an output over
budget, then lower what is not needed). Which products to raise is a covering problem that the
greedy order does not solve well. Here each product's effect on every output bound is measured
at each level, one change at a time from the greedy allocation; the bounds are taken as additive
in those effects, and the allocation of the fewest multiply cycles (LEVEL_CYCLES) under that
model is solved exactly (scipy's milp, HiGHS, deterministic). The model is only nearly linear,
and a product's level also moves the shifts after it: a solution is kept only if, emitted, its
real bounds hold and its whole code's estimate (cost.estimate) is lower. The same programme may
also make values int16 signals (`savings`): binary choices beside the levels, each with its
measured effect on the bounds and its estimated saving, the solution settled by single moves.
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Callable

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

# AVR cycles of a product at level 0, 1, 2, 3 (qg_mul; qg_mulw; qg_mul24, qg_sq24 or qg_mulk; qg_mulf, qg_sqf or qg_mulk), operand
# moves included: from the simavr PC profile of the smc step
LEVEL_CYCLES = (22, 53, 66, 80)
MARGINS = (1.0, 0.98, 0.95, 0.9)  # share of each output's room the model may use, tried in turn
MIN_GAIN = 40  # model cycles: below this a change is noise (register allocation moves the real
               # count by up to ~70 cycles either way, measured on backstepping's step)

# (levels, int16 values) -> (bound per output, emitted and every output in its format, estimated cycles)
Emitted = Callable[[dict[int, int], frozenset[int]], "tuple[np.ndarray, bool, int]"]
SHORT = -1  # the choice "this value is an int16 signal" (FixedEmitter's `narrow`)
SETTLE_PASSES = 8  # passes of single moves over the candidates at most (each ~85 emissions,
                   # ~0.8 s; the three laws settle in 2-4)


@contextlib.contextmanager
def _stdout_to_stderr():
    """HiGHS (inside scipy's milp) writes some diagnostics to the process's stdout from C++, past
    sys.stdout: point file descriptor 1 at stderr meanwhile, so a command's stdout (`quadgen bench
    --json`) stays its own."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def cheapest(levels: dict[int, int], products: list[int], emitted: Emitted, allow: np.ndarray,
             savings: dict[int, int] | None = None) -> tuple[dict[int, int], frozenset[int]] | None:
    """An allocation cheaper than `levels` (feasible: its bounds within `allow`, no int16 value)
    whose real bounds stay within `allow`: (levels, int16 values), or None. `savings` {value:
    estimated cycles it saves as an int16 signal}: each may be chosen as well, its effect on the
    bounds measured alone like a product's level (the saving is measured with every other one
    int16 too: an int16 value between int32 ones saves less, which the final emission checks)."""
    savings = savings or {}
    none: frozenset[int] = frozenset()
    ref, _, base = emitted(levels, none)
    # with int16 choices the levels start from the cheapest int32 allocation: they may only rise
    # (to make room for an int16 value), which halves the product effects to measure
    choices = [(v, lv) for v in products for lv in range(len(LEVEL_CYCLES)) if not savings or lv >= levels.get(v, 0)]
    choices += [(v, SHORT) for v in savings]
    effect = np.zeros((len(ref), len(choices)))
    for j, (v, lv) in enumerate(choices):
        if lv == SHORT:
            bounds, ok, _ = emitted(levels, frozenset({v}))
        elif lv != levels.get(v, 0):
            bounds, ok, _ = emitted({**levels, v: lv}, none)
        else:
            continue
        effect[:, j] = bounds - ref if ok else 1e9  # a choice that fails rules itself out
    cycles = np.array([-savings[v] if lv == SHORT else LEVEL_CYCLES[lv] - LEVEL_CYCLES[levels.get(v, 0)]
                       for v, lv in choices], float)
    one_each = np.zeros((len(products), len(choices)))
    for j, (v, lv) in enumerate(choices):
        if lv != SHORT:
            one_each[products.index(v), j] = 1.0
    constraints = [LinearConstraint(one_each, 1, 1)] if products else []
    # with int16 choices, the one solution settled (each settling is hundreds of emissions): the
    # first margin's whose real bounds hold, else the first margin's, repaired by _settle
    start = None
    for margin in MARGINS:
        room = np.maximum(margin * allow - ref, 0.0)  # the greedy allocation stays a solution
        with _stdout_to_stderr():
            res = milp(cycles, integrality=np.ones(len(choices)), bounds=Bounds(0, 1),
                       constraints=[*constraints, LinearConstraint(effect, -np.inf, room)])
        if res.x is None or res.fun > -MIN_GAIN:
            break
        picked = [choices[j] for j in range(len(choices)) if res.x[j] > 0.5]
        trial = {**levels, **{v: lv for v, lv in picked if lv != SHORT}}
        narrow = frozenset(v for v, lv in picked if lv == SHORT)
        bounds, ok, est = emitted(trial, narrow)
        holds = ok and np.all(bounds <= allow)
        if not savings:
            if holds and est < base:
                return trial, narrow
            continue
        if start is None or holds:
            start = (trial, narrow)
        if holds:
            break
    if start is not None:
        trial, narrow = start
        narrow = _settle(trial, narrow, sorted(savings), emitted, allow)
        bounds, ok, est = emitted(trial, narrow)
        if ok and np.all(bounds <= allow) and est < base:
            return trial, narrow
    return None


def _settle(levels: dict[int, int], narrow: frozenset[int], candidates: list[int], emitted: Emitted,
            allow: np.ndarray) -> frozenset[int]:
    """The programme's int16 values made feasible (dropped from the last while the real bounds are
    over, or an output leaves its format: the model is additive, the bounds are not quite), then
    moved one at a time (in or out) while that lowers the real estimate and keeps the bounds: the
    savings the programme used are those with every candidate int16, and an int16 value between
    int32 ones costs its conversions instead."""
    bounds, ok, est = emitted(levels, narrow)
    for v in sorted(narrow, reverse=True):
        if ok and np.all(bounds <= allow):
            break
        narrow = narrow - {v}
        bounds, ok, est = emitted(levels, narrow)
    if not (ok and np.all(bounds <= allow)):
        return narrow
    for _ in range(SETTLE_PASSES):
        improved = False
        for v in candidates:
            trial = narrow ^ {v}
            bounds, ok, cycles = emitted(levels, trial)
            if ok and np.all(bounds <= allow) and cycles < est:
                narrow, est, improved = trial, cycles, True
        if not improved:
            break
    return narrow
