"""The fixed-point C of every law agrees with the CasADi law at 10,000 random points of the
envelope within the analysis' stated bound per output, and that bound is under 1% of each
output's full scale (physical range: rotor-range allocation for U, tilt limit, omega_max^2,
declared memory range). Host build with -fsanitize=undefined,address."""
from __future__ import annotations

import numpy as np
import pytest

from emit_helpers import compare
from quadgen.codegen.emit.sources import fixed_analysis
from quadgen.codegen.laws import LAWS, build_law
from quadgen.codegen.params import load_config


@pytest.fixture(scope="module")
def analysed():
    cfg = load_config()
    return {name: (law := build_law(name, cfg), fixed_analysis(law)) for name in LAWS}


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS)
def test_fixed_c_within_stated_bound(analysed, name, attitude, tmp_path):
    law, fx = analysed[name]
    c, ref, valid = compare(law, "fixed", tmp_path, attitude)
    bound = fx.bounds["attitude" if attitude else "step"]
    err = np.abs(c - ref).max(axis=0)
    print(f"{name} {'attitude' if attitude else 'step'}: worst |C - CasADi| / bound per output "
          f"{np.array2string(err / bound, precision=3)}")
    assert np.all(valid == 1.0)
    assert np.all(err <= bound), f"outputs {np.flatnonzero(err > bound)} exceed the stated bound"


KNOWN_OVER_1_PERCENT: dict[tuple[str, str], str] = {
    # (law, function): reason. Empty: backstepping's omega_r_next (sum of +-sqrt(w2_i), whose sqrt
    # near omega_min^2 amplifies the w2 bound) is under 1 % since wide-range sin/cos go by quadrant
    # through an accurate quarter-wave table.
}


@pytest.mark.parametrize("attitude", [False, True], ids=["step", "attitude_step"])
@pytest.mark.parametrize("name", LAWS)
def test_fixed_bound_under_1_percent_of_full_scale(analysed, name, attitude, request):
    reason = KNOWN_OVER_1_PERCENT.get((name, "attitude" if attitude else "step"))
    if reason:
        request.applymarker(pytest.mark.xfail(reason=reason, strict=True))
    _, fx = analysed[name]
    share = fx.bounds["attitude" if attitude else "step"] / fx.full_scale
    print(f"{name}: bound / full scale {np.array2string(100 * share, precision=3)} %")
    assert np.all(share < 0.01), f"outputs {np.flatnonzero(share >= 0.01)} have bounds >= 1% of full scale"


ONCHIP_MAIN = r"""
#include <stdint.h>
#include "qg_law.h"
#include "qg_fixed.h"
#ifdef __AVR__
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
/* one PB0 pulse per bit, LSB first, longer for a 1 (the simavr runner prints each pulse's cycles) */
static void emit(uint32_t w)
{
    uint8_t i;
    for (i = 0; i < 32; ++i) {
        PORTB = 1;
        if (w & 1u) {
            __asm__ volatile("nop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\tnop\n\t");
        }
        PORTB = 0;
        w >>= 1;
    }
}
#else
#include <stdio.h>
static void emit(uint32_t w) { printf("%lu\n", (unsigned long)w); }
#endif
@TABLES@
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
        emit((uint32_t)qg_sqf(a));
        emit((uint32_t)qg_mulw(a, (int16_t)b));
        emit((uint32_t)qg_mul((int16_t)a, (int16_t)(b >> 16)));
        emit((uint32_t)qg_shr_var(a >> 2, (int8_t)(j % 29 - 8)));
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


@pytest.mark.parametrize("name", LAWS)
def test_fixed_c_on_the_avr_bit_identical_to_host(analysed, name, tmp_path):
    """The AVR-only parts of qg_fixed.h (inline-asm multiply, shift steps) compute exactly what the
    host build (whose bounds the tests above check) computes: raw outputs of both step functions at
    random raw inputs, read out of simavr bit by bit as PB0 pulse lengths."""
    import shutil
    import subprocess
    from pathlib import Path

    from quadgen.codegen import avrbuild, chipbench
    from quadgen.codegen.emit import law_sources
    from quadgen.codegen.emit.envelope import input_ranges, sample
    from quadgen.errors import ToolchainError

    law, fx = analysed[name]
    if shutil.which("avr-gcc") is None or shutil.which("gcc") is None:
        pytest.skip("needs avr-gcc and gcc")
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
    main = ONCHIP_MAIN.replace("@TABLES@", f"#define NK {nk}\n" + "\n".join(tables))
    for d in ("avr", "host"):
        (tmp_path / d).mkdir()
        for fname, text in law_sources(law, "fixed").items():
            (tmp_path / d / fname).write_text(text)
        (tmp_path / d / "onchip_main.c").write_text(main)
    host = tmp_path / "host" / "a.out"
    subprocess.run(["gcc", "-O1", "-Wall", "-Wextra", "-Werror", "-fsanitize=undefined,address",
                    str(tmp_path / "host" / "onchip_main.c"), str(tmp_path / "host" / "qg_law.c"),
                    "-I", str(tmp_path / "host"), "-o", str(host)], check=True)
    want = [int(v) for v in subprocess.run([str(host)], capture_output=True, text=True, check=True).stdout.split()]
    avr = tmp_path / "avr"
    try:
        run = chipbench.runner(avr)
    except ToolchainError as exc:
        pytest.skip(str(exc))
    fw = avrbuild.compile_program([avr / "onchip_main.c", avr / "qg_law.c"], avr / "onchip.elf", [avr],
                                  werror={"qg_law.c", "onchip_main.c"})
    pulses = np.array(chipbench.count_cycles(run, fw.elf))
    assert len(pulses) == 32 * len(want)
    one, zero = pulses[0], pulses[1]
    assert one > zero
    bits = (pulses > (one + zero) / 2).astype(np.int64).reshape(-1, 32)
    got = [int(sum(int(b) << i for i, b in enumerate(row))) for row in bits]
    assert got[0] == 1
    mismatch = [i for i, (g, w) in enumerate(zip(got, want)) if g != w]
    assert not mismatch, f"{len(mismatch)} of {len(want)} raw outputs differ between the AVR and the host"
