"""The firmware's MAVLink inbound framer (firmware/arduino_mega/qg_mavframe.c) compiled for the host
and fed frames pymavlink packs (v1 and v2, signed, payloads with their trailing zeros trimmed),
byte by byte as the USART interrupt hands them over: every good frame of a message the board takes
comes out whole, in order, and nothing else does, whatever is corrupted, cut short or interleaved."""
from __future__ import annotations

import random

import pytest
from pymavlink.dialects.v10 import common as mav1
from pymavlink.dialects.v20 import common as mav2

from host_c import build, run
from quadgen.codegen.build.platform import generate_mavlink

MAIN = r"""
#include <stdio.h>
#include <string.h>
#include "qg_mavframe.h"
#include "qg_telemetry.h"
qg_tlm_t qg_tlm;
volatile uint8_t qg_rx_buf[QG_RX_RING];
volatile uint8_t qg_rx_head, qg_rx_tail;
uint8_t qg_rx_scan;
volatile uint8_t qg_rx_gap_at, qg_rx_gap;
void qg_tlm_handle(const mavlink_message_t *m, uint32_t now_ms)
{
    const mavlink_msg_entry_t *e = mavlink_get_msg_entry(m->msgid);
    unsigned i;
    (void)now_ms;
    printf("F %u %u %u %u ", (unsigned)m->msgid, m->seq, m->sysid, m->compid);
    for (i = 0; i < e->max_msg_len; i++)
        printf("%02x", (uint8_t)_MAV_PAYLOAD(m)[i]);
    printf("\n");
}
/* each line: the poll's batch (bytes framed per call), then a burst of bytes in hex that arrive
   back to back; a new line comes after a silence (the interrupt's gap mark) */
int main(void)
{
    unsigned batch, b, n = 0;
    qg_frame_reset();
    while (scanf("%u", &batch) == 1) {
        int first = 1;
        while (scanf("%2x", &b) == 1) {
            uint8_t next = (uint8_t)((qg_rx_head + 1) & (QG_RX_RING - 1));
            if (next == qg_rx_tail) { printf("overflow\n"); return 1; }
            if (first && n) { qg_rx_gap_at = qg_rx_head; qg_rx_gap = 1; }
            first = 0;
            qg_rx_buf[qg_rx_head] = (uint8_t)b;
            qg_rx_head = next;
            n++;
            /* the background frames a batch once that many bytes wait (rescans included) */
            while ((uint8_t)((qg_rx_head - qg_rx_scan) & (QG_RX_RING - 1)) >= batch)
                qg_tlm_poll_rx((uint8_t)batch, 0);
            if (getchar() != ' ') break;
        }
        while (qg_rx_scan != qg_rx_head)
            qg_tlm_poll_rx((uint8_t)batch, 0);
    }
    printf("C %u %u %u\n", qg_tlm.rx_frames_ok, qg_tlm.rx_frames_bad, qg_tlm.rx_frames_unknown);
    return 0;
}
"""


@pytest.fixture(scope="module")
def framer(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mavframe")
    generate_mavlink(tmp / "mav" / "mavlink")
    return build(tmp / "framer", ["qg_mavframe.c"], MAIN, {}, system=[tmp / "mav"])


def feed(exe, bursts: list[bytes], batch: int = 1):
    """(the frames handed over: (msgid, seq, sysid, compid, payload), (ok, bad, unknown))"""
    text = "".join(f"{batch} " + " ".join(f"{b:02x}" for b in burst) + "\n" for burst in bursts if burst)
    out = run(exe, text).splitlines()
    frames = [(int(a), int(b), int(c), int(d), bytes.fromhex(p)) for _, a, b, c, d, p in (ln.split() for ln in out[:-1])]
    return frames, tuple(int(v) for v in out[-1].split()[1:])


class Sender:
    """pymavlink's encoders, v1 and v2 (optionally signed), and what the board should hand over for
    each frame: the payload zero-filled to the message's full length."""

    def __init__(self, sysid=255, compid=190):
        self.v1 = mav1.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.v2 = mav2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.v2s = mav2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.v2s.signing.secret_key = bytes(range(32))
        self.v2s.signing.sign_outgoing = True
        self.sysid, self.compid = sysid, compid

    def frame(self, msg_v2, version=2, signed=False):
        """(the wire bytes, the expected hand-over)"""
        if version == 1:
            cls = getattr(mav1, type(msg_v2).__name__)
            msg = cls(*[getattr(msg_v2, f"_{f}_raw", getattr(msg_v2, f)) for f in cls.fieldnames])
            link = self.v1
        else:
            msg, link = msg_v2, self.v2s if signed else self.v2
        wire = msg.pack(link)
        v2 = version == 2
        seq, plen, start = wire[4 if v2 else 2], wire[1], 10 if v2 else 6
        payload = wire[start:start + plen] + bytes(type(msg_v2).unpacker.size - plen)
        return wire, (msg_v2.get_msgId(), seq, self.sysid, self.compid, payload)


def messages():
    """a few messages the board takes (one with a payload of trailing zeros, one long) and one it does not"""
    return [mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),
            mav2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
            mav2.MAVLink_set_attitude_target_message(12345, 1, 1, 7, [1.0, 0.0, 0.0, 0.0], 0.1, -0.2, 0.3, 0.55),
            mav2.MAVLink_statustext_message(6, b"hello from the host", 0, 0),
            mav2.MAVLink_att_pos_mocap_message(99, [0.9, 0.1, -0.1, 0.2], 1.0, 2.0, -3.0, [0.0] * 21)]


