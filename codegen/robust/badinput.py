"""Bad input, generated: every way a configuration file can be wrong.

The bundled config is taken apart place by place (every key, every list element, every inline
table entry) and each place is mutated: missing, negative, zero, NaN, +-inf, huge, tiny, wrong
type, wrong shape; plus unknown keys, sections and laws. Used by the hypothesis tests of the
loader and by `quadgen bench --robust`, which tries every single mutation.
"""
from __future__ import annotations

import datetime
import json
import math
import tomllib

from quadgen.codegen.model.params import default_config_path

def _base() -> dict:
    """The bundled config with every registered law's default gains as its [gains.<law>] sections."""
    import copy

    from quadgen.codegen.laws import registry
    doc = tomllib.loads(default_config_path().read_text())
    doc["gains"] = {r.key: copy.deepcopy(dict(r.defaults)) for r in registry.records()}
    return doc


BASE = _base()
UNKNOWN_LAW = "no_such_law"


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, (int, datetime.date)):
        return v.isoformat() if isinstance(v, datetime.date) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def to_toml(doc: dict) -> str:
    """A small TOML writer for the shapes of a config: sections of scalars, lists, inline tables."""
    lines = []
    top = {k: v for k, v in doc.items() if not isinstance(v, dict)}
    lines += [f"{k} = {_value(v)}" for k, v in top.items()]
    def section(name, body):
        scalars = {k: v for k, v in body.items() if not (isinstance(v, dict) and name == "gains")}
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_value(v)}" for k, v in scalars.items())
        for k, v in body.items():
            if isinstance(v, dict) and name == "gains":
                section(f"gains.{k}", v)
    for name, body in doc.items():
        if isinstance(body, dict):
            section(name, body)
    return "\n".join(lines) + "\n"


# Every place a value lives: (section path, key, element path inside the value)
def _places():
    out = []
    for name, body in BASE.items():
        tables = body.items() if name == "gains" else [(None, body)]
        for law, table in tables:
            sect = (name,) if law is None else (name, law)
            for key, v in table.items():
                out.append((sect, key, ()))
                if isinstance(v, list):
                    out += [(sect, key, (i,)) for i in range(len(v))]
                if isinstance(v, dict):
                    for sub, sv in v.items():
                        out.append((sect, key, (sub,)))
                        if isinstance(sv, list):
                            out += [(sect, key, (sub, i)) for i in range(len(sv))]
    return out


PLACES = _places()
BAD_VALUES = {
    "negative": -1.5, "zero": 0.0, "nan": math.nan, "inf": math.inf, "-inf": -math.inf, "huge": 1e300,
    "tiny": 1e-300, "int": 3, "string": "fast", "bool": True, "list": [1.0, 2.0], "table": {"a": 1.0},
    "date": datetime.date(2024, 1, 1), "empty list": [], "four": [1.0, 1.0, 1.0, 1.0], "-huge": -1e300,
}
MUTATIONS = ("missing", *BAD_VALUES, "unknown key", "unknown section", "unknown law")


def mutate(doc, place, how):
    """Apply one mutation; returns the names a refusal must mention (any of them)."""
    sect, key, path = place
    table = doc
    for s in sect:
        table = table[s]
    if how == "unknown section":
        doc["motors"] = {"kv": 900.0}
        return ["[motors]"]
    if how == "unknown law":
        doc.setdefault("gains", {})[UNKNOWN_LAW] = {"z": [1.0, 1.0, 1.0]}
        return [f"[gains.{UNKNOWN_LAW}]"]
    if how == "unknown key":
        table["bogus_key"] = 1.0
        return ["bogus_key"]
    target, last = table, key
    for p in path:
        target, last = target[last], p
    if how == "missing":
        del target[last]
    else:
        target[last] = BAD_VALUES[how]
    return [key]


def single_mutations():
    """Every (place, mutation) pair once: the exhaustive list the robustness report tries."""
    return [(place, how) for place in PLACES for how in MUTATIONS if how not in ("unknown section", "unknown law")] + [
        (PLACES[0], "unknown section"), (PLACES[0], "unknown law")]
