"""`quadgen esc-calibrate`: teach the ESCs the firmware's pulse range (props off, board disarmed)."""
from __future__ import annotations

from quadgen.commands._common import add_link_arguments


def register(sub) -> None:
    from quadgen.host.esccal import LOW_S, WAIT_S
    p = sub.add_parser("esc-calibrate", help="ESC throttle-range calibration (props off, disarmed)",
                       description="MAV_CMD_PREFLIGHT_CALIBRATION (param7 = 1, ESC calibration): the disarmed "
                                   "board puts all four ESC outputs at the highest pulse ([firmware] esc_us max); "
                                   "power the ESCs, wait for their beeps, press Enter; the board then holds the "
                                   f"lowest pulse for {LOW_S:g} s and stays disarmed. Without Enter within "
                                   f"{WAIT_S:g} s the board goes back to the lowest pulse on its own. PROPS OFF: "
                                   "a calibrating ESC may spin its motor at full throttle.")
    p.add_argument("--props-off", action="store_true", help="required: you have taken the propellers off")
    add_link_arguments(p)
    p.set_defaults(func=run)


def stdin_line():
    """A non-blocking check for Enter on the console, for the wait at the highest pulse; a closed
    stdin is no confirmation (the wait then runs out)."""
    import sys
    if sys.platform == "win32":                # select() takes no console handle there
        import msvcrt

        def pressed() -> bool:
            while msvcrt.kbhit():
                if msvcrt.getwch() in "\r\n":
                    return True
            return False
        return pressed
    import select

    def ready() -> bool:
        return bool(select.select([sys.stdin], [], [], 0)[0]) and sys.stdin.readline() != ""
    return ready


def run(args) -> int:
    from quadgen.host.esccal import EscCalibrationError, run_esc_calibration
    from quadgen.host.ports import resolve_port
    from quadgen.host.runlog import Link

    if not args.props_off:
        raise EscCalibrationError("an ESC calibration drives every motor's ESC to full throttle: take the "
                                  "propellers off and say so with --props-off")
    port = resolve_port(args.port)
    link = Link(port, args.baud, reset=not args.no_reset)
    try:
        first = link.wait_heartbeat(args.wait)
        run_esc_calibration(link, first, stdin_line(), timeout_s=args.wait, say=lambda s: print(s, flush=True))
    finally:
        link.close()
    print(f"ESC calibration on {port}: done, the board at the lowest pulse and disarmed")
    return 0
