"""Telemetry recording: MAVLink frames (live from a serial port, or replayed from a file) ->
one CSV row per ATTITUDE frame + a .tlog of the raw frames.

Contract with the firmware (docs/telemetry.md): system 1 / component 1; HEARTBEAT (base_mode
SAFETY_ARMED flag, custom_mode = the board's mode), NAMED_VALUE_INT "faults" (the fault bitmask),
ATTITUDE and ATTITUDE_TARGET (MAVLink's NED/FRD frame: the CSV has them in the model's, see
host/mavframe.py), SERVO_OUTPUT_RAW (servo1..4 us), DEBUG_VECT "U234" (U2, U3, U4),
NAMED_VALUE_FLOAT "U1", "loop_us", "ovr", SYS_STATUS, STATUSTEXT. Values other than ATTITUDE are
held at their latest.

Files: while recording, the CSV and .tlog are written as ``NAME.part`` and flushed at least once
a second; when the run ends (duration, Ctrl-C, port lost) they are renamed into place, so a file
named ``run.csv`` is always complete and a ``run.csv.part`` says "recording was cut short".
"""
from __future__ import annotations

import csv
import math
import os
import struct
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from quadgen.errors import QuadgenError
from quadgen.host.mavframe import attitude_model, attitude_target_model
from quadgen.host.mavstream import HOST_SYSID, OUR_SYSID, MavScanner

FAULT_BITS = {
    1: "imu_timeout", 2: "imu_nack", 4: "whoami", 8: "frozen", 16: "tilt",
    32: "law_invalid", 64: "hb_lost", 128: "rate_refused", 256: "wdt_reset",
}
FAULT_COLUMNS = [f"fault_{n}" for n in FAULT_BITS.values()]
COLUMNS = (["t", "phi", "theta", "psi", "dphi", "dtheta", "dpsi", "U1", "U2", "U3", "U4",
            "phi_d", "theta_d", "psi_d", "pwm1", "pwm2", "pwm3", "pwm4", "loop_us", "ovr",
            "armed", "faults"] + FAULT_COLUMNS + ["time_boot_ms", "t_host", "seq"])


class TelemetryError(QuadgenError):
    """No heartbeat, unreadable replay file, or similar telemetry problem."""


def _name(msg) -> str:
    n = msg.name
    if isinstance(n, bytes):
        n = n.decode("ascii", "replace")
    return n.rstrip("\x00")


@dataclass
class Decoder:
    """Turns accepted frames into CSV rows (dicts), one per ATTITUDE frame."""

    held: dict = field(default_factory=lambda: {c: math.nan for c in COLUMNS})
    t0_ms: int | None = None
    heartbeats: int = 0
    armed: bool = False
    faults: int = 0
    mode: int | None = None       # HEARTBEAT.custom_mode (quadgen.codegen.build.services.CUSTOM_MODES)
    statustext: list = field(default_factory=list)
    last_boot_ms: int | None = None
    acks: list = field(default_factory=list)  # (command, result) of every COMMAND_ACK

    def on_frame(self, frame) -> dict | None:
        m = frame.msg
        t = m.get_type()
        h = self.held
        if t == "ATTITUDE":
            if self.t0_ms is None or (self.last_boot_ms is not None and m.time_boot_ms + 1000 < self.last_boot_ms):
                self.t0_ms = m.time_boot_ms  # first frame, or the board rebooted: restart t
            self.last_boot_ms = m.time_boot_ms
            row = dict(h)
            phi, theta, psi, dphi, dtheta, dpsi = attitude_model(m)
            row.update(t=(m.time_boot_ms - self.t0_ms) * 1e-3, phi=phi, theta=theta, psi=psi,
                       dphi=dphi, dtheta=dtheta, dpsi=dpsi, time_boot_ms=m.time_boot_ms, t_host=frame.stamp if frame.stamp is not None else math.nan,
                       seq=frame.seq)
            return row
        if t == "HEARTBEAT":
            self.heartbeats += 1
            self.armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self.mode = int(m.custom_mode)
            h["armed"] = int(self.armed)
        elif t == "NAMED_VALUE_INT" and _name(m) == "faults":
            self.faults = int(m.value)
            h["faults"] = self.faults
            for bit, name in FAULT_BITS.items():
                h[f"fault_{name}"] = int(bool(self.faults & bit))
        elif t == "ATTITUDE_TARGET":
            h["phi_d"], h["theta_d"], h["psi_d"] = attitude_target_model(m)
        elif t == "SERVO_OUTPUT_RAW":
            h["pwm1"], h["pwm2"], h["pwm3"], h["pwm4"] = m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw
        elif t == "DEBUG_VECT" and _name(m) == "U234":
            h["U2"], h["U3"], h["U4"] = m.x, m.y, m.z
        elif t == "NAMED_VALUE_FLOAT":
            n = _name(m)
            if n in ("U1", "loop_us", "ovr"):
                h[n] = m.value
        elif t == "COMMAND_ACK":
            self.acks.append((int(m.command), int(m.result)))
        elif t == "STATUSTEXT":
            txt = m.text.decode("ascii", "replace") if isinstance(m.text, bytes) else m.text
            self.statustext.append(txt.rstrip("\x00"))
        return None


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


