"""A static estimate of the AVR cycles of fixed-point C lines (FixedEmitter.lines).

Only used to choose between allocations that all meet the error bounds (allocation.cheapest):
it needs the right order, not exact counts. Weights from the simavr PC profile of the smc step
(avr-gcc 5.4 -O2, helpers inlined, operand moves included).
"""
from __future__ import annotations

import re

HELPER_CYCLES = {"qg_mulk(": 70, "qg_mulf(": 80, "qg_sqf(": 63, "qg_mul24(": 71, "qg_sq24(": 49, "qg_mulw(": 58, "qg_mul(": 22, "qg_lut(": 55,
                 "qg_span(": 12, "qg_sat_shl(": 10, "qg_shr_in(": 20}
ADD_CYCLES = 4     # an int32 add or subtract
SELECT_CYCLES = 8  # an int32 compare and select
ADD16_CYCLES, SELECT16_CYCLES = 2, 5  # ... in a line defining an int16 signal (or temp)
_SHIFT = re.compile(r"(?:qg_asr|QG_SHL)\((?:[^()]|\([^()]*\))*?, (\d+)\)")
_SHIFT16 = re.compile(r"(?:QG_ASR16|QG_SHL16)\((?:[^()]|\([^()]*\))*?, (\d+)\)")
_ADD = re.compile(r"[\w\])] [+-] ")


def shift_cycles(n: int) -> int:
    """A constant int32 shift by n (qg_asr / qg_shl): byte moves, then single steps (4 cycles
    each), or for n % 8 in {6, 7} a byte move the other way and one or two steps back."""
    r = n % 8
    moves = 2 * (n // 8)
    if r >= 6:
        return moves + (9 if r == 7 else 14)
    return moves + 4 * r


def shift16_cycles(n: int) -> int:
    """A constant int16 shift (QG_ASR16 / QG_SHL16): avr-gcc's inline steps, a byte move from 8."""
    return 2 * n if n < 8 else 3 + 2 * (n - 8)


def estimate(lines: list[str]) -> int:
    text = "\n".join(lines)
    cycles = sum(w * text.count(name) for name, w in HELPER_CYCLES.items())
    cycles += sum(shift_cycles(int(m.group(1))) for m in _SHIFT.finditer(text))
    cycles += sum(shift16_cycles(int(m.group(1))) for m in _SHIFT16.finditer(text))
    short = "\n".join(line for line in lines if line.lstrip().startswith("const int16_t"))
    adds16, selects16 = len(_ADD.findall(short)), short.count(" ? ")
    cycles += ADD_CYCLES * (len(_ADD.findall(text)) - adds16) + SELECT_CYCLES * (text.count(" ? ") - selects16)
    return cycles + ADD16_CYCLES * adds16 + SELECT16_CYCLES * selects16
