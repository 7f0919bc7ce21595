"""The one firmware build (quadgen.codegen.build.firmware): the default loop rate follows the
firmware mode wherever the mode comes from (the config, --mode), the same function serves build,
flash and PIL, and the PIL path gates a law that does not fly as the build does."""
from __future__ import annotations

import re

import pytest

from quadgen.codegen.build.firmware import build_firmware
from quadgen.errors import GateError
from quadgen.codegen.build.platform import FIRMWARE_RATE_HZ, FLIGHT_RATE_HZ, default_rate



def _quad_section() -> str:
    """The bundled OS4 frame's [quad] (a user file must give a complete one)."""
    import tomllib
    from importlib import resources
    quad = tomllib.loads((resources.files("quadgen.data") / "os4.toml").read_text())["quad"]
    return "[quad]\n" + "".join(f"{k} = {v!r}\n" for k, v in quad.items())


QUAD = _quad_section()


def _rate_macro(fw) -> float:
    text = (fw.sketch / "qg_params.h").read_text()
    return float(re.search(r"#define QG_CTRL_RATE_HZ (\d+)UL", text).group(1))


def test_default_rate_is_decided_by_mode_and_numeric():
    assert default_rate("bench", "float") == default_rate("bench", "fixed") == FIRMWARE_RATE_HZ
    assert default_rate("flight", "fixed") == FLIGHT_RATE_HZ["fixed"]
    assert default_rate("flight", "float") == FLIGHT_RATE_HZ["float"]


def test_a_flight_mode_config_gets_the_flight_rate(tmp_path, numeric="float"):
    # the mode from the config file alone (no mode argument): the rate built in is the flight rate
    # (float: the fixed back end's analysis of a new config takes ~40 s; the mode test covers fixed)
    cfg = tmp_path / "flight.toml"
    cfg.write_text(QUAD + '[firmware]\nmode = "flight"\n')
    fw = build_firmware("smc", numeric, str(cfg), out=tmp_path / "fw", gate=False, compile=False)
    assert fw.mode == "flight" and fw.rate_hz == FLIGHT_RATE_HZ[numeric]
    assert _rate_macro(fw) == FLIGHT_RATE_HZ[numeric]
    assert fw.elf is None and fw.hex is None


def test_mode_argument_overrides_the_config_and_an_explicit_rate_wins(tmp_path):
    fw = build_firmware("smc", "fixed", out=tmp_path / "a", mode="flight", gate=False, compile=False)
    assert fw.rate_hz == FLIGHT_RATE_HZ["fixed"]
    fw = build_firmware("smc", "fixed", ctrl_rate=500.0, out=tmp_path / "b", mode="flight", gate=False,
                        compile=False)
    assert fw.rate_hz == 500.0 and _rate_macro(fw) == 500.0
    fw = build_firmware("smc", "fixed", out=tmp_path / "c", gate=False, compile=False)
    assert fw.mode == "bench" and fw.rate_hz == FIRMWARE_RATE_HZ


def test_the_pil_build_gates_like_the_build_command(tmp_path):
    from quadgen.pil import driver
    assert driver.build_firmware is build_firmware      # one function, not a copy
    cfg = tmp_path / "weak.toml"
    cfg.write_text(QUAD + "[gains.smc]\nz = [0.05, 0.05, 0.0]\n")
    with pytest.raises(GateError, match="does not fly the seed scenario"):
        driver.build_firmware("smc", "float", str(cfg), out=tmp_path / "fw", compile=False)
    assert not (tmp_path / "fw").exists()
