"""The bad-input sections of `quadgen bench --robust`: each counts what it tried and what held."""
import pytest

from quadgen.bench import robustness


@pytest.mark.slow   # the bench's pass over every mutation; the quick tier has the loader's own (test_robust_config.py)
def test_every_config_mutation_loads_or_is_refused_in_one_line(tmp_path):
    count, refused = robustness.config_mutations(tmp_path)
    assert count.tried > 1500 and count.lost == 0, count.notes[:5]
    assert len(refused) > 1000  # most mutations are errors the loader must name
    cli = robustness.cli_refusals(refused, 2, tmp_path)
    assert cli.tried == 2 and cli.lost == 0, cli.notes


def test_corrupted_telemetry_keeps_every_intact_frame():
    count = robustness.telemetry_streams(seeds=2, frames=1500, p_corrupt=0.25)
    assert count.tried > 1500 and count.lost == 0, count.notes  # ~64 % of 3000 frames are intact


def test_non_finite_constants_never_reach_the_c():
    count = robustness.emitter_constants()
    assert count.tried == 6 and count.lost == 0, count.notes
