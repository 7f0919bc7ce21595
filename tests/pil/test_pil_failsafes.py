"""Every failsafe of the firmware, injected in simavr while armed on the bench: the outputs go
to 1000 us within 20 ms (measured on the ESC pins' timer registers every 1 ms of chip time),
the fault bit shows in NAMED_VALUE_INT "faults" (after each HEARTBEAT) and a STATUSTEXT names it; the loop keeps running
(heartbeats continue). Transients the firmware must ride through are checked too."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pil_support import armed_board, build, outputs_off
from quadgen.pil.faults import outputs_safe
from quadgen.pil.faults import poison_law_memory

pytestmark = pytest.mark.slow

DEADLINE_S = 0.020
# the watchdog and all-faults tests: a unit of work of their own on the test workers (each unit
# builds the module's firmware once, from the build caches)
RESETS = "pil-failsafes-resets"


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def _time_to_off(board, window=0.3, until=outputs_off):
    t0 = board.t
    assert board.run_for(window, until=until), f"outputs still {board.pwm.us} after {window} s"
    return board.t - t0


def _after(board, seconds=1.2):
    """Let a heartbeat or two come out; returns the heartbeats seen."""
    n0 = len(board.link.messages)
    board.run_for(seconds)
    return [m for _, m in board.link.messages[n0:] if m.get_type() == "HEARTBEAT"]


FAULTS = {
    # name: (inject, fault bit, text)
    "imu_nack": (lambda b, fw: b.harness.fault("nack", 1), 2, "FAULT imu nack"),
    "sda_held_low": (lambda b, fw: b.harness.fault("sda", 1), 1, "FAULT imu timeout/bus stuck"),
    "frozen_data": (lambda b, fw: b.harness.fault("freeze", 1), 8, "FAULT imu frozen data"),
    "whoami_mismatch": (lambda b, fw: b.harness.fault("whoami", 0x70), 4, "FAULT imu WHO_AM_I mismatch"),
    "law_output_nan": (lambda b, fw: poison_law_memory(b), 32, "FAULT law output invalid"),
}


def _fault_disarms_within_20ms(fw, name, label):
    inject, bit, text = FAULTS[name]
    board = armed_board(fw)
    try:
        inject(board, fw)
        dt = _time_to_off(board)
        assert dt <= DEADLINE_S, f"{name}: outputs off after {dt * 1000:.1f} ms"
        hbs = _after(board)
        assert hbs, "the loop stopped sending heartbeats"
        assert board.faults() & bit and not hbs[-1].base_mode & 128
        assert text in [s for _, s in board.texts()]
        assert outputs_off(board)                       # and they stay off
    finally:
        board.close()


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_fault_disarms_within_20ms(fw, name):
    _fault_disarms_within_20ms(fw, name, "")


@pytest.fixture(scope="module")
def fw_fast(tmp_path_factory):
    """The fixed-point law at 800 Hz: the interrupt-driven IMU read at a rate the old polled
    loop could not hold."""
    return build(tmp_path_factory, numeric="fixed", rate=800.0)


@pytest.mark.xdist_group("pil-failsafes-800hz")       # its own firmware: another worker may take it
@pytest.mark.parametrize("name", ["imu_nack", "sda_held_low", "frozen_data", "whoami_mismatch"])
def test_imu_fault_disarms_within_20ms_at_800hz(fw_fast, name):
    _fault_disarms_within_20ms(fw_fast, name, " at 800 Hz")


def test_single_nack_glitch_is_ridden_through(fw):
    board = armed_board(fw)
    try:
        board.harness.fault("glitch")
        hbs = _after(board)
        assert board.armed() and not outputs_off(board)
        assert hbs and board.faults() == 0
        assert int(board.harness.stats()["mpu_nacks"]) == 1
    finally:
        board.close()


def test_tilt_limit_disarms(fw):
    board = armed_board(fw)
    try:
        board.disturbance[4] = 2.0                      # a hard push on the rig in pitch (N m)
        limit = math.radians(fw.law.config.firmware["tilt_limit_deg"])   # 40 deg, above the 35 deg command clamp
        assert board.run_for(1.0, until=lambda b: abs(b.xp[7]) > limit)
        dt = _time_to_off(board)
        # the estimate lags the truth by the gyro's DLPF and one loop tick
        assert dt <= DEADLINE_S, f"off {dt * 1000:.1f} ms after the true pitch crossed the limit"
        board.disturbance[4] = 0.0
        hbs = _after(board)
        assert board.faults() & 16
        assert "FAULT tilt limit" in [s for _, s in board.texts()]
    finally:
        board.close()


def test_host_heartbeat_loss_disarms(fw):
    board = armed_board(fw)
    try:
        board.send_heartbeats = False
        last_hb = board._next_hb - board.heartbeat_period
        _time_to_off(board, window=2.5)
        since_last = board.t - last_hb
        assert 1.5 <= since_last <= 1.5 + board.heartbeat_period + DEADLINE_S
        hbs = _after(board)
        assert board.faults() & 64
    finally:
        board.close()


def test_garbage_flood_on_rx_is_ignored(fw):
    board = armed_board(fw)
    try:
        sys0 = board.last("SYS_STATUS")
        ovr0 = board.link.messages and [v for t, v in
                                        [(t, m.value) for t, m in board.link.messages
                                         if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "ovr"]][-1]
        rx0 = int(board.harness.stats()["uart_rx_chip"])
        board.harness.fault("rxflood", 20000)           # 1.9 s of random bytes, the wire full at 115200 baud
        board.run_for(2.0)
        assert int(board.harness.stats()["uart_rx_chip"]) - rx0 >= 20000   # all of it reached the chip
        assert board.armed() and not outputs_off(board)
        hbs = _after(board)
        assert hbs and board.faults() == 0
        ovr = [m.value for _, m in board.link.messages if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "ovr"]
        assert ovr[-1] == ovr0                          # the parser stayed inside its budget
        assert board.last("SYS_STATUS").errors_comm >= sys0.errors_comm
        # still commandable after the flood
        board.link.arm(False)
        assert _time_to_off(board) < 0.1
    finally:
        board.close()


@pytest.mark.xdist_group(RESETS)
def test_watchdog_reset_comes_back_disarmed(fw):
    board = armed_board(fw)
    n_texts = len(board.texts())
    try:
        t0 = board.t
        board.harness.fault("wdreset")
        # through the stock bootloader: no pulses at all while it runs (pins are inputs), then the
        # firmware's ESC set-up at 1000 us, and it names the watchdog (its .noinit marker)
        assert board.run_for(1.5, until=lambda b: not outputs_safe(b) or "reset by watchdog" in
                             [s for _, s in b.texts()[n_texts:]])
        assert outputs_safe(board) and board.t - t0 > 0.8, board.pwm.us    # the bootloader's wait
        assert float(board.harness.stats()["app_entry_us"]) * 1e-6 > t0 + 0.8
        assert board.run_for(3.0, until=lambda b: [s for _, s in b.texts()].count("gyro calibrated") == 2)
        hbs = _after(board)
        assert board.faults() == 256 and not hbs[-1].base_mode & 128
        assert outputs_off(board)
        # it can be armed again on command
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        board.run_for(0.05)
        board.link.arm(True)
        board.run_for(0.2)
        assert board.armed()
    finally:
        board.close()


@pytest.mark.xdist_group(RESETS)
def test_loop_never_hangs_under_every_fault_at_once(fw):
    """All bus faults and a flood together: the chip keeps its tick (heartbeats at 1 Hz)."""
    board = armed_board(fw)
    try:
        board.harness.fault("sda", 1)
        board.harness.fault("rxflood", 5000)
        board.run_for(0.5)
        board.harness.fault("sda", 0)
        board.harness.fault("nack", 1)
        board.run_for(0.5)
        board.harness.fault("nack", 0)
        board.harness.fault("freeze", 1)
        hbs = _after(board, 3.0)
        assert len(hbs) >= 2
        gaps = np.diff([t for t, m in board.link.messages if m.get_type() == "HEARTBEAT"][-len(hbs):])
        assert np.all(np.abs(gaps - 1.0) < 0.05), gaps
        assert outputs_off(board) and board.faults() & 8
    finally:
        board.close()


@pytest.mark.xdist_group(RESETS)
def test_lost_loop_tick_is_caught_by_the_real_watchdog(fw):
    """The loop timer's interrupt is switched off in SRAM (TIMSK1 = 0, as a corrupted register
    would): no more ticks, no more wdt_reset(); simavr's own watchdog (60 ms) resets the chip,
    which comes back disarmed and says so."""
    board = armed_board(fw)
    try:
        TIMSK1 = 0x6F
        assert board.harness.peek(TIMSK1, 1) == b"\x06"     # OCIE1A: the loop tick, OCIE1B: the IMU burst
        board.harness.poke(TIMSK1, b"\x00")
        dt = _time_to_off(board, until=outputs_safe)    # the reset: pins without pulses
        assert 0.055 <= dt <= 0.075, f"off {dt * 1000:.0f} ms after the tick stopped"
        assert board.run_for(3.0, until=lambda b: [s for _, s in b.texts()].count("gyro calibrated") == 2)
        assert "reset by watchdog" in [s for _, s in board.texts()]
        hbs = _after(board)
        assert board.faults() == 256 and not hbs[-1].base_mode & 128
        assert board.harness.peek(TIMSK1, 1) == b"\x06"     # the reset re-initialised the timer
    finally:
        board.close()
