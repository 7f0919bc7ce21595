"""qg_command_is_valid: a non-finite command (float) or an input clamped to its declared range (fixed)."""
from __future__ import annotations

import numpy as np

from quadgen.codegen.build import host as hostbuild
from quadgen.codegen.emit.envelope import sample
from quadgen.codegen.laws import build_law
from quadgen.codegen.model.params import load_config
from quadgen.codegen.sim.sil import build_host_controller


def _points(law, n=4):
    pts = sample(law, n, seed=3)
    return pts["state"], pts["reference"], pts["memory"]


def test_float_nan_input_gives_an_invalid_command(tmp_path):
    law = build_law("smc", load_config())
    exe = build_host_controller(law, "float", tmp_path, sanitize=True)
    x, r, m = _points(law)
    x[1, 7] = np.nan
    _, _, valid = hostbuild.batch(exe, x, r, m)
    assert valid.tolist() == [1.0, 0.0, 1.0, 1.0]


def test_fixed_input_outside_the_envelope_is_clamped_and_reported(tmp_path):
    law = build_law("smc", load_config())
    exe = build_host_controller(law, "fixed", tmp_path, sanitize=True)
    x, r, m = _points(law)
    x[2, 9] = 3 * law.config.envelope["max_rate"]      # a body rate beyond the envelope
    r[3, 2] = x[3, 2] + 2 * law.config.envelope["max_pos_error"]  # a position error beyond it
    u, _, valid = hostbuild.batch(exe, x, r, m)
    assert valid.tolist() == [1.0, 1.0, 0.0, 0.0]
    assert np.all(np.isfinite(u))
