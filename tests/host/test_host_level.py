"""`quadgen level` against a pty peer that keeps the firmware's level contract (docs/telemetry.md:
MAV_CMD_PREFLIGHT_CALIBRATION param5 = 2 refused, TEMPORARILY_REJECTED, until the gyro is
calibrated and while armed; accepted, then the three NAMED_VALUE_FLOAT acc_off_x/y/z and
"level calibrated: acc_offset sent", then "level: acc_offset stored in EEPROM";
MAV_CMD_PREFLIGHT_STORAGE param1 = 2 erases, refused armed). The peer stands in for the board so
that the answers' timing can be chosen; test_pil_level.py runs `quadgen level` on the firmware."""
from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from host_peer import PtyPeer, pack, running
from quadgen.cli import main
from quadgen.host.bringup import RETRY_S

OFFSET = (0.05, -0.04, 0.08)
REJECTED, ACCEPTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED, mavlink.MAV_RESULT_ACCEPTED
STORE_S = 0.05                 # the EEPROM write after the result (about 40 ms on the chip)


def level_script(peer: PtyPeer, calibrating: int = 0, armed: bool = False, answer: bool = True,
                 measure_s: float = 0.3, duration: float = 20.0) -> None:
    """HEARTBEAT at 2 Hz; level and erase commands answered as the firmware does, the first
    `calibrating` level commands refused as during the gyro calibration. measure_s = 0:
    the answer, the values and their text in one write (one read on the host's side); the EEPROM's
    text STORE_S after them."""
    t0 = time.monotonic()
    next_hb, due, stored_at = 0.0, None, None
    peer.commands = []
    while not peer.stop.is_set() and time.monotonic() - t0 < duration:
        now = time.monotonic() - t0
        try:
            for m in peer.poll(0.01):
                if m.get_type() != "COMMAND_LONG" or not answer:
                    continue
                peer.commands.append((now, m.command))
                if m.command == mavlink.MAV_CMD_PREFLIGHT_CALIBRATION and m.param5 == 2:
                    asked = sum(c == m.command for _, c in peer.commands)
                    if armed or asked <= calibrating or due is not None:
                        peer.send(mavlink.MAVLink_command_ack_message(m.command, REJECTED))
                        continue
                    ack = pack(peer.mav, mavlink.MAVLink_command_ack_message(m.command, ACCEPTED))
                    if measure_s == 0:
                        peer.write(ack + result_frames(peer))
                        stored_at = now + STORE_S
                    else:
                        peer.write(ack)
                        due = now + measure_s
                elif m.command == mavlink.MAV_CMD_PREFLIGHT_STORAGE and m.param1 == 2:
                    ack = pack(peer.mav, mavlink.MAVLink_command_ack_message(m.command, REJECTED if armed else ACCEPTED))
                    erased = pack(peer.mav, mavlink.MAVLink_statustext_message(
                        6, b"level: EEPROM record erased, config acc_offset after reset", 0, 0))
                    peer.write(ack + (b"" if armed else erased))
            if due is not None and now >= due:
                peer.write(result_frames(peer))
                due, stored_at = None, now + STORE_S
            if stored_at is not None and now >= stored_at:
                peer.send(mavlink.MAVLink_statustext_message(6, b"level: acc_offset stored in EEPROM", 0, 0))
                stored_at = None
            if now >= next_hb:
                base = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
                peer.send(mavlink.MAVLink_heartbeat_message(2, 12, base | 1, 100, 4 if armed else 3, 3))
                next_hb += 0.5
        except (OSError, TimeoutError):
            return


def result_frames(peer: PtyPeer) -> bytes:
    values = [mavlink.MAVLink_named_value_float_message(0, name, v)
              for name, v in zip((b"acc_off_x", b"acc_off_y", b"acc_off_z"), OFFSET)]
    done = mavlink.MAVLink_statustext_message(6, b"level calibrated: acc_offset sent", 0, 0)
    return b"".join(pack(peer.mav, m) for m in (*values, done))


@pytest.fixture
def peer():
    with running(level_script) as start:
        yield start


def level(port, *args):
    return main(["level", "--port", port, "--no-reset", "--wait", "5", *args])


def offset_printed(text: str) -> tuple[float, ...]:
    line = next(ln for ln in text.splitlines() if ln.startswith("[estimator] acc_offset = ["))
    return tuple(float(v) for v in line.split("[")[2].split("]")[0].split(","))


@pytest.mark.parametrize("measure_s", [0.3, 0.0], ids=["values later", "values with the answer"])
def test_level_after_the_gyro_calibration_asks_again_then_reads_the_offset(peer, capsys, measure_s):
    p = peer(calibrating=3, measure_s=measure_s)
    assert level(p.port, "--timeout", "4") == 0
    out = capsys.readouterr().out
    assert offset_printed(out) == pytest.approx(OFFSET, abs=1e-4)
    assert "stored in the board's EEPROM" in out
    asked = [t for t, c in p.commands if c == mavlink.MAV_CMD_PREFLIGHT_CALIBRATION]
    assert len(asked) == 4                                   # asked again until the calibration ended
    gaps = [b - a for a, b in zip(asked, asked[1:])]
    assert min(gaps) >= RETRY_S - 0.02                       # asked again after RETRY_S, not flooded


def test_an_armed_board_refuses_at_once(peer, capsys):
    p = peer(armed=True)
    t0 = time.monotonic()
    assert level(p.port, "--timeout", "4") == 2
    assert time.monotonic() - t0 < 3.0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("the board refused the level calibration: it is armed; disarm, try again")


def test_a_board_that_keeps_refusing_is_named_after_the_timeout(peer, capsys):
    p = peer(calibrating=1000)
    t0 = time.monotonic()
    assert level(p.port, "--timeout", "1.5") == 2
    assert 1.5 <= time.monotonic() - t0 < 4.0
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "kept refusing the level calibration for 1.5 s" in err


def test_no_answer_is_named(peer, capsys):
    p = peer(answer=False)
    assert level(p.port, "--timeout", "1") == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "no level calibration result from the board in 1 s (got nothing): is this quadgen firmware?" in err


@pytest.mark.parametrize("armed", [False, True])
def test_erase(peer, capsys, armed):
    p = peer(armed=armed)
    rc = level(p.port, "--erase", "--timeout", "2")
    if armed:
        assert rc == 2
        assert "refused to erase its stored level calibration" in capsys.readouterr().err
    else:
        assert rc == 0 and "erased the stored level calibration" in capsys.readouterr().out
