"""`quadgen robust` at the edge: bad input -> one line, exit 2, no traceback, nothing written."""
import json
import sys

import pytest

from quadgen import cli
from conftest import run_cli, sigint_default

BAD = [
    (["--runs", "-1"], "--runs must be >= 1, got -1"),
    (["--runs", "0"], "--runs must be >= 1, got 0"),
    (["--runs", "ten"], "--runs must be a whole number, got 'ten'"),
    (["--runs", "2.5"], "--runs must be a whole number"),
    (["--runs", "3", "--mismatch", "1"], "--mismatch must be < 1, got 1"),
    (["--runs", "3", "--mismatch", "1.5"], "--mismatch must be < 1, got 1.5"),
    (["--runs", "3", "--mismatch", "-0.1"], "--mismatch must be >= 0, got -0.1"),
    (["--runs", "3", "--mismatch", "nan"], "--mismatch must be finite"),
    (["--runs", "3", "--mismatch", "lots"], "--mismatch must be a number"),
    (["--runs", "3", "--wind", "-2"], "--wind must be >= 0"),
    (["--runs", "3", "--wind", "inf"], "--wind must be finite"),
    (["--runs", "3", "--executor", "threads"], "--executor 'threads': choose local or dask://HOST:PORT"),
    (["--runs", "3", "--executor", "dask://scheduler"], "give dask://HOST:PORT"),
    (["--runs", "3", "--executor", "dask://:8786"], "give dask://HOST:PORT"),
    (["--runs", "3", "--executor", "dask://h:99999"], "give dask://HOST:PORT"),
    (["--runs", "3", "--workers", "0"], "--workers must be >= 1, got 0"),
    (["--runs", "3", "--seed", "-4"], "--seed must be >= 0, got -4"),
    (["--runs", "3", "--duration", "0"], "--duration must be > 0"),
    (["--runs", "3", "--rotor-lag", "-5"], "--rotor-lag must be >= 0"),
    (["--runs", "3", "--law", "nosuchlaw"], "unknown law 'nosuchlaw'"),
    (["--runs", "3", "--params", "/nonexistent/params.toml"], "no such file"),
]


def _check_one_line(err: str, message: str):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("quadgen robust: error: ") and message in lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize("argv,message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert cli.main(["robust", *argv, "--out", str(out), "--no-progress"]) == 2
    captured = capsys.readouterr()
    _check_one_line(captured.err, message)
    assert captured.out == ""
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_dask_missing_is_one_line(tmp_path, capsys, monkeypatch):
    # whether or not dask is installed here, the import fails as it would without the extra
    monkeypatch.setitem(sys.modules, "dask", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    out = tmp_path / "out"
    assert cli.main(["robust", "--runs", "3", "--executor", "dask://localhost:8786", "--out", str(out)]) == 2
    _check_one_line(capsys.readouterr().err, "dask.distributed is not installed; pip install 'quadgen[dask]'")
    assert not out.exists()


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("mine")
    assert cli.main(["robust", "--runs", "1", "--out", str(out)]) == 2
    _check_one_line(capsys.readouterr().err, "exists and is not a folder")
    assert out.read_text() == "mine"


def test_console_script_bad_input(tmp_path):
    result = run_cli("robust", "--runs", "-3", "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and result.stdout == ""
    _check_one_line(result.stderr, "--runs must be >= 1, got -3")
    assert not (tmp_path / "o").exists()


def test_console_script_sweep(tmp_path):
    out = tmp_path / "o"
    result = run_cli("robust", "--law", "smc", "--runs", "2", "--duration", "12", "--workers", "1",
                     "--mismatch", "0.1", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["laws"]["smc"]["runs"] == 2 and list(summary["laws"]) == ["smc"]
    # (text mode turns the bar's carriage returns into newlines; test_progress_is_one_line checks the \r)
    progress = result.stderr.strip().splitlines()
    assert all(line.startswith("robust ") for line in progress) and progress[-1].startswith("robust 2/2")
    for name in ("runs.jsonl", "summary.json", "robust_table.md", "robust_boxplot.png"):
        assert (out / name).stat().st_size > 0
    assert len((out / "runs.jsonl").read_text().splitlines()) == 2


def test_progress_is_one_updating_line():
    import io
    from quadgen.codegen.robust import Progress
    stream = io.StringIO()
    bar = Progress(3, stream=stream, every=0.0)
    for ok in (True, False, True):
        bar.update({"ok": ok})
    bar.close()
    text = stream.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")
    frames = text.rstrip("\n").split("\r")[1:]
    assert [f.split()[1] for f in frames] == ["0/3", "1/3", "2/3", "3/3"]
    assert frames[-1].rstrip().endswith("failed 1")


@pytest.mark.slow
def test_ctrl_c_stops_the_pool_cleanly_and_the_rerun_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import time
    out = tmp_path / "o"
    argv = [sys.executable, "-m", "quadgen.cli", "robust", "--law", "smc", "--runs", "40", "--duration", "12",
            "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=sigint_default)
    runs = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (runs.exists() and len(runs.read_text().splitlines()) >= 3):
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group, workers included
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert err.rstrip().splitlines()[-1] == "quadgen robust: interrupted"
    finished = [json.loads(line)["run"] for line in runs.read_text().splitlines()]
    assert 3 <= len(finished) < 40 and len(set(finished)) == len(finished)
    assert not (out / "summary.json").exists()
    upto = max(finished) + 1  # two workers finish out of order: some runs below upto may be missing
    again = run_cli("robust", "--law", "smc", "--runs", str(upto), "--duration", "12", "--workers", "1",
                    "--out", str(out), "--json")
    assert again.returncode == 0 and json.loads(again.stdout)["laws"]["smc"]["runs"] == upto
    after = [json.loads(line)["run"] for line in runs.read_text().splitlines()]
    assert after[:len(finished)] == finished and sorted(after) == list(range(upto))  # only the missing ones flown


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_law_that_cannot_be_built_writes_nothing(tmp_path, capsys, workers):
    from quadgen.codegen.model.params import default_config_path
    text = default_config_path().read_text() + "\n[gains.fl_lqi]\npsi = { Q = [0.0, 0.0, 0.0], R = 1.0 }\n"
    params = tmp_path / "p.toml"
    params.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["robust", "--runs", "2", "--params", str(params), "--workers", workers, "--out", str(out)]) == 2
    _check_one_line(capsys.readouterr().err, "[gains.fl_lqi] psi: LQI design")
    assert not out.exists()
