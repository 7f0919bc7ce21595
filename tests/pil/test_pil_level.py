"""The level calibration on the chip (MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2): disarmed and
still on the level rig, the firmware measures its accelerometer's offset, applies it at once and
sends it; the bench pitch step then settles on its setpoint instead of 0.37 deg off (the tilt
that the simulated board's default bias of (0.05, -0.04, 0.08) m/s^2 fakes).

It also stores the offset in the chip's EEPROM (qg_store.c), one byte per background pass while
the loop flies on; every later boot applies a valid record over the config's acc_offset (which
is zero here), and MAV_CMD_PREFLIGHT_STORAGE (param1 = 2) erases it. The harness keeps the
simulated board's EEPROM in a file across runs (--eeprom), as a real board keeps it across a
power cycle, and holds EEPE for the chip's 3.4 ms a byte."""
from __future__ import annotations

import numpy as np
import pytest

from expected import crc8
from pil_support import build, require_toolchain

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    require_toolchain()
    return build(tmp_path_factory, law="smc", numeric="fixed")


def _board(fw, eeprom=None, **kw):
    from quadgen.pil.driver import Board
    return Board(fw, bench=True, eeprom=eeprom, **kw)


def _wait_calibrated(board):
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    assert board.run_for(4.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))


def test_level_calibration_measures_the_simulated_bias_and_removes_the_pitch_offset(fw):
    from quadgen.codegen.sim.stepresponse import step_metrics
    from quadgen.pil.driver import named_values
    board = _board(fw)
    try:
        _wait_calibrated(board)
        board.link.level_calibration()
        assert board.run_for(2.0, until=lambda b: any(s.startswith("level calibrated") for _, s in b.texts()))
        board.run_for(0.1)
        acks = [m for _, m in board.link.messages if m.get_type() == "COMMAND_ACK" and m.command == 241]
        assert [a.result for a in acks] == [0]
        measured = [named_values(board, f"acc_off_{a}")[-1][1] for a in "xyz"]
        # the bias the harness adds, within the average of ~250 noisy samples (sigma 0.002) and one count (0.0024)
        assert measured == pytest.approx([0.05, -0.04, 0.08], abs=0.008)
        board.run_for(1.0)                 # the estimator levels on the corrected accelerometer
        board.link.arm(True)
        assert board.run_for(0.5, until=lambda b: any(s == "armed" for _, s in b.texts()))
        board.send_setpoint(0.0, 0.0, 0.0, board.hover_thrust())
        board.run_for(0.5)
        t0, amp = board.t, np.radians(10.0)
        for _ in range(30):
            board.send_setpoint(0.0, amp, 0.0, board.hover_thrust())
            board.run_for(0.1)
        f = board.flight("bench-pitch-step")
        settled = np.degrees(np.mean(f.state[(f.t > t0 + 2.0), 7]))
        assert settled == pytest.approx(10.0, abs=0.1)       # 10.37 deg without the calibration
        assert step_metrics(f.t, f.state[:, 7], amp, t_step=t0).rise_time < 0.5
    finally:
        board.close()


def test_level_calibration_is_refused_while_armed_and_fails_when_moving(fw):
    from quadgen.pil.driver import named_values
    board = _board(fw)
    try:
        board.boot_and_arm()
        board.run_for(0.2)
        board.link.level_calibration()
        board.run_for(0.2)
        acks = [m for _, m in board.link.messages if m.get_type() == "COMMAND_ACK" and m.command == 241]
        assert [a.result for a in acks] == [1]                   # TEMPORARILY_REJECTED: armed
        board.link.arm(False)
        assert board.run_for(0.5, until=lambda b: any(s == "disarmed" for _, s in b.texts()))
        board.disturbance[4] = 0.3                               # a push on the rig while measuring
        board.link.level_calibration()
        assert board.run_for(2.0, until=lambda b: any(s.startswith("level calibration:") for _, s in b.texts()))
        assert not named_values(board, "acc_off_x")              # nothing sent, nothing applied
    finally:
        board.close()


def _cli_board(fw, eeprom=None):
    """A board whose pty `quadgen level` reads (the driver only writes to it), past its gyro
    calibration (~1.2 s) and start-up rate check."""
    board = _board(fw, eeprom)
    board.link.poll = lambda t: []
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    board.run_for(2.0)
    return board


