"""codegen.chipprofile: simavr's cycles per instruction, summed by class, account for every cycle
the marker pulse measures, at the instruction set manual's timings."""
from __future__ import annotations

import pytest

from quadgen.codegen.build import avr as avrbuild

from quadgen.bench import chip as chipbench, chipprofile
from quadgen.codegen.laws import build_law
from quadgen.codegen.model.params import load_config
from quadgen.errors import ToolchainError


@pytest.mark.parametrize("mnemonic, operands, cls", [
    ("ldd", "r24, Y+3", "frame (spill)"), ("std", "Y+12, r25", "frame (spill)"), ("ld", "r24, -Y", "frame (spill)"),
    ("ldd", "r24, Z+3", "vector load/store"), ("st", "X+, r1", "vector load/store"),
    ("lds", "r24, 0x0200", "vector load/store"), ("mulsu", "r19, r22", "multiply"), ("muls", "r17, r23", "multiply"),
    ("lpm", "r24, Z+", "table read"), ("elpm", "r0, Z", "table read"), ("push", "r28", "saved registers"),
    ("pop", "r17", "saved registers"), ("brlt", ".+4", "compare/branch"), ("cpc", "r25, r19", "compare/branch"),
    ("ret", "", "compare/branch"), ("movw", "r18, r24", "move"), ("ldi", "r22, 0x05", "move"),
    ("eor", "r1, r1", "move"), ("eor", "r24, r25", "add/shift"), ("adc", "r25, r1", "add/shift"), ("ror", "r24", "add/shift"), ("asr", "r25", "add/shift"),
])
def test_instruction_class(mnemonic, operands, cls):
    assert chipprofile.instruction_class(mnemonic, operands) == cls


# Between the markers: 3 mul (2 cycles each), push + pop (2 + 2), 2 ldi (1 each), 1 lpm (3),
# 4 adds (1 each): AVR instruction set manual timings.
KNOWN_MIX = r"""
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
int main(void)
{
    DDRB = 1;
    PORTB = 1;
    PORTB = 0;
    PORTB = 1;
    __asm__ volatile("mul r16, r17\n\t" "mul r16, r17\n\t" "mul r16, r17\n\t" "clr __zero_reg__\n\t"
                     "push r16\n\t" "pop r16\n\t" "ldi r30, 0\n\t" "ldi r31, 0\n\t" "lpm r16, Z\n\t"
                     "add r16, r17\n\t" "add r16, r17\n\t" "add r16, r17\n\t" "add r16, r17\n\t"
                     ::: "r0", "r16", "r30", "r31");
    PORTB = 0;
    cli();
    sleep_enable();
    sleep_cpu();
    return 0;
}
"""


def _runner(tmp_path):
    try:
        return chipbench.runner(tmp_path)
    except ToolchainError as exc:
        pytest.skip(str(exc))


def test_profile_of_a_known_instruction_mix(tmp_path):
    _runner(tmp_path)
    (tmp_path / "mix.c").write_text(KNOWN_MIX)
    fw = avrbuild.compile_program([tmp_path / "mix.c"], tmp_path / "mix.elf", [tmp_path])
    pulses, spent = chipprofile.spent_cycles(fw.elf, tmp_path)
    classes = chipprofile.by_class(fw.elf, spent, steps=1)
    assert len(pulses) == 2
    assert sum(spent.values()) == pulses[1] - pulses[0]  # every cycle the pulse measures, and no other
    # clr (eor) is a move (1 cycle): 3 x 2 mul, 1 clr + 2 ldi, 4 add, push + pop, lpm
    assert classes == {"multiply": 6, "move": 3, "add/shift": 4, "saved registers": 4, "table read": 3,
                       "compare/branch": 0, "frame (spill)": 0, "vector load/store": 0}


def test_profile_of_a_law_step_accounts_for_its_cycles(tmp_path):
    _runner(tmp_path)
    law = build_law("smc", load_config())
    cycles, classes = chipprofile.profile(law, "float", tmp_path / "smc")
    # the classes are rounded means over the points: within half a cycle each of the bench's mean
    assert abs(sum(classes.values()) - cycles) <= len(chipprofile.CLASSES) / 2
    # float C: the soft-float library's multiplies and the step's vector traffic are both there
    assert classes["multiply"] > 0 and classes["vector load/store"] > 0


def test_the_cycle_counter_is_rebuilt_only_from_another_source(tmp_path):
    exe = _runner(tmp_path)
    built = exe.stat().st_mtime_ns
    assert chipbench.runner(tmp_path).stat().st_mtime_ns == built  # same source: reused
    (tmp_path / "cycles_runner.c").write_text("/* a counter from an older quadgen */\n")
    exe.write_text("#!/bin/sh\necho cycles 1\n")  # ... and its binary, without the profile mode
    rebuilt = chipbench.runner(tmp_path)
    assert (tmp_path / "cycles_runner.c").read_text().startswith("/* quadgen chip benchmark")
    assert rebuilt.read_bytes()[:4] == b"\x7fELF"
