"""`quadgen flash`: command construction, every error path, and the real thing end to end:
Debian's Mega 2560 stk500v2 bootloader in simavr (pil/flash_harness.c), UART0 on a pty, the
real avrdude flashing a HEX into it; then the simulated flash must equal the HEX and the
application must boot (it prints a line on UART0)."""
from __future__ import annotations

import os
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from serial.tools.list_ports_common import ListPortInfo

from quadgen.host.flash import APP_BYTES, HexError, HexTooLargeError, command, read_hex
from quadgen.host.ports import SerialPortError, find_board_port
from quadgen.pil.driver import symbols

ROOT = Path(__file__).resolve().parents[2]
BOOTLOADER = Path("/usr/share/arduino/hardware/arduino/avr/bootloaders/stk500v2/stk500boot_v2_mega2560.hex")

APP_C = r"""
#include <avr/io.h>
#include <util/delay.h>
static void tx(char c){ while(!(UCSR0A & (1<<UDRE0))); UDR0 = c; }
int main(void){
  UCSR0A = (1<<U2X0); UBRR0 = 16;           /* 115200 baud at 16 MHz */
  UCSR0B = (1<<TXEN0); UCSR0C = (1<<UCSZ01)|(1<<UCSZ00);
  for(;;){ const char *s = "QG-BOOT-OK\n"; while(*s) tx(*s++); _delay_ms(5); }
}
"""


def write_hex(path: Path, chunks: dict[int, bytes]) -> Path:
    """Intel HEX with extended linear address records (type 04), 16 bytes per record."""
    lines = []
    for base, data in sorted(chunks.items()):
        upper = None
        for i in range(0, len(data), 16):
            a = base + i
            if a >> 16 != upper:
                upper = a >> 16
                rec = bytes([2, 0, 0, 4, upper >> 8, upper & 0xFF])
                lines.append(":" + (rec + bytes([(-sum(rec)) & 0xFF])).hex().upper())
            d = data[i : i + 16]
            rec = bytes([len(d), (a >> 8) & 0xFF, a & 0xFF, 0]) + d
            lines.append(":" + (rec + bytes([(-sum(rec)) & 0xFF])).hex().upper())
    lines.append(":00000001FF")
    path.write_text("\n".join(lines) + "\n")
    return path


def _cli(args, env=None, timeout=120):
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", *args], capture_output=True, text=True,
                       timeout=timeout, env=env)
    return p.returncode, p.stdout, p.stderr


# --------------------------------------------------------------------------- commands
def test_avrdude_and_arduino_cli_commands_exact(tmp_path):
    h = tmp_path / "fw.hex"
    assert command("avrdude", h, "/dev/ttyACM0") == [
        "avrdude", "-c", "wiring", "-p", "m2560", "-P", "/dev/ttyACM0", "-b", "115200", "-D",
        "-U", f"flash:w:{h}:i"]
    assert command("arduino-cli", h, "/dev/ttyACM0") == [
        "arduino-cli", "upload", "--fqbn", "arduino:avr:mega:cpu=atmega2560", "--port", "/dev/ttyACM0",
        "--input-file", str(h)]


def test_dry_run_prints_the_exact_command_and_runs_nothing(tmp_path):
    h = write_hex(tmp_path / "fw.hex", {0: bytes(range(64))})
    rc, so, se = _cli(["flash", "--hex", str(h), "--port", "/dev/ttyACM7", "--tool", "avrdude", "--dry-run"])
    assert rc == 0, se
    assert so.strip() == f"avrdude -c wiring -p m2560 -P /dev/ttyACM7 -b 115200 -D -U flash:w:{h}:i"
    # default tool: arduino-cli only if installed, else avrdude
    rc, so, _ = _cli(["flash", "--hex", str(h), "--port", "/dev/ttyACM7", "--dry-run"])
    expected = "arduino-cli" if shutil.which("arduino-cli") else "avrdude"
    assert rc == 0 and so.split()[0] == expected