def _level_cli(board, *args):
    """`quadgen level --port <the PIL board's pty> ARGS`, the board stepped while it runs. The
    board's answers take ~1 s of board time, which simavr on a loaded machine stretches past the
    real-time defaults: the waits get --timeout 30 (wall-clock seconds)."""
    from pil_support import cli_on_board
    return cli_on_board(board, "level", "--wait", "30", "--timeout", "30", *args)


def test_quadgen_level_writes_the_measured_offset_into_a_config(fw, tmp_path):
    """`quadgen level --port <the PIL board's pty> --write FILE`: the real firmware measures (and
    stores), the host writes a config that loads with acc_offset = the simulated bias (comments kept)."""
    from quadgen.codegen.model.params import load_config
    out = tmp_path / "calibrated.toml"
    board = _cli_board(fw)
    try:
        code, stdout, stderr = _level_cli(board, "--write", str(out))
        assert code == 0, stderr
        assert stdout.startswith("[estimator] acc_offset = [")
        assert "stored in the board's EEPROM" in stdout.splitlines()[0]
        cfg = load_config(str(out))
        assert list(cfg.estimator["acc_offset"]) == pytest.approx([0.05, -0.04, 0.08], abs=0.008)
        text = out.read_text()
        assert "# m/s^2: this board's accelerometer bias" in text and text.count("acc_offset =") == 1
    finally:
        board.close()


def test_with_acc_offset_edits_only_that_key():
    from quadgen.host.level import LevelError, with_acc_offset
    base = "[quad]\nm = 1.0\n\n[estimator]  # filter\ntau_s = 0.5\nacc_offset = [0.0, 0.0, 0.0] # bias\n\n[firmware]\n"
    new = with_acc_offset(base, (0.05, -0.04, 0.08))
    assert new == base.replace("acc_offset = [0.0, 0.0, 0.0]", "acc_offset = [0.0500, -0.0400, 0.0800]")
    added = with_acc_offset("[estimator]\ntau_s = 0.5\n[firmware]\n", (0.0, 0.0, 0.1))
    assert added == "[estimator]\nacc_offset = [0.0000, 0.0000, 0.1000]\ntau_s = 0.5\n[firmware]\n"
    assert with_acc_offset("[quad]\nm = 1.0\n", (0, 0, 0)) == "[quad]\nm = 1.0\n\n[estimator]\nacc_offset = [0.0000, 0.0000, 0.0000]\n"
    with pytest.raises(LevelError, match="not finite"):
        with_acc_offset(base, (0.0, float("nan"), 0.0))


def test_quadgen_level_refuses_a_bad_config_before_touching_the_port(tmp_path):
    from conftest import run_cli
    bad = tmp_path / "bad.toml"
    bad.write_text("[quad]\nm = -1\n")
    p = run_cli("level", "--port", "/dev/null-no-such-port", "--params", str(bad), "--write", str(tmp_path / "o.toml"))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "[quad]" in p.stderr
    assert not (tmp_path / "o.toml").exists()


@pytest.mark.parametrize("timeout", ["0", "-1", "nan", "inf", "1e9"])
def test_quadgen_level_refuses_a_bad_timeout_before_touching_the_port(tmp_path, timeout):
    from conftest import run_cli
    p = run_cli("level", "--port", "/dev/null-no-such-port", "--timeout", timeout, "--write", str(tmp_path / "o.toml"))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "--timeout" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "o.toml").exists()


# ---------------------------------------------------------------- the EEPROM record

BIAS = (0.05, -0.04, 0.08)          # m/s^2: the Board's default accelerometer bias
RECORD = 10                         # bytes at EEPROM address 0 (docs/pil.md, "The EEPROM record")
EE_WRITE_S = 0.0034                 # the chip's (and the harness's) write time per byte
EE_IDLE = RECORD + 2                # qg_store.c's ee_step once a write has ended (0..11: writing)
STORED, LOADED, ERASED = ("level: acc_offset stored in EEPROM", "level: acc_offset from EEPROM",
                          "level: EEPROM record erased")


def _acks(board, command):
    return [m.result for _, m in board.link.messages if m.get_type() == "COMMAND_ACK" and m.command == command]


