"""What a law must guarantee before anything flies or is emitted, checked once when it is built.

The C interface fixes the vectors' sizes (docs/c_api.md); a full step's Functions must have them.
A law from outside the package (a user's file, an installed package) is also walked as the
emitter walks it (SX only, supported operations), its flown gains must be finite and its step
must give finite outputs at hover. Every refusal is one line naming the law's file.
"""
from __future__ import annotations

import contextlib

import casadi as ca
import numpy as np

from quadgen.codegen import model
from quadgen.codegen.laws.cascade import ATTITUDE_REFERENCE_NAMES, COMMAND_NAMES, MEMORY_NAMES, REFERENCE_NAMES
from quadgen.errors import QuadgenError
from quadgen.usercode import line_in, one_line

SIGNATURES = {
    "step": ((("state", model.NX), ("reference", len(REFERENCE_NAMES)), ("memory", len(MEMORY_NAMES))),
             (("command", len(COMMAND_NAMES)), ("memory_next", len(MEMORY_NAMES)))),
    "attitude_step": ((("state", model.NX), ("attitude_reference", len(ATTITUDE_REFERENCE_NAMES)),
                       ("memory", len(MEMORY_NAMES))),
                      (("command", len(COMMAND_NAMES)), ("memory_next", len(MEMORY_NAMES)))),
}


def _error(rec, message: str):
    from quadgen.codegen.laws.registry import LawError
    return LawError(f"{rec.origin}: law {rec.name}: {message}")


@contextlib.contextmanager
def about(rec):
    """Errors while building a law from outside the package become one line naming its file;
    the built-in laws' own errors pass as they are."""
    from quadgen.codegen.laws.registry import LawError, LawRecord
    if rec.origin == LawRecord.origin:
        yield
        return
    try:
        yield
    except LawError:
        raise
    except QuadgenError as exc:
        raise _error(rec, " ".join(str(exc).split())) from None
    except Exception as exc:  # noqa: BLE001 - the user's builder failing is bad input, not a crash
        line = line_in(exc, rec.origin)
        raise _error(rec, f"building it failed{'' if line is None else f' (line {line})'}: "
                          f"{type(exc).__name__}: {one_line(exc)}") from None


def _check_function(rec, fn, role: str) -> None:
    if not isinstance(fn, ca.Function):
        raise _error(rec, f"full_step's {role} must be a casadi.Function, got {type(fn).__name__}")
    ins, outs = SIGNATURES[role]
    got_in = [fn.numel_in(i) for i in range(fn.n_in())]
    got_out = [fn.numel_out(i) for i in range(fn.n_out())]
    if got_in != [n for _, n in ins] or got_out != [n for _, n in outs]:
        want = f"({', '.join(f'{k}[{n}]' for k, n in ins)}) -> ({', '.join(f'{k}[{n}]' for k, n in outs)})"
        raise _error(rec, f"{role} {fn.name()!r} has inputs {got_in} and outputs {got_out}; the C interface needs {want}")


def full_step_law(rec, full, cfg, rate: float, limits):
    """The Law of a full step, its Functions' shapes and its memory layout checked."""
    from quadgen.codegen.laws import Law
    from quadgen.codegen.laws.registry import FullStep

    if not isinstance(full, FullStep):
        raise _error(rec, f"full_step must return a FullStep, got {type(full).__name__}")
    _check_function(rec, full.step, "step")
    _check_function(rec, full.attitude_step, "attitude_step")
    nm = len(MEMORY_NAMES)
    names = tuple(full.memory_names) if full.memory_names is not None else MEMORY_NAMES
    if len(names) != nm or len(set(names)) != nm or not all(isinstance(n, str) and n.isidentifier() for n in names):
        raise _error(rec, f"memory_names must be {nm} distinct identifiers (the C interface's QG_NM), got {names!r}")
    if (full.initial_memory is None) != (full.memory_range is None) and full.memory_names is not None:
        raise _error(rec, "a law with its own memory_names gives both initial_memory and memory_range")
    init = rng = None
    if full.initial_memory is not None:
        init = np.asarray(full.initial_memory, dtype=float)
        if init.shape != (nm,) or not np.all(np.isfinite(init)):
            raise _error(rec, f"initial_memory must be {nm} finite numbers, got {full.initial_memory!r}")
    if full.memory_range is not None:
        lo, hi = (np.asarray(v, dtype=float) for v in full.memory_range)
        if lo.shape != (nm,) or hi.shape != (nm,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
                                                            and np.all(lo <= hi)):
            raise _error(rec, f"memory_range must be (lo, hi), {nm} finite numbers each with lo <= hi")
        if init is not None and not np.all((lo <= init) & (init <= hi)):
            raise _error(rec, "initial_memory lies outside memory_range")
        rng = (lo, hi)
    return Law(name=rec.name, config=cfg, ctrl_rate=rate, step=full.step, attitude_step=full.attitude_step,
               channel_gains=dict(full.gains), extra={"limits": limits}, memory_names=names,
               memory_init=init, memory_range=rng, origin=rec.origin)


def unsupported(rec, fn) -> None:
    """The first operation the emitter does not take, named with its place (instruction k of fn)."""
    from quadgen.codegen.emit.walk import OPS, op_name
    if not fn.is_a("SXFunction"):
        return  # walk names that
    passing = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, *OPS}
    for k in range(fn.n_instructions()):
        code = fn.instruction_id(k)
        if code not in passing:
            raise _error(rec, f"{fn.name()}: instruction {k} is {op_name(code)!r}, which the "
                              f"emitter does not support (supported: {', '.join(sorted(n for n, _ in OPS.values()))})")


def check_law(rec, law) -> None:
    """A law from outside the package: finite gains, emittable Functions, finite outputs at hover."""
    from quadgen.codegen.emit.walk import walk
    from quadgen.codegen.laws.registry import finite_gains

    finite_gains(law.channel_gains, f"{rec.origin}: law {rec.name}: gain")
    for fn in (law.step, law.attitude_step):
        unsupported(rec, fn)
        try:
            walk(fn)
        except QuadgenError as exc:
            raise _error(rec, str(exc)) from None
    q = law.config.quad
    state = np.zeros(model.NX)
    reference = np.zeros(len(REFERENCE_NAMES))
    attitude = np.array([0.0, 0.0, 0.0, q["m"] * q["g"]])
    for fn, ref, role in ((law.step, reference, "step"), (law.attitude_step, attitude, "attitude_step")):
        outs = fn(state, ref, law.initial_memory())
        for port, value in zip(("command", "memory_next"), outs):
            if not np.all(np.isfinite(np.asarray(value, dtype=float))):
                raise _error(rec, f"{role} gives a non-finite {port} at hover (check its gains and divisions)")
