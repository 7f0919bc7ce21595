"""Expected values shared by the tests of several stages: closed forms, and the limits every law's
generated C is held to against its CasADi flight."""
import math

import numpy as np

# SIL against the CasADi simulation, seed scenario: relative RMS difference per axis and back end.
SIL_TOLERANCE = {"float": 0.01, "fixed": 0.10}


def second_order(t, zeta, wn, amp=1.0, gain=1.0, start=0.0):
    """Unit-step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), scaled: start + amp*gain*(...)"""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    s = 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + phi)
    return start + amp * gain * s


def crc8(data: bytes) -> int:
    """CRC-8, polynomial x^8 + x^2 + x + 1 (0x07), initial 0, MSB first, no final XOR (the catalogue's
    CRC-8/SMBUS, check value 0xF4): the EEPROM records' (avr-libc's _crc8_ccitt_update)."""
    c = 0
    for b in data:
        c ^= b
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c
