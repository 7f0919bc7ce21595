"""The ESC curve on the real firmware in simavr: the simulated ESCs and motors make thrust
T = (1 - e) u + e u^2 above a start pulse (e = 0.65, 1100 us). With the matching [firmware]
thrust_expo / spin_min_us the vehicle takes off and hovers on the hover command; with the linear
default map it makes 40 % of the hover thrust and stays on the ground."""
from __future__ import annotations

import re

import numpy as np
import pytest

from pil_support import require_toolchain

pytestmark = pytest.mark.slow
EXPO, START = 0.65, 1100


def hover_flight(tmp_path_factory, matched: bool):
    from quadgen.codegen.model.esc import EscModel
    from quadgen.codegen.model.params import default_config_path
    from quadgen.pil.driver import build_firmware, run_pil
    require_toolchain()
    folder = tmp_path_factory.mktemp("fw_esc_matched" if matched else "fw_esc_linear")
    text = default_config_path().read_text()
    if matched:
        text = re.sub(r"^thrust_expo = \S+", f"thrust_expo = {EXPO}", text, count=1, flags=re.M)
        text = re.sub(r"^spin_min_us = \S+", f"spin_min_us = {START}", text, count=1, flags=re.M)
    (folder / "params.toml").write_text(text)
    fw = build_firmware("smc", "float", str(folder / "params.toml"), 250.0, folder, mode="bench")
    esc = EscModel(fw.law.config.firmware["esc_us"], START, EXPO)
    return fw, run_pil("smc", "float", "hover", 6.0, fw=fw, esc=esc)


def test_matching_map_hovers_on_a_curved_esc(tmp_path_factory):
    from quadgen.codegen.model import esc
    fw, run = hover_flight(tmp_path_factory, True)
    f = run.flight
    t_off = next(t for t, e in run.events if e == "disarm command")
    end = (f.t >= t_off - 0.5) & (f.t < t_off)                  # the last 0.5 s armed
    assert f.state[end, 2].min() > 0.1 and np.abs(f.state[end, 5]).max() < 0.15   # airborne, holding
    q = fw.law.config.quad
    hover_pulse = esc.pulse_from_w2(q["m"] * q["g"] / (4 * q["b"]), q["omega_max"], (1000, 2000), START, EXPO)
    servo = [m for t, m in run.telemetry if m.get_type() == "SERVO_OUTPUT_RAW" and t_off - 0.5 <= t < t_off]
    mean = np.mean([[m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw] for m in servo])
    assert mean == pytest.approx(hover_pulse, abs=10)


def test_linear_map_on_a_curved_esc_does_not_lift(tmp_path_factory):
    _, run = hover_flight(tmp_path_factory, False)
    assert run.flight.state[:, 2].max() == pytest.approx(0.0, abs=1e-6)
