"""Fixed-point back end: Q formats per vector element, both step functions, converters, report.

Vector formats: inputs from the declared envelope, command and memory from what the two
functions can produce (memory's format must hold both the envelope and memory_next). The two
functions share the command/memory formats and the tables.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadgen.errors import EmitError

from quadgen.codegen.emit import api
from quadgen.codegen.emit.fixed.allocation import MIN_GAIN, cheapest
from quadgen.codegen.emit.fixed.cost import estimate
from quadgen.codegen.emit.cnames import int_literal
from quadgen.codegen.emit.envelope import difference_ranges, input_ranges, output_full_scale
from quadgen.codegen.emit.fixed.ops import SHORT_READERS, TOP_LEVEL, FixedEmitter, TableBank
from quadgen.codegen.emit.fixed.luts import check_table
from quadgen.codegen.emit.fixed.qformat import frac_bits, shift
from quadgen.codegen.emit.fixed.stmt import Assign, Elem, Lit, Name, Stmt, assigned, c_expr, c_lines, nodes, stmt_nodes
from quadgen.codegen.emit.render import render
from quadgen.codegen.emit.rewrite import reciprocal_fusions, table_fusions
from quadgen.codegen.emit.walk import Const, Input, Op, Output, Program
from quadgen.codegen.sim.scenarios import make_scenario

FLOAT_OUT_REL = 2.0 ** -23  # int32 -> float conversion of an output (relative)
UPGRADE_SHARE = 0.1          # ... of the products whose own truncation is at least this share of their error
BUDGET = 0.005               # raise multiply precision until every bound is below this share of full scale
DOWNGRADE_SLACK = 0.02       # ... and lower it again where an output's bound grows by at most this share
PORTS = {"step": ["state", "reference", "memory"], "attitude": ["state", "attitude_reference", "memory"]}
HORIZON = "seed"             # an integrator's error per step, summed over this scenario's steps, stays within
                             # BUDGET of its full scale (see _limits)
TABLE_FLASH = 40 * 1024      # bytes of the law's tables: lpm reads only the first 64 KB of flash, shared with
                             # the vectors, the estimator's tables (~16 KB) and other PROGMEM


@dataclass
class FixedLaw:
    """The analysis result the tests and the report use."""
    fracs: dict[str, list[int]]
    bounds: dict[str, np.ndarray]        # "step"/"attitude": error bound per (command ++ memory_next)
    full_scale: np.ndarray               # command ++ memory full scale
    limits: dict[str, np.ndarray]        # "step"/"attitude": the bound each output was held to (_limits)
    integrators: dict[str, dict[int, tuple[float, float]]]  # "step"/"attitude": {memory element: increment range}
    report: str


def _q(frac: int) -> str:
    return f"Q{31 - frac}.{frac}"


def _g(v: float) -> str:
    return f"{v:.4g}"


def _emit(law, prog: Program, ports: list[str], rng: dict, fracs: dict, bank: TableBank,
          levels: dict[int, int], narrow: frozenset[int] = frozenset()) -> FixedEmitter:
    """One function at the given formats, multiply levels and int16 signals (its outputs never
    alias its inputs)."""
    return FixedEmitter(prog, [rng[n] for n in ports], [fracs[n] for n in ports], bank, levels,
                        _diffs(law, ports), direct_inputs=True, input_raws=_input_raws(ports, rng, fracs),
                        input_errors=_memory_errors(law, ports), narrow=narrow).run()


def _memory_errors(law, ports: list[str]) -> dict[tuple[int, int], float]:
    """The error the memory's writer (the law's own step: memory_next within BUDGET of its full
    scale) may leave in each memory element, for FixedEmitter's choice of a root's table."""
    memory = output_full_scale(law)[1]
    return {(ports.index("memory"), i): BUDGET * fs for i, fs in enumerate(memory)}


def _input_raws(ports: list[str], rng: dict, fracs: dict) -> dict[tuple[int, int], tuple[int, int]]:
    """Proven raw bounds of the inputs whose writers clamp them (the memory is the law's own output:
    none). Both writers clamp at the float32 bound b32 = float32(b) 2^f: the converters round it
    (within 1/2 LSB), the firmware's estimator (qg_estimator_to_state, the angles) truncates it at
    its own format and re-shifts (within 1 LSB, floor); b32 may lie tens of LSBs beyond round(b 2^f)."""
    out = {}
    for port, vec in enumerate(ports):
        if vec == api.MEMORY.key:
            continue
        lo, hi = rng[vec]
        for elem, f in enumerate(fracs[vec]):
            lo32, hi32 = (float(np.float32(b * 2.0 ** f)) for b in (lo[elem], hi[elem]))
            out[(port, elem)] = (math.floor(lo32) - 1, math.ceil(hi32) + 1)
    return out


def _store(em: FixedEmitter, port: int, size: int, fracs: list[int], target: str) -> tuple[list[Assign], list[float]]:
    stores, errs = [], []
    for elem in range(size):
        sig = em.outputs.get((port, elem))
        if sig is None or sig.const is not None:
            value = 0.0 if sig is None else sig.const
            raw = int(round(value * 2.0 ** fracs[elem]))
            stores.append(Assign(Elem(target, elem), Lit(raw, 32)))
            errs.append(abs(value - raw * 2.0 ** -fracs[elem]))
            continue
        expr, t = shift(sig.name, sig.frac, fracs[elem])
        stores.append(Assign(Elem(target, elem), expr))
        errs.append(sig.err + t + FLOAT_OUT_REL * (sig.mag + sig.err))
    return stores, errs


# The functions that update the memory in place, with restrict pointers (the callers' vectors are
# distinct objects): no copy of the memory at the end, no spill of its new values until then.
# Measured (simavr): attitude steps -123 / -207 / -18 cycles (backstepping / fl-lqi / smc); the
# full steps +263 / +179 / +21 (+68 / +100 / +24 without restrict): there gcc's freedom to keep
# inputs in registers across the stores costs more spills than the copy, so it keeps `next`.
MEMORY_IN_PLACE = {"qg_eval_attitude"}


def _unchanged(store: Assign) -> bool:
    """A memory element stored as it was read (in2[k] = in2[k];): nothing to do in place."""
    return store.dest == store.expr


def _early_stores(stmts: list[Stmt], stores: list[Assign]) -> list[Stmt]:
    """Each output store right after the last statement assigning a name it reads, and a store
    into the memory (updated in place) also after the last statement reading that element: the
    value leaves the registers there instead of being kept, or spilled to the stack, until the end
    (measured: 2-4 % fewer cycles per step on the AVR)."""
    last: dict[str | Elem, int] = {}
    for i, st in enumerate(stmts):
        for name in assigned(st):
            last[name] = i
        for n in stmt_nodes(st):
            if isinstance(n, Elem) and n.array == "in2":
                last[n] = i
    after: dict[int, list[Assign]] = {}
    for st in stores:
        reads = [n.id for n in nodes(st.expr) if isinstance(n, Name) and n.id in last]
        reads += [st.dest] if st.dest in last else []
        at = max((last[n] for n in reads), default=-1)
        after.setdefault(at, []).append(st)
    out: list[Stmt] = []
    for i, st in enumerate(stmts):
        out.append(st)
        out.extend(after.get(i, []))
    return out + after.get(-1, [])  # copies of inputs: last


def _fan_in(prog: Program) -> dict[tuple[int, int], set[int]]:
    """{(port, elem): every value the output depends on}."""
    deps: dict[int, set[int]] = {}
    out = {}
    for ins in prog.body:
        if isinstance(ins, Op):
            deps[ins.out] = {ins.out}.union(*(deps.get(a, {a}) for a in ins.args))
        elif isinstance(ins, Output):
            out[(ins.port, ins.elem)] = deps.get(ins.arg, {ins.arg})
    return out


def table_lines(tables) -> list[str]:
    """(name, luts.Table) pairs as C: int32 entries in flash (QG_ROM), 8 a line, with their range and bound."""
    lines = []
    for n, t in tables:
        lines.append(f"/* {t.func} on [{_g(t.lo)}, {_g(t.hi)}], {t.cells} cells, entries at frac {t.frac}, "
                     f"error <= {_g(t.method_error)} */")
        lines.append(f"static const int32_t {n}[{len(t.entries)}] QG_ROM = {{")
        for k in range(0, len(t.entries), 8):
            lines.append("    " + ", ".join(int_literal(e, 32) for e in t.entries[k:k + 8]) + ",")
        lines.append("};")
    return lines


def integrators(prog: Program, ports: list[str]) -> dict[int, int]:
    """{memory element i: the value of its increment} for the memory_next elements the function
    computes as memory[i] + increment (or - increment), through clamps to constants: the elements
    whose error is summed step after step."""
    defs = {ins.out: ins for ins in prog.body if isinstance(ins, (Input, Op, Const))}
    port = ports.index(api.MEMORY.key)
    out = {}
    for ins in prog.body:
        if not (isinstance(ins, Output) and ins.port == 1):
            continue
        v = ins.arg
        while isinstance(d := defs.get(v), Op) and (d.op == "assign" or d.op in ("fmin", "fmax") and any(
                isinstance(defs.get(a), Const) for a in d.args)):
            v = next(a for a in d.args if not isinstance(defs.get(a), Const))
        d = defs.get(v)
        if isinstance(d, Op) and d.op in ("add", "sub"):
            own = [j for j, a in enumerate(d.args)
                   if isinstance(defs.get(a), Input) and (defs[a].port, defs[a].elem) == (port, ins.elem)]
            if own and (d.op == "add" or own == [0]):
                out[ins.elem] = d.args[1 - own[0]]
    return out


def horizon_steps(law) -> int:
    """The control steps of the HORIZON scenario at the law's rate."""
    return max(1, round(make_scenario(HORIZON).duration / law.dt))


