"""Shared helpers of the PIL/firmware tests (test_pil_*.py, test_firmware_*.py).

Their firmware is built by the one build function with gate=False: these tests fly the firmware
itself in simavr; the gate (the law's seed flight in the simulator) is the build command's check,
tested in test_build_flies.py."""
from __future__ import annotations

import shutil

import pytest

from quadgen.pil.faults import outputs_off  # noqa: F401 (the tests import it from here)

from quadgen.codegen.build.platform import FIRMWARE_RATE_HZ as RATE_HZ  # the bench rate every law holds


def require_toolchain():
    for tool in ("avr-gcc", "gcc"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not installed")
    import os
    if not os.path.exists("/usr/include/simavr/sim_avr.h"):
        pytest.skip("libsimavr-dev not installed")


def build(tmp_path_factory, law="smc", numeric="float", rate=RATE_HZ, name=None):
    from quadgen.pil.driver import build_firmware
    require_toolchain()
    out = tmp_path_factory.mktemp(name or f"fw_{law}_{numeric}_{int(rate)}")
    return build_firmware(law, numeric, None, rate, out, gate=False)




def props_off_board(fw, **kw):
    """A disarmed board, props off (no thrust on the rig), past its gyro calibration: bring-up."""
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True, **kw)
    board.props = False
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    assert board.run_for(4.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))
    board.run_for(0.3)
    return board


def armed_board(fw, **kw):
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True, **kw)
    board.boot_and_arm()
    board.run_for(0.3)
    assert not outputs_off(board), board.pwm.us     # motors spin at hover thrust
    return board


def arm_after_boot(board, boot_s: float = 2.5) -> list[str]:
    """Boot with thrust at zero, ask to arm once, wait 0.3 s; the board's texts so far."""
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    board.run_for(boot_s)
    board.link.arm(True)
    board.run_for(0.3)
    return [s for _, s in board.texts()]


def cli_on_board(board, *args, seconds: float = 60.0, type_at=None):
    """`quadgen ARGS --port <the PIL board's pty>` as a user runs it, the board stepped (50 ms of
    board time at a go, at most `seconds`) until it exits: (exit code, stdout, stderr). The
    driver stops reading the pty (the command does). type_at = (when, predicate of the board):
    a line (Enter) typed on the command's stdin once predicate(board) holds, `when` s of board
    time later; otherwise its stdin is empty and open."""
    import os
    import subprocess
    import sys
    board.link.poll = lambda t: []
    cli = subprocess.Popen([sys.executable, "-m", "quadgen.cli", *args, "--port", board.harness.pty],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env=dict(os.environ, PYTHONUNBUFFERED="1"))
    t_end, typed_at = board.t + seconds, None
    try:
        while cli.poll() is None and board.t < t_end:
            board.run_for(0.05)
            if type_at is not None and typed_at is None and type_at[1](board):
                typed_at = board.t + type_at[0]
            if typed_at is not None and board.t >= typed_at:
                cli.stdin.write("\n")
                cli.stdin.flush()
                typed_at, type_at = None, None
        stdout, stderr = cli.communicate(timeout=30)
    finally:
        if cli.poll() is None:
            cli.kill()
    return cli.returncode, stdout, stderr
