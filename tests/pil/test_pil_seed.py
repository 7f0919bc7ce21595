"""The seed scenario in PIL: the flight-mode firmware flies the full cascade (qg_law_step every
tick) on the host's position fixes (LOCAL_POSITION_NED at 100 Hz, as a motion-capture system sends
them) and trajectory (SET_POSITION_TARGET_LOCAL_NED at 10 Hz), against SIL (the same generated C
on the host with perfect state, same rate and scenario)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli
from pil_support import outputs_off, require_toolchain

pytestmark = pytest.mark.slow


def _tlog_messages(path, kind):
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(path))
    out = []
    while True:
        m = log.recv_match(type=kind)
        if m is None:
            return out
        out.append(m)


# every law and both back ends at least once; 25 s covers the acquisition, the settling time and
# the thrust kick at 20 s; the full 60 s once
# (each flight its own unit of work on the test workers)
SEED_FLIGHTS = [("smc", "fixed", 60.0), ("smc", "float", 25.0), ("backstepping", "fixed", 25.0), ("fl-lqi", "float", 25.0)]


@pytest.mark.parametrize("law, numeric, duration", [pytest.param(*c, marks=[
    pytest.mark.xdist_group(f"pil-seed-{c[0]}-{c[1]}-{c[2]:g}"), pytest.mark.long(c[2] / 20)]) for c in SEED_FLIGHTS])
def test_seed_in_pil_tracks_like_sil(tmp_path, law, numeric, duration):
    """The 3-D RMS tracking error, over the whole flight (the 2 m acquisition of the spiral's
    start) and after the settling time (the spiral with the chapter's disturbances), is within 15 %
    of SIL's, and so is the altitude's response to the thrust kick at 20 s; every axis stays in the
    seed's 5 cm goal. (Per axis the sub-cm x/y residual is 2-3x SIL's: noise, the IMU's filter,
    PWM steps; see docs/pil.md.) The firmware's own echo of the fix it flew (LOCAL_POSITION_NED) is the
    plant's position (the NED conversion is right both ways)."""
    require_toolchain()
    from quadgen.codegen.sim.metrics import GOAL_RMS
    from quadgen.codegen.sim.outputs import read_run_csv
    from quadgen.codegen.build.platform import FLIGHT_RATE_HZ
    p = run_cli("pil", "--law", law, "--numeric", numeric, "--scenario", "seed", "--duration", str(duration),
                "--out", str(tmp_path), timeout=1500)
    assert p.returncode == 0, p.stderr
    stem = tmp_path / f"{law}_{numeric}_seed"
    summary = json.loads(open(f"{stem}.json").read())
    m = summary["metrics"]
    assert summary["firmware_rate_hz"] == FLIGHT_RATE_HZ[numeric]
    assert summary["overruns"] == 0 and summary["faults"] == []
    assert m["pil_rms_3d_whole"] == pytest.approx(m["sil_rms_3d_whole"], rel=0.15)
    assert m["pil_rms_3d"] == pytest.approx(m["sil_rms_3d"], rel=0.15)
    # ... which also guards the estimator's motion-capture correction (time constant tau_s at any
    # loop rate, each fix weighted by its own period): with the accelerometer's weight per
    # correction reused instead, fl-lqi float at 160 Hz converges at 9.62 s against SIL's 7.26 s
    # (1.33x, measured). A tighter bound on this threshold crossing sits inside the firmware's
    # timing noise: 1.04-1.065x across firmware changes that leave the estimator alone.
    assert m["pil_converge_time"] == pytest.approx(m["sil_converge_time"], rel=0.15)
    for axis in "xyz":
        assert m[f"pil_rms_{axis}"] < GOAL_RMS
    if duration > 20.5:   # the thrust kick at 20 s: the same disturbance response on the chip
        assert m["pil_max_z"] == pytest.approx(m["sil_max_z"], rel=0.15)
    run = read_run_csv(f"{stem}.csv")
    assert run["t"][-1] == pytest.approx(duration, abs=0.01)
    echoes = _tlog_messages(summary["telemetry_log"], "LOCAL_POSITION_NED")
    assert len(echoes) > 5 * duration
    # the echo is the fix as latched, carried to its tick: the plant's position at that chip time
    # (the chip's time_boot_ms starts before the arming; match by the board's own x, y, z track)
    flown = np.column_stack([run["x"], run["y"], run["z"]])
    for e in echoes[len(echoes) // 2::25]:
        p_model = np.array([e.x, -e.y, -e.z])
        assert np.min(np.linalg.norm(flown - p_model, axis=1)) < 0.01
    assert (tmp_path / f"{law}_{numeric}_seed.png").stat().st_size > 20_000


@pytest.fixture(scope="module")
def flight_fw(tmp_path_factory):
    from quadgen.pil.driver import build_firmware
    require_toolchain()
    return build_firmware("smc", "fixed", out=tmp_path_factory.mktemp("fw_flight"), mode="flight", gate=False)


def test_losing_the_host_position_disarms_within_its_timeout(flight_fw):
    """[firmware] position_timeout_ms (100 ms) after the last fix the outputs go to 1000 us, the
    fault bit 512 is set and named once."""
    from quadgen.pil.driver import flight_board
    board = flight_board(flight_fw)
    try:
        board.boot_and_arm()
        board.run_for(1.0)
        assert not outputs_off(board) and board.xp[2] > 0.05     # flying, off the ground
        board.on_step.send_fix = False
        t_stop = board.t
        assert board.run_for(0.3, until=outputs_off)
        dt = board.t - t_stop
        board.run_for(1.2)
        # (a stock board boots before the host speaks: the fixes start after its first HEARTBEAT,
        # so the firmware may name a lost position once before the arming too)
        texts = [s for t, s in board.texts() if t >= t_stop]
        # the last fix was sent before t_stop; the timeout counts from its parsing on the chip
        assert 0.090 <= dt <= 0.100 + 0.020
        assert board.faults() & 512 and texts.count("FAULT host position lost") == 1
    finally:
        board.close()


def test_flight_mode_arms_only_with_a_trajectory(flight_fw):
    """Fixes alone (no SET_POSITION_TARGET_LOCAL_NED yet) are not enough to arm: denied, outputs off."""
    from quadgen.pil.driver import PilError
    from quadgen.pil.driver import flight_board
    board = flight_board(flight_fw)
    board.on_step.send_target = False
    try:
        with pytest.raises(PilError, match="did not arm"):
            board.boot_and_arm()
        assert outputs_off(board) and "arm denied: not level/throttle/faults" in [s for _, s in board.texts()]
    finally:
        board.close()


def test_a_bench_firmware_is_refused_for_the_seed_scenario(tmp_path_factory):
    from pil_support import build
    from quadgen.pil.driver import PilError, run_pil
    fw = build(tmp_path_factory)
    with pytest.raises(PilError, match=r"^scenario seed needs a firmware built in flight mode, this one is in bench mode$"):
        run_pil("smc", "float", "seed", fw=fw)


@pytest.mark.parametrize("law, numeric, next_up", [("fl-lqi", "fixed", 800), ("backstepping", "float", 200)])
def test_flight_mode_default_rate_is_the_highest_held(tmp_path, law, numeric, next_up):
    """Each back end's flight-mode default (640 Hz fixed, 160 Hz float) holds with zero overruns on
    the seed spiral with its heaviest law; the next rate up is refused at start-up (the background
    would keep under 10 % of the CPU idle)."""
    from quadgen.codegen.build.platform import FLIGHT_RATE_HZ
    from quadgen.pil.driver import highest_rate_held
    require_toolchain()
    rate, tried = highest_rate_held(law, numeric, rates=(next_up, FLIGHT_RATE_HZ[numeric]), seconds=1.5,
                                    out=tmp_path, mode="flight")
    assert rate == FLIGHT_RATE_HZ[numeric], [(b.rate_hz, b.refused, b.overruns) for b in tried]
    assert tried[0].refused and tried[-1].overruns == 0
    assert tried[-1].max_cycles["c_loop"] < 0.9 * 16e6 / rate
