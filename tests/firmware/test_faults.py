"""The supervisor's fault decisions (firmware/arduino_mega/qg_faults.c) compiled for the host, in
bench and flight mode: the active fault word from its inputs, a supervisor pass's latching, naming
and disarming, and the arming predicate. The faults that disarm are read from the fault table of
docs/telemetry.md (its effect column), not from the header they check; the millisecond counts are
uint32 and wrap, so the timeouts are checked across the wrap."""
from __future__ import annotations

import ctypes
import re
from pathlib import Path

import pytest

from host_c import build
from quadgen.codegen.build.platform import platform_default

DOC = Path(__file__).resolve().parents[2] / "docs" / "telemetry.md"
TILT, LAW_INVALID, HEARTBEAT, RATE_REFUSED, WATCHDOG, POSITION_LOST = 16, 32, 64, 128, 256, 512   # the table's
HB_TIMEOUT_MS = 1500                                          # FW_HB_TIMEOUT's default (the table's 1.5 s)


class FaultInputs(ctypes.Structure):
    _fields_ = [("boot", ctypes.c_uint32), ("imu", ctypes.c_uint32), ("now_ms", ctypes.c_uint32),
                ("hb_last_ms", ctypes.c_uint32), ("fix_ms", ctypes.c_uint32), ("hb_timeout_ms", ctypes.c_uint16),
                ("running", ctypes.c_uint8), ("tilted", ctypes.c_uint8), ("law_valid", ctypes.c_uint8),
                ("hb_seen", ctypes.c_uint8), ("have_fix", ctypes.c_uint8)]


class ArmInputs(ctypes.Structure):
    _fields_ = [("active", ctypes.c_uint32), ("hb_timeout_ms", ctypes.c_uint16), ("running", ctypes.c_uint8),
                ("rate_checked", ctypes.c_uint8), ("tlm_available", ctypes.c_uint8),
                ("thrust_zero", ctypes.c_uint8), ("level", ctypes.c_uint8), ("level_measuring", ctypes.c_uint8),
                ("esccal_off", ctypes.c_uint8), ("hb_seen", ctypes.c_uint8), ("have_target", ctypes.c_uint8)]


def layout_c(name: str, struct) -> str:
    """C constants of the struct's size and field offsets, for the check that ctypes mirrors it."""
    offs = ", ".join(f"offsetof({name}, {f})" for f, _ in struct._fields_)
    return f"const unsigned long qg_test_{name}[] = {{sizeof({name}), {offs}}};\n"


HEADER_C = ('#include "qg_faults.h"\n#include <stddef.h>\n'
            "const unsigned long qg_test_disarm_mask = DISARM_MASK, qg_test_n_faults = QG_N_FAULTS,\n"
            "    qg_test_position_timeout_ms = QG_POSITION_TIMEOUT_MS;\n"
            # the tick's inline decisions, out of line for ctypes
            "uint32_t qg_test_faults_now(const qg_fault_inputs_t *in) { return qg_faults_now(in); }\n"
            "uint32_t qg_test_faults_pass(uint32_t a, uint32_t *l, uint32_t *r) { return qg_faults_pass(a, l, r); }\n"
            "uint8_t qg_test_faults_disarm(uint8_t armed, uint32_t a) { return qg_faults_disarm(armed, a); }\n"
            + layout_c("qg_fault_inputs_t", FaultInputs) + layout_c("qg_arm_inputs_t", ArmInputs))


def doc_table() -> dict[int, str]:
    """The fault table of docs/telemetry.md: bit value -> effect."""
    text = DOC.read_text()
    table = text[text.index("### Fault bitmask"):]
    table = table[:table.index("\n\n")]
    rows = re.findall(r"^\| (\d+) \| (\d+) \| [^|]+ \| ([^|]+) \|$", table, re.M)
    assert rows, "docs/telemetry.md: no fault table rows"
    assert all(1 << int(bit) == int(value) for bit, value, _ in rows)
    return {int(value): effect.strip() for _, value, effect in rows}