UNKNOWN = mav2.MAVLink_gps_raw_int_message(1, 3, 10, 20, 30, 40, 50, 60, 70, 8)   # not a message the board takes


def stream(sender, rng, n):
    """n frames, v1 and v2 mixed, some signed, with unknown-id frames among them: (frames, expected)"""
    frames, want = [], []
    for _ in range(n):
        kind = rng.random()
        if kind < 0.15:
            wire, _ = sender.frame(UNKNOWN, version=rng.choice([1, 2]))
            frames.append(wire)
            continue
        msg = rng.choice(messages())
        version = 1 if kind < 0.4 and msg.get_msgId() < 256 else 2
        wire, got = sender.frame(msg, version=version, signed=version == 2 and kind > 0.85)
        frames.append(wire)
        want.append(got)
    return frames, want


@pytest.mark.parametrize("batch", [1, 32])
def test_good_frames_come_out_whole_in_order(framer, batch):
    frames, want = stream(Sender(), random.Random(1), 60)
    got, (ok, bad, unknown) = feed(framer, [b"".join(frames)], batch)
    assert got == want and ok == len(want) and bad == 0
    assert unknown == len(frames) - len(want)                     # counted apart, not as corrupt


def corrupt(rng, wire: bytes) -> bytes:
    """one frame damaged as a line damages it: a bit of its checksum, its payload or its length
    flipped, or cut short (the next frame's bytes follow at once)"""
    how = rng.choice(["crc", "payload", "length", "cut"])
    b = bytearray(wire)
    v2 = b[0] == 0xFD
    plen, start = b[1], 10 if v2 else 6
    if how == "crc":
        b[start + plen + rng.randrange(2)] ^= 1 << rng.randrange(8)
    elif how == "payload" and plen:
        b[start + rng.randrange(plen)] ^= 1 << rng.randrange(8)
    elif how == "length":
        b[1] ^= 1 << rng.randrange(8)
    else:
        b = b[:rng.randrange(2, len(b) - 1)]
    return bytes(b)


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_corrupt_and_cut_frames_are_refused_and_cost_only_themselves(framer, seed):
    rng = random.Random(seed)
    sender = Sender()
    wires, want = [], []
    for _ in range(80):
        msg = rng.choice(messages())
        version = rng.choice([1, 2]) if msg.get_msgId() < 256 else 2
        wire, got = sender.frame(msg, version=version, signed=version == 2 and rng.random() < 0.2)
        if rng.random() < 0.3:
            wires.append(corrupt(rng, wire))
        else:
            wires.append(wire)
            want.append(got)
    got, (ok, bad, _) = feed(framer, [b"".join(wires)])
    assert got == want and ok == len(want) and bad >= 1


def test_a_frame_cut_by_a_silence_is_dropped_and_the_next_one_taken(framer):
    sender = Sender()
    first, _ = sender.frame(messages()[2])
    second, want = sender.frame(messages()[1])
    got, (ok, bad, _) = feed(framer, [first[:15], second])        # the line went quiet mid-frame
    assert got == [want] and ok == 1 and bad == 1


def test_garbage_between_frames_is_skipped(framer):
    rng = random.Random(5)
    sender = Sender()
    frames, want = stream(sender, rng, 30)
    noise = [bytes(rng.choice([0xFD, 0xFE, rng.randrange(256)]) for _ in range(rng.randrange(1, 12))) for _ in frames]
    got, (ok, _, _) = feed(framer, [b"".join(n + f for n, f in zip(noise, frames))])
    assert got == want and ok == len(want)
