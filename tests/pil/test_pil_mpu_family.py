"""The MPU family on the real firmware in simavr: each WHO_AM_I of the family is set up with
its own sequence and flies; an unknown one is named in a STATUSTEXT and never arms."""
from __future__ import annotations

import pytest

from pil_support import arm_after_boot, build, outputs_off
from quadgen.codegen.build.platform import WHO_UNKNOWN_TEXT

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


@pytest.mark.parametrize("who, family", [(0x68, "6050"), (0x72, "6050"), (0x70, "6500"), (0x71, "6500"),
                                         (0x73, "6500")])
def test_family_member_is_set_up_and_arms(fw, who, family):
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True, chip=who)
    try:
        board.boot_and_arm()
        board.run_for(0.5)
        assert board.armed() and board.faults() == 0 and not outputs_off(board)
        stats = board.harness.stats()
        assert (stats["config"], stats["gyro_cfg"], stats["accel_cfg"]) == ("02", "10", "10")
        # the 6500's accelerometer filter is its own register (92 Hz: code 2); the 6050 has none there
        assert stats["accel_cfg2"] == ("02" if family == "6500" else "00")
        # awake on the PLL: the 6050 powers up asleep (0x40), the 6500 on clock 1
        assert stats["pwr"] == "01"
    finally:
        board.close()


def test_unknown_whoami_is_named_and_refused(fw):
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True, chip=0x5A)
    try:
        texts = arm_after_boot(board)
        assert WHO_UNKNOWN_TEXT.format(0x5A) in texts
        assert not board.armed() and board.faults() & 4 and outputs_off(board)
    finally:
        board.close()
