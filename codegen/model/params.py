"""Load and validate the TOML configuration: vehicle parameters, controller settings, gains.

One schema describes every section and key; anything outside it is refused with one line
naming the key. A user file's [quad] must be complete (a vehicle is described whole); every
other section overlays the defaults of the bundled os4.toml key by key. The gain sections
[gains.<law>] and their defaults are the law registry's (codegen/laws/registry.py): each law's own
schema validates its section.
"""
from __future__ import annotations

import copy
import dataclasses

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from quadgen.codegen.model import DEFAULT_FRAME, FRAME_NAMES
from quadgen.errors import ConfigError

QUAD_KEYS = ("m", "l", "Ixx", "Iyy", "Izz", "Jr", "b", "d", "g", "omega_min", "omega_max")
CHANNELS = ("z", "xy", "phi", "theta", "psi")


def default_config_path() -> Path:
    return Path(str(resources.files("quadgen.data").joinpath("os4.toml")))


def bundled_config_path(name: str) -> Path:
    return Path(str(resources.files("quadgen.data").joinpath(f"{name}.toml")))


# --- validators: each takes (where, value) and returns the clean value or raises ConfigError


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value}")
    return value


def positive(where: str, value: Any) -> float:
    value = _number(where, value)
    if value <= 0.0:
        raise ConfigError(f"{where}: must be > 0, got {value:g}")
    return value


def non_negative(where: str, value: Any) -> float:
    value = _number(where, value)
    if value < 0.0:
        raise ConfigError(f"{where}: must be >= 0, got {value:g}")
    return value


def unit_interval(where: str, value: Any) -> float:
    value = _number(where, value)
    if not 0.0 < value < 1.0:
        raise ConfigError(f"{where}: must be between 0 and 1 (exclusive), got {value:g}")
    return value


def tilt_degrees(where: str, value: Any) -> float:
    value = positive(where, value)
    if value >= 80.0:
        raise ConfigError(f"{where}: must be below 80 degrees, got {value:g}")
    return value


def between(lo: float, hi: float, unit: str) -> Callable[[str, Any], float]:
    """A validator of a positive number in [lo, hi] (`unit` for the message)."""
    def check(where: str, value: Any) -> float:
        value = positive(where, value)
        if not lo <= value <= hi:
            raise ConfigError(f"{where}: must be between {lo:g} and {hi:g} {unit}, got {value:g}")
        return value
    check.accepts = f"{lo:g} to {hi:g}"  # for docs/config.md (codegen/report/configdoc.py)
    check.lo, check.hi, check.off = lo, hi, False   # the range, for the firmware's parameter service
    return check


# the simulator unrolls plant_rate / ctrl_rate RK4 steps per tick: below 100 Hz its build
# runs for minutes (1e-300 Hz passed the loader and hung `quadgen sim`)
CTRL_RATE_RANGE_HZ = (100.0, 10000.0)
control_rate = between(*CTRL_RATE_RANGE_HZ, "Hz")


