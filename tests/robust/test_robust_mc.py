"""Monte Carlo: deterministic draws, exact nominal reproduction, resume, failures with reasons,
the SMC steady offset under mass mismatch, executor independence."""
import json
import math

import numpy as np
import pytest

from quadgen.codegen import robust
from quadgen.errors import ConfigError
from quadgen.codegen.sim.metrics import compute_metrics, position_error
from quadgen.codegen.robust.report import smc_predicted_offset
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim import plant_param_vector, simulate

SHORT = 12.0  # s: the seed scenario's metrics start at 10 s


def _key(s):
    return robust.settings_key(s, robust._config(s.params))


def test_draw_is_deterministic_and_within_bounds(config):
    s = robust.make_settings(mismatch=0.3, wind=6.0, noise=True, seed=11)
    for k in range(50):
        d = robust.draw(s, k, config.quad, 60.0)
        assert d == robust.draw(s, k, config.quad, 60.0)
        for name in robust.MISMATCHED:
            assert 0.7 <= d.factors[name] <= 1.3
            assert d.plant[name] == config.quad[name] * d.factors[name]
        for name in set(config.quad) - set(robust.MISMATCHED):
            assert d.plant[name] == config.quad[name]  # g, l, Jr, rotor limits are not drawn
        assert d.tau_rotor == 0 or robust.TAU_ROTOR_MIN <= d.tau_rotor <= robust.TAU_ROTOR_MAX
        assert all(0 <= g.start and g.start + g.length <= 60.0 and 3.0 <= g.amplitude <= 6.0 for g in d.wind.gusts)
        hi = np.radians([s.imu.angle_bias_deg] * 3 + [s.imu.rate_bias_dps] * 3)
        assert np.all(np.abs(d.imu_bias) <= hi)
    draws = [robust.draw(s, k, config.quad, 60.0) for k in range(50)]
    assert len({d.factors["m"] for d in draws}) == 50  # runs differ
    # the spread really uses the bounds (50 uniform draws on +-0.3: min < 0.8 and max > 1.2 w.p. > 0.99)
    ms = [d.factors["m"] for d in draws]
    assert min(ms) < 0.8 and max(ms) > 1.2
    # common random numbers: the wind and noise flags do not change run k's plant
    calm = robust.make_settings(mismatch=0.3, wind=0.0, noise=False, seed=11)
    assert robust.draw(calm, 7, config.quad, 60.0).plant == draws[7].plant
    other_seed = robust.make_settings(mismatch=0.3, seed=12)
    assert robust.draw(other_seed, 7, config.quad, 60.0).plant != draws[7].plant


@pytest.mark.parametrize("law_name", ["backstepping", "smc"])
def test_zero_mismatch_zero_noise_reproduces_the_nominal_flight_exactly(laws, law_name):
    s = robust.make_settings(mismatch=0.0, wind=0.0, noise=False, tau_max=0.0, duration=SHORT)
    rec = robust.run_job(robust.Job(s, _key(s), law_name, 3))
    nominal = compute_metrics(simulate(laws[law_name], make_scenario("seed"), SHORT))
    for k, v in nominal.items():
        assert rec["metrics"][k] == v or (math.isnan(v) and rec["metrics"][k] is None), k
    assert rec["ok"] and rec["reasons"] == []