def _limits(law, progs: dict[str, Program], full_scale: np.ndarray) -> dict[str, np.ndarray]:
    """Each function's allowed bound per output (command ++ memory_next): BUDGET of its full scale,
    except for an integrator (`integrators`): its error is added again at every step (a truncation
    floors the same way each time), so its bound per step is BUDGET of the full scale shared among
    the HORIZON scenario's steps (the 0.5 % of a +-2 integrator over 60,000 steps at 1 kHz:
    1.7e-7 a step), plus the int32 -> float conversion the stated bound carries (the firmware keeps
    the memory as integers between steps: not summed)."""
    steps = horizon_steps(law)
    out = {}
    for key, prog in progs.items():
        lim = BUDGET * full_scale.copy()
        for elem in integrators(prog, PORTS[key]):
            i = api.COMMAND.size + elem
            per_step = BUDGET * full_scale[i] / steps
            lim[i] = per_step + FLOAT_OUT_REL * (full_scale[i] + per_step)
        out[key] = lim
    return out


def analyse(law, step: Program, attitude: Program):
    """Formats, precision levels and bounds: start with 16x16 products everywhere, raise the
    precision of the products feeding any output whose bound exceeds its limit (_limits: BUDGET of
    its full scale, an integrator's per step), lower again what is not needed (greedy), then solve
    for the cheapest allocation (_cheapest)."""
    rng = input_ranges(law)
    fracs = {k: [frac_bits(max(abs(a), abs(b))) for a, b in zip(*rng[k])] for k in rng}
    ports = PORTS
    progs = {"step": step, "attitude": attitude}
    fans = {k: _fan_in(p) for k, p in progs.items()}
    full_scale = np.concatenate(output_full_scale(law))
    limits = _limits(law, progs, full_scale)
    levels: dict[str, dict[int, int]] = {"step": {}, "attitude": {}}
    thresholds = [0.5, 0.25, UPGRADE_SHARE]
    for _ in range(24):
        for _ in range(4):  # memory format: until the envelope and memory_next both fit
            bank = TableBank()
            ems = {k: _emit(law, p, ports[k], rng, fracs, bank, levels[k]) for k, p in progs.items()}
            memory = [min(fracs["memory"][i], _need(ems, 1, i), _natural(ems, 1, i)) for i in range(api.MEMORY.size)]
            if memory == fracs["memory"]:
                break
            fracs["memory"] = memory
        fracs["command"] = [min(_need(ems, 0, i), _natural(ems, 0, i)) for i in range(api.COMMAND.size)]
        changed = False
        for key, em in ems.items():
            _, uerr = _store(em, 0, api.COMMAND.size, fracs["command"], "out0")
            _, merr = _store(em, 1, api.MEMORY.size, fracs["memory"], "out1")
            for i, bound in enumerate(uerr + merr):
                if bound <= limits[key][i] and not em.failures:
                    continue
                port, elem = (0, i) if i < api.COMMAND.size else (1, i - api.COMMAND.size)
                for v in fans[key].get((port, elem), ()):
                    if levels[key].get(v, 0) < TOP_LEVEL and em.share.get(v, 0.0) > thresholds[0]:
                        levels[key][v] = levels[key].get(v, 0) + 1
                        changed = True
        if not changed:
            if len(thresholds) == 1:
                break
            thresholds.pop(0)  # the dominant truncations are fixed: now the smaller ones
    for em in ems.values():
        if em.failures:
            raise EmitError(f"fixed point: {em.failures[0]} even with 32 x 32 products")
    if _downgrade(law, progs, ports, rng, fracs, levels, bank, ems, limits):
        bank = TableBank()
        ems = {k: _emit(law, p, ports[k], rng, fracs, bank, levels[k]) for k, p in progs.items()}
    narrows = {k: frozenset() for k in progs}
    if _cheapest(law, progs, ports, rng, fracs, levels, narrows, bank, ems, limits):
        bank = TableBank()
        ems = {k: _emit(law, p, ports[k], rng, fracs, bank, levels[k], narrows[k]) for k, p in progs.items()}
    return rng, fracs, bank, ems


