"""MAVLink streams made with the real pymavlink, and corrupted on purpose.

The frames the firmware sends (docs/telemetry.md), packed exactly as pymavlink's MAVLink.send
does, and a stream builder that mixes intact frames of our system with random bytes, truncated
frames, flipped bits, lying length bytes and other systems' frames. The tests of the scanner and
`quadgen bench --robust` both use it.
"""
from __future__ import annotations

import math
import random

from pymavlink.dialects.v20 import common as mavlink

from quadgen.host.mavframe import quat_from_euler as quat  # noqa: F401 (Z-Y-X angles -> [w, x, y, z])


def encoder(sysid: int = 1, compid: int = 1) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def random_message(mav: mavlink.MAVLink, rng: random.Random):
    k = rng.randrange(7)
    t = rng.randrange(1 << 31)
    f = lambda: rng.uniform(-3, 3)  # noqa: E731
    if k == 0:
        return mavlink.MAVLink_heartbeat_message(2, 12, rng.choice([0, 128]), rng.randrange(512), 3, 3)
    if k == 1:
        return mavlink.MAVLink_attitude_message(t, f(), f(), f(), f(), f(), f())
    if k == 2:
        return mavlink.MAVLink_attitude_target_message(t, 7, quat(f(), f(), f()), 0, 0, 0, 0.5)
    if k == 3:
        return mavlink.MAVLink_servo_output_raw_message(t, 0, *[rng.randrange(1000, 2001) for _ in range(4)],
                                                        0, 0, 0, 0)
    if k == 4:
        return mavlink.MAVLink_debug_vect_message(b"U234", t, f(), f(), f())
    if k == 5:
        return mavlink.MAVLink_named_value_float_message(t, rng.choice([b"U1", b"loop_us", b"ovr"]), f())
    return mavlink.MAVLink_statustext_message(4, b"tilt limit", 0, 0)


def pack(mav: mavlink.MAVLink, msg, v1: bool = False) -> bytes:
    """Encode like MAVLink.send does (which also advances the sequence number)."""
    raw = bytes(msg.pack(mav, force_mavlink1=v1))
    mav.seq = (mav.seq + 1) % 256
    return raw


OURS = encoder(1, 1)
OTHER = encoder(42, 1)


def build_stream(seed: int, n: int, p_corrupt: float, v1_share: float = 0.2):
    """Returns (stream bytes, the intact frames of sysid 1 in order, number of foreign frames)."""
    rng = random.Random(seed)
    out, intact, foreign = bytearray(), [], 0
    for _ in range(n):
        if rng.random() < p_corrupt:
            kind = rng.randrange(4)
            good = pack(OURS, random_message(OURS, rng), v1=rng.random() < v1_share)
            if kind == 0:      # random bytes, markers likely among them
                junk = bytes(rng.choice([0xFD, 0xFE, rng.randrange(256)]) for _ in range(rng.randrange(1, 40)))
                out += junk
            elif kind == 1:    # truncated frame
                out += good[: rng.randrange(1, len(good))]
            elif kind == 2:    # flipped bit (anywhere but the marker)
                b = bytearray(good)
                i = rng.randrange(1, len(b))
                b[i] ^= 1 << rng.randrange(8)
                out += b
            else:              # a frame whose length byte claims far more than it has
                b = bytearray(good)
                b[1] = 255
                out += b[: rng.randrange(3, len(b) + 1)]
            continue
        if rng.random() < 0.15:
            out += pack(OTHER, random_message(OTHER, rng), v1=rng.random() < v1_share)
            foreign += 1
            continue
        f = pack(OURS, random_message(OURS, rng), v1=rng.random() < v1_share)
        out += f
        intact.append(f)
    return bytes(out), intact, foreign
