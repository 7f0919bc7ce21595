"""The fixed-point back end's cheapest precision allocation (allocation.cheapest) and its analysis
cache (fixed_cache): synthetic allocation problems with a known optimum, and the cache's keys."""
import sys
from pathlib import Path

import numpy as np
import pytest

from quadgen.codegen.emit.fixed import allocation
from quadgen.codegen.emit.fixed.allocation import cheapest
from quadgen.codegen.model.params import load_config

# synthetic problems of three levels (16 x 16, 32 x 16, 32 x 32) at these cycles: the solver is
# what is tested here, not the back end's weights
LEVEL_CYCLES = (22, 53, 70)


@pytest.fixture
def three_levels(monkeypatch):
    monkeypatch.setattr(allocation, "LEVEL_CYCLES", LEVEL_CYCLES)


# per product: its error contribution at level 0, 1, 2 (one output, allowed up to 10)
ERRORS = {1: (8.0, 4.0, 0.0), 2: (7.0, 4.0, 0.0), 3: (2.0, 1.0, 0.0)}
ALLOW = np.array([10.0])
GREEDY = {1: 2, 2: 2, 3: 0}  # bound 2, 70 + 70 + 22 = 162 cycles


def _cycles(levels):
    return sum(LEVEL_CYCLES[levels.get(v, 0)] for v in ERRORS)


# values that may be int16 signals: the error each adds, and the cycles each saves
SHORT_ERRORS = {10: 3.0, 11: 5.0}
SAVINGS = {10: 60, 11: 60}


def _emitted(penalty=lambda levels, narrow: 0.0):
    def emitted(levels, narrow=frozenset()):
        bound = (sum(ERRORS[v][levels.get(v, 0)] for v in ERRORS) + sum(SHORT_ERRORS[v] for v in narrow)
                 + penalty(levels, narrow))
        return np.array([bound]), True, _cycles(levels) - sum(SAVINGS[v] for v in narrow)
    return emitted


@pytest.mark.usefixtures("three_levels")
def test_the_cheapest_allocation_is_the_covering_of_fewest_cycles():
    """Feasible (bound <= 10): one of products 1, 2 at 16 x 16 with the other at 32 x 32 and product
    3 at 16 x 16 (bounds 10 and 9), 22 + 70 + 22 = 114 cycles; every cheaper one is over (both at
    32 x 16: 4 + 4 + 2 = 10 costs 128)."""
    best = cheapest(dict(GREEDY), sorted(ERRORS), _emitted(), ALLOW)
    assert best is not None
    levels, narrow = best
    assert narrow == frozenset() and _cycles(levels) == 114
    assert _emitted()(levels)[0][0] <= 10.0


@pytest.mark.usefixtures("three_levels")
def test_a_solution_whose_real_bound_is_over_is_not_kept():
    """The real bound is 1 above the additive model's when product 1 is at 16 x 16: the model's
    optimum that lowers it (bound 11) is refused, the other one (product 2 lowered, bound 9) kept."""
    penalty = lambda levels, narrow: 1.0 if levels.get(1, 0) == 0 else 0.0  # noqa: E731
    best = cheapest(dict(GREEDY), sorted(ERRORS), _emitted(penalty), ALLOW)
    assert best == ({1: 2, 2: 0, 3: 0}, frozenset())


@pytest.mark.usefixtures("three_levels")
def test_a_gain_below_the_noise_keeps_the_greedy_allocation():
    """The cheapest allocation (114 cycles) is 14 cycles below 1, 2 at 32 x 16 (128, bound 10) and
    31 below 1 at 32 x 32, 2 at 16 x 16, 3 at 32 x 16 (145, bound 8): gains under MIN_GAIN, not taken."""
    assert cheapest({1: 1, 2: 1, 3: 0}, sorted(ERRORS), _emitted(), ALLOW) is None
    assert cheapest({1: 2, 2: 0, 3: 1}, sorted(ERRORS), _emitted(), ALLOW) is None


def _synthetic_law():
    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic_law import synthetic_law
    return synthetic_law(load_config())


def _analyse_counted(law, cache, marks, results, i):
    """In a process of its own: the law's fixed sources from `cache`, each analysis marked."""
    import os
    from quadgen.codegen.emit.fixed import backend as cfixed
    from quadgen.codegen.emit import law_sources
    os.environ["QUADGEN_CACHE"] = str(cache)
    real = cfixed.context

    def context(*args):
        with open(marks, "a") as f:
            f.write("analysed\n")
        return real(*args)
    cfixed.context = context
    (results / f"{i}.txt").write_text(repr(law_sources(law, "fixed")))


