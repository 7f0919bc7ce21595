"""ESC throttle-range calibration on the real firmware in simavr (MAV_CMD_PREFLIGHT_CALIBRATION,
param7 = 1): all four pins at esc_us max until the confirmation, then at esc_us min, the board
disarmed throughout; without a confirmation the board goes back to min on its own after its
wait, and a late confirmation does not start it again; refused armed; arming and motor tests
refused while it runs; `quadgen esc-calibrate` against the PIL board's pty."""
from __future__ import annotations

import pytest

from pil_support import build, cli_on_board, outputs_off, props_off_board

pytestmark = pytest.mark.slow
CMD = 241                      # MAV_CMD_PREFLIGHT_CALIBRATION
PINS = (5, 2, 3, 6)            # the four ESC outputs


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def acks(board, command=CMD):
    return [m.result for _, m in board.link.messages if m.get_type() == "COMMAND_ACK" and m.command == command]


def all_at(board, us):
    return all(board.pwm.on_pin(p) == pytest.approx(us, abs=0.01) for p in PINS)


def asked(board, msg, command=CMD):
    n = len(acks(board, command))
    board.link.send(msg)
    board.run_for(0.2)
    got = acks(board, command)[n:]
    assert len(got) == 1, got
    return got[0]


def test_max_until_confirmed_then_min_and_disarmed(fw):
    from quadgen.host.esccal import LOW_S, esc_calibration_command
    from quadgen.host.motortest import motor_test_command
    lo, hi = fw.law.config.firmware["esc_us"]
    board = props_off_board(fw)
    try:
        assert asked(board, esc_calibration_command()) == 0
        assert all_at(board, hi)
        assert asked(board, esc_calibration_command()) == 0       # sent again: unchanged
        board.run_for(2.0)
        assert all_at(board, hi) and not board.armed()
        assert asked(board, board.link.m.MAVLink_command_long_message(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0), 400) == 1
        assert not board.armed() and all_at(board, hi)            # arming refused while it runs
        assert asked(board, motor_test_command(1, 20.0, 1.0), 209) == 1
        assert asked(board, esc_calibration_command(confirm=True)) == 0
        assert all_at(board, lo)
        board.run_for(LOW_S + 0.2)
        assert outputs_off(board) and not board.armed()
        assert asked(board, esc_calibration_command(confirm=True)) == 2   # nothing to confirm
        board.run_for(0.3)
        assert outputs_off(board)
    finally:
        board.close()


@pytest.mark.long(1)      # the board's boot and its 15 s wait at the highest pulse
def test_no_confirmation_is_min_after_the_wait_and_a_late_one_is_refused(fw):
    from quadgen.host.esccal import WAIT_S, esc_calibration_command
    lo, hi = fw.law.config.firmware["esc_us"]
    board = props_off_board(fw)
    try:
        assert asked(board, esc_calibration_command()) == 0
        t0 = board.t - 0.2
        board.run_for(WAIT_S - 0.3 - (board.t - t0))
        assert all_at(board, hi)
        assert board.run_for(0.6, until=lambda b: all_at(b, lo))
        assert abs(board.t - t0 - WAIT_S) < 0.3
        assert asked(board, esc_calibration_command(confirm=True)) == 2
        board.run_for(0.5)
        assert outputs_off(board) and not board.armed()
    finally:
        board.close()


def test_quadgen_esc_calibrate_max_then_min_on_enter(fw):
    lo, hi = fw.law.config.firmware["esc_us"]
    board = props_off_board(fw)
    try:
        seen = []
        board.on_step = lambda b: seen.append(tuple(b.pwm.on_pin(p) for p in PINS))
        rc, out, err = cli_on_board(board, "esc-calibrate", "--props-off", "--wait", "30",
                                    type_at=(1.0, lambda b: all_at(b, hi)))
        assert rc == 0, err
        assert "press Enter" in out and "done" in out
        high = [i for i, s in enumerate(seen) if all(u == pytest.approx(hi, abs=0.01) for u in s)]
        assert len(high) >= 900                                   # held through the 1 s before Enter
        after = seen[high[-1] + 1:]
        assert after and all(u == pytest.approx(lo, abs=0.01) for s in after for u in s)
        assert not board.armed()
    finally:
        board.close()


def test_refused_armed_by_the_board_and_by_quadgen_esc_calibrate(fw):
    from quadgen.host.esccal import esc_calibration_command
    board = props_off_board(fw, auto_reset=False)        # the command's open does not reset it
    try:
        board.props = True
        board.boot_and_arm()
        board.run_for(0.3)
        before = board.motor_us()
        assert asked(board, esc_calibration_command()) == 1 and board.armed()
        assert all(abs(a - b) < 30 for a, b in zip(board.motor_us(), before))   # still flying the law
        n = len(acks(board))
        rc, out, err = cli_on_board(board, "esc-calibrate", "--props-off")
        assert rc == 2 and "the board is armed" in err and len(err.strip().splitlines()) == 1
        assert len(acks(board)) == n and board.armed()
    finally:
        board.close()
