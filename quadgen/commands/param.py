"""`quadgen param`: the board's parameters over MAVLink (list, get, set, load a config's values)."""
from __future__ import annotations

import math

from quadgen.commands._common import add_link_arguments
from quadgen.commands._numbers import WAIT_SECONDS


def register(sub) -> None:
    p = sub.add_parser("param", help="the board's parameters over MAVLink: list, get NAME, set NAME VALUE, load FILE",
                       description="Reads and writes the board's parameters through MAVLink's parameter service "
                                   "(the same one QGroundControl and MAVProxy use). The settings the platform "
                                   "reads at run time (heartbeat timeout, arm level, tilt limit, acc_offset) are "
                                   "writable while disarmed, range-checked by the board and kept in its EEPROM; "
                                   "the rest (loop rate, mode, ESC range, estimator, the law's gains) are compiled "
                                   "in and read-only. `load FILE` sets the writable ones to a config file's values "
                                   "and lists the read-only ones that differ. docs/telemetry.md has the table.")
    p.add_argument("action", choices=("list", "get", "set", "load"))
    p.add_argument("args", nargs="*", metavar="ARG", help="get: NAME; set: NAME VALUE; load: FILE")
    add_link_arguments(p)
    p.add_argument("--timeout", type=WAIT_SECONDS, default=5.0, metavar="S",
                   help="seconds to wait for the board's answers (default 5; more for the PIL board in simavr)")
    p.set_defaults(func=run)


_ARGS = {"list": 0, "get": 1, "set": 2, "load": 1}
_USAGE = {"list": "param list", "get": "param get NAME", "set": "param set NAME VALUE", "load": "param load FILE"}


def run(args) -> int:
    from quadgen.host.params import ParamError, config_values, fetch_all, get, load, set_value
    from quadgen.host.ports import resolve_port
    from quadgen.host.runlog import Link

    if len(args.args) != _ARGS[args.action]:
        raise ParamError(f"usage: quadgen {_USAGE[args.action]} (got {len(args.args)} arguments)")
    value = None
    if args.action == "set":
        try:
            value = float(args.args[1])
        except ValueError:
            raise ParamError(f"param set: VALUE must be a number, got {args.args[1]!r}") from None
        if not math.isfinite(value):
            raise ParamError(f"param set: VALUE must be finite, got {args.args[1]!r}")
    if args.action == "load":
        config_values(args.args[0])           # a bad config is refused before the port is opened
    port = resolve_port(args.port)
    link = Link(port, args.baud, reset=not args.no_reset)
    try:
        link.wait_heartbeat(args.wait)
        if args.action == "list":
            for v in fetch_all(link, args.timeout):
                print(f"{v.name:<16} {v.value:g}")
        elif args.action == "get":
            print(f"{args.args[0]} = {get(link, args.args[0], args.timeout).value:g}")
        elif args.action == "set":
            v = set_value(link, args.args[0], value, args.timeout)
            print(f"{v.name} = {v.value:g} (stored in the board's EEPROM)")
        else:
            done, differ = load(link, args.args[0], args.timeout)
            for line in done:
                print(f"set {line}")
            for line in differ:
                print(f"note: {line}")
            print(f"{len(done)} parameters set from {args.args[0]}" + (f", {len(differ)} read-only differ" if differ else ""))
    finally:
        link.close()
    return 0
