"""The PIL board is a stock MEGA 2560: the real stk500v2 bootloader runs at every reset (BOOTRST),
starts the application when it times out, is held in programming mode by a host that talks
into its window, and every open of the pty resets the board (DTR) unless its auto-reset is
disabled. The bootloader's own comment puts its wait at "about 1 second"."""
from __future__ import annotations

import os

import pytest

from pil_support import build

pytestmark = pytest.mark.slow

BOOT_SECTION = 0x3E000      # the MEGA 2560's 8 KiB boot section (BOOTSZ = 00): where its bootloader lives
BOOT_MATCH_S = 0.2


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def _stats(board) -> dict[str, float]:
    st = board.harness.stats()
    return {k: float(int(v, 16) if k == "pc" else v) for k, v in st.items()}


def _app_entry(board) -> float:
    return float(board.harness.stats()["app_entry_us"])


def _open_pty(board) -> int:
    """Another program opens the board's port (and keeps it open, reading nothing)."""
    return os.open(board.harness.pty, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)


@pytest.fixture(scope="module")
def no_host_start(fw):
    """Seconds from power-on to the application's first instruction with nothing on the port."""
    from quadgen.pil.driver import Board
    board = Board(fw, link=False)
    try:
        assert board.run_for(2.0, until=lambda b: _app_entry(b) > 0)
        st = _stats(board)
        assert st["external_resets"] == 0 and st["uart_tx"] == 0     # the bootloader says nothing
        board.run_for(0.3)
        assert _stats(board)["uart_tx"] > 0                           # the firmware does
        return st["app_entry_us"] * 1e-6
    finally:
        board.close()


def test_the_bootloader_starts_the_application_after_about_a_second(no_host_start):
    assert 0.5 < no_host_start < 1.5


def test_opening_the_port_resets_the_board_through_its_bootloader(fw, no_host_start):
    from quadgen.pil.driver import Board
    board = Board(fw)                   # the driver's own open at power-on is the first reset
    fd = None
    try:
        assert board.run_for(3.0, until=lambda b: b.board_listening())
        board.run_for(0.3)
        before = _stats(board)
        assert before["external_resets"] == 1 and before["pc"] < BOOT_SECTION
        t_open = board.t
        fd = _open_pty(board)
        board.run_for(0.02)
        st = _stats(board)
        assert st["external_resets"] == 2 and st["pc"] >= BOOT_SECTION
        assert t_open <= st["reset_us"] * 1e-6 <= t_open + 0.02
        assert all(us == 0.0 for us in board.pwm.us)                 # ESC pins are inputs again
        rx_at_reset = st["uart_rx_chip"]
        assert board.run_for(2.0, until=lambda b: _app_entry(b) != st["app_entry_us"])
        st2 = _stats(board)
        # the driver said nothing into the boot window, and the application started as with no host
        assert st2["uart_rx_chip"] == rx_at_reset
        assert abs((st2["app_entry_us"] - st2["reset_us"]) * 1e-6 - no_host_start) <= BOOT_MATCH_S
        # the firmware talks again: the driver hears its HEARTBEAT and speaks once more
        assert board.run_for(3.0, until=lambda b: b.board_listening())
    finally:
        if fd is not None:
            os.close(fd)
        board.close()


def test_a_board_with_auto_reset_disabled_ignores_the_opens(fw):
    from quadgen.pil.driver import Board
    board = Board(fw, auto_reset=False)
    fd = None
    try:
        assert board.run_for(3.0, until=lambda b: b.board_listening())
        first_start = _stats(board)["app_entry_us"]
        fd = _open_pty(board)
        board.run_for(0.5)
        st = _stats(board)
        assert st["pty_opens"] == 2 and st["external_resets"] == 0
        assert st["app_entry_us"] == first_start and st["pc"] < BOOT_SECTION
        assert [s for _, s in board.texts()].count("quadgen smc boot") == 1
    finally:
        if fd is not None:
            os.close(fd)
        board.close()


def test_a_host_talking_into_the_boot_window_keeps_the_board_in_its_bootloader(fw, no_host_start):
    """What the host tools' silence avoids: a heartbeat every 0.25 s from the reset on holds the
    bootloader in programming mode; the firmware starts only seconds after the last byte."""
    from quadgen.pil.driver import Board
    board = Board(fw)
    try:
        assert board.run_for(3.0, until=lambda b: b.board_listening())
        board.harness.fault("extreset")                  # the button
        t_reset = board.t
        start = _stats(board)["app_entry_us"]
        board.send_heartbeats = False
        while board.t < t_reset + 2.0:                   # a host that does not wait for the board
            board.link.heartbeat()
            board.run_for(0.25)
        st = _stats(board)
        assert st["app_entry_us"] == start and st["pc"] >= BOOT_SECTION
        t_quiet = board.t
        assert board.run_for(8.0, until=lambda b: _app_entry(b) != start)
        waited = _stats(board)["app_entry_us"] * 1e-6 - t_quiet
        assert waited > no_host_start + BOOT_MATCH_S     # longer than the ordinary boot window
    finally:
        board.close()
