"""Shared helpers of the host tests: frames made with the real pymavlink, and a pty peer that
speaks the firmware's telemetry contract (docs/telemetry.md).

The peer stands in for the board where a test needs seconds, not a simavr boot; the PIL
end-to-end tests (tests/host/test_host_e2e.py) use the real .elf.
"""
from __future__ import annotations

import math
import os
import select
import threading
import time
import tty
from contextlib import contextmanager

from pymavlink.dialects.v20 import common as mavlink

from quadgen.host.streamgen import encoder, pack, quat


class PtyPeer:
    """The board's end of a real pty: writes frames to the master, reads what the host sends.

    ``script(peer)`` runs in a thread; ``peer.received`` collects decoded host messages.
    """

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no CR/LF translation: a clean 8-bit line like a UART
        self.port = os.ttyname(self.slave)
        self.mav = encoder(1, 1)
        self.received: list = []
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.stop = threading.Event()
        self.armed = False

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            _, w, _ = select.select([], [self.master], [], 1.0)
            if not w:
                raise TimeoutError("pty peer: host is not reading")
            n = os.write(self.master, view)
            view = view[n:]

    def send(self, msg) -> None:
        self.write(pack(self.mav, msg))

    def poll(self, timeout: float = 0.0) -> list:
        r, _, _ = select.select([self.master], [], [], timeout)
        if not r:
            return []
        try:
            data = os.read(self.master, 4096)
        except OSError:
            return []
        msgs = [m for m in (self._parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        self.received.extend(msgs)
        return msgs

    def close(self) -> None:
        self.stop.set()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@contextmanager
def running(script):
    """start(**kw) -> a PtyPeer whose script(peer, **kw) runs in a thread; every peer started is
    stopped and closed at the end."""
    peers = []

    def start(**kw):
        p = PtyPeer()
        th = threading.Thread(target=script, args=(p,), kwargs=kw, daemon=True)
        th.start()
        peers.append((p, th))
        return p

    try:
        yield start
    finally:
        for p, th in peers:
            p.stop.set()
            th.join(5)
            p.close()


def bench_script(peer: PtyPeer, rate_hz: float = 50.0, duration: float = 30.0, boot_delay: float = 0.3,
                 tau: float = 0.08, refuse_arm: bool = False, failsafe_after: float | None = None,
                 boot_texts: tuple[str, ...] = ()) -> None:
    """A bench that behaves like the firmware's contract: heartbeat 1 Hz with the armed flag,
    ATTITUDE at rate_hz tracking the SET_ATTITUDE_TARGET setpoint with a first-order lag while
    armed, ATTITUDE_TARGET / SERVO_OUTPUT_RAW / U234 / U1 at half rate, loop_us at 5 Hz."""
    time.sleep(boot_delay)  # the DTR reset: nothing on the wire for a while
    phi = theta = 0.0
    phi_d = theta_d = psi_d = 0.0
    t0 = time.monotonic()
    k = 0
    next_hb = 0.0
    dt = 1.0 / rate_hz
    faults = 0
    thrust = 0.0
    t_armed = None
    peer.arm_log = []
    while not peer.stop.is_set() and time.monotonic() - t0 < duration:
        now = time.monotonic() - t0
        for m in peer.poll(0.0):
            if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                peer.arm_log.append((now, m.param1))
                want = m.param1 == 1.0
                if want and (refuse_arm or faults or thrust != 0.0):  # as the firmware: zero throttle to arm
                    peer.send(mavlink.MAVLink_command_ack_message(m.command, mavlink.MAV_RESULT_TEMPORARILY_REJECTED))
                    continue
                if want and not peer.armed:
                    t_armed = now
                peer.armed = want
                peer.send(mavlink.MAVLink_command_ack_message(m.command, 0))
            elif m.get_type() == "SET_ATTITUDE_TARGET":
                thrust = m.thrust
                w, x, y, z = m.q
                phi_d = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
                theta_d = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
                psi_d = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        if failsafe_after is not None and peer.armed and now - t_armed >= failsafe_after:
            peer.armed, faults = False, 16
            peer.send(mavlink.MAVLink_statustext_message(2, b"tilt limit: disarmed", 0, 0))
        if not peer.armed:
            phi_d = theta_d = 0.0
        a = dt / tau
        dphi, dtheta = a * (phi_d - phi) / dt, a * (theta_d - theta) / dt
        phi += a * (phi_d - phi)
        theta += a * (theta_d - theta)
        tb = int(now * 1000)
        try:
            if now >= next_hb:
                base = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if peer.armed else 0
                mode = 103 if faults else 100   # the firmware's custom modes: failsafe, bench
                peer.send(mavlink.MAVLink_heartbeat_message(2, 12, base | 1, mode, 4 if peer.armed else 3, 3))
                peer.send(mavlink.MAVLink_named_value_int_message(tb, b"faults", faults))
                if next_hb == 1.0:     # with the second heartbeat (the firmware's check says it ~1.3 s in)
                    for text in boot_texts:
                        peer.send(mavlink.MAVLink_statustext_message(6, text.encode(), 0, 0))
                next_hb += 1.0
            peer.send(mavlink.MAVLink_attitude_message(tb, phi, theta, 0.0, dphi, dtheta, 0.0))
            if k % 2 == 0:
                peer.send(mavlink.MAVLink_attitude_target_message(tb, 7, quat(phi_d, theta_d, psi_d), 0, 0, 0, 0.5))
                pw = 1000 if not peer.armed else 1400
                peer.send(mavlink.MAVLink_servo_output_raw_message(tb * 1000, 0, pw, pw + 1, pw + 2, pw + 3,
                                                                   0, 0, 0, 0))
                peer.send(mavlink.MAVLink_debug_vect_message(b"U234", tb * 1000, 0.1 * phi, 0.1 * theta, 0.0))
                peer.send(mavlink.MAVLink_named_value_float_message(tb, b"U1", 9.81 if peer.armed else 0.0))
            if k % 10 == 0:
                peer.send(mavlink.MAVLink_named_value_float_message(tb, b"loop_us", 812.0))
        except (OSError, TimeoutError):
            return
        k += 1
        time.sleep(max(0.0, t0 + (k * dt) - time.monotonic()))
