"""The firmware's fault table: every fault injected into the real .elf in simavr while
it holds the bench armed, and what it did about it.

Per fault: how long until the firmware said so (its STATUSTEXT, the first thing it sends), how
long until all four ESC outputs were at 1000 us (read from the timer registers every 1 ms of
chip time), and whether the loop kept its rate (the 1 Hz HEARTBEAT kept coming every second,
and the overrun counter did not move). Transients it must ride through (a single NACK, a flood of
garbage on RX, a link too slow for the telemetry) pass when the board stays armed with no fault
flag. A fault with a clear action is lifted after CLEAR_S and watched WINDOW_S more (the slow link:
its heartbeats are judged once the frames queued at the slow rate are out, since frames are meant
to be dropped while it lasts).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

WATCHDOG_TEXT = "reset by watchdog"   # the firmware's boot text after a watchdog reset (qg_schedule.c)
DEADLINE_S = 0.020   # IMU faults and invalid law output: motors off within 20 ms
WINDOW_S = 2.5       # how long each fault is watched
CLEAR_S = 1.0        # when a fault with a clear action is lifted (then it is watched WINDOW_S more)
DRAIN_S = 0.6        # frames queued on the slow link still arrive up to ring / rate = 512 B / 960 B/s later
SLOW_LINK_BAUD = 9600  # the transmitter drains ~960 B/s against the ~6.5 kB/s the firmware sends


@dataclass
class FaultRow:
    fault: str
    expect_disarm: bool
    detected_ms: float | None   # first STATUSTEXT after the injection (None: not reported)
    safe_ms: float | None       # all outputs at 1000 us or without pulses (None: never)
    rate_held: bool
    armed_after: bool
    deadline_ms: float | None
    frames_dropped: int | None = None   # the firmware's TX drop counter moved by this much (SYS_STATUS)
    must_drop: bool = False             # the fault is only injected if frames were dropped
    watchdog_named: bool = False        # the board said "reset by watchdog" after the injection

    @property
    def survived(self) -> bool:
        if not self.rate_held or (self.must_drop and not self.frames_dropped):
            return False
        if not self.expect_disarm:
            return self.armed_after
        return self.safe_ms is not None and (self.deadline_ms is None or self.safe_ms <= self.deadline_ms)

    @property
    def verdict(self) -> str:
        return "ok" if self.survived else ("outputs not safe in time" if self.expect_disarm else "disarmed")


def outputs_off(board) -> bool:
    """All four ESC outputs at the disarmed pulse ([firmware] esc_us min, 1000 us by default)."""
    off = board.law.config.firmware["esc_us"][0]
    return board.pwm is not None and all(abs(us - off) < 0.01 for us in board.pwm.us)


def outputs_safe(board) -> bool:
    """No ESC spins: every output at the disarmed pulse or without pulses at all (after a reset
    the pins are inputs until the firmware's ESC set-up: through the bootloader that is ~0.8 s,
    and an ESC without a signal stops its motor)."""
    off = board.law.config.firmware["esc_us"][0]
    return board.pwm is not None and all(us == 0.0 or abs(us - off) < 0.01 for us in board.pwm.us)


def poison_law_memory(board) -> None:
    """Write NaN into the law's memory in SRAM (float back end): its next output is non-finite."""
    from quadgen.codegen.laws.cascade import NM
    from quadgen.pil.driver import symbol_address
    board.harness.poke(symbol_address(board.fw.elf, "qg_platform_memory"), struct.pack(f"<{NM}f", *[math.nan] * NM))


def _push_past_tilt(board) -> None:
    board.disturbance[4] = 2.0  # a hard push on the rig in pitch (N m)


def _stop_heartbeats(board) -> None:
    board.send_heartbeats = False


@dataclass(frozen=True)
class Fault:
    inject: Callable
    expect_disarm: bool
    deadline_ms: float | None = None   # from the injection to outputs safe (None: no deadline)
    clear: Callable | None = None      # lifts the fault after CLEAR_S (then it is watched WINDOW_S more)
    must_drop: bool = False            # injected only if the firmware's TX drop counter moved