@pytest.fixture(scope="module", params=["bench", "flight"])
def lib(request, tmp_path_factory):
    mode = request.param
    out = build(tmp_path_factory.mktemp(f"faults_{mode}") / "libfaults.so", ["qg_faults.c"], HEADER_C,
                {"QG_BENCH_MODE": "1" if mode == "bench" else "0"}, shared=True)
    lib = ctypes.CDLL(str(out))
    lib.qg_test_faults_now.restype = ctypes.c_uint32
    lib.qg_test_faults_now.argtypes = [ctypes.POINTER(FaultInputs)]
    lib.qg_test_faults_pass.restype = ctypes.c_uint32
    lib.qg_test_faults_pass.argtypes = [ctypes.c_uint32, ctypes.POINTER(ctypes.c_uint32), ctypes.POINTER(ctypes.c_uint32)]
    lib.qg_test_faults_disarm.restype = ctypes.c_uint8
    lib.qg_test_faults_disarm.argtypes = [ctypes.c_uint8, ctypes.c_uint32]
    lib.qg_faults_armable.restype = ctypes.c_uint8
    lib.qg_faults_armable.argtypes = [ctypes.POINTER(ArmInputs)]
    lib.qg_faults_arm.restype = ctypes.c_uint8
    lib.qg_faults_arm.argtypes = [ctypes.POINTER(ArmInputs), ctypes.POINTER(ctypes.c_uint32)]
    lib.flight = mode == "flight"
    lib.const = lambda name: ctypes.c_ulong.in_dll(lib, f"qg_test_{name}").value
    return lib


def faults(lib, **kw) -> int:
    """The active word of a board calibrated and running, level, law valid, no heartbeat timeout, a
    fresh fix (flight mode), at a clock away from zero; `kw` changes inputs."""
    now = kw.pop("now_ms", 100_000)
    inputs = dict(now_ms=now, hb_last_ms=now, fix_ms=now, running=1, law_valid=1, have_fix=1) | kw
    return lib.qg_test_faults_now(ctypes.byref(FaultInputs(**inputs)))


GOOD_ARM = dict(running=1, rate_checked=1, tlm_available=1, thrust_zero=1, level=1, esccal_off=1, hb_seen=1,
                have_target=1, hb_timeout_ms=HB_TIMEOUT_MS)


def armable(lib, **kw) -> int:
    return lib.qg_faults_armable(ctypes.byref(ArmInputs(**(GOOD_ARM | kw))))


def test_the_structs_and_constants_are_the_headers(lib):
    for name, struct in (("qg_fault_inputs_t", FaultInputs), ("qg_arm_inputs_t", ArmInputs)):
        c = (ctypes.c_ulong * (1 + len(struct._fields_))).in_dll(lib, f"qg_test_{name}")
        assert list(c) == [ctypes.sizeof(struct)] + [getattr(struct, f).offset for f, _ in struct._fields_]
    assert lib.const("n_faults") == len(doc_table())
    assert lib.const("position_timeout_ms") == platform_default("QG_POSITION_TIMEOUT_MS")
    row = re.search(r"^\| 9 \| 512 \| ([^|]+) \|", DOC.read_text(), re.M).group(1)
    assert int(re.search(r"position_timeout_ms` \((\d+) ms\)", row).group(1)) == lib.const("position_timeout_ms")


def test_the_faults_that_disarm_are_the_documented_ones(lib):
    table = doc_table()
    assert set(table.values()) <= {"disarm", "never arms", "information (arming allowed)"}, table
    # "never arms" (the rate refused at start-up, before any arming) stops arming as a disarming fault does
    expected = sum(value for value, effect in table.items() if effect in ("disarm", "never arms"))
    assert lib.const("disarm_mask") == expected


def test_a_good_board_has_no_fault(lib):
    assert faults(lib) == 0


