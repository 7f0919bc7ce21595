"""Shared by the emitter tests: host-compile a law's C and evaluate it beside CasADi."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from quadgen.codegen.build import host as hostbuild
from quadgen.codegen.emit.envelope import sample
from quadgen.codegen.emit.fixed.stmt import Call, stmt_nodes
from quadgen.codegen.sim.sil import build_host_controller

N_POINTS = 10_000


def compare(law, numeric: str, tmp: Path, attitude: bool, n: int = N_POINTS, seed: int = 1):
    """(C outputs, CasADi outputs, valid flags) at n random points; outputs = command ++ memory_next."""
    exe = build_host_controller(law, numeric, tmp, sanitize=True)
    pts = sample(law, n, seed)
    ref = pts["attitude_reference"] if attitude else pts["reference"]
    u, mn, valid = hostbuild.batch(exe, pts["state"], ref, pts["memory"], attitude=attitude)
    fn = (law.attitude_step if attitude else law.step).map(n)
    ur, mr = (np.asarray(a).T for a in fn(pts["state"].T, ref.T, pts["memory"].T))
    return np.hstack([u, mn]), np.hstack([ur, mr]), valid


# C of a test program that reports 32-bit words: on the AVR one PB0 pulse per bit (the simavr
# cycle runner prints each pulse's length), on the host one decimal line per word.
PULSES_C = r"""#ifdef __AVR__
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
"""


def calls(em, fn: str) -> int:
    """How many calls of the helper `fn` a FixedEmitter's statements make."""
    return sum(isinstance(n, Call) and n.fn == fn for st in em.stmts for n in stmt_nodes(st))


def _host_build(sources, include):
    """A host executable (a.out in `include`) of test C sources, warnings as errors, under ASan/UBSan."""
    import subprocess
    exe = include / "a.out"
    subprocess.run(["gcc", "-O1", "-Wall", "-Wextra", "-Werror", "-fsanitize=undefined,address",
                    *map(str, sources), "-I", str(include), "-o", str(exe)], check=True)
    return exe


def avr_and_host_words(tmp: Path, sources: list[str]):
    """The words a program (the same `sources` in tmp/avr and tmp/host, its main using PULSES_C and
    emitting 1 first) reports on the ATmega2560 in simavr and on the host: (avr, host, firmware).
    Skips the test without avr-gcc, gcc or the simavr runner."""
    import shutil
    import subprocess

    import pytest

    from quadgen.codegen.build import avr as avrbuild

    from quadgen.bench import chip as chipbench
    from quadgen.errors import ToolchainError

    if shutil.which("avr-gcc") is None or shutil.which("gcc") is None:
        pytest.skip("needs avr-gcc and gcc")
    host = _host_build([tmp / "host" / s for s in sources if s.endswith(".c")], tmp / "host")
    want = [int(v) for v in subprocess.run([str(host)], capture_output=True, text=True, check=True).stdout.split()]
    avr = tmp / "avr"
    try:
        run = chipbench.runner(avr)
    except ToolchainError as exc:
        pytest.skip(str(exc))
    fw = avrbuild.compile_program([avr / s for s in sources if s.endswith(".c")], avr / "onchip.elf", [avr],
                                  werror=set(sources))
    pulses = np.array(chipbench.count_cycles(run, fw.elf))
    assert len(pulses) == 32 * len(want)
    one, zero = pulses[0], pulses[1]
    assert one > zero
    bits = (pulses > (one + zero) / 2).astype(np.int64).reshape(-1, 32)
    got = [int(sum(int(b) << i for i, b in enumerate(row))) for row in bits]
    assert got[0] == 1
    return got, want, fw
