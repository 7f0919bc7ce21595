"""Every figure quadgen draws, in one module: the chapter's figures 4-6 for any set of flights
(3-D path, x/y/z against time, errors; one column per law, side by side as in the chapter), the
pitch/roll step responses of run CSVs (`quadgen plot`, `experiment`), a PIL flight
(`quadgen pil`) and the Monte Carlo box plot (`quadgen robust`). Each PNG is written under a
temporary name and moved into place.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadgen.atomic import atomic_write  # noqa: E402

if TYPE_CHECKING:
    from quadgen.codegen.sim import Flight

AXES = ("x", "y", "z")


def save(fig, path: Path, title: str | None = None, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` as PNG (atomically) and close it."""
    try:
        if title:
            fig.suptitle(title)
        with atomic_write(path, mode="wb") as handle:
            fig.savefig(handle, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)


def path_figure(flights: list[Flight], path: Path) -> Path:
    fig = plt.figure(figsize=(5 * len(flights), 4.6))
    for k, f in enumerate(flights):
        ax = fig.add_subplot(1, len(flights), k + 1, projection="3d")
        ax.plot(*f.reference[:, :3].T, "--", color="tab:red", lw=1.2, label="desired")
        ax.plot(*f.state[:, :3].T, color="tab:blue", lw=1.0, label="actual")
        ax.set_title(f"{f.law}: 3-D path ({f.scenario})")
        ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return save(fig, path)


def axes_figure(flights: list[Flight], path: Path, errors: bool = False) -> Path:
    fig, grid = plt.subplots(3, len(flights), figsize=(5 * len(flights), 7), sharex=True, squeeze=False)
    for k, f in enumerate(flights):
        for i, axis in enumerate(AXES):
            ax = grid[i][k]
            if errors:
                ax.plot(f.t, (f.reference[:, i] - f.state[:, i]) * 100, color="tab:purple", lw=0.9)
                ax.set_ylabel(f"e_{axis} (cm)")
            else:
                ax.plot(f.t, f.reference[:, i], "--", color="tab:red", lw=1.2, label="desired")
                ax.plot(f.t, f.state[:, i], color="tab:blue", lw=1.0, label="actual")
                ax.set_ylabel(f"{axis} (m)")
            ax.grid(alpha=0.3)
        grid[0][k].set_title(f"{f.law}: {'tracking errors' if errors else 'x, y, z'}")
        grid[-1][k].set_xlabel("t (s)")
    if not errors:
        grid[0][0].legend(fontsize=8)
    fig.tight_layout()
    return save(fig, path)


def write_figures(flights: list[Flight], out_dir: Path, prefix: str = "") -> list[Path]:
    out_dir = Path(out_dir)
    return [
        path_figure(flights, out_dir / f"{prefix}path3d.png"),
        axes_figure(flights, out_dir / f"{prefix}xyz.png"),
        axes_figure(flights, out_dir / f"{prefix}errors.png", errors=True),
    ]


def pil_figure(flight: "Flight", attitude: list, path: Path) -> Path:
    """A PIL flight: the seed's path and position errors, or a bench/hover run's roll and pitch
    (true, setpoints, the firmware's ATTITUDE estimate: ``attitude`` [(t, message)]) over U2/U3."""
    if flight.scenario == "seed":
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
        ax[0].plot(flight.reference[:, 0], flight.reference[:, 1], "--", label="reference")
        ax[0].plot(flight.state[:, 0], flight.state[:, 1], label="flown (PIL)")
        ax[0].set_xlabel("x (m)")
        ax[0].set_ylabel("y (m)")
        ax[0].set_aspect("equal")
        ax[0].legend(loc="best", fontsize=8)
        err = flight.reference[:, :3] - flight.state[:, :3]
        for i, axis in enumerate(AXES):
            ax[1].plot(flight.t, err[:, i] * 100, label=f"e_{axis}")
        ax[1].set_ylim(-5, 5)
        ax[1].set_xlabel("t (s, from the arming)")
        ax[1].set_ylabel("position error (cm)")
        ax[1].legend(loc="best", fontsize=8)
        fig.tight_layout()
        return save(fig, path, f"PIL {flight.law}: seed spiral, full cascade on the simulated MEGA", dpi=100)
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for col, name in ((6, "phi"), (7, "theta")):
        ax[0].plot(flight.t, np.degrees(flight.state[:, col]), label=f"{name} (true)")
    ax[0].plot(flight.t, np.degrees(flight.command[:, 4]), "--", label="phi_d")
    ax[0].plot(flight.t, np.degrees(flight.command[:, 5]), "--", label="theta_d")
    if attitude:
        from quadgen.host.mavframe import attitude_model
        model = [attitude_model(m) for _, m in attitude]   # NED/FRD on the link, the model's frame here
        ax[0].plot([t for t, _ in attitude], [np.degrees(a[0]) for a in model], ":", label="phi (firmware)")
        ax[0].plot([t for t, _ in attitude], [np.degrees(a[1]) for a in model], ":", label="theta (firmware)")
    ax[0].set_ylabel("deg")
    ax[0].legend(loc="best", fontsize=8)
    ax[1].plot(flight.t, flight.command[:, 1], label="U2 (flown)")
    ax[1].plot(flight.t, flight.command[:, 2], label="U3 (flown)")
    ax[1].set_ylabel("N m")
    ax[1].set_xlabel("t (s)")
    ax[1].legend(loc="best", fontsize=8)
    fig.tight_layout()
    return save(fig, path, f"PIL {flight.law}: {flight.scenario}", dpi=100)


