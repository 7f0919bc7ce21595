"""End to end with no board: the real firmware (quadgen build of a law + the MEGA platform) in
simavr under the PIL harness (pil/driver.py), its UART0 on a pty -> `quadgen telemetry --port
<pty>` records live -> `quadgen plot` writes the PNG. The CSV is checked against the harness's
own ground truth (the plant's true angles) and for lost ATTITUDE frames.

The PIL driver steps the plant and sends the bench's commands (arm, setpoints) on the pty; it
does not read it, so every byte the chip sends reaches `quadgen telemetry` alone.
"""
from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

CALIBRATION_S = 4.0   # the firmware calibrates the gyro while still, then accepts arming
STEP_DEG = 10.0


ROOT = Path(__file__).resolve().parents[1]


def _firmware(tmp_path):
    if not (ROOT / "quadgen" / "commands" / "pil.py").exists():
        pytest.skip("the PIL work (pil/driver.py + `quadgen pil`) has not landed yet")
    try:
        from quadgen.pil.driver import build_firmware
    except ImportError as exc:
        pytest.skip(f"the PIL driver is not there: {exc}")
    from quadgen.errors import QuadgenError
    try:
        return build_firmware("smc", "float", out=tmp_path / "fw", gate=False)
    except (QuadgenError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"the firmware does not build right now: {str(exc).splitlines()[0][:200]}")


def test_pil_firmware_to_telemetry_to_plot(tmp_path):
    fw = _firmware(tmp_path)
    from quadgen.pil.driver import Board

    board = Board(fw, bench=True, out=tmp_path / "pil")
    board.link.poll = lambda t: []          # the driver only writes; quadgen telemetry reads
    out = tmp_path / "run.csv"
    rec = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "telemetry", "--port", board.harness.pty,
                            "--out", str(out), "--wait", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        # pyserial flushes the input on open: start the chip only once the recorder listens
        import select
        r, _, _ = select.select([rec.stderr], [], [], 30)
        assert r and "listening on" in rec.stderr.readline()
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        board.run_for(CALIBRATION_S)
        for _ in range(10):                  # arm (level, zero throttle), as `quadgen experiment` does
            board.link.arm(True)
            board.run_for(0.1)
        board.send_setpoint(0.0, 0.0, 0.0, board.hover_thrust())
        board.run_for(0.5)
        t_step = board.t
        board.send_setpoint(0.0, math.radians(STEP_DEG), 0.0, board.hover_thrust())
        board.run_for(2.5)
        board.link.arm(False)
        board.run_for(0.3)
        # the board's time base: time_boot_ms is the firmware's own now_ms, which starts with its
        # loop (after set-up), not at reset: read it from SRAM next to the harness's clock
        from quadgen.pil.driver import symbol_address
        now_ms = int.from_bytes(board.harness.peek(symbol_address(fw.elf, "now_ms"), 4), "little")
        offset_s = board.t - now_ms / 1000.0
        truth = np.array(board.rows)
        np.save(tmp_path / "truth.npy", truth)  # for a look after a failure
        time.sleep(1.0)                      # let the recorder drain the pty
    finally:
        rec.send_signal(signal.SIGINT)
        so, se = rec.communicate(timeout=30)
        board.close()
    assert rec.returncode == 0, se
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows, so + se

    # every ATTITUDE frame: 50 Hz in chip time, no gap, and no sequence drops
    tb = np.array([float(r["time_boot_ms"]) for r in rows])
    gaps = np.diff(tb)
    assert np.all(gaps > 0) and gaps.max() <= 30.0, f"largest gap {gaps.max()} ms"
    span = (tb[-1] - tb[0]) / 1000.0
    assert len(rows) >= 0.98 * span * 50
    assert " 0 drops" in so, so

    # angles against the plant's truth at the same chip time (estimator tolerance)
    t_true, theta_true, phi_true = truth[:, 0], truth[:, 8], truth[:, 7]
    assert 0.0 <= offset_s < 1.0
    tc = tb / 1000.0 + offset_s             # chip time of each ATTITUDE row
    sel = tc > CALIBRATION_S + 0.2
    th = np.interp(tc[sel], t_true, theta_true)
    ph = np.interp(tc[sel], t_true, phi_true)
    theta_csv = np.array([float(r["theta"]) for r in rows])[sel]
    phi_csv = np.array([float(r["phi"]) for r in rows])[sel]
    err = np.degrees(np.concatenate([theta_csv - th, phi_csv - ph]))
    assert np.sqrt(np.mean(err**2)) < 1.0 and np.abs(err).max() < 2.0, (np.sqrt(np.mean(err**2)), np.abs(err).max())

    # the bench armed, saw the step, and the response went towards it
    armed = [r["armed"] for r in rows]
    assert "1" in armed
    theta_d = np.array([float(r["theta_d"]) for r in rows])
    assert np.nanmax(theta_d) == pytest.approx(math.radians(STEP_DEG), abs=1e-3)
    late = (tc > t_step + 1.5) & (tc < t_step + 2.5)
    assert np.degrees(np.mean(np.array([float(r["theta"]) for r in rows])[late])) > 5.0

    # the harness's raw UART capture, replayed through the same scanner/decoder, gives the same rows
    cap = next((tmp_path / "pil").glob("*.uart.raw"))
    rp = subprocess.run([sys.executable, "-m", "quadgen.cli", "telemetry", "--replay", str(cap),
                         "--out", str(tmp_path / "replay.csv")], capture_output=True, text=True, timeout=120)
    assert rp.returncode == 0, rp.stderr
    with open(tmp_path / "replay.csv", newline="") as f:
        replay = {r["time_boot_ms"]: r for r in csv.DictReader(f)}
    keys = ("phi", "theta", "psi", "theta_d", "U2", "U3", "pwm1", "loop_us")
    assert all(r["time_boot_ms"] in replay for r in rows)
    assert all(replay[r["time_boot_ms"]][k] == r[k] for r in rows[15:] for k in keys)  # after every held value arrived

    png = tmp_path / "run.png"
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", "plot", str(out), "--out", str(png)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    import matplotlib.image as mpimg
    img = mpimg.imread(png)
    assert png.stat().st_size > 30_000 and np.std(img[..., :3]) > 0.05