def positive_triple(where: str, value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: expected a list of 3 positive numbers, got {value!r}")
    return tuple(positive(f"{where}[{i}]", v) for i, v in enumerate(value))  # type: ignore[return-value]


def non_negative_triple(where: str, value: Any) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: expected a list of 3 numbers >= 0, got {value!r}")
    return tuple(non_negative(f"{where}[{i}]", v) for i, v in enumerate(value))  # type: ignore[return-value]


def smc_channel(where: str, value: Any) -> tuple[float, float, float, float]:
    """[c, K, Q] as printed, or [c, K, Q, lambda] with an integral sliding surface."""
    if not isinstance(value, list) or len(value) not in (3, 4):
        raise ConfigError(f"{where}: expected [c, K, Q] or [c, K, Q, lambda] (numbers >= 0), got {value!r}")
    gains = tuple(non_negative(f"{where}[{i}]", v) for i, v in enumerate(value))
    return gains + (0.0,) * (4 - len(gains))  # type: ignore[return-value]


def smc_switch(where: str, value: Any) -> str:
    if value not in ("sat", "sgn"):
        raise ConfigError(f"{where}: must be \"sat\" or \"sgn\", got {value!r}")
    return value


def frame_name(where: str, value: Any) -> str:
    if value not in FRAME_NAMES:
        raise ConfigError(f"{where}: unknown frame {value!r}; choose one of "
                          f"{', '.join(repr(n) for n in FRAME_NAMES)}")
    return value


frame_name.accepts = " or ".join(f'"{n}"' for n in FRAME_NAMES)   # type: ignore[attr-defined]


def imu_rotation(where: str, value: Any) -> str:
    from quadgen.codegen.model.imu import ROTATION_NAMES
    if value not in ROTATION_NAMES:
        raise ConfigError(f"{where}: unknown rotation {value!r}; use an ArduPilot board rotation in lower case "
                          f"({', '.join(ROTATION_NAMES[:4])}, ..., {ROTATION_NAMES[-1]}; docs/hardware.md lists them)")
    return value


imu_rotation.accepts = ('an ArduPilot board rotation (AHRS_ORIENTATION) in lower case, a multiple of 45 deg: '   # type: ignore[attr-defined]
                        '"none", "yaw_45" ... "yaw_315", "roll_180", "roll_180_yaw_45" ..., "pitch_180", "roll_90", "roll_270", ... '
                        '(docs/hardware.md lists the 40)')


def thrust_expo(where: str, value: Any) -> float:
    """MOT_THST_EXPO: 0 is a linear ESC and motor, 1 thrust growing with the throttle squared."""
    value = _number(where, value)
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"{where}: must be within [0, 1] (0: thrust linear in the throttle, 1: its square; "
                          f"ArduPilot's MOT_THST_EXPO, 0.65 a common value), got {value:g}")
    return value


thrust_expo.accepts = "within [0, 1]"   # type: ignore[attr-defined]


def firmware_mode(where: str, value: Any) -> str:
    if value not in ("bench", "flight"):
        raise ConfigError(f"{where}: must be \"bench\" (attitude loops, the chapter's rig) or \"flight\" "
                          f"(the full cascade on host position), got {value!r}")
    return value


def lqi_weights(where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a table {{ Q = [q_e, q_de, q_int], R = r }}, got {value!r}")
    unknown = set(value) - {"Q", "R"}
    if unknown:
        raise ConfigError(f"{where}: unknown key {sorted(unknown)[0]!r} (allowed: Q, R)")
    for key in ("Q", "R"):
        if key not in value:
            raise ConfigError(f"{where}.{key}: missing; give Q = [q_e, q_de, q_int] and R = r")
    return {"Q": non_negative_triple(f"{where}.Q", value["Q"]), "R": positive(f"{where}.R", value["R"])}


estimator_tau = between(0.001, 60.0, "s")
# the firmware corrects at most once per tick (a background job), at least once a second
acc_rate = between(1.0, 1000.0, "Hz")


def acc_gate(where: str, value: Any) -> tuple[float, float]:
    """[lo, hi] in g: the accelerometer corrects only while lo <= |a| <= hi (1 g inside)."""
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where}: expected [lo, hi] in g with 0 < lo < 1 < hi <= 2, got {value!r}")
    lo, hi = (positive(f"{where}[{i}]", v) for i, v in enumerate(value))
    if not (lo < 1.0 < hi <= 2.0):
        raise ConfigError(f"{where}: expected [lo, hi] in g with 0 < lo < 1 < hi <= 2, got [{lo:g}, {hi:g}]")
    return lo, hi


Validator = Callable[[str, Any], Any]


def accel_offset(where: str, value: Any) -> tuple[float, float, float]:
    """[x, y, z] m/s^2: the board's accelerometer bias, measured once, subtracted before the angles."""
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: expected [x, y, z] in m/s^2 (each within +-2), got {value!r}")
    out = tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(value))
    for i, v in enumerate(out):
        if abs(v) > 2.0:   # the MPU-6050's zero-g offset is specified within 0.15 g
            raise ConfigError(f"{where}[{i}]: must be within +-2 m/s^2, got {v:g}")
    return out  # type: ignore[return-value]


def one_of(*choices: float) -> Validator:
    def check(where: str, value: Any) -> float:
        value = _number(where, value)
        if value not in choices:
            raise ConfigError(f"{where}: must be one of {', '.join(f'{c:g}' for c in choices)}, got {value:g}")
        return value
    check.accepts = "one of " + ", ".join(f"{c:g}" for c in choices)
    return check



