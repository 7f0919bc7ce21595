"""Real ground-station software against the real firmware in simavr, on the simulated board's pty
(no network: the clients talk to the pty only): MAVProxy (PyPI, headless) detects the vehicle,
downloads every parameter, sets one and reads it back, arms and disarms with ACCEPTED
acknowledgements and names no mode the board does not have, on a board in this process and on
`quadgen pil --serve`, while the board's own loop figures (overruns, longest tick) hold with
MAVProxy's traffic on the link; pymavlink's mavutil as a second ground station with system id 245
arms and disarms.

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
from conftest import sigint_default

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def _board(fw, capture):
    from quadgen.pil.driver import Board
    # the board's DTR auto-reset disabled (the 10 uF capacitor): the client's open of the pty does
    # not reboot it under the driver's feet
    board = Board(fw, bench=True, auto_reset=False, uart_capture=capture)
    board.link.poll = lambda t: []          # the driver only writes (heartbeats, setpoint): the client reads
    # a board powered before the ground station connects: past its bootloader's wait (a client that
    # talks into that window holds a stock board in its bootloader, as MAVProxy's own heartbeats would)
    assert board.run_for(3.0, until=lambda b: float(b.harness.stats()["app_entry_us"]) > 0)
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    return board


def _board_frames(capture, size=None):
    """The board's messages in its UART capture (every byte it sent; its first `size` bytes), the
    scan's statistics, the length read and where its last whole frame ends."""
    from quadgen.host.mavstream import scan_bytes
    data = capture.read_bytes()[:size]
    frames, stats = scan_bytes(data)
    return [f.msg for f in frames], stats, len(data), (frames[-1].offset + len(frames[-1].raw) if frames else 0)


def _session_span(msgs):
    """The session in the board's messages: from its first PARAM_VALUE to its last COMMAND_ACK."""
    kinds = [m.get_type() for m in msgs]
    return kinds.index("PARAM_VALUE"), len(kinds) - 1 - kinds[::-1].index("COMMAND_ACK")


def _named(msgs, name, a, b):
    return [m.value for m in msgs[a:b] if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == name]


