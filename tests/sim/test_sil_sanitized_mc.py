"""The generated C under ASan/UBSan over Monte Carlo inputs: mismatched plants, wind,
IMU noise and bias, rotor lag. The sanitized host build flies each draw in closed loop; any
sanitizer finding aborts the harness (-fno-sanitize-recover=all) and fails the test, and the C
flight must match the CasADi law's flight of the same draw as closely as SIL does on the seed."""
import numpy as np
import pytest

from quadgen.codegen import robust

from quadgen.codegen.robust import wind as windmod
from quadgen.codegen.build.host import Controller
from quadgen.codegen.laws import LAWS
from quadgen.codegen.sim.metrics import compute_metrics
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim.sil import build_host_controller
from quadgen.codegen.sim import fly_external, plant_param_vector, simulate

DURATION = 12.0
RUNS = (0, 1)
TOLERANCE = {"float": 0.01, "fixed": 0.10}  # SIL vs sim RMS, as the seed-scenario SIL tests


def draw_inputs(law, run):
    settings = robust.make_settings(mismatch=0.2, wind=5.0, noise=True, seed=7)
    n = int(round(DURATION * law.ctrl_rate))
    d = robust.draw(settings, run, law.config.quad, DURATION)
    return {"plant_params": plant_param_vector(d.plant, d.tau_rotor),
            "noise": robust.imu_noise(d, n, settings.imu),
            "external": windmod.wind_disturbance(d.wind, np.arange(n) / law.ctrl_rate)}


@pytest.mark.slow
@pytest.mark.parametrize("numeric", ["float", "fixed"])
@pytest.mark.parametrize("law_name", LAWS)
def test_sanitized_c_flies_monte_carlo_draws(laws, tmp_path, law_name, numeric):
    law = laws[law_name]
    scenario = make_scenario("seed")
    exe = build_host_controller(law, numeric, tmp_path, sanitize=True)
    for run in RUNS:
        inputs = draw_inputs(law, run)
        reference = compute_metrics(simulate(law, scenario, DURATION, **inputs))
        with Controller(exe) as ctrl:
            flight = fly_external(lambda x, r: ctrl.step(x, r)[0], law, scenario, DURATION, **inputs)
        assert ctrl.proc.returncode == 0  # no sanitizer report, no leak
        m = compute_metrics(flight)
        assert m["finite"] == 1.0
        for axis in "xyz":
            sim_rms, c_rms = reference[f"rms_{axis}"], m[f"rms_{axis}"]
            assert abs(c_rms - sim_rms) <= TOLERANCE[numeric] * sim_rms, (run, axis, sim_rms, c_rms)