def _short_savings(prog: Program, levels: dict[int, int], emitted) -> dict[int, int]:
    """{value: estimated cycles it saves as an int16 signal, with every other candidate int16 too}
    for the values that may be: not an output, and read only by instructions that take an int16
    operand as it is (SHORT_READERS; a table, root or reciprocal would widen it again).
    `emitted`: _cheapest's (levels, int16 values) -> (bounds, ok, estimate)."""
    readers: dict[int, set[str]] = {}
    for ins in prog.body:
        if isinstance(ins, Op):
            for arg in ins.args:
                readers.setdefault(arg, set()).add(ins.op)
        elif isinstance(ins, Output):
            readers.setdefault(ins.arg, set()).add("output")
    candidates = frozenset(ins.out for ins in prog.body if isinstance(ins, Op) and ins.op in SHORT_READERS
                           and readers.get(ins.out) and readers[ins.out] <= SHORT_READERS)
    every = emitted(levels, candidates)[2]
    savings = {v: emitted(levels, candidates - {v})[2] - every for v in sorted(candidates)}
    return {v: c for v, c in savings.items() if c > 0}


def _cheapest(law, progs, ports, rng, fracs, levels, narrows, bank, ems, limits) -> bool:
    """Replace each function's greedy levels by the cheapest allocation (allocation.cheapest: the
    levels and the int16 signals, `narrows`) that keeps every output under its limit (_limits),
    or under its greedy bound if that was above, and in its format."""
    changed = False
    for key, prog in progs.items():
        seen: dict = {}  # the same allocation is asked for again (settling, comparisons): emitted once

        def emitted(lv, narrow, prog=prog, key=key, seen=seen):
            k = (tuple(sorted(lv.items())), narrow)
            if k not in seen:
                em, bounds, ok = _trial(law, prog, ports[key], rng, fracs, bank, lv, narrow)
                seen[k] = (bounds, ok, estimate(em.stmts))
            return seen[k]
        ref, _ = _bounds_and_fit(ems[key], fracs)
        allow = np.maximum(limits[key], ref)
        products = sorted(ems[key].share)
        none: frozenset[int] = frozenset()
        best = cheapest(levels[key], products, emitted, allow) or (levels[key], none)
        # the integer programme is linearised at its start: solved again from every product at
        # 32 x 32 (the most precise start), its result replaces the first one only if it is cheaper
        # by more than the estimate's noise (fl-lqi's step: no result from the greedy levels, 5,131
        # -> 4,609 estimated cycles from the top)
        top = cheapest({v: TOP_LEVEL for v in products}, products, emitted, allow)
        if top is not None and emitted(*top)[2] <= emitted(*best)[2] - MIN_GAIN:
            best = top
        # then int16 signals, from the cheapest int32 allocation (whose levels may rise to make room)
        savings = _short_savings(prog, best[0], emitted)
        short = cheapest(best[0], products, emitted, allow, savings) if savings else None
        if short is not None and emitted(*short)[2] <= emitted(*best)[2] - MIN_GAIN:
            best = short
        if best != (levels[key], none):
            levels[key], narrows[key] = best
            changed = True
    return changed


