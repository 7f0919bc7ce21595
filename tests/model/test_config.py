"""Configuration errors: one line naming the key, exit code 2, no traceback."""
import pytest

from quadgen.codegen.model.params import QUAD_KEYS, load_config
from quadgen.errors import ConfigError
from conftest import run_cli

GOOD_QUAD = """[quad]
m = 0.52
l = 0.232
Ixx = 6.228e-3
Iyy = 6.225e-3
Izz = 1.121e-2
Jr = 6.01e-5
b = 3.13e-5
d = 7.5e-7
g = 9.81
omega_min = 30.0
omega_max = 350.0
"""


def write(tmp_path, text):
    path = tmp_path / "params.toml"
    path.write_text(text)
    return path


def test_bundled_configs_load():
    from quadgen.codegen.model.params import bundled_config_path
    heavy = load_config(bundled_config_path("heavy450"))
    assert heavy.quad["m"] == 1.2
    assert heavy.gains["smc"]["switch"] == "sat"  # sections it lacks come from the defaults


@pytest.mark.parametrize("key", QUAD_KEYS)
def test_missing_quad_key_is_named(tmp_path, key):
    text = "\n".join(line for line in GOOD_QUAD.splitlines() if not line.startswith(f"{key} "))
    with pytest.raises(ConfigError, match=f"missing key '{key}'"):
        load_config(write(tmp_path, text))


@pytest.mark.parametrize("key,value,message", [
    ("m", "0.0", r"\[quad\] m: must be > 0, got 0"),
    ("m", "-1.0", r"\[quad\] m: must be > 0, got -1"),
    ("Ixx", "nan", r"\[quad\] Ixx: must be finite, got nan"),
    ("Izz", "inf", r"\[quad\] Izz: must be finite"),
    ("b", '"fast"', r"\[quad\] b: expected a number, got str"),
    ("omega_max", "100.0", r"omega_max \(100 rad/s\) cannot lift the vehicle"),
    ("omega_min", "400.0", r"omega_min \(400\) must be below omega_max"),
])
def test_bad_quad_value_is_refused(tmp_path, key, value, message):
    text = GOOD_QUAD.replace(f"\n{key} = ", f"\n{key} = {value} #", 1)
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, text))


def test_unknown_key_and_section(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key 'mass' in \[quad\]"):
        load_config(write(tmp_path, GOOD_QUAD + "mass = 1.0\n"))
    with pytest.raises(ConfigError, match=r"unknown section \[motors\]"):
        load_config(write(tmp_path, GOOD_QUAD + "[motors]\nkv = 900\n"))


def test_bad_gains(tmp_path):
    with pytest.raises(ConfigError, match=r"\[gains.smc\] switch: must be \"sat\" or \"sgn\""):
        load_config(write(tmp_path, GOOD_QUAD + '[gains.smc]\nswitch = "tanh"\n'))
    with pytest.raises(ConfigError, match=r"\[gains.backstepping\] z: expected a list of 3"):
        load_config(write(tmp_path, GOOD_QUAD + "[gains.backstepping]\nz = [1.0, 2.0]\n"))
    with pytest.raises(ConfigError, match=r"\[gains.backstepping\] z\[1\]: must be > 0"):
        load_config(write(tmp_path, GOOD_QUAD + "[gains.backstepping]\nz = [1.0, -2.0, 1.0]\n"))


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(write(tmp_path, "[quad\nm = 1"))
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "absent.toml")


def test_cli_refuses_bad_file_in_one_line(tmp_path):
    path = write(tmp_path, GOOD_QUAD.replace("m = 0.52", "m = -0.52"))
    out = tmp_path / "out"
    result = run_cli("sim", "--law", "smc", "--params", str(path), "--out", str(out))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "[quad] m: must be > 0" in lines[0]
    assert "Traceback" not in result.stderr
    assert not out.exists()  # nothing half-written


def test_cli_unstabilisable_lqi_weights(tmp_path):
    path = write(tmp_path, GOOD_QUAD + "[gains.fl_lqi]\nz = { Q = [100.0, 10.0, 0.0], R = 1.0 }\n")
    result = run_cli("sim", "--law", "fl-lqi", "--params", str(path), "--out", str(tmp_path / "o"))
    assert result.returncode == 2 and "LQI design" in result.stderr and "Traceback" not in result.stderr


