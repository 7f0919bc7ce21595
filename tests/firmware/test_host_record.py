"""The EEPROM records' bytes (firmware/arduino_mega/qg_record.c) compiled for the host, against the
layouts docs/telemetry.md gives ("The stored level calibration", the parameter record) and a CRC-8
written from its definition in tests/expected.py (polynomial 0x07, initial 0, not reflected: the
catalogue's CRC-8/SMBUS, check value 0xF4): what the firmware writes, and which records it takes back."""
from __future__ import annotations

import struct

import pytest

from expected import crc8
from host_c import build, run

LAYOUT = 0xA5                # a parameter table's layout byte
N_STORED = 3                 # writable values in the parameter record

MAIN = r"""
#include <stdio.h>
#include <string.h>
#include "qg_record.h"
static void put(const uint8_t *r, unsigned n) { unsigned i; for (i = 0; i < n; i++) printf("%02x", r[i]); printf("\n"); }
static void get(uint8_t *r, unsigned n) { unsigned i, b; for (i = 0; i < n; i++) { if (scanf("%2x", &b) != 1) b = 0; r[i] = (uint8_t)b; } }
int main(void)
{
    char op;
    while (scanf(" %c", &op) == 1) {
        uint8_t r[QG_STORE_PARAM_SIZE > QG_STORE_SIZE ? QG_STORE_PARAM_SIZE : QG_STORE_SIZE];
        int16_t off[3] = {7, 7, 7};
        float v[QG_PW_STORED];
        int x, y, z, i;
        switch (op) {
        case 'L': if (scanf("%d %d %d", &x, &y, &z) != 3) return 1;
                  off[0] = (int16_t)x; off[1] = (int16_t)y; off[2] = (int16_t)z;
                  qg_level_record(r, off); put(r, QG_STORE_SIZE); break;
        case 'R': get(r, QG_STORE_SIZE);
                  if (qg_level_record_read(r, off)) printf("ok %d %d %d\n", off[0], off[1], off[2]);
                  else printf("no %d %d %d\n", off[0], off[1], off[2]);
                  break;
        case 'P': for (i = 0; i < QG_PW_STORED; i++) if (scanf("%f", &v[i]) != 1) return 1;
                  qg_param_record(r, v); put(r, QG_STORE_PARAM_SIZE); break;
        case 'Q': get(r, QG_STORE_PARAM_SIZE);
                  if (qg_param_record_read(r, v)) { printf("ok"); for (i = 0; i < QG_PW_STORED; i++) printf(" %.9g", (double)v[i]); printf("\n"); }
                  else printf("no\n");
                  break;
        default: return 1;
        }
    }
    return 0;
}
"""


def level_bytes(off, fs=0, magic=0x51, version=1) -> bytes:
    body = bytes([magic, version, fs]) + struct.pack("<3h", *off)
    return body + bytes([crc8(body)])


def param_bytes(values, layout=LAYOUT) -> bytes:
    body = bytes([0x50, 1, layout]) + struct.pack(f"<{len(values)}f", *values)
    return body + bytes([crc8(body)])


@pytest.fixture(scope="module", params=[0, 2])
def rec(request, tmp_path_factory):
    """(the built program, its accelerometer full-scale code)"""
    out = tmp_path_factory.mktemp(f"record{request.param}") / "record"
    (out.parent / "qg_mav_gen.h").write_text(f"#define QG_PW_STORED {N_STORED}\n#define QG_PARAM_LAYOUT 0x{LAYOUT:02X}\n")
    return build(out, ["qg_record.c"], MAIN, {"QG_MPU_ACCEL_FS": str(request.param)}), request.param


def ask(rec, lines: list[str]) -> list[str]:
    return run(rec[0], "".join(f"{line}\n" for line in lines)).splitlines()


def test_crc8_is_the_catalogues():
    assert crc8(b"123456789") == 0xF4


def test_level_record_is_the_documented_layout(rec):
    offs = [(0, 0, 0), (12, -34, 255), (-256, 1, -1), (300, -300, 77)]
    got = ask(rec, [f"L {x} {y} {z}" for x, y, z in offs])
    assert got == [level_bytes(o, rec[1]).hex() for o in offs]


def test_valid_level_records_are_taken_back(rec):
    limit = 2048 >> rec[1]                      # 1/8 g in counts at that full scale (16384 counts/g at 2 g)
    offs = [(12, -34, 255), (limit, -limit, 0)]
    got = ask(rec, [f"R {level_bytes(o, rec[1]).hex()}" for o in offs])
    assert got == [f"ok {x} {y} {z}" for x, y, z in offs]


def test_every_single_bit_error_is_refused(rec):
    good = level_bytes((12, -34, 255), rec[1])
    bad = [bytes(b ^ (1 << k) if i == n else b for i, b in enumerate(good)) for n in range(len(good)) for k in range(8)]
    assert ask(rec, [f"R {r.hex()}" for r in bad]) == ["no 7 7 7"] * len(bad)   # offsets untouched


def test_records_of_another_kind_are_refused_even_with_a_good_crc(rec):
    limit = 2048 >> rec[1]
    records = [b"\xff" * 10,                                       # a new chip
               level_bytes((1, 2, 3), rec[1], magic=0x50),
               level_bytes((1, 2, 3), rec[1], version=2),
               level_bytes((1, 2, 3), (rec[1] + 1) % 4),           # measured at another full scale
               level_bytes((limit + 1, 0, 0), rec[1]),             # beyond 1/8 g: a tilted rig
               level_bytes((0, 0, -limit - 1), rec[1])]
    assert ask(rec, [f"R {r.hex()}" for r in records]) == ["no 7 7 7"] * len(records)


def test_parameter_record_is_the_documented_layout_and_read_back(rec):
    values = [0.5, -1.25, 3.0e-4]
    want = param_bytes(values)
    assert ask(rec, ["P " + " ".join(repr(v) for v in values)]) == [want.hex()]
    got = ask(rec, [f"Q {want.hex()}"])[0].split()
    assert got[0] == "ok" and [struct.pack("<f", float(v)) for v in got[1:]] == [struct.pack("<f", v) for v in values]


def test_a_parameter_record_of_another_table_or_corrupt_is_refused(rec):
    values = [0.5, -1.25, 3.0e-4]
    corrupt = bytearray(param_bytes(values))
    corrupt[5] ^= 0x10
    assert ask(rec, [f"Q {param_bytes(values, LAYOUT ^ 1).hex()}", f"Q {bytes(corrupt).hex()}"]) == ["no", "no"]
