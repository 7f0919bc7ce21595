"""`quadgen param list|get|set|load`: bad input refused before the port opens, and the commands
against the real firmware in simavr (its pty, as a board's serial port)."""
from __future__ import annotations

import os
import re
import select
import subprocess
import sys
from importlib import resources

import pytest

from conftest import run_cli
from pil_support import build


@pytest.mark.parametrize("argv, what", [
    (["param", "get"], "usage: quadgen param get NAME"),
    (["param", "set", "FW_ARM_LEVEL"], "usage: quadgen param set NAME VALUE"),
    (["param", "set", "FW_ARM_LEVEL", "nan"], "VALUE must be finite"),
    (["param", "set", "FW_ARM_LEVEL", "six"], "VALUE must be a number"),
    (["param", "list", "extra"], "usage: quadgen param list"),
])
def test_bad_arguments_one_line_before_the_port(argv, what):
    p = run_cli(*argv, "--port", "/dev/null-no-such-port")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert what in p.stderr and "Traceback" not in p.stderr and "no-such-port" not in p.stderr


def test_load_refuses_a_bad_config_before_the_port(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[firmware]\narm_level_deg = 99\n")
    p = run_cli("param", "load", str(bad), "--port", "/dev/null-no-such-port")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "no-such-port" not in p.stderr


def _cli_against(board, *argv, sim_s=30.0):
    """Run `quadgen ARGV --port <the board's pty>` while the board steps; (returncode, stdout, stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "quadgen.cli", *argv, "--port", board.harness.pty,
                             "--wait", "120", "--timeout", "120"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    end = board.t + sim_s
    while proc.poll() is None and board.t < end:
        board.run_for(0.05)
    if proc.poll() is None:
        proc.kill()
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


@pytest.mark.slow
def test_param_commands_against_the_pil_board(tmp_path_factory, tmp_path):
    from quadgen.codegen.build.services import param_table
    from quadgen.pil.driver import Board
    fw = build(tmp_path_factory)
    board = Board(fw, bench=True, auto_reset=False)   # DTR reset off: each CLI run opens the pty
    board.link.poll = lambda t: []          # the driver only writes: quadgen param reads the pty
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    try:
        rc, out, err = _cli_against(board, "param", "list")
        assert rc == 0, err
        rows = [ln.split() for ln in out.splitlines()]
        table = param_table(fw.law)
        assert [r[0] for r in rows] == [p.name for p in table]
        assert [float(r[1]) for r in rows] == pytest.approx([p.value for p in table], rel=1e-5)
        rc, out, err = _cli_against(board, "param", "set", "FW_ARM_LEVEL", "6.5")
        assert rc == 0 and "FW_ARM_LEVEL = 6.5" in out, err
        rc, out, err = _cli_against(board, "param", "get", "FW_ARM_LEVEL")
        assert rc == 0 and out.strip() == "FW_ARM_LEVEL = 6.5"
        # refused on the board: the old value kept, the board's reason in one line, exit 2
        rc, out, err = _cli_against(board, "param", "set", "FW_TILT_LIMIT", "20")
        assert rc == 2 and "kept FW_TILT_LIMIT = 40" in err and "out of range" in err
        assert len(err.strip().splitlines()) == 1
        rc, out, err = _cli_against(board, "param", "set", "GAIN_PHI_0", "1")
        assert rc == 2 and "read-only" in err
        # a config's values for the writable ones
        text = (resources.files("quadgen") / "data" / "os4.toml").read_text()
        text = re.sub(r"(?m)^arm_level_deg = .*$", "arm_level_deg = 7.0", text)
        text = re.sub(r"(?m)^tilt_limit_deg = .*$", "tilt_limit_deg = 38.0", text)
        text = re.sub(r"(?m)^outer_rate_hz = .*$", "outer_rate_hz = 50", text)
        cfg = tmp_path / "rig.toml"
        cfg.write_text(text)
        rc, out, err = _cli_against(board, "param", "load", str(cfg), sim_s=60.0)
        assert rc == 0, err
        assert "set FW_ARM_LEVEL: 6.5 -> 7" in out and "set FW_TILT_LIMIT: 40 -> 38" in out
        assert "note: FW_OUTER_HZ: board 100, file 50 (compiled in" in out
        rc, out, err = _cli_against(board, "param", "get", "FW_TILT_LIMIT")
        assert out.strip() == "FW_TILT_LIMIT = 38"
    finally:
        board.close()
