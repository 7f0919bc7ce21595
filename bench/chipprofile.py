"""Where a law step's cycles go on the ATmega2560: simavr's cycles per instruction (the cycle
counter's profile mode), summed by what the instruction does (avr-objdump's disassembly).

The classes answer one question for the fixed-point target: how much of a step is the arithmetic
the emitter chose, and how much is the compiler moving values around it (spills to the stack
frame, the vectors' loads and stores, the call's saved registers).
"""
from __future__ import annotations

import re
import subprocess
from collections import Counter
from pathlib import Path

from quadgen.codegen.build import avr as avrbuild

from quadgen.bench import chip as chipbench
from quadgen.errors import ToolchainError

CLASSES = ("multiply", "add/shift", "compare/branch", "table read", "move", "frame (spill)",
           "vector load/store", "saved registers")
_BRANCH = re.compile(r"^(br\w+|rjmp|jmp|rcall|call|icall|ret|reti|cp|cpc|cpi|cpse|sbrc|sbrs|tst)$")
_MOVE = {"mov", "movw", "ldi", "ser"}
_MEMORY = {"ld", "ldd", "st", "std", "lds", "sts"}
_LINE = re.compile(r"^\s+([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(\w+)\s*(.*)$")


def instruction_class(mnemonic: str, operands: str) -> str:
    """One of CLASSES. Y is avr-gcc's frame pointer: a load or store through it is a spill (or a
    local array), through X or Z a vector element, by address a static."""
    if mnemonic in ("mul", "muls", "mulsu", "fmul", "fmuls", "fmulsu"):
        return "multiply"
    if mnemonic in ("lpm", "elpm"):
        return "table read"
    if mnemonic in ("push", "pop"):
        return "saved registers"
    if mnemonic in _MEMORY:
        return "frame (spill)" if re.search(r"\bY\b|Y\+|-Y", operands) else "vector load/store"
    if mnemonic in _MOVE or (mnemonic == "eor" and len(set(operands.replace(" ", "").split(","))) == 1):
        return "move"  # avr-objdump prints clr r as eor r, r
    if _BRANCH.match(mnemonic):
        return "compare/branch"
    return "add/shift"


def disassembly(elf: Path) -> dict[int, tuple[str, str]]:
    """{byte address: (mnemonic, operands)} of the .elf's code."""
    done = subprocess.run([avrbuild.tool("avr-objdump"), "-d", str(elf)], capture_output=True, text=True)
    if done.returncode != 0:
        raise ToolchainError(f"avr-objdump -d {elf.name} failed: {done.stderr.strip()[-300:]}")
    return {int(m.group(1), 16): (m.group(2), m.group(3).split(";")[0].strip())
            for m in map(_LINE.match, done.stdout.splitlines()) if m}


def spent_cycles(elf: Path, work: Path) -> tuple[list[int], dict[int, int]]:
    """The marker pulses of the .elf (as chipbench.count_cycles) and the cycles spent at each
    instruction address while the marker was high, over the whole run."""
    out = work / f"{elf.stem}.profile"
    pulses = chipbench.count_cycles(chipbench.runner(work), elf, profile=out)
    spent = {int(a): int(c) for a, c in (line.split() for line in out.read_text().splitlines())}
    return pulses, spent


def by_class(elf: Path, spent: dict[int, int], steps: int) -> dict[str, int]:
    """Cycles per step of each of CLASSES (rounded means over `steps`)."""
    code = disassembly(elf)
    unknown = sorted(set(spent) - set(code))
    if unknown:
        raise ToolchainError(f"{elf.name}: cycles spent at {len(unknown)} addresses avr-objdump does not list "
                             f"(first {unknown[0]:#x})")
    total = Counter({c: 0 for c in CLASSES})
    for addr, cycles in spent.items():
        total[instruction_class(*code[addr])] += cycles
    return {c: round(total[c] / steps) for c in CLASSES}


def classes_of(elf: Path, work: Path) -> dict[str, int]:
    """Cycles per step by class of a benchmark .elf (chipbench's: N_POINTS steps measured)."""
    _, spent = spent_cycles(elf, work)
    return by_class(elf, spent, chipbench.N_POINTS)


def profile(law, numeric: str, work: Path, step: str = "step") -> tuple[int, dict[str, int]]:
    """(mean cycles per step as `quadgen bench`, those cycles by class) of quadgen's C of the law."""
    cycles, _ = chipbench.generated(law, numeric, work, step)
    return cycles, classes_of(work / "bench.elf", work)


def format_classes(entries: list[tuple[str, int, dict[str, int]]]) -> str:
    """(label, cycles, classes) as a table: a column per class, and the cycles left without the
    stack-frame traffic (spills, saved registers): what a perfect register allocation would leave."""
    widths = [max(len(c), 6) + 2 for c in CLASSES]
    label_width = max(14, *(len(e[0]) + 2 for e in entries))
    head = f"{'':<{label_width}}" + "".join(f"{c:>{w}}" for c, w in zip(CLASSES, widths)) + f"{'no frame':>10}"
    lines = [head, "-" * len(head)]
    for label, cycles, classes in entries:
        frame = classes["frame (spill)"] + classes["saved registers"]
        lines.append(f"{label:<{label_width}}" + "".join(f"{classes[c]:>{w},}" for c, w in zip(CLASSES, widths))
                     + f"{cycles - frame:>10,}")
    return "\n".join(lines)
