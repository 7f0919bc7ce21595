"""The fixed-point C of every law agrees with the CasADi law at 10,000 random points of the
envelope within the analysis' stated bound per output, and that bound is under 1% of each
output's full scale (physical range: rotor-range allocation for U, tilt limit, omega_max^2,
declared memory range). Host build with -fsanitize=undefined,address."""
from __future__ import annotations

import numpy as np
import pytest

from emit_helpers import PULSES_C, _host_build, avr_and_host_words, calls, compare
from quadgen.codegen.emit.fixed.stmt import c_expr
from quadgen.codegen.emit.sources import fixed_analysis
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.model.params import load_config


# 5-11 s a law: every law in the whole suite, smc alone in the quick tier
LAWS_ONE_QUICK = [pytest.param(name, marks=() if name == "smc" else pytest.mark.slow) for name in LAWS]


class _Analysed(dict):
    """(law, fixed analysis) by law name, analysed when first asked (the quick tier asks for one)."""

    def __missing__(self, name):
        law = build_law(name, load_config())
        self[name] = (law, fixed_analysis(law))
        return self[name]


@pytest.fixture(scope="module")
def analysed():
    return _Analysed()


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS_ONE_QUICK)
def test_fixed_c_within_stated_bound(analysed, name, attitude, tmp_path):
    law, fx = analysed[name]
    c, ref, valid = compare(law, "fixed", tmp_path, attitude)
    bound = fx.bounds["attitude" if attitude else "step"]
    err = np.abs(c - ref).max(axis=0)
    assert np.all(valid == 1.0)
    assert np.all(err <= bound), f"outputs {np.flatnonzero(err > bound)} exceed the stated bound"


KNOWN_OVER_1_PERCENT: dict[tuple[str, str], str] = {
    # (law, function): reason. Empty: every bound is under the budget (cfixed.BUDGET, 0.5 %) since
    # the memory holds the rotor commands w2 and not omega_r (a sum of +-sqrt(w2_i), whose sqrt
    # near omega_min^2 amplified the w2 bound to 0.90 % for backstepping).
}


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS)
def test_fixed_bound_under_1_percent_of_full_scale(analysed, name, attitude, request):
    reason = KNOWN_OVER_1_PERCENT.get((name, "attitude" if attitude else "step"))
    if reason:
        request.applymarker(pytest.mark.xfail(reason=reason, strict=True))
    _, fx = analysed[name]
    share = fx.bounds["attitude" if attitude else "step"] / fx.full_scale
    assert np.all(share < 0.01), f"outputs {np.flatnonzero(share >= 0.01)} have bounds >= 1% of full scale"


