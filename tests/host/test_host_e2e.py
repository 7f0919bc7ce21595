"""End to end with no board: the host tools against `quadgen pil --serve`, a stock MEGA 2560 in
simavr (the real firmware behind the real stk500v2 bootloader, every open of the pty resetting it
as DTR does). One served board for the module, as one board on the bench: `quadgen telemetry`,
`quadgen level` and `quadgen experiment pitch-step` each open its port (so each resets it), wait
out the bootloader without a byte, and do their job; the application starts as soon after each
reset as with no host at all. Then Ctrl-C: the served flight (the plant's truth) and the UART
capture are in --out.
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pil_support import require_toolchain
from conftest import sigint_default

pytestmark = [pytest.mark.slow, pytest.mark.long(1)]   # one served board for minutes of wall time

STEP_DEG = 8.0
BOOT_MATCH_S = 0.2       # the application's start after a host's open vs with no host
ENV = dict(os.environ, PYTHONUNBUFFERED="1")
APP_START = re.compile(r"t=([0-9.]+) s: application started, ([0-9.]+) s after the reset")


class Served:
    """`quadgen pil --serve` in the background; its stderr lines collected by a thread."""

    def __init__(self, out):
        self.out = out
        self.proc = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "pil", "--serve", "--law", "smc",
                                      "--duration", "600", "--out", str(out)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=ENV, preexec_fn=sigint_default)
        self.pty = self.proc.stdout.readline().strip()
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))

    def starts(self) -> list[float]:
        """Each start of the application: seconds after its reset."""
        return [float(m.group(2)) for m in map(APP_START.match, list(self.lines)) if m]

    def wait_starts(self, n: int, timeout: float = 120.0) -> list[float]:
        deadline = time.monotonic() + timeout
        while len(self.starts()) < n and time.monotonic() < deadline and self.proc.poll() is None:
            time.sleep(0.2)
        return self.starts()

    def stop(self) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        rest = self.proc.stdout.read()
        self.proc.wait(timeout=60)
        self._reader.join(10)
        return self.proc.returncode, rest


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    require_toolchain()
    board = Served(tmp_path_factory.mktemp("serve"))
    try:
        assert board.pty.startswith("/dev/pts/"), (board.pty, board.proc.stderr.read() if board.proc.poll() else "")
        # the power-on boot, no host on the port: the reference start time
        assert board.wait_starts(1), board.lines
        yield board
    finally:
        if board.proc.poll() is None:
            board.proc.kill()


def _host(served, *args, timeout=300.0):
    """A host command against the served board; returns (code, stdout, stderr) and checks that its
    open reset the board and that the application then started as with no host."""
    n = len(served.starts())
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", *args, "--port", served.pty], capture_output=True,
                       text=True, env=ENV, timeout=timeout)
    starts = served.wait_starts(n + 1, timeout=30)
    assert len(starts) > n, f"the open did not reset the board: {served.lines[-5:]}"
    assert abs(starts[n] - starts[0]) <= BOOT_MATCH_S, (starts, p.stderr)
    return p.returncode, p.stdout, p.stderr


def test_telemetry_waits_out_the_bootloader_and_records(served, tmp_path):
    out = tmp_path / "run.csv"
    code, so, se = _host(served, "telemetry", "--duration", "8", "--out", str(out), "--wait", "60")
    assert code == 0, se
    assert "the open reset the board" in se
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    tb = np.array([float(r["time_boot_ms"]) for r in rows])
    assert len(rows) >= 5 and np.all(np.diff(tb) > 0) and np.diff(tb).max() <= 30.0, np.diff(tb).max()
    assert " 0 drops" in so, so


def test_level_on_the_stock_board(served):
    """The level calibration right after the reset its open caused: asked again until the
    board's gyro calibration has finished; the offset is the simulated board's bias."""
    code, so, se = _host(served, "level", "--wait", "60", "--timeout", "120")
    assert code == 0, so + se
    off = [float(v) for v in re.search(r"acc_offset = \[([^\]]+)\]", so).group(1).split(",")]
    assert off == pytest.approx([0.05, -0.04, 0.08], abs=0.008)


def test_experiment_pitch_step_on_the_stock_board(served, tmp_path):
    """Arms the real firmware after the reset its open caused (the gyro calibration and the rate
    check after the bootloader), steps it, disarms it."""
    from quadgen.codegen.model.params import load_config
    q = load_config(None).quad
    hover = q["m"] * q["g"] / (4 * q["b"] * q["omega_max"] ** 2)
    out = tmp_path / "pitch.csv"
    code, so, se = _host(served, "experiment", "pitch-step", "--amplitude", f"{STEP_DEG:g}", "--hold", "4",
                         "--settle", "1", "--out", str(out), "--wait", "60", "--arm-timeout", "150",
                         "--thrust", f"{hover:.4f}")
    assert code == 0, so + se
    assert "disarm: confirmed by the board" in so
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    theta_d = np.array([float(r["theta_d"]) for r in rows])
    assert np.nanmax(theta_d) == pytest.approx(math.radians(STEP_DEG), abs=1e-3)
    # armed and spinning: the experiment's clock is the wall's and simavr runs slower than real
    # time, so the board's 1 Hz HEARTBEAT may not fall inside the armed part; its text and the
    # ESC outputs do
    assert "armed" in so.split("board said:")[-1]
    assert max(float(r["pwm1"]) for r in rows if r["pwm1"] != "nan") > 1100
    served.experiment_theta = np.array([float(r["theta"]) for r in rows])


def test_serve_writes_the_flight_and_the_uart_capture_at_ctrl_c(served):
    from quadgen.codegen.sim.outputs import RUN_COLUMNS
    code, rest = served.stop()
    assert code == 0, served.lines[-5:]
    stem = served.out / "smc_float_serve"
    facts = json.loads(stem.with_suffix(".json").read_text())
    assert facts["reason"] == "Ctrl-C" and facts["pty_opens"] == facts["external_resets"] >= 1
    with open(stem.with_suffix(".csv"), newline="") as f:
        reader = csv.reader(f)
        assert tuple(next(reader)) == RUN_COLUMNS
        truth = np.array([[float(v) for v in row] for row in reader])
    assert truth[-1, 0] == pytest.approx(facts["sim_time_s"], abs=0.02)
    # the plant followed what the firmware flew: its peak pitch (truth) is what the firmware's
    # telemetry said during the experiment (estimator tolerance). How far it got depends on how
    # much simulated time the experiment's wall-clock hold covered on this machine.
    peak_true = np.degrees(truth[:, 8].max())
    if hasattr(served, "experiment_theta"):
        assert np.degrees(np.nanmax(served.experiment_theta)) == pytest.approx(peak_true, abs=1.0)
    cap = stem.with_name(stem.name + ".uart.raw")
    rp = subprocess.run([sys.executable, "-m", "quadgen.cli", "telemetry", "--replay", str(cap), "--out",
                         str(served.out / "replay.csv")], capture_output=True, text=True, timeout=120)
    assert rp.returncode == 0 and int(rp.stdout.split()[0]) > 100, rp.stdout + rp.stderr
