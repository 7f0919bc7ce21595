"""The MEGA firmware's MAVLink services as a ground station sees them, defined once: the custom
modes of HEARTBEAT, the parameter table (PARAM_VALUE names, types, ranges, which are writable),
the AUTOPILOT_VERSION capabilities and the frame signs. `services_header` renders them into the
sketch's generated qg_mav_gen.h; the host tools (`quadgen param`, docs/telemetry.md) read the
same definitions.

Parameters come from the config the firmware was built with: the [firmware] and [estimator] keys
the platform uses, the loop rate and mode, and the law's gains. Writable ones are the settings the
platform reads at run time (range-checked on the chip against the config's own validators'
ranges, applied only while disarmed, kept in EEPROM); the rest are compiled in and read-only.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from quadgen.codegen.model import MAVLINK_AXIS_SIGNS

# HEARTBEAT.custom_mode (base_mode has MAV_MODE_FLAG_CUSTOM_MODE_ENABLED). The numbers sit outside
# ArduCopter's mode table, which ground stations (MAVProxy, pymavlink) apply to any quadrotor with
# the custom-mode flag: theirs would put ArduCopter's names on this board's modes.
CUSTOM_MODES = {"bench": 100, "flight": 101, "calibrating": 102, "failsafe": 103}
MODE_DOC = {
    "bench": "built for the bench (attitude loops, setpoints from SET_ATTITUDE_TARGET); ready",
    "flight": "built for flight (the full cascade on the host's position); ready",
    "calibrating": "gyro calibration after boot, or a level calibration under way: arming refused",
    "failsafe": "a fault that disarms is active (SYS_STATUS health, STATUSTEXT name it): arming refused",
}
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
PARAM_ID_LEN = 16                 # PARAM_VALUE.param_id: char[16], not terminated when full
G_STD = 9.80665                   # the chip's m/s^2 per g (qg_calib.c's send_acc_offset)

TYPES = {"REAL32": mavlink.MAV_PARAM_TYPE_REAL32, "UINT8": mavlink.MAV_PARAM_TYPE_UINT8,
         "UINT16": mavlink.MAV_PARAM_TYPE_UINT16}


@dataclass(frozen=True)
class Param:
    name: str                     # PARAM_VALUE.param_id
    ptype: str                    # a key of TYPES (integers are sent C-cast into the float)
    value: float                  # the compiled value (writable: the default until set)
    key: tuple = ()               # (section, key[, index]) of the config, for `quadgen param load`
    writable: bool = False
    lo: float = 0.0
    hi: float = 0.0
    off: bool = False             # 0 is allowed too (and means "off")
    unit: str = ""


def _rng(section: str, key: str):
    from quadgen.codegen.model.params import SCHEMA
    check = SCHEMA[section][key]
    return float(check.lo), float(check.hi), bool(check.off)


def param_table(law) -> list[Param]:
    """The board's parameters for a Law (its config, rate and gains), in the order PARAM_VALUE
    indexes them: the writable ones first."""
    out = settings_table(law.config, float(law.ctrl_rate))
    for ch, gains in law.channel_gains.items():   # compiled into the law's C: read-only
        for i, g in enumerate(gains):
            out.append(Param(f"GAIN_{ch.upper()}_{i}", "REAL32", float(g), (f"gains.{law.name}", ch, i)))
    for p in out:
        if len(p.name) > PARAM_ID_LEN:
            raise ValueError(f"parameter name {p.name!r} is longer than MAVLink's {PARAM_ID_LEN} characters")
    return out


def settings_table(cfg, ctrl_rate: float) -> list[Param]:
    """The platform's parameters of a config (all but the law's gains), table order."""
    fw, est = cfg.firmware, cfg.estimator
    lo, hi, off = _rng("firmware", "heartbeat_timeout_ms")
    a_lo, a_hi, _ = _rng("firmware", "arm_level_deg")
    t_lo, t_hi, _ = _rng("firmware", "tilt_limit_deg")
    max_tilt = cfg.controller["max_tilt_deg"]
    acc_lim = G_STD / 8.0         # the chip's stored-offset limit (qg_store.h: 1/8 g)
    out = [
        Param("FW_HB_TIMEOUT", "UINT16", fw["heartbeat_timeout_ms"], ("firmware", "heartbeat_timeout_ms"),
              True, lo, hi, off, "ms"),
        Param("FW_ARM_LEVEL", "REAL32", fw["arm_level_deg"], ("firmware", "arm_level_deg"), True, a_lo, a_hi,
              unit="deg"),
        # the config's own consistency rule too: within [max_tilt_deg, 1.5 x max_tilt_deg]
        Param("FW_TILT_LIMIT", "REAL32", fw["tilt_limit_deg"], ("firmware", "tilt_limit_deg"), True,
              max(t_lo, max_tilt), min(t_hi, 1.5 * max_tilt), unit="deg"),
    ]
    out += [Param(f"EST_ACC_OFF_{a}", "REAL32", est["acc_offset"][i], ("estimator", "acc_offset", i), True,
                  -acc_lim, acc_lim, unit="m/s^2") for i, a in enumerate("XYZ")]
    out += [
        Param("FW_LOOP_HZ", "UINT16", ctrl_rate, ("controller", "ctrl_rate"), unit="Hz"),
        Param("FW_MODE", "UINT8", 0.0 if fw["mode"] == "bench" else 1.0, ("firmware", "mode")),
        Param("FW_OUTER_HZ", "UINT16", fw["outer_rate_hz"], ("firmware", "outer_rate_hz"), unit="Hz"),
        Param("FW_ESC_MIN_US", "UINT16", fw["esc_us"][0], ("firmware", "esc_us", 0), unit="us"),
        Param("FW_ESC_MAX_US", "UINT16", fw["esc_us"][1], ("firmware", "esc_us", 1), unit="us"),
        Param("FW_POS_TIMEOUT", "UINT16", fw["position_timeout_ms"], ("firmware", "position_timeout_ms"), unit="ms"),
        Param("FW_IDLE_US", "UINT16", fw["idle_us"], ("firmware", "idle_us"), unit="us"),
        Param("FW_TAKEOFF_THR", "REAL32", fw["takeoff_thrust"], ("firmware", "takeoff_thrust")),
        Param("FW_SPOOL_S", "REAL32", fw["spool_time_s"], ("firmware", "spool_time_s"), unit="s"),
        Param("EST_TAU_S", "REAL32", est["tau_s"], ("estimator", "tau_s"), unit="s"),
        Param("EST_ACC_HZ", "REAL32", est["acc_rate_hz"], ("estimator", "acc_rate_hz"), unit="Hz"),
        Param("EST_GATE_LO", "REAL32", est["acc_gate"][0], ("estimator", "acc_gate", 0), unit="g"),
        Param("EST_GATE_HI", "REAL32", est["acc_gate"][1], ("estimator", "acc_gate", 1), unit="g"),
        Param("EST_GYRO_FS", "REAL32", est["gyro_fs_dps"], ("estimator", "gyro_fs_dps"), unit="deg/s"),
        Param("EST_ACCEL_FS", "REAL32", est["accel_fs_g"], ("estimator", "accel_fs_g"), unit="g"),
    ]
    return out


def writable_hash(table: list[Param]) -> int:
    """One byte naming the writable parameters' layout: an EEPROM record of another layout is ignored."""
    text = ";".join(f"{p.name}:{p.ptype}" for p in table if p.writable and not p.name.startswith("EST_ACC_OFF"))
    return zlib.crc32(text.encode()) & 0xFF


