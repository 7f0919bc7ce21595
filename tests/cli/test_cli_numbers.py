"""Every numeric option of every subcommand is checked by the parser: a bad number is one line on
stderr naming the option and its range, exit code 2, and nothing is built, opened or written."""
from __future__ import annotations

import argparse
import math

import pytest

from conftest import run_cli
from quadgen.cli import main, make_parser
from quadgen.commands._numbers import count, number


def subcommand_parsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in make_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_no_subcommand_takes_an_unchecked_number():
    # argparse's bare float accepts nan, inf and negative numbers, int accepts 0 and -1
    unchecked = [f"{name} {action.option_strings or action.dest}"
                 for name, parser in subcommand_parsers().items()
                 for action in parser._actions if action.type in (float, int)]
    assert unchecked == []


# (argv before the bad option, the option, the bad value): every numeric option of the commands
# that talk to a board or fly, with a port that would fail if it were ever opened
BAD = [
    (["telemetry", "--port", "/dev/null"], "--wait", "-1"),
    (["telemetry", "--port", "/dev/null"], "--wait", "nan"),
    (["telemetry", "--port", "/dev/null"], "--duration", "0"),
    (["telemetry", "--port", "/dev/null"], "--baud", "0"),
    (["experiment", "pitch-step", "--amplitude", "5", "--hold", "1", "--port", "/dev/null"], "--arm-timeout", "nan"),
    (["experiment", "pitch-step", "--amplitude", "5", "--hold", "1", "--port", "/dev/null"], "--wait", "-2"),
    (["experiment", "pitch-step", "--amplitude", "5", "--hold", "1", "--port", "/dev/null"], "--rate", "0"),
    (["experiment", "pitch-step", "--amplitude", "5", "--hold", "1", "--port", "/dev/null"], "--settle", "inf"),
    (["experiment", "pitch-step", "--amplitude", "5", "--hold", "1", "--port", "/dev/null"], "--repeat", "0"),
    (["experiment", "pitch-step", "--amplitude", "5", "--hold", "1", "--port", "/dev/null"], "--thrust", "1.5"),
    (["experiment", "pitch-step", "--hold", "1", "--port", "/dev/null"], "--amplitude", "90"),
    (["level", "--port", "/dev/null"], "--baud", "-5"),
    (["level", "--port", "/dev/null"], "--timeout", "0"),
    (["flash", "--law", "smc", "--dry-run", "--port", "/dev/null"], "--timeout", "-1"),
    (["flash", "--law", "smc", "--dry-run", "--port", "/dev/null"], "--baud", "12.5"),
    (["plot", "--live", "run.csv"], "--every", "-1"),
    (["plot", "--live", "run.csv"], "--timeout", "-1"),
    (["bench", "--sim"], "--repeats", "0"),
    (["bench", "--loop"], "--seconds", "0"),
    (["bench", "--robust"], "--runs", "-3"),
    (["pil", "--law", "smc"], "--amplitude", "nan"),
    (["pil", "--law", "smc", "--scenario", "seed"], "--duration", "4000"),
    (["pil", "--law", "smc"], "--ctrl-rate", "0"),
    (["pil", "--law", "smc"], "--ground-slope", "31"),
    (["pil", "--law", "smc", "--scenario", "hover"], "--ground-slope", "nan"),
    (["sil", "--law", "smc"], "--ctrl-rate", "99"),
    (["build", "--law", "smc"], "--ctrl-rate", "-100"),
    (["sim", "--law", "smc"], "--duration", "abc"),
    (["sil", "--law", "smc"], "--duration", "1e9"),
]


@pytest.mark.parametrize("argv, option, bad", BAD, ids=[f"{a[0]} {o} {b}" for a, o, b in BAD])
def test_a_bad_number_is_refused_by_the_parser(argv, option, bad, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, option, bad]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"quadgen {argv[0]}: error: argument {option}: '{bad}' is not ")
    assert "give one in that range" in err
    assert not any(tmp_path.iterdir())                          # nothing built or written


def test_a_scenario_longer_than_its_cap_is_refused_before_the_build(tmp_path, monkeypatch, capsys):
    """--duration reaches 3600 s for --serve; a scenario stops at its own cap, said in one line."""
    monkeypatch.chdir(tmp_path)
    assert main(["pil", "--law", "smc", "--scenario", "seed", "--duration", "200"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--duration 200: a scenario runs at most 120 simulated s" in err
    assert not any(tmp_path.iterdir())


def test_the_console_script_refuses_in_one_line_without_a_traceback(tmp_path):
    p = run_cli("level", "--port", "/dev/null", "--baud", "-5", cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr == ("quadgen level: error: argument --baud: '-5' is not a baud rate in [300, 2000000]: "
                        "give one in that range\n")


@pytest.mark.parametrize("text, expected", [("1e-9", 1e-9), ("3600", 3600.0), ("0.5", 0.5)])
def test_an_open_range_takes_its_top_and_anything_above_its_bottom(text, expected):
    assert number(0, 3600)(text) == expected


@pytest.mark.parametrize("text", ["0", "-0.0", "3600.001", "nan", "-inf", "inf", "", "1,5"])
def test_an_open_range_refuses_its_bottom_and_anything_outside(text):
    with pytest.raises(argparse.ArgumentTypeError, match=r"is not a number in \(0, 3600\]"):
        number(0, 3600)(text)


def test_a_closed_range_takes_its_bottom():
    assert number(0, 1, low_open=False)("0") == 0.0
    assert math.copysign(1.0, number(-1, 1, low_open=False)("-0.0")) == -1.0


@pytest.mark.parametrize("text", ["0", "1.5", "1001", "1e3"])
def test_a_count_is_a_whole_number_from_one(text):
    with pytest.raises(argparse.ArgumentTypeError, match=r"is not a count in \[1, 1000\]"):
        count(1000)(text)
    assert count(1000)("1000") == 1000
