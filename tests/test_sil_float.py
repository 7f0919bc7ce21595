"""SIL: the host-compiled float C flies the seed scenario like the CasADi law in the simulator."""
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
def test_float_sil_seed_rms_within_1_percent_of_sim(name, tmp_path):
    law, scenario = build_law(name, load_config()), make_scenario("seed")
    sim = compute_metrics(simulate(law, scenario))
    sil = compute_metrics(sil_flight(law, "float", scenario, tmp_path, sanitize=True))
    for axis in "xyz":
        a, b = sim[f"rms_{axis}"], sil[f"rms_{axis}"]
        print(f"{name} rms_{axis}: sim {a * 100:.4f} cm, sil {b * 100:.4f} cm, ratio {b / a:.6f}")
        assert abs(b - a) < 0.01 * a
