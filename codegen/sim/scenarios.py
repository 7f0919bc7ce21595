"""Flight scenarios: reference trajectory (with its derivatives), initial state, disturbances.

`seed` is the chapter's section 4.4: a spiral x_d = 2 cos(2 pi 0.05 t), y_d = 2 sin(2 pi 0.05 t),
z_d = 0.2 t, the vehicle starting at the origin while the reference starts at (2, 0, 0), and
disturbances added to the command signals at chosen instants. External force/torque on the plant
is an option (`external=True`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadgen.errors import ConfigError


@dataclass(frozen=True)
class Pulse:
    """A rectangular disturbance: `value` added to channel `index` during [start, start+length)."""

    start: float
    length: float
    index: int
    value: float


@dataclass
class Scenario:
    name: str
    duration: float
    reference: "callable"  # t (N,) -> (N, 12) in the order of REFERENCE_NAMES
    initial_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    command_pulses: list[Pulse] = field(default_factory=list)   # on U1..U4 (N, N m)
    external_pulses: list[Pulse] = field(default_factory=list)  # on force xyz, torque xyz
    settle_time: float = 10.0  # metrics are taken after this time

    def references(self, t: np.ndarray) -> np.ndarray:
        return self.reference(t)

    @staticmethod
    def _pulses(pulses: list[Pulse], t: np.ndarray, width: int) -> np.ndarray:
        out = np.zeros((len(t), width))
        for p in pulses:
            out[(t >= p.start) & (t < p.start + p.length), p.index] += p.value
        return out

    def command_disturbance(self, t: np.ndarray) -> np.ndarray:
        return self._pulses(self.command_pulses, t, 4)

    def external_disturbance(self, t: np.ndarray) -> np.ndarray:
        return self._pulses(self.external_pulses, t, 6)


def _stack(t, pos, vel, acc, psi=None):
    """Reference rows [x,y,z,psi, dx,dy,dz,dpsi, ddx,ddy,ddz,ddpsi]."""
    zeros = np.zeros_like(t)
    psi = (zeros, zeros, zeros) if psi is None else psi
    return np.column_stack([*pos, psi[0], *vel, psi[1], *acc, psi[2]])


def _spiral(t):
    w = 2 * math.pi * 0.05
    pos = (2 * np.cos(w * t), 2 * np.sin(w * t), 0.2 * t)
    vel = (-2 * w * np.sin(w * t), 2 * w * np.cos(w * t), np.full_like(t, 0.2))
    acc = (-2 * w * w * np.cos(w * t), -2 * w * w * np.sin(w * t), np.zeros_like(t))
    return _stack(t, pos, vel, acc)


def _figure8(t):
    w = 2 * math.pi * 0.05
    pos = (2 * np.sin(w * t), np.sin(2 * w * t), np.full_like(t, 1.0))
    vel = (2 * w * np.cos(w * t), 2 * w * np.cos(2 * w * t), np.zeros_like(t))
    acc = (-2 * w * w * np.sin(w * t), -4 * w * w * np.sin(2 * w * t), np.zeros_like(t))
    return _stack(t, pos, vel, acc)


def _hover(t):
    one = np.ones_like(t)
    zero = np.zeros_like(t)
    return _stack(t, (zero, zero, one), (zero, zero, zero), (zero, zero, zero))


def _step(t):
    zero = np.zeros_like(t)
    pos = ((t >= 2.0) * 1.0, (t >= 6.0) * 1.0, 1.0 + (t >= 10.0) * 0.5)
    return _stack(t, pos, (zero, zero, zero), (zero, zero, zero))


# Disturbances on the command signals, as in the chapter's figures 4-6 (the chapter does not give
# their sizes): a thrust kick of 20 % of the weight, then short torque kicks on each axis.
SEED_COMMAND_PULSES = [
    Pulse(20.0, 0.5, 0, 1.0),     # U1 +1 N for 0.5 s
    Pulse(30.0, 0.1, 1, 0.02),    # U2 +0.02 N m for 0.1 s
    Pulse(40.0, 0.1, 2, -0.02),   # U3 -0.02 N m for 0.1 s
    Pulse(50.0, 0.2, 3, 0.005),   # U4 +0.005 N m for 0.2 s
]
EXTERNAL_PULSES = [
    Pulse(25.0, 2.0, 0, 0.3),     # 0.3 N push along x for 2 s (a gust)
    Pulse(45.0, 2.0, 1, -0.3),    # 0.3 N push along -y
]

SCENARIOS = ("seed", "hover", "step", "figure8")


def make_scenario(name: str, *, external: bool = False, disturbances: bool = True) -> Scenario:
    if name == "seed":
        sc = Scenario("seed", 60.0, _spiral, command_pulses=list(SEED_COMMAND_PULSES) if disturbances else [])
    elif name == "hover":
        sc = Scenario("hover", 20.0, _hover, settle_time=8.0)
    elif name == "step":
        sc = Scenario("step", 20.0, _step, settle_time=16.0)
    elif name == "figure8":
        sc = Scenario("figure8", 40.0, _figure8, initial_position=(0.0, 0.0, 1.0))
    else:
        raise ConfigError(f"unknown scenario {name!r}: choose one of {', '.join(SCENARIOS)}")
    if external:
        sc.external_pulses = list(EXTERNAL_PULSES)
    return sc
