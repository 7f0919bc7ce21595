"""The firmware build: (law, numeric, mode, rate) -> sketch folder, .elf, .hex, sizes.

The one path from a law to the MEGA firmware, used by `quadgen build`, `quadgen flash --law`,
`quadgen pil`, the loop and fault benchmarks and the tests: derive the law at the loop rate, fly
it on the seed scenario (the gate: a law that does not fly is not emitted), render the sketch,
compile it, and refuse a static RAM above the limit (the stack needs the rest).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from quadgen.errors import ToolchainError


@dataclass
class BuiltFirmware:
    elf: Path | None             # None: rendered only (compile=False)
    hex: Path | None
    sketch: Path
    flash: int                   # bytes of program memory (.text + .data); 0 if not compiled
    ram: int                     # bytes of static RAM (.data + .bss + .noinit); 0 if not compiled
    law: object                  # the quadgen.codegen.laws Law, with its config and rate
    gate: dict = field(default_factory=dict)   # the seed flight's metrics ({} if not gated)
    size_report: str = ""

    @property
    def rate_hz(self) -> float:
        return self.law.ctrl_rate

    @property
    def mode(self) -> str:
        return self.law.config.firmware["mode"]


def build_firmware(law_name: str, numeric: str = "float", params: str | None = None,
                   ctrl_rate: float | None = None, out: Path | None = None, mode: str | None = None, *,
                   gate: bool = True, compile: bool = True, log=None) -> BuiltFirmware:
    """Build the firmware of ``law_name`` in ``numeric`` under ``out`` (default: the user cache).

    ``params``: a TOML file (None: the bundled OS4 config); ``mode`` "bench" or "flight" overrides
    the config's [firmware] mode; ``ctrl_rate`` None takes the mode's default rate
    (quadgen.codegen.build.platform.default_rate). ``gate`` flies the seed scenario first and refuses a law that
    misses the goal (GateError); ``log`` (a print-like callable) hears each stage."""
    from quadgen.codegen.build import avr as avrbuild
    from quadgen.codegen.emit.sketch import write_sketch
    from quadgen.codegen.laws.gate import flight_gate
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import load_config, with_firmware_mode
    from quadgen.codegen.build.platform import default_rate

    say = log or (lambda *_: None)
    cfg = with_firmware_mode(load_config(params), mode)
    rate = default_rate(cfg.firmware["mode"], numeric) if ctrl_rate is None else float(ctrl_rate)
    law = build_law(law_name, cfg, rate)
    metrics = {}
    if gate:
        metrics = flight_gate(law)
        say(f"gate: {law.name} flies the seed scenario: rms x/y/z = "
            f"{metrics['rms_x'] * 100:.2f}/{metrics['rms_y'] * 100:.2f}/{metrics['rms_z'] * 100:.2f} cm")
    out = Path(out) if out else cache_dir()
    folder = write_sketch(law, numeric, out)
    say(f"sketch: {folder}/")
    if not compile:
        return BuiltFirmware(None, None, folder, 0, 0, law, metrics)
    fw = avrbuild.compile_sketch(folder, out / "build" / folder.name)
    built = BuiltFirmware(fw.elf, fw.hex, folder, fw.size.flash, fw.size.ram, law, metrics, fw.size.report())
    say(f"elf: {fw.elf}\nhex: {fw.hex}\n{built.size_report}")
    if fw.size.ram > avrbuild.RAM_LIMIT:
        raise ToolchainError(f"static RAM {fw.size.ram} B exceeds the {avrbuild.RAM_LIMIT} B limit "
                             "(the stack needs the rest)")
    return built


def cache_dir() -> Path:
    """Where firmware built without an output folder goes: the user's cache."""
    from quadgen.cache import user_cache
    return user_cache() / "pil-fw"
