"""The chapter's flight (section 4.4) with every law: the goal is RMS < 5 cm per axis after 10 s
with the command disturbances on. Plus the simulator's own consistency checks."""
import json
import math

import numpy as np
import pytest

from quadgen.codegen.laws import LAWS
from quadgen.codegen.sim.metrics import compute_metrics, convergence_time, goal_failures
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim import casadi_controller, fly_external, simulate
from conftest import run_cli


@pytest.fixture(scope="module")
def seed_flights(laws):
    scenario = make_scenario("seed")
    return {name: simulate(law, scenario) for name, law in laws.items()}


# the other frames' and scenarios' flights per law: a unit of work of their own on the test workers
OTHER_FLIGHTS = "sim-seed-scenario-other-flights"


@pytest.mark.parametrize("law_name", LAWS)
def test_seed_goal_met(seed_flights, law_name):
    flight = seed_flights[law_name]
    m = compute_metrics(flight)
    assert goal_failures(m) == []
    assert m["converge_time"] < 10.0
    assert m["saturation_share"] < 0.01
    # the disturbances really hit: the thrust kick at t = 20 s moves z by more than 1 cm
    k = np.searchsorted(flight.t, 20.0)
    window = slice(k, k + 2000)
    assert np.max(np.abs(flight.reference[window, 2] - flight.state[window, 2])) > 0.01


def test_seed_starts_where_the_chapter_says(seed_flights):
    f = seed_flights["smc"]
    assert np.allclose(f.state[0, :3], 0.0) and np.allclose(f.reference[0, :3], [2.0, 0.0, 0.0])
    assert f.reference[-1, 2] == pytest.approx(0.2 * f.t[-1])


def test_sgn_chatters_more_than_sat(config):
    from quadgen.codegen.laws import build_law
    import copy
    cfg = copy.deepcopy(config)
    cfg.gains["smc"]["switch"] = "sgn"
    scenario = make_scenario("seed")
    sat = compute_metrics(simulate(build_law("smc", config), scenario, duration=20.0))
    sgn = compute_metrics(simulate(build_law("smc", cfg), scenario, duration=20.0))
    assert sgn["chattering"] > 20 * sat["chattering"]


def test_chapter_rate_10khz(config):
    from quadgen.codegen.laws import build_law
    law = build_law("smc", config, ctrl_rate=10000)
    m = compute_metrics(simulate(law, make_scenario("seed"), duration=20.0))
    assert goal_failures(m) == []


def test_external_loop_matches_compiled_loop(laws):
    law = laws["fl-lqi"]
    scenario = make_scenario("seed")
    fast = simulate(law, scenario, duration=3.0)
    slow = fly_external(casadi_controller(law), law, scenario, duration=3.0)
    assert np.max(np.abs(fast.state - slow.state)) < 1e-9
    assert np.max(np.abs(fast.command - slow.command)) < 1e-7


def test_parameter_mismatch_changes_the_flight_without_recompiling(laws):
    from quadgen.codegen.sim import plant_param_vector
    law = laws["backstepping"]  # integral action: SMC without one keeps a steady offset
    heavier = plant_param_vector({**law.config.quad, "m": law.config.quad["m"] * 1.2})
    nominal = simulate(law, make_scenario("hover"))
    mismatch = simulate(law, make_scenario("hover"), plant_params=heavier)
    # a 20 % heavier plant than the law believes sags before the law catches it
    assert np.min(mismatch.state[:, 2] - nominal.state[:, 2]) < -0.01
    assert abs(mismatch.state[-1, 2] - 1.0) < 0.05


def test_rotor_lag_is_simulated(laws):
    from quadgen.codegen.sim import plant_param_vector
    law = laws["backstepping"]
    slow_rotors = plant_param_vector(law.config.quad, tau_rotor=0.05)
    lagged = compute_metrics(simulate(law, make_scenario("step"), plant_params=slow_rotors))
    ideal = compute_metrics(simulate(law, make_scenario("step")))
    assert lagged["max_x"] != pytest.approx(ideal["max_x"], rel=1e-3)


def test_convergence_time_definition():
    t = np.arange(0, 5, 0.001)
    err = np.where(t < 2.0, 1.0, 0.01)
    err[(t > 2.5) & (t < 2.6)] = 1.0  # leaves again: the 1 s hold restarts at 2.6
    assert convergence_time(t, err) == pytest.approx(2.6, abs=2e-3)
    assert math.isnan(convergence_time(t, np.ones_like(t)))


