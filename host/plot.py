"""Pitch/roll step responses against their setpoints (the chapter's figures 8-9), U2/U3 below,
with overshoot, rise time and steady-state error annotated (quadgen.codegen.sim.stepresponse's
definitions); any number of run CSVs overlaid
(sim, sil, pil or board telemetry: the shared run-log columns, radians)."""
from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

import numpy as np

from quadgen.codegen.sim.stepresponse import TAIL_FRACTION, StepMetrics, step_metrics
from quadgen.errors import QuadgenError


class PlotError(QuadgenError):
    """A run CSV that cannot be plotted (missing, empty, without t/phi/theta)."""


REQUIRED = ("t", "phi", "theta")


# --------------------------------------------------------------------------- metrics
def find_steps(t, ref, min_step: float = math.radians(0.5)) -> list[int]:
    """Indices where the setpoint jumps by at least ``min_step``."""
    ref = np.asarray(ref, float)
    if ref.size < 2:
        return []
    d = np.abs(np.diff(np.nan_to_num(ref, nan=0.0)))
    return [int(i) + 1 for i in np.nonzero(d >= min_step)[0]]


def axis_metrics(run: dict, axis: str, min_step: float = math.radians(0.5)) -> StepMetrics | None:
    """Metrics of the largest setpoint step of ``axis`` ('theta' or 'phi').

    Telemetry logs the setpoint as the board echoes it (ATTITUDE_TARGET at half the ATTITUDE
    rate), so the logged step can trail the response by a frame or two. The window therefore
    opens a margin (50 ms, at least 3 samples) before the logged step and closes the same margin
    before the next one; the start value is the steady state before the step (the mean of the previous
    segment's tail window)."""
    ref = run.get(f"{axis}_d")
    if ref is None:
        return None
    t, y = run["t"], run[axis]
    steps = find_steps(t, ref, min_step)
    if not steps:
        return None
    sizes = [abs(ref[i] - ref[i - 1]) for i in steps]
    j = int(np.argmax(sizes))
    i0 = steps[j]
    i1 = steps[j + 1] if j + 1 < len(steps) else len(t)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    m = max(3, int(math.ceil(0.05 / dt))) if dt > 0 else 3
    prev = steps[j - 1] if j > 0 else 0
    a, b = i0 - m, i1 - m if i1 < len(t) else i1
    if a <= prev or b - a < 3:
        a, b = i0 - 1, i1
    # a setpoint step, not a setpoint signal: it must hold (within 5 % of the step) until the
    # next step. Outer-loop outputs (phi_d/theta_d of a position scenario) are not steps.
    step = float(ref[i0] - ref[i0 - 1])
    held = ref[i0:i1]
    held = held[np.isfinite(held)]
    if held.size < 3 or np.max(np.abs(held - ref[i0])) > 0.05 * abs(step):
        return None
    seg = y[prev + (m if j > 0 else 0) : a]
    seg = seg[np.isfinite(seg)]
    start = float(np.mean(seg[-max(1, int(TAIL_FRACTION * seg.size)):])) if seg.size else float(y[a])
    return step_metrics(t[a:b], y[a:b], float(ref[i0]), t_step=float(t[a]), start=start)


# --------------------------------------------------------------------------- reading
def read_run(path: str | os.PathLike) -> dict:
    """A run CSV as {column: float array}; "nan" and empty cells become NaN."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            rows = list(reader)
    except OSError as exc:
        raise PlotError(f"cannot read {path}: {exc.strerror}") from None
    except (csv.Error, UnicodeDecodeError) as exc:
        raise PlotError(f"{path} is not a CSV file ({exc})") from None
    if not header:
        raise PlotError(f"{path} is empty: record or simulate a run first")
    header = [h.strip() for h in header]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise PlotError(f"{path} has no column {', '.join(missing)}: not a quadgen run CSV "
                        f"(sim/sil/pil/telemetry)")
    rows = [r for r in rows if len(r) == len(header)]  # a last line cut short while recording
    if not rows:
        raise PlotError(f"{path} has a header but no rows")

    def num(s: str) -> float:
        try:
            return float(s)
        except ValueError:
            return math.nan

    cols = list(zip(*rows))
    run = {h: np.array([num(v) for v in col]) for h, col in zip(header, cols)}
    run["_name"] = path.stem
    return run


# --------------------------------------------------------------------------- plotting
AXES = ("theta", "phi")


def _fmt_metrics(m: StepMetrics | None) -> str:
    if m is None:
        return "no step"
    rt = "n/a" if math.isnan(m.rise_time) else f"{m.rise_time * 1000:.0f} ms"
    os_ = "n/a" if math.isnan(m.overshoot_pct) else f"{m.overshoot_pct:.1f}%"
    ess = math.degrees(m.ss_error)
    return f"OS {os_}  tr {rt}  ess {0.0 if abs(ess) < 0.005 else ess:+.2f}°"


def plot_runs(paths, out: str | os.PathLike, labels=None, title: str | None = None) -> dict:
    """Write the figure to ``out`` (PNG, quadgen.codegen.report.figures.step_figure). Returns
    {label: {axis: metrics}}."""
    from quadgen.codegen.report.figures import step_figure

    runs = [read_run(p) for p in paths]
    labels = list(labels) if labels else [r["_name"] for r in runs]
    metrics = [{axis: axis_metrics(run, axis) for axis in AXES} for run in runs]
    step_figure(runs, labels, metrics, [{a: _fmt_metrics(m[a]) for a in m} for m in metrics], Path(out), title)
    return dict(zip(labels, metrics))


def live(paths, out, every_s: float = 1.0, timeout_s: float | None = None, log=None) -> int:
    """Re-render ``out`` every ``every_s`` while `quadgen telemetry` records: reads ``X.part``
    when the run is still being written, and stops once every run is complete (its .part gone
    and the final file there), or after ``timeout_s``. Returns the number of renders."""
    paths = [Path(p) for p in paths]
    t_end = None if timeout_s is None else time.monotonic() + timeout_s
    renders = 0
    while True:
        current, done = [], True
        for p in paths:
            part = p.with_name(p.name + ".part")
            if part.exists():
                current.append(part)
                done = False
            elif p.exists():
                current.append(p)
            else:
                done = False
        if current:
            try:
                plot_runs(current, out, labels=[p.stem for p in paths if
                                                p.exists() or p.with_name(p.name + ".part").exists()])
                renders += 1
                if log:
                    log(f"rendered {out} from {', '.join(str(c) for c in current)}")
            except PlotError:
                pass  # only a header so far: wait for rows
        if done and renders:
            return renders
        if t_end is not None and time.monotonic() >= t_end:
            if not renders:
                raise PlotError(f"--live: nothing to plot in {', '.join(map(str, paths))} after {timeout_s:g} s")
            return renders
        time.sleep(every_s)