def _trial(law, prog, ports, rng, fracs, bank, levels, narrow: frozenset[int] = frozenset()) -> tuple[FixedEmitter, np.ndarray, bool]:
    """One function emitted at trial levels (on a copy of the bank: a trial adds no table to it):
    the emitter, its bounds, and whether it emitted without failure and every output fits."""
    tables = TableBank(dict(bank.tables))
    em = _emit(law, prog, ports, rng, fracs, tables, levels, narrow)
    bounds, fit = _bounds_and_fit(em, fracs)
    # int16 signals must not move a table read to another format (a new table: flash)
    same_tables = not narrow or tables.tables.keys() <= bank.tables.keys()
    return em, bounds, fit and not em.failures and same_tables


def _bounds_and_fit(em: FixedEmitter, fracs: dict) -> tuple[np.ndarray, bool]:
    """Stated bounds of (command ++ memory_next), and whether every output still fits its format."""
    _, uerr = _store(em, 0, api.COMMAND.size, fracs["command"], "out0")
    _, merr = _store(em, 1, api.MEMORY.size, fracs["memory"], "out1")
    fit = all(FixedEmitter.out_frac(s.mag, s.err) >= fracs["command" if port == 0 else "memory"][elem]
              for (port, elem), s in em.outputs.items() if s.const is None)
    return np.array(uerr + merr), fit


