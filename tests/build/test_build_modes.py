"""`quadgen build --mode`: the firmware mode and its default loop rate reach the sketch's qg_params.h."""
from __future__ import annotations

import pytest

from conftest import run_cli


def _params(folder):
    (h,) = list(folder.rglob("qg_params.h"))
    return h.read_text()


@pytest.mark.parametrize("mode, numeric, rate, bench", [("flight", "fixed", 640, 0), ("flight", "float", 160, 0),
                                                        ("bench", "fixed", 250, 1)])
def test_build_mode_sets_the_macro_and_the_default_rate(tmp_path, mode, numeric, rate, bench):
    p = run_cli("build", "--law", "smc", "--numeric", numeric, "--mode", mode, "--no-compile", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    text = _params(tmp_path)
    assert f"#define QG_BENCH_MODE {bench}\n" in text
    assert f"#define QG_CTRL_RATE_HZ {rate}UL\n" in text


def test_build_refuses_an_unknown_mode(tmp_path):
    p = run_cli("build", "--law", "smc", "--mode", "free", "--no-compile", "--out", str(tmp_path))
    assert p.returncode == 2 and "invalid choice: 'free'" in p.stderr and not any(tmp_path.iterdir())