def whole_between(lo: int, hi: int, unit: str, off: bool = False) -> Validator:
    """A whole number in [lo, hi] (`off`: 0 is allowed too and means "off"): the firmware uses these
    in preprocessor conditions and integer timer arithmetic."""
    def check(where: str, value: Any) -> int:
        value = _number(where, value)
        if not (value == int(value) and (lo <= value <= hi or (off and value == 0))):
            zero = "0 (off) or " if off else ""
            raise ConfigError(f"{where}: must be {zero}a whole number of {unit} within {lo}..{hi}, got {value:g}")
        return int(value)
    check.accepts = ("0 (off) or " if off else "") + f"a whole number, {lo} to {hi}"
    check.lo, check.hi, check.off = lo, hi, off
    return check


GCS_SYSIDS_MAX = 8          # the firmware's table (qg_telemetry.c): a few ground stations


def gcs_sysids(where: str, value: Any) -> tuple[int, ...]:
    """The MAVLink system ids whose commands, setpoints, position and heartbeats the board takes
    (empty: any ground station's). Ids 2..255: 0 is the broadcast address, never a sender, and 1
    is the board's own."""
    if not isinstance(value, list) or len(value) > GCS_SYSIDS_MAX:
        raise ConfigError(f"{where}: expected a list of at most {GCS_SYSIDS_MAX} system ids (2..255), [] for any "
                          f"ground station, got {value!r}")
    ids = tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(value))
    for i, v in enumerate(ids):
        if not (v == int(v) and 2 <= v <= 255):
            raise ConfigError(f"{where}[{i}]: must be a system id, a whole number within 2..255, got {v:g}")
    ids = tuple(int(v) for v in ids)
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{where}: each system id once, got {list(ids)}")
    return ids


gcs_sysids.accepts = f"a list of up to {GCS_SYSIDS_MAX} system ids, 2 to 255 ([]: any)"


def pulse_range(where: str, value: Any) -> tuple[int, int]:
    """[min, max] ESC pulse in us: min at zero thrust (and disarmed), max at omega_max; both within one
    400 Hz PWM period (2500 us)."""
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where}: expected [min, max] in us, for example [1000, 2000], got {value!r}")
    lo, hi = (whole_between(500, 2400, "us")(f"{where}[{i}]", v) for i, v in enumerate(value))
    if lo >= hi:
        raise ConfigError(f"{where}: min ({lo}) must be below max ({hi})")
    return lo, hi


def templates_folder(where: str, value: Any) -> str:
    """A folder of the user's templates, relative to the config file ("": the bundled ones only);
    load_config resolves it and checks its templates."""
    if not isinstance(value, str):
        raise ConfigError(f"{where}: expected a folder name in quotes, for example \"templates\", got {value!r}")
    return value


templates_folder.accepts = 'a folder, relative to the config file ("": the bundled templates only)'


# section -> key -> validator. The gain tables "gains.<law>" are the registry's (gain_sections()).
SCHEMA: dict[str, dict[str, Validator]] = {
    "quad": {**{key: positive for key in QUAD_KEYS}, "frame": frame_name},
    "controller": {
        "ctrl_rate": control_rate,
        "max_tilt_deg": tilt_degrees,
        "integrator_limit": positive,
        "min_thrust_ratio": unit_interval,
        "min_cos_tilt": unit_interval,
    },
    "estimator": {
        "tau_s": estimator_tau,
        "acc_rate_hz": acc_rate,
        "acc_gate": acc_gate,
        "gyro_fs_dps": one_of(250.0, 500.0, 1000.0, 2000.0),
        "accel_fs_g": one_of(2.0, 4.0, 8.0, 16.0),
        "acc_offset": accel_offset,
    },
    "imu": {"rotation": imu_rotation},
    "firmware": {
        "outer_rate_hz": whole_between(1, 1000, "Hz"),
        "esc_us": pulse_range,
        "thrust_expo": thrust_expo,
        "spin_min_us": whole_between(500, 2400, "us", off=True),
        "heartbeat_timeout_ms": whole_between(100, 60000, "ms", off=True),
        "gcs_sysids": gcs_sysids,
        "arm_level_deg": between(0.5, 30.0, "deg"),
        "mode": firmware_mode,
        "tilt_limit_deg": between(1.0, 80.0, "deg"),
        "position_timeout_ms": whole_between(10, 5000, "ms"),
        # the spool (ArduPilot's AP_Motors spool states): the ground idle pulse (MOT_SPIN_ARM),
        # the host thrust setpoint that asks for take-off, and the authority's ramp (MOT_SPOOL_TIME,
        # whose range 0..2 s and 0.05 s floor are ArduPilot's)
        "idle_us": whole_between(500, 2400, "us"),
        "takeoff_thrust": unit_interval,
        "spool_time_s": between(0.05, 2.0, "s"),
    },
    "emit": {"templates": templates_folder},
    "envelope": {
        "max_rate": positive,
        "max_pos_error": positive,
        "max_position": positive,
        "max_vel_error": positive,
        "max_ref_accel": positive,
        "max_yaw": positive,
    },
}