def _offsets(board):
    from quadgen.pil.driver import named_values
    return [[v for _, v in named_values(board, f"acc_off_{a}")] for a in "xyz"]


def _rest_attitude(board, seconds=0.5):
    """Mean phi, theta (deg, the model's frame) of the ATTITUDE frames of the last `seconds`, the
    board still and level."""
    from quadgen.host.mavframe import attitude_model
    a = [attitude_model(m) for t, m in board.link.messages if m.get_type() == "ATTITUDE" and t >= board.t - seconds]
    return np.degrees([np.mean([m[0] for m in a]), np.mean([m[1] for m in a])])


def _boot_at_rest(fw, eeprom, seconds=3.0):
    """A boot of the board with this EEPROM image, left still and level (no command sent)."""
    board = _board(fw, eeprom)
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    board.run_for(seconds)
    return board


@pytest.fixture(scope="module")
def stored(fw, tmp_path_factory):
    """One board, a new chip: its tilt at rest uncorrected, then a level calibration, and an arm
    command as soon as it is measured, so that the arming happens while the EEPROM is written.
    Returns what was seen and the EEPROM image the board left."""
    from quadgen.pil.driver import named_values, symbol_address
    image = tmp_path_factory.mktemp("eeprom") / "board.eep"
    step_addr = symbol_address(fw.elf, "ee_step")
    board = _board(fw, image)
    seen = {"writing": [], "writing_when_armed": None}

    def watch(b):                           # each 1 ms step: is the firmware writing its record?
        writing = b.harness.peek(step_addr, 1)[0] != EE_IDLE
        if writing:
            seen["writing"].append(b.t)
        if seen["writing_when_armed"] is None and b.armed():
            seen["writing_when_armed"] = writing
    try:
        _wait_calibrated(board)
        board.run_for(1.5)
        seen["tilt_uncorrected"] = _rest_attitude(board)
        seen["record_before"] = board.harness.eeprom(0, RECORD)
        board.on_step = watch
        board.link.level_calibration()
        assert board.run_for(2.0, until=lambda b: any(s.startswith("level calibrated") for _, s in b.texts()))
        board.link.arm(True)
        assert board.run_for(1.0, until=lambda b: STORED in [s for _, s in b.texts()])
        board.on_step = None
        seen["write_s"] = seen["writing"][-1] - seen["writing"][0] + 0.001   # 1 ms steps
        board.run_for(0.5)
        seen["ovr"] = [v for _, v in named_values(board, "ovr")]
        seen["faults"] = board.faults()
        seen["acks"] = _acks(board, 241)
        seen["offsets"] = [v[-1] for v in _offsets(board)]
        board.link.arm(False)
        assert board.run_for(0.5, until=lambda b: any(s == "disarmed" for _, s in b.texts()))
    finally:
        board.close()                       # the harness saves the EEPROM image here
    seen["image"] = image.read_bytes()
    return seen


def test_the_calibration_is_stored_while_the_loop_flies_on(stored):
    rec = stored["image"][:RECORD]
    assert stored["record_before"] == b"\xff" * RECORD                     # a new chip
    assert rec[:3] == bytes([0x51, 1, 2]) and rec[9] == crc8(rec[:9])    # magic, version, 8 g, CRC
    counts = np.frombuffer(rec[3:9], "<i2")
    assert counts * 9.80665 / 4096 == pytest.approx(stored["offsets"], abs=1e-6)   # what it sent
    assert stored["offsets"] == pytest.approx(BIAS, abs=0.008)
    # one byte per 3.4 ms at most: the bytes that differ from the new chip's 0xFF, each a write,
    # the last one finished too (to 1 ms, the step)
    writes = sum(b != 0xFF for b in rec)
    assert stored["write_s"] >= writes * EE_WRITE_S - 0.001
    # armed during the write, no tick missed, no fault: the write never held the loop
    assert stored["acks"] == [0] and stored["writing_when_armed"] is True
    assert stored["ovr"] and max(stored["ovr"]) == 0 and stored["faults"] == 0
    assert np.hypot(*stored["tilt_uncorrected"]) > 0.3                   # the bias's tilt, deg


