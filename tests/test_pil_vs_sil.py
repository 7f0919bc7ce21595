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
    from quadgen.pil.driver import bench_reference, run_pil, step_metrics
    run = run_pil("smc", "float", "bench-pitch-step", duration=4.0, fw=fw)
    f = run.flight
    t_ref, _, theta_ref = bench_reference(fw.law, f.t[-1], run.step_time, "theta", run.amplitude)
    pil = step_metrics(f.t, f.state[:, 7], run.step_time, run.amplitude)
    sil = step_metrics(t_ref, theta_ref, run.step_time, run.amplitude)
    window = (f.t >= run.step_time) & (f.t < run.step_time + 2.0)
    e_pil = f.state[window, 7] - run.amplitude
    e_sil = np.interp(f.t[window], t_ref, theta_ref) - run.amplitude
    rms_pil, rms_sil = np.sqrt(np.mean(e_pil ** 2)), np.sqrt(np.mean(e_sil ** 2))
    print(f"PIL rise {pil['rise_time_s']:.3f} s OS {pil['overshoot_pct']:.1f} % rms {np.degrees(rms_pil):.3f} deg | "
          f"SIL rise {sil['rise_time_s']:.3f} s OS {sil['overshoot_pct']:.1f} % rms {np.degrees(rms_sil):.3f} deg")
    assert rms_pil == pytest.approx(rms_sil, rel=0.15)
    assert pil["rise_time_s"] == pytest.approx(sil["rise_time_s"], rel=0.15)
