"""The start-up rate check under a busy link, in simavr: the wire full of bytes at 115200 baud
(what simavr's UART delivers: one byte per 93 us of chip time) takes the background's idle
share at 1 kHz below the check's 10 %. A burst at boot delays the check (its second window is
repeated) and the board arms once the wire is quiet; a load that lasts refuses the rate."""
from __future__ import annotations

import pytest

from pil_support import build, outputs_off
from quadgen.pil.driver import IDLE_RETRIES, RATE_BUSY_TEXT, RATE_CHECK_S, RATE_REFUSED_TEXT, Board, PilError

pytestmark = pytest.mark.slow

RATE_HZ = 1000.0                 # the highest bench rate the fixed laws hold: the thinnest idle margin
WIRE_BYTES_PER_S = 1e6 / 93      # simavr 1.6: 93 us a byte at UBRR 16, U2X (it counts a parity bit)


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory, law="smc", numeric="fixed", rate=RATE_HZ)


def _flooded_from_boot(fw, n_bytes):
    board = Board(fw, bench=True)
    assert board.run_for(1.0, until=lambda b: any("boot" in s for _, s in b.texts()))
    board.harness.fault("rxflood", n_bytes)
    return board, board.t + n_bytes / WIRE_BYTES_PER_S


def _when(board, text):
    return next(t for t, s in board.texts() if s == text)


def test_a_burst_on_the_link_at_boot_delays_the_check_and_the_board_arms_after_it(fw):
    board, flood_end = _flooded_from_boot(fw, 25000)             # 2.3 s of bytes
    try:
        t_arm = board.boot_and_arm()
        calibrated = _when(board, "gyro calibrated")
        # the second window, right after the calibration, fell short of idle under the flood ...
        assert calibrated < _when(board, RATE_BUSY_TEXT) < calibrated + 2 * RATE_CHECK_S
        # ... and was repeated until the wire was quiet; the board armed after it, never refused
        assert flood_end < t_arm < flood_end + 1.0
        assert RATE_REFUSED_TEXT not in [s for _, s in board.texts()] and not board.faults() & 128
        st = board.harness.stats()
        assert int(st["uart_rx_chip"]) >= 25000                     # the whole flood reached the chip
        board.run_for(0.3)
        assert board.armed() and not outputs_off(board)
    finally:
        board.close()


def test_a_link_load_that_lasts_refuses_the_rate_after_the_repeats(fw):
    board, flood_end = _flooded_from_boot(fw, 100000)            # 9 s of bytes
    try:
        with pytest.raises(PilError, match=r"refused the loop rate 1000 Hz \(fault 128\)"):
            board.boot_and_arm()
        busy, refused = _when(board, RATE_BUSY_TEXT), _when(board, RATE_REFUSED_TEXT)
        # refused after the repeated windows (IDLE_RETRIES more of them), while the flood still ran
        assert IDLE_RETRIES * RATE_CHECK_S <= refused - busy < (IDLE_RETRIES + 2) * RATE_CHECK_S
        assert refused < flood_end
        board.run_for(1.1)                                           # the next HEARTBEAT (1 Hz)
        assert board.faults() & 128 and outputs_off(board)
    finally:
        board.close()


@pytest.mark.parametrize("name, value", [("QG_RATE_CHECK_MS", 150.0), ("QG_IDLE_RETRIES", 20.0),
                                         ("QG_TWI_HZ", 400000.0), ("QG_CALIB_MAX_GYRO_SPREAD", 0.05)])
def test_the_host_reads_the_firmware_defaults_it_waits_on(name, value):
    from quadgen.codegen.build.platform import platform_default
    assert platform_default(name) == value


def test_a_define_that_is_not_a_number_is_a_clear_error():
    from quadgen.errors import ToolchainError
    from quadgen.codegen.build.platform import platform_default
    with pytest.raises(ToolchainError, match=r"^QG_LAW_NAME is not defined with a number in qg_platform_config.h"):
        platform_default("QG_LAW_NAME")
