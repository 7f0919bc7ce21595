"""The build's flight gate: a law is emitted only if it flies the seed scenario to the goal."""
from __future__ import annotations

from quadgen.codegen.sim.metrics import compute_metrics, goal_failures
from quadgen.codegen.sim.scenarios import make_scenario
from quadgen.codegen.sim import simulate
from quadgen.errors import GateError


def flight_gate(law) -> dict[str, float]:
    """Metrics of the seed flight; GateError naming every failing metric if it misses the goal."""
    metrics = compute_metrics(simulate(law, make_scenario("seed")))
    failures = goal_failures(metrics)
    if failures:
        raise GateError(f"law {law.name} does not fly the seed scenario, refusing to emit it: {'; '.join(failures)}")
    return metrics