FAULTS: dict[str, Fault] = {
    "IMU stops answering (NACK)": Fault(lambda b: b.harness.fault("nack", 1), True, DEADLINE_S * 1e3),
    "SDA held low": Fault(lambda b: b.harness.fault("sda", 1), True, DEADLINE_S * 1e3),
    "frozen IMU data": Fault(lambda b: b.harness.fault("freeze", 1), True, DEADLINE_S * 1e3),
    "WHO_AM_I mismatch": Fault(lambda b: b.harness.fault("whoami", 0x70), True, DEADLINE_S * 1e3),
    "law output non-finite": Fault(poison_law_memory, True, DEADLINE_S * 1e3),
    "tilt beyond the limit": Fault(_push_past_tilt, True),
    "host heartbeat lost": Fault(_stop_heartbeats, True),
    "watchdog reset mid-flight": Fault(lambda b: b.harness.fault("wdreset"), True),
    "single I2C NACK (glitch)": Fault(lambda b: b.harness.fault("glitch"), False),
    "garbage flood on RX": Fault(lambda b: b.harness.fault("rxflood", 20000), False),
    "telemetry buffer full": Fault(lambda b: b.harness.fault("uart_slow", SLOW_LINK_BAUD), False,
                                   clear=lambda b: b.harness.fault("uart_slow", 0), must_drop=True),
}


def _overruns(board) -> list[float]:
    from quadgen.pil.driver import named_values
    return [v for _, v in named_values(board, "ovr")]


def _drops(board) -> list[int]:
    """The firmware's count of TX frames dropped (ring full): SYS_STATUS.errors_count1."""
    return [m.errors_count1 for _, m in board.link.messages if m.get_type() == "SYS_STATUS"]


def measure(board, name: str) -> FaultRow:
    fault = FAULTS[name]
    n_msgs, n_texts = len(board.link.messages), len(board.texts())
    ovr_before, drops_before = _overruns(board), _drops(board)
    t0 = board.t
    fault.inject(board)
    safe_at, clear = None, fault.clear
    beats_from = t0 + CLEAR_S + DRAIN_S if clear else t0
    window = WINDOW_S + (CLEAR_S if clear else 0.0)
    while board.t - t0 < window:
        board.step()
        if clear and board.t - t0 >= CLEAR_S:
            clear(board)
            clear = None
        if safe_at is None and outputs_safe(board):
            safe_at = board.t
    texts = board.texts()[n_texts:]
    beats = [t for t, m in board.link.messages[n_msgs:] if m.get_type() == "HEARTBEAT" and t >= beats_from]
    gaps = np.diff(beats)
    resets = name.startswith("watchdog")  # a reset restarts the heartbeat clock once
    rate_held = len(beats) >= 2 and (resets or bool(np.all(np.abs(gaps - 1.0) < 0.05)))
    ovr_after = _overruns(board)
    if ovr_before and ovr_after and not resets:
        rate_held = rate_held and ovr_after[-1] == ovr_before[-1]
    drops_after = _drops(board)
    dropped = drops_after[-1] - drops_before[-1] if drops_before and drops_after else None
    return FaultRow(fault=name, expect_disarm=fault.expect_disarm,
                    detected_ms=(texts[0][0] - t0) * 1e3 if texts else None,
                    safe_ms=None if safe_at is None else (safe_at - t0) * 1e3,
                    rate_held=rate_held, armed_after=board.armed(), deadline_ms=fault.deadline_ms,
                    frames_dropped=dropped, must_drop=fault.must_drop,
                    watchdog_named=any(text == WATCHDOG_TEXT for _, text in texts))


def run_fault_table(work: Path, law: str = "smc", numeric: str = "float", rate_hz: float = 250.0,
                    faults=None) -> list[FaultRow]:
    """Build the firmware once, then a fresh armed board per fault."""
    from quadgen.pil.driver import Board, build_firmware

    fw = build_firmware(law, numeric, None, rate_hz, Path(work), gate=False)  # the firmware's reactions, not the law's flight
    rows = []
    for name in faults or FAULTS:
        board = Board(fw, bench=True)
        try:
            board.boot_and_arm()
            board.run_for(0.3)
            rows.append(measure(board, name))
        finally:
            board.close()
    return rows


def format_table(rows: list[FaultRow]) -> str:
    head = (f"{'fault':<30}{'reaction':<12}{'detected ms':>12}{'safe ms':>9}{'limit ms':>9}{'rate held':>10}"
            f"{'tx drops':>9}{'':>4}")
    lines = [head, "-" * len(head)]
    for r in rows:
        fmt = lambda v: "-" if v is None else f"{v:.0f}"  # noqa: E731
        lines.append(f"{r.fault:<30}{'disarm' if r.expect_disarm else 'ride out':<12}{fmt(r.detected_ms):>12}"
                     f"{fmt(r.safe_ms):>9}{fmt(r.deadline_ms):>9}{'yes' if r.rate_held else 'NO':>10}"
                     f"{fmt(r.frames_dropped):>9}{'ok' if r.survived else 'FAIL':>6}")
    return "\n".join(lines)
