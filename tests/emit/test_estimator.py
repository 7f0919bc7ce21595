"""The generated estimator (codegen/model/estimator.py through the law's back ends) against its CasADi
Functions: host-compiled C over random inputs inside the declared ranges, within the stated bound
(fixed point) or float32 rounding (float); and the equations themselves against the PIL plant's."""
from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

from quadgen.codegen.emit import estimator_c
from quadgen.codegen.emit.sources import law_sources
from quadgen.codegen.model.estimator import build_estimator
from quadgen.codegen.laws import build_law
from quadgen.codegen.model.params import load_config

N = 4000
HARNESS = r"""
#include <stdio.h>
#include <stdint.h>
#include "qg_est_gen.h"
typedef %(t)s real;
int main(void)
{
    int op;
    real in[3][3], out[2][3];
    while ((op = getchar()) != EOF && op != 'q') {
        size_t n = op == 'p' ? 7 : (op == 'a' ? 3 : 4);
        if (fread(in, sizeof(real), n, stdin) != n) return 2;
        if (op == 'p') {   /* gyro[3], angles[3], ticks */
            real g[3] = {in[0][0], in[0][1], in[0][2]}, a[3] = {in[1][0], in[1][1], in[1][2]}, t[1] = {in[2][0]};
            qg_est_propagate(g, a, t, out[0], out[1]);
            fwrite(out[0], sizeof(real), 3, stdout);
            fwrite(out[1], sizeof(real), 3, stdout);
        } else if (op == 'a') {
            real a[3] = {in[0][0], in[0][1], in[0][2]};
            qg_est_accel_angles(a, out[0]);
            fwrite(out[0], sizeof(real), 2, stdout);
        } else {
            real x[2] = {in[0][0], in[0][1]}, m[2] = {in[0][2], in[1][0]};
            qg_est_blend(x, m, out[0]);
            fwrite(out[0], sizeof(real), 2, stdout);
        }
    }
    return 0;
}
"""
OPS = {"propagate": (b"p", 6), "accel_angles": (b"a", 2), "blend": (b"b", 2)}


def _law(rate=1000.0):
    return build_law("smc", load_config(), rate)


def _compile(tmp_path, law, numeric):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    files = estimator_c.estimator_sources(law, numeric, "test")
    if numeric == "fixed":
        files["qg_fixed.h"] = law_sources(law, "fixed")["qg_fixed.h"]
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "h.c").write_text(HARNESS % {"t": "int32_t" if numeric == "fixed" else "float"})
    exe = tmp_path / "est"
    done = subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{tmp_path}",
                           str(tmp_path / "qg_est_gen.c"), str(tmp_path / "h.c"), "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return exe


def _points(est, key, rng):
    """Random inputs of `key` inside its declared ranges, one row per point (ports concatenated)."""
    cols = []
    for lo, hi in est.ranges[key]:
        cols += [rng.uniform(a, b, N) for a, b in zip(lo, hi)]
    pts = np.array(cols).T
    if key == "propagate":
        pts[:, 6] = rng.integers(1, 5, N)              # whole ticks
    if key == "accel_angles":                            # inside the firmware's gate, whole counts
        pts = np.round(pts)
        norm = np.linalg.norm(pts, axis=1)
        pts = pts[(norm >= est.gate[0]) & (norm <= est.gate[1])]
    return pts


def _reference(fn, pts):
    sizes = [fn.numel_in(i) for i in range(fn.n_in())]
    splits = np.cumsum(sizes)[:-1]
    out = fn(*[p.T for p in np.split(pts, splits, axis=1)])
    out = out if isinstance(out, tuple) else (out,)
    return np.hstack([np.asarray(o).T for o in out])


def _run(exe, op, rows, dtype, n_out):
    data = b"".join(op + np.asarray(r, dtype=dtype).tobytes() for r in rows) + b"q"
    done = subprocess.run([str(exe)], input=data, capture_output=True)
    assert done.returncode == 0
    return np.frombuffer(done.stdout, dtype=dtype).reshape(-1, n_out)


@pytest.fixture(scope="module")
def law():
    return _law()


