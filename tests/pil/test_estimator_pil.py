"""The bench pitch offset and its cause: the Board's simulated accelerometer bias tilts
the measured gravity, so the pitch settles (b_x cos theta + b_z sin theta) / g above the setpoint;
the board's calibration ([estimator] acc_offset) removes it."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pil_support import RATE_HZ, require_toolchain

pytestmark = pytest.mark.slow
BIAS = (0.05, -0.04, 0.08)   # m/s^2, the Board's default acc_bias
STEP = math.radians(10.0)


def _settled_pitch(fw) -> float:
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True, acc_bias=BIAS)
    try:
        board.boot_and_arm()
        board.run_for(0.5)
        t0 = board.t
        for _ in range(25):
            board.send_setpoint(0.0, STEP, 0.0, board.hover_thrust())
            board.run_for(0.1)
        rows = np.array(board.rows)
        return float(rows[rows[:, 0] > t0 + 1.5, 8].mean())
    finally:
        board.close()


def _tables_within_lpm_reach(elf):
    """The law's and the estimator's tables are read with lpm: all must end in the first 64 KB."""
    from quadgen.pil.driver import symbols
    ends = {sym: addr + size for sym, (addr, size) in symbols(elf).items() if "qg_lut" in sym and size}
    assert any(s.startswith("qg_lute") for s in ends) and any(s.startswith("qg_lutb") for s in ends)
    assert max(ends.values()) <= 0x10000, f"tables end at {max(ends.values()):#x}, beyond lpm's 64 KB"


def test_accelerometer_bias_explains_the_offset_and_acc_offset_removes_it(tmp_path):
    from quadgen.codegen.model.params import default_config_path
    from quadgen.pil.driver import build_firmware
    require_toolchain()
    g = 9.81
    predicted = (BIAS[0] * math.cos(STEP) + BIAS[2] * math.sin(STEP)) / g   # 0.0064 rad
    fw = build_firmware("smc", "fixed", None, RATE_HZ, tmp_path / "plain", gate=False)
    _tables_within_lpm_reach(fw.elf)
    plain = _settled_pitch(fw)
    cfg = tmp_path / "calibrated.toml"
    text = default_config_path().read_text()
    cfg.write_text(text.replace("acc_offset = [0.0, 0.0, 0.0]", f"acc_offset = {list(BIAS)}"))
    calibrated = _settled_pitch(build_firmware("smc", "fixed", str(cfg), RATE_HZ, tmp_path / "cal", gate=False))
    assert plain - STEP == pytest.approx(predicted, abs=math.radians(0.05))
    assert abs(calibrated - STEP) < math.radians(0.05)