def test_boot_and_imu_faults_pass_through(lib):
    assert faults(lib, boot=RATE_REFUSED | WATCHDOG, imu=1 | 8) == RATE_REFUSED | WATCHDOG | 1 | 8


@pytest.mark.parametrize("running, tilted, bit", [(1, 1, TILT), (0, 1, 0), (1, 0, 0), (0, 0, 0)])
def test_tilt_is_a_fault_only_while_running(lib, running, tilted, bit):
    assert faults(lib, running=running, tilted=tilted) == bit


def test_an_invalid_law_output_is_a_fault(lib):
    assert faults(lib, law_valid=0) == LAW_INVALID


@pytest.mark.parametrize("age, bit", [(0, 0), (HB_TIMEOUT_MS - 1, 0), (HB_TIMEOUT_MS, 0),
                                      (HB_TIMEOUT_MS + 1, HEARTBEAT), (60_000, HEARTBEAT)])
def test_heartbeat_lost_after_more_than_the_timeout(lib, age, bit):
    assert faults(lib, hb_timeout_ms=HB_TIMEOUT_MS, hb_seen=1, now_ms=100_000, hb_last_ms=100_000 - age) == bit


def test_heartbeat_timeout_zero_is_off(lib):
    assert faults(lib, hb_timeout_ms=0, hb_seen=1, now_ms=100_000, hb_last_ms=0) == 0


def test_no_heartbeat_seen_yet_is_no_fault(lib):
    assert faults(lib, hb_timeout_ms=HB_TIMEOUT_MS, hb_seen=0, now_ms=100_000, hb_last_ms=0) == 0


@pytest.mark.parametrize("timeout, bit", [(HB_TIMEOUT_MS, 0), (200, HEARTBEAT), (0x110 - 1, HEARTBEAT), (0x110, 0)])
def test_heartbeat_age_across_the_wrap_of_the_millisecond_count(lib, timeout, bit):
    """last = 0xFFFFFF00, now = 0x00000010: 0x110 = 272 ms, not 4.29e9 ms nor negative."""
    assert faults(lib, hb_timeout_ms=timeout, hb_seen=1, hb_last_ms=0xFFFFFF00, now_ms=0x00000010,
                  fix_ms=0x00000010) == bit


def test_heartbeat_age_when_its_deadline_wraps_before_the_count(lib):
    """last = 0xFFFFFF00, now = 0xFFFFFFF0: 240 ms, though last + the timeout is past the wrap."""
    assert faults(lib, hb_timeout_ms=HB_TIMEOUT_MS, hb_seen=1, hb_last_ms=0xFFFFFF00, now_ms=0xFFFFFFF0,
                  fix_ms=0xFFFFFFF0) == 0


@pytest.mark.parametrize("fix_ms", [0, 100_000])
def test_position_lost_without_a_fix(lib, fix_ms):
    """No fix seen: lost, whatever the (never written) stamp says."""
    assert faults(lib, now_ms=100_000, have_fix=0, fix_ms=fix_ms) == (POSITION_LOST if lib.flight else 0)


@pytest.mark.parametrize("over, lost", [(-1, 0), (0, 0), (1, 1), (5000, 1)])
def test_position_lost_when_the_fix_is_older_than_the_timeout(lib, over, lost):
    age = lib.const("position_timeout_ms") + over
    bit = POSITION_LOST if lost and lib.flight else 0
    assert faults(lib, now_ms=100_000, fix_ms=100_000 - age) == bit


@pytest.mark.parametrize("fix_ms, lost", [(0xFFFFFF00, 1), (0xFFFFFFF0, 0)])
def test_position_age_across_the_wrap_of_the_millisecond_count(lib, fix_ms, lost):
    """now = 0x10: a fix at 0xFFFFFF00 is 272 ms old (lost), one at 0xFFFFFFF0 32 ms (fresh)."""
    assert faults(lib, now_ms=0x10, hb_last_ms=0x10, fix_ms=fix_ms) == (POSITION_LOST if lost and lib.flight else 0)


