"""The plot command on run CSVs: the largest setpoint step of each axis measured, figures overlaid."""
from __future__ import annotations

import csv
import math
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from quadgen.cli import main
from quadgen.host.plot import axis_metrics, find_steps, live, read_run
from expected import second_order

SIM_COLUMNS = ("t,x,y,z,vx,vy,vz,phi,theta,psi,dphi,dtheta,dpsi,x_d,y_d,z_d,psi_d,phi_d,theta_d,"
               "U1,U2,U3,U4,w1,w2,w3,w4").split(",")


def write_run(path, t, cols: dict, columns=SIM_COLUMNS):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for i in range(len(t)):
            w.writerow([repr(float(t[i])) if c == "t" else repr(float(cols[c][i])) if c in cols else "0"
                        for c in columns])


def bench_run(zeta=0.5, wn=10.0, step_deg=10.0, t_step=1.0, duration=5.0, dt=0.004, roll=False):
    t = np.arange(0, duration, dt)
    ref = np.where(t >= t_step, math.radians(step_deg), 0.0)
    y = np.where(t >= t_step, second_order(np.maximum(t - t_step, 0), zeta, wn, math.radians(step_deg)), 0.0)
    a, b = ("phi", "theta") if roll else ("theta", "phi")
    return t, {a: y, f"{a}_d": ref, b: np.zeros_like(t), f"{b}_d": np.zeros_like(t),
               "U2": 0.01 * np.gradient(y) / dt, "U3": 0.02 * np.gradient(y) / dt}


def test_axis_metrics_on_a_run_csv(tmp_path):
    t, cols = bench_run(zeta=0.5, wn=10.0)
    p = tmp_path / "sim.csv"
    write_run(p, t, cols)
    run = read_run(p)
    assert find_steps(run["t"], run["theta_d"]) == [250]
    m = axis_metrics(run, "theta")
    assert 0.9 < m.t_step < 1.0 and m.start == 0.0 and m.target == pytest.approx(math.radians(10))
    assert m.final == pytest.approx(math.radians(10), abs=1e-5)
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * 0.5 / math.sqrt(0.75)), abs=0.05)
    assert axis_metrics(run, "phi") is None  # no roll step in this run


def test_plot_overlays_runs_and_writes_a_real_png(tmp_path, capsys):
    t, cols = bench_run(zeta=0.4, wn=9.0)
    write_run(tmp_path / "sil.csv", t, cols)
    t2, cols2 = bench_run(zeta=0.7, wn=14.0, roll=True)
    write_run(tmp_path / "pil.csv", t2, cols2)
    out = tmp_path / "fig.png"
    assert main(["plot", str(tmp_path / "sil.csv"), str(tmp_path / "pil.csv"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    os_sil = 100 * math.exp(-math.pi * 0.4 / math.sqrt(1 - 0.16))
    assert f"sil: pitch OS {os_sil:.1f}%" in text
    assert "pil: pitch no step | roll OS" in text
    import matplotlib.image as mpimg
    img = mpimg.imread(out)
    assert img.shape[0] > 500 and img.shape[1] > 1000
    assert np.std(img[..., :3]) > 0.05  # not a blank canvas
    assert out.stat().st_size > 30_000
    assert not list(tmp_path.glob("*.part*"))


def test_plot_reads_telemetry_csv(tmp_path):
    from quadgen.host.runlog import COLUMNS
    t, cols = bench_run()
    cols = {**cols, **{c: np.full_like(t, np.nan) for c in ("pwm1", "loop_us")}}
    write_run(tmp_path / "board.csv", t, cols, columns=COLUMNS)
    assert main(["plot", str(tmp_path / "board.csv")]) == 0
    assert (tmp_path / "board.png").stat().st_size > 30_000


def _cli(args):
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", *args], capture_output=True, text=True, timeout=60)
    return p.returncode, p.stderr


def test_plot_errors_one_line_no_png(tmp_path):
    rc, se = _cli(["plot", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o.png")])
    assert rc == 2 and "cannot read" in se and len(se.strip().splitlines()) == 1
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    rc, se = _cli(["plot", str(bad), "--out", str(tmp_path / "o.png")])
    assert rc == 2 and "no column t, phi, theta" in se and "Traceback" not in se
    (tmp_path / "empty.csv").write_text("")
    rc, se = _cli(["plot", str(tmp_path / "empty.csv"), "--out", str(tmp_path / "o.png")])
    assert rc == 2 and "is empty" in se
    assert not (tmp_path / "o.png").exists()


def test_live_follows_a_growing_part_file(tmp_path):
    from quadgen.host.runlog import COLUMNS
    final = tmp_path / "run.csv"
    part = tmp_path / "run.csv.part"
    t, cols = bench_run(duration=3.0)

    def recorder():
        with open(part, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for i in range(len(t)):
                w.writerow([repr(float(t[i])) if c == "t" else repr(float(cols[c][i])) if c in cols else "nan"
                            for c in COLUMNS])
                if i % 100 == 0:
                    f.flush()
                    time.sleep(0.3)
        part.rename(final)

    th = threading.Thread(target=recorder)
    th.start()
    out = tmp_path / "live.png"
    n = live([final], out, every_s=0.3, timeout_s=30)
    th.join()
    assert n >= 3 and out.stat().st_size > 30_000


def test_setpoint_signal_is_not_a_step(tmp_path):
    """phi_d/theta_d produced by an outer loop jump and then move: no step metrics for those."""
    t = np.arange(0, 4, 0.001)
    ref = np.where(t >= 1, 0.2 * np.exp(-(t - 1) / 0.3), 0.0)  # a jump, then decaying
    y = np.where(t >= 1, 0.1 * (1 - np.exp(-(t - 1) / 0.1)), 0.0)
    write_run(tmp_path / "sim.csv", t, {"theta": y, "theta_d": ref, "phi": 0 * t, "phi_d": 0 * t})
    assert axis_metrics(read_run(tmp_path / "sim.csv"), "theta") is None


def test_plot_reads_a_real_quadgen_sim_csv(tmp_path):
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", "sim", "--law", "smc", "--scenario", "step",
                        "--out", str(tmp_path / "sim")], capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        pytest.skip(f"quadgen sim failed: {p.stderr.strip()[-200:]}")
    run = read_run(tmp_path / "sim" / "smc.csv")
    assert set(SIM_COLUMNS) <= set(run)
    out = tmp_path / "sim.png"
    assert main(["plot", str(tmp_path / "sim" / "smc.csv"), "--out", str(out)]) == 0
    assert out.stat().st_size > 30_000
