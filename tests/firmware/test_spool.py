"""The firmware's spool logic (firmware/arduino_mega/qg_spool.c) compiled for the host: the states
and ramps of ArduPilot's AP_Motors spool (shut down, ground idle, spooling up, throttle unlimited,
spooling down), against the rules docs/telemetry.md states, tick by tick."""
from __future__ import annotations

import ctypes
import re
from importlib import resources

import pytest

from host_c import build

SHUT_DOWN, GROUND_IDLE, SPOOLING_UP, UNLIMITED, SPOOLING_DOWN = range(5)   # ArduPilot's SpoolState order
US_MIN, IDLE_US = 1000, 1100
SPOOL_S, RATE_HZ = 0.5, 1000.0


class Spool(ctypes.Structure):
    _fields_ = [("state", ctypes.c_uint8), ("spin", ctypes.c_uint16), ("authority", ctypes.c_uint16)]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    out = build(tmp_path_factory.mktemp("spool") / "libspool.so", ["qg_spool.c"], shared=True)
    lib = ctypes.CDLL(str(out))
    lib.qg_spool_update.restype = ctypes.c_uint8
    lib.qg_spool_update.argtypes = [ctypes.POINTER(Spool), ctypes.c_uint8, ctypes.c_uint8, ctypes.c_uint16]
    lib.qg_spool_holds_law.restype = ctypes.c_uint8
    lib.qg_spool_pulses.argtypes = [ctypes.POINTER(Spool), ctypes.c_uint16 * 4, ctypes.c_uint16, ctypes.c_uint16]
    return lib


@pytest.fixture(scope="module")
def one():
    header = (resources.files("quadgen.firmware.arduino_mega") / "qg_spool.h").read_text()
    return int(re.search(r"#define QG_SPOOL_ONE (\d+)u", header).group(1))


def step_for(one: int) -> int:
    """One step a tick, 0 to 1 in at most the spool time."""
    return int(one / (SPOOL_S * RATE_HZ)) + 1


class Motors:
    def __init__(self, lib, one):
        self.lib, self.s, self.step = lib, Spool(), step_for(one)

    def tick(self, armed=True, takeoff=False, law=(1400, 1300, 1050, 1500)):
        state = self.lib.qg_spool_update(ctypes.byref(self.s), armed, takeoff, self.step)
        us = (ctypes.c_uint16 * 4)(*law)
        self.lib.qg_spool_pulses(ctypes.byref(self.s), us, US_MIN, IDLE_US)
        return state, tuple(us), bool(self.lib.qg_spool_holds_law(ctypes.byref(self.s)))

    def until(self, state, n_max, **kw):
        for n in range(1, n_max + 1):
            got = self.tick(**kw)
            if got[0] == state:
                return n, got
        raise AssertionError(f"state {state} not reached in {n_max} ticks (at {self.s.state})")


def test_disarmed_is_shut_down_at_the_minimum_pulse(lib, one):
    m = Motors(lib, one)
    state, us, holds = m.tick(armed=False, takeoff=True)
    assert state == SHUT_DOWN and us == (US_MIN,) * 4 and holds


def test_armed_at_zero_thrust_spins_up_to_idle_and_stays_there(lib, one):
    m = Motors(lib, one)
    ticks = SPOOL_S * RATE_HZ
    seen = [m.tick() for _ in range(int(3 * ticks))]
    assert all(s == GROUND_IDLE and holds for s, _, holds in seen[1:])        # integrators held throughout
    pulses = [us[0] for _, us, _ in seen]
    assert all(us == (p,) * 4 for (_, us, _), p in zip(seen, pulses))         # all four equal: no moment
    assert pulses == sorted(pulses) and max(pulses) == IDLE_US                # a ramp up, never above idle
    at_idle = pulses.index(IDLE_US)
    assert 0.99 * ticks <= at_idle <= ticks + 1                               # over the spool time


def test_take_off_ramps_the_law_in_then_unlimited_then_back_to_idle(lib, one):
    m = Motors(lib, one)
    ticks = SPOOL_S * RATE_HZ
    m.until(GROUND_IDLE, 2)
    # a take-off asked before the motors reach idle waits for the spin-up
    n, _ = m.until(SPOOLING_UP, int(2 * ticks), takeoff=True)
    assert 0.99 * ticks <= n <= ticks + 2
    law = (1400, 1300, 1050, 1500)                                            # one below idle
    ramp = [m.tick(takeoff=True, law=law) for _ in range(int(ticks) + 2)]
    n_up = next(i for i, (s, _, _) in enumerate(ramp) if s == UNLIMITED) + 1
    assert 0.99 * ticks <= n_up <= ticks + 1
    for s, us, holds in ramp[:n_up - 1]:
        assert s == SPOOLING_UP and holds                                     # integrators still held
        for u, target in zip(us, law):                                        # between idle and the law's
            assert min(IDLE_US, target) <= u <= max(IDLE_US, target)
    half = ramp[n_up // 2][1]
    for u, target in zip(half, law):                                          # half way: half the way
        assert u == pytest.approx(IDLE_US + 0.5 * (target - IDLE_US), abs=2)
    state, us, holds = m.tick(takeoff=True, law=law)
    assert state == UNLIMITED and us == law and not holds
    # thrust back to zero: the authority ramps out (the law flies, integrators live) to ground idle
    n_down, (state, us, holds) = m.until(GROUND_IDLE, int(2 * ticks), takeoff=False, law=law)
    assert 0.99 * ticks <= n_down <= ticks + 2 and us == (IDLE_US,) * 4 and holds
    state, us, _ = m.tick(armed=False)
    assert state == SHUT_DOWN and us == (US_MIN,) * 4


def test_take_off_again_while_spooling_down_resumes_from_the_same_authority(lib, one):
    m = Motors(lib, one)
    m.until(SPOOLING_UP, 2000, takeoff=True)
    m.until(UNLIMITED, 2000, takeoff=True)
    for _ in range(100):
        state, _, holds = m.tick(takeoff=False)
    assert state == SPOOLING_DOWN and not holds
    a = m.s.authority
    state, _, _ = m.tick(takeoff=True)
    assert state == SPOOLING_UP and m.s.authority == a                        # no jump either way


@pytest.mark.parametrize("state_before", [GROUND_IDLE, SPOOLING_UP, UNLIMITED, SPOOLING_DOWN])
def test_disarm_from_any_state_is_shut_down_at_once(lib, one, state_before):
    m = Motors(lib, one)
    m.until(SPOOLING_UP, 2000, takeoff=True) if state_before != GROUND_IDLE else m.until(GROUND_IDLE, 2)
    if state_before in (UNLIMITED, SPOOLING_DOWN):
        m.until(UNLIMITED, 2000, takeoff=True)
    if state_before == SPOOLING_DOWN:
        m.tick(takeoff=False)
    assert m.s.state == state_before
    state, us, _ = m.tick(armed=False, takeoff=True)
    assert state == SHUT_DOWN and us == (US_MIN,) * 4 and m.s.spin == 0 and m.s.authority == 0
