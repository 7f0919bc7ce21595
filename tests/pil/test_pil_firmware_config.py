"""[firmware] config keys reach the chip: the ESC pulse range and the host-heartbeat timeout of a
user's config file are what the real .elf does in simavr (not the platform's defaults)."""
import re

import pytest

from pil_support import RATE_HZ, armed_board, require_toolchain

pytestmark = pytest.mark.slow

ESC_US = (1100, 1900)
HEARTBEAT_MS = 500


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    from quadgen.codegen.model.params import default_config_path
    from quadgen.pil.driver import build_firmware
    require_toolchain()
    out = tmp_path_factory.mktemp("fw_config")
    quad = re.search(r"^\[quad\].*?(?=\n\[)", default_config_path().read_text(), re.S | re.M).group(0)
    params = out / "rig.toml"
    params.write_text(f"{quad}\n[firmware]\nesc_us = [{ESC_US[0]}, {ESC_US[1]}]\n"
                      f"heartbeat_timeout_ms = {HEARTBEAT_MS}\n")
    return build_firmware("smc", "float", str(params), RATE_HZ, out, gate=False)


def test_configured_esc_range_and_heartbeat_timeout_fly(fw):
    from quadgen.pil.faults import outputs_off
    header = (fw.sketch / "qg_params.h").read_text()
    assert f"#define QG_ESC_US_MIN {ESC_US[0]}" in header and f"#define QG_HEARTBEAT_TIMEOUT_MS {HEARTBEAT_MS}" in header
    board = armed_board(fw)
    try:
        # armed at hover: the pulse is where the configured linear map puts the hover w2
        q = board.quad
        hover_us = ESC_US[0] + (ESC_US[1] - ESC_US[0]) * q["m"] * q["g"] / (4 * q["b"] * q["omega_max"] ** 2)
        assert all(abs(us - hover_us) < 25.0 for us in board.pwm.us), (board.pwm.us, hover_us)
        board.send_heartbeats = False
        last_hb = board._next_hb - board.heartbeat_period
        assert board.run_for(1.2, until=outputs_off)
        since_last = board.t - last_hb
        assert HEARTBEAT_MS / 1e3 <= since_last <= HEARTBEAT_MS / 1e3 + board.heartbeat_period + 0.02
        assert all(us == pytest.approx(ESC_US[0], abs=0.01) for us in board.pwm.us)   # disarmed = min pulse
    finally:
        board.close()