def _mavproxy_session(pty, n_params, step, budget, tmp_path, capture) -> tuple[str, int]:
    """MAVProxy on `pty`: detect, fetch every parameter, set one and read it back, arm, disarm,
    then on until the board's capture holds its overrun count after the disarm and three of its
    longest-tick figures since the download; `step()` lets the board run a little, `budget` is how
    many steps a reply may take. Returns MAVProxy's output and the capture's length when MAVProxy
    stopped; its telemetry log is tmp_path/mav.tlog."""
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
        say("set flushlogs True")          # the log complete when the session ends
        until(r"Detected vehicle 1:1", 2.0)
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
        for _ in range(12):                # refused (TEMPORARILY_REJECTED) while it calibrates: again later
            n = len(out)
            say("arm throttle")
            if until(r"COMPONENT_ARM_DISARM: [A-Z_]+", 0.5, n).endswith(": ACCEPTED"):
                break
            for _ in range(budget // 12):
                step()
        else:
            pytest.fail(f"the board never accepted MAVProxy's arming; its last lines: {out[-15:]}")
        until(r"AP: armed", 0.2, n)
        n = len(out)
        say("disarm")
        until(r"COMPONENT_ARM_DISARM: ACCEPTED", 0.5, n)
        until(r"AP: disarmed", 0.2, n)
        n = len(out)
        say("status")
        until(r"MAV Errors: \d+", 0.4, n)
        for _ in range(budget):
            msgs = _board_frames(capture)[0]
            first, last = _session_span(msgs)
            if _named(msgs, "ovr", last, len(msgs)) and len(_named(msgs, "loop_us", first, len(msgs))) >= 3:
                break
            step()
    finally:
        size = capture.stat().st_size if capture.exists() else 0
        mp.kill()
        mp.wait(timeout=30)
    assert not [ln for ln in out if "Failed to set" in ln]
    return "\n".join(out), size


def _check_modes(text):
    from pymavlink import mavutil
    from quadgen.codegen.build.services import CUSTOM_MODES
    assert "MAV Errors: 0" in text
    # modes: only the board's own (MAVProxy names unknown numbers Mode(N)); no ArduCopter name
    # its prompt ("MAV>" before a heartbeat) may follow another line's text without a line break
    shown = set(re.findall(r"(Mode\(\d+\)|[A-Z][A-Z_]*)> ", text)) - {"MAV"}
    assert shown and shown <= {f"Mode({v})" for v in CUSTOM_MODES.values()}, shown
    acm = set(mavutil.mode_mapping_acm.values())
    assert not {w for w in re.findall(r"\b[A-Z_]{3,}\b", text) if w in acm}


def _check_link(tlog, capture, size, rate_hz):
    """Both sides of the set from their own records: MAVProxy's PARAM_SET (its .tlog) and the
    board's PARAM_VALUE (its UART capture up to `size`, MAVProxy's end); the board's own loop
    figures over the session: no overrun, the longest tick (each 200 ms) within the start-up
    check's budget."""
    from pymavlink import mavutil
    from quadgen.codegen.build.platform import platform_default
    log = mavutil.mavlink_connection(str(tlog))
    sets = []
    while (m := log.recv_match(type="PARAM_SET")) is not None:
        sets.append((m.get_srcSystem(), m.param_id, m.param_value))
    assert sets and set(sets) == {(255, "FW_ARM_LEVEL", 6.5)}
    msgs, stats, size, end = _board_frames(capture, size)
    # every byte in a good frame but a frame cut where MAVProxy stopped
    assert stats.drops == 0 and stats.skipped_bytes == size - end and stats.bad <= 1
    answers = [m.param_value for m in msgs if m.get_type() == "PARAM_VALUE" and m.param_id == "FW_ARM_LEVEL"]
    assert 6.5 in answers and answers[-1] == 6.5
    # ovr counts every overrun since the boot: one value after the session covers all of it
    first, last = _session_span(msgs)
    assert _named(msgs, "ovr", last, len(msgs)) and set(_named(msgs, "ovr", 0, len(msgs))) == {0.0}
    loop_us = _named(msgs, "loop_us", first, len(msgs))
    assert len(loop_us) >= 3
    assert max(loop_us) <= platform_default("QG_LOOP_BUDGET_PCT") / 100 * 1e6 / rate_hz


def test_mavproxy_detects_downloads_sets_arms_and_disarms(fw, tmp_path):
    from quadgen.codegen.build.services import param_table
    capture = tmp_path / "uart.raw"
    board = _board(fw, capture)
    try:
        text, size = _mavproxy_session(board.harness.pty, len(param_table(fw.law)), lambda: board.run_for(0.05), 120,
                                       tmp_path / "mavproxy", capture)
    finally:
        board.close()
    _check_modes(text)
    _check_link(tmp_path / "mavproxy" / "mav.tlog", capture, size, fw.rate_hz)


def test_mavproxy_against_quadgen_pil_serve(fw, tmp_path):
    """What a user runs: `quadgen pil --serve --no-auto-reset` (a board that booted before the
    station connects, docs/host.md), MAVProxy on its pty; the served board's own UART capture."""
    import signal
    from quadgen.codegen.build.services import param_table
    out = tmp_path / "serve"
    serve = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "pil", "--serve", "--law", fw.law.name,
                              "--numeric", "float", "--no-auto-reset", "--duration", "900", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=dict(os.environ, PYTHONUNBUFFERED="1"), preexec_fn=sigint_default)
    err: list[str] = []
    threading.Thread(target=lambda: err.extend(serve.stderr), daemon=True).start()
    try:
        pty = serve.stdout.readline().strip()
        assert pty.startswith("/dev/"), (pty, err)
        t0 = time.monotonic()
        while not any("application started" in ln for ln in err) and time.monotonic() - t0 < 120:
            time.sleep(0.1)
        assert any("application started" in ln for ln in err), err
        # the served board keeps the wall clock's pace at most: a reply may take 60 s of wall time
        capture = out / f"{fw.law.name}_float_serve.uart.raw"
        text, size = _mavproxy_session(pty, len(param_table(fw.law)), lambda: time.sleep(0.05), 1200,
                                       tmp_path / "mavproxy", capture)
        serve.send_signal(signal.SIGINT)
        facts_line = serve.stdout.read()
        assert serve.wait(timeout=120) == 0, err
    finally:
        if serve.poll() is None:
            serve.kill()
            serve.wait(timeout=30)
    assert "Ctrl-C" in facts_line
    _check_modes(text)
    rate = float(next(re.search(r", ([0-9.]+) Hz\)", ln).group(1) for ln in err if ln.startswith("PIL board (")))
    _check_link(tmp_path / "mavproxy" / "mav.tlog", capture, size, rate)


def test_mavutil_with_system_id_245_arms_and_disarms(fw, tmp_path):
    from pymavlink import mavutil
    board = _board(fw, tmp_path / "uart.raw")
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