@dataclass
class Config:
    """A validated configuration. `source` names the file it came from (for generated headers)."""

    quad: dict[str, float]
    controller: dict[str, float]
    gains: dict[str, dict[str, Any]]
    envelope: dict[str, float]
    estimator: dict[str, Any]
    firmware: dict[str, Any]
    imu: dict[str, Any] = dataclasses.field(default_factory=lambda: {"rotation": "none"})
    emit: dict[str, Any] = dataclasses.field(default_factory=lambda: {"templates": ""})  # templates: a checked absolute folder or ""
    source: str = "os4.toml (default)"
    frame: str = DEFAULT_FRAME   # [quad] frame: a key of quadgen.codegen.model.FRAMES

    def law_gains(self, law: str) -> dict[str, Any]:
        """The gains law `law` flies: its record's defaults overlaid by this config's [gains.<law>]
        (a law registered after the config was loaded, a user's file, gets them here)."""
        from quadgen.codegen.laws import registry
        rec = registry.record(law)
        if rec.key in self.gains:
            return self.gains[rec.key]
        return rec.gains(origin=self.source)


def with_firmware_mode(cfg: Config, mode: str | None) -> Config:
    """The config with [firmware] mode set from the command line (None: as it is)."""
    if mode is None:
        return cfg
    return dataclasses.replace(cfg, firmware={**cfg.firmware, "mode": firmware_mode("--mode", mode)})


def law_key(law: str) -> str:
    """The config section name of a law ("fl-lqi" -> "fl_lqi"); LawError for an unknown law."""
    from quadgen.codegen.laws import registry
    return registry.record(law).key


def gain_sections() -> dict[str, Any]:
    """{"gains.<key>": record} of every registered law."""
    from quadgen.codegen.laws import registry
    return {f"gains.{r.key}": r for r in registry.records()}


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file; give an existing TOML file to --params") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc}); give a readable UTF-8 TOML file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None


_DEFAULTS_READ: dict[tuple, dict[str, Any]] = {}


def _read_defaults(path: Path) -> dict[str, Any]:
    """The bundled defaults, parsed once per version of the file (every load_config reads them;
    a Monte Carlo or a mutation sweep loads thousands of configs); a copy each time, as the
    validators may change what they are given."""
    try:
        st = path.stat()
        key = (str(path), st.st_mtime_ns, st.st_size)
    except OSError:
        return _read_toml(path)
    if key not in _DEFAULTS_READ:
        _DEFAULTS_READ.clear()
        _DEFAULTS_READ[key] = _read_toml(path)
    return copy.deepcopy(_DEFAULTS_READ[key])


def _flatten_sections(raw: dict[str, Any], origin: str) -> dict[str, dict[str, Any]]:
    """{"quad": {...}, "gains": {"smc": {...}}} -> {"quad": {...}, "gains.smc": {...}}."""
    sections: dict[str, dict[str, Any]] = {}
    for name, body in raw.items():
        if name == "gains" and isinstance(body, dict):
            for law, table in body.items():
                sections[f"gains.{law}"] = table
        else:
            sections[name] = body
    gains = gain_sections()
    for name, body in sections.items():
        if name not in SCHEMA and name not in gains:
            allowed = ", ".join(f"[{s}]" for s in (*SCHEMA, *gains))
            raise ConfigError(f"{origin}: unknown section [{name}] (allowed: {allowed})")
        if not isinstance(body, dict):
            raise ConfigError(f"{origin}: [{name}] must be a table of keys")
    return sections