def _c_float(v: float) -> str:
    return f"{float(v)!r}f"   # repr: the shortest decimal that reads back as the same double


def services_header(law, banner: str) -> str:
    """qg_mav_gen.h: the frame signs, the custom modes, the capabilities and the parameter table."""
    table = param_table(law)
    sx, sy, sz = MAVLINK_AXIS_SIGNS
    lines = [f"/* {banner} */",
             "/* Generated by quadgen.codegen.build.services: the frame signs (codegen/model/__init__.py MAVLINK_AXIS_SIGNS),",
             " * the custom modes, the AUTOPILOT_VERSION capabilities and the parameter table. Do not edit. */",
             "#ifndef QG_MAV_GEN_H", "#define QG_MAV_GEN_H", "",
             "/* model frame -> MAVLink NED/FRD: x, y, z (vectors, body rates) and roll, pitch, yaw */",
             f"#define QG_MAV_SX ({sx:d}.0f)", f"#define QG_MAV_SY ({sy:d}.0f)", f"#define QG_MAV_SZ ({sz:d}.0f)", ""]
    lines += [f"#define QG_MODE_{k.upper()} {v}UL" for k, v in CUSTOM_MODES.items()]
    lines += ["", f"#define QG_MAV_CAPABILITIES {CAPABILITIES}ULL", "",
              f"#define QG_PARAM_N {len(table)}", f"#define QG_PARAM_LAYOUT 0x{writable_hash(table):02X}", "",
              "/* writable parameters: their index in the table */"]
    lines += [f"#define QG_PW_{p.name} {i}" for i, p in enumerate(table) if p.writable]
    stored = [p for p in table if p.writable and not p.name.startswith("EST_ACC_OFF")]
    assert table[:len(stored)] == stored, "the parameter record's values come first"
    lines += [f"#define QG_PW_N {sum(p.writable for p in table)}",
              "/* the first QG_PW_STORED are kept in the parameter record; the offsets are the level record */",
              f"#define QG_PW_STORED {len(stored)}", "",
              "/* QG_PARAM_DEF(name, MAV_PARAM_TYPE, flags (1 writable, 2 zero means off), value, min, max) */",
              "#define QG_PARAM_DEFS \\"]
    for p in table:
        flags = (1 if p.writable else 0) | (2 if p.off else 0)
        lines.append(f'    QG_PARAM_DEF("{p.name}", {TYPES[p.ptype]}, {flags}, {_c_float(p.value)}, '
                     f'{_c_float(p.lo)}, {_c_float(p.hi)}) \\')
    lines += ["", "#endif", ""]
    return "\n".join(lines)
