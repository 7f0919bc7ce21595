"""`quadgen flash`: upload a HEX (or build a law first) to the MEGA 2560 through its bootloader."""
from __future__ import annotations

from quadgen.commands._common import add_numeric_argument
from quadgen.commands._numbers import BAUD, WAIT_SECONDS


def register(subparsers) -> None:
    from quadgen.commands._common import law_metavar, law_spec

    p = subparsers.add_parser(
        "flash", help="flash the MEGA 2560 (arduino-cli, else avrdude) from --hex FILE or --law L",
        description="Upload through the stk500v2 bootloader: arduino-cli upload --fqbn arduino:avr:mega:cpu=atmega2560 "
                    "when installed, else avrdude -c wiring -p m2560 -b 115200 -D -U flash:w:FILE:i.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--law", type=law_spec(False), metavar=law_metavar(False),
                     help="build this law first (quadgen build), then flash it")
    src.add_argument("--hex", metavar="FILE", help="flash this Intel HEX file")
    add_numeric_argument(p, help="--law: numeric back end")
    p.add_argument("--build-dir", default="build", help="--law: build output folder (default: build)")
    p.add_argument("--port", default="auto", help="serial port, or 'auto' (default) to find the board")
    p.add_argument("--tool", choices=("arduino-cli", "avrdude"), default=None,
                   help="upload tool (default: arduino-cli if installed, else avrdude)")
    p.add_argument("--baud", type=BAUD, default=115200, help="bootloader baud rate (avrdude -b)")
    p.add_argument("--timeout", type=WAIT_SECONDS, default=120.0, help="seconds before the upload is declared hung")
    p.add_argument("--dry-run", action="store_true", help="print the exact upload command, run nothing")
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.host.flash import build_hex, flash

    hex_path = args.hex
    if args.law:
        if args.dry_run:
            # the command needs the real path: the build is cheap to describe, not to run
            from pathlib import Path
            hex_path = str(Path(args.build_dir) / "build" / f"<{args.law} sketch>" / f"<{args.law} sketch>.ino.hex")
            from quadgen.host.flash import choose_tool, command
            from quadgen.host.ports import resolve_port
            print(f"quadgen build --law {args.law} --numeric {args.numeric} --out {args.build_dir}")
            import shlex
            print(shlex.join(command(choose_tool(args.tool), hex_path, resolve_port(args.port), args.baud)))
            return 0
        hex_path = build_hex(args.law, args.build_dir, args.numeric, log=print)
    flash(hex_path, port=args.port, tool=args.tool, dry_run=args.dry_run, baud=args.baud, timeout_s=args.timeout)
    return 0
