"""`quadgen telemetry` against a real pty fed with frames made by real pymavlink (no pyserial mocks)."""
from __future__ import annotations

import csv
import os
import random
import signal
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from quadgen.cli import main
from quadgen.host.runlog import COLUMNS
from host_peer import PtyPeer, pack, quat
from conftest import sigint_default

N_ATT = 150  # ATTITUDE frames the scripted board sends (50 Hz -> 3 s)


def scripted_board(peer: PtyPeer, n_att=N_ATT, rate=50.0, junk=True, boot_garbage=True, seed=0,
                   start_delay=0.0):
    """Reset garbage, then heartbeat + N ATTITUDE frames with roll = i * 1e-3 (so a lost row is
    visible), the other messages at half rate with values derived from i."""
    rng = random.Random(seed)
    mav = peer.mav
    # a running board's HEARTBEAT every 0.1 s until the host answers with its own (it speaks only
    # once it has heard the board; pyserial flushes the input on open, so this is what it sees first)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not peer.stop.is_set() and not peer.poll(0.1):
        try:
            peer.send(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
        except (OSError, TimeoutError):
            return
    time.sleep(start_delay)
    try:
        if boot_garbage:  # what the bootloader / a reset leaves on the wire
            peer.write(bytes(rng.randrange(256) for _ in range(300)))
        # the firmware's first words come before its first heartbeat
        peer.write(pack(mav, mavlink.MAVLink_statustext_message(6, b"quadgen smc boot", 0, 0)))
        for i in range(n_att):
            if peer.stop.is_set():
                return
            out = bytearray()
            if i % int(rate) == 0:
                out += pack(mav, mavlink.MAVLink_heartbeat_message(2, 12, (128 if i >= 50 else 0) | 1,
                                                                   103 if i >= 100 else 100, 4, 3))
                out += pack(mav, mavlink.MAVLink_named_value_int_message(i * 20, b"faults", 16 if i >= 100 else 0))
            if i % 2 == 0:
                out += pack(mav, mavlink.MAVLink_attitude_target_message(i * 20, 7, quat(0.0, 0.1, 0.0), 0, 0, 0, 0.5))
                out += pack(mav, mavlink.MAVLink_servo_output_raw_message(i, 0, 1000 + i, 1100 + i, 1200 + i, 1300 + i,
                                                                          0, 0, 0, 0))
                out += pack(mav, mavlink.MAVLink_debug_vect_message(b"U234", i, 0.5 * i, -0.5 * i, 0.25))
                out += pack(mav, mavlink.MAVLink_named_value_float_message(i * 20, b"U1", 9.0 + i))
            if i % 10 == 0:
                out += pack(mav, mavlink.MAVLink_named_value_float_message(i * 20, b"loop_us", 800.0 + i))
            out += pack(mav, mavlink.MAVLink_attitude_message(i * 20, i * 1e-3, -i * 1e-3, 0.0, 0.1, 0.2, 0.3))
            if junk and i % 7 == 3:  # corruption between frames: random bytes, a truncated frame, a foreign system
                out += bytes([0xFD, rng.randrange(256)]) + bytes(rng.randrange(256) for _ in range(rng.randrange(20)))
                other = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
                out += pack(other, mavlink.MAVLink_attitude_message(0, 5.0, 5.0, 5.0, 0, 0, 0))
            peer.write(bytes(out))
            time.sleep(1.0 / rate)
    except (OSError, TimeoutError):
        return


def start_when_listening(proc, peer, **kw):
    """Start the scripted board once the recorder has the port open (it prints "listening"):
    pyserial flushes the input on open, as a real board's DTR reset would lose it anyway."""
    import select as sel
    r, _, _ = sel.select([proc.stderr], [], [], 30)
    line = proc.stderr.readline() if r else ""
    assert "listening on" in line, line
    proc.first_line = line
    return run_board(peer, start_delay=0.05, **kw)


def read_csv(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        rows = list(r)
        return r.fieldnames, rows


@pytest.fixture
def peer():
    p = PtyPeer()
    yield p
    p.close()


def run_board(peer, **kw):
    th = threading.Thread(target=scripted_board, args=(peer,), kwargs=kw, daemon=True)
    th.start()
    return th


def test_records_every_attitude_frame_through_corruption(peer, tmp_path, capsys):
    th = run_board(peer)
    out = tmp_path / "run.csv"
    rc = main(["telemetry", "--port", peer.port, "--duration", "4.5", "--out", str(out), "--wait", "5"])
    th.join(5)
    assert rc == 0
    cols, rows = read_csv(out)
    assert cols == COLUMNS
    for c in ["t", "phi", "theta", "psi", "dphi", "dtheta", "dpsi", "U1", "U2", "U3", "U4",
              "phi_d", "theta_d", "psi_d", "pwm1", "pwm2", "pwm3", "pwm4", "loop_us", "armed", "faults"]:
        assert c in cols
    # every ATTITUDE frame after the first heartbeat: roll = i * 1e-3 for i = 0..N-1, none lost
    idx = [round(float(r["phi"]) * 1000) for r in rows]
    assert idx == list(range(N_ATT))
    assert all(float(r["psi"]) == 0.0 for r in rows)  # the foreign system's 5.0 never mixed in
    assert float(rows[10]["t"]) == pytest.approx(0.2)
    last = rows[-1]
    i = N_ATT - 1
    # latest values held: the half-rate messages were last sent at i - 1 (even)
    assert float(last["pwm1"]) == 1000 + i - 1 and float(last["pwm4"]) == 1300 + i - 1
    assert float(last["U2"]) == pytest.approx(0.5 * (i - 1)) and float(last["U4"]) == 0.25
    assert float(last["U1"]) == pytest.approx(9.0 + i - 1)
    # ATTITUDE_TARGET's MAVLink pitch 0.1 (nose up, FRD) is the model's theta -0.1 (y left, z up)
    assert float(last["theta_d"]) == pytest.approx(-0.1, abs=1e-6)
    assert float(last["loop_us"]) == 800.0 + 140
    assert last["armed"] == "1" and last["faults"] == "16" and last["fault_tilt"] == "1"
    assert rows[20]["armed"] == "0"
    summary = capsys.readouterr().out
    assert "150 rows" in summary and " 0 drops" in summary
    crc = int(summary.split(" CRC errors")[0].rsplit(" ", 1)[1])
    assert crc > 0  # the injected junk was seen and counted
    assert not list(tmp_path.glob("*.part"))

    # the .tlog opens in pymavlink's standard reader and holds exactly our frames
    tlog = out.with_suffix(".tlog")
    conn = mavutil.mavlink_connection(str(tlog))
    types = []
    while True:
        m = conn.recv_match()
        if m is None:
            break
        types.append((m.get_type(), m.get_srcSystem()))
    assert sum(1 for t, _ in types if t == "ATTITUDE") == N_ATT
    assert all(s == 1 for _, s in types)
    # every frame from the port's opening: the boot text too (after the running board's heartbeat
    # that the host waited for, before the first ATTITUDE)
    first_att = [t for t, _ in types].index("ATTITUDE")
    assert "STATUSTEXT" in [t for t, _ in types[:first_att]]
    import shutil
    dump = shutil.which("mavlogdump.py")
    if dump:  # pymavlink's command-line log tool reads it too
        p = subprocess.run([sys.executable, dump, "--types", "ATTITUDE", str(tlog)], capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 0 and sum("ATTITUDE {" in ln for ln in p.stdout.splitlines()) == N_ATT
        # stamped with real dates (the host's clock at each frame's arrival)
        assert all(ln.startswith(time.strftime("%Y-")) for ln in p.stdout.splitlines() if "ATTITUDE {" in ln)

    # replaying the .tlog goes through the same path and gives the same rows
    out2 = tmp_path / "replay.csv"
    assert main(["telemetry", "--replay", str(tlog), "--out", str(out2)]) == 0
    _, rows2 = read_csv(out2)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "t_host"} for r in rs]  # noqa: E731
    assert strip(rows2) == strip(rows)
    t_host = [float(r["t_host"]) for r in rows2]
    assert all(b >= a for a, b in zip(t_host, t_host[1:])) and abs(t_host[0] - time.time()) < 60


def test_replay_raw_capture_with_corruption(tmp_path, capsys):
    # a raw byte capture "as it came off the wire", made here with pymavlink + corruption
    rng = random.Random(11)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    data = bytearray(bytes(rng.randrange(256) for _ in range(500)))
    for i in range(400):
        data += pack(mav, mavlink.MAVLink_attitude_message(i * 20, i * 1e-3, 0, 0, 0, 0, 0))
        if rng.random() < 0.3:
            good = pack(mavlink.MAVLink(None, srcSystem=1), mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
            data += good[: rng.randrange(1, len(good))]
    cap = tmp_path / "capture.bin"
    cap.write_bytes(bytes(data))
    out = tmp_path / "r.csv"
    assert main(["telemetry", "--replay", str(cap), "--out", str(out)]) == 0
    _, rows = read_csv(out)
    assert [round(float(r["phi"]) * 1000) for r in rows] == list(range(400))
    assert (tmp_path / "r.tlog").exists()


def test_ctrl_c_ends_cleanly_with_valid_files(peer, tmp_path):
    out = tmp_path / "run.csv"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "telemetry", "--port", peer.port,
                             "--out", str(out), "--wait", "5"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, preexec_fn=sigint_default)
    th = start_when_listening(proc, peer, n_att=2000, junk=False)
    try:
        # the .part file is flushed while recording (at least once a second)
        deadline = time.monotonic() + 15
        part = tmp_path / "run.csv.part"
        while time.monotonic() < deadline:
            if part.exists() and len(part.read_text().splitlines()) > 40:
                break
            time.sleep(0.1)
        assert part.exists() and len(part.read_text().splitlines()) > 40
        proc.send_signal(signal.SIGINT)
        so, se = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        peer.stop.set()
        th.join(5)
    se = proc.first_line + se
    assert proc.returncode == 0, se
    assert "Ctrl-C" in so and "Traceback" not in se
    _, rows = read_csv(out)
    idx = [round(float(r["phi"]) * 1000) for r in rows]
    assert len(idx) > 40 and idx == list(range(len(idx)))
    assert not part.exists()
    conn = mavutil.mavlink_connection(str(out.with_suffix(".tlog")))
    n = 0
    while conn.recv_match(type="ATTITUDE") is not None:
        n += 1
    assert n == len(rows)


def _cli(args, timeout=30):
    p = subprocess.run([sys.executable, "-m", "quadgen.cli", *args], capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def test_no_heartbeat_is_one_line_error_and_no_file(peer, tmp_path):
    out = tmp_path / "run.csv"
    t0 = time.monotonic()
    rc, so, se = _cli(["telemetry", "--port", peer.port, "--out", str(out), "--wait", "1"])
    assert rc == 2 and time.monotonic() - t0 < 20
    assert se.strip().count("\n") == 1  # the "listening" line + one error line
    assert "no HEARTBEAT from system 1" in se and "Traceback" not in se
    assert not list(tmp_path.iterdir())


def test_missing_port_and_busy_port(peer, tmp_path):
    rc, _, se = _cli(["telemetry", "--port", str(tmp_path / "ttyNOPE"), "--out", str(tmp_path / "a.csv")])
    assert rc == 2 and "does not exist" in se and "Traceback" not in se and len(se.strip().splitlines()) == 1
    import serial
    holder = serial.Serial(peer.port, 115200, exclusive=True)
    try:
        rc, _, se = _cli(["telemetry", "--port", peer.port, "--out", str(tmp_path / "a.csv"), "--wait", "1"])
    finally:
        holder.close()
    assert rc == 2 and "is busy" in se and "another program" in se
    assert not list(tmp_path.iterdir())


def test_replay_errors(tmp_path):
    rc, _, se = _cli(["telemetry", "--replay", str(tmp_path / "none.tlog"), "--out", str(tmp_path / "x.csv")])
    assert rc == 2 and "cannot read replay file" in se and len(se.strip().splitlines()) == 1
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(random.Random(1).randrange(256) for _ in range(5000)))
    rc, _, se = _cli(["telemetry", "--replay", str(junk), "--out", str(tmp_path / "x.csv")])
    assert rc == 2 and "no MAVLink frames of system 1" in se
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk.bin"]  # nothing half-written


def test_live_progress_line_on_a_terminal(peer, tmp_path):
    """stderr on a (real) terminal: one line rewritten in place with fps, CRC errors and drops."""
    import pty as ptymod
    th = run_board(peer)
    m, s = ptymod.openpty()
    out = tmp_path / "run.csv"
    proc = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "telemetry", "--port", peer.port, "--duration", "3",
                             "--out", str(out), "--wait", "5"], stdout=subprocess.PIPE, stderr=s)
    os.close(s)
    buf = b""
    deadline = time.monotonic() + 30
    import select as sel
    while time.monotonic() < deadline:
        r, _, _ = sel.select([m], [], [], 0.5)
        if r:
            try:
                chunk = os.read(m, 4096)
            except OSError:
                break
            if not chunk:
                break
            buf += chunk
        elif proc.poll() is not None:
            break
    proc.wait(10)
    os.close(m)
    th.join(5)
    text = buf.decode(errors="replace")
    updates = [u for u in text.split("\r") if "frames/s" in u]
    assert len(updates) >= 4  # refreshed in place, about twice a second
    assert text.count("\n") <= 4  # not a log flood: "listening" line + the final newline
    last = updates[-1]
    fps = float(last.split("frames/s")[0].split()[-1])
    assert 50 < fps < 400  # ~50 ATTITUDE + ~75 other frames per second from the scripted board
    assert "CRC errors" in last and "drops 0" in last


