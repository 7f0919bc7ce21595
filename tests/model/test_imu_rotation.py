"""The IMU's mounting ([imu] rotation, ArduPilot's board rotations): the names and matrices
against ArduPilot's own formulas, the firmware's integer rotation of the raw counts for every
rotation (compiled on the host), and refusals of unknown names."""
from __future__ import annotations

import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from conftest import run_cli
from quadgen.codegen.model import imu
from quadgen.codegen.model.params import default_config_path, load_config
from quadgen.errors import ConfigError

H = math.sqrt(0.5)
# ArduPilot's Vector3<T>::rotate() (libraries/AP_Math/vector3.cpp), in its axes (x forward,
# y right, z down), copied case by case as (x, y, z) -> (x', y', z')
ARDUPILOT = {
    "none": lambda x, y, z: (x, y, z),
    "yaw_45": lambda x, y, z: (H * (x - y), H * (x + y), z),
    "yaw_90": lambda x, y, z: (-y, x, z),
    "yaw_135": lambda x, y, z: (-H * (x + y), H * (x - y), z),
    "yaw_180": lambda x, y, z: (-x, -y, z),
    "yaw_225": lambda x, y, z: (H * (y - x), -H * (x + y), z),
    "yaw_270": lambda x, y, z: (y, -x, z),
    "yaw_315": lambda x, y, z: (H * (x + y), H * (y - x), z),
    "roll_180": lambda x, y, z: (x, -y, -z),
    "roll_180_yaw_45": lambda x, y, z: (H * (x + y), H * (x - y), -z),
    "roll_180_yaw_90": lambda x, y, z: (y, x, -z),
    "roll_180_yaw_135": lambda x, y, z: (H * (y - x), H * (y + x), -z),
    "pitch_180": lambda x, y, z: (-x, y, -z),
    "roll_180_yaw_225": lambda x, y, z: (-H * (x + y), H * (y - x), -z),
    "roll_180_yaw_270": lambda x, y, z: (-y, -x, -z),
    "roll_180_yaw_315": lambda x, y, z: (H * (x - y), -H * (x + y), -z),
    "roll_90": lambda x, y, z: (x, -z, y),
    "roll_270": lambda x, y, z: (x, z, -y),
    "pitch_90": lambda x, y, z: (z, y, -x),
    "pitch_270": lambda x, y, z: (-z, y, x),
    "pitch_315": lambda x, y, z: (H * (x - z), y, H * (x + z)),
}


def _then(*names):
    """ArduPilot's cases written as steps in its order (e.g. ROLL_90_YAW_45: the roll_90 lines,
    then the yaw_45 lines)."""
    def rotate(x, y, z):
        v = (x, y, z)
        for n in names:
            v = ARDUPILOT[n](*v)
        return v
    return rotate


ARDUPILOT.update({
    "roll_90_yaw_45": _then("roll_90", "yaw_45"), "roll_90_yaw_90": _then("roll_90", "yaw_90"),
    "roll_90_yaw_135": _then("roll_90", "yaw_135"), "roll_270_yaw_45": _then("roll_270", "yaw_45"),
    "roll_270_yaw_90": _then("roll_270", "yaw_90"), "roll_270_yaw_135": _then("roll_270", "yaw_135"),
    "pitch_180_yaw_90": _then("pitch_180", "yaw_90"), "pitch_180_yaw_270": _then("pitch_180", "yaw_270"),
    "roll_90_pitch_90": _then("roll_90", "pitch_90"), "roll_180_pitch_90": _then("roll_180", "pitch_90"),
    "roll_270_pitch_90": _then("roll_270", "pitch_90"), "roll_90_pitch_180": _then("roll_90", "pitch_180"),
    "roll_270_pitch_180": _then("roll_270", "pitch_180"), "roll_90_pitch_270": _then("roll_90", "pitch_270"),
    "roll_180_pitch_270": _then("roll_180", "pitch_270"), "roll_270_pitch_270": _then("roll_270", "pitch_270"),
    "roll_90_pitch_180_yaw_90": _then("roll_90", "pitch_180", "yaw_90"),
    "roll_90_yaw_270": _then("roll_90", "yaw_270"), "roll_90_pitch_315": _then("roll_90", "pitch_315"),
})
F = np.diag([1.0, -1.0, -1.0])      # ArduPilot's FRD axes <-> the model's (x forward, y left, z up)


def ardupilot_model(name: str, counts: np.ndarray) -> np.ndarray:
    """ArduPilot's rotation of each row of chip counts, in the model's body axes: F A(F v)."""
    return np.array([F @ np.array(ARDUPILOT[name](*(F @ v))) for v in counts.astype(float)])


