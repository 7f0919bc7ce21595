"""The main job's own output flies: the .elf that `quadgen build --law smc` writes (the one
`quadgen flash` would put on a board) boots in simavr, calibrates, arms on MAVLink and drives
its ESC outputs above idle. A sketch built without telemetry could never arm."""
import re
from pathlib import Path

import pytest

from conftest import run_cli

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("numeric", ["float", "fixed"])
def test_built_firmware_arms_in_simavr(tmp_path, config, numeric):
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.build.platform import FIRMWARE_RATE_HZ
    from quadgen.pil.driver import Board, BuiltFirmware

    result = run_cli("build", "--law", "smc", "--numeric", numeric, "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "MAVLink headers not generated" not in result.stdout + result.stderr
    elf = re.search(r"elf: (\S+)", result.stdout).group(1)
    hexfile = re.search(r"hex: (\S+)", result.stdout).group(1)
    sketch = tmp_path / f"qg_smc_{numeric}"
    assert (sketch / "mavlink" / "common" / "mavlink.h").exists()
    fw = BuiltFirmware(elf=Path(elf), hex=Path(hexfile), sketch=sketch, flash=0, ram=0,
                       law=build_law("smc", config, FIRMWARE_RATE_HZ))
    board = Board(fw, bench=True)
    try:
        board.boot_and_arm()
        board.run_for(0.3)
        assert board.armed()
        assert all(us > 1050.0 for us in board.pwm.us)  # spinning at hover thrust, not idle
        board.link.arm(False)
        assert board.run_for(0.2, until=lambda b: all(abs(us - 1000.0) < 0.01 for us in b.pwm.us))
    finally:
        board.close()
