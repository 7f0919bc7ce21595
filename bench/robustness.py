"""`quadgen bench --robust`: the project's robustness in one report.

Three counts, each measured here, not remembered:
- runs held: a Monte Carlo sweep (plant mismatch, wind, IMU noise and bias, rotor lag) per law;
- faults survived: every fault injected into the real firmware in simavr (quadgen.pil.faults),
  with the time to detect it and the time until the outputs are safe;
- bad inputs tried: every single mutation of the configuration file through the loader, a
  sample of them through `quadgen sim`, corrupted telemetry streams through the scanner, and
  non-finite constants through the emitter; "nothing lost" means no other exception than the
  typed one, no traceback, no file left behind, no intact telemetry frame dropped.
"""
from __future__ import annotations

import copy
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from quadgen.errors import ConfigError, EmitError


@dataclass
class Count:
    name: str
    tried: int = 0
    held: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def lost(self) -> int:
        return self.tried - self.held


# --- runs held ------------------------------------------------------------------------------


def monte_carlo(runs: int, workers: int, out: Path, duration: float | None = None) -> list[Count]:
    from quadgen.codegen import robust
    settings = robust.make_settings(mismatch=0.2, wind=3.0, noise=True, seed=0, duration=duration)
    summary = robust.sweep(settings, robust.selected("all"), runs, out, workers=workers, progress=False)
    counts = []
    for law, entry in summary["laws"].items():
        c = Count(f"Monte Carlo {law}", tried=entry["runs"], held=entry["successes"])
        reasons = sorted({reason for f in entry["failures"] for reason in f["reasons"]})
        c.notes = reasons[:3]
        counts.append(c)
    return counts


# --- bad inputs -----------------------------------------------------------------------------


def config_mutations(work: Path) -> tuple[Count, list[Path]]:
    """Every single mutation through the loader: it loads, or refuses with one ConfigError line."""
    from quadgen.codegen.robust import badinput
    from quadgen.codegen.model.params import load_config

    c = Count("config mutations (loader)")
    refused: list[Path] = []
    for i, (place, how) in enumerate(badinput.single_mutations()):
        doc = copy.deepcopy(badinput.BASE)
        badinput.mutate(doc, place, how)
        path = work / f"mutation_{i}.toml"
        path.write_text(badinput.to_toml(doc))
        c.tried += 1
        try:
            load_config(path)
            c.held += 1  # a valid file (e.g. a huge but legal gain) loads
        except ConfigError as exc:
            if "\n" in str(exc):
                c.notes.append(f"{place} {how}: message of several lines")
                continue
            c.held += 1
            refused.append(path)
        except Exception as exc:  # noqa: BLE001 - this is what the report looks for
            c.notes.append(f"{place} {how}: {type(exc).__name__}: {exc}")
    return c, refused


def cli_refusals(refused: list[Path], sample: int, work: Path) -> Count:
    """A spread sample of refused files through `quadgen sim`: exit 2, one line, nothing written."""
    c = Count("refused configs through quadgen sim")
    step = max(1, len(refused) // max(sample, 1))
    for path in refused[::step][:sample]:
        out = work / f"out_{path.stem}"
        done = subprocess.run([sys.executable, "-m", "quadgen.cli", "sim", "--law", "smc", "--duration", "0.5",
                               "--params", str(path), "--out", str(out)], capture_output=True, text=True,
                              timeout=300)
        c.tried += 1
        lines = done.stderr.strip().splitlines()
        if done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr and not out.exists():
            c.held += 1
        else:
            c.notes.append(f"{path.name}: exit {done.returncode}, {len(lines)} stderr lines")
    return c


def telemetry_streams(seeds: int = 5, frames: int = 3000, p_corrupt: float = 0.25) -> Count:
    """Corrupted streams through the scanner: every intact frame of ours kept, none foreign."""
    from quadgen.host.mavstream import scan_bytes
    from quadgen.host.streamgen import build_stream

    c = Count(f"intact telemetry frames in {seeds} streams, {p_corrupt:.0%} corrupted")
    for seed in range(seeds):
        data, intact, _ = build_stream(seed, frames, p_corrupt)
        kept, _ = scan_bytes(data)
        raw = {bytes(f.raw) for f in kept}
        c.tried += len(intact)
        c.held += sum(1 for f in intact if f in raw)
        foreign = sum(1 for f in kept if f.sysid != 1)
        if foreign:
            c.notes.append(f"seed {seed}: {foreign} foreign frames logged")
            c.held -= foreign
    return c


def emitter_constants() -> Count:
    """Non-finite gains through both back ends: refused with EmitError, nothing rendered."""
    from quadgen.codegen.emit import law_sources
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import load_config

    c = Count("non-finite constants through the emitter")
    law = build_law("smc", load_config())
    for numeric in ("float", "fixed"):
        for bad in (math.nan, math.inf, -math.inf):
            broken = copy.copy(law)
            broken.channel_gains = {**law.channel_gains, "z": (bad, 1.0, 1.0, 0.0)}
            c.tried += 1
            try:
                law_sources(broken, numeric)
                c.notes.append(f"{numeric} {bad}: rendered")
            except EmitError:
                c.held += 1
    return c


# --- faults survived ------------------------------------------------------------------------


def firmware_faults(work: Path) -> tuple[list[Count], str]:
    from quadgen.pil import faults
    rows = faults.run_fault_table(work)
    c = Count("firmware faults (PIL)", tried=len(rows), held=sum(1 for r in rows if r.survived))
    c.notes = [f"{r.fault}: {r.verdict}" for r in rows if not r.survived]
    return [c], faults.format_table(rows)


# --- the report -----------------------------------------------------------------------------


def run(runs: int = 20, workers: int = 2, cli_sample: int = 8, pil: bool = True, duration: float | None = None) -> tuple[list[Count], str]:
    sections: list[Count] = []
    tables = []
    with tempfile.TemporaryDirectory(prefix="quadgen-robust-") as tmp:
        work = Path(tmp)
        sections += monte_carlo(runs, workers, work / "mc", duration)
        if pil:
            faults_counts, table = firmware_faults(work / "pil")
            sections += faults_counts
            tables.append(table)
        mutations, refused = config_mutations(work)
        sections.append(mutations)
        sections.append(cli_refusals(refused, cli_sample, work))
        sections.append(telemetry_streams())
        sections.append(emitter_constants())
    return sections, "\n\n".join(tables)


def format_report(sections: list[Count], tables: str) -> str:
    lines = [f"{'check':<52}{'tried':>8}{'held':>8}{'lost':>6}", "-" * 74]
    for c in sections:
        lines.append(f"{c.name:<52}{c.tried:>8}{c.held:>8}{c.lost:>6}")
        lines += [f"    {note}" for note in c.notes]
    if tables:
        lines += ["", tables]
    return "\n".join(lines)
