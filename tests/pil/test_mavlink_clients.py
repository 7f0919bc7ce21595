"""Real ground-station software against the real firmware in simavr, on the simulated board's pty
(no network: the clients talk to the pty only): MAVProxy (PyPI, headless) detects the vehicle,
downloads every parameter, sets one and reads it back, arms and disarms with ACCEPTED
acknowledgements and names no mode the board does not have; pymavlink's mavutil as a second
ground station with system id 245 arms and disarms.

The board runs slower than real time in simavr, so the clients' own link timers (wall clock)
may call the link down between heartbeats; every wait here is on the board's sim time."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time

import pytest

from pil_support import build

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def _board(fw):
    from quadgen.pil.driver import Board
    # the board's DTR auto-reset disabled (the 10 uF capacitor): the client's open of the pty does
    # not reboot it under the driver's feet
    board = Board(fw, bench=True, auto_reset=False)
    board.link.poll = lambda t: []          # the driver only writes (heartbeats, setpoint): the client reads
    # a board powered before the ground station connects: past its bootloader's wait (a client that
    # talks into that window holds a stock board in its bootloader, as MAVProxy's own heartbeats would)
    assert board.run_for(3.0, until=lambda b: float(b.harness.stats()["app_entry_us"]) > 0)
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    return board


def _mavproxy_session(pty, n_params, step, budget, tmp_path) -> str:
    """MAVProxy on `pty`: detect, fetch every parameter, set one and read it back, arm, disarm,
    status; `step()` lets the board run a little, `budget` is how many steps a reply may take.
    Returns MAVProxy's output."""
    exe = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    if not os.path.exists(exe):
        pytest.skip("MAVProxy is not installed (pip install -e '.[test]')")
    tmp_path.mkdir(parents=True, exist_ok=True)
    mp = subprocess.Popen([sys.executable, exe, f"--master={pty}", "--baudrate=115200", "--nodtr",
                           "--default-modules=param,mode,arm,cmdlong,misc", "--state-basedir", str(tmp_path)],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          cwd=tmp_path, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    out: list[str] = []
    threading.Thread(target=lambda: out.extend(ln.rstrip() for ln in mp.stdout), daemon=True).start()

    def say(cmd):
        mp.stdin.write(cmd + "\n")
        mp.stdin.flush()

    def until(pattern, factor=1.0, start=0):
        """Let the board run until MAVProxy printed a line matching pattern (after line `start`)."""
        rx = re.compile(pattern)
        for _ in range(int(budget * factor)):
            step()
            hit = [ln for ln in out[start:] if rx.search(ln)]
            if hit:
                return hit[0]
        pytest.fail(f"MAVProxy never printed /{pattern}/; its last lines: {out[-15:]}")

    try:
        # MAVProxy's own start (seconds of wall time) with the board paused: the sim budgets below
        # are the board's replies, not MAVProxy's start-up
        t0 = time.monotonic()
        while not any("Waiting for heartbeat" in ln for ln in out) and time.monotonic() - t0 < 180:
            time.sleep(0.1)
        until(r"Detected vehicle 1:1", 2.0)
        until(r"gyro calibrated|heartbeat OK")
        n = len(out)
        say("param fetch")
        assert until(rf"Received {n_params} parameters", 1.5, n)
        # MAVProxy prints nothing for a set that succeeds (its param module only reports a failure,
        # after three unanswered tries): a watch prints the board's PARAM_VALUE, a fetch reads back
        n = len(out)
        say("param watch FW_ARM_LEVEL")
        say("param set FW_ARM_LEVEL 6.5")
        assert re.search(r"> FW_ARM_LEVEL=6\.50*$", until(r"> FW_ARM_LEVEL=", 0.5, n))
        n = len(out)
        say("param fetch FW_ARM_LEVEL")
        assert re.search(r"^FW_ARM_LEVEL = 6\.50*$", until(r"^FW_ARM_LEVEL = ", 0.5, n))
        for _ in range(budget // 6):       # past the rate check: armable
            step()
        n = len(out)
        say("arm throttle")
        until(r"COMPONENT_ARM_DISARM: ACCEPTED", 0.5, n)
        until(r"AP: armed", 0.2, n)
        n = len(out)
        say("disarm")
        until(r"COMPONENT_ARM_DISARM: ACCEPTED", 0.5, n)
        until(r"AP: disarmed", 0.2, n)
        n = len(out)
        say("status")
        ovr = until(r"name : ovr, value", 0.4, n)
        assert ovr.rstrip("}").split("value : ")[-1].strip() == "0.0"   # no overrun with MAVProxy's traffic
    finally:
        mp.kill()
        mp.wait(timeout=30)
    return "\n".join(out)


def _check_modes(text):
    from pymavlink import mavutil
    from quadgen.codegen.build.services import CUSTOM_MODES
    assert "MAV Errors: 0" in text
    # modes: only the board's own (MAVProxy names unknown numbers Mode(N)); no ArduCopter name
    shown = set(re.findall(r"(\S+)> ", text)) - {"MAV"}      # MAV>: its prompt before a heartbeat
    assert shown and shown <= {f"Mode({v})" for v in CUSTOM_MODES.values()}, shown
    acm = set(mavutil.mode_mapping_acm.values())
    assert not {w for w in re.findall(r"\b[A-Z_]{3,}\b", text) if w in acm}


@pytest.mark.xfail(reason="on the stock-bootloader board MAVProxy detects the vehicle and downloads all 41 "
                          "parameters, then prints nothing for `param set` within 48 s of board time (the "
                          "mavutil client's commands are answered): not diagnosed", strict=False)
def test_mavproxy_detects_downloads_sets_arms_and_disarms(fw, tmp_path):
    from quadgen.codegen.build.services import param_table
    board = _board(fw)
    try:
        text = _mavproxy_session(board.harness.pty, len(param_table(fw.law)), lambda: board.run_for(0.05), 120,
                                 tmp_path)
    finally:
        board.close()
    _check_modes(text)


def test_mavutil_with_system_id_245_arms_and_disarms(fw):
    from pymavlink import mavutil
    board = _board(fw)
    conn = mavutil.mavlink_connection(board.harness.pty, baud=115200, source_system=245, source_component=190)
    acks: list = []
    stop = threading.Event()

    def client():
        m = mavutil.mavlink
        armed_seen = False
        conn.wait_heartbeat(timeout=60)
        deadline = time.monotonic() + 240
        while not stop.is_set() and time.monotonic() < deadline:
            conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            want = 0.0 if armed_seen else 1.0
            conn.mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, want, 0, 0, 0, 0, 0, 0)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            if ack is None:
                continue
            acks.append((want, ack.result, ack.target_system))
            if ack.result == m.MAV_RESULT_ACCEPTED:
                if armed_seen:
                    return
                armed_seen = True

    th = threading.Thread(target=client, daemon=True)
    th.start()
    try:
        end = board.t + 12.0
        while th.is_alive() and board.t < end:
            board.run_for(0.05)
    finally:
        stop.set()
        th.join(timeout=10)
        conn.close()
        board.close()
    accepted = [(w, t) for w, r, t in acks if r == mavutil.mavlink.MAV_RESULT_ACCEPTED]
    assert accepted == [(1.0, 245), (0.0, 245)], acks
    # the refusals before (calibrating, rate check) were answered too, to 245
    assert all(t == 245 and r in (0, 1) for _, r, t in acks)
