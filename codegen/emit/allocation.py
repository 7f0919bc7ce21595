"""The cheapest multiply precision levels that keep every output's error bound: an integer programme.

cfixed.analyse finds a feasible allocation greedily (raise the products feeding an output over
budget, then lower what is not needed). Which products to raise is a covering problem that the
greedy order does not solve well. Here each product's effect on every output bound is measured
at each level, one change at a time from the greedy allocation; the bounds are taken as additive
in those effects, and the allocation of the fewest multiply cycles (LEVEL_CYCLES) under that
model is solved exactly (scipy's milp, HiGHS, deterministic). The model is only nearly linear,
and a product's level also moves the shifts after it: a solution is kept only if, emitted, its
real bounds hold and its whole code's estimate (cost.estimate) is lower.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

# AVR cycles of a product at level 0, 1, 2, 3 (qg_mul; qg_mulw; qg_mul24, qg_sq24 or qg_mulk; qg_mulf, qg_sqf or qg_mulk), operand
# moves included: from the simavr PC profile of the smc step
LEVEL_CYCLES = (22, 53, 66, 80)
MARGINS = (1.0, 0.98, 0.95, 0.9)  # share of each output's room the model may use, tried in turn
MIN_GAIN = 40  # model cycles: below this a change is noise (register allocation moves the real
               # count by up to ~70 cycles either way, measured on backstepping's step)

# levels -> (bound per output, emitted and every output in its format, estimated cycles)
Emitted = Callable[[dict[int, int]], "tuple[np.ndarray, bool, int]"]


def cheapest(levels: dict[int, int], products: list[int], emitted: Emitted,
             allow: np.ndarray) -> dict[int, int] | None:
    """An allocation cheaper than `levels` (feasible: its bounds within `allow`) whose real bounds
    stay within `allow`, or None."""
    ref, _, base = emitted(levels)
    choices = [(v, lv) for v in products for lv in range(len(LEVEL_CYCLES))]
    effect = np.zeros((len(ref), len(choices)))
    for j, (v, lv) in enumerate(choices):
        if lv != levels.get(v, 0):
            bounds, ok, _ = emitted({**levels, v: lv})
            effect[:, j] = bounds - ref if ok else 1e9  # a level that fails rules itself out
    cycles = np.array([LEVEL_CYCLES[lv] - LEVEL_CYCLES[levels.get(v, 0)] for v, lv in choices], float)
    one_each = np.zeros((len(products), len(choices)))
    for j, (v, _) in enumerate(choices):
        one_each[products.index(v), j] = 1.0
    for margin in MARGINS:
        room = np.maximum(margin * allow - ref, 0.0)  # the greedy allocation stays a solution
        res = milp(cycles, integrality=np.ones(len(choices)), bounds=Bounds(0, 1),
                   constraints=[LinearConstraint(one_each, 1, 1), LinearConstraint(effect, -np.inf, room)])
        if res.x is None or res.fun > -MIN_GAIN:
            return None
        trial = {**levels, **{choices[j][0]: choices[j][1] for j in range(len(choices)) if res.x[j] > 0.5}}
        bounds, ok, est = emitted(trial)
        if ok and np.all(bounds <= allow) and est < base:
            return trial
    return None