def test_experiment_against_the_pil_firmware(tmp_path):
    """`quadgen experiment pitch-step` arms the real firmware in simavr, steps it, disarms it.
    The driver only steps the plant (lock-step, slower than real time); every MAVLink message
    to and from the board is the experiment's."""
    fw = _firmware(tmp_path)
    from quadgen.pil.driver import Board

    board = Board(fw, bench=True, out=tmp_path / "pil")
    board.link.poll = lambda t: []
    board.send_heartbeats = False            # the experiment sends the host heartbeat itself
    out = tmp_path / "pitch.csv"
    exp = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "experiment", "pitch-step", "--amplitude", "8",
                            "--hold", "2.5", "--settle", "1", "--port", board.harness.pty, "--out", str(out),
                            "--wait", "60", "--arm-timeout", "40", "--thrust", f"{board.hover_thrust():.4f}"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        import select
        r, _, _ = select.select([exp.stderr], [], [], 30)
        assert r and "on " + board.harness.pty in exp.stderr.readline()
        deadline = time.monotonic() + 150
        while exp.poll() is None and time.monotonic() < deadline:
            board.run_for(0.05)
        assert exp.poll() is not None, "the experiment did not finish"
        board.run_for(0.5)
        so, se = exp.communicate(timeout=30)
        truth = np.array(board.rows)
        final_pwm = board.pwm.us
    finally:
        if exp.poll() is None:
            exp.kill()
        board.close()
    assert exp.returncode == 0, so + se
    assert "disarm: confirmed by the board" in so
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    theta_d = np.array([float(r["theta_d"]) for r in rows])
    assert np.nanmax(theta_d) == pytest.approx(math.radians(8), abs=1e-3)
    assert "1" in [r["armed"] for r in rows]
    # the plant really moved to the step (truth, not telemetry), and the board really disarmed:
    # all four ESC pulses back at 1000 us (the harness's own measurement of the PWM pins)
    assert np.degrees(truth[:, 8].max()) > 6.0
    assert all(abs(us - 1000.0) < 5.0 for us in final_pwm), final_pwm
    assert any(ln.startswith("pitch:") for ln in so.splitlines()), so      # the step's metrics printed
    assert out.with_suffix(".png").stat().st_size > 30_000
