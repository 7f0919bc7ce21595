"""The simulator: fixed-step RK4 of the model (Ts = 100 us as the chapter, or the largest step under
it that divides the controller period), the controller at its own rate with a zero-order hold,
compiled to native code.

One controller tick = the law's step on the (optionally noisy) state, the command disturbance
added, the controller's mixer (saturated squared rotor speeds), then `substeps` RK4 steps of the
true plant. The plant's parameters are an input, so a Monte Carlo draw of a mismatched vehicle
reuses the same compiled code. Rotor speeds are plant states with a first-order lag of time
constant tau (tau = 0: the rotors follow their command instantly).

Two ways to fly:
- `simulate(law, scenario)`: the whole flight as one native call (tick mapped with mapaccum).
- `PlantStepper` + `fly_external(controller, ...)`: a Python loop over controller ticks for
  controllers that live outside CasADi (the host-compiled generated C in SIL).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from quadgen.codegen import model
from quadgen.codegen.sim.native import NativeFunction
from quadgen.codegen.laws import Law
from quadgen.codegen.model.params import QUAD_KEYS, control_rate
from quadgen.codegen.sim.scenarios import Scenario
from quadgen.errors import ConfigError

PLANT_STEP = 1e-4  # s, RK4 step of the plant (chapter: 100 us)
PLANT_PARAM_NAMES = (*QUAD_KEYS, "tau_rotor")
NXP = model.NX + 4  # plant state: 12 rigid-body states + 4 rotor speeds
# The shortest rotor time constant flown, 4 plant steps: the explicit RK4 at h = 100 us is unstable
# on the rotor lag for h / tau > 2.785 (tau < 36 us), and 4 steps keeps the lag itself accurate.
ROTOR_LAG_MIN = 4 * PLANT_STEP


def plant_param_vector(quad: dict[str, float], tau_rotor: float = 0.0) -> np.ndarray:
    if not (tau_rotor == 0.0 or ROTOR_LAG_MIN <= tau_rotor <= 1.0):
        raise ConfigError(f"rotor time constant {tau_rotor:g} s is outside 0 (no lag) or {ROTOR_LAG_MIN:g}..1 s: "
                          f"below {ROTOR_LAG_MIN * 1e3:g} ms the plant's RK4 at {PLANT_STEP * 1e6:g} us is unstable on it")
    return np.array([quad[k] for k in QUAD_KEYS] + [tau_rotor], dtype=float)


def substeps_for(ctrl_rate: float) -> int:
    """RK4 steps per controller period: the fewest that keep the step at or under PLANT_STEP (a rate
    that divides 10 kHz flies exactly 100 us steps; 800 Hz flies 13 steps of 96.2 us)."""
    # the range is the config's rule (100..10000 Hz: the tick is unrolled, a slower rate only
    # bloats the build)
    ctrl_rate = control_rate("controller rate", ctrl_rate)
    return math.ceil(1.0 / (ctrl_rate * PLANT_STEP) - 1e-9)


def plant_step_for(ctrl_rate: float) -> float:
    return 1.0 / (ctrl_rate * substeps_for(ctrl_rate))


def _plant_rk4(bench: bool, frame: str, h: float = PLANT_STEP) -> ca.Function:
    """One RK4 step of h seconds of the true plant of a frame (model.FRAMES):
    (xp, w_cmd, disturbance[6], p) -> xp_next."""
    xp, w_cmd = ca.SX.sym("xp", NXP), ca.SX.sym("w_cmd", 4)
    dist, pv = ca.SX.sym("dist", 6), ca.SX.sym("p", len(PLANT_PARAM_NAMES))
    p = dict(zip(PLANT_PARAM_NAMES, ca.vertsplit(pv)))
    tau = p["tau_rotor"]

    def f(s):
        X, w = s[:model.NX], s[model.NX:]
        U = model.inputs_from_rotor_speeds(w, p, frame)
        dX = model.dynamics(X, U, model.gyro_speed(w, frame), p, dist[:3], dist[3:])
        if bench:  # the chapter's rig: translation locked, attitude free
            dX = ca.vertcat(ca.SX.zeros(6), dX[6:])
        dw = ca.if_else(tau > 0, (w_cmd - w) / ca.fmax(tau, 1e-9), ca.SX.zeros(4))
        return ca.vertcat(dX, dw)

    k1 = f(xp)
    k2 = f(xp + h / 2 * k1)
    k3 = f(xp + h / 2 * k2)
    k4 = f(xp + h * k3)
    nxt = xp + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("plant_rk4", [xp, w_cmd, dist, pv], [nxt])


def _advance(rk4: ca.Function, xp, w2, dist, pv, substeps: int):
    """Hold the squared rotor speeds w2 for `substeps` plant steps."""
    w_cmd = ca.sqrt(w2)
    tau = pv[len(PLANT_PARAM_NAMES) - 1]
    xp = ca.vertcat(xp[:model.NX], ca.if_else(tau > 0, xp[model.NX:], w_cmd))
    for _ in range(substeps):
        xp = rk4(xp, w_cmd, dist, pv)
    return xp


def plant_tick_function(ctrl_rate: float, frame: str, bench: bool = False) -> ca.Function:
    """(xp, w2, dist, p) -> xp after one controller period with w2 held."""
    xp, w2 = ca.SX.sym("xp", NXP), ca.SX.sym("w2", 4)
    dist, pv = ca.SX.sym("dist", 6), ca.SX.sym("p", len(PLANT_PARAM_NAMES))
    nxt = _advance(_plant_rk4(bench, frame, plant_step_for(ctrl_rate)), xp, w2, dist, pv, substeps_for(ctrl_rate))
    return ca.Function("plant_tick", [xp, w2, dist, pv], [nxt])


def closed_loop_tick_function(law: Law, bench: bool = False) -> ca.Function:
    """(xp, mem, ref, dU, dist, noise, p) -> (xp_next, mem_next, command)."""
    substeps = substeps_for(law.ctrl_rate)
    xp, mem = ca.SX.sym("xp", NXP), ca.SX.sym("mem", law.step.size1_in(2))
    ref, dU = ca.SX.sym("ref", law.step.size1_in(1)), ca.SX.sym("dU", 4)
    dist, noise = ca.SX.sym("dist", 6), ca.SX.sym("noise", model.NX)
    pv = ca.SX.sym("p", len(PLANT_PARAM_NAMES))
    command, mem_next = law.step(xp[:model.NX] + noise, ref, mem)
    w2 = model.mixer(command[:4] + dU, law.config.quad, law.config.frame)  # disturbance added to the command signals
    xp_next = _advance(_plant_rk4(bench, law.config.frame, plant_step_for(law.ctrl_rate)), xp, w2, dist, pv, substeps)
    command = ca.vertcat(command[:6], w2)
    return ca.Function("closed_loop_tick", [xp, mem, ref, dU, dist, noise, pv], [xp_next, mem_next, command])


@dataclass
class Flight:
    """What one flight produced: rows at controller ticks (state at t, command computed from it)."""

    law: str
    scenario: str
    t: np.ndarray            # (N,)
    state: np.ndarray        # (N, 12)
    reference: np.ndarray    # (N, 12)
    command: np.ndarray      # (N, 10): U1..U4, phi_d, theta_d, w2_1..4 (flown, saturated)
    params: dict[str, float]
    settle_time: float
    ctrl_rate: float
    extra: dict = field(default_factory=dict)

    @property
    def rotor_speeds(self) -> np.ndarray:
        return np.sqrt(self.command[:, 6:10])


@dataclass
class Inputs:
    """Per-tick inputs of a flight, sampled at controller ticks."""

    t: np.ndarray
    reference: np.ndarray
    command_disturbance: np.ndarray
    external_disturbance: np.ndarray
    noise: np.ndarray
    xp0: np.ndarray


def flight_inputs(law: Law, scenario: Scenario, duration: float | None = None,
                  noise: np.ndarray | None = None, external: np.ndarray | None = None) -> Inputs:
    """Per-tick inputs; `external` (N_ticks, 6), force xyz [N] and torque xyz [N m] on the plant,
    is added to the scenario's own external disturbance (e.g. wind from codegen/robust/wind.py)."""
    duration = scenario.duration if duration is None else duration
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be a positive number of seconds, got {duration}")
    n = int(round(duration * law.ctrl_rate))
    t = np.arange(n) / law.ctrl_rate
    xp0 = np.zeros(NXP)
    xp0[:3] = scenario.initial_position
    hover = model.hover_rotor_speed(law.config.quad)
    xp0[model.NX:] = hover
    inp = Inputs(t=t, reference=scenario.references(t), command_disturbance=scenario.command_disturbance(t),
                 external_disturbance=scenario.external_disturbance(t),
                 noise=np.zeros((n, model.NX)) if noise is None else noise, xp0=xp0)
    if external is not None:
        external = np.asarray(external, dtype=float)
        if external.shape != inp.external_disturbance.shape:
            raise ValueError(f"external must be {inp.external_disturbance.shape}, got {external.shape}")
        inp.external_disturbance = inp.external_disturbance + external
    return inp


