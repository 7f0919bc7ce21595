"""Step-response metrics: the one definition every report uses (`quadgen pil`, `quadgen plot`,
`quadgen experiment`, the PIL tests).

For a response y(t) to a setpoint step at ``t_step`` from the value ``start`` towards ``target``,
over the window [t_step, t_end]:

- steady state (``final``): the mean of y over the tail window, the last ``TAIL_FRACTION`` (10 %)
  of the window's samples;
- travel: final - start (the way the response actually went, whatever the step's sign);
- overshoot (%): how far the peak goes past the steady state, against the travel,
  100 (peak - final) / travel, 0 if the response never passes its steady state;
- rise time (s): from 10 % to 90 % of the travel, each crossing interpolated linearly between
  samples (nan if the response never reaches 90 %);
- steady-state error: target - final.

These are the usual control-textbook definitions (overshoot and rise time against the final
value's change, as in Ogata's *Modern Control Engineering*): for the second-order response wn^2 / (s^2 + 2 zeta wn s + wn^2) the overshoot is
100 exp(-zeta pi / sqrt(1 - zeta^2)) whatever the sampling.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadgen.errors import QuadgenError

TAIL_FRACTION = 0.1          # the steady state's window: the last 10 % of the samples after the step
RISE = (0.1, 0.9)            # rise time from 10 % to 90 % of the travel


class StepResponseError(QuadgenError):
    """A record too short to measure a step response in."""


@dataclass
class StepMetrics:
    t_step: float
    start: float          # value before the step
    target: float         # setpoint after the step
    final: float          # steady state: mean over the tail window
    overshoot_pct: float  # 100 (peak - final) / (final - start), 0 if no overshoot; nan if no travel
    rise_time: float      # 10 % -> 90 % of the travel, interpolated (s); nan if never reached
    ss_error: float       # target - final
    peak: float
    t_peak: float

    def as_dict(self) -> dict[str, float]:
        """The summary fields of a run's JSON (seconds and the response's own unit)."""
        return {"overshoot_pct": self.overshoot_pct, "rise_time_s": self.rise_time,
                "steady_state_error": self.ss_error}


def _crossing(t: np.ndarray, z: np.ndarray, level: float) -> float:
    """First time the normalised (rising) response z reaches ``level``, interpolated linearly
    between samples; nan if it never does."""
    above = np.nonzero(z >= level)[0]
    if above.size == 0:
        return math.nan
    k = int(above[0])
    if k == 0:
        return float(t[0])
    z0, z1 = z[k - 1], z[k]
    return float(t[k - 1] + (level - z0) * (t[k] - t[k - 1]) / (z1 - z0))


def step_metrics(t, y, target: float, t_step: float | None = None, start: float | None = None,
                 t_end: float | None = None, tail: float = TAIL_FRACTION,
                 rise: tuple[float, float] = RISE) -> StepMetrics:
    """Metrics of the step response ``y(t)`` towards ``target`` (the module's definitions).

    The step happens at ``t_step`` (default t[0]) and the window closes at ``t_end`` (default the
    last sample); ``start`` is the value before the step (default y at t_step)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.size < 3 or t.size != y.size:
        raise StepResponseError("a step response needs at least 3 samples of t and y, as many of each")
    if t_step is None:
        t_step = float(t[0])
    sel = (t >= t_step) & (t <= (t[-1] if t_end is None else t_end))
    ts, ys = t[sel], y[sel]
    if ts.size < 3:
        raise StepResponseError(f"fewer than 3 samples between the step at t={t_step:g} s and the window's end")
    if start is None:
        start = float(ys[0])
    n_tail = max(1, int(round(tail * ts.size)))
    final = float(np.mean(ys[-n_tail:]))
    travel = final - start
    if abs(travel) < 1e-12:
        return StepMetrics(t_step, start, target, final, math.nan, math.nan, target - final,
                           float(ys[0]), float(ts[0]))
    z = (ys - start) / travel  # 0 -> 1, rising, whatever the step's sign
    kp = int(np.argmax(z))
    over = max(0.0, float(z[kp]) - 1.0) * 100.0
    r_lo, r_hi = _crossing(ts, z, rise[0]), _crossing(ts, z, rise[1])
    return StepMetrics(t_step, start, target, final, over, r_hi - r_lo, target - final,
                       float(ys[kp]), float(ts[kp]))