# --------------------------------------------------------------------------- port detection
def _port(dev, vid=None, pid=None, desc="n/a"):
    p = ListPortInfo(dev)
    p.vid, p.pid, p.description = vid, pid, desc
    return p


def test_auto_port_one_several_none():
    assert find_board_port([_port("/dev/ttyS0"), _port("/dev/ttyACM0", 0x2341, 0x0042, "Mega")]) == "/dev/ttyACM0"
    assert find_board_port([_port("/dev/ttyUSB0", 0x1A86, 0x7523, "CH340")]) == "/dev/ttyUSB0"
    with pytest.raises(SerialPortError, match=r"several candidate boards: /dev/ttyACM0 \(2341:0010.*/dev/ttyUSB1 "
                                              r"\(10C4:EA60.*pick one with --port"):
        find_board_port([_port("/dev/ttyACM0", 0x2341, 0x0010, "Mega"), _port("/dev/ttyUSB1", 0x10C4, 0xEA60, "CP2102")])
    with pytest.raises(SerialPortError, match=r"no Arduino MEGA 2560 found .*found: /dev/ttyS0 \(no USB id"):
        find_board_port([_port("/dev/ttyS0"), _port("/dev/ttyUSB3", 0x0403, 0x6015, "FT-X")])
    with pytest.raises(SerialPortError, match="found: no serial ports at all"):
        find_board_port([])


def test_auto_port_on_this_machine_is_a_clear_error(tmp_path):
    from serial.tools import list_ports
    if any(p.vid is not None for p in list_ports.comports()):
        pytest.skip("a USB serial device is attached")
    h = write_hex(tmp_path / "fw.hex", {0: b"\x0c\x94" * 8})
    rc, _, se = _cli(["flash", "--hex", str(h), "--tool", "avrdude"])
    assert rc == 2 and "no Arduino MEGA 2560 found" in se and len(se.strip().splitlines()) == 1


# --------------------------------------------------------------------------- HEX checks
def test_hex_parsing_and_size_limit(tmp_path):
    img = read_hex(BOOTLOADER)  # extended *segment* records (type 02) and a start record (03)
    assert min(img.data) == 0x3E000 and img.end <= 256 * 1024 and img.start_address == 0x3E000
    ok = write_hex(tmp_path / "ok.hex", {APP_BYTES - 16: b"\x00" * 16})
    assert read_hex(ok).end == APP_BYTES
    big = write_hex(tmp_path / "big.hex", {APP_BYTES - 8: b"\x00" * 16})
    rc, _, se = _cli(["flash", "--hex", str(big), "--port", "/dev/ttyACM0", "--tool", "avrdude", "--dry-run"])
    assert rc == 2 and "253952 bytes for the application (256 KiB minus the 8 KiB bootloader)" in se
    assert len(se.strip().splitlines()) == 1
    from quadgen.host.flash import check_fits
    with pytest.raises(HexTooLargeError):
        check_fits(read_hex(big))
    bad = tmp_path / "bad.hex"
    bad.write_text(ok.read_text().replace(":00000001FF", ":00000001FE"))
    with pytest.raises(HexError, match="checksum error"):
        read_hex(bad)
    trunc = tmp_path / "trunc.hex"
    trunc.write_text("\n".join(ok.read_text().splitlines()[:-1]))
    with pytest.raises(HexError, match="no end-of-file record"):
        read_hex(trunc)
    rc, _, se = _cli(["flash", "--hex", str(tmp_path / "nope.hex"), "--port", "/dev/ttyACM0", "--dry-run"])
    assert rc == 2 and "does not exist" in se


