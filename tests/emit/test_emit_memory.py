"""The law's memory holds the rotor commands of the last step (w2_1..w2_4), not omega_r: the
gyroscopic term's omega_r = w1 - w2 + w3 - w4 is taken from their roots at the next step, so the
root's error amplification near omega_min acts on an input and no step output carries it.

Checked here: the generated qg_law_init is the Law's initial memory (both back ends), omega_r
starts at exactly zero, and the two pieces of the fixed back end this layout relies on (a root of
a memory element reads the direct table, and one table array serves several input formats)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from quadgen.codegen.build import host as hostbuild

from emit_helpers import calls
from quadgen.codegen import model
from quadgen.codegen.emit.fixed.ops import DIRECT_SQRT_BITS, FixedEmitter, TableBank
from quadgen.codegen.emit.fixed.qformat import frac_bits
from quadgen.codegen.emit.walk import walk
from quadgen.codegen.laws import MEMORY_NAMES, build_law
from quadgen.codegen.laws.cascade import ROTOR_MEMORY
from quadgen.codegen.model.params import load_config
from quadgen.codegen.sim.sil import build_host_controller

W2 = ROTOR_MEMORY


@pytest.fixture(scope="module")
def smc():
    return build_law("smc", load_config())


def test_initial_memory_is_hover_with_no_rotor_sum(smc):
    q = smc.config.quad
    mem = smc.initial_memory()
    assert mem.shape == (len(MEMORY_NAMES),) and np.all(mem[:W2.start] == 0.0)
    # hover: the four rotors carry m g together (eq. 12: U1 = b sum w2)
    assert 4 * q["b"] * mem[W2] == pytest.approx([q["m"] * q["g"]] * 4, rel=1e-12)
    assert float(model.gyro_speed(np.sqrt(mem[W2]), smc.config.frame)) == 0.0


@pytest.mark.parametrize("numeric", ["float", "fixed"])
def test_generated_init_is_the_laws_initial_memory(smc, numeric, tmp_path):
    exe = build_host_controller(smc, numeric, tmp_path, sanitize=True)
    with hostbuild.Controller(exe) as c:
        got = c.memory()
    want = smc.initial_memory()
    # float: the float32 of each value; fixed: also the raw rounded at the memory's format (w2 at
    # 12 or 13 fraction bits: half a last place is at most 2^-13)
    tol = np.abs(want) * 2.0 ** -24 + (2.0 ** -13 if numeric == "fixed" else 0.0)
    assert np.all(np.abs(got - want) <= tol), (got, want)


def _root_of_input(input_errors):
    """FixedEmitter of sqrt(w) for one input w on the rotor range [omega_min^2, omega_max^2]."""
    q = load_config().quad
    lo, hi = q["omega_min"] ** 2, q["omega_max"] ** 2
    w = ca.SX.sym("w")
    prog = walk(ca.Function("root", [w], [ca.sqrt(w)]))
    return FixedEmitter(prog, [(np.array([lo]), np.array([hi]))], [[frac_bits(hi)]], TableBank(),
                        input_errors=input_errors).run()


def test_a_root_of_a_memory_element_reads_the_direct_table():
    """An input is exact for the bounds, so its root takes the normalised-mantissa path (a variable
    shift); given the error its writer (the law's own memory_next, within 0.5 % of 350^2) may have
    left, the direct table's error is far below it and the root reads that table alone."""
    written = _root_of_input({(0, 0): 0.005 * 350.0 ** 2})
    assert calls(_root_of_input(None), "qg_shr_in") > 0
    assert calls(written, "qg_shr_in") == 0
    (table,) = written.bank.unique()
    assert (table[1].func, table[1].cells) == ("sqrt", 1 << DIRECT_SQRT_BITS)
    (out,) = written.outputs.values()
    assert out.err == pytest.approx(table[1].method_error, rel=0.5)  # the table's, not the writer's


def test_one_table_array_serves_several_input_formats():
    bank = TableBank()
    a = bank.get("sqrt", 900.0, 122500.0, 12, bits=10)
    b = bank.get("sqrt", 900.0, 122500.0, 13, bits=10)
    c = bank.get("sqrt", 900.0, 122500.0, 13, bits=11)
    assert a[0] == b[0] != c[0]
    assert (a[1].in_frac, b[1].in_frac) == (12, 13) and a[1].span_bits + 1 == b[1].span_bits
    assert [n for n, _ in bank.unique()] == [a[0], c[0]]


@pytest.mark.parametrize("step", ["step", "attitude"])
def test_chip_benchmark_peer_reads_the_whole_memory_from_the_initial_one(smc, step):
    """CasADi's C in the chip benchmark gets what quadgen's step gets: memory vectors of the
    Function's size (they were 7 floats while the memory grew to 10: the peer read past them),
    starting at the law's initial memory and carried from point to point."""
    import re

    from quadgen.bench.chip import peer_main
    from quadgen.codegen.emit.cnames import float_literal

    text = peer_main(smc, step)
    nm = len(MEMORY_NAMES)
    decl = re.search(r"static float m\[(\d+)\] = \{ ([^}]*) \}, u\[(\d+)\], mn\[(\d+)\]", text)
    assert decl and int(decl.group(1)) == int(decl.group(4)) == nm
    assert int(decl.group(3)) == smc.step.size1_out(0)
    assert decl.group(2).split(", ") == [float_literal(v) for v in smc.initial_memory()]
    assert re.search(rf"for \(i = 0; i < {nm}; \+\+i\)\s+m\[i\] = mn\[i\];", text)
