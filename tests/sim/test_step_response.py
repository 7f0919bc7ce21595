"""The step-response metrics (quadgen.codegen.sim.stepresponse) against closed forms: the
second-order response's overshoot exp(-zeta pi / sqrt(1 - zeta^2)), peak time pi / wd and
10-90 % rise time from its roots; a first-order lag's tau ln 9; interpolation between coarse
samples; the window's end."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from expected import second_order
from quadgen.codegen.sim.stepresponse import StepResponseError, step_metrics


@pytest.mark.parametrize("zeta,wn,amp,gain,start", [(0.3, 12.0, 0.2, 1.0, 0.0), (0.6, 8.0, -0.1, 0.95, 0.05),
                                                    (0.8, 20.0, 0.35, 1.02, -0.1)])
def test_metrics_match_closed_form_second_order(zeta, wn, amp, gain, start):
    t = np.arange(0.0, 12.0 / (zeta * wn) + 2.0, 1e-3)
    y = second_order(t, zeta, wn, amp, gain, start)
    target = start + amp
    m = step_metrics(t, y, target)
    wd = wn * math.sqrt(1 - zeta**2)
    os_exact = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert m.overshoot_pct == pytest.approx(os_exact, abs=0.01)
    assert m.t_peak == pytest.approx(math.pi / wd, abs=1.5e-3)
    assert m.ss_error == pytest.approx(amp * (1 - gain), abs=1e-6)
    assert m.final == pytest.approx(start + amp * gain, abs=1e-6)
    # rise time 0 -> 100 %: (pi - acos zeta) / wd exactly
    m100 = step_metrics(t, y, target, rise=(0.0, 1.0))
    assert m100.rise_time == pytest.approx((math.pi - math.acos(zeta)) / wd, abs=1e-4)
    # 10 -> 90 %: the roots of the closed form
    f = lambda tt, lvl: second_order(np.array([tt]), zeta, wn)[0] - lvl  # noqa: E731
    t10 = brentq(f, 0.0, math.pi / wd, args=(0.1,))
    t90 = brentq(f, 0.0, math.pi / wd, args=(0.9,))
    assert m.rise_time == pytest.approx(t90 - t10, abs=1e-4)


def test_no_overshoot_first_order():
    t = np.arange(0, 3, 1e-3)
    y = 1 - np.exp(-t / 0.1)
    m = step_metrics(t, y, 1.0)
    assert m.overshoot_pct == pytest.approx(0.0, abs=1e-6)
    assert m.rise_time == pytest.approx(0.1 * math.log(9), abs=1e-4)  # tau ln 9


def test_rise_time_interpolated_between_coarse_samples():
    # a 250 Hz record of a first-order lag (tau 50 ms): the 10 % and 90 % crossings fall between
    # samples; interpolated, the rise time is within the chord's error of tau ln 9, far inside a sample
    tau, dt = 0.05, 0.004
    t = np.arange(0.0, 1.0, dt)
    m = step_metrics(t, 1.0 - np.exp(-t / tau), 1.0)
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=2e-4)
    assert abs(m.rise_time - tau * math.log(9)) < dt / 10


def test_window_end_and_step_time():
    # the record runs on past t_end (the motors off: the response falls back); the steady state
    # is taken inside the window only, and the step at t_step, not at the record's start
    t = np.arange(0.0, 4.0, 1e-3)
    y = np.where(t < 1.0, 0.0, 1.0 - np.exp(-(t - 1.0) / 0.1))
    y = np.where(t > 3.0, 0.0, y)
    m = step_metrics(t, y, 1.0, t_step=1.0, t_end=3.0)
    assert m.final == pytest.approx(1.0, abs=1e-6)
    assert m.ss_error == pytest.approx(0.0, abs=1e-6)
    assert m.rise_time == pytest.approx(0.1 * math.log(9), abs=1e-4)
    with_tail = step_metrics(t, y, 1.0, t_step=1.0)
    assert with_tail.final < 0.5       # without the window, the fall pulls the steady state down


def test_too_short_a_record_is_refused():
    with pytest.raises(StepResponseError, match="at least 3 samples"):
        step_metrics([0.0, 1.0], [0.0, 1.0], 1.0)
    with pytest.raises(StepResponseError, match="fewer than 3 samples"):
        step_metrics(np.arange(10.0), np.arange(10.0), 1.0, t_step=8.5)
