"""`quadgen build` end to end: gate, sketch folder, AVR compile, size limits, toolchain errors."""
from __future__ import annotations

import json
import shutil

import pytest

from quadgen.cli import main
from quadgen.codegen.build import avr as avrbuild
from quadgen.bench.chipprofile import CLASSES
from quadgen.errors import ToolchainError

needs_avr = pytest.mark.skipif(shutil.which("avr-gcc") is None or not avrbuild.ARDUINO_AVR.exists(),
                               reason="avr-gcc or the Debian Arduino core is not installed")


@needs_avr
@pytest.mark.slow
@pytest.mark.parametrize("numeric", ["float", "fixed"])
def test_build_produces_elf_hex_within_ram_limit(numeric, tmp_path, capsys):
    assert main(["build", "--law", "smc", "--numeric", numeric, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    sketch = tmp_path / f"qg_smc_{numeric}"
    assert (sketch / f"qg_smc_{numeric}.ino").exists() and (sketch / "sketch.yaml").exists()
    build = tmp_path / "build" / sketch.name
    elf, hexfile = build / f"{sketch.name}.elf", build / f"{sketch.name}.hex"
    assert elf.exists() and hexfile.read_text().startswith(":")
    size = avrbuild.size_of(elf)
    assert size.ram <= avrbuild.RAM_LIMIT and f"static RAM {size.ram} B" in out
    if numeric == "fixed":
        assert "| w2_1_next |" in (sketch / "qg_fixed_report.md").read_text()


def test_gate_refuses_a_law_that_does_not_fly(tmp_path, capsys):
    cfg = tmp_path / "weak.toml"
    cfg.write_text("[quad]\nm = 0.52\nl = 0.232\nIxx = 6.228e-3\nIyy = 6.225e-3\nIzz = 1.121e-2\nJr = 6.01e-5\n"
                   "b = 3.13e-5\nd = 7.5e-7\ng = 9.81\nomega_min = 30.0\nomega_max = 350.0\n"
                   "[gains.smc]\nz = [0.05, 0.05, 0.0]\n")
    assert main(["build", "--law", "smc", "--params", str(cfg), "--out", str(tmp_path / "b"), "--no-compile"]) == 2
    err = capsys.readouterr().err
    assert "does not fly the seed scenario" in err and "rms_z" in err
    assert not (tmp_path / "b").exists()


def test_missing_avr_toolchain_names_the_debian_packages(monkeypatch, tmp_path):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(ToolchainError, match="apt-get install gcc-avr avr-libc binutils-avr arduino-core-avr"):
        avrbuild.compile_sketch(tmp_path)


@needs_avr
@pytest.mark.slow
def test_bench_json_rows(capsys, tmp_path):
    """The full cascade, then the attitude step (--attitude): each faster than CasADi's C of the
    same step, and the attitude step (a part of the cascade) faster than the full one."""
    rows = {}
    for attitude, flag in ((False, "--profile"), (True, "--attitude")):
        assert main(["bench", "--law", "smc", "--json", "--out", str(tmp_path), flag]) == 0
        rows[attitude] = json.loads(capsys.readouterr().out)
    keys = {"law", "numeric", "cycles", "flash", "ram", "casadi_cycles"}
    for attitude, step in rows.items():
        assert [(r["law"], r["numeric"]) for r in step] == [("smc", "float"), ("smc", "fixed")]
        for r in step:
            assert set(r) == (keys if attitude else keys | {"classes"})
            assert 0 < r["cycles"] < r["casadi_cycles"]
    for r in rows[False]:  # --profile: the classes (rounded means) account for the step's cycles
        assert set(r["classes"]) == set(CLASSES)
        assert abs(sum(r["classes"].values()) - r["cycles"]) <= len(CLASSES) / 2
    for full, attitude in zip(rows[False], rows[True]):
        assert attitude["cycles"] < full["cycles"] and attitude["casadi_cycles"] < full["casadi_cycles"]


@pytest.mark.parametrize("flag", ["--attitude", "--profile"])
def test_chip_bench_option_with_another_benchmark_is_one_line(capsys, flag):
    assert main(["bench", flag, "--loop"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{flag} is an option of the chip benchmark" in err


def test_loop_bench_reads_params(tmp_path, capsys):
    """--loop builds the firmware of --params (its rotation and ESC curve are flown): a bad file is
    refused in one line before anything is built."""
    import re
    from quadgen.codegen.model.params import default_config_path
    bad = tmp_path / "bad.toml"
    bad.write_text(re.sub(r'^rotation = "none"', 'rotation = "yaw_30"', default_config_path().read_text(),
                          count=1, flags=re.M))
    assert main(["bench", "--loop", "--law", "smc", "--numeric", "fixed", "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown rotation 'yaw_30'" in err
