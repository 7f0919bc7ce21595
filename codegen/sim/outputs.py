"""What `quadgen sim` (and `sil`, `pil`) write: one CSV and one JSON per law, PNG figures.

The CSV columns are the run-log contract shared with the board telemetry, so `quadgen plot`
overlays any of them: one row per controller tick, the state at time t and the command computed
from it (held until the next row), SI units and radians, w in rad/s as flown.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from quadgen.atomic import atomic_write
from quadgen.codegen.sim import Flight

RUN_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi",
               "x_d", "y_d", "z_d", "psi_d", "phi_d", "theta_d", "U1", "U2", "U3", "U4",
               "w1", "w2", "w3", "w4")


def flight_table(flight: Flight) -> np.ndarray:
    """The flight as rows in RUN_COLUMNS order."""
    return np.column_stack([flight.t, flight.state, flight.reference[:, :4], flight.command[:, 4:6],
                            flight.command[:, :4], flight.rotor_speeds])


def write_csv(flight: Flight, path: Path) -> None:
    with atomic_write(path, newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(RUN_COLUMNS)
        for row in flight_table(flight):
            writer.writerow([f"{v:.9g}" for v in row])


def _json_number(v: float):
    return None if isinstance(v, float) and math.isnan(v) else v


def flight_summary(flight: Flight, metrics: dict[str, float], **extra) -> dict:
    from quadgen.codegen.model.params import QUAD_KEYS
    return {
        "law": flight.law,
        "scenario": flight.scenario,
        "ctrl_rate_hz": flight.ctrl_rate,
        "duration_s": float(flight.t[-1] + 1.0 / flight.ctrl_rate),
        "metrics": {k: _json_number(v) for k, v in metrics.items()},
        "params": {k: flight.params[k] for k in QUAD_KEYS},
        **extra,
    }


def write_json(summary: dict, path: Path) -> None:
    with atomic_write(path) as handle:
        json.dump(summary, handle, indent=2, sort_keys=False)
        handle.write("\n")


def read_run_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read any run CSV (sim, sil, pil, board) into columns by name."""
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = [[float(v) if v not in ("", "nan") else math.nan for v in row] for row in reader]
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


TABLE_COLUMNS = (("rms_x", "rms x cm", 100), ("rms_y", "rms y cm", 100), ("rms_z", "rms z cm", 100),
                 ("max_x", "max x cm", 100), ("max_y", "max y cm", 100), ("max_z", "max z cm", 100),
                 ("converge_time", "conv s", 1), ("peak_tilt_deg", "tilt deg", 1),
                 ("saturation_share", "sat %", 100), ("chattering", "TV U2-4/s", 1))


def format_table(summaries: list[dict]) -> str:
    """The metrics of several flights as a fixed-width comparison table."""
    head = f"{'law':<13}" + "".join(f"{label:>11}" for _, label, _ in TABLE_COLUMNS)
    lines = [head, "-" * len(head)]
    for s in summaries:
        cells = []
        for key, _, scale in TABLE_COLUMNS:
            v = s["metrics"][key]
            cells.append(f"{'never':>11}" if v is None else f"{v * scale:>11.3f}")
        lines.append(f"{s['law']:<13}" + "".join(cells))
    return "\n".join(lines)


def write_run(flights: list[Flight], out_dir: Path, **extra) -> list[dict]:
    """CSV + JSON per flight and the three figures; returns the JSON summaries."""
    from quadgen.codegen.report.figures import write_figures
    from quadgen.codegen.sim.metrics import compute_metrics

    out_dir = Path(out_dir)
    summaries = []
    for f in flights:
        summary = flight_summary(f, compute_metrics(f), **extra)
        write_csv(f, out_dir / f"{f.law}.csv")
        write_json(summary, out_dir / f"{f.law}.json")
        summaries.append(summary)
    write_figures(flights, out_dir)
    return summaries