class RunWriter:
    """CSV + .tlog written to ``.part`` names, flushed every ``flush_s``, renamed on close."""

    def __init__(self, csv_path: Path, tlog_path: Path | None, flush_s: float = 0.5):
        self.csv_path = Path(csv_path)
        self.tlog_path = Path(tlog_path) if tlog_path else None
        self.csv_path.parent.mkdir(parents=True, exist_ok=True)
        self._csv_part = self.csv_path.with_name(self.csv_path.name + ".part")
        self._csvf = open(self._csv_part, "w", newline="")
        self._w = csv.writer(self._csvf)
        self._w.writerow(COLUMNS)
        self._tlogf = None
        if self.tlog_path:
            self._tlog_part = self.tlog_path.with_name(self.tlog_path.name + ".part")
            self._tlogf = open(self._tlog_part, "wb")
        self.flush_s = flush_s
        self._last_flush = time.monotonic()
        self.rows = 0
        self.tlog_frames = 0

    def frame(self, raw: bytes, stamp: float | None) -> None:
        if self._tlogf is not None:
            usec = int((stamp if stamp is not None else time.time()) * 1e6)
            self._tlogf.write(struct.pack(">Q", usec) + raw)
            self.tlog_frames += 1

    def row(self, row: dict) -> None:
        self._w.writerow([_fmt(row[c]) for c in COLUMNS])
        self.rows += 1

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_flush >= self.flush_s:
            for f in (self._csvf, self._tlogf):
                if f is not None:
                    f.flush()
                    os.fsync(f.fileno())
            self._last_flush = now

    def abort(self) -> None:
        """Drop the half-written files (bad input: nothing is left behind)."""
        for f, part in ((self._csvf, self._csv_part), (self._tlogf, getattr(self, "_tlog_part", None))):
            if f is not None:
                f.close()
                Path(part).unlink(missing_ok=True)

    def close(self) -> None:
        self.tick(force=True)
        self._csvf.close()
        os.replace(self._csv_part, self.csv_path)
        if self._tlogf is not None:
            self._tlogf.close()
            os.replace(self._tlog_part, self.tlog_path)


class Progress:
    """One live status line on stderr (only on a terminal), at most a few updates per second."""

    def __init__(self, stream=None, every_s: float = 0.5):
        self.stream = stream or sys.stderr
        self.live = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self._last = 0.0
        self._t0 = time.monotonic()
        self._last_rows = 0

    def line(self, rows, stats, decoder) -> str:
        el = max(time.monotonic() - self._t0, 1e-9)
        return (f"{rows} rows  {stats.frames / el:6.1f} frames/s  CRC errors {stats.bad}  drops {stats.drops}  "
                f"foreign {stats.foreign}  {'ARMED' if decoder.armed else 'disarmed'}  faults 0x{decoder.faults:x}")

    def update(self, rows, stats, decoder, force=False) -> None:
        now = time.monotonic()
        if self.live and (force or now - self._last >= self.every_s):
            self.stream.write("\r" + self.line(rows, stats, decoder).ljust(100)[:100])
            self.stream.flush()
            self._last = now

    def done(self) -> None:
        if self.live:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class RunResult:
    rows: int
    stats: object
    decoder: Decoder
    csv_path: Path
    tlog_path: Path | None
    reason: str


