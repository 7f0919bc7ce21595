"""`quadgen build`: derive a law, gate it on the seed scenario, render the sketch, compile it for the MEGA."""
from __future__ import annotations

from quadgen.commands._common import (add_firmware_rate_argument, add_law_argument, add_mode_argument,
                                      add_numeric_argument, add_out_argument, add_params_argument, add_templates_argument)


def register(sub) -> None:
    p = sub.add_parser("build", help="generate the law's C + Arduino MEGA sketch and compile it (.elf/.hex)",
                       description="Derive the law, fly the seed scenario as a gate, render the arduino-cli "
                                   "sketch folder and compile it (arduino-cli, else avr-gcc + Debian core).")
    add_law_argument(p, allow_all=False)
    add_numeric_argument(p)
    add_params_argument(p)
    add_firmware_rate_argument(p)
    add_mode_argument(p, "firmware mode, overrides [firmware] mode: bench (attitude loops, setpoints from the host) "
                         "or flight (the full cascade on host position)")
    add_out_argument(p, "build")
    p.add_argument("--no-compile", action="store_true", help="render the sketch only")
    add_templates_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.codegen.build.firmware import build_firmware

    build_firmware(args.law, args.numeric, args.params, args.ctrl_rate, args.out, args.mode,
                   compile=not args.no_compile, log=print)
    return 0