def robust_boxplot(records: list[dict], laws, path: Path) -> Path:
    """The Monte Carlo runs' RMS errors per axis after settling, per law (whiskers p1-p99)."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 4), sharey=True)
    for ax, axis in zip(axes, AXES):
        data = [[r["metrics"][f"rms_{axis}"] * 100 for r in records
                 if r["law"] == law and r["metrics"].get(f"rms_{axis}") is not None] for law in laws]
        data = [d if d else [math.nan] for d in data]
        ax.boxplot(data, whis=(1, 99))
        ax.set_xticks(range(1, len(laws) + 1), laws)
        ax.set_yscale("log")
        ax.set_title(f"RMS error {axis} after settling")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("cm (whiskers p1-p99)")
    fig.tight_layout()
    return save(fig, path)


STEP_AXES = (("theta", "pitch", "U3"), ("phi", "roll", "U2"))


def step_figure(runs: list[dict], labels: list[str], metrics: list[dict], texts: list[dict], path: Path,
                title: str | None = None) -> Path:
    """Pitch and roll of run CSVs (``runs``: {column: array}) against their setpoints, U3/U2 below,
    overlaid; ``metrics`` [{axis: StepMetrics or None}] marks each peak, ``texts`` [{axis: str}]
    is each run's annotation."""
    fig, axs = plt.subplots(2, 2, figsize=(12, 7), sharex="col", gridspec_kw={"height_ratios": [2, 1]},
                            layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (run, label) in enumerate(zip(runs, labels)):
        c = colors[k % len(colors)]
        for col, (axis, name, torque) in enumerate(STEP_AXES):
            ax, axu = axs[0, col], axs[1, col]
            t = run["t"]
            ax.plot(t, np.degrees(run[axis]), color=c, lw=1.3, label=label)
            ref = run.get(f"{axis}_d")
            if ref is not None and np.isfinite(ref).any():
                ax.plot(t, np.degrees(ref), color=c, lw=1.0, ls="--", label=f"{label} setpoint")
            m = metrics[k][axis]
            ax.text(0.01, 0.97 - 0.07 * k, f"{label}: {texts[k][axis]}", transform=ax.transAxes,
                    va="top", fontsize=8, color=c,
                    bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=c, alpha=0.8))
            if m is not None and not math.isnan(m.overshoot_pct) and m.overshoot_pct > 0.5:
                ax.plot([m.t_peak], [math.degrees(m.peak)], marker="v", color=c, ms=6)
            u = run.get(torque)
            if u is not None and np.isfinite(u).any():
                axu.plot(t, u, color=c, lw=1.0, label=label)
            ax.set_ylabel(f"{name} {'θ' if axis == 'theta' else 'φ'} (deg)")
            ax.grid(True, alpha=0.3)
            axu.set_ylabel(f"{torque} (N·m)")
            axu.set_xlabel("t (s)")
            axu.grid(True, alpha=0.3)
            ax.set_title(f"{name} response")
    for ax in axs[0]:  # headroom for the metric boxes, one line per run
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + (hi - lo) * 0.09 * (len(runs) + 0.5))
    for ax in axs.flat:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="lower right", fontsize=7)
    return save(fig, path, title)
