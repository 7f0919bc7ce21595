"""Simulator speed: the 60 s seed flight at 100 us RK4 per law, against two peers.

- native: the compiled flight (law + plant mapped over all ticks, one native call).
- python: a plain Python RK4 loop of the same flight (law and plant evaluated per step through
  CasADi's virtual machine); timed on a slice and scaled to 60 s, since it runs minutes.
- rotorpy (if installed): RotorPy flying 10 s of a circle at its 1 kHz rate, scaled to 60 s.
Medians over `repeats` runs; the machine is shared, so ratios come from one run each.
"""
from __future__ import annotations

import statistics
import time

import casadi as ca
import numpy as np

from quadgen.codegen import model
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.model.params import load_config
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim import _plant_rk4, flight_inputs, plant_param_vector, simulate, substeps_for

FLIGHT_S = 60.0


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def python_rk4_seconds(law, slice_s: float = 1.0) -> float:
    """Wall time of a Python-loop RK4 flight of `slice_s` seconds (CasADi VM per evaluation)."""
    inp = flight_inputs(law, make_scenario("seed"), slice_s)
    rk4 = _plant_rk4(bench=False, frame=law.config.frame)
    U = ca.SX.sym("U", 4)
    mix = ca.Function("mix", [U], [model.mixer(U, law.config.quad, law.config.frame)])
    pv = plant_param_vector(law.config.quad)
    n_sub = substeps_for(law.ctrl_rate)
    xp, mem = inp.xp0.copy(), law.initial_memory()
    t0 = time.perf_counter()
    for k in range(len(inp.t)):
        cmd, mem = law.step(xp[:model.NX], inp.reference[k], mem)
        w_cmd = np.sqrt(np.asarray(mix(np.asarray(cmd)[:4].ravel() + inp.command_disturbance[k])).ravel())
        xp[model.NX:] = w_cmd
        for _ in range(n_sub):
            xp = np.asarray(rk4(xp, w_cmd, inp.external_disturbance[k], pv)).ravel()
    return time.perf_counter() - t0


def rotorpy_seconds(sim_s: float = 10.0) -> float | None:
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:  # not installed (optional peer)
        return None
    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=ThreeDCircularTraj(radius=np.array([2.0, 2.0, 0.0])), sim_rate=1000)
    t0 = time.perf_counter()
    env.run(t_final=sim_s, use_mocap=False, terminate=False, plot=False, animate_bool=False, verbose=False)
    return time.perf_counter() - t0


def run(repeats: int = 5, python_slice: float = 1.0, laws=LAWS) -> dict:
    cfg = load_config()
    scenario = make_scenario("seed")
    rows = []
    for name in laws:
        law = build_law(name, cfg)
        simulate(law, scenario)  # compile (cached) outside the timing
        native = _median_time(lambda: simulate(law, scenario), repeats)
        python = python_rk4_seconds(law, python_slice) * FLIGHT_S / python_slice
        rows.append({"law": name, "native_s": native, "realtime_factor": FLIGHT_S / native,
                     "python_rk4_s": python, "speedup_vs_python": python / native})
    rotorpy = rotorpy_seconds()
    return {"rows": rows, "rotorpy_60s_s": None if rotorpy is None else rotorpy * FLIGHT_S / 10.0,
            "repeats": repeats, "plant_steps": int(FLIGHT_S / 1e-4)}


def format_report(result: dict) -> str:
    lines = [f"seed flight, 60 s at 100 us RK4 ({result['plant_steps']} plant steps), 1 kHz law; "
             f"median of {result['repeats']} runs",
             f"{'law':<13}{'native s':>10}{'x real time':>13}{'python RK4 s':>14}{'speed-up':>10}"]
    for r in result["rows"]:
        lines.append(f"{r['law']:<13}{r['native_s']:>10.3f}{r['realtime_factor']:>13.0f}"
                     f"{r['python_rk4_s']:>14.1f}{r['speedup_vs_python']:>10.0f}")
    rp = result["rotorpy_60s_s"]
    if rp is None:
        lines.append("rotorpy: not installed (pip install rotorpy to compare)")
    else:
        best = min(r["native_s"] for r in result["rows"])
        lines.append(f"rotorpy (10 s circle at 1 kHz, scaled to 60 s): {rp:.1f} s -> quadgen is {rp / best:.0f}x faster")
    return "\n".join(lines)
