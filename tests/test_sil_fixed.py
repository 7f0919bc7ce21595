"""SIL: the host-compiled fixed-point C flies the seed scenario within 10% of the simulated RMS error."""
from __future__ import annotations

import pytest

from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.metrics import compute_metrics
from quadgen.codegen.params import load_config
from quadgen.codegen.scenarios import make_scenario
from quadgen.codegen.sil import sil_flight
from quadgen.codegen.sim import simulate


@pytest.mark.slow
@pytest.mark.parametrize("name", LAWS)
def test_fixed_sil_seed_rms_within_10_percent_of_sim(name, tmp_path):
    law, scenario = build_law(name, load_config()), make_scenario("seed")
    sim = compute_metrics(simulate(law, scenario))
    sil = compute_metrics(sil_flight(law, "fixed", scenario, tmp_path, sanitize=True))
    for axis in "xyz":
        a, b = sim[f"rms_{axis}"], sil[f"rms_{axis}"]
        print(f"{name} rms_{axis}: sim {a * 100:.4f} cm, fixed sil {b * 100:.4f} cm, ratio {b / a:.6f}")
        assert abs(b - a) < 0.10 * a
