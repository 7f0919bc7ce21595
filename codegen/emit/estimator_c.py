"""The estimator's C (qg_est_gen.h, qg_est_gen.c) in the law's numeric back end.

The three CasADi Functions of codegen/model/estimator.py go through the law's back ends unchanged:
cfloat for a float law, fixed_ops.FixedEmitter (used as a library) for a fixed-point law, with
input formats from the declared ranges. Outputs that feed the estimator's own state are stored
in the format of the input they feed (propagate -> propagate, accel_angles -> blend -> propagate),
so the firmware moves raws around without shifts; the Euler rates keep their own format and the
firmware shifts them once into the law's. Every output's error bound (for inputs inside the
declared ranges) is stated in the header.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from quadgen.codegen.model.estimator import MAX_TICKS, Estimator, build_estimator
from quadgen.errors import EmitError

from quadgen.codegen.emit import cfloat
from quadgen.codegen.emit.fixed.backend import table_lines
from quadgen.codegen.emit.cnames import float_literal
from quadgen.codegen.emit.fixed.ops import LUT_TARGET, TOP_LEVEL, FixedEmitter, TableBank
from quadgen.codegen.emit.fixed.luts import Table, make_table
from quadgen.codegen.emit.fixed.qformat import frac_bits, shift
from quadgen.codegen.emit.fixed.stmt import Assign, Elem, c_lines
from quadgen.codegen.emit.render import render
from quadgen.codegen.emit.rewrite import strength_reduce
from quadgen.codegen.emit.walk import Op, walk

FUNCTIONS = ("propagate", "accel_angles", "blend")
# Error budgets per output port: the multiply precision is raised until every bound is below its
# budget. A rate: half a gyro count (as an Euler rate at the largest pitch). An angle step: that rate error over the longest step, plus
# 1e-6 rad (a bias of that a tick at 1 kHz, held by the correction with tau 0.5 s, is 0.03 deg).
# Accelerometer angles: far below the accelerometer's noise (0.003 rad at 0.03 m/s^2).
def budgets(est: Estimator) -> dict[str, tuple[float, ...]]:
    rate = est.gyro_scale / 2 / math.cos(est.angle_max)   # a count's worth of Euler rate grows with sec(theta)
    step = rate * MAX_TICKS * est.dt + 1e-6
    return {"propagate": (step, rate), "accel_angles": (1e-4,), "blend": (1e-6,)}


PRODUCTS = ("mul", "div", "sq")


@dataclass
class FixedEstimator:
    in_fracs: dict[str, list[list[int]]]
    out_fracs: dict[str, list[list[int]]]
    bounds: dict[str, list[np.ndarray]]     # per function, per output port: error bound per element
    level: int                               # multiply precision used (0: 16x16, 1: 32x16, 2: 24x24, 3: 32x32)
    functions: list[dict]
    tables: list[str]


# table targets over the law's (LUT_TARGET), see CoarseBank: the tick's sin, cos and 1/x as the law's
# (4 x looser puts the rates at 0.85 gyro count, above their budget), the background's 16 x
TICK_COARSE, BACKGROUND_COARSE = 1.0, 16.0


@dataclass
class CoarseBank(TableBank):
    """Tables looser than the law's by `scale` where the estimator's budgets allow it (the
    background's sqrt, 1/x, asin: 16 x, < 1e-4 rad in the angles): ~4 x less flash, and all
    PROGMEM tables of the firmware must sit in the low 64 kB that pgm_read reaches."""
    scale: float = 1.0
    prefix: str = "qg_lute"

    def get(self, func: str, lo: float, hi: float, in_frac: int, absolute: float | None = None) -> tuple[str, Table]:
        key = (func, lo, hi, in_frac, absolute)
        if key not in self.tables:
            target = LUT_TARGET * self.scale
            t = make_table(func, lo, hi, in_frac, absolute if absolute is not None else target)  # an emitter's own
            if absolute is None and t.method_error > target * t.fmax:
                t = make_table(func, lo, hi, in_frac, target * t.fmax)
            self.tables[key] = (f"{self.prefix}{len(self.tables)}_{func}", t)
        return self.tables[key]


class _Failed(Exception):
    """The fixed-point emitter could not bound an instruction at this precision."""


class _Refit(Exception):
    """An output did not fit the input format it feeds: that format was lowered, emit again."""


def _in_fracs(est: Estimator) -> dict[str, list[list[int]]]:
    return {k: [[frac_bits(max(abs(a), abs(b))) for a, b in zip(lo, hi)] for lo, hi in ports]
          for k, ports in est.ranges.items()}


def _targets(fr: dict) -> dict[str, list[list[int] | None]]:
    """Output formats fixed by the input they feed (None: the output's own format)."""
    return {"propagate": [fr["propagate"][1], None], "accel_angles": [fr["blend"][1]],
            "blend": [fr["propagate"][1][:2]]}


def _emit_fixed(est: Estimator, level: int, banks: list[TableBank], fr: dict) -> tuple[dict, dict, dict, dict]:
    """banks: [the tick's tables, the background's (accel_angles)]."""
    ems, outs, bounds, codes = {}, {}, {}, {}
    for key in FUNCTIONS:
        fn = getattr(est, key)
        prog = strength_reduce(walk(fn))
        levels = {ins.out: level for ins in prog.body if isinstance(ins, Op) and ins.op in PRODUCTS}
        rng = [(np.array(lo, float), np.array(hi, float)) for lo, hi in est.ranges[key]]
        em = FixedEmitter(prog, rng, fr[key], banks[key == "accel_angles"], levels).run()
        if em.failures:  # e.g. a denominator's bound reaching zero: a higher precision may do
            raise _Failed(f"estimator {key}: {em.failures[0]}")
        lines, fracs, errs = [], [], []
        for port, target in enumerate(_targets(fr)[key]):
            pf, pe = [], []
            for elem in range(fn.numel_out(port)):
                s = em.outputs[(port, elem)]
                own = FixedEmitter.out_frac(s.mag, s.err)
                f = own if target is None else target[elem]
                if own < f:  # e.g. yaw before its wrap: the input it feeds takes the output's format
                    target[elem] = own
                    raise _Refit()
                expr, t = shift(s.name, s.frac, f)
                lines.append(Assign(Elem(f"out{port}", elem), expr))
                pf.append(f)
                pe.append(s.err + t)
            fracs.append(pf)
            errs.append(np.array(pe))
        ems[key], outs[key], bounds[key], codes[key] = em, fracs, errs, c_lines(em.stmts + lines)
    return ems, outs, bounds, codes


def _attempt(est: Estimator, level: int, bg_scale: float, fr: dict):
    """One emission: (banks, outs, bounds, codes), or the reason it failed (str)."""
    for _ in range(8):
        try:
            banks = [CoarseBank(scale=TICK_COARSE, prefix="qg_lute"), CoarseBank(scale=bg_scale, prefix="qg_lutb")]
            return (banks, *_emit_fixed(est, level, banks, fr)[1:])
        except _Refit:
            continue
        except _Failed as exc:
            return str(exc)
    raise EmitError("estimator: the output formats do not settle (codegen/emit/estimator_c.py)")


def analyse_fixed(est: Estimator) -> FixedEstimator:
    """The cheapest multiply precision (one for all products) and the coarsest background tables
    that keep every bound in budgets()."""
    fr = _in_fracs(est)
    why = ""
    for bg_scale in (BACKGROUND_COARSE, TICK_COARSE):
        for level in range(TOP_LEVEL + 1):
            got = _attempt(est, level, bg_scale, fr)
            if isinstance(got, str):
                why = got
                continue
            banks, outs, bounds, codes = got
            over = [(float(b.max()) / budget, k, p, float(b.max()), budget) for k, bs in bounds.items()
                    for p, (b, budget) in enumerate(zip(bs, budgets(est)[k]))]
            worst = max(over)
            if worst[0] <= 1.0:
                break
            why = (f"estimator: {worst[1]} output {worst[2]} bound {worst[3]:.3g} above its budget {worst[4]:.3g} "
                   "even with 32 x 32 products (lower max_tilt_deg or the gyro full scale)")
        else:
            continue
        break
    else:
        raise EmitError(why)
    functions = [{"name": getattr(est, k).name(), "key": k, "ctype": "int32_t", "n_in": len(est.ranges[k]),
                  "n_out": getattr(est, k).n_out(), "body": codes[k]} for k in FUNCTIONS]
    tables = table_lines(nt for b in banks for nt in b.tables.values())
    return FixedEstimator(fr, outs, bounds, level, functions, tables)


SIN_CELLS = 256   # sin on [0, pi/2]: linear interpolation error <= (pi/2 / 256)^2 / 8 = 4.7e-6


def sin_table() -> list[str]:
    """The float back end's sin/cos of roll and pitch (|angle| <= angle_max < pi/2): a table, as
    avr-libc's sinf/cosf cost ~1,700 cycles each and the tick takes four."""
    return [float_literal(math.sin(math.pi / 2 * i / SIN_CELLS)) for i in range(SIN_CELLS + 1)] + ["1.0f"]


def _float_functions(est: Estimator) -> list[dict]:
    out = []
    for k in FUNCTIONS:
        fn = getattr(est, k)
        prog = strength_reduce(walk(fn))
        body = cfloat.statements(prog, [f"in{i}" for i in range(fn.n_in())], [f"out{i}" for i in range(fn.n_out())])
        if k == "propagate":  # its sin and cos take roll and pitch only, held within +-angle_max
            body = [re.sub(r"\b(sin|cos)f\(", r"qg_est_\1(", line) for line in body]
        out.append({"name": fn.name(), "key": k, "ctype": "float", "n_in": fn.n_in(), "n_out": fn.n_out(), "body": body})
    return out


def _macros(est: Estimator, law) -> list[tuple[str, str]]:
    lo, hi = est.gate
    env = law.config.envelope
    return [
        ("QG_EST_GYRO_FS", str(est.gyro_fs)),      # the MPU-6050 codes the scales were generated for
        ("QG_EST_ACCEL_FS", str(est.accel_fs)),
        ("QG_EST_ACC_DIV", f"{est.acc_div}u"),
        ("QG_EST_BLEND_K", float_literal(est.k)),   # the generated blend's weight per correction
        ("QG_EST_MAX_TICKS", f"{MAX_TICKS}u"),
        ("QG_EST_GATE_LO2", f"{int(lo * lo)}UL"),
        ("QG_EST_GATE_HI2", f"{int(hi * hi) + 1}UL"),
        ("QG_EST_AZ_MIN", f"{int(np.ceil(est.az_min))}"),
        *((f"QG_EST_ACC_OFFSET_{i}", str(c)) for i, c in enumerate(est.acc_offset)),
        ("QG_EST_GYRO_RAD_PER_COUNT", float_literal(est.gyro_scale)),
        ("QG_EST_ANGLE_MAX", float_literal(est.angle_max)),
        ("QG_EST_LAW_TILT", float_literal(float(law.envelope()["state"][1][6]))),
        ("QG_EST_LAW_YAW", float_literal(env["max_yaw"])),
        ("QG_EST_LAW_RATE", float_literal(env["max_rate"])),
    ]


def estimator_sources(law, numeric: str, banner: str) -> dict[str, str]:
    """{"qg_est_gen.h": ..., "qg_est_gen.c": ...} of a Law's estimator in `numeric`."""
    est = build_estimator(law.config, float(law.ctrl_rate))
    macros = _macros(est, law)
    formats, bound_lines, tables = [], [], []
    if numeric == "fixed":
        fx = analyse_fixed(est)
        functions, tables = fx.functions, fx.tables
        for k in FUNCTIONS:
            for port, fr in enumerate(fx.in_fracs[k]):
                formats += [(f"QG_EST_{k.upper()}_IN{port}_FRAC_{i}", str(f)) for i, f in enumerate(fr)]
            for port, fr in enumerate(fx.out_fracs[k]):
                formats += [(f"QG_EST_{k.upper()}_OUT{port}_FRAC_{i}", str(f)) for i, f in enumerate(fr)]
                bound_lines.append(f"{k} out{port}: |error| <= " + ", ".join(f"{b:.3g}" for b in fx.bounds[k][port]))
        bound_lines.append(f"(multiply precision level {fx.level}; inputs inside the declared ranges)")
    else:
        functions = _float_functions(est)
    ctx = {"banner": banner, "fixed": numeric == "fixed", "macros": macros, "formats": formats,
           "bounds": bound_lines, "functions": functions, "tables": tables, "sin_table": sin_table(),
           "sin_cells": SIN_CELLS}
    return {"qg_est_gen.h": render("qg_est_gen.h.j2", **ctx), "qg_est_gen.c": render("qg_est_gen.c.j2", **ctx)}
