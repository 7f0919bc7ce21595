"""docs/performance.md, written from the benchmarks' JSON kept in bench/results/.

    python bench/report.py docs/performance.md            # write the page from bench/results/*.json
    python bench/report.py --check docs/performance.md    # exit 1 if the page is not current
    python bench/report.py --record NAME RAW.json --command "quadgen bench --json --profile"
                                                          # keep a benchmark's --json output as NAME

Each results file is {"name", "command", "date", "commit", "source", "data"} and an optional
"note": `data` is the benchmark's own --json output; `source` says whether it was run for this
record or copied from an earlier run's published figures; `note` what the reader should know of
the code it measured. The page is reproducible from these files alone, without
running a benchmark. tests/docs/test_performance_doc.py fails when the page is not current or when
README.md's measured tables are not the page's.
"""
from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
LAWS = ("backstepping", "fl-lqi", "smc")
CLASSES = ("multiply", "add/shift", "compare/branch", "table read", "move", "frame (spill)",
           "vector load/store", "saved registers")
PART_NAMES = {"c_imu": "IMU sample", "c_est": "estimator", "c_law": "law", "c_mix": "mixer and safety",
              "c_tlm": "telemetry (background)", "c_loop": "whole tick"}


def load(name: str) -> dict:
    path = RESULTS / f"{name}.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SystemExit(f"{path} is missing: record it with python bench/report.py --record {name} RAW.json") from None


def n(v: float) -> str:
    return f"{v:,.0f}"


def table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def provenance(rec: dict) -> str:
    note = f"; {rec['note']}" if rec.get("note") else ""
    if rec.get("commit"):
        return f"`{rec['command']}`, run on {rec['date']}, recorded at commit {rec['commit']}{note}"
    return f"`{rec['command']}`; {rec['source']}; recorded {rec['date']}{note}"


def by_law(rows: list[dict], numeric: str | None = None) -> dict[str, dict]:
    return {r["law"]: r for r in rows if numeric is None or r["numeric"] == numeric}


# ------------------------------------------------------------------------- sections
def simulator(rec: dict) -> list[str]:
    d = rec["data"]
    rows = [[r["law"], f"{r['native_s']:.3f}", f"{r['realtime_factor']:.0f}", f"{r['python_rk4_s']:.1f}",
             f"{r['speedup_vs_python']:.0f}x"] for r in d["rows"]]
    out = ["## Simulator", "",
           f"60 s seed flight = {d['plant_steps']:,} RK4 steps, median of {d['repeats']} ({provenance(rec)}):", ""]
    out += table(["law", "native (s)", "x real time", "plain Python RK4 (s)", "speed-up"], rows)
    if d.get("rotorpy_60s_s") is not None:
        out += ["", f"RotorPy 3.0 (a different, aerodynamic model, at its 1 kHz rate): about "
                    f"{d['rotorpy_60s_s']:.0f} s per 60 s flight."]
    return out


def chip(step: dict, attitude: dict) -> list[str]:
    s, a = step["data"], by_law(attitude["data"], "fixed")
    fl, fx = by_law(s, "float"), by_law(s, "fixed")
    rows = []
    laws = [law for law in dict.fromkeys(r["law"] for r in s)]
    for law in laws:
        c = fl[law]["casadi_cycles"]
        rows.append([law, n(fl[law]["cycles"]), n(fx[law]["cycles"]), n(c), f"{fl[law]['cycles'] / c:.2f}",
                     f"{fx[law]['cycles'] / c:.2f}", n(a[law]["cycles"])])
    out = ["## On the chip: one law step", "",
           "One full-cascade `qg_law_step` on the ATmega2560 at 16 MHz in simavr, avr-gcc -Os, mean of 8 "
           "envelope points; CasADi's own `Function.generate` C of the same law as the peer "
           f"({provenance(step)}); the fixed attitude step `qg_attitude_step` ({provenance(attitude)}):", ""]
    out += table(["law", "float cycles", "fixed cycles", "CasADi's C", "float / CasADi", "fixed / CasADi",
                  "fixed attitude step (`--attitude`)"], rows)
    att_fl = by_law(attitude["data"], "float")
    out += ["", "Attitude step, float and CasADi's C of the same step: "
            + "; ".join(f"{law} {n(att_fl[law]['cycles'])} / {n(att_fl[law]['casadi_cycles'])}" for law in laws)
            + " cycles."]
    return out


def profile(step: dict, floor: dict) -> list[str]:
    fx = by_law(step["data"], "fixed")
    free = {r["law"]: r for r in floor["data"] if r["case"] == "no bound"}

    def row(label, cycles, classes):
        frame = classes["frame (spill)"] + classes["saved registers"]
        return [label] + [n(classes[c]) for c in CLASSES] + [n(cycles - frame)]

    rows = [row(law, fx[law]["cycles"], fx[law]["classes"]) for law in LAWS]
    rows += [row(f"{law}, no error bound", free[law]["cycles"], free[law]["classes"]) for law in LAWS]
    out = ["## Where the cycles go", "",
           "simavr's cycles per instruction inside the benchmark's marker pulse, by class "
           f"(`quadgen bench --profile`; the no-bound rows: {provenance(floor)}, every product 16 x 16):", ""]
    out += table(["fixed full step", *CLASSES, "without the frame"], rows)
    cases = {}
    for r in floor["data"]:
        cases.setdefault(r["law"], {})[r["case"]] = r["cycles"]
    out += ["", "What precision costs (`bench/bench_fixed_floor.py`: the analysis as shipped, with the rotor "
                "commands' bounds left free, with no bound at all):", ""]
    out += table(["law", "shipped", "w2 bounds free", "no bound"],
                 [[law, n(cases[law]["shipped"]), n(cases[law]["w2 free"]), n(cases[law]["no bound"])]
                  for law in LAWS])
    return out


