"""The float C of every law agrees with the CasADi law at 10,000 random points of the envelope.

Inputs are drawn inside the declared envelope and rounded to float32 (what the C receives);
CasADi evaluates the same rounded inputs in double. The error of each output is measured
relative to max(|value|, that output's full scale over the sample): plain relative error is
meaningless where an output crosses zero (U2..U4)."""
from __future__ import annotations

import numpy as np
import pytest

from emit_helpers import compare
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.model.params import load_config


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS)
def test_float_c_matches_casadi(name, attitude, tmp_path):
    law = build_law(name, load_config())
    c, ref, valid = compare(law, "float", tmp_path, attitude)
    assert np.all(np.isfinite(ref)) and np.all(valid == 1.0)
    scale = np.maximum(np.abs(ref), np.abs(ref).max(axis=0))
    rel = np.abs(c - ref) / np.where(scale > 0, scale, 1.0)
    worst = rel.max(axis=0)
    assert worst.max() < 1e-4, f"outputs {np.flatnonzero(worst >= 1e-4)} exceed 1e-4"