def test_resume_skips_finished_runs(tmp_path, monkeypatch):
    s = robust.make_settings(mismatch=0.2, duration=SHORT, seed=5)
    executed = []
    real = robust.run_job

    def counting(job):
        executed.append((job.law, job.run))
        return real(job)

    monkeypatch.setattr(robust, "run_job", counting)

    def interrupt_after_two(rec, seen=[]):
        seen.append(rec)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        robust.sweep(s, ("smc",), 4, tmp_path, progress=False, on_record=interrupt_after_two)
    assert len(robust.read_records(tmp_path / robust.RUNS_FILE)) == 2
    assert not (tmp_path / robust.SUMMARY_FILE).exists()
    executed.clear()
    # an interrupted write can leave half a line behind: it is ignored and not glued to the next
    with open(tmp_path / robust.RUNS_FILE, "a") as fh:
        fh.write('{"key": "' + _key(s) + '", "law": "smc", "ru')
    summary = robust.sweep(s, ("smc",), 5, tmp_path, progress=False)
    assert sorted(executed) == [("smc", 2), ("smc", 3), ("smc", 4)]
    assert summary["laws"]["smc"]["runs"] == 5
    assert sorted(r["run"] for r in robust.read_records(tmp_path / robust.RUNS_FILE)) == [0, 1, 2, 3, 4]
    executed.clear()
    robust.sweep(s, ("smc",), 5, tmp_path, progress=False)
    assert executed == []
    # other settings are other runs: nothing is reused
    s2 = robust.make_settings(mismatch=0.1, duration=SHORT, seed=5)
    robust.sweep(s2, ("smc",), 1, tmp_path, progress=False)
    assert executed == [("smc", 0)]
    for name in (robust.SUMMARY_FILE, robust.TABLE_FILE, robust.BOXPLOT_FILE):
        assert (tmp_path / name).stat().st_size > 0


def test_impossible_cases_are_failures_with_their_reasons(tmp_path):
    # a 60 m/s wind pushes with 0.5 rho CdA v^2 = 110 N against at most 4 b omega_max^2 = 15 N of thrust
    s = robust.make_settings(mismatch=0.0, wind=60.0, duration=SHORT)
    summary = robust.sweep(s, ("backstepping",), 2, tmp_path, progress=False)
    e = summary["laws"]["backstepping"]
    assert e["successes"] == 0 and len(e["failures"]) == 2
    for f in e["failures"]:
        assert any(r.startswith("never converged within 5 cm") for r in f["reasons"])
        assert f["draw"]["wind_mps"] == 60.0 and f["draw"]["factors"]["m"] == 1.0
    # mismatch 0.9: a plant with a tenth of the model's thrust coefficient can't hover
    heavy = robust.make_settings(mismatch=0.9, duration=SHORT, seed=0)
    rec = robust.run_job(robust.Job(heavy, _key(heavy), "backstepping", 1))
    assert rec["draw"]["factors"]["b"] < 0.25 and not rec["ok"]
    assert any("saturated" in r and "continuously" in r for r in rec["reasons"])
    text = (tmp_path / robust.TABLE_FILE).read_text()
    assert "run 0: never converged" in text


def test_smc_keeps_a_steady_offset_under_mass_mismatch(laws, config):
    """SMC has no integrator: with a plant 20 % heavier the z error settles where the reaching law
    K c e + Q sat(c e / boundary) supplies the missing g * 0.2; the integrating laws remove it."""
    g = config.gains["smc"]
    for dm in (0.2, -0.2):
        heavier = plant_param_vector({**config.quad, "m": config.quad["m"] * (1 + dm)})
        offsets = {}
        for name, law in laws.items():
            f = simulate(law, make_scenario("seed"), plant_params=heavier)
            offsets[name] = float(np.mean(position_error(f)[f.t > f.settle_time, 2]))
        predicted = float(smc_predicted_offset(dm, g["z"], g["boundary"], config.quad["g"]))
        assert abs(predicted) > 0.15
        assert offsets["smc"] == pytest.approx(predicted, rel=0.03)
        assert abs(offsets["backstepping"]) < 1e-3 and abs(offsets["fl-lqi"]) < 1e-3


@pytest.mark.slow
def test_the_pool_flies_the_same_runs_as_one_process(tmp_path):
    s = robust.make_settings(mismatch=0.2, wind=4.0, noise=True, duration=SHORT, seed=2)
    one = robust.sweep(s, ("fl-lqi",), 4, tmp_path / "one", workers=1, progress=False)
    two = robust.sweep(s, ("fl-lqi",), 4, tmp_path / "two", workers=2, progress=False)
    def by_run(d):
        return {r["run"]: (r["metrics"], r["draw"]) for r in robust.read_records(d / robust.RUNS_FILE)}
    assert by_run(tmp_path / "one") == by_run(tmp_path / "two")
    assert one["laws"] == two["laws"]


