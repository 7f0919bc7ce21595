"""The X frame on the real firmware in simavr: the frame's pins carry its motors (the back pair
pushes harder to pitch up), and the bench pitch step flies as on the plus frame."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pil_support import build, require_toolchain

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def x_fw(tmp_path_factory):
    from quadgen.codegen.model.params import default_config_path
    from quadgen.pil.driver import build_firmware
    require_toolchain()
    folder = tmp_path_factory.mktemp("fw_x")
    params = folder / "os4_x.toml"
    params.write_text(re.sub(r'^frame = "plus"', 'frame = "x"', default_config_path().read_text(), count=1, flags=re.M))
    return build_firmware("smc", "float", str(params), 250.0, folder)


def test_x_firmware_routes_its_motors_to_the_frame_pins(x_fw):
    text = (x_fw.sketch / "qg_params.h").read_text()
    for number, pin in ((1, 5), (2, 2), (3, 3), (4, 6)):
        assert f"#define QG_MOTOR_PIN_{number} {pin}\n" in text


def test_x_frame_flies_the_bench_pitch_step(x_fw):
    from quadgen.pil.driver import run_pil
    amp = 10.0
    run = run_pil("smc", "float", "bench-pitch-step", duration=6.5, fw=x_fw, amplitude_deg=amp)
    f = run.flight
    after = f.t >= run.step_time + 1.5
    assert np.degrees(f.state[after, 7]).mean() == pytest.approx(amp, abs=0.6)
    assert np.degrees(np.abs(f.state[f.t >= run.step_time, 6])).max() < 1.0      # roll stays put
    # the first 50 ms of the step: the back pair (X: motors 2 back-right, 3 back-left) pushes
    # harder than the front pair (1 front-right, 4 front-left); w = sqrt(w2) read from the pins
    w = f.rotor_speeds[(f.t >= run.step_time) & (f.t < run.step_time + 0.05)]
    assert np.mean(w[:, 1] + w[:, 2] - w[:, 0] - w[:, 3]) > 5.0
