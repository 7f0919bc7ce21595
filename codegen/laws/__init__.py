"""The three laws of the chapter as CasADi Functions with one interface (docs/c_api.md).

    law = build_law("smc", load_config())
    command, memory_next = law.step(state, reference, memory)

A Law carries its step functions, the names of every vector element, its numeric gains and its
declared input envelope (for range analysis and random tests). Laws differ only in the channel
design (channels.py); the cascade (cascade.py) is common.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from quadgen.codegen import model
from quadgen.codegen.laws import channels, lqi
from quadgen.codegen.laws.cascade import (ATTITUDE_REFERENCE_NAMES, COMMAND_NAMES, MEMORY_NAMES, ROTOR_MEMORY,
                                          REFERENCE_NAMES, Cascade, Limits)
from quadgen.codegen.params import LAWS, Config, control_rate, law_key

__all__ = ["LAWS", "Law", "build_law", "REFERENCE_NAMES", "ATTITUDE_REFERENCE_NAMES", "MEMORY_NAMES",
           "COMMAND_NAMES"]


@dataclass
class Law:
    name: str
    config: Config
    ctrl_rate: float
    step: ca.Function           # (state, reference, memory) -> (command, memory_next)
    attitude_step: ca.Function  # (state, attitude_reference, memory) -> (command, memory_next)
    channel_gains: dict[str, tuple[float, ...]]  # the numbers the law flies, per channel
    extra: dict[str, Any] = field(default_factory=dict)

    state_names = model.STATE_NAMES
    reference_names = REFERENCE_NAMES
    attitude_reference_names = ATTITUDE_REFERENCE_NAMES
    memory_names = MEMORY_NAMES
    command_names = COMMAND_NAMES

    @property
    def dt(self) -> float:
        return 1.0 / self.ctrl_rate

    def initial_memory(self) -> np.ndarray:
        """Integrators empty, rotors last commanded at hover (equal speeds: omega_r = 0)."""
        q = self.config.quad
        memory = np.zeros(len(MEMORY_NAMES))
        memory[ROTOR_MEMORY] = np.clip(q["m"] * q["g"] / (4 * q["b"]), q["omega_min"] ** 2, q["omega_max"] ** 2)
        return memory

    def envelope(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Declared input ranges [lo, hi] of state, reference and memory (config [envelope])."""
        env, ctl, quad = self.config.envelope, self.config.controller, self.config.quad
        tilt = math.radians(ctl["max_tilt_deg"])
        p, v, w, a, yaw = (env["max_pos_error"], env["max_vel_error"], env["max_rate"],
                           env["max_ref_accel"], env["max_yaw"])
        state_hi = np.array([p, p, p, v, v, v, tilt, tilt, yaw, w, w, w])
        ref_hi = np.array([p, p, p, yaw, v, v, v, w, a, a, a, w])
        lim = ctl["integrator_limit"]
        mem_lo, mem_hi = np.full(len(MEMORY_NAMES), -lim), np.full(len(MEMORY_NAMES), lim)
        mem_lo[ROTOR_MEMORY], mem_hi[ROTOR_MEMORY] = quad["omega_min"] ** 2, quad["omega_max"] ** 2
        return {"state": (-state_hi, state_hi), "reference": (-ref_hi, ref_hi), "memory": (mem_lo, mem_hi)}


def _design(name: str, cfg: Config, dt: float):
    gains = cfg.law_gains(name)
    if name == "backstepping":
        return channels.backstepping(gains), {ch: tuple(g) for ch, g in gains.items()}, {}
    if name == "smc":
        return channels.sliding_mode(gains), {ch: tuple(gains[ch]) for ch in ("z", "xy", "phi", "theta", "psi")}, {}
    designs = lqi.design_all(gains, dt)
    flown = {ch: d.nu_gains for ch, d in designs.items()}
    return channels.lqi(flown), flown, {"lqi": designs}


def build_law(name: str, cfg: Config, ctrl_rate: float | None = None) -> Law:
    """Derive law `name` for the vehicle and gains of `cfg` at `ctrl_rate` Hz (default: config)."""
    law_key(name)  # raises ConfigError for an unknown law
    rate = cfg.controller["ctrl_rate"] if ctrl_rate is None else control_rate("--ctrl-rate", ctrl_rate)
    ctl = cfg.controller
    limits = Limits(dt=1.0 / rate, max_tilt=math.radians(ctl["max_tilt_deg"]),
                    integrator_limit=ctl["integrator_limit"], min_thrust_ratio=ctl["min_thrust_ratio"],
                    min_cos_tilt=ctl["min_cos_tilt"])
    design, flown, extra = _design(name, cfg, limits.dt)
    cascade = Cascade(design, cfg.quad, limits, cfg.frame)
    return Law(name=name, config=cfg, ctrl_rate=rate, step=cascade.step_function(),
               attitude_step=cascade.attitude_step_function(), channel_gains=flown,
               extra={"limits": limits, **extra})