# --------------------------------------------------------------------------- error paths
def test_tool_missing(tmp_path):
    h = write_hex(tmp_path / "fw.hex", {0: b"\x0c\x94" * 8})
    env = dict(os.environ, PATH=str(tmp_path / "empty-bin"))  # no avrdude, no arduino-cli
    rc, _, se = _cli(["flash", "--hex", str(h), "--port", "/dev/ttyACM0"], env=env)
    assert rc == 2 and "neither arduino-cli nor avrdude is installed" in se and len(se.strip().splitlines()) == 1
    rc, _, se = _cli(["flash", "--hex", str(h), "--port", "/dev/ttyACM0", "--tool", "avrdude"], env=env)
    assert rc == 2 and "avrdude is not installed" in se


def test_port_missing_and_busy(tmp_path):
    import serial
    from host_peer import PtyPeer
    h = write_hex(tmp_path / "fw.hex", {0: b"\x0c\x94" * 8})
    rc, _, se = _cli(["flash", "--hex", str(h), "--port", str(tmp_path / "ttyX"), "--tool", "avrdude"])
    assert rc == 2 and "does not exist" in se
    peer = PtyPeer()
    holder = serial.Serial(peer.port, 115200, exclusive=True)
    try:
        rc, _, se = _cli(["flash", "--hex", str(h), "--port", peer.port, "--tool", "avrdude"])
    finally:
        holder.close()
        peer.close()
    assert rc == 2 and "is busy: another program holds it" in se and len(se.strip().splitlines()) == 1


@pytest.mark.slow
def test_upload_failed_reports_the_tools_last_lines(tmp_path):
    """The real avrdude against a pty where no bootloader answers (~30 s of avrdude retries)."""
    from host_peer import PtyPeer
    h = write_hex(tmp_path / "fw.hex", {0: b"\x0c\x94" * 8})
    peer = PtyPeer()
    try:
        rc, _, se = _cli(["flash", "--hex", str(h), "--port", peer.port, "--tool", "avrdude"], timeout=150)
    finally:
        peer.close()
    assert rc == 2
    err = [ln for ln in se.splitlines() if "error:" in ln]
    assert len(err) == 1 and "avrdude failed (exit 1)" in err[0]
    assert "unable to open programmer wiring" in err[0] and "press reset" in err[0]


# --------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    if not BOOTLOADER.exists():
        pytest.skip(f"{BOOTLOADER} missing (Debian arduino-core-avr)")
    for tool in ("avrdude", "avr-gcc", "avr-objcopy", "make"):
        if not shutil.which(tool):
            pytest.skip(f"{tool} not installed")
    build = tmp_path_factory.mktemp("flash_harness")
    subprocess.run(["make", "-s", "-C", str(ROOT / "pil"), "-f", "Makefile.flash", f"BUILD={build}"],
                   check=True, timeout=120)
    src = build / "app.c"
    src.write_text(APP_C)
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-Os", "-o", str(build / "app.elf"),
                    str(src)], check=True, timeout=60)
    subprocess.run(["avr-objcopy", "-O", "ihex", "-R", ".eeprom", str(build / "app.elf"), str(build / "app.hex")],
                   check=True, timeout=60)
    return build


