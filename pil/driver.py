"""Processor in the loop: the MEGA 2560 firmware (.elf) in simavr against the Python plant.

The C harness (pil/qg_pil.c on libsimavr) runs the chip; this module builds it, starts it as a
subprocess with a socketpair for the lock-step control channel, and every plant step (1 ms of
chip time) sends the true motion (specific force and body rates for the simulated MPU-6050)
and reads back the four ESC pulse widths. UART0 of the chip is a pty: `MavLink` talks MAVLink
to it exactly as a host tool talks to a board. Every wait is bounded (socket timeouts).

    harness = Harness(elf)                      # starts qg_pil, pty at harness.pty
    pwm = harness.step(1000, acc, gyro)         # -> Pwm(t_us, us[4], period_us, cpu_state)
    harness.fault("nack", 1)                    # nack | sda | freeze <0|1>, glitch, whoami <v>,
                                                # rxflood <n>, wdreset
    harness.close()

`run_pil(...)` flies a scenario of SCENARIOS (bench-pitch-step, bench-roll-step, hover, seed) and returns a
`PilRun` with the Flight rows (same CSV columns as `quadgen sim`), the decoded telemetry and the
raw byte log of the UART.
"""
from __future__ import annotations

import hashlib
import math
import os
import shutil
import socket
import subprocess
import termios
import tty
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable

import numpy as np

from quadgen.cache import user_cache
from quadgen.errors import QuadgenError, ToolchainError

F_CPU = 16_000_000
STEP_US = 1000                       # plant step = lock-step quantum (1 ms of chip time)
HARNESS_SOURCES = ("qg_pil.c", "qg_mpu6050.c", "qg_uart_pty.c", "qg_mpu6050.h", "qg_uart_pty.h")



@dataclass(frozen=True)
class PilScenario:
    mode: str              # the firmware mode it needs: bench or flight
    rig: bool              # on the pitch/roll rig (translation locked), else free flight
    duration_s: float      # simulated seconds by default (flight: from the arming)
    step_axis: str | None  # the bench step's axis (theta, phi), None without a step
    help: str


MIN_STEP_S = 1.0      # a bench step is flown for at least this long (its rise, overshoot and steady state)

# The PIL scenarios, the one registry (`quadgen pil --scenario` offers these).
SCENARIOS = {
    "bench-pitch-step": PilScenario("bench", True, 4.0, "theta", "test rig, translation locked: a pitch step"),
    "bench-roll-step": PilScenario("bench", True, 4.0, "phi", "test rig, translation locked: a roll step"),
    "hover": PilScenario("bench", False, 4.0, None, "free flight, attitude hold at hover thrust, taken off by hand"),
    "seed": PilScenario("flight", False, 60.0, None, "the chapter's spiral with its disturbances: flight-mode firmware, "
                                              "the full cascade on host position at 100 Hz"),
}
GCS_SYSID, GCS_COMPID = 255, 190
from quadgen.codegen.build.firmware import BuiltFirmware, build_firmware  # noqa: E402,F401 (re-exported)
from quadgen.codegen.build.platform import GROUND_SLOPE_MAX_DEG  # noqa: E402
from quadgen.codegen.build.platform import BENCH_TRAVEL_DEG, RATE_BUSY_TEXT, RATE_REFUSED_TEXT, platform_default  # noqa: E402
# the start-up check's window and its repeats for a busy background, as the firmware defines them
RATE_CHECK_S = platform_default("QG_RATE_CHECK_MS") / 1e3
IDLE_RETRIES = int(platform_default("QG_IDLE_RETRIES"))
RATE_BUSY_S = IDLE_RETRIES * RATE_CHECK_S + 0.2     # every repeat, and a margin
# The stock MEGA 2560's bootloader (Debian: arduino-core-avr); every PIL board boots through it
STOCK_BOOTLOADER = Path("/usr/share/arduino/hardware/arduino/avr/bootloaders/stk500v2/stk500boot_v2_mega2560.hex")
# qg_spool.h's states (ArduPilot's AP_Motors SpoolState order)
SPOOL_STATES = ("shut_down", "ground_idle", "spooling_up", "unlimited", "spooling_down")
SPOOL_UNLIMITED = SPOOL_STATES.index("unlimited")
FAULT_BITS = {1: "imu_timeout", 2: "imu_nack", 4: "whoami", 8: "imu_frozen", 16: "tilt",
              32: "law_invalid", 64: "heartbeat_lost", 128: "rate_refused", 256: "watchdog_reset"}


def latest_faults(messages) -> int:
    """The last fault bitmask of [(t, message)] (NAMED_VALUE_INT "faults"), 0 before the first."""
    for _, m in reversed(messages):
        if m.get_type() == "NAMED_VALUE_INT" and m.name.rstrip("\x00") == "faults":
            return int(m.value)
    return 0


class PilError(QuadgenError):
    """The PIL harness or the simulated board did not behave (no answer, crash, refused rate)."""


# ---------------------------------------------------------------- building


def harness_source_dir() -> Path:
    return Path(str(resources.files("quadgen.pil")))


