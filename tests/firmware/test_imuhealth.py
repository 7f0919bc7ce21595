"""The IMU's fault logic (firmware/arduino_mega/qg_imuhealth.c) compiled for the host, period by
period, against the fault table of docs/telemetry.md: bits 1 (timeout or bus stuck) and 2 (NACK)
after failed reads for 5 ms, bit 4 after WHO_AM_I mismatches twice in a row, bit 8 after
bit-identical data for 10 ms. The table's figures are read from the doc, and the ticks they make
at a rate are ceil(ms x rate), so a threshold off by one tick in the firmware fails here."""
from __future__ import annotations

import ctypes
import math
import re
from pathlib import Path

import pytest

from host_c import build
from quadgen.codegen.build.platform import platform_default

OK, TIMEOUT, NACK, BUS_STUCK, ERROR = range(5)               # qg_twi_status_t
BIT_TIMEOUT, BIT_NACK, BIT_WHOAMI, BIT_FROZEN = 1, 2, 4, 8     # the table's values
WHO = 0x68                                                   # the chip set up (an MPU-6050)
DOC = Path(__file__).resolve().parents[2] / "docs" / "telemetry.md"

# the C file's counts, for the check that they are the doc's
COUNTS = r"""
#include "qg_imuhealth.h"
const unsigned qg_test_fail_n = QG_IMU_FAIL_N, qg_test_frozen_n = QG_IMU_FROZEN_N, qg_test_misses = QG_WHOAMI_MISSES;
"""


def fault_row(bit_value: int) -> str:
    """The meaning column of the fault table's row for this bit value."""
    text = DOC.read_text()
    table = text[text.index("### Fault bitmask"):]
    m = re.search(rf"^\| \d+ \| {bit_value} \| ([^|]+) \|", table, re.M)
    assert m, f"docs/telemetry.md: no fault table row for bit value {bit_value}"
    return m.group(1)


def doc_ms(bit_value: int) -> float:
    return float(re.search(r"for (\d+) ms", fault_row(bit_value)).group(1))


def doc_whoami_misses() -> int:
    row = fault_row(BIT_WHOAMI)
    words = {"once": 1, "twice": 2, "three times": 3}
    return next(n for w, n in words.items() if f"{w} in a row" in row)


class Health(ctypes.Structure):
    _fields_ = [("fail_n", ctypes.c_uint16), ("frozen_n", ctypes.c_uint16), ("whoami_bad_n", ctypes.c_uint16),
                ("last_err", ctypes.c_uint8), ("last_raw", ctypes.c_uint8 * 14)]


class Sample(ctypes.Structure):
    _fields_ = [("raw", ctypes.c_uint8 * 14)]


@pytest.fixture(scope="module", params=[250, 1000], ids=lambda hz: f"{hz}Hz")
def lib(request, tmp_path_factory):
    rate = request.param
    out = build(tmp_path_factory.mktemp(f"imuhealth{rate}") / "libimuhealth.so", ["qg_imuhealth.c"], COUNTS,
                {"QG_CTRL_RATE_HZ": f"{rate}UL"}, shared=True)
    lib = ctypes.CDLL(str(out))
    lib.qg_imuhealth_period.restype = ctypes.c_uint8
    lib.qg_imuhealth_period.argtypes = [ctypes.POINTER(Health), ctypes.c_int, ctypes.POINTER(Sample),
                                        ctypes.c_int16, ctypes.c_uint8]
    lib.qg_imuhealth_setup_failed.restype = ctypes.c_uint8
    lib.qg_imuhealth_setup_failed.argtypes = [ctypes.POINTER(Health), ctypes.c_int, ctypes.c_uint8]
    lib.qg_imuhealth_faults.restype = ctypes.c_uint32
    lib.qg_imuhealth_faults.argtypes = [ctypes.POINTER(Health)]
    lib.rate = rate
    return lib


def ticks(lib, ms: float) -> int:
    """Periods of the loop that last at least ms."""
    return math.ceil(ms * lib.rate / 1000.0 - 1e-9)


