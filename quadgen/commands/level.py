"""`quadgen level`: measure the board's accelerometer offset on the level rig and write it to a config."""
from __future__ import annotations

from quadgen.commands._common import add_link_arguments, add_params_argument
from quadgen.commands._numbers import WAIT_SECONDS


def register(sub) -> None:
    p = sub.add_parser("level", help="level calibration: the board measures its accelerometer offset; "
                                     "written as [estimator] acc_offset",
                       description="With the board disarmed, still and level on its rig: sends "
                                   "MAV_CMD_PREFLIGHT_CALIBRATION (board level), reads the offset the firmware "
                                   "measured (applied at once and stored in the board's EEPROM, which every "
                                   "later boot applies over the config's acc_offset), prints it and, with "
                                   "--write, writes a copy of the config with [estimator] acc_offset set, for "
                                   "`quadgen build --params FILE`. --erase instead erases the stored offset "
                                   "(MAV_CMD_PREFLIGHT_STORAGE, reset to defaults): the config's applies "
                                   "again from the board's next reset.")
    add_link_arguments(p)
    p.add_argument("--timeout", type=WAIT_SECONDS, metavar="S",
                   help="seconds to wait for each of the board's answers (default: 5 for the measurement, "
                        "2 for the EEPROM write, 3 for the erase); raise it for a board slower than real "
                        "time, such as the PIL board in simavr")
    add_params_argument(p, help="the config to start from (default: the bundled OS4 config)")
    p.add_argument("--write", metavar="FILE", help="write the config with the measured acc_offset here")
    p.add_argument("--erase", action="store_true",
                   help="erase the offset stored in the board's EEPROM instead of measuring one")
    p.set_defaults(func=run)


def run(args) -> int:
    from importlib import resources
    from pathlib import Path

    from quadgen.atomic import atomic_write
    from quadgen.codegen.model.params import load_config
    from quadgen.host.level import LevelError, erase_level, measure_level, wait_stored, with_acc_offset
    from quadgen.host.ports import resolve_port
    from quadgen.host.runlog import Link

    waits = {} if args.timeout is None else {"timeout_s": args.timeout}
    if args.erase and (args.write or args.params):
        raise LevelError("--erase measures nothing: it takes no --write or --params")
    if args.params:
        try:
            text = Path(args.params).read_text(encoding="utf-8")
        except OSError as exc:
            raise LevelError(f"cannot read --params {args.params}: {exc.strerror}") from None
        load_config(args.params)                  # a bad config is refused before the board is touched
    else:
        text = (resources.files("quadgen") / "data" / "os4.toml").read_text(encoding="utf-8")
    port = resolve_port(args.port)
    link = Link(port, args.baud, reset=not args.no_reset)
    try:
        link.wait_heartbeat(args.wait)
        if args.erase:
            erase_level(link, **waits)
            print(f"erased the stored level calibration on {port}: the config's acc_offset applies from its next reset")
            return 0
        offset = measure_level(link, **waits)
        stored = wait_stored(link, **waits)
    finally:
        link.close()
    line = "acc_offset = [" + ", ".join(f"{v:.4f}" for v in offset) + "]"
    where = ("applied and stored in the board's EEPROM (used at every boot; `quadgen level --erase` removes it)"
             if stored else "applied on the board until its next reset (the board did not say it stored it)")
    print(f"[estimator] {line}   # m/s^2, measured on {port}; {where}")
    if args.write:
        new = with_acc_offset(text, offset)
        with atomic_write(args.write) as f:
            f.write(new)
        load_config(args.write)                   # what we wrote loads
        print(f"wrote {args.write}: build with `quadgen build --params {args.write}`")
    return 0
