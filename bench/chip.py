"""Cycles per law step on the ATmega2560 in simavr: the generated C (float, fixed) beside CasADi's
own `Function.generate` C of the same law (casadi_real float, casadi_int int16_t) as the peer."""
from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple

import casadi as ca

from quadgen.codegen.build import avr as avrbuild
from quadgen.codegen.emit import law_sources
from quadgen.codegen.emit.cnames import float_literal
from quadgen.codegen.emit.envelope import sample
from quadgen.codegen.emit.render import render
from quadgen.errors import ToolchainError

F_HZ = 16e6
N_POINTS = 8
MAX_CYCLES = 50_000_000


@dataclass
class Row:
    law: str
    numeric: str
    cycles: int        # mean over N_POINTS envelope points, marker overhead removed
    flash: int         # bytes of the law's own code + tables as linked (libgcc/libm routines not counted)
    ram: int           # static RAM of the law's own symbols
    casadi_cycles: int
    classes: dict[str, int] | None = None  # with bench(profile=True): cycles by class (codegen.chipprofile)

    @property
    def us(self) -> float:
        return self.cycles / F_HZ * 1e6

    @property
    def ratio(self) -> float:
        return self.cycles / self.casadi_cycles

    def as_json(self) -> dict:
        row = asdict(self)
        if self.classes is None:
            del row["classes"]
        return row


def runner(work: Path) -> Path:
    """Build the libsimavr cycle counter (host gcc + libsimavr-dev), or reuse the one in `work`
    if it was built from the same source (a work folder kept from an older quadgen is rebuilt)."""
    exe = work / "qg_cycles"
    src = work / "cycles_runner.c"
    text = render("cycles_runner.c.j2", banner="quadgen chip benchmark: simavr cycle counter")
    if exe.exists() and src.exists() and src.read_text() == text:
        return exe
    exe.unlink(missing_ok=True)
    src.write_text(text)
    cc = shutil.which("gcc")
    if cc is None or not Path("/usr/include/simavr/sim_avr.h").exists():
        raise ToolchainError("the chip benchmark needs gcc and libsimavr (Debian: apt-get install gcc libsimavr-dev simavr)")
    done = subprocess.run([cc, "-O2", "-Wall", str(src), "-o", str(exe), "-lsimavr"], capture_output=True, text=True)
    if done.returncode != 0:
        raise ToolchainError(f"building the simavr cycle counter failed:\n{done.stderr.strip()}")
    return exe


def count_cycles(runner_exe: Path, elf: Path, profile: Path | None = None) -> list[int]:
    """The cycles of every marker pulse; with `profile`, the runner also writes there the cycles
    spent at each instruction inside the pulses (codegen.chipprofile reads it)."""
    cmd = [str(runner_exe), str(elf), str(MAX_CYCLES), *([str(profile)] if profile else [])]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        raise ToolchainError(f"simavr run of {elf.name} failed (exit {done.returncode}): {done.stderr.strip()[-500:]}")
    return [int(v) for v in re.findall(r"^cycles (\d+)$", done.stdout, re.M)]


class Step(NamedTuple):
    """A step benchmarked: qg_law.h's function and reference type, the envelope sample's key of
    that reference, the Law's CasADi Function."""
    c_function: str
    c_reference: str
    sample_key: str
    law_attr: str


STEPS = {"step": Step("qg_law_step", "qg_reference", "reference", "step"),
         "attitude": Step("qg_attitude_step", "qg_attitude_reference", "attitude_reference", "attitude_step")}


def _points(law, step: str = "step") -> list[dict]:
    pts = sample(law, N_POINTS, seed=7)
    ref = STEPS[step].sample_key
    return [{"state": [float_literal(v) for v in pts["state"][k]],
             "reference": [float_literal(v) for v in pts[ref][k]]} for k in range(N_POINTS)]


def _measure(run: Path, work: Path, sources: list[Path], elf_name: str, werror: set[str]) -> tuple[int, avrbuild.Size]:
    """Mean cycles per step, and the size of the law's object (the last source)."""
    fw = avrbuild.compile_program(sources, work / elf_name, [work], werror=werror)
    pulses = count_cycles(run, fw.elf)
    if len(pulses) != N_POINTS + 1:
        raise ToolchainError(f"{elf_name}: expected {N_POINTS + 1} marker pulses in simavr, got {len(pulses)}")
    overhead = pulses[0]
    return (round(sum(p - overhead for p in pulses[1:]) / N_POINTS),
            avrbuild.linked_size(fw.elf, work / "obj" / f"{sources[-1].name}.o"))


def peer_main(law, step: str = "step") -> str:
    """The benchmark's main() for CasADi's C of the step: vectors sized by the Function, the memory
    starting as qg_law_init leaves it and carried from point to point, as for quadgen's step."""
    f = getattr(law, STEPS[step].law_attr)
    return render("bench_main.c.j2", banner=f"quadgen chip benchmark, CasADi peer of {f.name()}",
                  peer=True, fname=f.name(), points=_points(law, step), sz_w=max(1, f.sz_w()),
                  sz_iw=max(1, f.sz_iw()), n_command=f.size1_out(0), n_memory=f.size1_in(2),
                  memory=[float_literal(v) for v in law.initial_memory()])


def casadi_peer(law, work: Path, step: str = "step") -> tuple[int, avrbuild.Size]:
    """Cycles of CasADi's own generated C of law.step (or law.attitude_step) on the chip."""
    work.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("casadi_peer.c", {"casadi_real": "float", "casadi_int": "int16_t", "with_header": True})
    f = getattr(law, STEPS[step].law_attr)
    cg.add(f)
    cg.generate(str(work) + "/")
    peer_c = work / "casadi_peer.c"
    peer_c.write_text("#include <stdint.h>\n" + peer_c.read_text())
    main = work / "bench_peer.c"
    main.write_text(peer_main(law, step))
    return _measure(runner(work), work, [main, peer_c], "bench_peer.elf", werror=set())


def generated(law, numeric: str, work: Path, step: str = "step") -> tuple[int, avrbuild.Size]:
    """Cycles of quadgen's generated C (`numeric` back end) of qg_law_step (or qg_attitude_step) on the chip."""
    work.mkdir(parents=True, exist_ok=True)
    for name, text in law_sources(law, numeric).items():
        (work / name).write_text(text)
    main = work / "bench_main.c"
    main.write_text(render("bench_main.c.j2", banner=f"quadgen chip benchmark of {law.name} ({numeric})",
                           peer=False, step=STEPS[step].c_function, reference=STEPS[step].c_reference,
                           points=_points(law, step)))
    return _measure(runner(work), work, [main, work / "qg_law.c"], "bench.elf", werror={"qg_law.c", "bench_main.c"})


def bench(laws: list, numerics: list[str], work: Path, step: str = "step", profile: bool = False) -> list[Row]:
    """A Row per law and back end; with `profile`, each with the cycles by class of quadgen's step."""
    from quadgen.bench import chipprofile  # it builds on this module

    rows = []
    for law in laws:
        peer, _ = casadi_peer(law, Path(work) / law.name / f"casadi_{step}", step)
        for numeric in numerics:
            own = Path(work) / law.name / f"{numeric}_{step}"
            cycles, size = generated(law, numeric, own, step)
            classes = chipprofile.classes_of(own / "bench.elf", own) if profile else None
            rows.append(Row(law.name, numeric, cycles, size.flash, size.ram, peer, classes))
    return rows