class Pass:
    """The supervisor's pass bookkeeping, pass after pass."""

    def __init__(self, lib):
        self.lib, self.latched, self.reported = lib, ctypes.c_uint32(0), ctypes.c_uint32(0)

    def __call__(self, active: int) -> tuple[int, int]:
        """(the bits named this pass, the latched word after it)"""
        named = self.lib.qg_test_faults_pass(active, ctypes.byref(self.latched), ctypes.byref(self.reported))
        return named, self.latched.value


def test_a_fault_is_named_once_and_latched(lib):
    p = Pass(lib)
    assert p(0) == (0, 0)
    assert p(TILT) == (TILT, TILT)
    assert [p(TILT) for _ in range(3)] == [(0, TILT)] * 3
    assert p(0) == (0, TILT)                                   # cleared: still latched, nothing said
    assert p(TILT) == (TILT, TILT)                             # back again: named again


def test_only_the_new_fault_of_several_is_named(lib):
    p = Pass(lib)
    assert p(TILT | HEARTBEAT) == (TILT | HEARTBEAT, TILT | HEARTBEAT)
    assert p(TILT | 1) == (1, TILT | HEARTBEAT | 1)            # the heartbeat cleared, the IMU's is new
    assert p(TILT | HEARTBEAT | 1) == (HEARTBEAT, TILT | HEARTBEAT | 1)


def test_disarm_when_armed_and_a_fault_that_disarms_is_active(lib):
    mask = lib.const("disarm_mask")
    for i in range(lib.const("n_faults")):
        bit = 1 << i
        assert lib.qg_test_faults_disarm(1, bit) == bool(bit & mask), bit
        assert lib.qg_test_faults_disarm(0, bit) == 0, bit
    assert lib.qg_test_faults_disarm(1, 0) == 0
    assert lib.qg_test_faults_disarm(1, WATCHDOG | TILT) == 1


def test_a_board_ready_arms(lib):
    assert armable(lib) == 1
    assert armable(lib, active=WATCHDOG) == 1                  # information only


@pytest.mark.parametrize("failing", [dict(running=0), dict(rate_checked=0), dict(tlm_available=0),
                                     dict(thrust_zero=0), dict(level=0), dict(level_measuring=1),
                                     dict(esccal_off=0), dict(hb_seen=0)], ids=lambda d: next(iter(d)))
def test_each_arm_condition_failing_alone_refuses(lib, failing):
    assert armable(lib, **failing) == 0


def test_each_fault_that_disarms_refuses_arming(lib):
    table = doc_table()
    for value, effect in table.items():
        assert armable(lib, active=value) == (effect == "information (arming allowed)"), (value, effect)


def test_no_heartbeat_needed_when_its_timeout_is_off(lib):
    assert armable(lib, hb_timeout_ms=0, hb_seen=0) == 1


def test_flight_mode_needs_a_trajectory_target(lib):
    assert armable(lib, have_target=0) == (0 if lib.flight else 1)


def test_arming_restarts_the_latched_word_from_the_active_one(lib):
    latched = ctypes.c_uint32(TILT | HEARTBEAT | 1)             # faults of an earlier flight, cleared
    assert lib.qg_faults_arm(ctypes.byref(ArmInputs(**(GOOD_ARM | dict(active=WATCHDOG)))),
                             ctypes.byref(latched)) == 1
    assert latched.value == WATCHDOG
    assert lib.qg_faults_arm(ctypes.byref(ArmInputs(**(GOOD_ARM | dict(level=0)))), ctypes.byref(latched)) == 0
    latched.value = TILT
    assert lib.qg_faults_arm(ctypes.byref(ArmInputs(**(GOOD_ARM | dict(active=HEARTBEAT)))),
                             ctypes.byref(latched)) == 0
    assert latched.value == TILT                                # a refused arming keeps the latched word
