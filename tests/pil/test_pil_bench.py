"""PIL on the bench: the real firmware (.elf of `quadgen build` + the MEGA platform) in simavr
as an atmega2560 at 16 MHz, simulated MPU-6050 on TWI, MAVLink on a pty, the rig's plant in
lock step. Boot, calibration, arming rules, the pitch/roll steps, the estimator and the loop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pil_support import RATE_HZ, build, outputs_off

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


@pytest.fixture(scope="module")
def runs(fw):
    """One flight per bench scenario, shared by the tests below (keeps the CI time down)."""
    from quadgen.pil.driver import run_pil
    cache = {}

    def get(scenario):
        if scenario not in cache:
            cache[scenario] = run_pil("smc", "float", scenario, duration=5.0, fw=fw)  # the step ~2.9 s after boot
        return cache[scenario]
    return get


def test_boots_calibrates_arms_and_spins(fw):
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True)
    try:
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        # the stock bootloader waits 0.83 s before it starts the firmware
        assert board.run_for(1.5, until=lambda b: bool(b.texts()))
        texts = [s for _, s in board.texts()]
        assert texts[0].startswith("quadgen smc boot")
        assert outputs_off(board) and board.pwm.period_us == pytest.approx(2500.0)   # 400 Hz ESC frames
        assert not board.armed()
        stats = board.harness.stats()   # the MPU-6050 was configured as the platform says
        assert (stats["pwr"], stats["config"], stats["gyro_cfg"], stats["accel_cfg"]) == ("01", "02", "10", "10")
        assert int(stats["smplrt"], 16) == round(1000 / RATE_HZ) - 1
        t_arm = board.boot_and_arm()
        t_app = float(board.harness.stats()["app_entry_us"]) * 1e-6   # the bootloader's wait before it
        assert 1.0 < t_arm - t_app < 2.0                  # 1 s of still calibration after the MPU set-up
        board.run_for(1.2)
        assert board.armed() and board.faults() == 0
        us = np.array(board.pwm.us)
        hover_us = 1000 + 1000 * board.hover_thrust()     # w2 = U1/(4b) per rotor at level hover
        assert np.all(np.abs(us - hover_us) < 15), us
        # the bias the harness gave the gyro was calibrated out: the rig stays level
        rows = np.array(board.rows)
        assert np.degrees(np.abs(rows[-500:, 7:9])).max() < 1.0
        msgs = board.link.messages
        kinds = {m.get_type() for _, m in msgs}
        assert {"HEARTBEAT", "ATTITUDE", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW", "DEBUG_VECT",
                "NAMED_VALUE_FLOAT", "SYS_STATUS", "STATUSTEXT", "COMMAND_ACK"} <= kinds
        servo = board.last("SERVO_OUTPUT_RAW")
        assert [servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw] == \
            pytest.approx(list(us), abs=3)
    finally:
        board.close()


def test_arming_refused_when_not_level_or_throttle_up(fw):
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True)
    try:
        assert board.run_for(3.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))
        board.send_setpoint(0.0, 0.0, 0.0, 0.3)           # throttle not at zero
        board.run_for(0.05)
        board.link.arm(True)
        board.run_for(0.2)
        assert not board.armed() and outputs_off(board)
        assert any("arm denied" in s for _, s in board.texts())
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        board.disturbance[3] = 0.02                       # someone holds the rig tilted in roll
        board.run_for(0.6)
        assert abs(math.degrees(board.xp[6])) > 10
        board.link.arm(True)
        board.run_for(0.2)
        assert not board.armed() and outputs_off(board)
        board.disturbance[3] = 0.0
        board.xp[6] = board.xp[9] = 0.0                   # released and level again
        board.run_for(2.0)
        board.link.arm(True)
        board.run_for(0.2)
        assert any(s == "armed" for _, s in board.texts())
    finally:
        board.close()


@pytest.mark.parametrize("scenario,col", [("bench-pitch-step", 7), ("bench-roll-step", 6)])
def test_bench_step_converges(runs, scenario, col):
    run = runs(scenario)
    f = run.flight
    m = run.step_response()
    late = (f.t > run.step_time + 1.0) & (f.t < f.t[-1] - 0.1)
    err = np.degrees(f.state[late, col] - run.amplitude)
    assert np.abs(err).max() < 1.0, np.abs(err).max()       # within 1 deg of the 10 deg step
    assert m.rise_time < 0.5 and m.overshoot_pct < 25.0, m
    other = 6 if col == 7 else 7
    assert np.degrees(np.abs(f.state[f.t > run.step_time, other])).max() < 2.0   # little cross-coupling
    # the firmware's estimate (ATTITUDE) against the plant's truth, after the step
    from quadgen.host.mavframe import attitude_model   # MAVLink's frame -> the model's
    att = [(t, *attitude_model(m)[:2]) for t, m in run.messages("ATTITUDE") if t > run.step_time]
    t_att = np.array([a[0] for a in att])
    est = np.array([a[1 if col == 6 else 2] for a in att])
    truth = np.interp(t_att, f.t, f.state[:, col])
    assert np.degrees(np.abs(est - truth)).max() < 1.5
    # no overrun in the whole flight at the built rate
    assert run.named("ovr")[-1][1] == 0.0


def test_telemetry_rates_and_budget(runs):
    run = runs("bench-pitch-step")
    t0, t1 = 2.0, 3.9
    span = t1 - t0

    def rate(kind, name=None):
        return sum(1 for t, m in run.telemetry if t0 <= t < t1 and m.get_type() == kind
                   and (name is None or getattr(m, "name", None) == name)) / span

    assert rate("ATTITUDE") == pytest.approx(50, rel=0.1)
    for kind in ("ATTITUDE_TARGET", "SERVO_OUTPUT_RAW"):
        assert rate(kind) == pytest.approx(25, rel=0.1)
    assert rate("DEBUG_VECT", "U234") == pytest.approx(25, rel=0.1)
    assert rate("NAMED_VALUE_FLOAT", "U1") == pytest.approx(25, rel=0.1)
    assert rate("NAMED_VALUE_FLOAT", "loop_us") == pytest.approx(5, rel=0.25)
    assert rate("SYS_STATUS") == pytest.approx(2, abs=0.6)
    total = sum(len(m.get_msgbuf()) for t, m in run.telemetry if t0 <= t < t1) / span
    assert total < 11520 * 0.8, total                    # inside the 115200-baud budget
    # no frame dropped (errors_count1), none received corrupted (drop_rate_comm)
    assert all(m.errors_count1 == 0 and m.drop_rate_comm == 0 for _, m in run.messages("SYS_STATUS"))
    # ATTITUDE_TARGET carries the setpoint as a quaternion in MAVLink's FRD frame: the model's
    # theta_d = +10 deg (about y left: nose down) is a pitch of -10 deg
    late = [m for t, m in run.messages("ATTITUDE_TARGET") if t > run.step_time + 0.1]
    w, x, y, z = late[-1].q
    assert 2 * math.asin(y) == pytest.approx(math.radians(-10.0), abs=1e-3)
    # DEBUG_VECT U234 / U1 are the law's command: U1 = the hover thrust the host asked for
    q = run.flight.params
    assert run.named("U1")[-1][1] == pytest.approx(q["m"] * q["g"], rel=1e-3)


def test_loop_budget_per_part_is_reported(runs):
    run = runs("bench-roll-step")
    parts = {n: run.named(n)[-1][1] for n in ("c_imu", "c_est", "c_law", "c_mix", "c_tlm", "c_loop")}
    period = 16e6 / RATE_HZ
    assert all(v > 0 for v in parts.values()), parts
    # the 14-byte burst (17 x 9 bits at 400 kHz = 6100 cycles on the wire) runs on TWI interrupts
    # started ahead of the tick: the tick only takes the sample (the polled read took ~5200)
    assert parts["c_imu"] < 1500
    assert parts["c_loop"] < 0.9 * period                  # what the start-up check promised
    # per tick one burst and the WHO_AM_I read chained to it (every 2 ms: every tick at 250 Hz),
    # from the first tick on (the boot text goes out as the loop timer starts)
    t_first = next(t for t, m in run.messages("STATUSTEXT"))
    ticks = (float(run.harness_stats["t_us"]) * 1e-6 - t_first) * RATE_HZ
    assert int(run.harness_stats["mpu_bursts"]) == pytest.approx(2 * ticks, rel=0.02)
    assert parts["c_loop"] >= max(parts["c_imu"], parts["c_law"])


def test_hover_flight_holds_attitude(fw):
    """Free flight (translation free, ground at z = 0): take off by hand, then hover thrust with
    attitude hold only, as the board has no position sensor. Vertical speed settles and the
    attitude stays near level; horizontal drift is not controlled (and not asserted)."""
    from quadgen.pil.driver import run_pil
    run = run_pil("smc", "float", "hover", duration=6.5, fw=fw)   # boot 0.83 s, calibration, spool-up, then ~3 s flown
    f = run.flight
    t_disarm = [t for t, e in run.events if e == "disarm command"][0]
    end = (f.t > t_disarm - 0.5) & (f.t < t_disarm)
    assert f.state[end, 2].min() > 0.1                              # airborne
    assert np.abs(f.state[end, 5]).max() < 0.1                      # vertical speed settled
    airborne = (f.state[:, 2] > 0.0) & (f.t < t_disarm)
    assert np.degrees(np.abs(f.state[airborne, 6:8])).max() < 3.0    # attitude held
    assert run.named("ovr")[-1][1] == 0.0