@pytest.mark.parametrize("key", list(OPS))
def test_fixed_estimator_within_stated_bound(law, tmp_path, key):
    est = build_estimator(law.config, law.ctrl_rate)
    fx = estimator_c.analyse_fixed(est)
    exe = _compile(tmp_path, law, "fixed")
    pts = _points(est, key, np.random.default_rng(1))
    fin = [f for port in fx.in_fracs[key] for f in port]
    raw = np.round(pts * 2.0 ** np.array(fin)).astype(np.int64)
    got = _run(exe, OPS[key][0], raw, "<i4", OPS[key][1]).astype(float)
    fout = np.array([f for port in fx.out_fracs[key] for f in port])
    got *= 2.0 ** -fout
    want = _reference(getattr(est, key), raw * 2.0 ** -np.array(fin))
    bound = np.concatenate(fx.bounds[key])
    err = np.abs(got - want).max(axis=0)
    assert np.all(err <= bound)
    # the bounds are the budgets of the generator, which the firmware relies on
    assert np.all(bound <= np.concatenate([np.full(len(b), x) for b, x in zip(fx.bounds[key], estimator_c.budgets(est)[key])]))


@pytest.mark.parametrize("key", list(OPS))
def test_float_estimator_agrees_to_float32(law, tmp_path, key):
    est = build_estimator(law.config, law.ctrl_rate)
    exe = _compile(tmp_path, law, "float")
    pts = _points(est, key, np.random.default_rng(2)).astype(np.float32).astype(float)
    got = _run(exe, OPS[key][0], pts, "<f4", OPS[key][1]).astype(float)
    want = _reference(getattr(est, key), pts)
    # float32 rounding through ~20 operations (and libm's sinf/asinf): a few ulp of the magnitudes involved
    assert np.abs(got - want).max() <= 2e-5 * max(1.0, np.abs(want).max())


def test_euler_rates_invert_the_pil_plants_gyro():
    """The estimator's kinematics undo the PIL plant's Euler rates -> body rates (pil/driver.py)."""
    from quadgen.codegen.model.estimator import euler_rates
    from quadgen.pil.driver import body_rates
    rng = np.random.default_rng(3)
    for _ in range(50):
        phi, theta = rng.uniform(-0.9, 0.9, 2)
        rates = rng.uniform(-5, 5, 3)
        p, q, r = body_rates(phi, theta, *rates)
        back = [float(v) for v in euler_rates(phi, theta, p, q, r)]
        assert np.allclose(back, rates, atol=1e-12)


def test_gravity_angles_of_the_pil_plants_accelerometer():
    from quadgen.codegen.model.estimator import gravity_angles
    from quadgen.pil.driver import specific_force
    for phi, theta in [(0.0, 0.0), (0.3, -0.2), (-0.6, 0.5), (0.1, 0.9)]:
        f = specific_force(phi, theta, 9.81, True, 0.0)
        got = [float(v) for v in gravity_angles(*f)]
        assert got == pytest.approx([phi, theta], abs=1e-12)


def test_blend_weight_is_the_correction_period_over_tau():
    cfg = load_config()
    est = build_estimator(cfg, 250.0)
    assert est.acc_div == round(250.0 / cfg.estimator["acc_rate_hz"])
    assert est.k == pytest.approx(est.acc_div / 250.0 / cfg.estimator["tau_s"])
    assert math.degrees(est.angle_max) > cfg.firmware["tilt_limit_deg"]   # the tilt fault still sees it


def test_a_config_beyond_the_budgets_is_refused_in_one_line():
    import copy
    from quadgen.errors import EmitError
    cfg = copy.deepcopy(load_config())
    cfg.controller["max_tilt_deg"] = 79.0       # accepted by the loader, asin's slope at the clamp is ~6
    cfg.envelope["max_rate"] = 4.0
    cfg.estimator.update(gyro_fs_dps=250.0, accel_fs_g=2.0, acc_gate=(0.5, 1.9))
    with pytest.raises(EmitError, match=r"^estimator: accel_angles output 0 bound [\d.e-]+ above its budget") as err:
        estimator_c.analyse_fixed(build_estimator(cfg, 1000.0))
    assert "\n" not in str(err.value)
