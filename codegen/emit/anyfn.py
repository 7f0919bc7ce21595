"""`quadgen emit`: any CasADi SX Function and the ranges of its inputs -> float or fixed-point C.

The same back ends as a law's (walk, strength reduction, range analysis, fixed_ops), with the
law's API style: per input and output a struct `<prefix>_<name>_t` of its elements, converters
`<prefix>_<name>_from_float` / `<prefix>_<name>_to_float`, and `<prefix>_step(inputs..., outputs...)`.
The fixed back end states each output element's error bound (against the exact function, for
inputs inside the declared ranges) in `<prefix>_report.md`; products are made more precise where
an output's bound exceeds BUDGET of its range (as for the laws, without the cycle optimisation).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from quadgen import __version__
from quadgen.errors import ConfigError, EmitError
from quadgen.usercode import failure, load_module

from quadgen.codegen.emit import cfloat
from quadgen.codegen.emit.fixed.backend import BUDGET, _fan_in, _from_float_args, _input_raws, _store, runtime_file, runtime_lines, table_lines
from quadgen.codegen.emit.cnames import c_identifier
from quadgen.codegen.emit.fixed.ops import TOP_LEVEL, FixedEmitter, TableBank
from quadgen.codegen.emit.fixed.qformat import frac_bits
from quadgen.codegen.emit.fixed.stmt import c_expr, c_lines
from quadgen.codegen.emit.render import render
from quadgen.codegen.emit.rewrite import reciprocal_fusions, strength_reduce, table_fusions
from quadgen.codegen.emit.walk import Program, walk

FLOAT_REL_LIMIT = 1e-4   # float C: |error| stated as this share of each output's range (float32 rounding)


@dataclass
class Emitted:
    files: dict[str, str]
    inputs: list[tuple[str, np.ndarray, np.ndarray]]   # (name, lo, hi)
    outputs: list[tuple[str, int]]                     # (name, size)
    bounds: list[np.ndarray]                           # per output: the stated bound per element
    in_fracs: list[list[int]] | None = None            # fixed: the inputs' fraction bits


def load_function(spec: str) -> ca.Function:
    """A Function from a `.casadi` file (Function.save) or `module.py:name` (a Function, or a callable
    returning one). EmitError in one line otherwise."""
    if ":" in spec and not spec.endswith(".casadi"):
        path_text, _, attr = spec.rpartition(":")
        path = Path(path_text)
        if not path.is_file():
            raise EmitError(f"{spec}: no such file {path}; give FILE.casadi or MODULE.py:NAME")
        module = load_module(path, "quadgen_emit", EmitError)
        if not hasattr(module, attr):
            raise EmitError(f"{spec}: {path} defines no {attr!r}")
        obj = getattr(module, attr)
        try:
            fn = obj if isinstance(obj, ca.Function) else obj()
        except Exception as exc:  # noqa: BLE001 - the user's function failing is bad input
            raise EmitError(failure(exc, path)) from None
    else:
        path = Path(spec)
        if not path.is_file():
            raise EmitError(f"{spec}: no such file; give FILE.casadi (Function.save) or MODULE.py:NAME")
        try:
            fn = ca.Function.load(str(path))
        except Exception as exc:  # noqa: BLE001 - CasADi raises RuntimeError with a long text
            raise EmitError(f"{spec}: not a CasADi Function file ({' '.join(str(exc).split())[:120]})") from None
    if not isinstance(fn, ca.Function):
        raise EmitError(f"{spec}: {type(fn).__name__} is not a casadi.Function")
    if fn.is_a("MXFunction"):
        fn = fn.expand()
    return fn


def load_ranges(path: str | Path, fn: ca.Function) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per input, per element [lo, hi] from TOML: `name = [lo, hi]` (every element) or
    `name = [[lo, hi], [lo, hi], ...]` (one pair per element)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file; give a TOML of the inputs' ranges") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not a readable TOML file ({exc})") from None
    names = [fn.name_in(i) for i in range(fn.n_in())]
    for key in doc:
        if key not in names:
            raise ConfigError(f"{path}: {key!r} is not an input of {fn.name()} (inputs: {', '.join(names)})")
    out = []
    for i, name in enumerate(names):
        n = fn.numel_in(i)
        if name not in doc:
            raise ConfigError(f"{path}: missing the range of input {name!r} ({n} elements): give {name} = [lo, hi]")
        value = doc[name]
        pairs = value if value and isinstance(value[0], list) else [value] * n
        if not isinstance(value, list) or len(pairs) != n or not all(isinstance(p, list) and len(p) == 2 for p in pairs):
            raise ConfigError(f"{path}: {name}: expected [lo, hi] or {n} pairs [[lo, hi], ...], got {value!r}")
        lo, hi = np.empty(n), np.empty(n)
        for k, (a, b) in enumerate(pairs):
            for v in (a, b):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ConfigError(f"{path}: {name}[{k}]: bounds must be finite numbers, got {pairs[k]!r}")
            if not a <= b:
                raise ConfigError(f"{path}: {name}[{k}]: lo ({a:g}) must not exceed hi ({b:g})")
            lo[k], hi[k] = float(np.float32(a)), float(np.float32(b))
        out.append((lo, hi))
    return out


def _program(fn: ca.Function) -> Program:
    if not fn.is_a("SXFunction"):
        raise EmitError(f"{fn.name()}: only SX Functions (or MX ones that expand) can be emitted")
    return strength_reduce(walk(fn))


def _fixed(prog: Program, ranges, out_sizes):
    """The emitter at the formats and product levels that keep every output within BUDGET of its range."""
    ports = [f"in{i}" for i in range(len(ranges))]
    rng = dict(zip(ports, ranges))
    fracs = {p: [frac_bits(max(abs(a), abs(b))) for a, b in zip(*rng[p])] for p in ports}
    raws = _input_raws(ports, rng, fracs)
    fans = _fan_in(prog)
    levels: dict[int, int] = {}
    for _ in range(4 * TOP_LEVEL + 4):
        bank = TableBank()
        em = FixedEmitter(prog, ranges, [fracs[p] for p in ports], bank, levels, {}, direct_inputs=True,
                          input_raws=raws).run()
        out_fracs, stores, bounds, scale = [], [], [], []
        for port, size in enumerate(out_sizes):
            fr = []
            for elem in range(size):
                s = em.outputs.get((port, elem))
                fr.append(30 if s is None or s.const is not None else FixedEmitter.out_frac(s.mag, s.err))
            lines, errs = _store(em, port, size, fr, f"out{port}")
            out_fracs.append(fr)
            stores += lines
            bounds.append(np.array(errs))
            scale.append(np.array([max(abs(s.lo), abs(s.hi), 1e-30) if (s := em.outputs.get((port, e))) else 1.0
                                   for e in range(size)]))
        changed = False
        for port, (b, fs) in enumerate(zip(bounds, scale)):
            for elem in np.flatnonzero(b > BUDGET * fs):
                for v in fans.get((port, int(elem)), ()):
                    if levels.get(v, 0) < TOP_LEVEL and v in em.share:
                        levels[v] = levels.get(v, 0) + 1
                        changed = True
        if not changed and not em.failures:
            break
    if em.failures:
        raise EmitError(f"fixed point: {em.failures[0]} even with 32 x 32 products")
    return em, bank, fracs, out_fracs, stores, bounds, scale


def emit(fn: ca.Function, ranges, numeric: str, prefix: str, source: str) -> Emitted:
    """{file: text} of `fn`'s C, its header, report and host harness."""
    prefix = c_identifier(prefix, "--prefix")
    prog = _program(fn)
    in_names = [c_identifier(fn.name_in(i), "input name") for i in range(fn.n_in())]
    out_names = [c_identifier(fn.name_out(i), "output name") for i in range(fn.n_out())]
    in_sizes, out_sizes = list(prog.in_sizes), list(prog.out_sizes)
    banner = (f"Generated by quadgen {__version__} (quadgen emit) from {source}, function {fn.name()}, "
              f"numeric {numeric}. Do not edit.")
    ctx = {"banner": banner, "prefix": prefix, "numeric": numeric, "fname": fn.name(),
           "inputs": [{"name": n, "size": s} for n, s in zip(in_names, in_sizes)],
           "outputs": [{"name": n, "size": s} for n, s in zip(out_names, out_sizes)]}
    files: dict[str, str] = {}
    in_fracs = None
    if numeric == "float":
        body = cfloat.statements(prog, [f"in{i}" for i in range(len(in_sizes))],
                                 [f"out{i}" for i in range(len(out_sizes))])
        scale = [np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 0.0) for lo, hi in _float_ranges(prog, ranges)]
        bounds = [FLOAT_REL_LIMIT * np.maximum(s, 1e-30) for s in scale]
        ctx.update(body=body, preamble=[], ctype="float", in_args=[], out_fracs=[])
    else:
        prog = reciprocal_fusions(table_fusions(prog), ranges)
        em, bank, fracs, out_fracs, stores, bounds, scale = _fixed(prog, ranges, out_sizes)
        in_fracs = [fracs[f"in{i}"] for i in range(len(ranges))]
        in_args = [[_from_float_args(lo[k], hi[k], fracs[f"in{i}"][k], f"{in_names[i]}[{k}]") for k in range(len(lo))]
                   for i, (lo, hi) in enumerate(ranges)]
        ctx.update(body=c_lines(em.stmts + stores), preamble=table_lines(bank.unique()) + runtime_lines(), ctype="int32_t",
                   in_args=in_args, out_fracs=out_fracs)
        files["qg_fixed.h"] = runtime_file("qg_fixed.h")
        rows = [{"name": f"{out_names[p]}[{e}]", "q": f"Q{31 - out_fracs[p][e]}.{out_fracs[p][e]}",
                 "bound": f"{bounds[p][e]:.4g}", "range": f"{scale[p][e]:.4g}",
                 "share": f"{100 * bounds[p][e] / scale[p][e]:.4f} %"}
                for p in range(len(out_sizes)) for e in range(out_sizes[p])]
        sig_rows = [{"name": c_expr(s.name), "op": s.op, "lo": f"{s.lo:.4g}", "hi": f"{s.hi:.4g}",
                     "q": f"Q{31 - s.frac}.{s.frac}", "err": f"{s.err:.4g}"} for s in em.sig.values() if s.const is None]
        files[f"{prefix}_report.md"] = render("emit_report.md.j2", banner=banner, fname=fn.name(), outputs=rows,
                                              signals=sig_rows, budget=f"{100 * BUDGET:g} %")
    files[f"{prefix}.h"] = render("emit_fn.h.j2", **ctx)
    files[f"{prefix}.c"] = render("emit_fn.c.j2", **ctx)
    files[f"{prefix}_harness.c"] = render("emit_harness.c.j2", **ctx)
    inputs = [(n, lo, hi) for n, (lo, hi) in zip(in_names, ranges)]
    return Emitted(files, inputs, list(zip(out_names, out_sizes)), bounds, in_fracs)