ESTIMATOR_CASES = [
    ("tau_s = 0.0", r"\[estimator\] tau_s: must be > 0, got 0"),
    ("tau_s = 100.0", r"\[estimator\] tau_s: must be between 0.001 and 60 s, got 100"),
    ("acc_rate_hz = 5000.0", r"\[estimator\] acc_rate_hz: must be between 1 and 1000 Hz"),
    ("acc_gate = [1.1, 1.25]", r"\[estimator\] acc_gate: expected \[lo, hi\] in g with 0 < lo < 1 < hi <= 2"),
    ("acc_gate = [0.75]", r"\[estimator\] acc_gate: expected \[lo, hi\]"),
    ("acc_gate = [0.75, nan]", r"\[estimator\] acc_gate\[1\]: must be finite"),
    ("gyro_fs_dps = 300.0", r"\[estimator\] gyro_fs_dps: must be one of 250, 500, 1000, 2000, got 300"),
    ("gyro_fs_dps = 250.0", r"gyro_fs_dps \(250 deg/s\) does not cover \[envelope\] max_rate"),
    ("accel_fs_g = 2.0\nacc_gate = [0.5, 2.0]", r"acc_gate upper end \(2 g\) must be below accel_fs_g \(2 g\)"),
    ("bogus = 1.0", r"unknown key 'bogus' in \[estimator\]"),
    ("acc_offset = [0.0, 0.0]", r"\[estimator\] acc_offset: expected \[x, y, z\] in m/s\^2"),
    ("acc_offset = [0.0, 3.0, 0.0]", r"\[estimator\] acc_offset\[1\]: must be within \+-2 m/s\^2, got 3"),
]
FIRMWARE_CASES = [
    ("outer_rate_hz = 0", r"\[firmware\] outer_rate_hz: must be a whole number of Hz within 1..1000, got 0"),
    ("outer_rate_hz = 50.5", r"\[firmware\] outer_rate_hz: must be a whole number of Hz within 1..1000, got 50.5"),
    ("esc_us = [2000, 1000]", r"\[firmware\] esc_us: min \(2000\) must be below max \(1000\)"),
    ("esc_us = [1000]", r"\[firmware\] esc_us: expected \[min, max\] in us"),
    ("esc_us = [1000, 2600]", r"\[firmware\] esc_us\[1\]: must be a whole number of us within 500..2400, got 2600"),
    ("esc_us = [1000, nan]", r"\[firmware\] esc_us\[1\]: must be finite"),
    ("heartbeat_timeout_ms = 50", r"heartbeat_timeout_ms: must be 0 \(off\) or a whole number of ms within 100..60000"),
    ("arm_level_deg = 45.0", r"\[firmware\] arm_level_deg: must be between 0.5 and 30 deg, got 45"),
    ("arm_level_deg = true", r"\[firmware\] arm_level_deg"),
    ('mode = "free"', r'\[firmware\] mode: must be "bench" \(attitude loops, the chapter\'s rig\) or "flight"'),
    ("mode = 1", r'\[firmware\] mode: must be "bench"'),
    ("tilt_limit_deg = 30.0", r"\[firmware\] tilt_limit_deg \(30\) must be between \[controller\] max_tilt_deg \(35\) and 1.5 x it \(52.5\)"),
    ("tilt_limit_deg = 60.0", r"\[firmware\] tilt_limit_deg \(60\) must be between"),
    ("position_timeout_ms = 5", r"\[firmware\] position_timeout_ms: must be a whole number of ms within 10..5000, got 5"),
    # ground idle: at least the ESC minimum, at most the pulse at which four motors lift half the
    # weight (OS4: hover at 0.3326 of full thrust, half of it 0.1663 of the range: 1166 us)
    ("idle_us = 999", r"\[firmware\] idle_us \(999\) must be between esc_us min \(1000\) and 1166 us"),
    ("idle_us = 1167", r"\[firmware\] idle_us \(1167\) must be between esc_us min \(1000\) and 1166 us"),
    ("esc_us = [1150, 1900]", r"\[firmware\] idle_us \(1100\) must be between esc_us min \(1150\) and 1274 us"),
    # ArduPilot's MOT_SPIN_ARM <= MOT_SPIN_MIN: idle at or below a configured thrust start
    ("spin_min_us = 1080", r"\[firmware\] idle_us \(1100\) must not be above spin_min_us \(1080\): ground idle spins "
                           r"below where thrust starts \(ArduPilot's MOT_SPIN_ARM <= MOT_SPIN_MIN\)"),
    ("idle_us = 1100.5", r"\[firmware\] idle_us: must be a whole number of us within 500..2400, got 1100.5"),
    ("takeoff_thrust = 0.34", r"\[firmware\] takeoff_thrust \(0.34\) must be below the hover thrust \(0.3326 of full"),
    ("takeoff_thrust = 0", r"\[firmware\] takeoff_thrust: must be between 0 and 1 \(exclusive\), got 0"),
    ("spool_time_s = 0.01", r"\[firmware\] spool_time_s: must be between 0.05 and 2 s, got 0.01"),
    ("spool_time_s = inf", r"\[firmware\] spool_time_s: must be finite"),
    ("gcs_sysids = 255", r"\[firmware\] gcs_sysids: expected a list of at most 8 system ids \(2..255\), \[\] for any"),
    ("gcs_sysids = [255, 1]", r"\[firmware\] gcs_sysids\[1\]: must be a system id, a whole number within 2..255, got 1"),
    ("gcs_sysids = [0]", r"\[firmware\] gcs_sysids\[0\]: must be a system id, a whole number within 2..255, got 0"),
    ("gcs_sysids = [245, 245]", r"\[firmware\] gcs_sysids: each system id once, got \[245, 245\]"),
    ("gcs_sysids = [2, 3, 4, 5, 6, 7, 8, 9, 10]", r"\[firmware\] gcs_sysids: expected a list of at most 8"),
]