def _validate_section(name: str, body: dict[str, Any], origin: str) -> dict[str, Any]:
    if name.startswith("gains."):
        from quadgen.codegen.laws.registry import validate_gains
        return validate_gains(gain_sections()[name], body, origin)
    schema = SCHEMA[name]
    clean = {}
    for key, value in body.items():
        if key not in schema:
            raise ConfigError(f"{origin}: unknown key {key!r} in [{name}] (allowed: {', '.join(schema)})")
        clean[key] = schema[key](f"{origin}: [{name}] {key}", value)
    return clean


def _check_consistency(cfg: dict[str, dict[str, Any]], origin: str) -> None:
    quad = cfg["quad"]
    if quad["omega_min"] >= quad["omega_max"]:
        raise ConfigError(f"{origin}: [quad] omega_min ({quad['omega_min']:g}) must be below omega_max ({quad['omega_max']:g})")
    hover = math.sqrt(quad["m"] * quad["g"] / (4.0 * quad["b"]))
    if hover >= quad["omega_max"]:
        raise ConfigError(
            f"{origin}: [quad] omega_max ({quad['omega_max']:g} rad/s) cannot lift the vehicle "
            f"(hover needs sqrt(m g / 4 b) = {hover:.4g} rad/s); raise omega_max or b, or lower m or g"
        )


def _check_estimator(cfg: dict[str, dict[str, Any]], origin: str) -> None:
    est, rate = cfg["estimator"], cfg["envelope"]["max_rate"]
    if est["acc_gate"][1] >= est["accel_fs_g"]:
        raise ConfigError(f"{origin}: [estimator] acc_gate upper end ({est['acc_gate'][1]:g} g) must be below "
                          f"accel_fs_g ({est['accel_fs_g']:g} g), where the accelerometer clips")
    if math.radians(est["gyro_fs_dps"]) <= rate:
        raise ConfigError(f"{origin}: [estimator] gyro_fs_dps ({est['gyro_fs_dps']:g} deg/s) does not cover "
                          f"[envelope] max_rate ({rate:g} rad/s = {math.degrees(rate):.0f} deg/s)")


def _check_firmware(cfg: dict[str, dict[str, Any]], origin: str) -> None:
    # the failsafe sits above the commanded clamp (the flown tilt overshoots it: the seed's 2 m
    # acquisition reaches 37 deg with backstepping) and within the estimator's range (1.5 x the clamp)
    fw = cfg["firmware"]
    lo, hi = fw["esc_us"]
    spin_min_set = fw["spin_min_us"] != 0
    if not spin_min_set:                 # "off": thrust starts at the lowest pulse, whatever esc_us says
        fw["spin_min_us"] = lo
    if not lo <= fw["spin_min_us"] < hi:
        raise ConfigError(f"{origin}: [firmware] spin_min_us ({fw['spin_min_us']}) must be inside the ESC range "
                          f"esc_us [{lo}, {hi}): the pulse where thrust starts (ArduPilot's MOT_SPIN_MIN)")
    # ArduPilot refuses to arm with MOT_SPIN_ARM above MOT_SPIN_MIN: ground idle is a spin below
    # the thrust curve's start, so the spool's ramp from idle to the law's lowest thrust never
    # drops the pulse. "off" models no dead band (the curve starts at esc_us min): idle's thrust
    # is then bounded by the weight rule of _check_spool instead.
    if spin_min_set and fw["idle_us"] > fw["spin_min_us"]:
        raise ConfigError(f"{origin}: [firmware] idle_us ({fw['idle_us']}) must not be above spin_min_us "
                          f"({fw['spin_min_us']}): ground idle spins below where thrust starts (ArduPilot's "
                          "MOT_SPIN_ARM <= MOT_SPIN_MIN); lower idle_us or raise spin_min_us")
    lim, tilt = cfg["firmware"]["tilt_limit_deg"], cfg["controller"]["max_tilt_deg"]
    if not tilt <= lim <= 1.5 * tilt:
        raise ConfigError(f"{origin}: [firmware] tilt_limit_deg ({lim:g}) must be between [controller] max_tilt_deg "
                          f"({tilt:g}) and 1.5 x it ({1.5 * tilt:g}), the estimator's range")


# ArduPilot's MOT_SPIN_ARM: at most 0.2 of the ESC range ("0.2: High")
IDLE_SPAN_MAX = 0.2
# and the four motors at idle lift at most this share of the weight (idle never lifts, tips or
# slides the vehicle, with margin for a light gust)
IDLE_WEIGHT_MAX = 0.5