def build_harness(cache: Path | None = None) -> Path:
    """Compile qg_pil against libsimavr (cached by a hash of its sources)."""
    src = harness_source_dir()
    digest = hashlib.sha256()
    for name in HARNESS_SOURCES:
        digest.update((src / name).read_bytes())
    root = Path(cache) if cache else user_cache() / f"pil-{digest.hexdigest()[:12]}"
    exe = root / "qg_pil"
    if exe.exists():
        return exe
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise ToolchainError("gcc not found: install a C compiler (Debian: apt-get install gcc)")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        raise ToolchainError("simavr headers not found: apt-get install simavr libsimavr-dev")
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f"qg_pil.{os.getpid()}"
    cmd = [cc, "-O2", "-g", "-Wall", "-Wextra", "-std=gnu11", "-I/usr/include/simavr", "-o", str(tmp),
           *[str(src / n) for n in HARNESS_SOURCES if n.endswith(".c")], "-lsimavr", "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise ToolchainError(f"PIL harness build failed:\n{' '.join(cmd)}\n{done.stderr.strip()[-3000:]}")
    tmp.replace(exe)
    return exe


def symbols(elf: Path, demangle: bool = False) -> dict[str, tuple[int, int]]:
    """{name: (address as avr-nm prints it, size in bytes, 0 if unknown)} of an .elf's symbols:
    flash addresses as they are, data-space ones offset by 0x800000 (see `symbol`)."""
    out = subprocess.run(["avr-nm", "-S", *(["-C"] if demangle else []), str(elf)], capture_output=True,
                         text=True, check=True).stdout
    table = {}
    for line in out.splitlines():  # "addr size type name" or "addr type name" (a demangled name has spaces)
        fields = line.split()
        if len(fields) >= 4 and len(fields[2]) == 1:
            addr, size, _, name = line.split(maxsplit=3)
            table[name] = int(addr, 16), int(size, 16)
        elif len(fields) >= 3 and len(fields[1]) == 1:
            addr, _, name = line.split(maxsplit=2)
            table[name] = int(addr, 16), 0
    return table


def symbol(elf: Path, name: str) -> tuple[int, int]:
    """(SRAM (data space) address, size in bytes, 0 if unknown) of a firmware variable, for
    Harness.peek/poke."""
    found = symbols(elf).get(name)
    if found is None:
        raise PilError(f"symbol {name} not in {elf}")
    return found[0] - 0x800000, found[1]


def symbol_address(elf: Path, name: str) -> int:
    return symbol(elf, name)[0]


# ---------------------------------------------------------------- the harness process


# the pins of the harness's "pwm" reply, in its order (qg_pil.c: OC3A, OC3B, OC3C, OC4A)
HARNESS_PINS = (5, 2, 3, 6)


@dataclass
class Pwm:
    t_us: float
    us: tuple[float, float, float, float]   # pulse widths on HARNESS_PINS, in that order
    period_us: float
    cpu_state: int

    def on_pin(self, pin: int) -> float:
        return self.us[HARNESS_PINS.index(pin)]


def stock_bootloader() -> Path:
    if not STOCK_BOOTLOADER.exists():
        raise ToolchainError(f"the MEGA 2560 bootloader {STOCK_BOOTLOADER} is missing: "
                             "apt-get install arduino-core-avr")
    return STOCK_BOOTLOADER


class Harness:
    """qg_pil as a subprocess; one request line, one answer line, each within `timeout` s.

    A stock MEGA 2560: the chip boots through `bootloader` (the stk500v2 HEX, reset vector in the
    boot section; None: the application's own reset vector, a chip flashed over ISP without
    BOOTRST), and `auto_reset` (the board's DTR reset) resets it whenever another program opens
    the pty (False: the reset disabled, the 10 uF capacitor)."""

    def __init__(self, elf: Path, *, exe: Path | None = None, seed: int = 1, timeout: float = 20.0,
                 uart_capture: Path | None = None, log: Path | None = None, pty_link: Path | None = None,
                 eeprom: Path | None = None, bootloader: Path | None | str = "stock", auto_reset: bool = True):
        self.exe = exe or build_harness()
        if bootloader == "stock":
            bootloader = stock_bootloader()
        parent, child = socket.socketpair()
        self._sock = parent
        self._sock.settimeout(timeout)
        cmd = [str(self.exe), "--elf", str(elf), "--ctl-fd", str(child.fileno()), "--seed", str(seed)]
        if bootloader:
            cmd += ["--bootloader", str(bootloader)]
        if not auto_reset:
            cmd += ["--no-auto-reset"]
        if uart_capture:
            cmd += ["--uart-capture", str(uart_capture)]
        if pty_link:
            cmd += ["--pty-link", str(pty_link)]
        if eeprom:                    # the chip's EEPROM, kept in this file across runs (saved at close)
            cmd += ["--eeprom", str(eeprom)]
        self._log = open(log, "w") if log else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, pass_fds=[child.fileno()], stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=self._log)
        child.close()
        self._rfile = self._sock.makefile("r")
        ready = self._readline()
        if not ready.startswith("ready "):
            self.close()
            raise PilError(f"harness did not start: {ready!r}")
        self.pty = ready.split(" ", 1)[1]
        self.t_us = 0.0

    def _readline(self) -> str:
        try:
            line = self._rfile.readline()
        except (socket.timeout, TimeoutError):
            raise PilError("PIL harness did not answer in time (simulated chip stuck?)") from None
        if not line:
            code = self.proc.poll()
            raise PilError(f"PIL harness exited (code {code})")
        return line.strip()

    def request(self, line: str) -> str:
        try:
            self._sock.sendall((line + "\n").encode())
        except OSError as exc:
            raise PilError(f"PIL harness not reachable: {exc}") from None
        answer = self._readline()
        if answer.startswith("err"):
            raise PilError(f"harness refused {line!r}: {answer}")
        return answer

    def step(self, us: float, acc, gyro) -> Pwm:
        # as Python floats: %-formatting numpy scalars costs five times as much, same text
        a = self.request("step %.1f %.6f %.6f %.6f %.7f %.7f %.7f" % (us, *np.asarray(acc, dtype=float).tolist(),
                                                                      *np.asarray(gyro, dtype=float).tolist()))
        parts = a.split()
        if parts[0] != "pwm":
            raise PilError(f"unexpected harness answer {a!r}")
        self.t_us = float(parts[1])
        pwm = Pwm(self.t_us, tuple(float(v) for v in parts[2:6]), float(parts[6]), int(parts[7]))
        if pwm.cpu_state >= 6:   # cpu_Done / cpu_Crashed
            raise PilError(f"simulated chip stopped (state {pwm.cpu_state}) at t = {self.t_us / 1e6:.3f} s")
        return pwm

    def registers(self) -> list[int]:
        """The simulated chip's data registers 0x3B..0x48 now, as signed words: ax ay az temp gx gy gz."""
        data = bytes.fromhex(self.request("regs").split()[1])
        return [int.from_bytes(data[i:i + 2], "big", signed=True) for i in range(0, 14, 2)]

    def set(self, name: str, value: float) -> None:
        self.request(f"set {name} {float(value)!r}")   # a numpy scalar's repr is not a number

    def fault(self, name: str, value: int | None = None) -> None:
        self.request(f"fault {name}" + ("" if value is None else f" {int(value)}"))

    def peek(self, addr: int, n: int) -> bytes:
        return bytes.fromhex(self.request(f"peek {addr} {n}").split()[1])

    def poke(self, addr: int, data: bytes) -> None:
        self.request(f"poke {addr} {data.hex()}")

    def eeprom(self, offset: int, n: int) -> bytes:
        """n bytes of the chip's EEPROM from offset, as they are now."""
        return bytes.fromhex(self.request(f"eeprom peek {offset} {n}").split()[1])

    def stats(self) -> dict[str, str]:
        return dict(kv.split("=", 1) for kv in self.request("stats").split()[1:])

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._sock.sendall(b"quit\n")
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._sock.close()
        if self._log is not subprocess.DEVNULL:
            self._log.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---------------------------------------------------------------- MAVLink over the pty


