"""The IMU's mounting on the real firmware in simavr: the simulated chip's registers of a pose
from the MPU-6050 datasheet, a matching [imu] rotation flying the bench step, a flipped chip
refused before arming, a turned one (yaw) not detectable at rest."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pil_support import arm_after_boot, require_toolchain
from quadgen.codegen.build.platform import MOUNT_TEXT

pytestmark = pytest.mark.slow
G0 = 9.80665          # the datasheet's g (its sensitivities are per standard gravity)


def firmware(tmp_path_factory, rotation: str):
    from quadgen.codegen.model.params import default_config_path
    from quadgen.pil.driver import build_firmware
    require_toolchain()
    folder = tmp_path_factory.mktemp(f"fw_{rotation}")
    params = folder / "params.toml"
    params.write_text(re.sub(r'^rotation = "none"', f'rotation = "{rotation}"', default_config_path().read_text(),
                             count=1, flags=re.M))
    return build_firmware("smc", "float", str(params), 250.0, folder)


@pytest.fixture(scope="module")
def fw_none(tmp_path_factory):
    return firmware(tmp_path_factory, "none")


def test_chip_registers_of_a_pose_follow_the_datasheet(fw_none):
    """MPU-6050 datasheet (PS-MPU-6000A, 6.1-6.2): accelerometer 4,096 LSB/g at AFS_SEL = 2
    (+-8 g), gyro 32.8 LSB/(deg/s) at FS_SEL = 2 (+-1000 deg/s); X and Y in the package's plane,
    Z out of its top, right-handed; the accelerometer reads +1 g on an axis pointing up. The chip
    mounted yaw_90 (turned 90 degrees clockwise seen from above): its X axis points to the right
    of the frame, its Y axis to the front. Frame nose down by 20 degrees: the up direction, in the
    frame's axes, leans back (forward component -sin 20) and the right axis stays level."""
    from quadgen.pil.driver import Board
    board = Board(fw_none, bench=True, imu_mount="yaw_90", gyro_noise=0.0, acc_noise=0.0,
                  gyro_bias=(0, 0, 0), acc_bias=(0, 0, 0))
    try:
        # the firmware sets the ranges once the stock bootloader (0.83 s) has started it
        assert board.run_for(1.5, until=lambda b: b.harness.stats()["accel_cfg"] == "10")
        assert board.harness.stats()["gyro_cfg"] == "10"
        g, pitch = board.quad["g"], math.radians(20.0)
        board.xp[7] = pitch                                  # the model's theta > 0: nose down
        board.run_for(0.1)                                   # the chip's 98 Hz filter settles
        ax, ay, az, _, _, _, _ = board.harness.registers()
        up = g / G0 * 4096                                   # 1 g of the plant's gravity, in LSB
        assert ax == pytest.approx(0.0, abs=2)                   # chip X = frame right: level
        assert ay == pytest.approx(-math.sin(pitch) * up, abs=2)  # chip Y = frame forward
        assert az == pytest.approx(math.cos(pitch) * up, abs=2)
        # a turn clockwise seen from above at 30 deg/s, level: about the chip's Z, negative
        # (right-handed about Z up); and a roll right side down at 20 deg/s: about the frame's
        # forward axis, the chip's Y, positive
        board.xp[7] = 0.0
        board.xp[11] = math.radians(-30.0)                   # yaw alone: roll and pitch stay 0
        board.run_for(0.05)
        assert board.harness.registers()[4:] == pytest.approx([0.0, 0.0, -30.0 * 32.8], abs=3)
        board.xp[6], board.xp[11], board.xp[9] = 0.0, 0.0, math.radians(20.0)   # roll alone
        board.run_for(0.05)
        assert board.harness.registers()[4:] == pytest.approx([0.0, 20.0 * 32.8, 0.0], abs=3)
    finally:
        board.close()


@pytest.mark.parametrize("rotation", ["yaw_180", "roll_180_yaw_45", "roll_90", "pitch_270"])
def test_matching_rotation_flies_the_bench_step(tmp_path_factory, rotation):
    from quadgen.pil.driver import run_pil
    fw = firmware(tmp_path_factory, rotation)
    run = run_pil("smc", "float", "bench-pitch-step", duration=6.5, fw=fw, imu_mount=rotation)
    f = run.flight
    after = f.t >= run.step_time + 1.5
    assert np.degrees(f.state[after, 7]).mean() == pytest.approx(10.0, abs=0.8)
    assert np.degrees(np.abs(f.state[f.t >= run.step_time, 6])).max() < 1.5


def test_chip_upside_down_is_refused_before_arming(fw_none):
    """Firmware for a chip mounted "none", the chip upside down (roll_180): it never calibrates,
    says why, and does not arm."""
    from quadgen.pil.driver import Board
    board = Board(fw_none, bench=True, imu_mount="roll_180")
    try:
        texts = arm_after_boot(board)
        assert MOUNT_TEXT in texts and not any("calibrated" in s for s in texts)
        assert not board.armed() and all(us == pytest.approx(1000.0, abs=0.01) for us in board.pwm.us)
    finally:
        board.close()


def test_chip_turned_in_yaw_is_not_detectable_at_rest(fw_none):
    """A yaw-only mismatch reads level at rest: the board arms (docs/hardware.md: check it with
    quadgen imu-check before the first flight), then its roll and pitch are swapped or reversed
    and the rig tilts away: here the tilt failsafe disarms it within a second."""
    from quadgen.pil.driver import Board, PilError
    board = Board(fw_none, bench=True, imu_mount="yaw_180")
    try:
        try:
            board.boot_and_arm()              # may already tip over while the motors spool up
            board.send_setpoint(0.0, math.radians(5.0), 0.0, board.hover_thrust())
            board.run_for(1.0, until=lambda b: not b.armed())
        except PilError:
            pass
        texts = [s for _, s in board.texts()]
        assert "armed" in texts and "FAULT tilt limit" in texts[texts.index("armed"):]
        assert not board.armed()
    finally:
        board.close()