HOVER_KEYS = "m, g, b, omega_max"  # what hover_thrust_ratio reads, named in the refusals that use it


def hover_thrust_ratio(quad: dict[str, float]) -> float:
    """The hover thrust as a share of the full thrust 4 b omega_max^2 (the host's thrust setpoint)."""
    w = quad["omega_max"]
    return quad["m"] * quad["g"] / (4.0 * quad["b"] * w * w)  # w * w: a huge w is inf, not OverflowError


def idle_us_max(cfg: dict[str, dict[str, Any]]) -> int:
    """The highest safe [firmware] idle_us: IDLE_SPAN_MAX of the ESC range, and no more than
    IDLE_WEIGHT_MAX of the weight on the ESC map (pulse linear in omega^2)."""
    lo, hi = cfg["firmware"]["esc_us"]
    share = min(IDLE_SPAN_MAX, IDLE_WEIGHT_MAX * hover_thrust_ratio(cfg["quad"]))
    return int(math.floor(lo + share * (hi - lo)))


def _check_spool(cfg: dict[str, dict[str, Any]], origin: str) -> None:
    fw = cfg["firmware"]
    lo, top = fw["esc_us"][0], idle_us_max(cfg)
    if not lo <= fw["idle_us"] <= top:
        raise ConfigError(f"{origin}: [firmware] idle_us ({fw['idle_us']}) must be between esc_us min ({lo}) and "
                          f"{top} us (ground idle lifts at most {IDLE_WEIGHT_MAX:g} of the weight, at most "
                          f"{IDLE_SPAN_MAX:g} of the ESC range; from [quad] {HOVER_KEYS} and esc_us); set idle_us "
                          "in that range, or check those keys")
    hover = hover_thrust_ratio(cfg["quad"])
    if fw["takeoff_thrust"] >= hover:
        raise ConfigError(f"{origin}: [firmware] takeoff_thrust ({fw['takeoff_thrust']:g}) must be below the hover "
                          f"thrust ({hover:.4g} of full thrust, from [quad] {HOVER_KEYS}), or the motors never spool up to lift off")


def load_config(path: str | Path | None = None) -> Config:
    """Load the bundled defaults, overlaid by `path` if given. Raises ConfigError."""
    default_path = default_config_path()
    merged = {name: _validate_section(name, body, default_path.name)
              for name, body in _flatten_sections(_read_defaults(default_path), default_path.name).items()}
    for name, rec in gain_sections().items():  # every law's defaults, from its registry record
        merged[name] = rec.gains()
    origin = "os4.toml (default)"
    if path is not None:
        path = Path(path)
        origin = path.name
        user = _flatten_sections(_read_toml(path), origin)
        if "quad" not in user:
            raise ConfigError(f"{origin}: missing section [quad] (keys {', '.join(QUAD_KEYS)})")
        for key in QUAD_KEYS:
            if key not in user["quad"]:
                raise ConfigError(f"{origin}: [quad] is missing key {key!r}; every vehicle needs {', '.join(QUAD_KEYS)}")
        for name, body in user.items():
            merged.setdefault(name, {}).update(_validate_section(name, body, origin))
        folder = user.get("emit", {}).get("templates")
        if folder:  # relative to the config file; checked as --templates is
            from quadgen.codegen.emit.render import check_templates
            resolved = (path.parent / folder).resolve()
            check_templates(resolved, f"{origin}: [emit] templates {folder!r} ({resolved})")
            merged["emit"]["templates"] = str(resolved)
    _check_consistency(merged, origin)
    _check_estimator(merged, origin)
    _check_firmware(merged, origin)
    _check_spool(merged, origin)
    gains = {name.split(".", 1)[1]: body for name, body in merged.items() if name.startswith("gains.")}
    quad = dict(merged["quad"])
    frame = quad.pop("frame", DEFAULT_FRAME)   # a name, kept apart from the vehicle's numbers
    return Config(
        quad=quad,
        controller=merged["controller"],
        gains=gains,
        envelope=merged["envelope"],
        estimator=merged["estimator"],
        firmware=merged["firmware"],
        imu=merged["imu"],
        emit=merged["emit"],
        source=str(path) if path is not None else origin,
        frame=frame,
    )
