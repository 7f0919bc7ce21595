"""Summaries of a Monte Carlo sweep: success rates, RMS percentiles, failures, the SMC offset;
written as summary.json, robust_table.md and robust_boxplot.png (all atomically)."""
from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from quadgen.atomic import atomic_write
from quadgen.codegen.laws import registry

AXES = ("x", "y", "z")
PERCENTILES = (50, 90, 99)
FAILURE_KINDS = (("diverged", "diverged"), ("never converged", "not converged"),
                 ("saturated", "saturated > 1 s"), ("tilt", "tilt over limit"))


def thrust_mismatch(record: dict) -> float:
    """delta = (m_true/m_nom) / (b_true/b_nom) - 1: the extra thrust acceleration (in g) the
    controller must find, since it computes U1 with the nominal m and mixes with the nominal b."""
    f = record["draw"]["factors"]
    return f["m"] / f["b"] - 1.0


def smc_predicted_offset(delta: np.ndarray, gains, boundary: float, g: float) -> np.ndarray:
    """Steady z error of the SMC z channel (no integrator) on a plant needing g*delta more
    acceleration: K c e + Q sat(c e / boundary) = g delta (de = 0 at steady state)."""
    c, K, Q = gains[:3]  # with an integral surface (gains[3] > 0) the offset is zero instead
    if len(gains) > 3 and gains[3] > 0:
        return np.zeros_like(np.asarray(delta, dtype=float))
    need = g * np.asarray(delta, dtype=float)
    linear = need / (c * (K + Q / boundary))
    outside = np.abs(need) > Q + K * boundary
    return np.where(outside, (need - Q * np.sign(need)) / (c * K), linear)


def smc_offset_check(records: list[dict], gains, g: float) -> dict:
    """The sliding mode's steady z offset against its reaching-law prediction (steady runs)."""
    measured = [(thrust_mismatch(r), r["metrics"]["mean_z"]) for r in records if _steady(r)]
    if not measured:
        return {}
    d, z = np.array(measured).T
    pred = smc_predicted_offset(d, gains["z"], gains["boundary"], g)
    return {"predicted": ("e = (g delta - Q sgn delta)/(c K) outside the boundary layer, "
                          "g delta/(c (K + Q/boundary)) inside; delta = (m/m0)/(b/b0) - 1"),
            "prediction_rms_error_cm": float(np.sqrt(np.mean((z - pred) ** 2)) * 100)}


def _percentiles(values: list[float]) -> dict:
    vals = np.array([v for v in values if v is not None and math.isfinite(v)])
    if len(vals) == 0:
        return {f"p{p}": None for p in PERCENTILES}
    return {f"p{p}": float(np.percentile(vals, p)) for p in PERCENTILES}


def _steady(r: dict) -> bool:
    """A run whose mean z error is a steady offset: finite, rotors never held at a limit > 1 s,
    tilt within the limit (otherwise the vehicle lacked authority and the 'offset' is a fall)."""
    return r["metrics"].get("mean_z") is not None and not any(
        k in reason for reason in r["reasons"] for k in ("saturated", "tilt", "diverged"))


def _offset_fit(records: list[dict]) -> dict:
    pts = [(thrust_mismatch(r), r["metrics"]["mean_z"]) for r in records if _steady(r)]
    if not pts:
        return {"n": 0, "slope_m_per_unit": None, "per_10pct_cm": None, "abs_p50_cm": None, "abs_max_cm": None}
    d, z = np.array(pts).T
    out = {"n": len(pts), "slope_m_per_unit": None, "per_10pct_cm": None,
           "abs_p50_cm": float(np.median(np.abs(z)) * 100), "abs_max_cm": float(np.max(np.abs(z)) * 100)}
    if len(pts) >= 3 and np.ptp(d) > 0:  # a line through fewer points says nothing
        slope, intercept = np.polyfit(d, z, 1)
        out.update(slope_m_per_unit=float(slope), intercept_m=float(intercept), per_10pct_cm=float(slope * 10))
    return out