class MavLink:
    """The host side of the simulated board's UART: a GCS (sysid 255) on the pty."""

    def __init__(self, pty: str, raw_log: Path | None = None, tlog: Path | None = None):
        from pymavlink.dialects.v20 import common as mavlink2
        self.m = mavlink2
        self.fd = os.open(pty, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd, termios.TCSANOW)
        self.mav = mavlink2.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True
        self.raw = open(raw_log, "wb") if raw_log else None
        self.tlog = open(tlog, "wb") if tlog else None
        self.messages: list[tuple[float, object]] = []   # (sim time s, message) of our board
        # the .tlog's stamps: wall-clock microseconds (pymavlink's tools read dates from them), the
        # link's opening plus the board's sim time, so frames keep the chip's own spacing
        import time
        self.t0_wall = time.time()
        self.bytes_in = 0

    def send(self, msg) -> None:
        data = msg.pack(self.mav)
        os.write(self.fd, data)

    def heartbeat(self) -> None:
        self.send(self.m.MAVLink_heartbeat_message(self.m.MAV_TYPE_GCS, self.m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

    def arm(self, on: bool = True) -> None:
        self.send(self.m.MAVLink_command_long_message(1, 1, self.m.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                      1.0 if on else 0.0, 0, 0, 0, 0, 0, 0))

    def attitude_target(self, phi: float, theta: float, psi: float, thrust: float) -> None:
        """The model's attitude setpoint, sent as MAVLink's NED/FRD quaternion."""
        from quadgen.host.mavframe import setpoint_quat
        self.send(self.m.MAVLink_set_attitude_target_message(0, 1, 1, 0b00000111, setpoint_quat(phi, theta, psi),
                                                             0, 0, 0, thrust))

    def level_calibration(self) -> None:
        """MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2 (board level): the firmware measures acc_offset."""
        from quadgen.host.level import level_command
        self.send(level_command())

    def erase_level(self) -> None:
        """MAV_CMD_PREFLIGHT_STORAGE, param1 = 2 (reset to defaults): the stored acc_offset goes."""
        from quadgen.host.level import erase_command
        self.send(erase_command())

    # flight mode: the model's frame (x north, y west, z up) sent as NED (model.to_mavlink_*)
    def local_position(self, t_ms: int, p, v) -> None:
        from quadgen.codegen.model import to_mavlink_vector as ned
        self.send(self.m.MAVLink_local_position_ned_message(t_ms, *ned(p), *ned(v)))

    def att_pos_mocap(self, t_us: int, phi: float, theta: float, psi: float, p) -> None:
        """A motion-capture pose: the model's Z-Y-X angles and position as NED/FRD."""
        from quadgen.codegen.model import to_mavlink_vector as ned
        from quadgen.host.mavframe import setpoint_quat
        self.send(self.m.MAVLink_att_pos_mocap_message(t_us, setpoint_quat(phi, theta, psi), *ned(p)))

    def position_target(self, t_ms: int, ref) -> None:
        """ref: one row of the law's reference (x y z psi, dx dy dz dpsi, ddx ddy ddz ddpsi)."""
        from quadgen.codegen.model import to_mavlink_euler, to_mavlink_vector as ned
        r = [float(v) for v in ref]
        yaw, yaw_rate = to_mavlink_euler(0.0, 0.0, r[3])[2], to_mavlink_euler(0.0, 0.0, r[7])[2]
        self.send(self.m.MAVLink_set_position_target_local_ned_message(
            t_ms, 1, 1, self.m.MAV_FRAME_LOCAL_NED, 0, *ned(r[0:3]), *ned(r[4:7]), *ned(r[8:11]), yaw, yaw_rate))

    def poll(self, t: float) -> list:
        """Read what the board sent; returns the new messages (stamped with sim time t)."""
        new = []
        while True:
            try:
                data = os.read(self.fd, 65536)
            except BlockingIOError:
                break
            except OSError:
                break
            if not data:
                break
            self.bytes_in += len(data)
            if self.raw:
                self.raw.write(data)
            for msg in self.rx.parse_buffer(data) or []:
                if msg.get_srcSystem() != 1 or msg.get_type() == "BAD_DATA":
                    continue
                new.append((t, msg))
                if self.tlog:
                    self.tlog.write(int((self.t0_wall + t) * 1e6).to_bytes(8, "big") + bytes(msg.get_msgbuf()))
        self.messages.extend(new)
        return new

    def close(self) -> None:
        os.close(self.fd)
        for f in (self.raw, self.tlog):
            if f:
                f.close()


class NoLink:
    """The Board's link when an outside program holds the pty (`quadgen pil --serve`): the driver
    neither reads nor writes the UART (a second reader would split the bytes; an open resets)."""

    def __init__(self):
        self.messages: list = []

    def poll(self, t: float) -> list:
        return []

    def close(self) -> None:
        pass


# ---------------------------------------------------------------- plant and sensors


from quadgen.codegen.model import body_rates  # noqa: E402  (what the simulated gyro measures)


def specific_force(phi: float, theta: float, g: float, bench: bool, thrust_over_m: float) -> tuple[float, float, float]:
    """What an accelerometer at the centre of mass measures, body frame, z up.

    On the bench (translation locked) or held still by the ground only gravity is seen:
    R^T (0, 0, g). In free flight without drag the accelerometer sees the thrust alone: (0, 0, U1/m)."""
    if bench:
        return (-math.sin(theta) * g, math.sin(phi) * math.cos(theta) * g, math.cos(phi) * math.cos(theta) * g)
    return (0.0, 0.0, thrust_over_m)


@dataclass
class PilRun:
    law: str
    numeric: str
    scenario: str
    flight: object                      # quadgen.codegen.sim.Flight
    telemetry: list                     # [(t, MAVLink message)]
    events: list                        # [(t, text)] what the driver did
    arm_time: float | None
    step_time: float | None
    step_axis: str | None
    amplitude: float
    harness_stats: dict = field(default_factory=dict)
    takeoff_time: float | None = None   # the motors unlimited (after the spool)
    ground_slope_deg: float = 0.0

    def messages(self, kind: str) -> list:
        return [(t, m) for t, m in self.telemetry if m.get_type() == kind]

    def named(self, name: str) -> list[tuple[float, float]]:
        return [(t, m.value) for t, m in self.telemetry
                if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == name]

    def step_response(self):
        """The bench step's metrics (quadgen.codegen.sim.stepresponse) of the true pitch or roll, from
        the step to the disarm command (after it the motors stop and the rig falls back)."""
        from quadgen.codegen.sim.stepresponse import step_metrics
        if self.step_time is None:
            raise PilError(f"scenario {self.scenario} has no setpoint step")
        col = 7 if self.step_axis == "theta" else 6
        return step_metrics(self.flight.t, self.flight.state[:, col], self.amplitude,
                            t_step=self.step_time, t_end=self.disarm_time)

    @property
    def disarm_time(self) -> float | None:
        """When the driver commanded the disarm (None if it never did)."""
        return next((t for t, e in self.events if e == "disarm command"), None)


# The driver's manners on a stock board (as the host tools', quadgen.host.runlog.HOST_QUIET_AFTER_S):
# silent until the board's first HEARTBEAT, and silent again once the board has said nothing for
# this long (a reset: its bootloader listens) until its next HEARTBEAT. Simulated time: five
# missed ATTITUDE frames of the board's 50 Hz stream.
BOARD_QUIET_AFTER_S = 0.1


class Board:
    """The simulated board flying the plant: harness + MAVLink link + plant, stepped 1 ms at a time.

    Tests use it directly (inject faults between steps); run_pil() uses it for scenarios. eeprom: a
    file holding the chip's EEPROM, loaded at start and saved at close, so a second Board on the
    same file boots the same board again (None: a new chip, all 0xFF, each time)."""

    def __init__(self, fw: BuiltFirmware, *, bench: bool = True, out: Path | None = None,
                 gyro_noise: float = 0.002, acc_noise: float = 0.03, gyro_bias=(0.01, -0.008, 0.005),
                 acc_bias=(0.05, -0.04, 0.08), seed: int = 1, heartbeat_period: float = 0.25,
                 tau_rotor: float = 0.0, eeprom: Path | None = None, ground_slope_deg: float = 0.0,
                 imu_mount: str = "none", chip: int = 0x68, esc=None, bootloader: Path | None | str = "stock",
                 auto_reset: bool = True, link: bool = True, uart_capture: Path | None = None):
        from quadgen.codegen.model import imu
        from quadgen.codegen import model
        from quadgen.codegen.sim import PlantStepper, plant_param_vector

        self.fw, self.law, self.bench = fw, fw.law, bench
        # the simulated chip as it sits on the frame: body-frame motion in the chip's axes
        self.imu_mount = imu_mount
        # the ESCs and motors (quadgen.codegen.model.esc.EscModel): by default linear from the lowest
        # pulse, the firmware's default map; give one of their own to see a map that does not match
        from quadgen.codegen.model.esc import EscModel
        self.esc = esc or EscModel(fw.law.config.firmware["esc_us"])
        self.props = True                      # False: the bring-up's props off (motors turn, no thrust)
        self.to_chip = imu.matrix(imu_mount).T
        self.quad = self.law.config.quad
        out = Path(out) if out else None
        if out:
            out.mkdir(parents=True, exist_ok=True)
        stem = f"{self.law.name}_{fw.elf.stem}"
        self.harness = Harness(fw.elf, seed=seed, uart_capture=uart_capture or (out / f"{stem}.uart.raw" if out else None),
                               log=out / f"{stem}.harness.log" if out else None, eeprom=eeprom,
                               bootloader=bootloader, auto_reset=auto_reset)
        self.link = (MavLink(self.harness.pty, tlog=out / f"{stem}.tlog" if out else None) if link
                     else NoLink())
        if chip != 0x68:                       # another of the MPU family, by its WHO_AM_I
            self.harness.set("chip", chip)
        for name, value in (("gyro_noise", gyro_noise), ("acc_noise", acc_noise)):
            self.harness.set(name, value)
        for axis, gb, ab in zip("xyz", gyro_bias, acc_bias):
            self.harness.set(f"gyro_bias_{axis}", gb)
            self.harness.set(f"acc_bias_{axis}", ab)
        self.stepper = PlantStepper(1e6 / STEP_US, plant_param_vector(self.quad, tau_rotor), bench=bench,
                                    frame=self.law.config.frame)
        self.xp = np.zeros(model.NX + 4)
        self.contact = GroundContact(self.quad, ground_slope_deg)
        self.xp[6:9] = self.contact.attitude(0.0)   # standing on the ground (the rig at rest)
        self.grounded = not bench
        self.t_takeoff: float | None = None         # the spool reached unlimited (boot_and_arm)
        self.t = 0.0
        self.w2 = np.zeros(4)
        self.pwm: Pwm | None = None
        self.heartbeat_period = heartbeat_period
        self.send_heartbeats = True
        self._next_hb = 0.0
        self._board_hb_seen = False       # BOARD_QUIET_AFTER_S
        self._heard_at = -math.inf
        self._setpoint_pending = False
        self.events: list[tuple[float, str]] = []
        self.alloc = np.array(model.allocation_matrix(self.quad, self.law.config.frame), dtype=float)  # eq. 12
        self.motor_pins = tuple(r.pin for r in model.FRAMES[self.law.config.frame].rotors)
        self.rows: list[np.ndarray] = []
        self.setpoint = (0.0, 0.0, 0.0, 0.0)   # phi_d, theta_d, psi_d, thrust (as last sent)
        self.on_step: Callable[["Board"], None] | None = None
        self.disturbance = np.zeros(6)         # external force (N) and torque (N m) on the plant
        self.command_disturbance = np.zeros(4)  # added to U1..U4 as the simulator adds it (w2 += A^-1 dU)
        self.reference_row: np.ndarray | None = None   # flight mode: the trajectory point now (12)

    # -- one plant step
    def step(self) -> Pwm:
        x = self.xp
        phi, theta = x[6], x[7]
        gyro = body_rates(phi, theta, x[9], x[10], x[11])
        U = self.alloc @ self.w2
        acc = specific_force(phi, theta, self.quad["g"], self.bench or self.grounded, U[0] / self.quad["m"])
        if self.send_heartbeats and self.t >= self._next_hb and self.board_listening():
            self.link.heartbeat()
            self._next_hb = self.t + self.heartbeat_period
        pwm = self.harness.step(STEP_US, self.to_chip @ np.asarray(acc), self.to_chip @ np.asarray(gyro))
        self.pwm = pwm
        heard = self.link.poll(self.t)
        if not heard and self.t - self._heard_at > BOARD_QUIET_AFTER_S:
            self._board_hb_seen = False
        if heard:
            self._heard_at = self.t
            self._board_hb_seen = self._board_hb_seen or any(m.get_type() == "HEARTBEAT" for _, m in heard)
            if self._setpoint_pending and self.board_listening():
                self.send_setpoint(*self.setpoint)
        omega_max = self.quad["omega_max"]
        w2 = np.array([self.esc.thrust(us) * omega_max ** 2 if us > 0 and self.props else 0.0
                       for us in self.motor_us()])
        if self.command_disturbance.any():
            w2 = np.clip(w2 + np.linalg.solve(self.alloc, self.command_disturbance), 0.0, omega_max ** 2)
        U = self.alloc @ w2
        ref = (0, 0, 0, self.setpoint[2]) if self.reference_row is None else self.reference_row[:4]
        self.rows.append(np.concatenate([[self.t], x[:12], ref, [self.setpoint[0], self.setpoint[1]], U,
                                         np.sqrt(w2)]))
        self.w2 = w2
        self.xp = self.stepper.advance(self.xp, w2, self.disturbance)
        if self.bench:
            self._hard_stops()
        else:
            was = self.grounded
            self.grounded = self.contact.apply(x, self.xp, self.alloc, self.disturbance, self.grounded)
            if was != self.grounded:
                self.events.append((self.t, "on the ground" if self.grounded else "lift-off"))
        self.t += STEP_US * 1e-6
        if self.on_step:
            self.on_step(self)
        return pwm

    def motor_us(self) -> tuple[float, ...]:
        """The pulse on each motor's pin, in motor order (the frame's table)."""
        return tuple(self.pwm.on_pin(pin) for pin in self.motor_pins)

    def _hard_stops(self) -> None:
        """The rig's stops are contact: at a stop the rig cannot rotate further (no tunnelling,
        the rate into the stop zeroed); a moment away from it moves it off again."""
        lim = math.radians(BENCH_TRAVEL_DEG)
        for i in (6, 7):
            if abs(self.xp[i]) > lim:
                self.xp[i] = math.copysign(lim, self.xp[i])
                self.xp[i + 3] = 0.0

    def run_for(self, seconds: float, until: Callable[["Board"], bool] | None = None) -> bool:
        """Step for `seconds` of sim time; stop early (True) when until(board) holds."""
        n = int(round(seconds * 1e6 / STEP_US))
        for _ in range(n):
            self.step()
            if until and until(self):
                return True
        return False

    # -- state seen through telemetry
    def last(self, kind: str):
        for t, m in reversed(self.link.messages):
            if m.get_type() == kind:
                return m
        return None

    def armed(self) -> bool:
        """The latest word of the board: HEARTBEAT's armed flag or an "armed"/"disarmed" text."""
        for _, m in reversed(self.link.messages):
            if m.get_type() == "HEARTBEAT":
                return bool(m.base_mode & 128)
            if m.get_type() == "STATUSTEXT" and m.text in ("armed", "disarmed"):
                return m.text == "armed"
        return False

    def faults(self) -> int:
        """The fault bitmask: NAMED_VALUE_INT "faults", sent after each HEARTBEAT."""
        return latest_faults(self.link.messages)

    def texts(self) -> list[tuple[float, str]]:
        return [(t, m.text) for t, m in self.link.messages if m.get_type() == "STATUSTEXT"]

    def board_listening(self) -> bool:
        """The board has sent a HEARTBEAT and has not been silent since (BOARD_QUIET_AFTER_S)."""
        return self._board_hb_seen

    def send_setpoint(self, phi: float, theta: float, psi: float, thrust: float) -> None:
        """Sent now if the board listens, else as soon as it does."""
        self.setpoint = (phi, theta, psi, thrust)
        self._setpoint_pending = not self.board_listening()
        if not self._setpoint_pending:
            self.link.attitude_target(phi, theta, psi, thrust)

    def hover_thrust(self) -> float:
        from quadgen.codegen.model.params import hover_thrust_ratio
        return hover_thrust_ratio(self.quad)

    def spool_state(self) -> int:
        """The firmware's spool state now (qg_spool.state, read from the chip's RAM)."""
        if not hasattr(self, "_spool_addr"):
            self._spool_addr = symbol_address(self.fw.elf, "qg_spool")
        return self.harness.peek(self._spool_addr, 1)[0]

    def wait_spooled(self, timeout: float) -> float:
        """Step until the motors are unlimited (the take-off); its time."""
        if not self.run_for(timeout, until=lambda b: b.spool_state() == SPOOL_UNLIMITED):
            raise PilError(f"the motors did not spool up within {timeout:g} s of the take-off thrust "
                           f"(spool state {SPOOL_STATES[min(self.spool_state(), len(SPOOL_STATES) - 1)]})")
        self.t_takeoff = self.t
        self.events.append((self.t, "motors unlimited"))
        return self.t

    def boot_and_arm(self, timeout: float = 4.0, take_off: bool = True) -> float:
        """Wait for the calibration, then arm (thrust 0, level); the arming's time. take_off: then
        raise the thrust to hover and wait for the spool (take_off()); else it stays at ground idle."""
        self.send_setpoint(0.0, 0.0, 0.0, 0.0)

        def refused(b) -> bool:
            return any(s == RATE_REFUSED_TEXT for _, s in b.texts())
        # the rate check's first window ends ~0.15 s after the first tick, its second 0.15 s
        # after the calibration; arming waits for both
        if not self.run_for(timeout, until=lambda b: refused(b) or any("calibrated" in s for _, s in b.texts())):
            raise PilError(f"firmware did not finish its gyro calibration in {timeout:g} s "
                           f"(texts: {[s for _, s in self.texts()]})")
        self.run_for(0.25, until=refused)
        deadline, extended = self.t + 2.0, False
        while self.t < deadline:
            if self.faults() & 128 or refused(self):
                raise PilError(f"firmware refused the loop rate {self.law.ctrl_rate:g} Hz (fault 128); "
                               "choose a lower --ctrl-rate")
            if not extended and any(s == RATE_BUSY_TEXT for _, s in self.texts()):
                # the check repeats its second window while the background is short of idle;
                # arming waits for the first window that passes, or the refusal
                deadline, extended = deadline + RATE_BUSY_S, True
            self.link.arm(True)
            self.events.append((self.t, "arm command"))
            if self.run_for(0.1, until=lambda b: refused(b) or any(s == "armed" for _, s in b.texts())) \
                    and not refused(self):
                break
        else:
            raise PilError(f"firmware did not arm (faults {self.faults()}, texts {[s for _, s in self.texts()]})")
        t_arm = self.t
        if take_off:
            self.take_off()
        return t_arm

    def take_off(self) -> float:
        """Thrust to hover and wait for the motors to be unlimited; its time."""
        return self.wait_spooled(self.ask_take_off())

    def ask_take_off(self) -> float:
        """Thrust to hover; the longest the spool may take from here (ground idle spins up, then the
        law's authority ramps in: one spool time each, plus the setpoint's latch and a margin)."""
        self.send_setpoint(0.0, 0.0, 0.0, self.hover_thrust())
        self.events.append((self.t, "thrust to hover"))
        return 2.0 * self.law.config.firmware["spool_time_s"] + 0.5

    def flight(self, scenario: str, t0: float = 0.0, t1: float = math.inf, settle_time: float = 0.0):
        """The rows as a Flight; sim time t0..t1, with t0 as time 0 (flight mode: from the arming)."""
        from quadgen.codegen.sim import Flight
        from quadgen.codegen.sim import PLANT_PARAM_NAMES
        rows = np.array(self.rows)
        rows = rows[(rows[:, 0] >= t0 - 1e-9) & (rows[:, 0] < t1 - 1e-9)]
        rows[:, 0] -= t0
        n = len(rows)
        ref = np.zeros((n, 12))
        ref[:, :4] = rows[:, 13:17]
        command = np.zeros((n, 10))
        command[:, :4] = rows[:, 19:23]
        command[:, 4:6] = rows[:, 17:19]
        command[:, 6:10] = rows[:, 23:27] ** 2
        params = {k: float(v) for k, v in zip(PLANT_PARAM_NAMES, self.stepper.params)}
        return Flight(law=self.law.name, scenario=scenario, t=rows[:, 0], state=rows[:, 1:13], reference=ref,
                      command=command, params=params, settle_time=settle_time, ctrl_rate=1e6 / STEP_US)

    def close(self) -> None:
        try:
            self.link.close()
        finally:
            self.harness.close()


FIX_PERIOD = 0.010      # s: LOCAL_POSITION_NED, as a 100 Hz motion-capture system sends it (40 B frames)
MOCAP_PERIOD = 0.040    # s: ATT_POS_MOCAP (the attitude for the estimator's correction) at 25 Hz (48 B)
TARGET_PERIOD = 0.100   # s: SET_POSITION_TARGET_LOCAL_NED at 10 Hz (65 B; the chip carries it forward to
                        # second order: a spiral point 0.1 s old is off by jerk dt^3 / 6 ~ 5 um)


class GroundContact:
    """The ground as contact: a plane through the start point rising `slope_deg` toward +x (nose
    up positive), on which the vehicle stands with its body z along the plane's normal (roll 0,
    pitch -slope in the model's frame, where positive pitch is nose down; yaw as it was).

    Standing, it cannot move or rotate: position held, velocity and Euler rates zero, attitude the
    ground's. It lifts off when the thrust plus any external force along the normal exceeds the
    weight's normal component m g cos(slope); the contact takes any moment meanwhile (its feet
    spread wide enough; tipping over a foot is not modelled) and friction holds it on the slope.
    In the air, a step that ends below the plane is a touchdown: the vehicle is put back on the
    plane (no tunnelling) and stands again, velocities and rates zeroed."""

    def __init__(self, quad: dict[str, float], slope_deg: float):
        if not (math.isfinite(slope_deg) and abs(slope_deg) <= GROUND_SLOPE_MAX_DEG):
            raise PilError(f"ground slope {slope_deg!r} deg is outside +-{GROUND_SLOPE_MAX_DEG:g} deg "
                           "(the tilt a vehicle on its feet stands on); give a smaller --ground-slope")
        self.slope = math.radians(slope_deg)
        self.normal = np.array([-math.sin(self.slope), 0.0, math.cos(self.slope)])
        self.weight_n = quad["m"] * quad["g"] * math.cos(self.slope)

    def attitude(self, psi: float) -> tuple[float, float, float]:
        return 0.0, -self.slope, psi

    def apply(self, before: np.ndarray, xp: np.ndarray, alloc: np.ndarray, disturbance: np.ndarray,
              grounded: bool) -> bool:
        """xp: the state after a free step from `before`; corrected in place. Returns grounded."""
        if grounded:
            thrust = float((alloc @ xp[12:16] ** 2)[0])       # the rotors' thrust, along the normal
            if thrust + float(disturbance[:3] @ self.normal) > self.weight_n:
                return False                                  # lift-off: this step flew
            xp[0:3] = before[0:3]
        else:
            height = float(xp[0:3] @ self.normal)
            if height >= 0.0:
                return False
            xp[0:3] -= height * self.normal                   # touchdown: back onto the plane
        xp[3:6] = 0.0
        xp[6:9] = self.attitude(float(before[8]))
        xp[9:12] = 0.0
        return True


class HostFeed:
    """Flight mode's host side: the plant's true position/velocity (a motion-capture fix) and the
    scenario's trajectory point, sent every FIX_PERIOD / TARGET_PERIOD; the scenario's clock starts
    at `start` (the arming) and the trajectory waits at its first point before. Also applies the
    scenario's command disturbances (on U1..U4, by scenario time) to the plant."""

    def __init__(self, board: Board, scenario):
        self.board, self.scenario = board, scenario
        self.start: float | None = None
        self.send_fix = self.send_target = self.send_mocap = True   # False: that stream stops (tests)
        self._next_fix = self._next_target = self._next_mocap = 0.0

    def scenario_time(self, t: float) -> float:
        return 0.0 if self.start is None else max(0.0, t - self.start)

    def __call__(self, board: Board) -> None:
        t = board.t
        ts = np.array([self.scenario_time(t)])
        ref = self.scenario.references(ts)[0]
        board.reference_row = ref
        board.command_disturbance = self.scenario.command_disturbance(ts)[0] if self.start is not None else np.zeros(4)
        t_ms = int(round(t * 1000))
        if not board.board_listening():         # the bootloader's window: the host is silent
            self._next_fix = self._next_mocap = self._next_target = t
            return
        if self.send_fix and t >= self._next_fix - 1e-9:
            board.link.local_position(t_ms, board.xp[0:3], board.xp[3:6])
            self._next_fix += FIX_PERIOD
        if self.send_mocap and t >= self._next_mocap - 1e-9:
            x = board.xp
            board.link.att_pos_mocap(int(round(t * 1e6)), x[6], x[7], x[8], x[0:3])
            self._next_mocap += MOCAP_PERIOD
        if self.send_target and t >= self._next_target - 1e-9:
            board.link.position_target(t_ms, ref)
            self._next_target += TARGET_PERIOD


class FlightBoard(Board):
    """A Board whose on_step is a HostFeed: the scenario's clock starts at the arming."""

    def take_off(self) -> float:
        """The trajectory starts at the take-off: the lift-off (the flight-mode law asks more than
        the weight before its authority is whole), or the motors unlimited if that comes first.
        From then on the vehicle flies from rest at the start point, as SIL's flight does from t = 0."""
        timeout = self.ask_take_off()
        t0 = self.t
        self.run_for(timeout, until=lambda b: not b.grounded or b.spool_state() == SPOOL_UNLIMITED)
        self.on_step.start = self.t
        self.events.append((self.t, "trajectory starts"))
        self.wait_spooled(max(0.0, timeout - (self.t - t0)) + 0.1)
        return self.on_step.start


def flight_board(fw: BuiltFirmware, out: Path | None = None, ground_slope_deg: float = 0.0,
                 imu_mount: str = "none", esc=None) -> Board:
    """A flight-mode firmware's board with its HostFeed on the seed scenario (its clock starts at
    the take-off, FlightBoard.take_off). It is a calibrated board: its accelerometer bias is the config's
    acc_offset, which the firmware subtracts (an uncalibrated 0.05 m/s^2 bias tilts the estimate
    0.3 deg: a steady 1.7 cm offset on the seed, measured)."""
    from quadgen.codegen.model import imu
    from quadgen.codegen.sim.scenarios import make_scenario
    # acc_offset is in the body's axes (the firmware subtracts it after turning the counts); the
    # chip's own bias is in the chip's
    bias = imu.matrix(imu_mount).T @ np.asarray(fw.law.config.estimator["acc_offset"])
    board = FlightBoard(fw, bench=False, out=out, acc_bias=tuple(bias), ground_slope_deg=ground_slope_deg,
                        imu_mount=imu_mount, esc=esc)
    board.on_step = HostFeed(board, make_scenario("seed"))
    return board


def run_pil(law_name: str, numeric: str = "float", scenario: str = "bench-pitch-step", duration: float | None = None,
            params: str | None = None, ctrl_rate: float | None = None, out: Path | None = None,
            amplitude_deg: float = 10.0, fw: BuiltFirmware | None = None, ground_slope_deg: float = 0.0,
            imu_mount: str = "none", esc=None) -> PilRun:
    """Fly one scenario with the real firmware in simavr; returns the run (nothing written).
    ground_slope_deg: the ground the vehicle stands on (nose up positive; on the bench, the pitch
    the rig rests at), see GroundContact; imu_mount: how the simulated chip sits (an [imu]
    rotation name); esc: the simulated ESCs and motors (quadgen.codegen.model.esc.EscModel)."""
    if scenario not in SCENARIOS:
        raise PilError(f"unknown PIL scenario {scenario!r}: choose one of {', '.join(SCENARIOS)}")
    spec = SCENARIOS[scenario]
    flight_mode = spec.mode == "flight"
    duration = spec.duration_s if duration is None else duration
    fw = fw or build_firmware(law_name, numeric, params, ctrl_rate, Path(out) / "firmware" if out else None,
                              mode=spec.mode)
    if fw.mode != spec.mode:
        raise PilError(f"scenario {scenario} needs a firmware built in {spec.mode} mode, "
                       f"this one is in {fw.mode} mode")
    # the bench keeps the default accelerometer bias (docs/pil.md)
    board = (flight_board(fw, out, ground_slope_deg, imu_mount, esc) if flight_mode else
             Board(fw, bench=spec.rig, out=out, ground_slope_deg=ground_slope_deg, imu_mount=imu_mount, esc=esc))
    try:
        t_arm = board.boot_and_arm()
        step_time = axis = None
        amp = math.radians(amplitude_deg)
        if flight_mode:
            board.events.append((board.t, "motors unlimited, seed spiral under way, host position at 100 Hz"))
            board.run_for(max(0.0, duration - (board.t - board.on_step.start)))   # from the trajectory's start
            t_end = board.t
        elif spec.step_axis:
            axis = spec.step_axis
            board.run_for(0.5)
            step_time = board.t
            if duration - step_time < MIN_STEP_S:
                raise PilError(f"a {duration:g} s run ends before the step can be measured: the board is armed and "
                               f"spooled up at {step_time:.1f} s; give --duration {step_time + MIN_STEP_S:.0f} or more")
            sp = (0.0, amp, 0.0) if axis == "theta" else (amp, 0.0, 0.0)
            board.events.append((board.t, f"{axis} step {amplitude_deg:g} deg"))
            remaining = max(0.0, duration - board.t)
            n = int(round(remaining * 10))
            for _ in range(n):                         # setpoint repeated at 10 Hz, like a GCS
                board.send_setpoint(*sp, board.hover_thrust())
                board.run_for(0.1)
        else:
            # take off by hand, as a pilot would with attitude hold only (no position sensor):
            # 0.5 s at 110 % of the hover thrust, 0.5 s at 90 %, then the hover thrust
            h = board.hover_thrust()
            for factor in (1.1, 0.9):
                board.send_setpoint(0.0, 0.0, 0.0, factor * h)
                board.events.append((board.t, f"thrust {factor:g} x hover"))
                board.run_for(0.5)
            remaining = max(0.0, duration - board.t)
            for _ in range(int(round(remaining * 10))):
                board.send_setpoint(0.0, 0.0, 0.0, h)
                board.run_for(0.1)
        board.events.append((board.t, "disarm command"))
        board.link.arm(False)
        board.run_for(0.05)
        stats = board.harness.stats()
        flight = (board.flight(scenario, t0=board.on_step.start, t1=t_end, settle_time=board.on_step.scenario.settle_time)
                  if flight_mode else board.flight(scenario))
        return PilRun(law=law_name, numeric=numeric, scenario=scenario, flight=flight,
                      telemetry=list(board.link.messages), events=board.events, arm_time=t_arm,
                      step_time=step_time, step_axis=axis, amplitude=amp, harness_stats=stats,
                      takeoff_time=board.t_takeoff, ground_slope_deg=ground_slope_deg)
    finally:
        board.close()


@dataclass
class Served:
    flight: object                 # the Flight of the whole run (sim time from power-on)
    stats: dict                    # the harness's counters at the end
    reason: str                    # "duration" or "Ctrl-C"


def serve(fw: BuiltFirmware, duration: float, uart_capture: Path, *, bench: bool = True, auto_reset: bool = True,
          on_ready: Callable[[str], None] | None = None, realtime: bool = True,
          log: Callable[[str], None] | None = None, **board_options) -> Served:
    """A board for outside programs: its UART on the pty (on_ready(pty) once it is there), the
    plant stepped 1 ms at a time (never ahead of the wall clock when realtime) until `duration`
    simulated seconds or Ctrl-C; the driver itself never touches the pty. log(text) gets a line
    at every reset of the chip and every start of the application (simulated times); board_options
    go to the Board (ground_slope_deg, imu_mount, ...)."""
    import time
    board = Board(fw, bench=bench, link=False, uart_capture=uart_capture, auto_reset=auto_reset, **board_options)
    seen = {"reset_us": "0.0", "app_entry_us": "0.0", "pty_opens": "0"}

    def report() -> None:
        st = board.harness.stats()
        if st["reset_us"] != seen["reset_us"]:
            cause = "an open of the pty (DTR)" if st["pty_opens"] != seen["pty_opens"] and auto_reset else "the watchdog"
            log(f"t={float(st['reset_us']) * 1e-6:.3f} s: reset ({cause}); the bootloader runs")
        if st["app_entry_us"] != seen["app_entry_us"]:
            t_app, t_reset = float(st["app_entry_us"]) * 1e-6, float(st["reset_us"]) * 1e-6
            log(f"t={t_app:.3f} s: application started, {t_app - t_reset:.3f} s after the reset")
        seen.update({k: st[k] for k in seen})
    import signal
    stop: list[int] = []        # Ctrl-C / SIGTERM end the run between steps, never inside a request

    def on_signal(signum, frame):
        stop.append(signum)
    try:
        before = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:          # not the main thread: Ctrl-C is the caller's
        before = {}
    try:
        if on_ready:
            on_ready(board.harness.pty)
        t0 = time.monotonic()
        while board.t < duration and not stop:
            board.run_for(0.01)
            if log:
                report()
            ahead = board.t - (time.monotonic() - t0)
            if realtime and ahead > 0.002:
                time.sleep(ahead)
        reason = "Ctrl-C" if stop else "duration"
        stats = board.harness.stats()
        return Served(board.flight("serve"), stats, reason)
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)
        board.close()


def bench_reference(law, t_end: float, step_time: float, axis: str, amplitude: float):
    """The same bench step flown by the law's CasADi attitude_step with perfect state at the law's
    rate against the same plant (what SIL flies, without the board): (t, phi, theta) arrays."""
    from quadgen.codegen import model
    from quadgen.codegen.sim import PlantStepper, plant_param_vector
    q = law.config.quad
    stepper = PlantStepper(law.ctrl_rate, plant_param_vector(q), bench=True, frame=law.config.frame)
    xp = np.zeros(model.NX + 4)
    mem = np.asarray(law.initial_memory(), dtype=float).ravel()
    u1 = q["m"] * q["g"]
    dt = 1.0 / law.ctrl_rate
    n = int(round(t_end / dt))
    t = np.arange(n) * dt
    out = np.zeros((n, 2))
    for k in range(n):
        out[k] = xp[6], xp[7]
        amp = amplitude if t[k] >= step_time else 0.0
        aref = [amp if axis == "phi" else 0.0, amp if axis == "theta" else 0.0, 0.0, u1]
        cmd, mem = law.attitude_step(xp[:model.NX], aref, mem)
        cmd = np.asarray(cmd).ravel()
        xp = stepper.advance(xp, cmd[6:10], np.zeros(6))
    return t, out[:, 0], out[:, 1]


PARTS = ("c_imu", "c_est", "c_law", "c_mix", "c_tlm", "c_loop")


@dataclass
class LoopBudget:
    rate_hz: float
    refused: bool                 # the firmware's start-up rate check said no (fault 128)
    overruns: float               # ticks missed while armed
    max_cycles: dict              # longest time per part over the run (firmware's own counters)
    mean_cycles: dict             # mean cycles per tick per part (harness profiler on qg_part)
    seconds: float

    @property
    def held(self) -> bool:
        return not self.refused and self.overruns == 0


def loop_budget(fw: BuiltFirmware, seconds: float = 10.0) -> LoopBudget:
    """Fly the bench (level hold; a flight-mode firmware: the seed spiral on host position) for
    `seconds` after arming; the loop's cycle budget per part."""
    from collections import Counter
    import tempfile
    from quadgen.codegen.model.esc import EscModel
    rate = float(fw.law.ctrl_rate)
    cfg = fw.law.config
    flight_mode = cfg.firmware["mode"] == "flight"
    # the chip mounted and the ESCs curved as the configuration says: the firmware's rotation
    # and thrust map are what the tick runs, and the rig flies on them
    mount = cfg.imu["rotation"]
    esc = EscModel(cfg.firmware["esc_us"], cfg.firmware["spin_min_us"], cfg.firmware["thrust_expo"])
    board = flight_board(fw, imu_mount=mount, esc=esc) if flight_mode else Board(fw, bench=True, imu_mount=mount, esc=esc)
    try:
        try:
            board.boot_and_arm()
        except PilError as exc:
            if "refused the loop rate" in str(exc):
                return LoopBudget(rate, True, float("nan"), {}, {}, 0.0)
            raise
        board.run_for(0.2)
        t0 = board.t
        ovr0 = [v for _, v in named_values(board, "ovr")]
        ovr0 = ovr0[-1] if ovr0 else 0.0
        addr = symbol_address(fw.elf, "qg_part")
        board.harness.request(f"prof on {addr}")
        n = int(round(seconds * 10))
        for _ in range(n):
            board.send_setpoint(0.0, 0.0, 0.0, board.hover_thrust())
            board.run_for(0.1)
        with tempfile.NamedTemporaryFile("r", suffix=".prof") as tmp:
            board.harness.request(f"prof dump {tmp.name}")
            hist = Counter()
            for line in open(tmp.name):
                if line.startswith("byte "):
                    _, k, v = line.split()
                    hist[int(k)] = int(v)
        board.harness.request("prof off")
        board.run_for(0.3)
        total = sum(hist.values()) or 1
        names = ("idle", "imu", "est", "law", "mix", "tlm", "rx")
        mean = {names[k]: hist[k] / total * F_CPU / rate for k in range(len(names))}
        maxc = {p: max([v for t, v in named_values(board, p) if t >= t0] or [float("nan")]) for p in PARTS}
        ovr = [v for _, v in named_values(board, "ovr")][-1] - ovr0
        return LoopBudget(rate, False, ovr, maxc, mean, seconds)
    finally:
        board.close()


def named_values(board: Board, name: str) -> list[tuple[float, float]]:
    return [(t, m.value) for t, m in board.link.messages if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == name]


def highest_rate_held(law_name: str, numeric: str = "float", rates=(1000, 800, 500, 400, 250, 200, 125, 100),
                      seconds: float = 10.0, params: str | None = None, out: Path | None = None,
                      mode: str | None = None):
    """The highest inner-loop rate (of `rates`) whose firmware is not refused and runs `seconds`
    armed with zero overruns; returns (rate or None, [LoopBudget per rate tried]). A refused rate
    costs ~0.4 s of simulation (the firmware's rate check ends 0.15 s after its first tick)."""
    tried = []
    for rate in sorted(rates, reverse=True):
        # the chip's budget at each rate, not the flight: no gate (the build's seed flight)
        fw = build_firmware(law_name, numeric, params, float(rate), Path(out) / f"{rate:g}" if out else None, mode,
                            gate=False)
        b = loop_budget(fw, seconds)
        tried.append(b)
        if b.held:
            return float(rate), tried
    return None, tried
