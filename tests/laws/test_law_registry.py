"""The law registry: laws are named once (codegen/laws/registry.py); a law from a user's file or an
installed package flies, builds and is refused like a built-in one."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_cli
from quadgen import cli
from quadgen.codegen.laws import registry

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "my_law.py"
COMMANDS = ("sim", "build", "sil", "pil", "robust", "bench", "flash")


def user_law(tmp_path: Path, text: str, name: str) -> Path:
    """A law file outside the package."""
    folder = tmp_path / "laws"
    folder.mkdir(exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def test_every_place_that_lists_laws_reads_the_registry(config):
    from quadgen.codegen.robust import badinput
    from quadgen.codegen.laws import LAWS
    assert LAWS == registry.LAWS == tuple(r.name for r in registry.records()[:len(LAWS)])
    assert {"backstepping", "fl-lqi", "smc", "pid"} <= set(LAWS)
    for name in LAWS:
        rec = registry.record(name)
        assert set(config.gains[rec.key]) == set(rec.defaults)   # the defaults come from the record
        assert badinput.BASE["gains"][rec.key] == dict(rec.defaults)
    parser = cli.make_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for command in COMMANDS:
        text = sub.choices[command].format_help()
        assert all(name in text for name in LAWS), command


def test_unknown_law_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["sim", "--law", "nosuchlaw", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown law 'nosuchlaw': choose one of backstepping, fl-lqi, smc, pid" in err[0]
    assert not out.exists()


FULL_STEP_HEAD = '''
import casadi as ca
from quadgen.codegen.laws.registry import FullStep, LawRecord

def functions(command):
    X, r, m, a = ca.SX.sym("state", 12), ca.SX.sym("reference", 12), ca.SX.sym("memory", 10), ca.SX.sym("att", 4)
    return (ca.Function("s", [X, r, m], [command(X), m]), ca.Function("a", [X, a, m], [command(X), m]))
'''
BROKEN = {
    "syntax error": ("LAW = (\n", "syntax error"),
    "no record": ("x = 1\n", "defines no law: give LAW = LawRecord("),
    "wrong output shape": (FULL_STEP_HEAD + '''
def build(ctx):
    step, att = functions(lambda X: X[:9])
    return FullStep(step=step, attitude_step=att, gains={})
LAW = LawRecord(name="shape", schema={}, defaults={}, full_step=build)
''', "step 's' has inputs [12, 12, 10] and outputs [9, 10]; the C interface needs (state[12], reference[12], "
     "memory[10]) -> (command[10], memory_next[10])"),
    "nan gain": (EXAMPLE.read_text().replace('"z": [3.0, 1.0, 2.0]', '"z": [float("nan"), 1.0, 2.0]')
                 .replace('name="my-law"', 'name="nan-law"'), "[gains.nan_law] z[0]: must be finite, got nan"),
    "nan in the flown gains": (FULL_STEP_HEAD + '''
def build(ctx):
    step, att = functions(lambda X: X[:10] * ctx.gains["k"])
    return FullStep(step=step, attitude_step=att, gains={"k": float("nan")})
LAW = LawRecord(name="flown-nan", schema={"k": lambda where, v: v}, defaults={"k": 1.0}, full_step=build)
''', "gain.k is nan: every gain must be finite"),
    "unsupported operation": (FULL_STEP_HEAD + '''
def build(ctx):
    step, att = functions(lambda X: ca.erf(X[:10]))
    return FullStep(step=step, attitude_step=att, gains={})
LAW = LawRecord(name="erf-law", schema={}, defaults={}, full_step=build)
''', "s: instruction 1 is 'erf', which the emitter does not support"),
    "builder raises": (FULL_STEP_HEAD + '''
def build(ctx):
    return FullStep(step=ctx.gains["missing"], attitude_step=None, gains={})
LAW = LawRecord(name="raises", schema={}, defaults={}, full_step=build)
''', "building it failed (line 10): KeyError: 'missing'"),
}


@pytest.mark.parametrize("case", list(BROKEN))
@pytest.mark.parametrize("command", ["sim", "build"])
def test_a_broken_law_file_is_one_line_naming_it(tmp_path, capsys, case, command):
    text, message = BROKEN[case]
    text = re.sub(r'name="([a-z-]+)"', rf'name="\1-{command}"', text)  # a name is registered once per process
    message = message.replace("nan_law", f"nan_law_{command}")
    path = user_law(tmp_path, text, name=f"{case.replace(' ', '_')}_{command}.py")
    out = tmp_path / "out"
    assert cli.main([command, "--law", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert str(path) in lines[0] and message in lines[0], lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert not out.exists()


def test_user_gains_are_validated_by_the_laws_own_schema(tmp_path, capsys, example_law):
    from quadgen.codegen.model.params import default_config_path, load_config
    path = example_law
    rec = registry.record(str(path))
    params = tmp_path / "p.toml"
    params.write_text(default_config_path().read_text() + f"\n[gains.{rec.key}]\nz = [3.0, 0.0, 1.0]\n")
    out = tmp_path / "out"
    assert cli.main(["sim", "--law", str(path), "--params", str(params), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"quadgen sim: error: p.toml: [gains.{rec.key}] z[1]: must be > 0, got 0"]
    params.write_text(default_config_path().read_text() + f"\n[gains.{rec.key}]\nz = [5.0, 0.7, 1.0]\n")
    cfg = load_config(params)
    assert cfg.law_gains(rec.name)["z"] == (5.0, 0.7, 1.0)
    assert cfg.law_gains(rec.name)["xy"] == tuple(rec.defaults["xy"])  # the rest from the record


@pytest.mark.slow
def test_an_installed_package_registers_a_law_by_entry_point(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "extra_law.py").write_text(EXAMPLE.read_text().replace('name="my-law"', 'name="ep-law"'))
    dist = site / "extra_law-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: extra-law\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[quadgen.laws]\nep-law = extra_law:LAW\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "out"
    listed = subprocess.run([sys.executable, "-m", "quadgen.cli", "sim", "--help"], capture_output=True, text=True,
                            env=env, timeout=600)
    assert "smc,pid,ep-law,all" in listed.stdout.replace("\n", "").replace(" ", "")  # `all` includes it
    done = subprocess.run([sys.executable, "-m", "quadgen.cli", "sim", "--law", "ep-law", "--duration", "0.2",
                           "--out", str(out), "--json"], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    assert [row["law"] for row in json.loads(done.stdout)] == ["ep-law"]
    assert (out / "ep-law.csv").exists()


def test_a_channel_design_from_a_file_flies_the_seed_to_the_goal(example_law):
    from quadgen.codegen.laws.gate import flight_gate
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import load_config
    law = build_law(str(example_law), load_config())
    assert law.name == "my-law" and law.origin.endswith("my_law.py")
    metrics = flight_gate(law)  # GateError if it misses the goal
    assert max(metrics["rms_x"], metrics["rms_y"], metrics["rms_z"]) < 0.05


@pytest.mark.slow
def test_a_law_from_a_file_builds_both_back_ends_and_is_benched(tmp_path, example_law):
    """The user's law through the build (gate, both back ends, .elf) and the chip benchmark."""
    path = example_law
    for numeric in ("float", "fixed"):
        built = run_cli("build", "--law", str(path), "--numeric", numeric, "--out", str(tmp_path / "build"))
        assert built.returncode == 0, built.stderr
        assert (tmp_path / "build" / f"qg_my_law_{numeric}" / "qg_law.c").exists() and "elf: " in built.stdout
    bench = run_cli("bench", "--law", str(path), "--numeric", "fixed", "--out", str(tmp_path / "bench"), "--json")
    assert bench.returncode == 0, bench.stderr
    rows = json.loads(bench.stdout)
    assert [(r["law"], r["numeric"]) for r in rows] == [("my-law", "fixed")] and rows[0]["cycles"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("numeric", ["float", "fixed"])
def test_a_law_from_a_file_passes_sil_within_the_builtin_laws_limits(tmp_path, example_law, numeric):
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.sim.metrics import compute_metrics
    from quadgen.codegen.model.params import load_config
    from quadgen.codegen.sim.scenarios import make_scenario
    from quadgen.codegen.sim.sil import sil_flight
    from quadgen.codegen.sim import simulate
    from expected import SIL_TOLERANCE as TOLERANCE

    law, scenario = build_law(str(example_law), load_config()), make_scenario("seed")
    sim = compute_metrics(simulate(law, scenario))
    sil = compute_metrics(sil_flight(law, numeric, scenario, tmp_path, sanitize=True))
    for axis in "xyz":
        a, b = sim[f"rms_{axis}"], sil[f"rms_{axis}"]
        assert abs(b - a) < TOLERANCE[numeric] * a


@pytest.mark.slow
def test_monte_carlo_workers_load_the_law_file_themselves(tmp_path, example_law):
    """robust's worker processes are spawned (no fork): each builds the law from its file again."""
    done = run_cli("robust", "--law", str(example_law), "--runs", "2", "--workers", "2", "--duration", "12",
                   "--out", str(tmp_path / "mc"), "--json", "--no-progress")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert list(summary["laws"]) == ["my-law"] and summary["laws"]["my-law"]["runs"] == 2
