"""Software in the loop: the generated C, host-compiled, flown against the simulator's plant."""
from __future__ import annotations

from pathlib import Path

from quadgen.codegen.build import host as hostbuild
from quadgen.codegen.emit import law_sources
from quadgen.codegen.emit.sources import banner
from quadgen.codegen.sim.scenarios import Scenario
from quadgen.codegen.sim import Flight, fly_external


def build_host_controller(law, numeric: str, workdir: Path, sanitize: bool = False) -> Path:
    """Render the law's C into `workdir` and compile the host harness; returns the executable."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    for name, text in law_sources(law, numeric).items():
        (workdir / name).write_text(text, encoding="utf-8")
    return hostbuild.compile_host(workdir, workdir / "qg_host", sanitize=sanitize,
                                  banner=banner(law.name, numeric, law.config, " host harness"))


def sil_flight(law, numeric: str, scenario: Scenario, workdir: Path, duration: float | None = None,
               sanitize: bool = False) -> Flight:
    """Fly `scenario` with the C of `law` in closed loop (memory kept in C, plant in CasADi)."""
    exe = build_host_controller(law, numeric, workdir, sanitize)
    with hostbuild.Controller(exe) as ctrl:
        flight = fly_external(lambda x, r: ctrl.step(x, r)[0], law, scenario, duration)
    flight.extra["numeric"] = numeric
    return flight