def replay(path: str | os.PathLike, out_csv: str | os.PathLike, tlog_out: str | os.PathLike | None = None,
           chunk: int = 4096) -> RunResult:
    """Decode a recorded stream: a .tlog (pymavlink's layout) or a raw byte capture."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TelemetryError(f"cannot read replay file {path}: {exc.strerror}") from None
    is_tlog = path.suffix.lower() == ".tlog"
    scanner = MavScanner(tlog=is_tlog)
    if is_tlog:
        tlog_out = None  # the input already is the .tlog
    writer = RunWriter(Path(out_csv), Path(tlog_out) if tlog_out else None)
    dec = Decoder()
    try:
        for i in range(0, len(data) + 1, chunk):  # the same incremental path as a live port
            part = data[i : i + chunk]
            frames = scanner.feed(part) if part else []
            if i + chunk >= len(data):
                frames += scanner.flush()
            for f in frames:
                _consume(f, dec, writer)
    except BaseException:
        writer.abort()
        raise
    if scanner.stats.frames == 0:
        writer.abort()
        raise TelemetryError(f"no MAVLink frames of system {OUR_SYSID} in {path} "
                             f"({len(data)} bytes, {scanner.stats.bad} bad candidates): is it a telemetry capture?")
    writer.close()
    return RunResult(writer.rows, scanner.stats, dec, writer.csv_path, writer.tlog_path, "end of file")


def _consume(frame, dec: Decoder, writer: RunWriter) -> None:
    writer.frame(frame.raw, frame.stamp)
    row = dec.on_frame(frame)
    if row is not None:
        writer.row(row)


# A stock MEGA's bootloader (stk500v2) waits about 1 s after every reset for a programmer and stays
# in programming mode while bytes keep coming (it starts the application ~3 s after the last one),
# so the host never talks into that window: it is silent until the board's first HEARTBEAT, and
# silent again from the moment the board has said nothing for this long (the board was reset:
# another program opened the port, the watchdog, the button) until its next HEARTBEAT. A running
# board streams ATTITUDE at 50 Hz (the PIL driver, on simulated time, waits 0.1 s: BOARD_QUIET_AFTER_S).
HOST_QUIET_AFTER_S = 0.5
QUIET_GAPS = 10     # ... or this many of the board's usual gaps between frames, if longer (a PIL
                    # board in simavr on a loaded machine runs many times slower than real time)


class Link:
    """A live serial link to the board: reads through the scanner, sends host messages while the
    board is heard (HOST_QUIET_AFTER_S). reset=False: open without a DTR edge where the platform
    allows (ports.open_port)."""

    def __init__(self, port: str, baud: int = 115200, reset: bool = True, log=None):
        from quadgen.host.ports import open_port
        self.port = port
        self.ser = open_port(port, baud, reset=reset)
        self.scanner = MavScanner()
        self.mav = mavlink.MAVLink(None, srcSystem=HOST_SYSID, srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER)
        self._last_hb = 0.0
        self.heard = False                  # a HEARTBEAT, and the board has not been silent since
        self._heard_at = -math.inf
        self._gap = 0.0                     # running mean of the wall time between the board's frames
        self.silences = 0                   # times the board went silent after it was heard
        self.log = log or (lambda text: print(text, file=sys.stderr))
        self._pending: list = []            # frames read but not yet handed out by messages()

    def read(self) -> list:
        import serial
        try:
            n = self.ser.in_waiting
            data = self.ser.read(n if n else 1)
        except (serial.SerialException, OSError) as exc:
            from quadgen.host.ports import SerialPortError
            raise SerialPortError(f"lost the port {self.port} ({exc}): check the cable") from None
        frames = self.scanner.feed(data, stamp=time.time()) if data else []
        now = time.monotonic()
        if self._pending:                   # a messages() reader stopped inside a batch: its rest first
            frames, self._pending = self._pending + frames, []
        if frames:
            if self.heard:                  # how far apart the board's frames come (a slow PIL board)
                self._gap = 0.9 * self._gap + 0.1 * (now - self._heard_at)
            self._heard_at = now
            if not self.heard and any(f.msg.get_type() == "HEARTBEAT" for f in frames):
                self.heard = True
        elif self.heard and now - self._heard_at > max(HOST_QUIET_AFTER_S, QUIET_GAPS * self._gap):
            self.heard = False
            self.silences += 1
            self.log(f"the board on {self.port} went silent: reset? (any program opening its port resets a "
                     "MEGA, and so do the watchdog and the button; an armed board comes back disarmed); "
                     "this host stays quiet until the board's next HEARTBEAT")
        return frames

    @property
    def frame_gap(self) -> float:
        """The running mean of the wall time between the board's frames (0 before two)."""
        return self._gap

    def send(self, msg) -> bool:
        """Send msg if the board is heard (False: held back, the board may be in its bootloader)."""
        import serial
        if not self.heard:
            return False
        raw = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        try:
            self.ser.write(raw)
        except (serial.SerialException, OSError) as exc:
            from quadgen.host.ports import SerialPortError
            raise SerialPortError(f"cannot write to {self.port} ({exc}): check the cable") from None
        return True

    def heartbeat(self, every_s: float = 0.5) -> None:
        # the firmware disarms when the host heartbeat is gone for 1.5 s (docs/telemetry.md)
        now = time.monotonic()
        if now - self._last_hb >= every_s:
            self.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                        0, 0, mavlink.MAV_STATE_ACTIVE, 3))
            self._last_hb = now

    def wait_heartbeat(self, timeout_s: float) -> list:
        """Wait, silent, out the board's reset (opening the port resets a MEGA through DTR; its
        bootloader then listens ~1 s) until the first HEARTBEAT of system 1. Returns every frame
        read since the port opened (the boot's texts come before the first heartbeat); the host's
        heartbeats start from there."""
        deadline = time.monotonic() + timeout_s
        seen: list = []
        while time.monotonic() < deadline:
            frames = self.read()
            seen += frames
            if any(f.msg.get_type() == "HEARTBEAT" for f in frames):
                self.heartbeat()
                return seen
        st = self.scanner.stats
        raise TelemetryError(
            f"no HEARTBEAT from system {OUR_SYSID} on {self.port} within {timeout_s:g} s "
            f"({st.bytes_in} bytes read, {st.bad} bad frames): wrong port, wrong baud rate, no quadgen "
            "firmware flashed, or the board held in its bootloader by another program sending on the port")

    def messages(self, timeout_s: float):
        """The board's messages for at most timeout_s (heartbeats sent meanwhile)."""
        deadline = time.monotonic() + timeout_s
        while True:
            if not self._pending:
                if time.monotonic() >= deadline:
                    return
                self.heartbeat()
                self._pending = self.read()
                continue
            # handed out one at a time, so a reader that stops after an answer (an ACK) leaves the
            # frames after it to the next read, not lost with the rest of the batch
            yield self._pending.pop(0).msg

    def close(self) -> None:
        try:
            self.ser.close()
        except Exception:
            pass