def _downgrade(law, progs, ports, rng, fracs, levels, bank, ems, limits) -> bool:
    """The upgrade loop raises whole fan-ins, also of outputs whose bound is dominated by other
    errors (it cannot get them under their limit). Take every raised product back down one level at
    a time where that keeps each output under its limit (_limits) or, if it was above, within
    DOWNGRADE_SLACK of its bound with all the upgrades, and every output in its format."""
    changed = False
    for key, prog in progs.items():
        ref, _ = _bounds_and_fit(ems[key], fracs)
        allow = np.maximum(limits[key], ref * (1.0 + DOWNGRADE_SLACK))
        best = levels[key]
        # greedy in program order and in reverse (which products go first matters): keep the
        # result with fewer 16 x 16 products (each level is one)
        for order in (sorted(levels[key]), sorted(levels[key], reverse=True)):
            lv = dict(levels[key])
            for v in order:
                while lv.get(v, 0) > 0:
                    trial = dict(lv)
                    trial[v] -= 1
                    _, bounds, ok = _trial(law, prog, ports[key], rng, fracs, bank, trial)
                    if not ok or np.any(bounds > allow):
                        break
                    lv = trial
            if sum(lv.values()) < sum(best.values()):
                best = lv
        if best is not levels[key]:
            levels[key] = best
            changed = True
    return changed


