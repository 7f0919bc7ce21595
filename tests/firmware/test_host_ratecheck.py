"""The start-up rate check (firmware/arduino_mega/qg_ratecheck.c) compiled for the host, tick by
tick against the rule docs/pil.md states: two windows of 150 ms of ticks with a fresh sample (the
first from the first tick, the second opening two ticks after the calibration's last); in each the
longest tick + 10 % within QG_LOOP_BUDGET_PCT of the period and no tick missed (an overrun refuses
at once); in the second also QG_IDLE_MIN_PCT of the CPU idle, a shortfall of that alone repeating
the window up to QG_IDLE_RETRIES times (said once) before refusing."""
from __future__ import annotations

import math

import pytest

from host_c import build, run
from quadgen.codegen.build.platform import platform_default

RATE_HZ = 250
PERIOD = 16_000_000 // RATE_HZ                     # CPU cycles a tick
WINDOW = max(10, math.ceil(0.150 * RATE_HZ))      # 150 ms of ticks
BUDGET = platform_default("QG_LOOP_BUDGET_PCT") / 100.0
IDLE_MIN = platform_default("QG_IDLE_MIN_PCT") / 100.0
RETRIES = int(platform_default("QG_IDLE_RETRIES"))
WAIT1, WINDOW1, WAIT2, WINDOW2, DONE, REFUSED_STATE = range(6)   # arming waits for DONE only
GOING, BUSY, REFUSED = range(3)
LONGEST_OK = int(0.99 * BUDGET * PERIOD / 1.1)     # +10 % just inside the budget
LONGEST_SLOW = int(1.01 * BUDGET * PERIOD / 1.1)   # ... just outside

MAIN = r"""
#include <stdio.h>
#include "qg_ratecheck.h"
static uint32_t clock_cyc, idle;
uint32_t qg_cycles_since(uint32_t t0) { (void)t0; return clock_cyc; }
uint32_t qg_loop_idle_cycles(void) { return idle; }
int main(void)
{
    unsigned long loop, ovr, idle_add;
    unsigned fresh, calibrated;
    /* one tick a line: its cycles, a fresh sample, calibrated, overruns so far, idle cycles in it */
    while (scanf("%lu %u %u %lu %lu", &loop, &fresh, &calibrated, &ovr, &idle_add) == 5) {
        uint8_t ev;
        clock_cyc += PERIOD;
        idle += (uint32_t)idle_add;
        ev = qg_ratecheck_step((uint32_t)loop, (uint8_t)fresh, (uint8_t)calibrated, (uint32_t)ovr);
        printf("%u %u\n", qg_check_state, ev);
    }
    return 0;
}
""".replace("PERIOD", f"{PERIOD}UL")


@pytest.fixture(scope="module")
def exe(tmp_path_factory):
    return build(tmp_path_factory.mktemp("ratecheck") / "ratecheck", ["qg_ratecheck.c"], MAIN,
                 {"QG_CTRL_RATE_HZ": f"{RATE_HZ}UL"})


def check(exe, ticks):
    """(state, event) after each tick of ticks: dicts of loop, fresh, cal, ovr, idle (share of a period)."""
    lines = "".join(f"{t.get('loop', LONGEST_OK // 2)} {t.get('fresh', 1)} {t.get('cal', 0)} {t.get('ovr', 0)} "
                    f"{int(t.get('idle', 0.5) * PERIOD)}\n" for t in ticks)
    return [tuple(int(v) for v in line.split()) for line in run(exe, lines).splitlines()]


def test_a_loop_within_budget_passes_both_windows(exe):
    cal = 100                                            # the calibration's last tick (1-based)
    ticks = [dict(loop=LONGEST_OK if n == 20 else 1000, cal=int(n >= cal)) for n in range(1, 400)]
    got = check(exe, ticks)
    states = [s for s, _ in got]
    assert states[0] == WINDOW1                          # the first tick opens the first window
    assert states.index(WAIT2) == WINDOW                 # closed after WINDOW measured ticks
    assert states.index(WINDOW2) == cal - 1 + 2          # two ticks after the calibration's last
    assert states.index(DONE) == cal - 1 + 2 + WINDOW
    assert all(e == GOING for _, e in got)


@pytest.mark.parametrize("window", [1, 2])
def test_one_tick_over_the_budget_refuses_when_the_window_closes(exe, window):
    cal = 60
    slow_at = 10 if window == 1 else cal + 2 + 5
    ticks = [dict(loop=LONGEST_SLOW if n == slow_at else 1000, cal=int(n >= cal)) for n in range(1, 300)]
    got = check(exe, ticks)
    close = WINDOW if window == 1 else cal - 1 + 2 + WINDOW
    assert [e for _, e in got].index(REFUSED) == close and got[close][0] == REFUSED_STATE
    assert all(e == GOING for _, e in got[:close]) and all(e == GOING for _, e in got[close + 1:])


def test_an_overrun_refuses_at_once(exe):
    ticks = [dict(ovr=int(n >= 7)) for n in range(1, 60)]      # the 7th tick missed one
    got = check(exe, ticks)
    assert got[6] == (REFUSED_STATE, REFUSED) and got[5] == (WINDOW1, GOING)


def test_ticks_without_a_fresh_sample_do_not_count(exe):
    ticks = [dict(fresh=n % 2) for n in range(1, 200)]           # every other tick without a sample
    states = [s for s, _ in check(exe, ticks)]
    assert states.index(WAIT2) == 2 * WINDOW


def test_a_busy_background_repeats_the_second_window_then_refuses(exe):
    cal = 50
    idle = IDLE_MIN * 0.9                                        # short of the idle share
    ticks = [dict(cal=int(n >= cal), idle=idle) for n in range(1, cal + 2 + (RETRIES + 2) * (WINDOW + 1) + 10)]
    got = check(exe, ticks)
    events = [e for _, e in got]
    assert events.count(BUSY) == 1 and events.index(BUSY) == cal - 1 + 2 + WINDOW   # said once, at the first close
    # each repeat opens the tick after the last closed, and measures WINDOW ticks
    assert events.index(REFUSED) == cal - 1 + 2 + (RETRIES + 1) * WINDOW + RETRIES
    assert got[events.index(REFUSED)][0] == REFUSED_STATE


def test_a_busy_burst_that_ends_passes(exe):
    cal = 50
    first_close = cal - 1 + 2 + WINDOW
    ticks = [dict(cal=int(n >= cal), idle=IDLE_MIN * 0.9 if n <= first_close + 1 else IDLE_MIN * 1.2)
             for n in range(1, 300)]
    got = check(exe, ticks)
    events = [e for _, e in got]
    assert events.count(BUSY) == 1 and REFUSED not in events
    assert [s for s, _ in got].index(DONE) == first_close + 1 + WINDOW
