"""Nothing spins up on the ground: the real firmware in simavr, armed at zero thrust on a 4 degree
nose-up slope (the vehicle stands on it: ground contact, pitch -4 deg in the model's frame), for
every law and both back ends in bench mode and one law in flight mode. For 10 s every output
stays at the configured idle (after the spin-up from the minimum over the spool time), the law's
memory (its integrators) stays at qg_law_init's values and the vehicle does not move; then a
take-off thrust spools the law's authority in (ground idle -> spooling up -> unlimited, as
ArduPilot's spool) and the vehicle lifts off and climbs. The bench scenarios and the seed fly
with their own tests (test_pil_bench, test_pil_vs_sil, test_pil_seed), spooled up the same way."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pil_support import RATE_HZ, require_toolchain

pytestmark = pytest.mark.slow

SLOPE_DEG = 4.0
IDLE_S = 10.0
CASES = [(law, numeric, "bench") for law in ("backstepping", "fl-lqi", "smc") for numeric in ("float", "fixed")]
CASES.append(("backstepping", "fixed", "flight"))


# one board per case, each its own unit of work on the test workers (its two tests share it)
@pytest.fixture(scope="module", params=[pytest.param(c, id="-".join(c), marks=[
    pytest.mark.xdist_group("spool-" + "-".join(c))]) for c in CASES])
def grounded(request, tmp_path_factory):
    """One booted board per case, armed at zero thrust on the slope; the 10 s on the ground are
    recorded: (board, pulses [n, 4], memory snapshots, spool states seen)."""
    from quadgen.codegen.build.platform import FLIGHT_RATE_HZ
    from quadgen.pil.driver import Board, build_firmware, flight_board, symbol
    require_toolchain()
    law, numeric, mode = request.param
    rate = FLIGHT_RATE_HZ[numeric] if mode == "flight" else RATE_HZ
    fw = build_firmware(law, numeric, None, rate, tmp_path_factory.mktemp(f"spool_{law}_{numeric}_{mode}"),
                        mode=mode)
    board = (flight_board(fw, ground_slope_deg=SLOPE_DEG) if mode == "flight"
             else Board(fw, bench=False, ground_slope_deg=SLOPE_DEG))
    try:
        board.boot_and_arm(take_off=False)
        mem_addr, mem_size = symbol(fw.elf, "qg_platform_memory")
        part_addr = symbol(fw.elf, "qg_part")[0]
        memory, pulses, states, want = [], [], set(), False
        for k in range(int(IDLE_S * 1000)):
            board.step()
            pulses.append(board.pwm.us)
            want = want or k % 1000 == 999
            # once a second, read the memory outside the law's part of a tick (the chip stops
            # wherever the 1 ms step ends: mid-tick, qg_law_step has written it and qg_law_init
            # has not yet reset it)
            if want and board.harness.peek(part_addr, 1)[0] != 3:
                memory.append(board.harness.peek(mem_addr, mem_size))
                states.add(board.spool_state())
                want = False
        yield board, np.array(pulses), memory, states
    finally:
        board.close()


@pytest.mark.long(1)      # the board's boot and its 10 s on the ground (the fixture)
def test_armed_at_zero_thrust_the_outputs_stay_at_idle_on_a_slope(grounded):
    board, us, memory, states = grounded
    fw = board.law.config.firmware
    idle, us_min, spool = fw["idle_us"], fw["esc_us"][0], fw["spool_time_s"]
    n_spin = int(round(spool * 1000))
    # the spin-up from the minimum: never above idle, all four together, done within the spool time
    spin = us[:n_spin + 20]
    assert spin.max() <= idle + 1 and spin.min() >= us_min - 1
    assert np.ptp(spin, axis=1).max() <= 2
    assert np.abs(us[n_spin + 20:] - idle).max() <= 10.0          # then: no output leaves idle by 10 us
    assert states == {1}                                           # ground idle throughout
    assert all(m == memory[0] for m in memory)                     # the integrators held (qg_law_init's memory)
    # the vehicle stands on the slope: no rotation into it, no slide, no lift
    assert board.grounded
    assert math.degrees(board.xp[7]) == pytest.approx(-SLOPE_DEG, abs=1e-9) and board.xp[6] == 0.0
    assert np.abs(board.xp[0:6]).max() < 1e-9 and np.abs(board.xp[9:12]).max() == 0.0
    assert board.faults() & ~256 == 0 and board.armed()


def test_take_off_spools_up_and_lifts_off(grounded):
    board, *_ = grounded
    spool = board.law.config.firmware["spool_time_s"]
    t0 = board.t
    seen, pulses = [], []

    def watch(b):
        s = b.spool_state()
        if not seen or seen[-1] != s:
            seen.append(s)
        pulses.append(b.pwm.us)
        return s == 3

    # the hover scenario's take-off by hand: 110 % of the hover thrust (the bench-mode firmware holds
    # attitude only; at exactly hover thrust a vehicle tilted 4 deg lifts but does not climb)
    board.send_setpoint(0.0, 0.0, 0.0, 1.1 * board.hover_thrust())
    assert board.run_for(spool + 0.3, until=watch)
    assert seen == [1, 2, 3]                                       # ground idle -> spooling up -> unlimited
    assert spool - 0.01 <= board.t - t0 <= spool + 0.05            # one spool time (and the setpoint latch)
    if board.on_step is not None:                                  # flight mode: the seed's trajectory starts
        board.on_step.start = board.t                              # at the take-off, as FlightBoard.take_off
    # the authority comes in as a ramp: in its first 5 % (after the setpoint's 10 ms latch) no output is
    # more than 5 % of its widest possible swing (idle to the ESC maximum) away from idle
    fw = board.law.config.firmware
    early = np.array(pulses[:int(0.010 * 1000 + 0.05 * spool * 1000)])
    assert np.abs(early - fw["idle_us"]).max() <= 0.05 * (fw["esc_us"][1] - fw["idle_us"]) + 1.0
    board.run_for(1.5)
    lift = [t for t, e in board.events if e == "lift-off" and t >= t0]
    assert lift and lift[0] - t0 < spool + 0.5
    assert not board.grounded and board.xp[0:3] @ board.contact.normal > 0.05   # in the air, climbing away
    assert board.armed() and board.faults() & ~256 == 0
