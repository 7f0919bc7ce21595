"""The fixed-point back end's reciprocal fusions (rewrite.reciprocal_fusions): a / b -> a * R(b)
only where 1/b has an exact form, the rewritten instruction list evaluating to the same numbers
as the CasADi Function it came from."""
import math

import casadi as ca
import numpy as np
import pytest

from quadgen.codegen.emit.rewrite import reciprocal_fusions, strength_reduce, table_fusions
from quadgen.codegen.emit.walk import Const, Input, Op, Output, walk

# numpy meaning of every op the rewrites below produce (a test oracle independent of the emitters)
NUMPY_OPS = {
    "add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide, "neg": np.negative,
    "sq": np.square, "sqrt": np.sqrt, "cos": np.cos, "fmax": np.fmax, "fmin": np.fmin, "assign": lambda a: a,
    "twice": lambda a: 2 * a, "inv": lambda a: 1 / a, "asin": np.arcsin,
    "sqrt1msq": lambda y: np.sqrt(1 - y * y), "rsqrt": lambda x: 1 / np.sqrt(x), "sec": lambda x: 1 / np.cos(x),
    "rsqrt1msq": lambda y: 1 / np.sqrt(1 - y * y),
}


def _evaluate(prog, x: np.ndarray) -> np.ndarray:
    vals, out = {}, {}
    for ins in prog.body:
        if isinstance(ins, Input):
            vals[ins.out] = x[ins.elem]
        elif isinstance(ins, Const):
            vals[ins.out] = ins.value
        elif isinstance(ins, Op):
            vals[ins.out] = NUMPY_OPS[ins.op](*(vals[a] for a in ins.args))
        elif isinstance(ins, Output):
            out[ins.elem] = vals[ins.arg]
    return np.array([out[k] for k in sorted(out)])


def _fused(fn: ca.Function, lo, hi):
    return reciprocal_fusions(table_fusions(strength_reduce(walk(fn))), [(np.array(lo), np.array(hi))])


def _ops(prog) -> list[str]:
    return [ins.op for ins in prog.body if isinstance(ins, Op)]


def test_divisions_by_roots_cosines_and_their_products_become_products():
    """x / sqrt(s), x / (sqrt(s) sqrt(1 - z^2)) (the cos(asin z) of an exact tilt) and
    x / fmax(2 cos(w) cos(w'), 0.5): no division left, one 1/sqrt(s) shared by both, and the same
    values as CasADi's Function at random points of the box."""
    v = ca.SX.sym("v", 5)
    x, s, z, w, w2 = (v[i] for i in range(5))
    outs = [x / ca.sqrt(s), x / (ca.sqrt(s) * ca.cos(ca.asin(z))), x / ca.fmax(2 * ca.cos(w) * ca.cos(w2), 0.5)]
    fn = ca.Function("f", [v], [ca.vertcat(*outs)])
    lo, hi = [-2.0, 0.5, -0.6, -0.7, -0.7], [2.0, 4.0, 0.6, 0.7, 0.7]
    prog = _fused(fn, lo, hi)
    ops = _ops(prog)
    assert "div" not in ops and "inv" not in ops
    assert (ops.count("rsqrt"), ops.count("rsqrt1msq"), ops.count("sec")) == (1, 1, 2)
    assert "sqrt" not in ops and "cos" not in ops  # nothing reads them any more: dropped
    rng = np.random.default_rng(3)
    for _ in range(200):
        pt = rng.uniform(lo, hi)
        want = np.array(fn(pt)).ravel()
        np.testing.assert_allclose(_evaluate(prog, pt), want, rtol=1e-12, atol=0)


@pytest.mark.parametrize("case, lo, hi", [
    ("sum", [-2.0, 0.5], [2.0, 4.0]),          # 1/(s + 1): no exact form
    ("cos", [-2.0, -1.56], [2.0, 1.56]),       # 1/cos(w) with |w| reaching pi/2 - 0.01 on its range
    ("fmax", [-2.0, -1.0], [2.0, 4.0]),        # 1/fmax(s, 0.5) with s <= 0 possible: min(1/s, 2) is wrong there
])
def test_a_denominator_without_an_exact_reciprocal_keeps_its_division(case, lo, hi):
    v = ca.SX.sym("v", 2)
    x, s = v[0], v[1]
    den = {"sum": s + 1, "cos": ca.cos(s), "fmax": ca.fmax(s, 0.5)}[case]
    fn = ca.Function("g", [v], [x / den])
    prog = _fused(fn, lo, hi)
    assert _ops(prog).count("div") == 1
    assert not {"rsqrt", "sec", "rsqrt1msq"} & set(_ops(prog))


def test_the_sec_margin_is_what_the_range_is_checked_against():
    """|w| <= pi/2 - 0.06 has a 1/cos form, pi/2 - 0.04 does not (SEC_MARGIN = 0.05 rad)."""
    from quadgen.codegen.emit.rewrite import SEC_MARGIN

    v = ca.SX.sym("v", 2)
    fn = ca.Function("h", [v], [v[0] / ca.cos(v[1])])
    for edge, fused in ((math.pi / 2 - SEC_MARGIN - 0.01, True), (math.pi / 2 - SEC_MARGIN + 0.01, False)):
        prog = _fused(fn, [-1.0, -edge], [1.0, edge])
        assert ("sec" in _ops(prog)) == fused


def test_a_division_the_ranges_cannot_bound_is_left_to_the_emitter_to_refuse():
    """x / sqrt(s) with s reaching 0: the rewrite leaves the list as it is; the fixed-point build
    refuses it with the range analysis' one-line message (test_emit_validate)."""
    v = ca.SX.sym("v", 2)
    fn = ca.Function("g", [v], [v[0] / ca.sqrt(v[1])])
    before = table_fusions(strength_reduce(walk(fn)))
    assert reciprocal_fusions(before, [(np.array([-2.0, 0.0]), np.array([2.0, 4.0]))]) is before