def record(link: Link, out_csv, tlog_out, duration: float | None = None, wait_s: float = 10.0,
           progress: Progress | None = None, on_tick=None) -> RunResult:
    """Record from ``link`` until ``duration`` seconds after the first heartbeat, Ctrl-C, or a lost
    port. ``on_tick(link, decoder, elapsed)`` (experiments) is called every loop turn; it may
    return "stop" to end the run."""
    first = link.wait_heartbeat(wait_s)
    writer = RunWriter(Path(out_csv), Path(tlog_out) if tlog_out else None)
    dec = Decoder()
    progress = progress or Progress()
    t_start = time.monotonic()
    reason = "duration"
    try:
        for f in first:
            _consume(f, dec, writer)
        while True:
            elapsed = time.monotonic() - t_start
            if duration is not None and elapsed >= duration:
                break
            link.heartbeat()
            for f in link.read():
                _consume(f, dec, writer)
            if on_tick is not None and on_tick(link, dec, elapsed) == "stop":
                reason = "experiment done"
                break
            writer.tick()
            progress.update(writer.rows, link.scanner.stats, dec)
    except KeyboardInterrupt:
        reason = "Ctrl-C"
    finally:
        for f in link.scanner.flush():
            _consume(f, dec, writer)
        writer.close()
        progress.update(writer.rows, link.scanner.stats, dec, force=True)
        progress.done()
    return RunResult(writer.rows, link.scanner.stats, dec, writer.csv_path, writer.tlog_path, reason)


def summary(res: RunResult) -> str:
    st = res.stats
    s = (f"{res.rows} rows -> {res.csv_path}" + (f", {res.tlog_path}" if res.tlog_path else "") +
         f" ({res.reason}; {st.frames} frames, {st.bad} CRC errors, {st.drops} drops, {st.foreign} foreign)")
    if res.decoder.statustext:
        s += "; board said: " + " | ".join(res.decoder.statustext[-3:])
    return s
