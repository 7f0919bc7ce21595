"""`quadgen imu-check --pose` against the PIL board, the simulated board held in a physical pose.
Each pose is pinned by the chip's registers from the MPU-6050 datasheet (the accelerometer reads
+1 g on an axis pointing up; the gyro is right-handed about the package's axes), the chip mounted
"none" (X forward, Y left, Z up); the verdict's sign is MAVLink's (ATTITUDE in FRD body axes:
nose up positive pitch, right side down positive roll, clockwise from above positive yaw rate).
A chip mounted as the firmware expects passes each pose; one turned 90 degrees fails."""
from __future__ import annotations

import math

import pytest

from pil_support import build, cli_on_board, props_off_board

pytestmark = pytest.mark.slow
G0 = 9.80665
TILT, RATE = math.radians(25.0), math.radians(40.0)
# the plant's state of each physical pose (indices 6..11: phi, theta, psi and their rates), and
# the chip's registers the datasheet gives for it (accel at 4096 LSB/g, gyro 32.8 LSB/(deg/s)),
# within 3 % of the reading (the simulated chip's noise; a sign or axis error is 100 % or more)
POSES = {
    "nose-up": ({7: -TILT}, lambda r, up: r[0] == pytest.approx(math.sin(TILT) * up, abs=0.03 * up)),
    "right-down": ({6: TILT}, lambda r, up: r[1] == pytest.approx(math.sin(TILT) * up, abs=0.03 * up)),
    "yaw-cw": ({11: -RATE}, lambda r, up: r[6] == pytest.approx(-40.0 * 32.8, abs=0.03 * 40.0 * 32.8)),
}


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def hold(board, state):
    def step(b):
        for i in range(6, 12):
            if i != 8:
                b.xp[i] = state.get(i, 0.0)
    return step


def check(board, pose):
    state, registers = POSES[pose]
    board.on_step = hold(board, state)
    board.run_for(0.1)
    up = board.quad["g"] / G0 * 4096
    assert registers(board.harness.registers(), up), board.harness.registers()   # the pose, by the datasheet
    return cli_on_board(board, "imu-check", "--pose", pose, "--seconds", "10", "--no-reset", "--wait", "30")


@pytest.mark.long(1)      # one board, four runs of the command
def test_correct_mounting_passes_each_pose(fw):
    board = props_off_board(fw, auto_reset=False)
    try:
        for pose in POSES:
            rc, out, err = check(board, pose)
            assert rc == 0 and f"{pose}: PASS" in out, (pose, out, err)
            board.on_step = hold(board, {})
            board.run_for(1.5)
        # the live view, nose up: its pitch reads the pose's +25 degrees (the estimator settled)
        board.on_step = hold(board, POSES["nose-up"][0])
        board.run_for(2.0)
        rc, out, err = cli_on_board(board, "imu-check", "--seconds", "2", "--no-reset", "--wait", "30")
        rows = [r.split() for r in out.splitlines() if r.startswith("roll ")]
        assert rc == 0 and rows, (out, err)
        assert float(rows[-1][3]) == pytest.approx(25.0, abs=1.5) and abs(float(rows[-1][1])) < 1.5
    finally:
        board.close()


def test_chip_turned_90_degrees_fails_nose_up(fw):
    board = props_off_board(fw, auto_reset=False, imu_mount="yaw_90")
    try:
        state, _ = POSES["nose-up"]
        board.on_step = hold(board, state)
        rc, out, err = cli_on_board(board, "imu-check", "--pose", "nose-up", "--seconds", "10", "--no-reset",
                                    "--wait", "30")
        assert rc == 1 and "nose-up: FAIL: roll moved" in out, (out, err)
    finally:
        board.close()