def _diffs(law, ports: list[str]) -> dict[tuple, float]:
    out = {}
    for (va, ia, vb, ib), bound in difference_ranges(law).items():
        if va in ports and vb in ports:
            out[((ports.index(va), ia), (ports.index(vb), ib))] = bound
    return out


def _computed(ems: dict, port: int, elem: int) -> list:
    """The signals the functions compute an output as (constant outputs left out)."""
    return [s for em in ems.values() if (s := em.outputs.get((port, elem))) is not None and s.const is None]


def _need(ems: dict, port: int, elem: int) -> int:
    return min((FixedEmitter.out_frac(s.mag, s.err) for s in _computed(ems, port, elem)), default=30)


def _natural(ems: dict, port: int, elem: int) -> int:
    """The coarsest format the functions compute an output at: storing it finer is a left shift
    that adds no information."""
    return min((s.frac for s in _computed(ems, port, elem)), default=30)


def _key(v: np.float32) -> int:
    """The order key of a float's bits the generated qg_from_float compares (sign-magnitude as int32)."""
    bits = int(np.array(v, dtype=np.float32).view(np.uint32))
    return -(bits & 0x7FFFFFFF) if bits >> 31 else bits


def _from_float_args(lo: float, hi: float, f: int, what: str) -> str:
    """qg_from_float's constant arguments of one element: exactly the float converter
    (int32_t)(s + (s >= 0 ? 0.5f : -0.5f)) of s = v * 2^f clamped to [lo, hi] * 2^f in float32."""
    if not -96 <= f <= 95:
        raise EmitError(f"{what}: {f} fraction bits are outside the float converters' range [-96, 95]")
    args = [str(f)]
    ends = []
    for b in (lo, hi):
        b32 = np.float32(b * 2.0 ** f)                      # the bound the float converter compared with
        bv = np.float32(float(b32) * 2.0 ** -f)             # ... at v's scale: exact for a normal result
        if float(bv) * 2.0 ** f != float(b32) or (b32 != 0 and abs(float(bv)) < 2.0 ** -126):
            raise EmitError(f"{what}: bound {b!r} * 2^{-f} is not exact in float32")
        if abs(float(b32)) >= 2.0 ** 31 - 256:
            raise EmitError(f"{what}: bound {b!r} at 2^{f} does not fit int32")
        rounded = np.float32(b32 + np.float32(0.5 if b32 >= 0 else -0.5))
        args.append(int_literal(_key(bv), 32))
        ends.append(int_literal(int(np.trunc(rounded)), 32))
    return ", ".join(args + ends)


