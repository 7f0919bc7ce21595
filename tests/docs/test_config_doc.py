"""docs/config.md is the schema's page: generated from codegen/model/params.py's SCHEMA and the bundled
os4.toml (codegen/report/configdoc.py), it is current, and it names every key with a default, a meaning
and its accepted values."""
from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from quadgen.codegen.report import configdoc

from quadgen.codegen.model import params

PAGE = Path(__file__).resolve().parents[2] / "docs" / "config.md"


def test_the_page_is_current():
    assert PAGE.read_text() == configdoc.render(), \
        "docs/config.md is not current: run python -m quadgen.codegen.report.configdoc docs/config.md"


def test_every_schema_key_has_a_row_with_its_default():
    text = PAGE.read_text()
    raw = tomllib.loads(params.default_config_path().read_text())
    for section, schema in params.SCHEMA.items():
        body = text.split(f"## [{section}]\n", 1)[1].split("\n## ", 1)[0]
        node = raw
        for part in section.split("."):
            node = node[part]
        for key in schema:
            row = next((r for r in body.splitlines() if r.startswith(f"| `{key}` |")), None)
            assert row is not None, (section, key)
            cells = [c.strip() for c in row.strip("|").split(" | ")]
            assert cells[1], f"[{section}] {key} has no meaning: comment it in os4.toml"
            assert cells[3] == f"`{configdoc._value(node[key])}`"


def test_accepted_values_follow_the_validator():
    # the words come from the validator itself where it is made from numbers
    assert configdoc.accepts(params.control_rate) == \
        f"{params.CTRL_RATE_RANGE_HZ[0]:g} to {params.CTRL_RATE_RANGE_HZ[1]:g}"
    assert configdoc.accepts(params.SCHEMA["estimator"]["gyro_fs_dps"]) == "one of 250, 500, 1000, 2000"
    with pytest.raises(KeyError, match="configdoc.ACCEPTS"):
        configdoc.accepts(lambda where, value: value)


def test_check_mode_refuses_a_stale_page(tmp_path, capsys):
    stale = tmp_path / "config.md"
    stale.write_text("# old\n")
    assert configdoc.main(["--check", str(stale)]) == 1
    assert "is not current" in capsys.readouterr().err
    assert configdoc.main([str(stale)]) == 0 and configdoc.main(["--check", str(stale)]) == 0
