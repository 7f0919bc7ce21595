"""The X frame: loaded from a config, flown by every law on the chapter's seed to the same goal
(RMS < 5 cm per axis after 10 s, disturbances on), and refused by name when unknown."""
import re

import numpy as np
import pytest

from conftest import run_cli
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.sim.metrics import compute_metrics, goal_failures
from quadgen.codegen.model.params import default_config_path, load_config
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim import simulate
from quadgen.errors import ConfigError


def frame_config(tmp_path, frame: str) -> str:
    """os4.toml with [quad] frame set: a complete [quad], as a user's file must give."""
    text = default_config_path().read_text()
    path = tmp_path / f"os4_{frame}.toml"
    path.write_text(re.sub(r'^frame = "plus"', f'frame = "{frame}"', text, count=1, flags=re.M))
    return str(path)


@pytest.fixture(scope="module")
def x_config(tmp_path_factory):
    return load_config(frame_config(tmp_path_factory.mktemp("x"), "x"))


def test_the_default_frame_is_plus_and_x_loads(x_config):
    assert load_config().frame == "plus"
    assert x_config.frame == "x" and "frame" not in x_config.quad


@pytest.mark.parametrize("law_name", LAWS)
def test_x_frame_meets_the_seed_goal(x_config, law_name):
    flight = simulate(build_law(law_name, x_config), make_scenario("seed"))
    m = compute_metrics(flight)
    assert goal_failures(m) == []
    assert m["saturation_share"] < 0.01
    # the X mixer really flew: the rotors split unevenly across the diagonals while turning
    w = flight.rotor_speeds
    assert np.max(np.abs(w[:, 0] - w[:, 2])) > 1.0


def test_unknown_frame_is_refused_in_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(re.sub(r'^frame = "plus"', 'frame = "hexa"', default_config_path().read_text(), count=1,
                           flags=re.M))
    with pytest.raises(ConfigError, match=r"\[quad\] frame: unknown frame 'hexa'; choose one of 'plus', 'x'"):
        load_config(path)
    result = run_cli("sim", "--law", "smc", "--params", str(path), "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "unknown frame 'hexa'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_frame_command_draws_the_table(tmp_path):
    out = tmp_path / "x.png"
    result = run_cli("frame", "--params", frame_config(tmp_path, "x"), "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 20000
    lines = result.stdout.splitlines()
    assert lines[1:] == ["  motor 1: front-right  pin D5  clockwise", "  motor 2: back-right   pin D2  counter-clockwise",
                         "  motor 3: back-left    pin D3  clockwise", "  motor 4: front-left   pin D6  counter-clockwise"]


def test_frame_command_refuses_a_bad_config_and_writes_nothing(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(re.sub(r'^frame = "plus"', 'frame = "X"', default_config_path().read_text(), count=1, flags=re.M))
    result = run_cli("frame", "--params", str(path), "--out", str(tmp_path / "f.png"))
    assert result.returncode == 2 and "unknown frame 'X'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "f.png").exists()