def summarise(records: list[dict], laws, runs: int, settings, cfg, key: str) -> dict:
    per_law = {}
    for law in laws:
        recs = sorted((r for r in records if r["law"] == law), key=lambda r: r["run"])
        ok = [r for r in recs if r["ok"]]
        failures = [r for r in recs if not r["ok"]]
        kinds = {label: sum(any(k in reason for reason in r["reasons"]) for r in failures)
                 for k, label in FAILURE_KINDS}
        entry = {
            "runs": len(recs),
            "successes": len(ok),
            "success_rate": len(ok) / len(recs) if recs else None,
            "rms_m": {axis: _percentiles([r["metrics"][f"rms_{axis}"] for r in recs]) for axis in AXES},
            "failure_kinds": kinds,
            "z_offset": _offset_fit(recs),
            "failures": [{"run": r["run"], "reasons": r["reasons"], "draw": r["draw"]} for r in failures],
        }
        rec = registry.record(law)
        if rec.report is not None and recs:
            entry["z_offset"].update(rec.report(entry, recs, cfg))
        per_law[law] = entry
    return {"key": key, "runs_requested": runs, "settings": asdict(settings), "config": cfg.source,
            "tilt_limit_deg": _tilt_limit(cfg), "laws": per_law}


def _tilt_limit(cfg) -> float:
    from quadgen.codegen.robust import tilt_limit_deg
    return tilt_limit_deg(cfg)


def _cm(v) -> str:
    return "-" if v is None else f"{v * 100:.2f}"


def format_table(summary: dict) -> str:
    s = summary["settings"]
    head = (f"Monte Carlo on the {s['scenario']} scenario: mismatch +-{s['mismatch'] * 100:g} % on m, Ixx, Iyy, Izz, b, d; "
            f"rotor lag 0-{s['tau_max'] * 1e3:g} ms; wind {s['wind']:g} m/s (Dryden-like + 1-cosine gusts); "
            f"IMU noise {'on' if s['noise'] else 'off'}; seed {s['seed']}; tilt limit {summary['tilt_limit_deg']:.1f} deg")
    cols = ["law", "runs", "success", *(f"rms {a} p50/p90/p99 cm" for a in AXES), "z offset per +10 % m/b (cm, steady runs)",
            "failures: not conv / sat / tilt / diverged"]
    lines = [head, "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for law, e in summary["laws"].items():
        rate = "-" if e["success_rate"] is None else f"{e['success_rate'] * 100:.1f} %"
        rms = ["/".join(_cm(e["rms_m"][a][f"p{p}"]) for p in PERCENTILES) for a in AXES]
        off = e["z_offset"].get("per_10pct_cm")
        k = e["failure_kinds"]
        lines.append("| " + " | ".join([law, str(e["runs"]), rate, *rms, "-" if off is None else f"{off:+.2f}",
                                         f"{k['not converged']} / {k['saturated > 1 s']} / {k['tilt over limit']} / {k['diverged']}"]) + " |")
    for law, e in summary["laws"].items():
        z = e["z_offset"]
        if z.get("prediction_rms_error_cm") is not None:
            lines += ["", f"{law} (no integrator) keeps a steady z offset: |mean z error| p50 {z['abs_p50_cm']:.1f} cm, "
                          f"max {z['abs_max_cm']:.1f} cm; the reaching-law prediction ({z['predicted']}) "
                          f"matches it within {z['prediction_rms_error_cm']:.2f} cm rms over {z['n']} draws "
                          "(runs that saturated, over-tilted or diverged left out)."]
    lines += ["", "RMS percentiles over every finite run (failed ones included), errors after the scenario's settle time."]
    return "\n".join(lines)


def _failure_lines(summary: dict, limit: int = 10) -> list[str]:
    lines = []
    for law, e in summary["laws"].items():
        if not e["failures"]:
            continue
        lines += ["", f"### {law}: {len(e['failures'])} failed draws" + (f" (first {limit})" if len(e["failures"]) > limit else ""), ""]
        for f in e["failures"][:limit]:
            d = f["draw"]
            fac = " ".join(f"{k} x{v:.3f}" for k, v in d["factors"].items())
            lines.append(f"- run {f['run']}: {'; '.join(f['reasons'])} - {fac}, tau {d['tau_rotor_ms']:.1f} ms, "
                         f"wind {d['wind_mps']:g} m/s")
    return lines


def write_reports(summary: dict, records: list[dict], out: Path) -> None:
    from quadgen.codegen.robust import BOXPLOT_FILE, SUMMARY_FILE, TABLE_FILE
    out = Path(out)
    with atomic_write(out / SUMMARY_FILE) as handle:
        json.dump(summary, handle, indent=2)
        handle.write("\n")
    with atomic_write(out / TABLE_FILE) as handle:
        handle.write("\n".join([format_table(summary), *_failure_lines(summary), ""]))
    from quadgen.codegen.report.figures import robust_boxplot
    robust_boxplot(records, list(summary["laws"]), out / BOXPLOT_FILE)