def loop(bench: dict, flight: dict) -> list[str]:
    out = ["## The firmware loop", "",
           "The highest inner-loop rate held with zero overruns armed, and the longest time per part of the "
           "tick in cycles over the armed seconds (16 cycles = 1 us; the TWI interrupts count in the part "
           "they interrupt).", ""]
    for rec, title in ((bench, "Bench mode (attitude loops)"), (flight, "Flight mode (the full cascade on host "
                                                                         "position, the seed spiral)")):
        rows = []
        for r in rec["data"]:
            mx = r["max_cycles"]
            period = 16e6 / r["rate_hz"] if r["rate_hz"] else float("nan")
            rows.append([r["law"], r["numeric"], f"{r['rate_hz']:g}" if r["rate_hz"] else "none",
                         ", ".join(f"{x:g}" for x in r["refused"]) or "-", n(period)]
                        + [n(mx[p]) if p in mx else "-" for p in PART_NAMES])
        out += [f"{title} ({provenance(rec)}):", ""]
        out += table(["law", "numeric", "held Hz", "refused Hz", "period", *PART_NAMES.values()], rows)
        out.append("")
    return out[:-1]


def failsafes(rec: dict) -> list[str]:
    out = ["## Failsafes", "", "The real .elf behind the stock stk500v2 bootloader in simavr, time from the "
           "injection; \"safe\": all four outputs at 1000 us or without pulses "
           f"({provenance(rec)}):", ""]
    out += table(["fault", "reaction", "outputs safe after"],
                 [[r["fault"], r["reaction"], r["outputs_safe_after"]] for r in rec["data"]])
    return out


def rotations(rec: dict) -> list[str]:
    rows = [[r["rotation"], "yes" if r["armed"] else "no: " + r["error"],
             f"{r['pitch_settled_deg']:.2f}" if r["armed"] else "-", f"{r['roll_max_deg']:.2f}" if r["armed"] else "-",
             f"{r['overshoot_pct']:.1f}" if r["armed"] else "-", f"{r['rise_s']:.3f}" if r["armed"] else "-"]
            for r in rec["data"]]
    law = rec["data"][0]
    out = ["## IMU mountings", "",
           f"Each [imu] rotation built into the firmware ({law['law']}, {law['numeric']}) with the simulated "
           "chip mounted the same way, flying the PIL bench pitch step of 10 deg "
           f"({provenance(rec)}); settled: the mean pitch from 1.5 s after the step:", ""]
    out += table(["rotation", "armed", "pitch settled deg", "max abs roll deg", "overshoot %", "rise s"], rows)
    return out


def render() -> str:
    step, attitude = load("chip_step"), load("chip_attitude")
    parts = [["# Performance", "",
              "<!-- written by `python bench/report.py docs/performance.md` from bench/results/*.json; "
              "do not edit by hand -->", "",
              "Every figure of the project's speed, measured on this shared 2-core machine (timings are "
              "medians and vary with its load; cycle counts are simavr's and do not). Each section names "
              "the command that measures it and the record it comes from (bench/results/). README.md quotes "
              "these tables."],
             simulator(load("sim")), chip(step, attitude), profile(step, load("fixed_floor")),
             loop(load("loop_bench"), load("loop_flight")), failsafes(load("failsafes")),
             rotations(load("rotations"))]
    return "\n\n".join("\n".join(p) for p in parts) + "\n"


def record(name: str, raw: Path, command: str, source: str) -> Path:
    commit = None if source else subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                                capture_output=True, text=True).stdout.strip()
    rec = {"name": name, "command": command, "date": datetime.date.today().isoformat(), "commit": commit,
           "source": source or "run for this record", "data": json.loads(Path(raw).read_text())}
    out = RESULTS / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rec, indent=1) + "\n")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="docs/performance.md from bench/results/*.json")
    ap.add_argument("page", nargs="?", help="the page to write (or check)")
    ap.add_argument("--check", action="store_true", help="exit 1 if the page is not what would be written")
    ap.add_argument("--record", nargs=2, metavar=("NAME", "RAW"), help="keep a benchmark's --json output")
    ap.add_argument("--command", default="", help="with --record: the command that produced RAW")
    ap.add_argument("--source", default="", help="with --record: where the figures come from when they were "
                    "not run for this record (then no commit is kept)")
    args = ap.parse_args(argv)
    if args.record:
        print(record(args.record[0], Path(args.record[1]), args.command, args.source))
        return 0
    if not args.page:
        ap.error("give the page to write, for example docs/performance.md")
    page, text = Path(args.page), render()
    if args.check:
        ok = page.exists() and page.read_text() == text
        if not ok:
            print(f"{page} is not current: run python bench/report.py {page}", file=sys.stderr)
        return 0 if ok else 1
    tmp = page.with_name(page.name + ".part")
    tmp.write_text(text)
    tmp.replace(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