# Keyed by the step Function's id; the entry keeps that Function alive so the id cannot be
# reused by another law while the entry exists (the native library itself is cached on disk).
_COMPILED: dict[tuple, tuple[ca.Function, NativeFunction]] = {}


def _compiled_flight(law: Law, n: int, bench: bool) -> NativeFunction:
    key = (id(law.step), n, bench)
    if key not in _COMPILED:
        tick = closed_loop_tick_function(law, bench)
        _COMPILED[key] = (law.step, NativeFunction(tick.mapaccum("flight", n, 2)))
    return _COMPILED[key][1]


def simulate(law: Law, scenario: Scenario, duration: float | None = None, *,
             plant_params: np.ndarray | None = None, noise: np.ndarray | None = None,
             external: np.ndarray | None = None, bench: bool = False) -> Flight:
    """Fly `scenario` with `law`; the true plant defaults to the controller's own parameters;
    `noise` (N_ticks, 12) is added to the state the law sees, `external` see flight_inputs."""
    inp = flight_inputs(law, scenario, duration, noise, external)
    pv = plant_param_vector(law.config.quad) if plant_params is None else plant_params
    flight = _compiled_flight(law, len(inp.t), bench)
    # (N, n) C-ordered arrays are the (n, N) column-major matrices the native code expects.
    xs, _, cmds = flight(inp.xp0, law.initial_memory(), inp.reference, inp.command_disturbance,
                         inp.external_disturbance, inp.noise, np.broadcast_to(pv, (len(inp.t), len(pv))))
    states = np.vstack([inp.xp0, xs[:-1]])[:, :model.NX]  # state at the start of each tick
    return Flight(law=law.name, scenario=scenario.name, t=inp.t, state=states, reference=inp.reference,
                  command=cmds, params=dict(zip(PLANT_PARAM_NAMES, map(float, pv))),
                  settle_time=scenario.settle_time, ctrl_rate=law.ctrl_rate)