def _float_ranges(prog: Program, ranges):
    """Each output element's range from the range analysis (the float bound's scale)."""
    from quadgen.codegen.emit.ranges import ranges as analyse
    from quadgen.codegen.emit.walk import Output
    vals = analyse(prog, list(ranges))
    out = [(np.zeros(n), np.zeros(n)) for n in prog.out_sizes]
    for ins in prog.body:
        if isinstance(ins, Output):
            out[ins.port][0][ins.elem], out[ins.port][1][ins.elem] = vals[ins.arg]
    return out


def check(fn: ca.Function, emitted: Emitted, exe: Path, n: int, seed: int = 0) -> list[dict]:
    """N random points of the ranges through the host build and CasADi: per output its worst
    |error| and the worst share of its stated bound."""
    import subprocess
    rng = np.random.default_rng(seed)
    points = [rng.uniform(lo, hi, size=(n, len(lo))).astype(np.float32) for _, lo, hi in emitted.inputs]
    stdin = np.concatenate([p for p in points], axis=1).astype("<f4").tobytes()
    done = subprocess.run([str(exe), str(n)], input=stdin, capture_output=True, timeout=600)
    if done.returncode != 0:
        raise EmitError(f"the host harness failed (exit {done.returncode}): {done.stderr.decode()[:200]}")
    widths = [s for _, s in emitted.outputs]
    got = np.frombuffer(done.stdout, dtype="<f4").reshape(n, sum(widths)).astype(float)
    want = fn.map(n)(*[p.astype(float).T for p in points])
    want = [want] if isinstance(want, ca.DM) else list(want)
    rows, col = [], 0
    for (name, size), w, bound in zip(emitted.outputs, want, emitted.bounds):
        err = np.abs(got[:, col:col + size] - np.asarray(w).T)
        worst = err.max(axis=0)
        rows.append({"output": name, "worst_error": worst.tolist(), "bound": bound.tolist(),
                     "worst_share": float(np.max(worst / np.maximum(bound, 1e-300))),
                     "within": bool(np.all(err <= bound))})
        col += size
    return rows
