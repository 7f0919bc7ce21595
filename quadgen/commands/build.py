"""`quadgen build`: derive a law, gate it on the seed scenario, render the sketch, compile it for the MEGA."""
from __future__ import annotations

from quadgen.commands._common import add_templates_argument, add_law_argument
from quadgen.commands._numbers import CTRL_RATE_HZ


def register(sub) -> None:
    p = sub.add_parser("build", help="generate the law's C + Arduino MEGA sketch and compile it (.elf/.hex)",
                       description="Derive the law, fly the seed scenario as a gate, render the arduino-cli "
                                   "sketch folder and compile it (arduino-cli, else avr-gcc + Debian core).")
    add_law_argument(p, allow_all=False)
    p.add_argument("--numeric", choices=("float", "fixed"), default="float", help="numeric back end (default: float)")
    p.add_argument("--params", metavar="FILE", help="TOML configuration (default: the bundled OS4 quadrotor)")
    p.add_argument("--ctrl-rate", type=CTRL_RATE_HZ, metavar="HZ",
                   help="controller (firmware loop) rate; default 250 Hz, the rate the MEGA holds with every law "
                        "(flight mode: see --mode)")
    p.add_argument("--mode", choices=("bench", "flight"),
                   help="firmware mode, overrides [firmware] mode: bench (attitude loops, setpoints from the host) "
                        "or flight (the full cascade on host position; default rate 640 Hz fixed, 160 Hz float)")
    p.add_argument("--out", metavar="DIR", default="build", help="output folder (default: build)")
    p.add_argument("--no-compile", action="store_true", help="render the sketch only")
    add_templates_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from quadgen.codegen import avrbuild
    from quadgen.codegen.emit.sketch import write_sketch
    from quadgen.codegen.gate import flight_gate
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.params import load_config, with_firmware_mode
    from quadgen.errors import ToolchainError
    from quadgen.firmware import FIRMWARE_RATE_HZ, FLIGHT_RATE_HZ

    cfg = with_firmware_mode(load_config(args.params), args.mode)
    if args.ctrl_rate is None:
        args.ctrl_rate = FLIGHT_RATE_HZ[args.numeric] if cfg.firmware["mode"] == "flight" else FIRMWARE_RATE_HZ
    law = build_law(args.law, cfg, args.ctrl_rate)
    metrics = flight_gate(law)
    print(f"gate: {law.name} flies the seed scenario: rms x/y/z = "
          f"{metrics['rms_x'] * 100:.2f}/{metrics['rms_y'] * 100:.2f}/{metrics['rms_z'] * 100:.2f} cm")
    out = Path(args.out)
    folder = write_sketch(law, args.numeric, out)
    print(f"sketch: {folder}/")
    if args.no_compile:
        return 0
    fw = avrbuild.compile_sketch(folder, out / "build" / folder.name)
    print(f"elf: {fw.elf}\nhex: {fw.hex}\n{fw.size.report()}")
    if fw.size.ram > avrbuild.RAM_LIMIT:
        raise ToolchainError(f"static RAM {fw.size.ram} B exceeds the {avrbuild.RAM_LIMIT} B limit (the stack needs the rest)")
    return 0
