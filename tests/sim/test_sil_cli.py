"""`quadgen sil` writes the same outputs as `quadgen sim` (CSV columns, JSON, PNG)."""
from __future__ import annotations

import json

import pytest

from quadgen.cli import main
from quadgen.codegen.sim.outputs import RUN_COLUMNS, read_run_csv


@pytest.mark.parametrize("numeric", ["float", "fixed"])
def test_sil_cli_writes_run_outputs(numeric, tmp_path, capsys):
    out = tmp_path / "sil"
    assert main(["sil", "--law", "smc", "--numeric", numeric, "--duration", "2", "--out", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["law"] == "smc" and rows[0]["numeric"] == numeric
    run = read_run_csv(out / "smc.csv")
    assert list(run) == list(RUN_COLUMNS) and len(run["t"]) == 2000
    summary = json.loads((out / "smc.json").read_text())
    assert summary["source"] == "sil" and summary["numeric"] == numeric
    assert any(p.suffix == ".png" for p in out.iterdir())
