"""PIL against the law's own simulation: the same bench step, the same plant, the law's CasADi
attitude_step with perfect state at the same rate (the SIL reference, no board). The board adds
the MPU-6050 (noise, bias, DLPF), the estimator, the PWM quantisation and one tick of latency;
its tracking must stay within 15 % of the reference."""
from __future__ import annotations

import numpy as np
import pytest

from pil_support import build

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def test_pitch_step_tracking_within_15_percent_of_sil(fw):
    from quadgen.codegen.sim.stepresponse import step_metrics
    from quadgen.pil.driver import bench_reference, run_pil
    run = run_pil("smc", "float", "bench-pitch-step", duration=5.0, fw=fw)  # the step ~2.9 s after boot
    f = run.flight
    t_ref, _, theta_ref = bench_reference(fw.law, f.t[-1], run.step_time, "theta", run.amplitude)
    pil = run.step_response()
    sil = step_metrics(t_ref, theta_ref, run.amplitude, t_step=run.step_time, t_end=run.disarm_time)
    window = (f.t >= run.step_time) & (f.t < run.step_time + 2.0)
    e_pil = f.state[window, 7] - run.amplitude
    e_sil = np.interp(f.t[window], t_ref, theta_ref) - run.amplitude
    rms_pil, rms_sil = np.sqrt(np.mean(e_pil ** 2)), np.sqrt(np.mean(e_sil ** 2))
    assert rms_pil == pytest.approx(rms_sil, rel=0.15)
    assert pil.rise_time == pytest.approx(sil.rise_time, rel=0.15)