def test_unplugged_cable_keeps_what_was_recorded(tmp_path):
    """The board's side of the pty goes away mid-run (the USB cable pulled): one error line, and
    run.csv holds every row up to then, renamed into place."""
    peer = PtyPeer()
    out = tmp_path / "run.csv"
    proc = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "telemetry", "--port", peer.port,
                             "--out", str(out), "--wait", "5"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    th = start_when_listening(proc, peer, n_att=2000, junk=False)
    try:
        part = tmp_path / "run.csv.part"
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and not (part.exists() and len(part.read_text().splitlines()) > 60):
            time.sleep(0.1)
        peer.stop.set()
        th.join(5)
        peer.close()  # both ends of the board's side closed: the host's reads fail (EIO)
        so, se = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2, (so, se)
    err = [ln for ln in se.splitlines() if "error:" in ln]
    assert len(err) == 1 and "lost the port" in err[0] and "Traceback" not in se
    _, rows = read_csv(out)
    idx = [round(float(r["phi"]) * 1000) for r in rows]
    assert len(idx) > 60 and idx == list(range(len(idx)))
    assert not (tmp_path / "run.csv.part").exists()


def test_plot_live_follows_a_real_recording(peer, tmp_path):
    """`quadgen plot --live` beside a `quadgen telemetry` run: renders from run.csv.part while it
    records, and returns once run.csv is in place."""
    out = tmp_path / "run.csv"
    png = tmp_path / "live.png"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    rec = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "telemetry", "--port", peer.port, "--duration", "6",
                            "--out", str(out), "--wait", "5"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, env=env)
    th = start_when_listening(rec, peer)
    live = subprocess.Popen([sys.executable, "-m", "quadgen.cli", "plot", str(out), "--live", "--every", "0.5",
                             "--timeout", "60", "--out", str(png)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        rec.communicate(timeout=30)
        so, se = live.communicate(timeout=60)
    finally:
        for p in (rec, live):
            if p.poll() is None:
                p.kill()
        th.join(5)
    assert rec.returncode == 0 and live.returncode == 0, se
    n = int(so.split("(")[1].split(" renders")[0])
    assert n >= 2 and png.stat().st_size > 30_000
