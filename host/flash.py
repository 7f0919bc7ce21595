"""Flash a HEX into the Arduino MEGA 2560 through its stk500v2 bootloader.

arduino-cli (``upload --fqbn arduino:avr:mega:cpu=atmega2560``) when installed, else avrdude
(``-c wiring -p m2560 -b 115200 -D -U flash:w:FILE:i``). Commands are argument lists, never a
shell. Every failure a user can meet is a one-line FlashError subclass that says what to do.
"""
from __future__ import annotations

import shlex
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from quadgen.errors import QuadgenError

FQBN = "arduino:avr:mega:cpu=atmega2560"
FLASH_BYTES = 256 * 1024
BOOTLOADER_BYTES = 8 * 1024
APP_BYTES = FLASH_BYTES - BOOTLOADER_BYTES  # 253952: what the bootloader lets an application use
TOOLS = ("arduino-cli", "avrdude")


class FlashError(QuadgenError):
    """Base of the flash errors."""


class ToolMissingError(FlashError):
    pass


class HexError(FlashError):
    pass


class HexTooLargeError(HexError):
    pass


class UploadFailedError(FlashError):
    pass


# --------------------------------------------------------------------------- Intel HEX
@dataclass
class HexImage:
    path: Path
    data: dict          # address -> byte
    end: int            # highest address + 1
    start_address: int | None

    @property
    def size(self) -> int:
        return len(self.data)

    def to_bytes(self, length: int | None = None, fill: int = 0xFF) -> bytes:
        n = self.end if length is None else length
        buf = bytearray([fill]) * n
        for a, b in self.data.items():
            if a < n:
                buf[a] = b
        return bytes(buf)


