"""The bring-up motor test on the real firmware in simavr: MAV_CMD_DO_MOTOR_TEST drives exactly
the asked motor's pin (the frame's table) for the asked time, every other pin at the lowest pulse;
refused armed and out of bounds; `quadgen motor-test` against the PIL board's pty."""
from __future__ import annotations

import pytest

from pil_support import build, cli_on_board, outputs_off, props_off_board
from quadgen.codegen.model import FRAMES

pytestmark = pytest.mark.slow
CMD = 209                      # MAV_CMD_DO_MOTOR_TEST


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def acks(board):
    return [m.result for _, m in board.link.messages if m.get_type() == "COMMAND_ACK" and m.command == CMD]


def test_each_motor_moves_its_own_pin_only_and_stops_on_time(fw):
    from quadgen.host.motortest import motor_test_command
    board = props_off_board(fw)
    try:
        for rotor in FRAMES[fw.law.config.frame].rotors:
            n = len(acks(board))
            board.link.send(motor_test_command(rotor.number, 12.0, 0.5))
            board.run_for(0.2)
            assert acks(board)[n:] == [0], rotor
            for pin in (5, 2, 3, 6):                   # 1000 + 12 % of the 1000 us range on that pin alone
                assert board.pwm.on_pin(pin) == pytest.approx(1120.0 if pin == rotor.pin else 1000.0, abs=0.6)
            assert board.run_for(0.45, until=outputs_off)   # ends after its 0.5 s
    finally:
        board.close()


def test_refused_armed_and_out_of_bounds(fw):
    from quadgen.host.motortest import motor_test_command
    from pymavlink.dialects.v20 import common as mavlink
    board = props_off_board(fw)
    try:
        for bad in (motor_test_command(5, 10.0, 1.0), motor_test_command(1, 31.0, 1.0), motor_test_command(1, 10.0, 6.0),
                    mavlink.MAVLink_command_long_message(1, 1, CMD, 0, 1.0, 1.0, 1500.0, 1.0, 1, 0, 0)):  # PWM type
            board.link.send(bad)
            board.run_for(0.2)
            assert acks(board)[-1] == 2 and outputs_off(board)
        board.props = True
        board.boot_and_arm()
        board.run_for(0.3)
        before = board.motor_us()
        board.link.send(motor_test_command(2, 20.0, 1.0))
        board.run_for(0.2)
        assert acks(board)[-1] == 1 and board.armed()
        assert all(abs(a - b) < 30 for a, b in zip(board.motor_us(), before))   # still flying the law
    finally:
        board.close()


def cli(board, *args):
    """`quadgen motor-test ARGS` on the PIL board; the pulses of the four pins at each step."""
    seen = []
    board.on_step = lambda b: seen.append({pin: b.pwm.on_pin(pin) for pin in (5, 2, 3, 6)})
    return (*cli_on_board(board, "motor-test", "--wait", "30", *args), seen)


def test_quadgen_motor_test_spins_motor_3_on_its_pin(fw):
    board = props_off_board(fw)
    try:
        rc, out, err, seen = cli(board, "--motor", "3", "--throttle", "15", "--seconds", "1", "--props-off")
        assert rc == 0, err
        moved = [s for s in seen if s[3] > 1001.0]
        assert moved and all(s[3] == pytest.approx(1150.0, abs=0.6) for s in moved)
        # the others at the lowest pulse, or without pulses while the command's open of the port
        # resets the board (its bootloader drives no PWM)
        assert all(s[p] == pytest.approx(1000.0, abs=0.01) or s[p] == 0.0 for s in seen for p in (5, 2, 6))
        assert any(s[p] == pytest.approx(1000.0, abs=0.01) for s in moved for p in (5, 2, 6))
        assert len(moved) <= 1000                     # at most its 1 s of 1 ms steps
    finally:
        board.close()


def test_quadgen_motor_test_refuses_an_armed_board_and_sends_nothing(fw):
    # auto-reset disabled (the 10 uF capacitor): on a stock board the command's own open would
    # reset the armed board, which comes back disarmed
    board = props_off_board(fw, auto_reset=False)
    try:
        board.props = True
        board.boot_and_arm()
        rc, out, err, seen = cli(board, "--motor", "1", "--throttle", "10", "--props-off")
        assert rc == 2 and "the board is armed" in err and len(err.strip().splitlines()) == 1
        assert acks(board) == [] and board.armed()
    finally:
        board.close()