def test_the_stored_offset_is_applied_at_the_next_boot_without_a_command(fw, stored, tmp_path):
    image = tmp_path / "board.eep"
    image.write_bytes(stored["image"])
    board = _boot_at_rest(fw, image)
    try:
        texts = [s for _, s in board.texts()]
        offsets = [v[-1] for v in _offsets(board)] if all(_offsets(board)) else None
        tilt = _rest_attitude(board)
        assert LOADED in texts and _acks(board, 241) == []
        assert offsets == pytest.approx(stored["offsets"], abs=1e-6)          # the stored counts
        assert offsets == pytest.approx(BIAS, abs=0.008)
        assert np.all(np.abs(tilt) < 0.1)          # level, not the bias's tilt (> 0.3 deg)
    finally:
        board.close()


def _with_fs(record: bytes, fs: int) -> bytes:
    """The record with another accelerometer full scale and its CRC made valid again."""
    body = record[:2] + bytes([fs]) + record[3:9]
    return body + bytes([crc8(body)])


@pytest.mark.parametrize("damage", ["a data byte flipped", "another full scale, valid CRC"])
def test_a_bad_record_is_ignored_and_the_config_offset_applies(fw, stored, tmp_path, damage):
    data = bytearray(stored["image"])
    if damage == "a data byte flipped":
        data[4] ^= 0x01                     # x's high byte: the CRC no longer matches
    else:
        data[:RECORD] = _with_fs(bytes(data[:RECORD]), 3)
    image = tmp_path / "board.eep"
    image.write_bytes(bytes(data))
    board = _boot_at_rest(fw, image)
    try:
        tilt = _rest_attitude(board)
        assert LOADED not in [s for _, s in board.texts()] and not any(_offsets(board))
        # the config's acc_offset (zero): the same tilt as the new chip's
        assert tilt == pytest.approx(stored["tilt_uncorrected"], abs=0.08)
        assert board.harness.eeprom(0, RECORD) == bytes(data[:RECORD])      # left as it was
    finally:
        board.close()


def test_erase_is_refused_armed_then_erases_and_the_config_offset_applies_after_a_reset(fw, stored, tmp_path):
    image = tmp_path / "board.eep"
    image.write_bytes(stored["image"])
    board = _board(fw, image)
    try:
        board.boot_and_arm()
        board.run_for(0.2)
        board.link.erase_level()
        board.run_for(0.2)
        assert _acks(board, 245) == [1]                               # TEMPORARILY_REJECTED: armed
        assert board.harness.eeprom(0, RECORD) == stored["image"][:RECORD]
        board.link.arm(False)
        assert board.run_for(0.5, until=lambda b: any(s == "disarmed" for _, s in b.texts()))
        board.link.erase_level()
        assert board.run_for(0.5, until=lambda b: any(s.startswith(ERASED) for _, s in b.texts()))
        assert _acks(board, 245) == [1, 0]
        assert board.harness.eeprom(0, RECORD) == b"\xff" * RECORD
    finally:
        board.close()
    board = _boot_at_rest(fw, image)
    try:
        assert LOADED not in [s for _, s in board.texts()] and not any(_offsets(board))
        assert _rest_attitude(board) == pytest.approx(stored["tilt_uncorrected"], abs=0.08)
    finally:
        board.close()


def test_quadgen_level_erase_is_refused_armed_then_erases(fw, stored, tmp_path):
    """`quadgen level --erase`: one line and exit 2 when the board refuses (armed), the record
    erased and exit 0 once disarmed."""
    image = tmp_path / "board.eep"
    image.write_bytes(stored["image"])
    # auto-reset disabled (the 10 uF capacitor): on a stock board the command's own open of the
    # port would reset the armed board, which comes back disarmed
    board = _board(fw, image, auto_reset=False)
    try:
        board.boot_and_arm(take_off=False)
        assert board.armed()
        code, stdout, stderr = _level_cli(board, "--erase")
        assert code == 2 and len(stderr.strip().splitlines()) == 1 and "refused" in stderr
        assert "Traceback" not in stderr and stdout == ""
        assert board.harness.eeprom(0, RECORD) == stored["image"][:RECORD]
        board.link.arm(False)
        board.run_for(0.3)
        code, stdout, stderr = _level_cli(board, "--erase")
        assert code == 0, stderr
        assert stdout.startswith("erased the stored level calibration") and len(stdout.strip().splitlines()) == 1
        assert board.harness.eeprom(0, RECORD) == b"\xff" * RECORD
    finally:
        board.close()
