"""The MEGA 2560 firmware platform as built: size, generated (never committed) MAVLink headers,
the start-up loop-rate check, and the inbound MAVLink rules (foreign frames are ignored)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from pil_support import build, outputs_off, require_toolchain
from quadgen.pil.driver import symbols

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def test_firmware_fits_and_mavlink_is_generated_not_committed(fw):
    from quadgen.codegen.build.avr import FLASH_BYTES, RAM_LIMIT
    assert 0 < fw.flash < FLASH_BYTES // 4
    assert 0 < fw.ram < RAM_LIMIT
    assert (fw.sketch / "mavlink" / "common" / "mavlink.h").exists()
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    assert not [p for p in tracked if "mavlink_msg_" in p or p.endswith("mavlink_helpers.h")]
    # the platform does not use Wire or Serial (own TWI and UART drivers)
    names = " ".join(symbols(fw.elf, demangle=True))
    assert "TwoWire" not in names and "HardwareSerial" not in names


def test_platform_builds_without_mavlink_headers_but_cannot_arm(tmp_path):
    """A sketch copied without its generated mavlink/ folder: compiles (with a #warning), no
    telemetry, no arming. (`quadgen build` always writes the folder: tests/build/test_build_flies.py.)"""
    require_toolchain()
    from quadgen.codegen.build import avr as avrbuild
    from quadgen.codegen.emit.sketch import write_sketch
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import load_config
    law = build_law("smc", load_config(None), 250.0)
    folder = write_sketch(law, "float", tmp_path)
    assert (folder / "mavlink" / "common" / "mavlink.h").exists()
    shutil.rmtree(folder / "mavlink")
    fw = avrbuild.compile_sketch(folder, tmp_path / "build")
    names = symbols(fw.elf)
    assert not [n for n in names if "mavlink_msg" in n] and "qg_platform_loop" in names


@pytest.mark.parametrize("rate,within_s", [(1000.0, 0.05), (500.0, 0.25)])
def test_impossible_rate_is_refused_in_the_first_ticks(tmp_path_factory, rate, within_s):
    """The float law's tick is longer than a 1 kHz period: the first overrun refuses at once; at
    500 Hz it fits the period but not the budget: refused when the 150 ms window closes. Either
    way long before the 1 s gyro calibration ends (the check does not wait for it)."""
    from quadgen.pil.driver import RATE_REFUSED_TEXT, Board
    board = Board(build(tmp_path_factory, rate=rate), bench=True)
    try:
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        # 0.83 s of the stock bootloader first: the times below count from the firmware's boot
        assert board.run_for(2.0, until=lambda b: RATE_REFUSED_TEXT in [s for _, s in b.texts()])
        first = {text: t for t, text in reversed(board.texts())}
        t_boot = first["quadgen smc boot"]               # sent as the loop timer starts
        assert first[RATE_REFUSED_TEXT] - t_boot < within_s, first
        assert "gyro calibrated" not in first
        board.run_for(1.2)
        assert board.faults() & 128 and not board.armed() and outputs_off(board)
    finally:
        board.close()


def test_refuses_a_rate_its_loop_cannot_hold(tmp_path_factory):
    from quadgen.pil.driver import Board, PilError
    fast = build(tmp_path_factory, rate=500.0)
    board = Board(fast, bench=True)
    try:
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        assert board.run_for(3.0, until=lambda b: "FAULT loop rate refused" in [s for _, s in b.texts()])
        board.link.arm(True)
        board.run_for(1.2)
        assert not board.armed() and outputs_off(board)
        assert board.faults() & 128
        acks = [m for _, m in board.link.messages if m.get_type() == "COMMAND_ACK"]
        assert acks and acks[-1].command == 400 and acks[-1].result != 0
        with pytest.raises(PilError, match="refused the loop rate"):
            board.boot_and_arm(timeout=0.5)
    finally:
        board.close()


def test_foreign_and_malformed_frames_are_ignored(fw):
    from pymavlink.dialects.v20 import common as mavlink2
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True)
    try:
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        assert board.run_for(3.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))
        foreign = mavlink2.MAVLink(None, srcSystem=42, srcComponent=1)
        arm = mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0)
        import os
        os.write(board.link.fd, arm.pack(foreign))                           # another system
        board.link.send(mavlink2.MAVLink_command_long_message(2, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0))  # other target
        good = bytearray(arm.pack(board.link.mav))
        good[-1] ^= 0x55                                                     # bad CRC
        os.write(board.link.fd, bytes(good))
        board.link.send(mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 7.0, 0, 0, 0, 0, 0, 0))  # bad param
        board.run_for(0.5)
        assert not board.armed() and outputs_off(board)
        assert not any(s == "armed" for _, s in board.texts())
        board.link.arm(True)                                                 # the real thing
        board.run_for(0.2)
        assert any(s == "armed" for _, s in board.texts()) and not outputs_off(board)
        # a NaN attitude setpoint is refused (not a unit quaternion): the law keeps a finite output
        board.send_setpoint(0.0, 0.0, 0.0, board.hover_thrust())
        board.run_for(0.3)
        board.link.send(mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 7, [float("nan")] * 4, 0, 0, 0, 0.3))
        board.run_for(0.5)
        assert board.armed() and board.faults() == 0
    finally:
        board.close()


def test_highest_rate_held_and_loop_budget(tmp_path):
    """The bench's question: the highest inner rate held with zero overruns (short run here)."""
    require_toolchain()
    from quadgen.pil.driver import highest_rate_held
    rate, tried = highest_rate_held("smc", "float", rates=(500, 250), seconds=2.0, out=tmp_path)
    assert rate == 250.0
    assert tried[0].refused and not tried[1].refused and tried[1].overruns == 0
    b = tried[1]
    period = 16e6 / 250.0
    assert 0 < b.max_cycles["c_loop"] < 0.9 * period          # what the start-up check promised
    assert b.mean_cycles["law"] > 1000
    assert 200 < b.mean_cycles["imu"] < 2000        # takes the sample, does not wait on the bus (polled: ~5000)
    assert sum(b.mean_cycles.values()) == pytest.approx(period, rel=0.01)


def test_fixed_law_holds_1000_hz(tmp_path):
    """The fixed-point law with the interrupt-driven IMU, the preemptible background, the tick's
    plain Timer1 part timing and the one-reciprocal Euler-rate map: 1000 Hz (the polled loop held
    250, before the cheaper tick 800) passes the unchanged start-up check and runs with zero
    overruns armed."""
    require_toolchain()
    from quadgen.pil.driver import highest_rate_held
    rate, tried = highest_rate_held("smc", "fixed", rates=(1000, 800), seconds=2.0, out=tmp_path)
    assert rate == 1000.0, [(b.rate_hz, b.refused, b.overruns) for b in tried]
    held = tried[-1]
    assert held.overruns == 0
    period = 16e6 / rate
    assert held.max_cycles["c_loop"] < 0.9 * period
    assert held.max_cycles["c_imu"] < 2000        # the CPU no longer waits on the bus (polled: ~5200)


def test_fixed_esc_map_gives_the_hover_pulse(tmp_path_factory):
    """The integer ESC map (fixed-point w2 -> us, no float) against the linear map the platform
    declares: at level hover the four pulses average 1000 + 1000 U1 / (4 b omega_max^2) us
    (the torques cancel in the sum), U1 = m g."""
    import numpy as np
    from pil_support import armed_board
    board = armed_board(build(tmp_path_factory, numeric="fixed", rate=500.0))
    try:
        board.run_for(1.0)
        pulses = []
        board.on_step = lambda b: pulses.append(np.mean(b.pwm.us))
        board.run_for(0.5)
        hover_us = 1000.0 + 1000.0 * board.hover_thrust()
        assert np.mean(pulses) == pytest.approx(hover_us, abs=1.0), (np.mean(pulses), hover_us)
    finally:
        board.close()


REFERENCE_FRAMER = r"""
#include <stdio.h>
#define MAVLINK_NO_SIGNATURE_CHECK 1
#include "common/mavlink.h"
int main(void)   /* pymavlink's own C framer over stdin: frames accepted, frames bad */
{
    mavlink_message_t m;
    mavlink_status_t s;
    int c, ok = 0, bad = 0;
    memset(&s, 0, sizeof s);
    while ((c = getchar()) != EOF) {
        uint8_t r = mavlink_frame_char_buffer(&m, &s, (uint8_t)c, 0, 0);
        if (r == MAVLINK_FRAMING_OK) ok++;
        else if (r == MAVLINK_FRAMING_BAD_CRC) bad++;
    }
    printf("%d %d\n", ok, bad);
    return 0;
}
"""


def _rx_counters(board, elf: Path) -> tuple[int, int, int, int]:
    """(rx_overflow, rx_frames_ok, rx_frames_bad, rx_frames_foreign): the last four uint16 of qg_tlm."""
    from quadgen.pil.driver import symbol
    addr, size = symbol(elf, "qg_tlm")
    raw = board.harness.peek(addr + size - 8, 8)
    return tuple(int.from_bytes(raw[i:i + 2], "little") for i in range(0, 8, 2))


def test_inbound_framer_recovers_every_intact_frame_of_a_corrupted_stream(fw, tmp_path):
    """The firmware frames inbound MAVLink itself and resynchronises: over a corrupted stream (junk,
    truncated frames, flipped bits, lying lengths, v1 and v2, other systems, signed frames) it
    accepts every intact frame and nothing else, where pymavlink's C framer (the firmware's before,
    compiled here on the host for comparison) loses the frames that follow a corrupted one."""
    import os
    import random

    from pymavlink.dialects.v20 import common as mavlink2

    from quadgen.host.streamgen import build_stream, pack, random_message
    from quadgen.pil.driver import Board
    stream, intact, foreign = build_stream(seed=11, n=500, p_corrupt=0.35)
    signer = mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.sign_outgoing = True
    signed = [pack(signer, random_message(signer, random.Random(k))) for k in range(6)]
    stream = b"".join(signed[:3]) + stream + b"".join(signed[3:])
    src = tmp_path / "ref.c"
    src.write_text(REFERENCE_FRAMER)
    subprocess.run(["gcc", "-O1", "-w", f"-I{fw.sketch / 'mavlink'}", str(src), "-o", str(tmp_path / "ref")], check=True)
    ref_ok, _ = map(int, subprocess.run([str(tmp_path / "ref")], input=stream, capture_output=True,
                                        check=True).stdout.split())
    expected = len(intact) + foreign + len(signed)
    assert ref_ok < expected * 0.5               # the stream is hard: pymavlink keeps under half of them
    board = Board(fw, bench=True)
    try:
        # the firmware, not the stock bootloader (its first 0.83 s), is to read the stream
        assert board.run_for(1.5, until=lambda b: bool(b.texts()))
        board.run_for(0.5)
        board.send_heartbeats = False       # nothing else on the line: the stream arrives as written
        board.run_for(0.1)                  # (a heartbeat still on its way is parsed before the count)
        before = _rx_counters(board, fw.elf)
        sent, rx0 = 0, int(board.harness.stats()["uart_rx"])
        while sent < len(stream):              # the pty's buffer is finite: more is written before the line
            try:                               # goes quiet (a silence ends a frame in progress)
                sent += os.write(board.link.fd, stream[sent:sent + 512])
            except BlockingIOError:
                pass
            board.run_for(0.02)
        assert board.run_for(2.0, until=lambda b: int(b.harness.stats()["uart_rx"]) - rx0 >= len(stream))
        board.run_for(0.6)                     # the harness's own buffer (4 KB) into the chip, parsed
        after = _rx_counters(board, fw.elf)
    finally:
        board.close()
    overflow, ok, bad, foreign_seen = (a - b for a, b in zip(after, before))
    assert overflow == 0
    assert ok == expected                   # every intact frame
    # the board's own system id is another vehicle's (or an echo): refused as foreign; other
    # systems' frames are read (a ground station may have any id), the ones not for the board counted
    assert len(intact) <= foreign_seen <= expected
    assert bad >= 0.35 * 500 * 0.5          # and the corrupted ones were seen and refused
