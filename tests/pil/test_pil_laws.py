"""The other laws and the fixed-point back end on the PIL bench: the same firmware platform,
the same step, zero overruns at the built rate."""
from __future__ import annotations

import numpy as np
import pytest

from pil_support import build

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("law,numeric", [("smc", "fixed"), ("fl-lqi", "float"), ("backstepping", "fixed")])
def test_pitch_step_other_laws_and_fixed_point(tmp_path_factory, law, numeric):
    _flies_the_step(law, numeric, build(tmp_path_factory, law=law, numeric=numeric))


def _flies_the_step(law: str, numeric: str, fw) -> None:
    """The bench pitch step: settled within 1 deg, rise < 0.5 s, overshoot < 25 %, no overrun."""
    from quadgen.pil.driver import run_pil
    run = run_pil(law, numeric, "bench-pitch-step", duration=5.5, fw=fw)  # the step comes ~3.7 s after power-on (bootloader, calibration, spool)
    f = run.flight
    m = run.step_response()
    late = (f.t > run.step_time + 0.8) & (f.t < f.t[-1] - 0.1)
    assert np.degrees(np.abs(f.state[late, 7] - run.amplitude)).max() < 1.0
    assert m.rise_time < 0.5 and m.overshoot_pct < 25.0, m
    assert run.named("ovr")[-1][1] == 0.0


def test_pitch_step_of_a_law_from_a_file_fixed_point(tmp_path_factory, example_law):
    """A user's law (the documented example, a copy outside the package) through the fixed back end
    and the same firmware platform: the bench step within the built-in laws' limits (its own
    build: no other test flies this law's firmware)."""
    _flies_the_step(str(example_law), "fixed", build(tmp_path_factory, law=str(example_law), numeric="fixed",
                                                      name="fw_my_law_fixed"))