@pytest.mark.slow
def test_dask_executor_flies_the_same_runs(tmp_path):
    """Runs only where the optional extra is installed (pip install 'quadgen[dask]')."""
    distributed = pytest.importorskip("dask.distributed")
    s = robust.make_settings(mismatch=0.2, duration=SHORT, seed=2)
    local = robust.sweep(s, ("smc",), 2, tmp_path / "local", workers=1, progress=False)
    from quadgen import cli
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True) as cluster:
        url = cluster.scheduler_address.replace("tcp://", "dask://")
        assert cli.main(["robust", "--law", "smc", "--runs", "2", "--duration", str(SHORT), "--seed", "2",
                         "--mismatch", "0.2", "--executor", url, "--out", str(tmp_path / "dask"), "--no-progress"]) == 0
    remote = json.loads((tmp_path / "dask" / robust.SUMMARY_FILE).read_text())
    assert local["laws"] == remote["laws"]


def test_rotor_lag_below_four_plant_steps_is_flown_as_instant(laws, config):
    """Why TAU_ROTOR_MIN: RK4 at 100 us is unstable on the rotor lag for tau < 36 us (the vector is
    built by hand: plant_param_vector refuses it)."""
    law = laws["backstepping"]
    too_fast = np.append(plant_param_vector(config.quad)[:-1], 3e-5)
    fast = simulate(law, make_scenario("hover"), 1.0, plant_params=too_fast)
    ok = simulate(law, make_scenario("hover"), 1.0, plant_params=plant_param_vector(config.quad, robust.TAU_ROTOR_MIN))
    assert not np.all(np.isfinite(fast.state)) and np.all(np.isfinite(ok.state))
    # seed 0, run 425 drew tau = 30 us and diverged for all three laws before the floor
    d = robust.draw(robust.make_settings(), 425, config.quad, 60.0)
    assert d.tau_rotor == 0.0
    with pytest.raises(ConfigError, match=r"rotor time constant 3e-05 s .* unstable"):
        plant_param_vector(config.quad, 3e-5)
    with pytest.raises(ConfigError, match="rotor time constant nan"):
        plant_param_vector(config.quad, float("nan"))
    short = robust.make_settings(mismatch=0.0, tau_max=robust.TAU_ROTOR_MAX * 0.999 / 1000)
    assert all(robust.draw(short, k, config.quad, 60.0).tau_rotor == 0.0 for k in range(20))


@pytest.mark.parametrize("n", [1, 2, 40])
def test_summary_percentiles_and_rates_come_from_the_records(config, tmp_path, n):
    from quadgen.codegen.robust.report import format_table, summarise, write_reports
    rng = np.random.default_rng(n)
    recs = []
    for k in range(n):
        ok = bool(rng.uniform() < 0.7)
        m = {f"rms_{a}": float(rng.lognormal(-5, 1)) for a in "xyz"}
        m["mean_z"] = float(rng.normal(0, 0.05))
        recs.append({"law": "smc", "run": k, "ok": ok, "reasons": [] if ok else ["never converged within 5 cm (x)"],
                     "metrics": m, "draw": {"factors": {"m": float(rng.uniform(0.8, 1.2)), "b": float(rng.uniform(0.8, 1.2)),
                                                        "Ixx": 1.0, "Iyy": 1.0, "Izz": 1.0, "d": 1.0},
                                            "tau_rotor_ms": 1.0, "wind_mps": 0.0}})
    s = robust.make_settings()
    summary = summarise(recs, ("smc",), n, s, config, "k")
    e = summary["laws"]["smc"]
    assert e["successes"] == sum(r["ok"] for r in recs) and e["runs"] == n
    assert e["success_rate"] == pytest.approx(e["successes"] / n)
    for a in "xyz":
        vals = [r["metrics"][f"rms_{a}"] for r in recs]
        assert [e["rms_m"][a][f"p{p}"] for p in (50, 90, 99)] == list(np.percentile(vals, [50, 90, 99]))
    assert e["failure_kinds"]["not converged"] == n - e["successes"] == len(e["failures"])
    assert e["z_offset"]["abs_max_cm"] == pytest.approx(100 * max(abs(r["metrics"]["mean_z"]) for r in recs))
    assert "| smc | %d |" % n in format_table(summary)
    write_reports(summary, recs, tmp_path)
    assert json.loads((tmp_path / robust.SUMMARY_FILE).read_text())["laws"]["smc"]["runs"] == n
