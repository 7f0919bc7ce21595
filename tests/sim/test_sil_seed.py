"""SIL: the host-compiled C (under ASan/UBSan) flies the seed scenario like the CasADi law in the
simulator: RMS error per axis within 1 % (float) and 10 % (fixed) of the simulated one."""
from __future__ import annotations

import pytest

from expected import SIL_TOLERANCE as TOLERANCE
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.sim.metrics import compute_metrics
from quadgen.codegen.model.params import load_config
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim.sil import sil_flight
from quadgen.codegen.sim import simulate

_SIM: dict[str, tuple] = {}


def _law_and_sim(name):
    """The law and the simulator's seed metrics, once per law (both back ends compare with them)."""
    if name not in _SIM:
        law = build_law(name, load_config())
        _SIM[name] = law, compute_metrics(simulate(law, make_scenario("seed")))
    return _SIM[name]


@pytest.mark.slow
@pytest.mark.parametrize("numeric", list(TOLERANCE))
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xdist_group(f"sil-seed-{n}")) for n in LAWS])
def test_sil_seed_rms_matches_sim(name, numeric, tmp_path):
    (law, sim), scenario = _law_and_sim(name), make_scenario("seed")
    sil = compute_metrics(sil_flight(law, numeric, scenario, tmp_path, sanitize=True))
    for axis in "xyz":
        a, b = sim[f"rms_{axis}"], sil[f"rms_{axis}"]
        assert abs(b - a) < TOLERANCE[numeric] * a
