"""Bad input everywhere, config side: the loader over mutated TOML files (hypothesis) either loads
or raises ConfigError naming the key; a sample of the bad files through `quadgen sim` exits 2 with
one line on stderr, no traceback and no output files."""
import copy
import math
import re
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from quadgen.codegen.robust.badinput import BASE, MUTATIONS, PLACES, mutate, to_toml
from quadgen.codegen.model.params import load_config
from quadgen.errors import ConfigError


def test_writer_round_trips_the_bundled_config():
    assert tomllib.loads(to_toml(BASE)) == BASE


def _base_doc() -> dict:
    """A fresh copy of the bundled config as a document to mutate (the writer round-trips it, above)."""
    return copy.deepcopy(BASE)


def _names(message: str, names, section) -> bool:
    return any(re.search(rf"(?<![\w.]){re.escape(n)}(?![\w])", message) for n in names) and (
        section is None or section in message)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(PLACES), st.sampled_from(MUTATIONS)), min_size=1, max_size=2))
def test_loader_loads_or_names_the_key(tmp_path_factory, mutations):
    doc = _base_doc()
    names, sections = [], []
    for place, how in mutations:
        try:
            names += mutate(doc, place, how)
        except (KeyError, TypeError, IndexError):
            continue  # an earlier mutation already removed or replaced this place
        sections.append(".".join(place[0]))
    path = tmp_path_factory.mktemp("cfg") / "params.toml"
    path.write_text(to_toml(doc))
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        msg = str(exc)
        assert "\n" not in msg
        assert _names(msg, names, None), (msg, mutations)
        return
    # it loaded: every number in it is finite and every [quad] value positive
    assert all(math.isfinite(v) and v > 0 for v in cfg.quad.values())
    assert all(math.isfinite(v) for v in cfg.controller.values())


def test_every_single_mutation_loads_or_names_the_key(tmp_path):
    """Exhaustive over one mutation at every place (hypothesis above combines two)."""
    path = tmp_path / "params.toml"
    refused = loaded = 0
    for place in PLACES:
        for how in MUTATIONS:
            doc = _base_doc()
            names = mutate(doc, place, how)
            path.write_text(to_toml(doc))
            try:
                load_config(path)
                loaded += 1
            except ConfigError as exc:
                assert _names(str(exc), names, None), (place, how, str(exc))
                refused += 1
    # most mutations are refusals; the ones that load are the missing overlay keys, ints, tiny values...
    assert refused > loaded > 0


# --- through the CLI ---------------------------------------------------------------------------

CLI_SAMPLE = [
    ((("quad",), "m", ()), "missing"), ((("quad",), "Ixx", ()), "nan"), ((("quad",), "b", ()), "string"),
    ((("quad",), "omega_max", ()), "zero"), ((("quad",), "g", ()), "huge"), ((("quad",), "d", ()), "negative"),
    ((("quad",), "m", ()), "huge"), ((("quad",), "l", ()), "table"), ((("quad",), "Jr", ()), "-inf"),
    ((("controller",), "ctrl_rate", ()), "tiny"), ((("controller",), "ctrl_rate", ()), "huge"),
    ((("controller",), "ctrl_rate", ()), "int"), ((("controller",), "max_tilt_deg", ()), "huge"),
    ((("controller",), "min_cos_tilt", ()), "zero"), ((("controller",), "integrator_limit", ()), "bool"),
    ((("gains", "backstepping"), "z", (1,)), "negative"), ((("gains", "backstepping"), "phi", ()), "four"),
    ((("gains", "smc"), "switch", ()), "int"), ((("gains", "smc"), "boundary", ()), "zero"),
    ((("gains", "fl_lqi"), "phi", ("Q",)), "list"), ((("gains", "fl_lqi"), "z", ("R",)), "zero"),
    ((("gains", "fl_lqi"), "psi", ("Q", 2)), "zero"), ((("gains", "fl_lqi"), "xy", ("Q", 0)), "huge"),
    ((("envelope",), "max_rate", ()), "date"), ((("envelope",), "max_yaw", ()), "empty list"),
    ((("quad",), "m", ()), "unknown section"), ((("quad",), "m", ()), "unknown key"),
    ((("quad",), "m", ()), "unknown law"),
]


@pytest.mark.slow
@pytest.mark.parametrize("place,how", CLI_SAMPLE, ids=[f"{'.'.join(p[0])}.{p[1]}{list(p[2]) or ''}-{h}" for p, h in CLI_SAMPLE])
def test_quadgen_sim_refuses_bad_configs(tmp_path, capsys, place, how):
    from quadgen import cli
    doc = _base_doc()
    names = mutate(doc, place, how)
    path = tmp_path / "params.toml"
    path.write_text(to_toml(doc))
    out = tmp_path / "out"
    code = cli.main(["sim", "--law", "all", "--params", str(path), "--scenario", "hover", "--duration", "0.5",
                     "--out", str(out)])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, (how, captured.err)
    assert len(lines) == 1 and lines[0].startswith("quadgen sim: error: ") and "Traceback" not in captured.err
    assert _names(lines[0], names + ["ctrl_rate", "LQI"], None) or "controller rate" in lines[0], lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.toml"]


def test_console_script_refuses_a_bad_config(tmp_path):
    from conftest import run_cli
    doc = _base_doc()
    doc["quad"]["Izz"] = math.nan
    (tmp_path / "p.toml").write_text(to_toml(doc))
    result = run_cli("sim", "--params", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip() == "quadgen sim: error: p.toml: [quad] Izz: must be finite, got nan"
    assert not (tmp_path / "o").exists()
