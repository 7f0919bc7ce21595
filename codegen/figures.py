"""The chapter's figures 4-6 for any set of flights: 3-D path, x/y/z against time, errors.

One PNG per figure, one column per law, so the laws sit side by side as in the chapter.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from quadgen.atomic import atomic_write  # noqa: E402
from quadgen.codegen.sim import Flight  # noqa: E402

AXES = ("x", "y", "z")


def _save(fig, path: Path) -> Path:
    with atomic_write(path, mode="wb") as handle:
        fig.savefig(handle, format="png", dpi=110)
    plt.close(fig)
    return path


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
    return _save(fig, path)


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
    return _save(fig, path)


def write_figures(flights: list[Flight], out_dir: Path, prefix: str = "") -> list[Path]:
    out_dir = Path(out_dir)
    return [
        path_figure(flights, out_dir / f"{prefix}path3d.png"),
        axes_figure(flights, out_dir / f"{prefix}xyz.png"),
        axes_figure(flights, out_dir / f"{prefix}errors.png", errors=True),
    ]
