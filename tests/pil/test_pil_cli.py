"""`quadgen pil` as a user runs it: the sim CSV columns, the JSON summary, the PNG and the
firmware's telemetry log (a .tlog that pymavlink's standard reader opens)."""
from __future__ import annotations

import csv
import json

import pytest

from conftest import run_cli
from pil_support import require_toolchain

pytestmark = pytest.mark.slow


def test_quadgen_pil_writes_the_sim_columns_and_the_telemetry_log(tmp_path):
    require_toolchain()
    from quadgen.codegen.sim.outputs import RUN_COLUMNS
    p = run_cli("pil", "--law", "smc", "--scenario", "bench-pitch-step", "--duration", "5.5", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    stem = tmp_path / "smc_float_bench-pitch-step"
    with open(f"{stem}.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == RUN_COLUMNS
    t = [float(r[0]) for r in rows[1:]]
    assert all(abs(b - a - 1e-3) < 1e-6 for a, b in zip(t, t[1:]))   # one row per 1 ms plant step
    # the run: the asked 5.5 s, its setpoints sent in 0.1 s slices (up to 0.05 s rounding), then
    # 0.05 s after the disarm command
    assert 5.5 - 0.05 <= t[-1] - t[0] <= 5.5 + 0.1
    summary = json.loads(open(f"{stem}.json").read())
    assert summary["source"] == "pil" and summary["firmware_rate_hz"] == 250.0
    assert summary["overruns"] == 0 and summary["faults"] == []
    assert summary["metrics"]["rise_time_s"] < 0.5
    assert (tmp_path / "smc_float_bench-pitch-step.png").stat().st_size > 20_000
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(summary["telemetry_log"])
    kinds = set()
    while True:
        m = log.recv_match()
        if m is None:
            break
        kinds.add(m.get_type())
    assert {"HEARTBEAT", "ATTITUDE", "SERVO_OUTPUT_RAW", "STATUSTEXT"} <= kinds


def test_quadgen_pil_refuses_a_seed_flight_longer_than_two_minutes(tmp_path):
    p = run_cli("pil", "--law", "smc", "--scenario", "seed", "--duration", "200", "--out", str(tmp_path))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert p.stderr.strip() == ("quadgen pil: error: --duration 200: a scenario runs at most 120 simulated s "
                                "(longer runs are --serve's)")
    assert not any(tmp_path.iterdir())                       # nothing written


def test_quadgen_pil_refuses_a_run_that_ends_before_its_step(tmp_path):
    """The step comes after the boot, the calibration, the arming and the spool: a run too short to
    fly it for MIN_STEP_S is refused in one line that names the length needed."""
    require_toolchain()
    p = run_cli("pil", "--law", "smc", "--scenario", "bench-pitch-step", "--duration", "2", "--out", str(tmp_path))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "ends before the step can be measured" in p.stderr and "give --duration" in p.stderr
    assert "Traceback" not in p.stderr
