"""The ESC map (qg_esc_map.c) compiled on the host against its definition (quadgen.codegen.model.esc):
linear by default, ArduPilot's thrust linearisation with a spin minimum when configured, in both
the float and the fixed-point (raw w2) entry; the config's refusals."""
from __future__ import annotations

import re

import numpy as np
import pytest

from host_c import build, run
from quadgen.codegen.model import esc
from quadgen.codegen.model.params import default_config_path, load_config
from quadgen.errors import ConfigError

OMEGA_MAX = 350.0
FRAC = 4          # a raw w2 format: 4 fractional bits (w2 up to 122,500 rad^2/s^2 in int32)
MAIN = r"""
#include <stdio.h>
#include "qg_esc.h"
int main(void) {
    qg_esc_q_t q;
    double w2;
    qg_esc_q_init(&q, FRAC);
    while (scanf("%lf", &w2) == 1)
        printf("%u %u\n", qg_esc_us_from_w2((float)w2), qg_esc_us_from_w2_q(&q, (int32_t)(w2 * (1L << FRAC))));
    return 0;
}
"""


def esc_map(tmp_path, fw: dict, w2: np.ndarray) -> np.ndarray:
    """(float map, fixed map) pulses of the compiled qg_esc_map.c for each w2."""
    macros = [("QG_PARAM_omega_max", f"{OMEGA_MAX}f"), ("QG_ESC_US_MIN", str(fw["esc_us"][0])),
              ("QG_ESC_US_MAX", str(fw["esc_us"][1])), *esc.c_macros(fw)]
    exe = build(tmp_path / "map", ["qg_esc_map.c"], MAIN.replace("FRAC", str(FRAC)), dict(macros))
    out = run(exe, "".join(f"{float(v)!r}\n" for v in w2))
    return np.array([[int(v) for v in line.split()] for line in out.splitlines()])


def flown_w2() -> np.ndarray:
    """Squared speeds the mixer commands (omega_min .. omega_max), plus zero, negative and beyond full."""
    w = np.linspace(30.0, OMEGA_MAX, 400)
    return np.concatenate([[0.0, -5.0, OMEGA_MAX ** 2 * 1.1], w ** 2])


@pytest.mark.parametrize("expo, spin_min", [(0.0, 1000), (0.0, 1080), (0.65, 1100), (1.0, 1150)])
def test_compiled_map_is_the_definition(tmp_path, expo, spin_min):
    fw = {"esc_us": (1000, 2000), "thrust_expo": expo, "spin_min_us": spin_min}
    w2 = flown_w2()
    got = esc_map(tmp_path, fw, w2)
    want = np.array([esc.pulse_from_w2(v, OMEGA_MAX, fw["esc_us"], spin_min, expo) for v in w2])
    assert got[0].tolist() == [1000, 1000] and got[1].tolist() == [1000, 1000]   # no thrust: stopped
    assert got[2].tolist() == [2000, 2000]
    assert np.max(np.abs(got[:, 0] - want)) <= 1.0 and np.max(np.abs(got[:, 1] - want)) <= 1.0
    assert np.all(got[3:, 0] >= spin_min)                                     # spinning: at least the minimum


def test_definition_is_ardupilots_linearisation():
    """Through the motor model T = (1 - e) u + e u^2 the curve gives back the thrust asked for;
    e = 0.65 at hover (T = 1/3) asks for u = 0.4958 (by hand: (-0.35 + sqrt(0.1225 + 0.8667)) / 1.3 = 0.6446 / 1.3)."""
    assert esc.throttle_from_thrust(1 / 3, 0.65) == pytest.approx((-0.35 + (0.1225 + 4 * 0.65 / 3) ** 0.5) / 1.3)
    assert esc.throttle_from_thrust(1 / 3, 0.65) == pytest.approx(0.4958, abs=1e-4)
    for e in (0.0, 0.3, 0.65, 1.0):
        for t in (0.01, 0.3, 0.9):
            assert esc.thrust_from_throttle(esc.throttle_from_thrust(t, e), e) == pytest.approx(t, rel=1e-12)


def config_with(tmp_path, **keys) -> str:
    text = default_config_path().read_text()
    for key, value in keys.items():
        text = re.sub(rf"^{key} = [^#\n]*?(?=\s*#|$)", f"{key} = {value}", text, count=1, flags=re.M)
    path = tmp_path / "esc.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("keys, message", [
    ({"thrust_expo": "1.2"}, r"\[firmware\] thrust_expo: must be within \[0, 1\]"),
    ({"thrust_expo": "-0.1"}, r"\[firmware\] thrust_expo: must be within \[0, 1\]"),
    ({"spin_min_us": "2000"}, r"\[firmware\] spin_min_us \(2000\) must be inside the ESC range esc_us \[1000, 2000\)"),
    ({"spin_min_us": "900"}, r"\[firmware\] spin_min_us \(900\) must be inside the ESC range"),
])
def test_bad_curve_is_refused(tmp_path, keys, message):
    with pytest.raises(ConfigError, match=message):
        load_config(config_with(tmp_path, **keys))


def test_spin_minimum_0_follows_the_esc_range(tmp_path):
    """spin_min_us = 0 (the default) is esc_us min, whatever range the ESCs were calibrated to."""
    cfg = load_config(config_with(tmp_path, esc_us="[1150, 1900]", idle_us="1150"))
    assert cfg.firmware["spin_min_us"] == 1150 and esc.is_linear(cfg.firmware)
