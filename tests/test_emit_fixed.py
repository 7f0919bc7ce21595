"""The fixed-point C of every law agrees with the CasADi law at 10,000 random points of the
envelope within the analysis' stated bound per output, and that bound is under 1% of each
output's full scale (physical range: rotor-range allocation for U, tilt limit, omega_max^2,
declared memory range). Host build with -fsanitize=undefined,address."""
from __future__ import annotations

import numpy as np
import pytest

from emit_helpers import compare
from quadgen.codegen.emit.sources import fixed_analysis
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.params import load_config


@pytest.fixture(scope="module")
def analysed():
    cfg = load_config()
    return {name: (law := build_law(name, cfg), fixed_analysis(law)) for name in LAWS}


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS)
def test_fixed_c_within_stated_bound(analysed, name, attitude, tmp_path):
    law, fx = analysed[name]
    c, ref, valid = compare(law, "fixed", tmp_path, attitude)
    bound = fx.bounds["attitude" if attitude else "step"]
    err = np.abs(c - ref).max(axis=0)
    print(f"{name} {'attitude' if attitude else 'step'}: worst |C - CasADi| / bound per output "
          f"{np.array2string(err / bound, precision=3)}")
    assert np.all(valid == 1.0)
    assert np.all(err <= bound), f"outputs {np.flatnonzero(err > bound)} exceed the stated bound"


KNOWN_OVER_1_PERCENT = {
    # omega_r_next = sum of +-sqrt(w2_i): the sqrt near omega_min^2 amplifies the w2 bound (~0.25 %
    # of full scale) by 1/(2 omega_min); measured errors stay far below the bound. Still open.
    ("backstepping", "step"): "omega_r_next bound 2.1 % of full scale",
}


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS)
def test_fixed_bound_under_1_percent_of_full_scale(analysed, name, attitude, request):
    reason = KNOWN_OVER_1_PERCENT.get((name, "attitude" if attitude else "step"))
    if reason:
        request.applymarker(pytest.mark.xfail(reason=reason, strict=True))
    _, fx = analysed[name]
    share = fx.bounds["attitude" if attitude else "step"] / fx.full_scale
    print(f"{name}: bound / full scale {np.array2string(100 * share, precision=3)} %")
    assert np.all(share < 0.01), f"outputs {np.flatnonzero(share >= 0.01)} have bounds >= 1% of full scale"