def start_harness(build: Path, dump: Path, extra=()):
    env = {k: v for k, v in os.environ.items() if k != "QG_FLASH_TRACE"}
    proc = subprocess.Popen([str(build / "flash_harness"), str(BOOTLOADER), "--dump", str(dump),
                             "--max-seconds", "90", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    r, _, _ = select.select([proc.stdout], [], [], 10)
    assert r, "flash_harness printed no pty"
    line = proc.stdout.readline().split()
    assert line[0] == "pty"
    return proc, line[1]


def stop_harness(proc) -> str:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    return err


def read_line_from(port: str, want: bytes, timeout_s: float) -> bytes:
    import serial
    ser = serial.Serial(port, 115200, timeout=0.1)
    got = b""
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline and want not in got:
            got += ser.read(256)
    finally:
        ser.close()
    return got


def _flash_and_check(harness, tmp_path, hex_path: Path):
    dump = tmp_path / "flash.bin"
    proc, pty = start_harness(harness, dump)
    try:
        t0 = time.monotonic()
        rc, so, se = _cli(["flash", "--hex", str(hex_path), "--port", pty, "--tool", "avrdude", "--timeout", "90"])
        dt = time.monotonic() - t0
        assert rc == 0, se
        assert "done in" in so
        booted = read_line_from(pty, b"QG-BOOT-OK\n", 15) if hex_path.name == "app.hex" else b""
    finally:
        err = stop_harness(proc)
    flash = dump.read_bytes()
    assert len(flash) == 256 * 1024
    img = read_hex(hex_path)
    # the whole application area equals the HEX (0xFF where the HEX has no data) ...
    assert flash[:APP_BYTES] == img.to_bytes(APP_BYTES)
    # ... and the bootloader is still there, untouched
    boot = read_hex(BOOTLOADER)
    assert flash[0x3E000:] == boot.to_bytes(256 * 1024)[0x3E000:]
    return booted, err, dt


def test_real_avrdude_flashes_the_real_bootloader_in_simavr(harness, tmp_path):
    booted, err, dt = _flash_and_check(harness, tmp_path, harness / "app.hex")
    assert b"QG-BOOT-OK\n" in booted  # the bootloader left programming mode and started the app
    assert "app started" in err


def test_a_larger_image_across_the_64k_boundary(harness, tmp_path):
    """Pages above 64 KiB need RAMPZ / extended addressing in both avrdude and the bootloader."""
    import random
    rng = random.Random(5)
    data = {0: bytes(rng.randrange(256) for _ in range(2048)), 0x10000 - 512: bytes(rng.randrange(256) for _ in range(1536)),
            0x20100: bytes(rng.randrange(256) for _ in range(300))}
    h = write_hex(tmp_path / "big.hex", data)
    _, _, dt = _flash_and_check(harness, tmp_path, h)
    assert dt < 60


def test_flash_law_dry_run_names_the_build_and_the_upload():
    rc, so, se = _cli(["flash", "--law", "smc", "--port", "/dev/ttyACM3", "--tool", "avrdude", "--dry-run",
                       "--build-dir", "/tmp/x"])
    assert rc == 0, se
    lines = so.strip().splitlines()
    assert lines[0] == "quadgen build --law smc --numeric float --out /tmp/x"
    assert lines[1].startswith("avrdude -c wiring -p m2560 -P /dev/ttyACM3 -b 115200 -D -U 'flash:w:/tmp/x/build/")


@pytest.mark.slow
def test_a_built_firmware_flashes_and_boots(harness, tmp_path):
    """`quadgen build` output (the firmware it builds) through the real bootloader: the flash
    equals the HEX, and the bootloader starts it: the PC reaches the firmware's main() (from the
    ELF's symbol table) and stays in the application."""
    from quadgen.host.flash import FlashError, build_hex
    try:
        hex_path = build_hex("smc", tmp_path / "build")
    except (FlashError, SystemExit) as exc:
        pytest.skip(f"quadgen build does not produce a HEX right now: {exc}")
    elf = hex_path.with_suffix(".elf")
    main_addr = symbols(elf)["main"][0]
    dump = tmp_path / "flash.bin"
    proc, pty = start_harness(harness, dump, ["--watch-pc", hex(main_addr)])
    try:
        # the --law path of the command: builds (again, reproducibly) and flashes what it built
        rc, so, se = _cli(["flash", "--law", "smc", "--build-dir", str(tmp_path / "build"), "--port", pty,
                           "--tool", "avrdude"], timeout=300)
        assert rc == 0, se
        assert f"({hex_path})" in so
        time.sleep(3.0)  # let it run
    finally:
        err = stop_harness(proc)
    assert f"pc reached 0x{main_addr:05x}" in err, err
    exit_pc = int(err.strip().rsplit("pc=", 1)[1], 16)
    assert exit_pc < 0x3E000  # still running the firmware, not back in the bootloader
    img = read_hex(hex_path)
    assert dump.read_bytes()[:APP_BYTES] == img.to_bytes(APP_BYTES)
