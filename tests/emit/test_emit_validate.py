"""What the emitter refuses: non-C identifiers, non-finite constants, unsupported input."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import casadi as ca
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_law import synthetic_law  # noqa: E402

from quadgen.codegen.emit import law_sources  # noqa: E402
from quadgen.codegen.emit.cnames import c_identifier, float_literal  # noqa: E402
from quadgen.codegen.laws.cascade import NM  # noqa: E402
from quadgen.codegen.model.params import load_config  # noqa: E402
from quadgen.errors import EmitError, QuadgenError  # noqa: E402


@pytest.mark.parametrize("name", ["1abc", "a-b", "int", "", "x y", "é"])
def test_bad_identifiers_are_refused(name):
    with pytest.raises(EmitError, match="not a valid C identifier"):
        c_identifier(name)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_constants_are_refused(value):
    with pytest.raises(EmitError, match="non-finite"):
        float_literal(value, "gain k")


def test_float32_overflow_is_refused():
    with pytest.raises(EmitError, match="overflows float32"):
        float_literal(1e39)


@pytest.mark.parametrize("value", [0.1, 1 / 3, 9.81, 3.13e-5, 122500.0, -2.5, 1e-30, 3.4e38])
def test_literals_round_trip_to_the_same_float32(value):
    import numpy as np
    text = float_literal(value)
    assert text.endswith("f") and np.float32(text[:-1]) == np.float32(value)


def _law_with_constant(value: float):
    law = synthetic_law(load_config())
    x, r, m = ca.SX.sym("x", 12), ca.SX.sym("r", 12), ca.SX.sym("m", NM)
    u, mn = law.step(x, r, m)
    law.step = ca.Function("bad_step", [x, r, m], [u + ca.vertcat(value, ca.SX.zeros(9)), mn])
    return law


@pytest.mark.parametrize("numeric", ["float", "fixed"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_law_with_a_non_finite_constant_is_refused(value, numeric):
    with pytest.raises(EmitError, match="bad_step: constant .* non-finite"):
        law_sources(_law_with_constant(value), numeric)


def test_a_gain_with_a_bad_name_is_refused():
    law = synthetic_law(load_config())
    law.channel_gains = {"z-axis": (1.0,)}
    with pytest.raises(EmitError, match="'QG_GAIN_Z-AXIS_0' is not a valid C identifier"):
        law_sources(law)


def test_a_non_finite_gain_is_refused():
    law = synthetic_law(load_config())
    law.channel_gains = {"z": (1.0, math.nan)}
    with pytest.raises(EmitError, match="Z_1 is nan"):
        law_sources(law)


def test_unknown_back_end_and_wrong_signature_are_refused():
    law = synthetic_law(load_config())
    with pytest.raises(EmitError, match="unknown numeric"):
        law_sources(law, "double")
    x = ca.SX.sym("x", 3)
    law.step = ca.Function("tiny", [x], [x])
    with pytest.raises(EmitError, match="C interface needs"):
        law_sources(law)
    assert issubclass(EmitError, QuadgenError)


def test_mx_functions_are_refused():
    law = synthetic_law(load_config())
    x, r, m = ca.MX.sym("x", 12), ca.MX.sym("r", 12), ca.MX.sym("m", NM)
    law.step = ca.Function("mx_step", [x, r, m], [ca.MX.zeros(10), m])
    with pytest.raises(EmitError, match="only CasADi SX Functions"):
        law_sources(law)


def test_fixed_point_refuses_a_division_the_ranges_cannot_bound():
    law = synthetic_law(load_config())
    x, r, m = ca.SX.sym("x", 12), ca.SX.sym("r", 12), ca.SX.sym("m", NM)
    u, mn = law.step(x, r, m)
    law.step = ca.Function("div_step", [x, r, m], [u + ca.vertcat(x[3] / x[4], ca.SX.zeros(9)), mn])
    with pytest.raises(EmitError, match="cannot exclude division by zero"):
        law_sources(law, "fixed")
    law_sources(law, "float")  # float has no range analysis to fail
