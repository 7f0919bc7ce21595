"""`quadgen emit` on three functions that are not laws (a saturated 2x2 LQR, a rotation matrix
from Euler angles, a polynomial with a division), fixed and float: every output within its
stated bound at 10,000 random points of the ranges; the fixed C on the AVR bit-identical to the
host build; bad input in one line."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from emit_helpers import PULSES_C, avr_and_host_words
from quadgen import cli

HERE = Path(__file__).parent / "emit_functions"
FUNCTIONS = {"lqr": "lqr_saturated", "rot": "rotation", "poly": "rational"}


def _emit(tmp_path, key, numeric, *extra):
    return cli.main(["emit", f"{HERE / 'functions.py'}:{FUNCTIONS[key]}", "--ranges", str(HERE / f"{key}.toml"),
                     "--numeric", numeric, "--out", str(tmp_path / numeric), *extra])


@pytest.mark.parametrize("numeric", ["fixed", "float"])
@pytest.mark.parametrize("key", list(FUNCTIONS))
def test_every_output_within_its_stated_bound(tmp_path, capsys, key, numeric):
    assert _emit(tmp_path, key, numeric, "--check", "10000", "--json") == 0
    rows = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert rows and all(r["within"] for r in rows)
    for r in rows:
        assert max(r["worst_error"]) > 0.0            # the check measured something
        assert r["worst_share"] <= 1.0
    files = sorted(p.name for p in (tmp_path / numeric).iterdir())
    assert f"{key}.c" in files and f"{key}.h" in files and f"{key}_harness.c" in files
    assert (f"{key}_report.md" in files) == (numeric == "fixed")


ONCHIP = r"""
#include <stdint.h>
#include "@P@.h"
@PULSES@
@POINTS@
int main(void)
{
    uint8_t k, i;
#ifdef __AVR__
    DDRB = 1;
#endif
    emit(1u);
    for (k = 0; k < NK; ++k) {
        @P@_@IN@_t x;
        @P@_@OUT@_t y;
        for (i = 0; i < NI; ++i) x.v[i] = XS[k][i];
        @P@_step(&x, &y);
        for (i = 0; i < NO; ++i) emit((uint32_t)y.v[i]);
    }
#ifdef __AVR__
    cli();
    sleep_enable();
    sleep_cpu();
#endif
    return 0;
}
"""


@pytest.mark.parametrize("key", list(FUNCTIONS))
def test_fixed_c_on_the_avr_bit_identical_to_host(tmp_path, capsys, key):
    from quadgen.codegen.emit import anyfn
    fn = anyfn.load_function(f"{HERE / 'functions.py'}:{FUNCTIONS[key]}")
    lo, hi = anyfn.load_ranges(HERE / f"{key}.toml", fn)[0]
    emitted = anyfn.emit(fn, [(lo, hi)], "fixed", key, "functions.py")
    fracs = emitted.in_fracs[0]
    rng = np.random.default_rng(7)
    nk = 16
    raws = np.round(rng.uniform(lo, hi, (nk, len(lo))) * 2.0 ** np.array(fracs)).astype(np.int64)
    points = (f"#define NK {nk}\n#define NI {len(lo)}\n#define NO {fn.numel_out(0)}\n"
              f"static const int32_t XS[NK][NI] = {{{', '.join('{' + ', '.join(f'{int(v)}L' for v in r) + '}' for r in raws)}}};")
    main = (ONCHIP.replace("@PULSES@", PULSES_C).replace("@POINTS@", points).replace("@P@", key)
            .replace("@IN@", fn.name_in(0)).replace("@OUT@", fn.name_out(0)))
    for d in ("avr", "host"):
        (tmp_path / d).mkdir()
        for name, text in emitted.files.items():
            (tmp_path / d / name).write_text(text)
        (tmp_path / d / "onchip_main.c").write_text(main)
    got, want, _ = avr_and_host_words(tmp_path, ["onchip_main.c", f"{key}.c"])
    assert len(want) == 1 + nk * fn.numel_out(0)
    assert got == want


BAD_FN = '''
import casadi as ca
x = ca.SX.sym("x", 2)
ERF = ca.Function("f", [x], [ca.erf(x)], ["x"], ["y"])
GOOD = ca.Function("g", [x], [x * 2.0], ["x"], ["y"])
'''


@pytest.mark.parametrize("spec, ranges, message", [
    ("bad.py:ERF", "x = [-1.0, 1.0]\n", "f: instruction 1 is 'erf', which the emitter does not support"),
    ("bad.py:NOPE", "x = [-1.0, 1.0]\n", "bad.py defines no 'NOPE'"),
    ("missing.casadi", "x = [-1.0, 1.0]\n", "missing.casadi: no such file"),
    ("bad.py:GOOD", "y = [-1.0, 1.0]\n", "'y' is not an input of g (inputs: x)"),
    ("bad.py:GOOD", "x = [1.0, -1.0]\n", "x[0]: lo (1) must not exceed hi (-1)"),
    ("bad.py:GOOD", "x = [[0.0, 1.0]]\n", "x: expected [lo, hi] or 2 pairs"),
    ("bad.py:GOOD", "x = [0.0, nan]\n", "bounds must be finite numbers"),
])
def test_bad_input_is_one_line_nothing_written(tmp_path, capsys, monkeypatch, spec, ranges, message):
    (tmp_path / "bad.py").write_text(BAD_FN)
    (tmp_path / "r.toml").write_text(ranges)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["emit", spec, "--ranges", "r.toml", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quadgen emit: error: ") and message in err[0], err
    assert not out.exists()


def test_a_saved_function_file_emits_too(tmp_path, capsys):
    import casadi as ca
    x = ca.SX.sym("x", 2)
    fn = ca.Function("g", [x], [ca.sin(x[0]) * x[1]], ["x"], ["y"])
    fn.save(str(tmp_path / "g.casadi"))
    (tmp_path / "r.toml").write_text("x = [[-1.5, 1.5], [-4.0, 4.0]]\n")
    assert cli.main(["emit", str(tmp_path / "g.casadi"), "--ranges", str(tmp_path / "r.toml"),
                     "--out", str(tmp_path / "out"), "--check", "2000"]) == 0
    assert "within" in capsys.readouterr().out
