"""Float back end: a Program becomes straight-line float32 C (one `const float` per signal).

Only float functions and float literals are used, so nothing is promoted to double.
"""
from __future__ import annotations

from quadgen.errors import EmitError

from quadgen.codegen.emit.cnames import float_literal
from quadgen.codegen.emit.walk import Const, Input, Op, Output, Program

_UNARY = {
    "assign": "{a}", "neg": "-{a}", "sq": "{a} * {a}", "twice": "{a} + {a}", "inv": "1.0f / {a}",
    "sqrt": "sqrtf({a})", "sin": "sinf({a})", "cos": "cosf({a})", "tan": "tanf({a})",
    "asin": "asinf({a})", "acos": "acosf({a})", "atan": "atanf({a})", "exp": "expf({a})",
    "log": "logf({a})", "fabs": "fabsf({a})", "tanh": "tanhf({a})", "floor": "floorf({a})",
    "ceil": "ceilf({a})", "sign": "({a} > 0.0f) ? 1.0f : (({a} < 0.0f) ? -1.0f : 0.0f)",
    "not": "({a} == 0.0f) ? 1.0f : 0.0f",
}
_BINARY = {
    "add": "{a} + {b}", "sub": "{a} - {b}", "mul": "{a} * {b}", "div": "{a} / {b}",
    "pow": "powf({a}, {b})", "constpow": "powf({a}, {b})", "atan2": "atan2f({a}, {b})",
    "fmin": "fminf({a}, {b})", "fmax": "fmaxf({a}, {b})", "fmod": "fmodf({a}, {b})",
    "copysign": "copysignf({a}, {b})", "hypot": "hypotf({a}, {b})",
    "lt": "({a} < {b}) ? 1.0f : 0.0f", "le": "({a} <= {b}) ? 1.0f : 0.0f",
    "eq": "({a} == {b}) ? 1.0f : 0.0f", "ne": "({a} != {b}) ? 1.0f : 0.0f",
    "and": "({a} != 0.0f && {b} != 0.0f) ? 1.0f : 0.0f", "or": "({a} != 0.0f || {b} != 0.0f) ? 1.0f : 0.0f",
    "if_else_zero": "({a} != 0.0f) ? {b} : 0.0f",
}


def statements(prog: Program, inputs: list[str], outputs: list[str]) -> list[str]:
    """C statements computing `prog`; `inputs[i]`/`outputs[i]` are float array expressions."""
    if len(inputs) != len(prog.in_sizes) or len(outputs) != len(prog.out_sizes):
        raise EmitError(f"{prog.name}: expected {len(prog.in_sizes)} inputs and {len(prog.out_sizes)} outputs")
    consts: dict[int, str] = {}
    lines: list[str] = []
    written = set()

    def val(v: int) -> str:
        return consts.get(v, f"v{v}")

    def literal(ins: Const) -> str:
        text = float_literal(ins.value, f"{prog.name}: constant v{ins.out}")
        return f"({text})" if text.startswith("-") else text

    for ins in prog.body:
        if isinstance(ins, Input):
            lines.append(f"const float v{ins.out} = {inputs[ins.port]}[{ins.elem}];")
        elif isinstance(ins, Const):
            consts[ins.out] = literal(ins)
        elif isinstance(ins, Op):
            table = _UNARY if len(ins.args) == 1 else _BINARY
            expr = table[ins.op].format(a=val(ins.args[0]), b=val(ins.args[-1]))
            lines.append(f"const float v{ins.out} = {expr};")
        elif isinstance(ins, Output):
            written.add((ins.port, ins.elem))
            lines.append(f"{outputs[ins.port]}[{ins.elem}] = {val(ins.arg)};")
    for port, size in enumerate(prog.out_sizes):
        for elem in range(size):
            if (port, elem) not in written:
                lines.append(f"{outputs[port]}[{elem}] = 0.0f;")
    return lines


def _copy(name: str, params: str, dst: str, src: str, size: str) -> dict:
    return {"ret": "void", "name": name, "params": params,
            "body": ["uint8_t i;", f"for (i = 0; i < {size}; ++i) {{", f"    {dst}[i] = {src}[i];", "}"]}


def _elem(name: str, params: str, assign: str, size: str) -> dict:
    return {"ret": "void", "name": name, "params": params, "body": [f"if (i < {size}) {{", f"    {assign}", "}"]}


def context(step: Program, attitude: Program) -> dict:
    """Template variables of qg_law.h / qg_law.c for the float back end."""
    params = ["const float *x", "const float *r", "const float *m", "float *u", "float *mn"]
    functions = [
        {"name": "qg_eval_step", "doc": f"{step.name}: (state, reference, memory) -> (command, memory_next)",
         "params": params, "body": statements(step, ["x", "r", "m"], ["u", "mn"])},
        {"name": "qg_eval_attitude", "doc": f"{attitude.name}: (state, attitude_reference, memory) -> (command, memory_next)",
         "params": params[:1] + ["const float *a"] + params[2:], "body": statements(attitude, ["x", "a", "m"], ["u", "mn"])},
    ]
    converters = [
        _copy("qg_state_from_float", "qg_state_t *x, const float v[QG_NX]", "x->v", "v", "QG_NX"),
        _copy("qg_reference_from_float", "qg_reference_t *r, const float v[QG_NR]", "r->v", "v", "QG_NR"),
        _copy("qg_attitude_reference_from_float", "qg_attitude_reference_t *a, const float v[QG_NA]", "a->v", "v", "QG_NA"),
        _copy("qg_command_to_float", "const qg_command_t *out, float v[QG_NU]", "v", "out->v", "QG_NU"),
        _elem("qg_state_elem_from_float", "qg_state_t *x, uint8_t i, float v", "x->v[i] = v;", "QG_NX"),
        _elem("qg_attitude_reference_elem_from_float", "qg_attitude_reference_t *a, uint8_t i, float v", "a->v[i] = v;", "QG_NA"),
        _elem("qg_reference_elem_from_float", "qg_reference_t *r, uint8_t i, float v", "r->v[i] = v;", "QG_NR"),
        {"ret": "float", "name": "qg_command_elem_to_float", "params": "const qg_command_t *out, uint8_t i",
         "body": ["return i < QG_NU ? out->v[i] : 0.0f;"]},
        _copy("qg_memory_from_float", "qg_memory_t *mem, const float v[QG_NM]", "mem->v", "v", "QG_NM"),
        _copy("qg_memory_to_float", "const qg_memory_t *mem, float v[QG_NM]", "v", "mem->v", "QG_NM"),
    ]
    valid = ["uint8_t i;", "for (i = 0; i < QG_NU; ++i) {", "    if (!isfinite(out->v[i])) {", "        return 0;",
             "    }", "}", "return 1;"]
    return {"functions": functions, "converters": converters, "valid_body": valid,
            "ctypes": {}, "frac_bits": {}, "extra_files": {},
            "preamble": [], "step_epilogue": []}
