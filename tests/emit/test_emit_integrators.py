"""The fixed back end's integrators: memory elements computed as themselves plus an increment
(through clamps to constants), whose error is summed step after step, are found in the Program
and held to the budget shared among the seed's steps."""
from __future__ import annotations

import casadi as ca
import pytest

from quadgen.codegen.emit.fixed import backend as cfixed
from quadgen.codegen.emit.rewrite import strength_reduce
from quadgen.codegen.emit.walk import walk


def _program(mem_next):
    x, r, m = ca.SX.sym("state", 3), ca.SX.sym("reference", 3), ca.SX.sym("memory", 5)
    command = ca.vertcat(x[0] * r[0], m[2])
    return strength_reduce(walk(ca.Function("f", [x, r, m], [command, ca.vertcat(*mem_next(x, r, m))],
                                            ["state", "reference", "memory"], ["command", "memory_next"])))


def test_integrators_are_the_elements_that_add_an_increment_to_themselves():
    dt = 0.001

    def clamp(v):
        return ca.fmin(ca.fmax(v, -2.0), 2.0)

    prog = _program(lambda x, r, m: [
        clamp(m[0] + dt * (r[0] - x[0])),   # an integrator, clamped
        m[1] - dt * x[1],                   # memory - increment
        m[2],                               # held: no increment
        dt * x[2] - m[3],                   # increment - memory: not an accumulation
        clamp(m[0] + dt * x[2]),            # another element's memory: not its own
    ])
    found = cfixed.integrators(prog, cfixed.PORTS["step"])
    assert sorted(found) == [0, 1]


def test_the_limit_per_step_is_the_budget_shared_among_the_seed_steps():
    from types import SimpleNamespace

    import numpy as np

    from quadgen.codegen.emit import api
    from quadgen.codegen.sim.scenarios import make_scenario
    law = SimpleNamespace(dt=0.001)  # the limits read only the law's period
    steps = cfixed.horizon_steps(law)
    assert steps == round(make_scenario("seed").duration / 0.001)
    prog = _program(lambda x, r, m: [m[0] + 0.001 * x[0], m[1], m[2], m[3], m[4]])
    n = api.COMMAND.size
    full_scale = np.full(n + api.MEMORY.size, 2.0)
    limits = cfixed._limits(law, {"step": prog}, full_scale)["step"]
    assert limits[n] == pytest.approx(cfixed.BUDGET * 2.0 / steps + cfixed.FLOAT_OUT_REL * 2.0, rel=1e-3)
    assert np.all(limits[n + 1:] == cfixed.BUDGET * 2.0) and np.all(limits[:n] == cfixed.BUDGET * 2.0)
