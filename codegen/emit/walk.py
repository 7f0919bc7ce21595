"""Walk a CasADi SX Function into a flat list of typed instructions (SSA form).

CasADi reuses work-vector slots; here every instruction result gets a fresh value number, so
each back end can give every signal its own type (the fixed-point one needs that). The walk
keeps CasADi's ordering and its common-subexpression sharing: nothing is re-derived.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from quadgen.errors import EmitError

# CasADi op code -> (name, arity). Only ops a control law can reasonably use are accepted.
OPS: dict[int, tuple[str, int]] = {
    ca.OP_ASSIGN: ("assign", 1), ca.OP_NEG: ("neg", 1), ca.OP_SQ: ("sq", 1), ca.OP_TWICE: ("twice", 1),
    ca.OP_INV: ("inv", 1), ca.OP_SQRT: ("sqrt", 1), ca.OP_SIN: ("sin", 1), ca.OP_COS: ("cos", 1),
    ca.OP_TAN: ("tan", 1), ca.OP_ASIN: ("asin", 1), ca.OP_ACOS: ("acos", 1), ca.OP_ATAN: ("atan", 1),
    ca.OP_EXP: ("exp", 1), ca.OP_LOG: ("log", 1), ca.OP_FABS: ("fabs", 1), ca.OP_SIGN: ("sign", 1),
    ca.OP_TANH: ("tanh", 1), ca.OP_FLOOR: ("floor", 1), ca.OP_CEIL: ("ceil", 1), ca.OP_NOT: ("not", 1),
    ca.OP_ADD: ("add", 2), ca.OP_SUB: ("sub", 2), ca.OP_MUL: ("mul", 2), ca.OP_DIV: ("div", 2),
    ca.OP_POW: ("pow", 2), ca.OP_CONSTPOW: ("constpow", 2), ca.OP_ATAN2: ("atan2", 2),
    ca.OP_FMIN: ("fmin", 2), ca.OP_FMAX: ("fmax", 2), ca.OP_FMOD: ("fmod", 2),
    ca.OP_COPYSIGN: ("copysign", 2), ca.OP_HYPOT: ("hypot", 2),
    ca.OP_LT: ("lt", 2), ca.OP_LE: ("le", 2), ca.OP_EQ: ("eq", 2), ca.OP_NE: ("ne", 2),
    ca.OP_AND: ("and", 2), ca.OP_OR: ("or", 2), ca.OP_IF_ELSE_ZERO: ("if_else_zero", 2),
}


def op_name(code: int) -> str:
    """CasADi's name of an op code ("erf" for OP_ERF)."""
    names = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_") and isinstance(getattr(ca, n), int)}
    return names.get(code, f"op {code}")


@dataclass(frozen=True)
class Input:
    """v<out> = input `port`, dense element `elem`."""
    out: int
    port: int
    elem: int


@dataclass(frozen=True)
class Const:
    out: int
    value: float


@dataclass(frozen=True)
class Op:
    """v<out> = op(v<args>...), op one of the names in OPS."""
    out: int
    op: str
    args: tuple[int, ...]


@dataclass(frozen=True)
class Output:
    """output `port`, dense element `elem` = v<arg> (elements never written are structural zeros)."""
    port: int
    elem: int
    arg: int


Instr = Input | Const | Op | Output


@dataclass(frozen=True)
class Program:
    name: str
    in_sizes: tuple[int, ...]
    out_sizes: tuple[int, ...]
    body: tuple[Instr, ...]

    @property
    def n_values(self) -> int:
        return sum(1 for i in self.body if not isinstance(i, Output))


def _dense_rows(sp: ca.Sparsity) -> list[int]:
    """Nonzero index -> dense (column-major) element index."""
    return [int(k) for k in sp.find()]


def walk(f: ca.Function) -> Program:
    """Translate the SX Function `f` into a Program. Raises EmitError on anything unsupported."""
    if not f.is_a("SXFunction"):
        raise EmitError(f"{f.name()}: only CasADi SX Functions can be emitted (got {f.class_name()}); expand() it first")
    in_rows = [_dense_rows(f.sparsity_in(i)) for i in range(f.n_in())]
    out_rows = [_dense_rows(f.sparsity_out(i)) for i in range(f.n_out())]
    slot: dict[int, int] = {}  # work slot -> current SSA value
    body: list[Instr] = []
    count = 0
    for k in range(f.n_instructions()):
        code = f.instruction_id(k)
        ins, outs = f.instruction_input(k), f.instruction_output(k)
        if code == ca.OP_OUTPUT:
            port, nz = outs
            body.append(Output(port, out_rows[port][nz], slot[ins[0]]))
            continue
        if code == ca.OP_INPUT:
            port, nz = ins
            instr: Instr = Input(count, port, in_rows[port][nz])
        elif code == ca.OP_CONST:
            instr = Const(count, float(f.instruction_constant(k)))
        elif code in OPS:
            name, arity = OPS[code]
            instr = Op(count, name, tuple(slot[a] for a in ins[:arity]))
        else:
            raise EmitError(f"{f.name()}: instruction {k} is {op_name(code)!r}, which the emitter does not support "
                            f"(supported: {', '.join(sorted(n for n, _ in OPS.values()))})")
        slot[outs[0]] = count
        body.append(instr)
        count += 1
    sizes = lambda sps: tuple(int(sp.numel()) for sp in sps)  # noqa: E731
    return Program(
        name=f.name(),
        in_sizes=sizes(f.sparsity_in(i) for i in range(f.n_in())),
        out_sizes=sizes(f.sparsity_out(i) for i in range(f.n_out())),
        body=tuple(body),
    )
