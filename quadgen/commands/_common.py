"""Arguments shared by the subcommands that fly laws (sim, sil, pil, build, robust)."""
from __future__ import annotations

import argparse

from quadgen.codegen.params import LAWS
from quadgen.codegen.scenarios import SCENARIOS
from quadgen.commands._numbers import CTRL_RATE_HZ, FLIGHT_SECONDS


def add_law_argument(parser: argparse.ArgumentParser, allow_all: bool = True, default: str | None = None) -> None:
    choices = (*LAWS, "all") if allow_all else LAWS
    parser.add_argument("--law", choices=choices, default=default, required=default is None,
                        help="control law" + (" (all: the three side by side)" if allow_all else ""))


def add_flight_arguments(parser: argparse.ArgumentParser, out_default: str) -> None:
    parser.add_argument("--scenario", choices=SCENARIOS, default="seed", help="flight scenario (default: seed)")
    parser.add_argument("--params", metavar="FILE", help="TOML configuration (default: the bundled OS4 quadrotor)")
    parser.add_argument("--duration", type=FLIGHT_SECONDS, metavar="S",
                        help="flight length in seconds (default: the scenario's)")
    parser.add_argument("--ctrl-rate", type=CTRL_RATE_HZ, metavar="HZ", help="controller rate (default: config, 1000 Hz)")
    parser.add_argument("--out", metavar="DIR", default=out_default, help=f"output folder (default: {out_default})")
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON on stdout")


def add_no_reset_argument(parser: argparse.ArgumentParser) -> None:
    """The host commands that open the board's port (every open resets a MEGA through DTR)."""
    parser.add_argument("--no-reset", action="store_true",
                        help="open the port without a DTR edge where the platform allows, so the board is not "
                             "reset (Windows: DTR stays off; Linux/macOS: DTR is left up and kept up at close, so "
                             "later opens do not reset it, but the first open after plugging in still does)")


def selected_laws(law: str) -> tuple[str, ...]:
    return LAWS if law == "all" else (law,)
