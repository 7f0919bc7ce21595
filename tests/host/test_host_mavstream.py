"""The resynchronising scanner against streams built with real pymavlink and corrupted here."""
from __future__ import annotations

import random

import pytest

from hypothesis import given, settings, strategies as st, HealthCheck

from quadgen.host.mavstream import MavScanner, pymavlink_robust_frames, scan_bytes
from quadgen.host.streamgen import OTHER, OURS, build_stream, pack, random_message

def test_clean_stream_all_frames_and_no_errors():
    data, intact, foreign = build_stream(1, 500, 0.0)
    frames, stats = scan_bytes(data)
    assert [f.raw for f in frames] == intact
    assert stats.bad == 0 and stats.skipped_bytes == 0
    assert stats.foreign == foreign > 0


@pytest.mark.parametrize("p_corrupt", [0.05, 0.25])
def test_corrupted_stream_keeps_every_intact_frame_where_pymavlink_robust_loses_some(p_corrupt):
    data, intact, _ = build_stream(2026, 3000, p_corrupt)
    frames, stats = scan_bytes(data)
    assert [f.raw for f in frames] == intact
    assert stats.bad > 0
    ref = pymavlink_robust_frames(data)
    ref_ours = [r for r in ref if r in set(intact)]
    lost_ref = len(intact) - len(ref_ours)
    # the reference figure for the report: pymavlink's robust_parsing really loses frames here
    assert lost_ref > 0.02 * len(intact)


def test_v1_and_v2_both_decoded():
    rng = random.Random(3)
    f1 = pack(OURS, random_message(OURS, rng), v1=True)
    f2 = pack(OURS, random_message(OURS, rng), v1=False)
    frames, _ = scan_bytes(f1 + b"\xfd\x05" + f2)
    assert [f.raw[0] for f in frames] == [0xFE, 0xFD]


def test_foreign_frames_never_returned_and_counted():
    rng = random.Random(4)
    data = b"".join(pack(OTHER, random_message(OTHER, rng)) for _ in range(20))
    frames, stats = scan_bytes(data)
    assert frames == [] and stats.foreign == 20
    frames, stats = scan_bytes(data, sysid=None)
    assert len(frames) == 20


def test_sequence_gaps_counted_as_drops():
    rng = random.Random(5)
    raws = [pack(OURS, random_message(OURS, rng)) for _ in range(10)]
    data = b"".join(r for i, r in enumerate(raws) if i not in (3, 4, 7))
    frames, stats = scan_bytes(data)
    assert len(frames) == 7 and stats.drops == 3


def test_unknown_message_id_with_valid_shape_is_rejected():
    # a v2 header with an id the dialect does not know: pymavlink would return it unchecked
    bogus = bytes([0xFD, 2, 0, 0, 9, 1, 1, 0x55, 0x55, 0x55, 1, 2, 0xAA, 0xBB])
    rng = random.Random(6)
    good = pack(OURS, random_message(OURS, rng))
    frames, stats = scan_bytes(bogus + good)
    assert [f.raw for f in frames] == [good]
    assert stats.bad >= 1


@st.composite
def corrupted_streams(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = random.Random(seed)
    pieces, intact = [], []
    for _ in range(draw(st.integers(1, 40))):
        kind = draw(st.sampled_from(["ours", "ours", "ours", "foreign", "random", "trunc", "flip", "longlen"]))
        good = pack(OURS, random_message(OURS, rng), v1=draw(st.booleans()))
        if kind == "ours":
            pieces.append(good)
            intact.append(good)
        elif kind == "foreign":
            pieces.append(pack(OTHER, random_message(OTHER, rng), v1=draw(st.booleans())))
        elif kind == "random":
            pieces.append(draw(st.binary(min_size=1, max_size=60)))
        elif kind == "trunc":
            pieces.append(good[: draw(st.integers(1, len(good) - 1))])
        elif kind == "flip":
            b = bytearray(good)
            i = draw(st.integers(1, len(b) - 1))
            b[i] ^= 1 << draw(st.integers(0, 7))
            pieces.append(bytes(b))
        else:
            b = bytearray(good)
            b[1] = draw(st.integers(b[1] + 1, 255)) if b[1] < 255 else 255
            pieces.append(bytes(b[: draw(st.integers(3, len(b)))]))
    chunk = draw(st.integers(1, 300))
    return b"".join(pieces), intact, chunk


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corrupted_streams())
def test_hypothesis_no_intact_frame_of_ours_lost(case):
    data, intact, chunk = case
    sc = MavScanner()
    frames = []
    for i in range(0, len(data), chunk):  # arbitrary chunking must not matter
        frames += sc.feed(data[i : i + chunk])
    frames += sc.flush()
    assert [f.raw for f in frames] == intact
    assert all(f.sysid == 1 for f in frames)
    assert sc.stats.bytes_in == len(data)


def test_tlog_layout_reads_stamps_and_ignores_markers_in_timestamps():
    import struct
    rng = random.Random(7)
    raws = [pack(OURS, random_message(OURS, rng)) for _ in range(50)]
    # timestamps full of 0xFD / 0xFE bytes, as a .tlog can have
    stamps = [0xFDFE_0000_0000 + i * 0x00FD_FE00 for i in range(50)]
    data = b"".join(struct.pack(">Q", s) + r for s, r in zip(stamps, raws))
    frames, stats = scan_bytes(data, tlog=True)
    assert [f.raw for f in frames] == raws
    assert [round(f.stamp * 1e6) for f in frames] == stamps
    assert stats.bad == 0


def test_pure_noise_yields_no_frames():
    """2 MB of random bytes (~15600 start markers): every candidate is rejected, none accepted."""
    rng = random.Random(1)
    data = rng.randbytes(2_000_000)
    frames, stats = scan_bytes(data, sysid=None)
    assert frames == [] and stats.bad > 10_000 and stats.foreign == 0


def test_truncated_frame_borrowing_the_next_start_marker_does_not_swallow_it():
    """Found by hypothesis on a fresh machine: a frame cut short by its last CRC byte, followed by
    an intact frame whose start marker happens to equal that byte, passes its CRC by chance
    (1 in 256). The intact frame must be kept and the truncated one dropped."""
    rng = random.Random(11)
    for _ in range(20000):
        cut = pack(OURS, random_message(OURS, rng), v1=rng.random() < 0.5)
        if cut[-1] in (0xFD, 0xFE):
            break
    else:
        pytest.fail("no frame ending in a marker byte found")
    while True:
        intact = pack(OURS, random_message(OURS, rng), v1=cut[-1] == 0xFE)
        if intact[0] == cut[-1]:
            break
    before = pack(OURS, random_message(OURS, rng))
    frames, stats = scan_bytes(before + cut[:-1] + intact)
    assert [f.raw for f in frames] == [before, intact]
    assert stats.bad >= 1