def _converters(rng: dict, fracs: dict) -> list[dict]:
    convs = []
    for vec, name, arg in ((api.STATE, "qg_state", "x"), (api.REFERENCE, "qg_reference", "r"),
                           (api.ATTITUDE_REFERENCE, "qg_attitude_reference", "a"),
                           (api.MEMORY, "qg_memory", "mem")):
        lo, hi = rng[vec.key]
        calls = [f"qg_from_float({{}}, {_from_float_args(lo[i], hi[i], f, f'{vec.key}[{i}]')})"
                 for i, f in enumerate(fracs[vec.key])]
        whole = ([f"{arg}->v[{i}] = {c.format(f'v[{i}]')};" for i, c in enumerate(calls)] if vec is api.MEMORY else
                 ["uint8_t i;", f"for (i = 0; i < {vec.macro}; ++i) {{", f"    {name}_elem_from_float({arg}, i, v[i]);", "}"])
        convs.append({"ret": "void", "name": f"{name}_from_float", "params": f"{vec.struct} *{arg}, const float v[{vec.macro}]",
                      "body": whole})
        if vec is not api.MEMORY:
            convs.append({"ret": "void", "name": f"{name}_elem_from_float",
                          "params": f"{vec.struct} *{arg}, uint8_t i, float v",
                          "body": ["switch (i) {"]
                          + [f"case {i}: {arg}->v[{i}] = {c.format('v')}; break;" for i, c in enumerate(calls)]
                          + ["default: break;", "}"]})
    for vec, name, arg in ((api.COMMAND, "qg_command", "out"), (api.MEMORY, "qg_memory", "mem")):
        for f in fracs[vec.key]:
            if not -96 <= f <= 95:
                raise EmitError(f"{vec.key}: {f} fraction bits are outside the float converters' range [-96, 95]")
        body = ([f"v[{i}] = qg_to_float({arg}->v[{i}], {f});" for i, f in enumerate(fracs[vec.key])] if vec is api.MEMORY
                else ["uint8_t i;", f"for (i = 0; i < {vec.macro}; ++i) {{", f"    v[i] = {name}_elem_to_float({arg}, i);", "}"])
        convs.append({"ret": "void", "name": f"{name}_to_float", "params": f"const {vec.struct} *{arg}, float v[{vec.macro}]",
                      "body": body})
        if vec is api.COMMAND:
            convs.append({"ret": "float", "name": f"{name}_elem_to_float", "params": f"const {vec.struct} *{arg}, uint8_t i",
                          "body": ["switch (i) {"]
                          + [f"case {i}: return qg_to_float({arg}->v[{i}], {f});" for i, f in enumerate(fracs[vec.key])]
                          + ["default: return 0.0f;", "}"]})
    return convs


def fixed_programs(law, step: Program, attitude: Program) -> tuple[Program, Program]:
    """The two Programs as this back end emits them: rewrite.table_fusions, then
    rewrite.reciprocal_fusions over the declared input ranges."""
    rng = input_ranges(law)
    return tuple(reciprocal_fusions(table_fusions(p), [rng[n] for n in PORTS[key]])
                 for key, p in (("step", step), ("attitude", attitude)))


RUNTIME = Path(__file__).parent / "runtime"


def runtime_file(name: str) -> str:
    """A file of the fixed-point runtime (static C, copied verbatim into what quadgen writes)."""
    return (RUNTIME / name).read_text()


def runtime_lines() -> list[str]:
    """The converters' integer runtime (float bits <-> raw, the clamp flags), copied verbatim from
    runtime/qg_convert.inc after the tables in every fixed-point C file (a law's or `quadgen emit`'s)."""
    return [""] + runtime_file("qg_convert.inc").rstrip("\n").split("\n")