@pytest.mark.parametrize("section,line,message", [("estimator", *c) for c in ESTIMATOR_CASES]
                         + [("firmware", *c) for c in FIRMWARE_CASES])
def test_bad_estimator_and_firmware_keys_are_named(tmp_path, section, line, message):
    with pytest.raises(ConfigError, match=message):
        load_config(write(tmp_path, GOOD_QUAD + f"[{section}]\n" + line + "\n"))


def test_idle_is_capped_at_a_fifth_of_the_esc_range_for_a_heavy_vehicle(tmp_path):
    """ArduPilot's MOT_SPIN_ARM goes up to 0.2 of the range: for a vehicle hovering at 0.448 of
    full thrust (m = 0.7 kg) half the weight would be 0.224 of it, so 0.2 (1200 us) is the cap."""
    heavy = GOOD_QUAD.replace("m = 0.52", "m = 0.7")
    assert load_config(write(tmp_path, heavy + "[firmware]\nidle_us = 1200\n")).firmware["idle_us"] == 1200
    with pytest.raises(ConfigError, match=r"idle_us \(1201\) must be between esc_us min \(1000\) and 1200 us"):
        load_config(write(tmp_path, heavy + "[firmware]\nidle_us = 1201\n"))


def test_idle_at_or_below_a_configured_spin_minimum(tmp_path):
    """MOT_SPIN_ARM <= MOT_SPIN_MIN: idle 1100 with the thrust starting at 1100 loads, at 1099 it
    is refused on the command line in one line, exit 2, nothing written; "off" (0) is no dead band."""
    ok = load_config(write(tmp_path, GOOD_QUAD + "[firmware]\nspin_min_us = 1100\n")).firmware
    assert (ok["idle_us"], ok["spin_min_us"]) == (1100, 1100)
    assert load_config(write(tmp_path, GOOD_QUAD + "[firmware]\nspin_min_us = 0\n")).firmware["spin_min_us"] == 1000
    path, out = write(tmp_path, GOOD_QUAD + "[firmware]\nspin_min_us = 1099\n"), tmp_path / "out"
    result = run_cli("sim", "--law", "smc", "--params", str(path), "--out", str(out))
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and "idle_us (1100) must not be above spin_min_us (1099)" in lines[0]
    assert not out.exists()


def test_estimator_defaults_reach_the_generated_params_header():
    from quadgen.codegen.emit.sources import estimator_macros
    cfg = load_config()
    assert cfg.estimator == {"tau_s": 0.5, "acc_rate_hz": 100.0, "acc_gate": (0.75, 1.25),
                             "gyro_fs_dps": 1000.0, "accel_fs_g": 8.0, "acc_offset": (0.0, 0.0, 0.0)}
    macros = dict(estimator_macros(cfg))
    assert macros["QG_EST_TAU_S"] == "0.5f" and macros["QG_MPU_GYRO_FS"] == "2" and macros["QG_MPU_ACCEL_FS"] == "2"



def test_firmware_keys_reach_the_generated_params_header(tmp_path):
    from quadgen.codegen.emit.sources import firmware_macros
    assert dict(firmware_macros(load_config())) == {
        "QG_OUTER_RATE_HZ": "100UL", "QG_ESC_US_MIN": "1000", "QG_ESC_US_MAX": "2000",
        "QG_HEARTBEAT_TIMEOUT_MS": "1500", "QG_GCS_SYSIDS_N": "0", "QG_GCS_SYSIDS": "{0}", "QG_ARM_LEVEL_DEG": "5.0f", "QG_TILT_LIMIT_DEG": "40.0f", "QG_BENCH_MODE": "1",
        "QG_POSITION_TIMEOUT_MS": "100", "QG_IDLE_US": "1100", "QG_TAKEOFF_THRUST": "0.05f", "QG_SPOOL_TIME_S": "0.5f"}
    cfg = load_config(write(tmp_path, GOOD_QUAD + "[firmware]\nheartbeat_timeout_ms = 0\nouter_rate_hz = 50.0\n"
                            'mode = "flight"\nposition_timeout_ms = 250\ngcs_sysids = [255, 245]\n'))
    macros = dict(firmware_macros(cfg))
    assert macros["QG_GCS_SYSIDS_N"] == "2" and macros["QG_GCS_SYSIDS"] == "{255, 245}"
    assert macros["QG_HEARTBEAT_TIMEOUT_MS"] == "0" and macros["QG_OUTER_RATE_HZ"] == "50UL"
    assert macros["QG_BENCH_MODE"] == "0" and macros["QG_POSITION_TIMEOUT_MS"] == "250"