class PlantStepper:
    """The true plant advanced one controller period at a time (for controllers outside CasADi)."""

    def __init__(self, ctrl_rate: float, plant_params: np.ndarray, bench: bool = False, *, frame: str):
        # called once a step (PIL: 1,000 times a simulated second): through C, not casadi.DM
        self.tick = NativeFunction(plant_tick_function(ctrl_rate, frame, bench))
        self.params = np.asarray(plant_params, dtype=float)

    def advance(self, xp: np.ndarray, w2: np.ndarray, disturbance: np.ndarray) -> np.ndarray:
        return self.tick.step(xp, w2, disturbance, self.params)[0].ravel()


Controller = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (state, reference) -> command[10]


def fly_external(controller: Controller, law: Law, scenario: Scenario, duration: float | None = None,
                 plant_params: np.ndarray | None = None, noise: np.ndarray | None = None,
                 external: np.ndarray | None = None) -> Flight:
    """Fly a controller given as a callable (it keeps its own memory), same plant and inputs as
    `simulate`: the command disturbance is added and the controller's mixer applied here."""
    inp = flight_inputs(law, scenario, duration, noise, external)
    pv = plant_param_vector(law.config.quad) if plant_params is None else plant_params
    stepper = PlantStepper(law.ctrl_rate, pv, frame=law.config.frame)
    U = ca.SX.sym("U", 4)
    mix = ca.Function("mix", [U], [model.mixer(U, law.config.quad, law.config.frame)])
    n = len(inp.t)
    states, commands = np.zeros((n, model.NX)), np.zeros((n, 10))
    xp = inp.xp0.copy()
    for k in range(n):
        states[k] = xp[:model.NX]
        cmd = np.asarray(controller(xp[:model.NX] + inp.noise[k], inp.reference[k]), dtype=float).ravel()
        w2 = np.asarray(mix(cmd[:4] + inp.command_disturbance[k])).ravel()
        commands[k, :6], commands[k, 6:] = cmd[:6], w2
        xp = stepper.advance(xp, w2, inp.external_disturbance[k])
    return Flight(law=law.name, scenario=scenario.name, t=inp.t, state=states, reference=inp.reference,
                  command=commands, params=dict(zip(PLANT_PARAM_NAMES, map(float, pv))),
                  settle_time=scenario.settle_time, ctrl_rate=law.ctrl_rate)


def casadi_controller(law: Law) -> Controller:
    """The law's CasADi step as a stateful callable (the reference for fly_external)."""
    memory = law.initial_memory()

    def control(state, reference):
        nonlocal memory
        cmd, memory = law.step(state, reference, memory)
        return np.asarray(cmd).ravel()

    return control