class Imu:
    """One board's fault counts, fed a period at a time; each period a new sample unless told."""

    def __init__(self, lib):
        self.lib, self.h, self.n = lib, Health(), 0

    def sample(self, k: int) -> Sample:
        s = Sample()
        s.raw[:] = [(k >> (8 * (i % 4))) & 0xFF if i < 8 else (7 * k + i) & 0xFF for i in range(14)]
        return s

    def period(self, st=OK, sample=None, who=-1, who_ok=WHO):
        """(fresh, fault bits) after one period's read."""
        self.n += 1
        s = sample if sample is not None else self.sample(self.n)
        fresh = self.lib.qg_imuhealth_period(ctypes.byref(self.h), st, ctypes.byref(s), who, who_ok)
        return fresh, self.faults()

    def faults(self) -> int:
        return self.lib.qg_imuhealth_faults(ctypes.byref(self.h))


def test_the_counts_are_the_documented_times(lib):
    assert doc_ms(BIT_TIMEOUT) == doc_ms(BIT_NACK) == platform_default("QG_IMU_FAULT_MS")
    assert doc_ms(BIT_FROZEN) == platform_default("QG_IMU_FROZEN_MS")
    counts = {n: ctypes.c_uint.in_dll(lib, f"qg_test_{n}").value for n in ("fail_n", "frozen_n", "misses")}
    assert counts == {"fail_n": ticks(lib, doc_ms(BIT_TIMEOUT)), "frozen_n": ticks(lib, doc_ms(BIT_FROZEN)),
                      "misses": doc_whoami_misses()}


@pytest.mark.parametrize("st, bit", [(TIMEOUT, BIT_TIMEOUT), (BUS_STUCK, BIT_TIMEOUT), (ERROR, BIT_TIMEOUT),
                                     (NACK, BIT_NACK)])
def test_failed_reads_raise_their_fault_after_the_documented_time(lib, st, bit):
    imu = Imu(lib)
    n = ticks(lib, doc_ms(bit))
    assert imu.period() == (1, 0)
    got = [imu.period(st) for _ in range(n + 3)]
    assert got[:n - 1] == [(0, 0)] * (n - 1)               # no sample, no fault yet
    assert got[n - 1:] == [(0, bit)] * 4                   # the n-th failed read in a row: the fault


def test_one_good_read_resets_the_failures_and_clears_the_fault(lib):
    imu = Imu(lib)
    n = ticks(lib, doc_ms(BIT_TIMEOUT))
    for _ in range(3):                                     # n - 1 failures, one good read, ...
        assert [imu.period(TIMEOUT)[1] for _ in range(n - 1)] == [0] * (n - 1)
        assert imu.period() == (1, 0)
    assert [imu.period(TIMEOUT)[1] for _ in range(n)][-1] == BIT_TIMEOUT
    assert imu.period() == (1, 0)                          # the unit does not latch: the supervisor does


def test_the_last_failure_names_the_bus_fault(lib):
    imu = Imu(lib)
    n = ticks(lib, doc_ms(BIT_TIMEOUT))
    for _ in range(n - 1):
        imu.period(TIMEOUT)
    assert imu.period(NACK) == (0, BIT_NACK)               # timeouts then a NACK: counted together
    assert imu.period(BUS_STUCK) == (0, BIT_TIMEOUT)
    assert imu.period(NACK) == (0, BIT_NACK)


def test_failures_in_a_row_saturate_and_never_wrap(lib):
    imu = Imu(lib)
    imu.h.fail_n = 0xFFFD                                  # a bus failed for minutes
    for _ in range(4):
        assert imu.period(NACK) == (0, BIT_NACK)
    assert imu.h.fail_n == 0xFFFF
    imu.h.frozen_n = 0xFFFD
    same = imu.sample(3)
    imu.h.last_raw[:] = same.raw[:]
    for _ in range(4):
        assert imu.period(sample=same) == (0, BIT_FROZEN)
    assert imu.h.frozen_n == 0xFFFF


def test_bit_identical_data_is_frozen_after_the_documented_time(lib):
    imu = Imu(lib)
    n = ticks(lib, doc_ms(BIT_FROZEN))
    same = imu.sample(1234)
    assert imu.period(sample=same) == (1, 0)               # first read of these bytes
    got = [imu.period(sample=same) for _ in range(n + 2)]
    # the same bytes for less than the time: still a fresh sample, no fault
    assert got[:n - 1] == [(1, 0)] * (n - 1)
    # n periods after the first read of them: frozen, and no longer fresh
    assert got[n - 1:] == [(0, BIT_FROZEN)] * 3


