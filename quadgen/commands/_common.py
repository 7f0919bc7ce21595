"""Arguments shared by the subcommands (each option declared once, here)."""
from __future__ import annotations

import argparse

from quadgen.codegen.laws import registry
from quadgen.codegen.sim.scenarios import SCENARIOS
from quadgen.commands._numbers import BAUD, CTRL_RATE_HZ, FLIGHT_SECONDS, WAIT_SECONDS


def law_spec(allow_all: bool):
    """argparse type of --law: a registered law, `all`, or a Python file defining LAW (loaded and
    registered here, before the config is read, so its [gains.<law>] section is known)."""
    def parse(value: str) -> str:
        if value == registry.ALL and allow_all:
            return value
        try:
            # a file's law stays its path: a subprocess (build for flash, robust's workers) loads it again
            return registry.spec(registry.record(value).name)
        except registry.LawError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = "law"
    return parse


def law_metavar(allow_all: bool = True) -> str:
    return "{" + ",".join((*registry.LAWS, *((registry.ALL,) if allow_all else ()))) + "} or FILE.py"


def add_law_argument(parser: argparse.ArgumentParser, allow_all: bool = True, default: str | None = None) -> None:
    parser.add_argument("--law", type=law_spec(allow_all), default=default, required=default is None,
                        metavar=law_metavar(allow_all),
                        help="control law: a name, or a Python file defining LAW = LawRecord(...) "
                             "(docs/extending.md)" + (f"; all: the {len(registry.LAWS)} side by side" if allow_all else ""))


NUMERICS = ("float", "fixed")


def add_numeric_argument(parser: argparse.ArgumentParser, allow_all: bool = False,
                         help: str = "numeric back end") -> None:
    default = "all" if allow_all else "float"
    parser.add_argument("--numeric", choices=(*NUMERICS, "all") if allow_all else NUMERICS, default=default,
                        help=f"{help} (default: {default})")


def add_params_argument(parser: argparse.ArgumentParser,
                        help: str = "TOML configuration (default: the bundled OS4 quadrotor)") -> None:
    parser.add_argument("--params", metavar="FILE", help=help)


def add_mode_argument(parser: argparse.ArgumentParser, help: str, default: str | None = None) -> None:
    parser.add_argument("--mode", choices=("bench", "flight"), default=default, help=help)


def add_firmware_rate_argument(parser: argparse.ArgumentParser, what: str = "controller (firmware loop) rate") -> None:
    from quadgen.codegen.build.platform import default_rates_text
    parser.add_argument("--ctrl-rate", type=CTRL_RATE_HZ, metavar="HZ",
                        help=f"{what}; default {default_rates_text()}: the rates the MEGA holds with every law")


def add_out_argument(parser: argparse.ArgumentParser, default: str, what: str = "output folder") -> None:
    parser.add_argument("--out", metavar="DIR", default=default, help=f"{what} (default: {default})")


def add_link_arguments(parser: argparse.ArgumentParser, port_help: str = "serial port of the board, or 'auto' "
                       "(default) to find it") -> None:
    """The board's MAVLink link: --port, --baud, --wait (for the first HEARTBEAT) and --no-reset
    (every open of the port resets a MEGA through DTR)."""
    parser.add_argument("--port", default="auto", help=port_help)
    parser.add_argument("--baud", type=BAUD, default=115200, help="link baud rate (default: 115200)")
    parser.add_argument("--wait", type=WAIT_SECONDS, default=10.0, metavar="S",
                        help="seconds to wait for the first HEARTBEAT (default: 10)")
    parser.add_argument("--no-reset", action="store_true",
                        help="open the port without a DTR edge where the platform allows, so the board is not "
                             "reset (Windows: DTR stays off; Linux/macOS: DTR is left up and kept up at close, so "
                             "later opens do not reset it, but the first open after plugging in still does)")


def add_json_argument(parser: argparse.ArgumentParser, what: str = "the summary") -> None:
    parser.add_argument("--json", action="store_true", help=f"print {what} as JSON on stdout")


def add_flight_arguments(parser: argparse.ArgumentParser, out_default: str) -> None:
    parser.add_argument("--scenario", choices=SCENARIOS, default="seed", help="flight scenario (default: seed)")
    add_params_argument(parser)
    parser.add_argument("--duration", type=FLIGHT_SECONDS, metavar="S",
                        help="flight length in seconds (default: the scenario's)")
    parser.add_argument("--ctrl-rate", type=CTRL_RATE_HZ, metavar="HZ", help="controller rate (default: config, 1000 Hz)")
    add_out_argument(parser, out_default)
    add_json_argument(parser, "the metrics")


def selected_laws(law: str) -> tuple[str, ...]:
    return registry.selected(law)


def templates_dir(value: str) -> str:
    """argparse type of --templates: the folder is searched before the bundled templates from here on."""
    from quadgen.codegen.emit.render import use_templates
    from quadgen.errors import ConfigError
    try:
        use_templates(value)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return value


def add_templates_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--templates", type=templates_dir, metavar="DIR",
                        help="a folder of Jinja templates searched before the bundled ones (a file there "
                             "replaces the bundled template of its name; docs/extending.md)")
