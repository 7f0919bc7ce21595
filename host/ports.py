"""Serial-port discovery and opening for the MEGA 2560 (pyserial)."""
from __future__ import annotations

import errno

from quadgen.errors import QuadgenError

# (vid, pid) -> description. Genuine MEGA 2560 boards and the USB-serial chips of common clones.
BOARD_USB_IDS = {
    (0x2341, 0x0010): "Arduino Mega 2560",
    (0x2341, 0x0042): "Arduino Mega 2560 R3",
    (0x2A03, 0x0042): "Arduino Mega 2560 R3 (arduino.org)",
    (0x1A86, 0x7523): "CH340 (clone)",
    (0x0403, 0x6001): "FTDI FT232 (clone)",
    (0x10C4, 0xEA60): "CP210x (clone)",
}


class SerialPortError(QuadgenError):
    """No board port, several candidates, a busy port, or a port that went away."""


def _describe(p) -> str:
    ids = f"{p.vid:04X}:{p.pid:04X}" if p.vid is not None else "no USB id"
    return f"{p.device} ({ids} {p.description or ''})".replace(" )", ")")


def find_board_port(ports=None) -> str:
    """The one serial port that looks like a MEGA 2560; otherwise a SerialPortError that lists
    what was found. ``ports`` defaults to pyserial's list_ports.comports()."""
    if ports is None:
        from serial.tools import list_ports
        ports = list(list_ports.comports())
    cands = [p for p in ports if p.vid is not None and (p.vid, p.pid) in BOARD_USB_IDS]
    if len(cands) == 1:
        return cands[0].device
    seen = ", ".join(_describe(p) for p in ports) or "no serial ports at all"
    if not cands:
        raise SerialPortError(
            f"no Arduino MEGA 2560 found (looked for USB ids {', '.join(f'{v:04X}:{p:04X}' for v, p in BOARD_USB_IDS)}; "
            f"found: {seen}): plug the board in or pass --port")
    raise SerialPortError(
        f"several candidate boards: {', '.join(_describe(p) for p in cands)}: pick one with --port")


def resolve_port(port: str | None) -> str:
    if port in (None, "", "auto"):
        return find_board_port()
    return port


def open_port(port: str, baud: int = 115200, timeout: float = 0.05, reset: bool = True):
    """Open ``port`` exclusively (a second program holding it is an error, not a silent share).

    Opening a serial port asserts DTR, and a MEGA resets on that edge (its auto-reset): it boots
    through its bootloader (~1 s). reset=False avoids the edge where the platform allows: on
    Windows the port opens with DTR off; on Linux/macOS the kernel raises DTR on every open, so
    DTR is left as it is and HUPCL is cleared, so that closing the port does not drop DTR and the
    next open makes no edge (the first open after plugging the board in still resets it)."""
    import os
    import serial
    ser = serial.Serial()
    ser.port, ser.baudrate, ser.timeout, ser.write_timeout, ser.exclusive = port, baud, timeout, 1.0, True
    if not reset and os.name == "nt":
        ser.dtr = False
    try:
        ser.open()
        if not reset and os.name == "posix":
            import termios
            attrs = termios.tcgetattr(ser.fd)
            attrs[2] &= ~termios.HUPCL
            termios.tcsetattr(ser.fd, termios.TCSANOW, attrs)
        return ser
    except serial.SerialException as exc:
        text = str(exc)
        busy = isinstance(exc.__cause__, BlockingIOError) or "Resource temporarily unavailable" in text \
            or "Could not exclusively lock" in text or (getattr(exc, "errno", None) in (errno.EBUSY, errno.EAGAIN))
        if busy:
            raise SerialPortError(
                f"port {port} is busy: another program holds it (serial monitor, another quadgen, "
                f"ModemManager?): close it and retry (the attempt has reset the board, as every open does)") from None
        if getattr(exc, "errno", None) == errno.ENOENT or "No such file" in text:
            raise SerialPortError(f"port {port} does not exist: check the cable or pass --port auto") from None
        if getattr(exc, "errno", None) == errno.EACCES or "Permission denied" in text:
            raise SerialPortError(
                f"no permission to open {port}: add yourself to the dialout group (then log in again)") from None
        raise SerialPortError(f"cannot open {port}: {text}") from None


def check_port_free(port: str) -> None:
    """Raise SerialPortError if another program holds ``port`` (an exclusive open fails)."""
    ser = open_port(port)
    ser.close()
