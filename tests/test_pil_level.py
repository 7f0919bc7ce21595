"""The level calibration on the chip (MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2): disarmed and
still on the level rig, the firmware measures its accelerometer's offset, applies it at once and
sends it; the bench pitch step then settles on its setpoint instead of 0.37 deg off (the tilt
that the simulated board's default bias of (0.05, -0.04, 0.08) m/s^2 fakes)."""
from __future__ import annotations

import numpy as np
import pytest

from pil_support import build, require_toolchain

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    require_toolchain()
    return build(tmp_path_factory, law="smc", numeric="fixed")


def _board(fw):
    from quadgen.pil.driver import Board
    return Board(fw, bench=True)


def _wait_calibrated(board):
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    assert board.run_for(4.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))


def test_level_calibration_measures_the_simulated_bias_and_removes_the_pitch_offset(fw):
    from quadgen.pil.driver import named_values, step_metrics
    board = _board(fw)
    try:
        _wait_calibrated(board)
        board.link.level_calibration()
        assert board.run_for(2.0, until=lambda b: any(s.startswith("level calibrated") for _, s in b.texts()))
        board.run_for(0.1)
        acks = [m for _, m in board.link.messages if m.get_type() == "COMMAND_ACK" and m.command == 241]
        assert [a.result for a in acks] == [0]
        measured = [named_values(board, f"acc_off_{a}")[-1][1] for a in "xyz"]
        print("measured acc_offset", measured)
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
        print(f"pitch settles at {settled:.3f} deg")
        assert settled == pytest.approx(10.0, abs=0.1)       # 10.37 deg without the calibration
        assert step_metrics(f.t, f.state[:, 7], t0, amp)["rise_time_s"] < 0.5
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


def test_quadgen_level_writes_the_measured_offset_into_a_config(fw, tmp_path):
    """`quadgen level --port <the PIL board's pty> --write FILE`: the real firmware measures, the
    host writes a config that loads with acc_offset = the simulated bias (comments kept)."""
    import os
    import subprocess
    import sys
    from quadgen.codegen.params import load_config
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True)
    board.link.poll = lambda t: []          # the driver only writes; `quadgen level` reads the pty
    out = tmp_path / "calibrated.toml"
    try:
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        board.run_for(2.0)                   # past the gyro calibration (~1.2 s)
        cli = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "level", "--port", board.harness.pty,
                                "--write", str(out), "--wait", "30"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        try:
            while cli.poll() is None and board.t < 60.0:
                board.run_for(0.05)
            stdout, stderr = cli.communicate(timeout=30)
        finally:
            if cli.poll() is None:
                cli.kill()
        assert cli.returncode == 0, stderr
        assert stdout.startswith("[estimator] acc_offset = [")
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
