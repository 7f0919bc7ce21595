"""A top view of a frame from the model's table (quadgen.codegen.model.FRAMES): each motor with
its number, place, ESC pin and spin, and the IMU chip's axes as [imu] rotation mounts it."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402

from quadgen.atomic import atomic_write  # noqa: E402
from quadgen.codegen.model import imu
from quadgen.codegen import model  # noqa: E402


def _page(v) -> tuple[float, float]:
    """Body (x forward, y left) -> the page seen from above (right, up): front at the top."""
    return -float(v[1]), float(v[0])


def frame_figure(frame: str, rotation: str, path: Path, title: str | None = None) -> Path:
    f = model.FRAMES[frame]
    fig, ax = plt.subplots(figsize=(5.6, 5.8))
    ax.set_aspect("equal")
    ax.axis("off")
    for r in f.rotors:
        px, py = _page(r.position)
        ax.plot([0, px], [0, py], color="0.35", lw=6, solid_capstyle="round", zorder=1)
        ax.add_patch(plt.Circle((px, py), 0.33, color="#cfe3f7" if r.spin > 0 else "#f7dccf", zorder=2))
        # the rotor's turn seen from above: a 270-degree arc with its head (clockwise for spin +1)
        angles = np.radians(np.linspace(120, 120 - 270, 40) if r.spin > 0 else np.linspace(60, 60 + 270, 40))
        xs, ys = px + 0.25 * np.cos(angles), py + 0.25 * np.sin(angles)
        ax.plot(xs[:-1], ys[:-1], color="k", lw=1.3, zorder=3)
        ax.add_patch(FancyArrowPatch((xs[-3], ys[-3]), (xs[-1], ys[-1]), arrowstyle="-|>", mutation_scale=13,
                                     color="k", lw=1.3, zorder=3))
        ax.text(px, py, str(r.number), ha="center", va="center", fontsize=15, weight="bold", zorder=4)
        spin = "CW" if r.spin > 0 else "CCW"
        out = np.hypot(px, py)
        lx, ly = px * (1 + 0.52 / out), py * (1 + 0.52 / out)       # outside the rotor, away from the centre
        ax.text(lx, ly, f"{r.number} {r.place}\nD{r.pin}, {spin}", ha="center", va="center", fontsize=9)
    # the IMU: its X and Y axes as mounted, Z up or down
    m = imu.matrix(rotation)
    for axis, col, name in ((0, "#c0392b", "X"), (1, "#27ae60", "Y")):
        v = m[:, axis]
        dx, dy = _page(v)
        if abs(dx) + abs(dy) < 1e-9:
            ax.text(0.05, -0.05 - 0.12 * axis, f"chip {name} {'up' if v[2] > 0 else 'down'}", fontsize=8, color=col)
            continue
        ax.annotate("", xy=(0.34 * dx, 0.34 * dy), xytext=(0, 0),
                    arrowprops=dict(arrowstyle="-|>", color=col, lw=2.2), zorder=5)
        ax.text(0.34 * dx + 0.1 * np.sign(dx) + 0.12 * dy, 0.34 * dy + 0.1 * np.sign(dy) - 0.12 * dx, name,
                color=col, ha="center", va="center", fontsize=10, weight="bold", zorder=5)
    z = m[:, 2]
    ax.add_patch(plt.Rectangle((-0.1, -0.1), 0.2, 0.2, fill=False, lw=1.5, zorder=5))
    face = "components up" if z[2] > 0.5 else "components down" if z[2] < -0.5 else "on its side"
    ax.text(0, -2.0, f"IMU chip: X red, Y green; [imu] rotation = \"{rotation}\" ({face})", ha="center", fontsize=9)
    ax.annotate("front", xy=(0, 1.95), xytext=(0, 1.72), ha="center", fontsize=10,
                arrowprops=dict(arrowstyle="-|>", lw=1.5))
    ax.set_xlim(-1.9, 1.9)
    ax.set_ylim(-2.15, 2.0)
    ax.set_title(title or f"[quad] frame = \"{frame}\", seen from above")
    fig.tight_layout()
    with atomic_write(path, mode="wb") as handle:
        fig.savefig(handle, format="png", dpi=100)
    plt.close(fig)
    return Path(path)