def read_hex(path: str | Path) -> HexImage:
    """Parse an Intel HEX file (record types 00-05), checking every record's checksum."""
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise HexError(f"HEX file {path} does not exist: build first (quadgen build --law L) or fix the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise HexError(f"cannot read HEX file {path}: {exc}") from None
    data: dict[int, int] = {}
    base = 0
    start = None
    eof = False
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if not line.startswith(":") or len(line) < 11 or len(line) % 2 == 0:
            raise HexError(f"{path}:{n}: not an Intel HEX record: is this a .hex file (not the .elf)?")
        try:
            rec = bytes.fromhex(line[1:])
        except ValueError:
            raise HexError(f"{path}:{n}: not hexadecimal: is this a .hex file (not the .elf)?") from None
        count, addr, rtype = rec[0], (rec[1] << 8) | rec[2], rec[3]
        if len(rec) != count + 5:
            raise HexError(f"{path}:{n}: record length {count} does not match the line")
        if sum(rec) & 0xFF:
            raise HexError(f"{path}:{n}: checksum error: the file is damaged, rebuild it")
        payload = rec[4:-1]
        if rtype == 0:
            for i, b in enumerate(payload):
                data[base + addr + i] = b
        elif rtype == 1:
            eof = True
            break
        elif rtype == 2:
            base = ((payload[0] << 8) | payload[1]) << 4
        elif rtype == 4:
            base = ((payload[0] << 8) | payload[1]) << 16
        elif rtype == 3:
            start = (((payload[0] << 8) | payload[1]) << 4) + ((payload[2] << 8) | payload[3])
        elif rtype == 5:
            start = int.from_bytes(payload, "big")
        else:
            raise HexError(f"{path}:{n}: unknown record type {rtype:02X}")
    if not eof:
        raise HexError(f"{path}: no end-of-file record: the file is truncated, rebuild it")
    if not data:
        raise HexError(f"{path}: no data records")
    return HexImage(path, data, max(data) + 1, start)


def check_fits(img: HexImage) -> None:
    if img.end > APP_BYTES:
        raise HexTooLargeError(
            f"{img.path} reaches address {img.end} (0x{img.end:X}) but the ATmega2560 has {APP_BYTES} bytes for the "
            f"application (256 KiB minus the 8 KiB bootloader): shrink the firmware (fixed-point back end, fewer features)")


# --------------------------------------------------------------------------- commands
def choose_tool(tool: str | None) -> str:
    """The tool to use: the one asked for, else arduino-cli when installed, else avrdude."""
    if tool:
        if tool not in TOOLS:
            raise FlashError(f"unknown tool {tool!r}: use arduino-cli or avrdude")
        return tool
    for t in TOOLS:
        if shutil.which(t):
            return t
    raise ToolMissingError("neither arduino-cli nor avrdude is installed: "
                           "install one (apt install avrdude, or arduino-cli with `arduino-cli core install arduino:avr`)")


def command(tool: str, hex_path: str | Path, port: str, baud: int = 115200) -> list[str]:
    hex_path = str(hex_path)
    if tool == "arduino-cli":
        return ["arduino-cli", "upload", "--fqbn", FQBN, "--port", port, "--input-file", hex_path]
    if tool == "avrdude":
        return ["avrdude", "-c", "wiring", "-p", "m2560", "-P", port, "-b", str(baud), "-D",
                "-U", f"flash:w:{hex_path}:i"]
    raise FlashError(f"unknown tool {tool!r}: use arduino-cli or avrdude")


def _last_lines(text: str, n: int = 3) -> str:
    lines = [ln.strip() for ln in text.replace("\r", "\n").splitlines()]
    lines = [ln for ln in lines if ln and not set(ln) <= set("#|-. ") and "Thank you" not in ln]
    return " | ".join(lines[-n:]) if lines else "(no output)"


@dataclass
class FlashResult:
    argv: list
    seconds: float
    output: str


def upload(argv: list[str], timeout_s: float = 120.0) -> FlashResult:
    """Run the upload command (argument list, no shell), bounded by ``timeout_s``."""
    exe = shutil.which(argv[0])
    if exe is None:
        raise ToolMissingError(f"{argv[0]} is not installed (not on PATH): install it or pass --tool "
                               f"{'avrdude' if argv[0] == 'arduino-cli' else 'arduino-cli'}")
    t0 = time.monotonic()
    try:
        p = subprocess.run([exe, *argv[1:]], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                           errors="replace", timeout=timeout_s, shell=False)
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or "") + (exc.stderr or "") if isinstance(exc.stdout, str) else ""
        raise UploadFailedError(f"{argv[0]} did not finish within {timeout_s:g} s: press reset on the board and retry "
                                f"({_last_lines(out)})") from None
    dt = time.monotonic() - t0
    out = (p.stdout or "") + (p.stderr or "")
    if p.returncode != 0:
        raise UploadFailedError(f"{argv[0]} failed (exit {p.returncode}): {_last_lines(out)}: check the port and "
                                f"the board, press reset, retry")
    return FlashResult(argv, dt, out)


def flash(hex_path: str | Path, port: str | None = "auto", tool: str | None = None, dry_run: bool = False,
          baud: int = 115200, timeout_s: float = 120.0, log=print) -> FlashResult | None:
    from quadgen.host.ports import check_port_free, resolve_port

    img = read_hex(hex_path)
    check_fits(img)
    tool = choose_tool(tool)
    port = resolve_port(port)
    argv = command(tool, hex_path, port, baud)
    if dry_run:
        log(shlex.join(argv))
        return None
    if not shutil.which(tool):
        raise ToolMissingError(f"{tool} is not installed (not on PATH): install it or pass --tool "
                               f"{'avrdude' if tool == 'arduino-cli' else 'arduino-cli'}")
    check_port_free(port)
    log(f"flashing {img.size} bytes ({img.path}) with {tool} on {port}")
    res = upload(argv, timeout_s)
    log(f"done in {res.seconds:.1f} s")
    return res


def build_hex(law: str, out_dir: str | Path, numeric: str = "float", log=None) -> Path:
    """The law's firmware built (quadgen.codegen.build.firmware: gated, RAM checked) into ``out_dir``;
    returns its .hex."""
    from quadgen.codegen.build.firmware import build_firmware
    return build_firmware(law, numeric, out=Path(out_dir), log=log).hex
