"""Every law as CasADi Functions with one interface (docs/c_api.md).

    law = build_law("smc", load_config())        # or build_law("path/to/my_law.py", cfg)
    command, memory_next = law.step(state, reference, memory)

A Law carries its step functions, the names of every vector element, its numeric gains and its
declared input envelope (for range analysis and random tests). Which laws exist and how each is
built is the registry's (codegen/laws/registry.py): a channel design (channels.py) inside the common
cascade (cascade.py), or a full step of the law's own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from quadgen.codegen import model
from quadgen.codegen.laws import channels
from quadgen.codegen.laws.cascade import (ATTITUDE_REFERENCE_NAMES, COMMAND_NAMES, MEMORY_NAMES, ROTOR_MEMORY,
                                          REFERENCE_NAMES, Cascade, Limits)
from quadgen.codegen.model.params import Config, control_rate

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
    memory_names: tuple[str, ...] = MEMORY_NAMES
    # a full step's own initial memory and memory range (None: the cascade's layout)
    memory_init: Any = None
    memory_range: Any = None
    origin: str = "quadgen (built in)"   # the registry record's: a user's law file names itself in errors

    state_names = model.STATE_NAMES
    reference_names = REFERENCE_NAMES
    attitude_reference_names = ATTITUDE_REFERENCE_NAMES
    command_names = COMMAND_NAMES

    @property
    def dt(self) -> float:
        return 1.0 / self.ctrl_rate

    def initial_memory(self) -> np.ndarray:
        """Integrators empty, rotors last commanded at hover (equal speeds: omega_r = 0); or the
        full step's own."""
        if self.memory_init is not None:
            return np.array(self.memory_init, dtype=float)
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
        if self.memory_range is not None:
            mem_lo, mem_hi = (np.array(v, dtype=float) for v in self.memory_range)
            return {"state": (-state_hi, state_hi), "reference": (-ref_hi, ref_hi), "memory": (mem_lo, mem_hi)}
        lim = ctl["integrator_limit"]
        mem_lo, mem_hi = np.full(len(MEMORY_NAMES), -lim), np.full(len(MEMORY_NAMES), lim)
        mem_lo[ROTOR_MEMORY], mem_hi[ROTOR_MEMORY] = quad["omega_min"] ** 2, quad["omega_max"] ** 2
        return {"state": (-state_hi, state_hi), "reference": (-ref_hi, ref_hi), "memory": (mem_lo, mem_hi)}


def __getattr__(name: str):
    if name == "LAWS":  # read when asked: the registry loads the law files, which import this package
        from quadgen.codegen.laws.registry import LAWS
        return LAWS
    raise AttributeError(name)


def limits_of(cfg: Config, rate: float) -> Limits:
    ctl = cfg.controller
    return Limits(dt=1.0 / rate, max_tilt=math.radians(ctl["max_tilt_deg"]),
                  integrator_limit=ctl["integrator_limit"], min_thrust_ratio=ctl["min_thrust_ratio"],
                  min_cos_tilt=ctl["min_cos_tilt"])


def build_law(name: str, cfg: Config, ctrl_rate: float | None = None) -> Law:
    """Derive law `name` (a registered name or a law file's path) for the vehicle and gains of
    `cfg` at `ctrl_rate` Hz (default: config)."""
    from quadgen.codegen.laws import registry
    from quadgen.codegen.laws import checks

    rec = registry.record(name)  # raises LawError for an unknown law or a broken file
    rate = cfg.controller["ctrl_rate"] if ctrl_rate is None else control_rate("--ctrl-rate", ctrl_rate)
    limits = limits_of(cfg, rate)
    gains = cfg.law_gains(rec.name)
    with checks.about(rec):
        if rec.channels is not None:
            built = rec.channels(gains, limits.dt)
            design, flown, extra = built if isinstance(built, tuple) else (built, dict(gains), {})
            cascade = Cascade(design, cfg.quad, limits, cfg.frame)
            law = Law(name=rec.name, config=cfg, ctrl_rate=rate, step=cascade.step_function(),
                      attitude_step=cascade.attitude_step_function(), channel_gains=flown,
                      extra={"limits": limits, **extra}, origin=rec.origin)
        else:
            full = rec.full_step(registry.StepContext(quad=cfg.quad, limits=limits, gains=gains, config=cfg))
            law = checks.full_step_law(rec, full, cfg, rate, limits)
        if rec.origin != registry.LawRecord.origin:
            checks.check_law(rec, law)
    return law