def test_sim_cli_outputs(tmp_path):
    out = tmp_path / "run"
    result = run_cli("sim", "--law", "smc", "--scenario", "hover", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    metrics = json.loads(result.stdout)
    assert metrics[0]["law"] == "smc" and metrics[0]["rms_z"] < 0.05
    header = (out / "smc.csv").read_text().splitlines()[0]
    assert header == ("t,x,y,z,vx,vy,vz,phi,theta,psi,dphi,dtheta,dpsi,x_d,y_d,z_d,psi_d,phi_d,theta_d,"
                      "U1,U2,U3,U4,w1,w2,w3,w4")
    rows = (out / "smc.csv").read_text().splitlines()
    assert len(rows) == 1 + 20000  # one row per 1 kHz tick over the 20 s hover
    summary = json.loads((out / "smc.json").read_text())
    assert summary["params"]["m"] == 0.52 and set(summary["params"]) >= {"Ixx", "omega_max"}
    for png in ("path3d.png", "xyz.png", "errors.png"):
        assert (out / png).stat().st_size > 20000


def test_sim_cli_rejects_a_rate_outside_its_range(tmp_path):
    for rate in ("1e-300", "50", "20000", "nan"):
        result = run_cli("sim", "--law", "smc", "--ctrl-rate", rate, "--out", str(tmp_path / "o"))
        assert result.returncode == 2, rate
        assert f"--ctrl-rate: '{rate}' is not a rate in Hz in [100, 10000]" in result.stderr, rate
        assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "o").exists()


def test_a_rate_that_does_not_divide_10_khz_flies_rk4_steps_under_100_us(config):
    """800 Hz (a rate the fixed-point firmware holds) has 12.5 plant steps of 100 us a period: it flies
    13 steps of 96.2 us. The plant is the same: a held command from the same state gives the same
    motion at 800 Hz ticks as at 1000 Hz ticks (RK4's local error at these steps is ~1e-12)."""
    from quadgen.codegen.model import NX
    from quadgen.codegen.sim import PLANT_STEP, PlantStepper, plant_param_vector, plant_step_for, substeps_for
    assert substeps_for(800.0) == 13 and plant_step_for(800.0) == pytest.approx(1 / 10400)
    assert substeps_for(1000.0) == 10 and plant_step_for(1000.0) == pytest.approx(PLANT_STEP)
    assert substeps_for(10000.0) == 1 and substeps_for(333.0) == 31
    pv = plant_param_vector(config.quad, tau_rotor=0.02)
    q = config.quad
    w2 = np.array([1.05, 0.95, 1.02, 0.98]) * q["m"] * q["g"] / (4 * q["b"])   # tilting, climbing, spinning
    x0 = np.zeros(NX + 4)
    x0[NX:] = math.sqrt(w2.mean())
    ends = []
    for rate, ticks in ((800.0, 160), (1000.0, 200)):   # 0.2 s either way
        stepper, x = PlantStepper(rate, pv, frame=config.frame), x0.copy()
        for _ in range(ticks):
            x = stepper.advance(x, w2, np.zeros(6))
        ends.append(x)
    assert np.max(np.abs(ends[0][:NX] - x0[:NX])) > 1e-2       # it moved
    np.testing.assert_allclose(ends[0], ends[1], rtol=0, atol=1e-8)


def test_sim_flies_the_seed_at_800_hz(laws):
    from quadgen.codegen.laws import build_law
    law = build_law("smc", laws["smc"].config, 800.0)
    m = compute_metrics(simulate(law, make_scenario("seed")))
    assert goal_failures(m) == [] and m["converge_time"] < 10.0


@pytest.mark.xdist_group(OTHER_FLIGHTS)
@pytest.mark.parametrize("law_name", LAWS)
def test_heavier_frame_flies_the_seed_with_the_default_gains(law_name):
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import bundled_config_path, load_config
    cfg = load_config(bundled_config_path("heavy450"))
    flight = simulate(build_law(law_name, cfg), make_scenario("seed"))
    assert flight.params["m"] == 1.2
    assert goal_failures(compute_metrics(flight)) == []


@pytest.mark.xdist_group(OTHER_FLIGHTS)
@pytest.mark.parametrize("law_name", LAWS)
def test_figure8_and_external_gusts_within_goal(laws, law_name):
    law = laws[law_name]
    figure8 = compute_metrics(simulate(law, make_scenario("figure8")))
    assert goal_failures(figure8) == []
    calm = compute_metrics(simulate(law, make_scenario("seed")))
    gusty = compute_metrics(simulate(law, make_scenario("seed", external=True)))
    assert goal_failures(gusty) == []
    # the 0.3 N gusts along x and -y really push the vehicle off the path
    assert gusty["max_x"] > 2 * calm["max_x"] and gusty["max_y"] > 2 * calm["max_y"]


def test_integral_sliding_surface_removes_the_mismatch_offset(config, laws):
    """The chapter's SMC keeps ~20 cm of altitude offset on a 20 % heavier plant; with an
    integral sliding surface (lambda_z > 0, an option) the offset is integrated away."""
    import copy

    from quadgen.codegen.laws import build_law
    from quadgen.codegen.sim.metrics import position_error
    from quadgen.codegen.sim import plant_param_vector
    cfg = copy.deepcopy(config)
    cfg.gains["smc"]["z"] = tuple(cfg.gains["smc"]["z"][:3]) + (1.0,)
    heavier = plant_param_vector({**config.quad, "m": config.quad["m"] * 1.2})
    offsets = {}
    for name, law in (("plain", laws["smc"]), ("integral", build_law("smc", cfg))):
        f = simulate(law, make_scenario("hover"), plant_params=heavier)
        offsets[name] = float(np.mean(position_error(f)[f.t > 15.0, 2]))
    assert offsets["plain"] > 0.15
    assert abs(offsets["integral"]) < 0.005