def context(law, step: Program, attitude: Program, banner: str) -> dict:
    step, attitude = fixed_programs(law, step, attitude)
    rng, fracs, bank, ems = analyse(law, step, attitude)
    functions, bounds = [], {}
    for key, cname in (("step", "qg_eval_step"), ("attitude", "qg_eval_attitude")):
        em = ems[key]
        in_place = cname in MEMORY_IN_PLACE
        ucode, uerr = _store(em, 0, api.COMMAND.size, fracs["command"], "out0")
        mcode, merr = _store(em, 1, api.MEMORY.size, fracs["memory"], "in2" if in_place else "out1")
        bounds[key] = np.array(uerr + merr)
        prog = step if key == "step" else attitude
        params = (["const int32_t *restrict in0", "const int32_t *restrict in1", "int32_t *restrict in2",
                   "int32_t *restrict out0"] if in_place else
                  ["const int32_t *in0", "const int32_t *in1", "const int32_t *in2", "int32_t *out0", "int32_t *out1"])
        functions.append({
            "name": cname, "params": params,
            "doc": f"{prog.name}: integer only, {len(em.stmts)} statements"
                   + ("; the memory in2 updated in place, each element after its last read" if in_place else ""),
            "body": c_lines(_early_stores(em.stmts, ucode + [m for m in mcode if not _unchanged(m)]))})
    full_scale = np.concatenate(output_full_scale(law))
    tables = [{"name": n, "func": t.func, "lo": _g(t.lo), "hi": _g(t.hi), "cells": t.cells, "frac": t.frac,
               "bound": _g(t.method_error), "measured": _g(check_table(t))} for n, t in bank.unique()]
    names = [*law.command_names, *(f"{m}_next" for m in law.memory_names)]
    limits = _limits(law, {"step": step, "attitude": attitude}, full_scale)
    steps = horizon_steps(law)
    integ: dict[str, dict[int, tuple[float, float]]] = {}
    integ_rows = []
    for key, prog in (("step", step), ("attitude", attitude)):
        integ[key] = {}
        for elem, v in sorted(integrators(prog, PORTS[key]).items()):
            inc = ems[key].sig.get(v)
            lo, hi = (inc.lo, inc.hi) if inc is not None else (0.0, 0.0)
            integ[key][elem] = (lo, hi)
            i = api.COMMAND.size + elem
            out = ems[key].outputs[(1, elem)]
            integer = bounds[key][i] - FLOAT_OUT_REL * (out.mag + out.err)  # what the firmware sums
            integ_rows.append({"fn": prog.name, "name": names[i], "lo": _g(lo), "hi": _g(hi),
                               "limit": _g(limits[key][i]), "err": _g(bounds[key][i]),
                               "summed": f"{100 * integer * steps / full_scale[i]:.3g} %"})
    outputs, signals = [], []
    for key, prog in (("step", step), ("attitude", attitude)):
        em = ems[key]
        for i, nm in enumerate(names):
            port, elem = (0, i) if i < api.COMMAND.size else (1, i - api.COMMAND.size)
            s = em.outputs.get((port, elem))
            f = fracs["command" if port == 0 else "memory"][elem]
            outputs.append({"fn": prog.name, "name": nm, "lo": _g(s.lo if s else 0.0), "hi": _g(s.hi if s else 0.0),
                            "q": _q(f), "err": _g(bounds[key][i]), "fs": _g(full_scale[i]),
                            "share": f"{100 * bounds[key][i] / full_scale[i]:.4f} %"})
        for s in em.sig.values():
            if s.const is None:
                signals.append({"fn": prog.name, "name": c_expr(s.name), "op": s.op, "lo": _g(s.lo), "hi": _g(s.hi),
                                "q": _q(s.frac), "err": _g(s.err)})
    report = render("qg_fixed_report.md.j2", banner=banner, law=law.name, tables=tables, outputs=outputs,
                    signals=signals, budget=f"{100 * BUDGET:g} %", integrators=integ_rows, horizon=HORIZON,
                    steps=f"{steps:,}")
    table_bytes = sum(4 * len(t.entries) for _, t in bank.unique())
    if table_bytes > TABLE_FLASH:
        raise EmitError(f"fixed point: the tables take {table_bytes} bytes of flash, more than the {TABLE_FLASH} "
                        "that lpm reaches beside the vectors and other PROGMEM")
    preamble = table_lines(bank.unique()) + runtime_lines()
    valid = ["(void)out;", "return !qg_last_clamped;"]
    fixed_h = runtime_file("qg_fixed.h")
    ctypes = {v.key: "int32_t" for v in api.VECTORS}
    return {"functions": functions, "converters": _converters(rng, fracs), "valid_body": valid,
            "memory_in_place": sorted(MEMORY_IN_PLACE),
            "preamble": preamble, "step_epilogue": ["qg_last_clamped = qg_clamped;", "qg_clamped = 0;"],
            "ctypes": ctypes, "frac_bits": {k: v for k, v in fracs.items()},
            "extra_files": {"qg_fixed.h": fixed_h, "qg_fixed_report.md": report},
            "analysis": FixedLaw(fracs, bounds, full_scale, limits, integ, report)}