ONCHIP_MAIN = r"""
#include <stdint.h>
#include "qg_law.h"
#include "qg_fixed.h"
@PULSES@@TABLES@
int main(void)
{
    uint8_t k, i;
#ifdef __AVR__
    DDRB = 1;
#endif
    uint32_t seed = 12345u;
    int16_t j;
    emit(1u);
    for (j = 0; j < 96; ++j) { /* the helpers at random operands with |a|, |b| < 2^30, and the extremes */
        int32_t a, b;
        seed = seed * 1664525u + 1013904223u;
        a = (int32_t)(seed >> 1) - 0x40000000L;
        seed = seed * 1664525u + 1013904223u;
        b = (int32_t)(seed >> 1) - 0x40000000L;
        if (j < 4) { a = (j & 1) ? 0x3FFFFFFFL : -0x3FFFFFFFL; b = (j & 2) ? 0x3FFFFFFFL : -0x40000000L; }
        if (j == 4) { a = 0; b = -1; }
        emit((uint32_t)qg_mulf(a, b));
        emit((uint32_t)qg_mulk(a, (int16_t)(b >> 16), (int16_t)(b & 0x7FFF)));
        emit((uint32_t)qg_sqf(a));
        emit((uint32_t)qg_mul24(a, b));
        emit((uint32_t)qg_mul24(a, 0x2ABCDE80L));    /* constants (multiples of 2^7): loaded with ldi */
        emit((uint32_t)qg_mul24(a, -0x1F00F080L));
        emit((uint32_t)qg_sq24(a));
        emit((uint32_t)qg_mulw(a, (int16_t)b));
        emit((uint32_t)qg_mul((int16_t)a, (int16_t)(b >> 16)));
        emit((uint32_t)qg_shr_var(a >> 2, (int8_t)(j % 29 - 8)));
        emit((uint32_t)(int32_t)qg_mulhi_su((int16_t)a, (uint16_t)b));
        emit((uint32_t)(int32_t)QG_ASR16((int16_t)(a >> 17), 5));   /* int16 signals: |raw| < 2^14 */
        emit((uint32_t)(int32_t)QG_SHL16((int16_t)(a >> 17), 1));
    }
    for (k = 0; k < NK; ++k) {
        qg_state_t x;
        qg_reference_t r;
        qg_attitude_reference_t a;
        qg_memory_t m, m2;
        qg_command_t u, u2;
        for (i = 0; i < QG_NX; ++i) x.v[i] = X[k][i];
        for (i = 0; i < QG_NR; ++i) r.v[i] = R[k][i];
        for (i = 0; i < QG_NA; ++i) a.v[i] = A[k][i];
        for (i = 0; i < QG_NM; ++i) m2.v[i] = m.v[i] = M[k][i];
        qg_law_step(&x, &r, &m, &u);
        qg_attitude_step(&x, &a, &m2, &u2);
        for (i = 0; i < QG_NU; ++i) emit((uint32_t)u.v[i]);
        for (i = 0; i < QG_NM; ++i) emit((uint32_t)m.v[i]);
        for (i = 0; i < QG_NU; ++i) emit((uint32_t)u2.v[i]);
        for (i = 0; i < QG_NM; ++i) emit((uint32_t)m2.v[i]);
    }
#ifdef __AVR__
    cli();
    sleep_enable();
    sleep_cpu();
#endif
    return 0;
}
"""


@pytest.mark.parametrize("name", LAWS_ONE_QUICK)
def test_fixed_c_on_the_avr_bit_identical_to_host(analysed, name, tmp_path):
    """The AVR-only parts of qg_fixed.h (inline-asm multiply, shift steps) compute exactly what the
    host build (whose bounds the tests above check) computes: raw outputs of both step functions at
    random raw inputs, read out of simavr bit by bit as PB0 pulse lengths."""
    from quadgen.codegen.emit import law_sources
    from quadgen.codegen.emit.envelope import input_ranges, sample
    from quadgen.pil.driver import symbols

    law, fx = analysed[name]
    nk = 12
    pts = sample(law, nk, seed=3)
    rng = input_ranges(law)
    tables = []
    for cname, key, vec, frac in (("X", "state", "state", "state"), ("R", "reference", "reference", "reference"),
                                  ("A", "attitude_reference", "attitude_reference", "attitude_reference"),
                                  ("M", "memory", "memory", "memory")):
        lo, hi = rng[vec]
        rows = []
        for k in range(nk):
            f = np.asarray(fx.fracs[frac])
            raw = np.round(np.clip(pts[key][k], lo, hi) * 2.0 ** f).astype(np.int64)
            rows.append("{" + ", ".join(f"{int(v)}L" for v in raw) + "}")
        tables.append(f"static const int32_t {cname}[NK][{len(lo)}] = {{{', '.join(rows)}}};")
    main = ONCHIP_MAIN.replace("@PULSES@", PULSES_C).replace("@TABLES@", f"#define NK {nk}\n" + "\n".join(tables))
    for d in ("avr", "host"):
        (tmp_path / d).mkdir()
        for fname, text in law_sources(law, "fixed").items():
            (tmp_path / d / fname).write_text(text)
        (tmp_path / d / "onchip_main.c").write_text(main)
    got, want, fw = avr_and_host_words(tmp_path, ["onchip_main.c", "qg_law.c"])
    # the tables are read with lpm, which reaches the first 64 KB of flash only
    ends = [addr + size for sym, (addr, size) in symbols(fw.elf).items() if "qg_lut" in sym]
    assert ends and max(ends) <= 0x10000, f"tables end at {max(ends):#x}, beyond lpm's 64 KB"
    mismatch = [i for i, (g, w) in enumerate(zip(got, want)) if g != w]
    assert not mismatch, f"{len(mismatch)} of {len(want)} raw outputs differ between the AVR and the host"


CONVERTER_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include "qg_law.c"