@pytest.mark.parametrize("byte", [0, 7, 13])
def test_one_changed_bit_is_new_data(lib, byte):
    imu = Imu(lib)
    n = ticks(lib, doc_ms(BIT_FROZEN))
    same = imu.sample(99)
    for _ in range(n + 1):
        imu.period(sample=same)
    assert imu.faults() == BIT_FROZEN
    changed = Sample()
    changed.raw[:] = same.raw[:]
    changed.raw[byte] ^= 0x01
    assert imu.period(sample=changed) == (1, 0)            # frozen clears with the first new sample
    assert imu.period(sample=changed) == (1, 0)            # and counts again from there


def test_a_failed_read_neither_resets_nor_advances_the_frozen_count(lib):
    imu = Imu(lib)
    n = ticks(lib, doc_ms(BIT_FROZEN))
    same = imu.sample(5)
    imu.period(sample=same)
    for _ in range(n - 1):
        assert imu.period(sample=same) == (1, 0)
    assert imu.period(TIMEOUT, sample=imu.sample(6)) == (0, 0)   # the failed read's bytes are not looked at
    assert imu.period(sample=same) == (0, BIT_FROZEN)      # the n-th repeat of the last good bytes


def test_zero_bytes_from_the_first_read_are_a_repeat(lib):
    """The count compares with zeros before the first read: a chip that reads all zeros from the
    start is frozen one period sooner than one that reads the same non-zero bytes."""
    imu = Imu(lib)
    n = ticks(lib, doc_ms(BIT_FROZEN))
    got = [imu.period(sample=Sample()) for _ in range(n + 1)]
    assert got[:n - 1] == [(1, 0)] * (n - 1) and got[n - 1] == (0, BIT_FROZEN)


def test_whoami_mismatches_in_a_row_raise_the_fault(lib):
    imu = Imu(lib)
    misses = doc_whoami_misses()
    got = [imu.period(who=0x70) for _ in range(misses + 2)]
    assert got[:misses - 1] == [(1, 0)] * (misses - 1)    # each still a fresh sample
    assert got[misses - 1:] == [(1, BIT_WHOAMI)] * 3
    assert imu.period(who=WHO) == (1, 0)                   # the chip's own: cleared


def test_whoami_count_resets_on_a_match_and_waits_without_a_read(lib):
    imu = Imu(lib)
    misses = doc_whoami_misses()
    for _ in range(3):
        for _ in range(misses - 1):
            imu.period(who=0x00)
        assert imu.period(who=WHO) == (1, 0)              # a match between: no fault
    for _ in range(misses - 1):
        imu.period(who=0x00)
    assert imu.period() == (1, 0)                          # no WHO_AM_I read this period: count kept
    assert imu.period(TIMEOUT, who=0x00) == (0, 0)         # a failed read's byte is not counted
    assert imu.period(who=0x00) == (1, BIT_WHOAMI)


@pytest.mark.parametrize("st, unknown, bit, said", [(ERROR, 1, BIT_WHOAMI, 1), (ERROR, 0, BIT_TIMEOUT, 0),
                                                    (TIMEOUT, 0, BIT_TIMEOUT, 0), (NACK, 0, BIT_NACK, 0),
                                                    (NACK, 1, BIT_NACK, 0), (BUS_STUCK, 0, BIT_TIMEOUT, 0)])
def test_a_failed_setup_holds_its_fault_from_the_first_tick(lib, st, unknown, bit, said):
    imu = Imu(lib)
    assert lib.qg_imuhealth_setup_failed(ctypes.byref(imu.h), st, unknown) == said
    assert imu.faults() == bit
    if bit == BIT_WHOAMI:                                  # a chip of no known family never matches
        assert imu.period(who=0x5A, who_ok=0) == (1, BIT_WHOAMI)
    else:                                                  # a bus fault clears at the first good read
        assert imu.period(st) == (0, bit)
        assert imu.period() == (1, 0)