@pytest.fixture(scope="module")
def first_analysis(tmp_path_factory):
    """The synthetic law's first analysis, asked by two processes at once (as parallel builds or
    test workers do) into an empty cache: (law, cache folder, marks file, the two results). The
    tests below start from copies of this cache."""
    import multiprocessing
    law, root = _synthetic_law(), tmp_path_factory.mktemp("fixed_cache")
    cache, marks, results = root / "cache", root / "marks.txt", root / "results"
    results.mkdir()
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_analyse_counted, args=(law, cache, marks, results, i)) for i in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(600)
    assert [p.exitcode for p in procs] == [0, 0]
    return law, cache, marks, [(results / f"{i}.txt").read_text() for i in range(2)]


@pytest.fixture
def fake(first_analysis, monkeypatch, tmp_path):
    """The synthetic law with a cache of its own holding the first analysis."""
    import shutil
    law, cache = first_analysis[:2]
    shutil.copytree(cache / "fixed", tmp_path / "fixed")
    monkeypatch.setenv("QUADGEN_CACHE", str(tmp_path))
    return law


def _counting(monkeypatch):
    from quadgen.codegen.emit.fixed import backend as cfixed
    calls = []
    real = cfixed.context

    def context(*args):
        calls.append(args)
        return real(*args)
    monkeypatch.setattr(cfixed, "context", context)
    return calls


def test_two_processes_asking_at_once_analyse_once(first_analysis):
    """One analyses and writes one entry, the other waits for it: the same sources from both."""
    law, cache, marks, results = first_analysis
    assert marks.read_text() == "analysed\n"
    assert len(list((cache / "fixed").glob("*.pickle"))) == 1
    assert results[0] == results[1]


def test_the_analysis_is_cached_by_its_inputs(fake, first_analysis, monkeypatch, tmp_path):
    """The same law again: the same sources, without analysing; a changed budget: analysed anew."""
    from quadgen.codegen.emit.fixed import backend as cfixed
    from quadgen.codegen.emit import law_sources
    calls = _counting(monkeypatch)
    first = law_sources(fake, "fixed")
    assert repr(first) == first_analysis[3][0] and calls == []
    monkeypatch.setattr(cfixed, "BUDGET", cfixed.BUDGET * 0.5)
    law_sources(fake, "fixed")
    assert len(calls) == 1 and len(list((tmp_path / "fixed").glob("*.pickle"))) == 2


def test_an_unreadable_cache_entry_is_analysed_again(fake, first_analysis, monkeypatch, tmp_path):
    from quadgen.codegen.emit import law_sources
    calls = _counting(monkeypatch)
    (entry,) = (tmp_path / "fixed").glob("*.pickle")
    entry.write_bytes(entry.read_bytes()[:100])  # cut short, as by a crash without the atomic write
    first = law_sources(fake, "fixed")
    assert repr(first) == first_analysis[3][0]
    assert len(calls) == 1
    assert law_sources(fake, "fixed") == first and len(calls) == 1  # rewritten whole


@pytest.mark.usefixtures("three_levels")
def test_int16_values_are_chosen_with_the_levels():
    """Both values int16 (errors 3 + 5, -120 cycles) on the greedy levels (bound 2): bound 10, 42
    cycles. Any allocation with fewer int16 values costs more (one of them: at best 145 - 60 = 85)."""
    best = cheapest(dict(GREEDY), sorted(ERRORS), _emitted(), ALLOW, SAVINGS)
    assert best == (GREEDY, frozenset({10, 11}))
    assert _emitted()(*best)[0][0] <= 10.0


@pytest.mark.usefixtures("three_levels")
def test_int16_values_whose_real_bound_is_over_are_not_kept():
    """Together the two int16 values cost 1 more than their sum: on the greedy levels bound 11,
    refused; the levels make room instead, product 3 at 32 x 16 (bound 1 + 9 = 10, 193 - 120 = 73
    cycles; with one int16 value at best 145 - 60 = 85)."""
    penalty = lambda levels, narrow: 1.0 if len(narrow) == 2 else 0.0  # noqa: E731
    best = cheapest(dict(GREEDY), sorted(ERRORS), _emitted(penalty), ALLOW, SAVINGS)
    assert best == ({1: 2, 2: 2, 3: 1}, frozenset({10, 11}))
    assert _emitted(penalty)(*best)[0][0] <= 10.0


@pytest.mark.usefixtures("three_levels")
def test_int16_values_over_the_bound_are_dropped_then_settled():
    """_settle from both values int16 on the greedy levels (real bound 11 > 10): value 11, the
    last, is dropped (bound 5, feasible), and neither move from there (10 out: 162 cycles; 11 back
    in: bound 11) is taken."""
    penalty = lambda levels, narrow: 1.0 if len(narrow) == 2 else 0.0  # noqa: E731
    assert allocation._settle(dict(GREEDY), frozenset({10, 11}), [10, 11], _emitted(penalty), ALLOW) == frozenset({10})

