"""The `quadgen` console script: one subcommand per module in quadgen.commands.

Each module `quadgen/commands/<name>.py` defines `register(subparsers)`, which adds its parser
and sets `func` to a callable taking the parsed args and returning an exit code. Library errors
(QuadgenError) become one line on stderr and exit code 2 here, at the edge, and nowhere else.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from quadgen import __version__
from quadgen.errors import QuadgenError

# Listed in the order `quadgen --help` shows them. A module that does not exist yet is skipped.
COMMANDS = ("sim", "build", "sil", "pil", "flash", "telemetry", "experiment", "level", "param", "plot", "robust", "bench",
            "frame", "motor-test", "esc-calibrate", "imu-check", "emit")


class OneLineParser(argparse.ArgumentParser):
    """argparse's refusals as one line, like the commands' own (the usage is one --help away)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def make_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="quadgen",
        description="Nonlinear quadcopter control: CasADi laws -> simulation -> C -> Arduino MEGA 2560.",
    )
    parser.add_argument("--version", action="version", version=f"quadgen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"quadgen.commands.{name.replace('-', '_')}")
        except ModuleNotFoundError as exc:
            if exc.name == f"quadgen.commands.{name.replace('-', '_')}":
                continue
            raise
        module.register(sub)
    return parser




def _config_templates(args) -> None:
    """A command that renders templates and reads a config uses the config's [emit] templates
    when --templates gave none (the same fall-back to the bundled ones, the same refusals)."""
    if getattr(args, "templates", "") is not None or not getattr(args, "params", None):
        return
    from quadgen.codegen.emit.render import use_templates
    from quadgen.codegen.model.params import load_config
    folder = load_config(args.params).emit["templates"]
    if folder:
        use_templates(folder, f"{args.params}: [emit] templates")


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    render = sys.modules.get("quadgen.codegen.emit.render")
    if render is not None:  # a previous in-process call's --templates does not carry over
        render.use_templates(None)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse's refusal (one line, exit 2) or --help, as a return code
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        _config_templates(args)
        return int(args.func(args) or 0)
    except QuadgenError as exc:
        print(f"quadgen {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"quadgen {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
