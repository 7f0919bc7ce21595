"""The firmware's loop budget: for each law and numeric back end, the highest inner-loop
rate the firmware holds with zero overruns over S simulated seconds armed on the bench (a rate
its start-up check refuses counts as not held), and the cycles per part at that rate: the longest
time per part (firmware counters) and the mean cycles per tick (harness profiler).
Used by `quadgen bench --loop` and bench/bench_pil.py."""
from __future__ import annotations

import tempfile
from pathlib import Path

from quadgen.pil.driver import PARTS, highest_rate_held

RATES = (1000, 800, 500, 400, 250, 200)  # tried from the top: a refused rate costs ~0.4 s simulated
FLIGHT_RATES = (800, 640, 500, 400, 250, 200, 160, 125)   # flight mode: the full cascade every tick


def loop_rows(laws, numerics, seconds: float = 10.0, rates=None, mode: str = "bench", params=None) -> list[dict]:
    """params: a configuration file (its [imu] rotation and ESC curve are flown: the rig's chip and
    ESCs match it), else the bundled one."""
    rows = []
    rates = rates or (FLIGHT_RATES if mode == "flight" else RATES)
    with tempfile.TemporaryDirectory() as tmp:
        for law in laws:
            for numeric in numerics:
                rate, tried = highest_rate_held(law, numeric, rates=rates, seconds=seconds,
                                                out=Path(tmp) / f"{law}_{numeric}", mode=mode, params=params)
                held = tried[-1] if rate else None
                rows.append({"law": law, "numeric": numeric, "mode": mode, "rate_hz": rate,
                             "refused": [b.rate_hz for b in tried if b.refused],
                             "max_cycles": held.max_cycles if held else {},
                             "mean_cycles": held.mean_cycles if held else {}})
    return rows


def format_loop_rows(rows: list[dict], seconds: float) -> str:
    head = (f"{'law':<13}{'numeric':<8}{'held Hz':>8}  " + "".join(f"{p:>8}" for p in PARTS)
            + "   mean/tick imu est law mix tlm idle")
    lines = [head, "-" * len(head)]
    for r in rows:
        mx = "".join(f"{r['max_cycles'].get(p, float('nan')):>8.0f}" for p in PARTS)
        mean = " ".join(f"{r['mean_cycles'].get(k, float('nan')):.0f}" for k in ("imu", "est", "law", "mix", "tlm", "idle"))
        lines.append(f"{r['law']:<13}{r['numeric']:<8}{(r['rate_hz'] or 0):>8.0f}  {mx}   {mean}")
    lines.append(f"(max cycles per part over {seconds:g} s armed; 16 cycles = 1 us; refused rates: "
                 + "; ".join(f"{r['law']}/{r['numeric']}: {r['refused']}" for r in rows) + ")")
    return "\n".join(lines)
