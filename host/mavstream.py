"""A resynchronising MAVLink v1/v2 frame scanner in front of pymavlink.

pymavlink does the decoding and the CRC check (``MAVLink.decode``); this module only decides
where frames start. pymavlink's own ``robust_parsing`` mode, after a bad frame, skips the whole
length that the bad frame's (possibly corrupted) header claims, and so throws away intact frames
that happen to lie inside that span. Here a rejected candidate only consumes its start marker:
the search restarts at the byte after it, so every intact frame in the stream is found again.

A candidate frame is accepted only when pymavlink decodes it *and* verifies its CRC. pymavlink
returns ``MAVLink_unknown`` for a message id it does not know without checking any CRC, so such
candidates are rejected too (our firmware sends only common-dialect messages).

Frames from other MAVLink systems are decoded (so they are skipped as a whole and do not
desynchronise the search) but are counted and not handed to the caller unless asked for.
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

MARKER_V1 = 0xFE
MARKER_V2 = 0xFD
SIGNED = 0x01  # MAVLINK_IFLAG_SIGNED
_MARKERS = re.compile(b"[\xfd\xfe]")

OUR_SYSID = 1
HOST_SYSID = 255


@dataclass
class Frame:
    """One accepted frame: the decoded pymavlink message, its raw bytes, and where it was."""

    msg: object
    raw: bytes
    offset: int          # byte offset of the start marker in the whole stream
    stamp: float | None  # caller-supplied arrival time (seconds), or the .tlog timestamp

    @property
    def sysid(self) -> int:
        return self.msg.get_srcSystem()

    @property
    def compid(self) -> int:
        return self.msg.get_srcComponent()

    @property
    def seq(self) -> int:
        return self.msg.get_seq()


@dataclass
class ScanStats:
    bytes_in: int = 0
    frames: int = 0         # accepted frames of our system
    foreign: int = 0        # accepted frames of other systems (not returned)
    bad: int = 0            # rejected candidates (CRC / length / flags / unknown id)
    skipped_bytes: int = 0  # bytes that belonged to no accepted frame
    drops: int = 0          # sequence-number gaps in our system's frames
    by_type: dict = field(default_factory=dict)


def frame_length(header: bytes | bytearray) -> int | None:
    """Total length of the frame whose first bytes are ``header`` (needs 3 bytes), or None
    when the header is impossible (unknown incompat flags)."""
    if header[0] == MARKER_V2:
        incompat = header[2]
        if incompat & ~SIGNED:
            return None
        return 10 + header[1] + 2 + (13 if incompat & SIGNED else 0)
    return 6 + header[1] + 2


class MavScanner:
    """Feed bytes in any chunking; get back the accepted frames of ``sysid`` in stream order.

    ``sysid=None`` keeps every system. ``tlog=True`` reads pymavlink's .tlog layout: an 8-byte
    big-endian microsecond timestamp before each frame, which is taken as the frame's stamp and
    not searched for markers.
    """

    def __init__(self, sysid: int | None = OUR_SYSID, tlog: bool = False):
        self.sysid = sysid
        self.tlog = tlog
        self.stats = ScanStats()
        self._mav = mavlink.MAVLink(None, srcSystem=HOST_SYSID)
        self._buf = bytearray()
        self._base = 0     # stream offset of self._buf[0]
        self._i = 0        # search position in self._buf
        self._last_seq: dict[tuple[int, int], int] = {}
        self._tlog_skip = 8 if tlog else 0

    # -- public -----------------------------------------------------------------
    def feed(self, data: bytes | bytearray, stamp: float | None = None) -> list[Frame]:
        self.stats.bytes_in += len(data)
        self._buf.extend(data)
        out = self._scan(stamp, final=False)
        self._compact()
        return out

    def flush(self, stamp: float | None = None) -> list[Frame]:
        """End of stream: resolve candidates still waiting for bytes that will never come."""
        out = self._scan(stamp, final=True)
        self.stats.skipped_bytes += len(self._buf) - self._i
        self._base += len(self._buf)
        self._buf = bytearray()
        self._i = 0
        return out

    # -- internals -------------------------------------------------------------
    def _compact(self) -> None:
        # keep 8 bytes before the search position: a .tlog frame's timestamp precedes it
        cut = self._i - 8
        if cut > 4096:
            del self._buf[:cut]
            self._base += cut
            self._i -= cut

    def _scan(self, stamp, final: bool) -> list[Frame]:
        out: list[Frame] = []
        buf = self._buf
        while True:
            if self._tlog_skip:  # the timestamp of the next .tlog frame: not searched
                if len(buf) - self._i < 8:
                    if final:
                        self.stats.skipped_bytes += len(buf) - self._i
                        self._i = len(buf)
                    break
                self._i += 8
                self._tlog_skip = 0
            m = _MARKERS.search(buf, self._i)
            if m is None:
                self.stats.skipped_bytes += len(buf) - self._i
                self._i = len(buf)
                break
            start = m.start()
            self.stats.skipped_bytes += start - self._i
            self._i = start
            status, got = self._candidate(start, final)
            if status == "wait":
                break
            if status == "bad":
                self._reject(start)
                continue
            n, msg = got
            later = None if self.tlog else self._frame_in_crc(start, n, final)
            if later == "wait":
                break
            if later is not None:  # this one is a truncated frame that borrowed the next one's start
                self.stats.bad += 1
                self.stats.skipped_bytes += later - start
                self._i = later
                continue
            raw = bytes(buf[start : start + n])
            self._i = start + n
            if self.tlog:
                self._tlog_skip = 8
            frame_stamp = stamp
            if self.tlog and start >= 8:
                frame_stamp = struct.unpack_from(">Q", buf, start - 8)[0] * 1e-6
            f = Frame(msg, raw, self._base + start, frame_stamp)
            if self.sysid is not None and f.sysid != self.sysid:
                self.stats.foreign += 1
                continue
            self._count(f)
            out.append(f)
        return out

    def _candidate(self, start: int, final: bool):
        """Is there a frame at `start`? ("ok", (length, msg)), ("bad", None), or ("wait", None)
        when the bytes that would decide have not arrived yet."""
        buf = self._buf
        if len(buf) - start < 3:
            return ("bad" if final else "wait"), None
        n = frame_length(buf[start : start + 3])
        if n is None:
            return "bad", None
        if len(buf) - start < n:
            return ("bad" if final else "wait"), None
        msg = self._decode(bytes(buf[start : start + n]))
        return ("ok", (n, msg)) if msg is not None else ("bad", None)

    def _frame_in_crc(self, start: int, n: int, final: bool):
        """A frame cut short by one or two bytes can borrow the next frame's start marker (and
        length) as its CRC and pass by chance: 1 in 256 when one byte is borrowed, since that byte
        is always a marker. If a valid frame starts inside this frame's CRC, the later one is the
        likelier genuine (its own CRC passing by chance is 1 in 65,536): its offset, "wait", or None."""
        for p in (start + n - 2, start + n - 1):
            if self._buf[p] in (MARKER_V1, MARKER_V2):
                status, _ = self._candidate(p, final)
                if status != "bad":
                    return "wait" if status == "wait" else p
        return None

    def _reject(self, start: int) -> None:
        self.stats.bad += 1
        self.stats.skipped_bytes += 1
        self._i = start + 1

    def _decode(self, raw: bytes):
        # cheap plausibility first: a payload longer than the message's full wire size is not a
        # frame of that message (v2 may only truncate trailing zeros)
        if raw[0] == MARKER_V2:
            msgid = raw[7] | (raw[8] << 8) | (raw[9] << 16)
        else:
            msgid = raw[5]
        mt = mavlink.mavlink_map.get(msgid)
        if mt is None or raw[1] > mt.unpacker.size:
            return None
        try:
            msg = self._mav.decode(bytearray(raw))
        except (mavlink.MAVError, struct.error, ValueError, TypeError, IndexError):
            return None
        if isinstance(msg, mavlink.MAVLink_unknown) or msg.get_type() == "UNKNOWN":
            return None  # pymavlink checks no CRC for ids it does not know
        return msg

    def _count(self, f: Frame) -> None:
        st = self.stats
        st.frames += 1
        t = f.msg.get_type()
        st.by_type[t] = st.by_type.get(t, 0) + 1
        key = (f.sysid, f.compid)
        last = self._last_seq.get(key)
        if last is not None:
            st.drops += (f.seq - last - 1) & 0xFF
        self._last_seq[key] = f.seq


def scan_bytes(data: bytes, sysid: int | None = OUR_SYSID, tlog: bool = False) -> tuple[list[Frame], ScanStats]:
    """Scan a whole byte string at once (tests, replays)."""
    sc = MavScanner(sysid=sysid, tlog=tlog)
    frames = sc.feed(data)
    frames += sc.flush()
    return frames, sc.stats


def pymavlink_robust_frames(data: bytes) -> list[bytes]:
    """Reference: the raw bytes of every frame pymavlink's own robust_parsing recovers."""
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    got: list[bytes] = []
    for i in range(0, len(data), 64):  # chunked, as from a serial port
        msgs = mav.parse_buffer(data[i : i + 64]) or []
        for m in msgs:
            if m.get_type() not in ("BAD_DATA", "UNKNOWN"):
                got.append(bytes(m.get_msgbuf()))
    return got