/* The float converters the integer ones replace (v * 2^f clamped, rounded half away through a float add) */
static int32_t ref_from(float v, float scale, float lo, float hi, uint8_t *clamped)
{
    float s = v * scale;
    if (!(s >= lo)) { s = lo; *clamped = 1; }
    else if (s > hi) { s = hi; *clamped = 1; }
    return (int32_t)(s + (s >= 0.0f ? 0.5f : -0.5f));
}

static uint32_t rnd_state = 2463534242u;
static uint32_t rnd(void)
{
    rnd_state ^= rnd_state << 13; rnd_state ^= rnd_state >> 17; rnd_state ^= rnd_state << 5;
    return rnd_state;
}
static float from_bits(uint32_t u) { qg_bits_t b; b.u = u; return b.f; }
static uint32_t to_bits(float f) { qg_bits_t b; b.f = f; return b.u; }

@TABLES@

int main(void)
{
    long bad = 0, n = 0;
    int vec, i, k;
    for (vec = 0; vec < 3; vec++) {
        const int ne = vec == 0 ? QG_NX : vec == 1 ? QG_NR : QG_NA;
        for (i = 0; i < ne; i++) {
            const float scale = vec == 0 ? XS[i][0] : vec == 1 ? RS[i][0] : AS[i][0];
            const float lo = vec == 0 ? XS[i][1] : vec == 1 ? RS[i][1] : AS[i][1];
            const float hi = vec == 0 ? XS[i][2] : vec == 1 ? RS[i][2] : AS[i][2];
            for (k = 0; k < 300000; k++) {
                float v, all[QG_NX] = {0};
                uint8_t c_ref = 0;
                int32_t want, got, got_all;
                uint8_t c_got, c_all;
                if (k < 8) {
                    const uint32_t sp[8] = {0u, 0x80000000u, 0x7F800000u, 0xFF800000u, 0x7FC00000u, 0xFFC00001u, 1u, 0x807FFFFFu};
                    v = from_bits(sp[k]);
                } else if (k < 8 + 2 * 26 * 7) {                            /* +-(2^j - 0.5), -3..+3 ulps */
                    const int d = (k - 8) % 14, j = (k - 8) / 14;
                    v = ((d & 1) ? -1.0f : 1.0f) * (ldexpf(1.0f, j) - 0.5f) / scale;
                    v = from_bits(to_bits(v) + (uint32_t)(d / 2) - 3u);
                } else if (k % 4 == 0) {
                    v = from_bits(rnd());                                   /* any bits */
                } else if (k % 4 == 1) {                                    /* ulps around the bounds */
                    const float b = (k & 8) ? lo : hi;
                    v = from_bits(to_bits(b / scale) + (rnd() % 64u) - 32u);
                } else if (k % 4 == 2) {                                    /* near halves of a unit */
                    v = ((float)(int32_t)(rnd() % 2000001u) - 1000000.0f + 0.5f) / scale;
                    v = from_bits(to_bits(v) + (rnd() % 5u) - 2u);
                } else {                                                    /* inside the envelope */
                    v = (lo + (hi - lo) * (float)(rnd() >> 8) * (1.0f / 16777216.0f)) / scale;
                }
                want = ref_from(v, scale, lo, hi, &c_ref);
                qg_clamped = 0;
                if (vec == 0) { qg_state_t x; qg_state_elem_from_float(&x, (uint8_t)i, v); got = x.v[i]; }
                else if (vec == 1) { qg_reference_t r; qg_reference_elem_from_float(&r, (uint8_t)i, v); got = r.v[i]; }
                else { qg_attitude_reference_t a; qg_attitude_reference_elem_from_float(&a, (uint8_t)i, v); got = a.v[i]; }
                c_got = qg_clamped;
                qg_clamped = 0;
                all[i] = v;
                if (vec == 0) { qg_state_t x; qg_state_from_float(&x, all); got_all = x.v[i]; }
                else if (vec == 1) { qg_reference_t r; qg_reference_from_float(&r, all); got_all = r.v[i]; }
                else { qg_attitude_reference_t a; qg_attitude_reference_from_float(&a, all); got_all = a.v[i]; }
                c_all = qg_clamped;   /* the other elements are 0.0f: clamped only if 0 is outside their range */
                n++;
                if (got != want || c_got != c_ref || got_all != want || (c_ref && !c_all)) {
                    if (bad++ < 10)
                        printf("BAD vec %d elem %d bits %08x want %ld/%d got %ld/%d all %ld/%d\n", vec, i,
                               (unsigned)to_bits(v), (long)want, c_ref, (long)got, c_got, (long)got_all, c_all);
                }
            }
        }
    }
    for (i = 0; i < QG_NU; i++) {
        for (k = 0; k < 300000; k++) {
            qg_command_t u = { {0} };
            float all[QG_NU];
            int32_t raw = (int32_t)rnd();
            if (k < 4) raw = k == 0 ? 0 : k == 1 ? (-2147483647L - 1) : k == 2 ? 2147483647L : -1;
            else if (k % 2) raw >>= rnd() % 31u;
            u.v[i] = raw;
            qg_command_to_float(&u, all);
            n++;
            if (to_bits(qg_command_elem_to_float(&u, (uint8_t)i)) != to_bits((float)raw * US[i])
                || to_bits(all[i]) != to_bits((float)raw * US[i])) {
                if (bad++ < 10)
                    printf("BAD command %d raw %ld\n", i, (long)raw);
            }
        }
    }
    printf("%ld %ld\n", n, bad);
    return bad != 0;
}
"""


@pytest.mark.parametrize("name", LAWS_ONE_QUICK)
def test_integer_converters_bit_identical_to_float_ones(analysed, name, tmp_path):
    """The converters work on the IEEE-754 bits with integer operations only; they give exactly what
    the float converters gave ((int32_t)(s + (s >= 0 ? 0.5f : -0.5f)) of s = v * 2^f clamped to the
    declared range, NaN clamped to lo; (float)x * 2^-f out), clamp flag included: special values, ulps
    around every bound, near-halves of a unit and random bit patterns for every element."""
    import shutil
    import subprocess

    from quadgen.codegen.emit import law_sources
    from quadgen.codegen.emit.cnames import float_literal
    from quadgen.codegen.emit.envelope import input_ranges

    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    law, fx = analysed[name]
    rng = input_ranges(law)
    tables = []
    for cname, key in (("XS", "state"), ("RS", "reference"), ("AS", "attitude_reference")):
        lo, hi = rng[key]
        rows = [f"{{{float_literal(2.0 ** f)}, {float_literal(lo[i] * 2.0 ** f)}, {float_literal(hi[i] * 2.0 ** f)}}}"
                for i, f in enumerate(fx.fracs[key])]
        tables.append(f"static const float {cname}[][3] = {{{', '.join(rows)}}};")
    tables.append(f"static const float US[] = {{{', '.join(float_literal(2.0 ** -f) for f in fx.fracs['command'])}}};")
    for fname, text in law_sources(law, "fixed").items():
        (tmp_path / fname).write_text(text)
    (tmp_path / "conv_main.c").write_text(CONVERTER_MAIN.replace("@TABLES@", "\n".join(tables)))
    exe = tmp_path / "a.out"
    subprocess.run(["gcc", "-O1", "-std=c99", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-ffp-contract=off",
                    "-fsanitize=undefined", "-fno-sanitize-recover", str(tmp_path / "conv_main.c"),
                    "-I", str(tmp_path), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:]
    n, bad = map(int, out.stdout.split()[-2:])
    assert bad == 0 and n > 1_000_000


def test_tables_beyond_the_flash_budget_are_refused_in_one_line(monkeypatch):
    """lpm reads only the first 64 KB of flash: a law whose tables would not fit is refused, not built."""
    import sys
    from pathlib import Path

    from quadgen.codegen.emit.fixed import backend as cfixed

    from quadgen.codegen.emit import law_sources
    from quadgen.errors import EmitError
    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic_law import synthetic_law

    monkeypatch.setattr(cfixed, "TABLE_FLASH", 1024)
    with pytest.raises(EmitError, match=r"^fixed point: the tables take \d+ bytes of flash, more than the 1024") as exc:
        law_sources(synthetic_law(load_config()), "fixed")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("op, k, binds", [("fmax", 0.5, False), ("fmax", 1.5, True),
                                          ("fmin", 3.5, False), ("fmin", 2.5, True)])
def test_a_clamp_the_ranges_prove_inactive_emits_no_comparison(op, k, binds):
    """x in [1, 3]: fmax(x, 0.5) and fmin(x, 3.5) can never bind (not even for x's computed value),
    so they cost nothing; a clamp inside the range is kept."""
    import casadi as ca

    from quadgen.codegen.emit.fixed.ops import FixedEmitter, TableBank
    from quadgen.codegen.emit.fixed.qformat import frac_bits
    from quadgen.codegen.emit.walk import walk

    x = ca.SX.sym("x")
    prog = walk(ca.Function("clamp", [x], [getattr(ca, op)(x, k) * 1.7]))
    em = FixedEmitter(prog, [(np.array([1.0]), np.array([3.0]))], [[frac_bits(3.0)]], TableBank()).run()
    compares = [ln for ln in em.lines if (" > " if op == "fmax" else " < ") in ln]
    assert bool(compares) == binds
    (out,) = em.outputs.values()
    assert (out.lo, out.hi) == pytest.approx((1.7 * max(1.0, k), 1.7 * 3.0) if op == "fmax" else (1.7, 1.7 * min(3.0, k)))


# the step's 9 table reads proven inside their tables: 1/cos of roll and pitch (inputs: their
# writers clamp them), 1 reciprocal square-root mantissa (normalised), sin and cos of yaw from
# one sin table (yaw and yaw + pi/2: the input's writer clamps it), asin x2 and 1/sqrt(1 - y^2) of
# the tilt-clamped thrust direction. The 4 square roots of the memory's rotor speeds^2 keep their
# clamp: nothing proves what a caller stored there. The PID (a full step, no model inversion): sin and
# cos of yaw (the small-angle map's rotation) and 1/cos of roll and pitch (the thrust's tilt boost).
UNCLAMPED_STEP = {"sec": 2, "rsqrt": 1, "sin": 2, "asin": 2, "rsqrt1msq": 1}
UNCLAMPED_FULL_STEP = {"pid": {"sec": 2, "sin": 2}}


@pytest.mark.slow          # a fresh analysis of the law (its emitters, not kept in the cache): 20-30 s
@pytest.mark.parametrize("name", LAWS)
def test_table_reads_keep_no_clamp_only_where_the_index_is_proven_inside_the_table(name):
    """A read without qg_span: the emitter's proven bounds of the stored raw x give x - lo_raw in
    [0, 2^n - 1] for the table it reads (lo_raw and n recomputed here from the table itself), and
    every other read keeps its clamp."""
    from quadgen.codegen.emit.fixed import backend as cfixed
    from quadgen.codegen.emit.fixed.qformat import const_raw
    from quadgen.codegen.emit.rewrite import strength_reduce
    from quadgen.codegen.emit.walk import walk

    law = build_law(name, load_config())
    progs = cfixed.fixed_programs(law, *(strength_reduce(walk(f)) for f in (law.step, law.attitude_step)))
    _, _, bank, ems = cfixed.analyse(law, *progs)
    for key, em in ems.items():
        reads, clamps = calls(em, "qg_lut"), calls(em, "qg_span")
        assert clamps + len(em.unclamped) == reads
        for t, (lo, hi), lo_raw, n in em.unclamped:
            assert (const_raw(t.lo, t.in_frac, 32)[0], t.span_bits) == (lo_raw, n)
            assert lo_raw <= lo <= hi <= lo_raw + (1 << n) - 1 < lo_raw + 2 ** 31, (key, t.func)
    funcs = [t.func for t, *_ in ems["step"].unclamped]
    from quadgen.codegen.laws import registry
    want = UNCLAMPED_STEP if registry.record(name).channels is not None else UNCLAMPED_FULL_STEP[name]
    assert {f: funcs.count(f) for f in set(funcs)} == want


@pytest.mark.parametrize("input_raws, clamped", [(None, True), ({(0, 0): (2 ** 28, 3 * 2 ** 28 - 1)}, False),
                                                 ({(0, 0): (2 ** 28 - 1, 3 * 2 ** 28 - 2)}, False),
                                                 ({(0, 0): (2 ** 28, 3 * 2 ** 28)}, True)])
def test_a_table_read_of_an_input_drops_its_clamp_only_with_proven_raw_bounds(input_raws, clamped):
    """asin(x), x in [0.25, 0.75] at 30 fraction bits: the table spans 2^29 LSBs from 2^28. Read
    straight from the input, whose raw the emitter cannot bound unless its writers' clamp is given;
    a bound 1 LSB below the table widens it (inside asin's domain), x = 0.75 itself (2^29 LSBs
    from lo: one beyond the last cell's end) keeps the clamp."""
    import casadi as ca

    from quadgen.codegen.emit.fixed.ops import FixedEmitter, TableBank
    from quadgen.codegen.emit.walk import walk

    x = ca.SX.sym("x")
    prog = walk(ca.Function("asin", [x], [ca.asin(x)]))
    em = FixedEmitter(prog, [(np.array([0.25]), np.array([0.75]))], [[30]], TableBank(),
                      input_raws=input_raws).run()
    assert (calls(em, "qg_span") > 0) == clamped
    assert len(em.unclamped) == (0 if clamped else 1)


@pytest.mark.slow          # each rate its own analysis of the law (other constants): 20-40 s a case
@pytest.mark.parametrize("rate", [500.0, 640.0])
@pytest.mark.parametrize("name", LAWS)
def test_fixed_c_compiles_for_the_avr_at_the_flight_rates(name, rate, tmp_path):
    """Every law's fixed C compiles with avr-gcc (warnings as errors) at the flight-mode rates: each
    rate gives other constants, so another precision allocation and other register pressure around
    the inline-asm multiplies (fl-lqi at 500 Hz once left gcc's reload no upper register:
    "can't find a register in class SIMPLE_LD_REGS")."""
    import shutil

    from quadgen.codegen.build import avr as avrbuild
    from quadgen.codegen.emit import law_sources

    if shutil.which("avr-gcc") is None:
        pytest.skip("needs avr-gcc")
    law = build_law(name, load_config(), ctrl_rate=rate)
    for fname, text in law_sources(law, "fixed").items():
        (tmp_path / fname).write_text(text)
    obj = avrbuild.compile_object(tmp_path / "qg_law.c", tmp_path / "qg_law.o", [tmp_path], werror=True)
    assert obj.stat().st_size > 0


MUL24_MAIN = r"""
#include <stdio.h>
#include "qg_fixed.h"
int main(void)
{
    long a, b;
    while (scanf("%ld %ld", &a, &b) == 2)
        printf("%ld %ld\n", (long)qg_mul24((int32_t)a, (int32_t)b), (long)qg_sq24((int32_t)a));
    return 0;
}
"""


def test_24_bit_products_stay_within_the_bounds_the_emitter_states(tmp_path):
    """qg_mul24 (a b) >> 30 and qg_sq24 a^2 >> 30 from the operands' bits 7..30: against exact
    integers at |a|, |b| < 2^30 (random, and the extremes), within what fixed_ops charges them:
    each operand up to MUL24_DROP raw units below its 24-bit form, the products then at most 3
    (mul24) or 2 (sq24) units below; and their error is not just the bound's slack (the largest
    seen is over half of it)."""
    import subprocess
    from fractions import Fraction

    from quadgen.codegen.emit.fixed.backend import runtime_file
    from quadgen.codegen.emit.fixed.ops import MUL24_DROP

    (tmp_path / "qg_fixed.h").write_text(runtime_file("qg_fixed.h"))
    (tmp_path / "main.c").write_text(MUL24_MAIN)
    exe = _host_build([tmp_path / "main.c"], tmp_path)
    gen = np.random.default_rng(11)
    top = 2 ** 30 - 1
    pairs = [(x, y) for x in (top, -top - 1, 0, -1, 127, -128) for y in (top, -top - 1, 1, -1)]
    pairs += [tuple(int(v) for v in gen.integers(-2 ** 30, 2 ** 30, 2)) for _ in range(20_000)]
    out = subprocess.run([str(exe)], input="".join(f"{a} {b}\n" for a, b in pairs),
                         capture_output=True, text=True, check=True).stdout.split("\n")
    worst_mul = worst_sq = 0.0
    for (a, b), line in zip(pairs, out):
        r_mul, r_sq = (int(v) for v in line.split())
        d = MUL24_DROP
        err_mul = abs(Fraction(a * b, 2 ** 30) - r_mul)
        bound_mul = Fraction(d * (abs(a) + abs(b)) + d * d, 2 ** 30) + 3
        err_sq = abs(Fraction(a * a, 2 ** 30) - r_sq)
        bound_sq = Fraction(2 * d * abs(a) + d * d, 2 ** 30) + 2
        assert err_mul <= bound_mul, (a, b, r_mul)
        assert err_sq <= bound_sq, (a, r_sq)
        worst_mul, worst_sq = max(worst_mul, err_mul / bound_mul), max(worst_sq, err_sq / bound_sq)
    assert worst_mul > 0.5 and worst_sq > 0.5


INT16_MAIN = r"""
#include <stdio.h>
#include "qg_fixed.h"
int main(void)
{
    long a, b;
    while (scanf("%ld %ld", &a, &b) == 2) {
        const int32_t in0[2] = {(int32_t)a, (int32_t)b};
@BODY@
        printf("%ld\n", (long)(@OUT@));
    }
    return 0;
}
"""


def test_int16_signals_are_computed_in_16_bits_within_their_stated_bound(tmp_path):
    """Every value but the output an int16 signal (FixedEmitter's `narrow`): the adds, clamps and
    shift-adds between them are int16 lines, the products read them directly, and the host-built C
    stays within the bound the emitter states, which counts the narrowing (larger than with int32
    signals), at random inputs and at the corners."""
    import subprocess

    import casadi as ca

    from quadgen.codegen.emit.fixed.ops import FixedEmitter, TableBank
    from quadgen.codegen.emit.fixed.backend import runtime_file
    from quadgen.codegen.emit.fixed.qformat import frac_bits
    from quadgen.codegen.emit.walk import Op, Output, walk

    x = ca.SX.sym("x", 2)
    e = 0.75 * (x[0] - x[1]) + 0.1 * x[0]
    f = ca.Function("f", [x], [ca.fmin(ca.fmax(e, -0.4), 0.6) * (x[0] + 0.5) - 0.3 * x[1] * x[1]])
    prog = walk(f)
    stored = {ins.arg for ins in prog.body if isinstance(ins, Output)}
    narrow = frozenset(ins.out for ins in prog.body if isinstance(ins, Op) and ins.out not in stored)
    rng, fr = [(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))], [[frac_bits(1.0)] * 2]
    short = FixedEmitter(prog, rng, fr, TableBank(), narrow=narrow).run()
    wide = FixedEmitter(prog, rng, fr, TableBank()).run()
    (out,) = short.outputs.values()
    (out32,) = wide.outputs.values()
    assert out.err > out32.err
    int16_lines = [ln for ln in short.lines if ln.startswith("const int16_t v")]
    assert len(int16_lines) >= 5
    assert any(" ? " in ln for ln in short.lines if ln.startswith("const int16_t"))  # a clamp in 16 bits
    assert any("QG_ASR16(" in ln for ln in int16_lines)                             # an int16 add aligned
    (tmp_path / "qg_fixed.h").write_text(runtime_file("qg_fixed.h"))
    body = "\n".join("        " + ln for ln in short.lines)
    (tmp_path / "main.c").write_text(INT16_MAIN.replace("@BODY@", body).replace("@OUT@", c_expr(out.name)))
    exe = _host_build([tmp_path / "main.c"], tmp_path)
    gen = np.random.default_rng(5)
    pts = np.vstack([gen.uniform(-1.0, 1.0, (4000, 2)), [[1, 1], [1, -1], [-1, 1], [-1, -1], [0, 0]]])
    raws = np.round(pts * 2.0 ** fr[0][0]).astype(np.int64)
    text = subprocess.run([str(exe)], input="".join(f"{a} {b}\n" for a, b in raws), capture_output=True,
                          text=True, check=True).stdout.split()
    got = np.array([int(v) for v in text]) * 2.0 ** -out.frac
    exact = np.array([float(f(r * 2.0 ** -fr[0][0])) for r in raws])
    err = np.abs(got - exact)
    assert np.all(err <= out.alpha + out.beta * np.abs(exact))
    assert err.max() > 2.0 ** -(fr[0][0] - 6)  # the narrowing is real: far above the int32 inputs' grid
