"""Bad input to the bring-up commands: one line, exit 2, the port never opened."""
from __future__ import annotations

import pytest

from conftest import run_cli

NO_PORT = "/dev/null-no-such-port"      # opening it would fail with a port error, not these


@pytest.mark.parametrize("args, message", [
    (["--motor", "0", "--throttle", "10"], "argument --motor: '0' is not a motor number in [1, 4]"),
    (["--motor", "5", "--throttle", "10"], "argument --motor: '5' is not a motor number in [1, 4]"),
    (["--motor", "1", "--throttle", "31"], "argument --throttle: '31' is not a throttle in percent in [0, 30]"),
    (["--motor", "1", "--throttle", "nan"], "argument --throttle: 'nan' is not a throttle in percent in [0, 30]"),
    (["--motor", "1", "--throttle", "10", "--seconds", "6"], "argument --seconds: '6' is not a time in seconds in (0, 5]"),
    (["--motor", "1", "--throttle", "10", "--seconds", "0"], "argument --seconds: '0' is not a time in seconds in (0, 5]"),
])
def test_motor_test_bounds_are_refused_by_the_parser(args, message):
    result = run_cli("motor-test", *args, "--props-off", "--port", NO_PORT)
    assert result.returncode == 2 and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr


def test_motor_test_without_props_off_is_refused_before_the_port():
    result = run_cli("motor-test", "--motor", "1", "--throttle", "10", "--port", NO_PORT)
    assert result.returncode == 2
    assert result.stderr.strip() == ("quadgen motor-test: error: a motor test spins a motor: take the propellers "
                                     "off and say so with --props-off")


def test_esc_calibrate_without_props_off_is_refused_before_the_port():
    result = run_cli("esc-calibrate", "--port", NO_PORT)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "take the propellers off and say so with --props-off" in result.stderr