@pytest.mark.parametrize("name", sorted(ARDUPILOT))
def test_rotation_matrices_are_ardupilots(name):
    v = np.array([0.3, -1.7, 2.9])
    np.testing.assert_allclose(imu.matrix_frd(name) @ v, ARDUPILOT[name](*v), atol=1e-12)


def test_every_rotation_is_proper_and_named_as_ardupilot_numbers_it():
    assert imu.ROTATIONS["roll_180_yaw_315"] == 15 and imu.ROTATIONS["roll_90_pitch_315"] == 40
    assert len(set(imu.ROTATIONS.values())) == len(imu.ROTATIONS) == 40
    for name in imu.ROTATION_NAMES:
        m = imu.matrix(name)
        assert np.allclose(m @ m.T, np.eye(3)) and np.linalg.det(m) == pytest.approx(1.0), name


def test_yaw_90_in_words():
    """yaw_90: the chip turned 90 degrees clockwise seen from above: its X axis points to the
    right (body -y, the model's y is left), its Y axis forward (body +x)."""
    m = imu.matrix("yaw_90")
    np.testing.assert_allclose(m @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(m @ [0, 1, 0], [1, 0, 0], atol=1e-12)


def test_firmware_turns_the_counts_of_every_rotation(tmp_path):
    """qg_imu_mount.h with each rotation's macros (as qg_params.h gets them), compiled with gcc:
    random chip counts come out as ArduPilot's Vector3::rotate() of them (transcribed above, in
    the model's axes) within 1 LSB, saturated, for all 40 rotations."""
    assert sorted(ARDUPILOT) == sorted(imu.ROTATION_NAMES)
    from quadgen.codegen.emit.sketch import platform_dir
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    rng = np.random.default_rng(3)
    counts = np.vstack([rng.integers(-20000, 20000, (40, 3)), [[32767, 32767, -32768], [-32768, -32768, 32767]]])
    main = ["#include <stdio.h>", '#include "qg_params.h"', '#include "qg_imu_mount.h"', "int main(void) {",
            "  int x, y, z; uint8_t w[6];", '  while (scanf("%d %d %d", &x, &y, &z) == 3) {',
            "    qg_imu_put16(w, (int16_t)x); qg_imu_put16(w + 2, (int16_t)y); qg_imu_put16(w + 4, (int16_t)z);",
            "    qg_imu_to_body(w);",
            '    printf("%d %d %d\\n", (int16_t)((w[0] << 8) | w[1]), (int16_t)((w[2] << 8) | w[3]), (int16_t)((w[4] << 8) | w[5]));',
            "  }", "  return 0;", "}"]
    (tmp_path / "main.c").write_text("\n".join(main) + "\n")
    stdin = "".join(f"{a} {b} {c}\n" for a, b, c in counts)
    for name in imu.ROTATION_NAMES:
        (tmp_path / "qg_params.h").write_text("".join(f"#define {k} {v}\n" for k, v in imu.c_macros(name)))
        exe = tmp_path / "rot"
        subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-I", str(tmp_path), "-I", str(platform_dir()),
                        str(tmp_path / "main.c"), "-o", str(exe)], check=True)
        out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True).stdout
        got = np.array([[int(v) for v in line.split()] for line in out.splitlines()])
        want = np.clip(np.round(ardupilot_model(name, counts)), -32768, 32767)   # not imu.matrix: ArduPilot's code
        assert np.max(np.abs(got - want)) <= 1, name


def rotation_config(tmp_path, rotation: str) -> str:
    path = tmp_path / f"os4_{rotation}.toml"
    path.write_text(re.sub(r'^rotation = "none"', f'rotation = "{rotation}"', default_config_path().read_text(),
                           count=1, flags=re.M))
    return str(path)


def test_rotation_reaches_the_params_header(tmp_path):
    from quadgen.codegen.emit.sources import params_header
    from quadgen.codegen.laws import build_law
    law = build_law("smc", load_config(rotation_config(tmp_path, "roll_180_yaw_45")))
    text = params_header(law, "float")
    assert "#define QG_IMU_ROTATION 9\n" in text
    assert "#define QG_IMU_BODY_Z(x, y, z) (- (z))\n" in text


def test_unknown_rotation_is_refused_in_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"\[imu\] rotation: unknown rotation 'yaw_30'"):
        load_config(rotation_config(tmp_path, "yaw_30"))
    result = run_cli("pil", "--law", "smc", "--imu-mount", "ROLL_180", "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "unknown rotation 'ROLL_180'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()
