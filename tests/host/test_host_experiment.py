"""`quadgen experiment` against a pty peer that keeps the firmware's telemetry contract
(arms on COMMAND_LONG, follows SET_ATTITUDE_TARGET with a first-order lag, HEARTBEAT at 1 Hz).
The peer stands in for the board so that these tests run in seconds; test_host_e2e.py runs
the experiment against the PIL firmware itself."""
from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from quadgen.cli import main
from quadgen.host.experiment import Profile
from host_peer import bench_script, running
from conftest import sigint_default


@pytest.fixture
def bench():
    with running(bench_script) as start:
        yield start


def rows_of(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_profile_shape():
    p = Profile("pitch-step", 0.2, hold=1.0, settle=0.5, repeat=2)
    assert p.duration == 4.5
    assert p.setpoint(0.4) == (0.0, 0.0) and p.setpoint(0.6) == (0.0, 0.2)
    assert p.setpoint(1.6) == (0.0, 0.0) and p.setpoint(2.6) == (0.0, 0.2) and p.setpoint(4.4) == (0.0, 0.0)
    assert Profile("roll-step", 0.1, 1.0).setpoint(1.5) == (0.1, 0.0)


def test_pitch_step_arms_steps_records_disarms_plots(bench, tmp_path, capsys):
    peer = bench()
    out = tmp_path / "pitch.csv"
    rc = main(["experiment", "pitch-step", "--amplitude", "10", "--hold", "1.2", "--settle", "0.5",
               "--port", peer.port, "--out", str(out), "--wait", "5", "--thrust", "0.4"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "disarm: confirmed by the board" in text
    # arm first, disarm last, and the bench really is disarmed
    assert peer.arm_log[0][1] == 1.0 and peer.arm_log[-1][1] == 0.0 and not peer.armed
    sps = [m for m in peer.received if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(sps) > 40 and all(m.target_system == 1 for m in sps)
    # zero throttle while arming (the firmware refuses otherwise), the asked thrust afterwards
    assert sps[0].thrust == 0.0 and sps[-1].thrust == pytest.approx(0.4)
    rows = rows_of(out)
    theta_d = [float(r["theta_d"]) for r in rows if r["theta_d"] != "nan"]
    assert max(theta_d) == pytest.approx(math.radians(10), abs=1e-6)
    assert theta_d[-1] == pytest.approx(0.0, abs=1e-6)  # stepped back to 0 before the end
    armed = [r for r in rows if r["armed"] == "1"]
    assert len(armed) > 0.8 * 50 * (0.5 + 2 * 1.2 - 1.0)  # the armed flag comes with the 1 Hz HEARTBEAT
    # the response: the peer's first-order lag (tau = 80 ms at 50 Hz: 10-90 % in about 150 ms)
    line = [ln for ln in text.splitlines() if ln.startswith("pitch:")][0]
    os_ = float(line.split("OS ")[1].split("%")[0])
    tr = float(line.split("tr ")[1].split(" ms")[0])
    ess = float(line.split("ess ")[1].split("°")[0])
    assert os_ < 1.0 and 90 <= tr <= 260 and abs(ess) < 0.2
    png = out.with_suffix(".png")
    assert png.stat().st_size > 30_000 and out.with_suffix(".tlog").stat().st_size > 1000


def test_failsafe_mid_run_is_an_error_and_files_stay(bench, tmp_path):
    peer = bench(failsafe_after=0.8)
    out = tmp_path / "roll.csv"
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", "experiment", "roll-step", "--amplitude", "5",
                        "--hold", "2", "--port", peer.port, "--out", str(out), "--wait", "5"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    err = [ln for ln in p.stderr.splitlines() if "error:" in ln]
    assert len(err) == 1 and "disarmed itself" in err[0] and "tilt" in err[0] and "tilt limit: disarmed" in err[0]
    assert "Traceback" not in p.stderr
    assert len(rows_of(out)) > 30 and not out.with_name("roll.csv.part").exists()
    assert peer.arm_log[-1][1] == 0.0  # a disarm was still sent


def test_board_refusing_to_arm(bench, tmp_path):
    peer = bench(refuse_arm=True)
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", "experiment", "pitch-step", "--amplitude", "5",
                        "--hold", "1", "--port", peer.port, "--out", str(tmp_path / "p.csv"), "--wait", "5"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and time.monotonic() - t0 < 30
    assert "did not arm within 5 s" in p.stderr and "TEMPORARILY_REJECTED" in p.stderr
    assert "level the bench" in p.stderr
    assert [v for _, v in peer.arm_log].count(1.0) >= 5 and peer.arm_log[-1][1] == 0.0


def test_a_board_whose_rate_check_repeats_is_named_as_the_cause(bench, tmp_path):
    from quadgen.codegen.build.platform import RATE_BUSY_TEXT
    peer = bench(refuse_arm=True, boot_texts=(RATE_BUSY_TEXT,))
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", "experiment", "pitch-step", "--amplitude", "5",
                        "--hold", "1", "--port", peer.port, "--out", str(tmp_path / "p.csv"), "--wait", "5",
                        "--arm-timeout", "2"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert "did not arm within 2 s" in p.stderr and "start-up rate check was repeating for a busy link" in p.stderr
    assert "level the bench" not in p.stderr


def test_ctrl_c_disarms(bench, tmp_path):
    peer = bench()
    out = tmp_path / "p.csv"
    proc = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "experiment", "pitch-step", "--amplitude", "8",
                             "--hold", "20", "--port", peer.port, "--out", str(out), "--wait", "5"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), preexec_fn=sigint_default)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not peer.armed:
            time.sleep(0.05)
        assert peer.armed
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        so, se = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, se
    assert "disarm: confirmed by the board" in so and "Traceback" not in se
    assert not peer.armed and peer.arm_log[-1][1] == 0.0
    assert len(rows_of(out)) > 30


def test_bad_arguments_one_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", "experiment", "pitch-step", "--amplitude", "0",
                        "--hold", "1", "--port", "/dev/null"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert p.stderr.startswith("quadgen experiment: error: --amplitude 0 is no step: give a non-zero amplitude")
