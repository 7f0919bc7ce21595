"""The board's parameters over MAVLink's parameter service (PARAM_REQUEST_LIST, PARAM_REQUEST_READ,
PARAM_SET, each answered with PARAM_VALUE): list, get, set and load (a config file's values for
the writable ones). The names, types and ranges are the firmware's generated table
(quadgen.codegen.build.services); the board refuses a value out of range, a read-only parameter or a
change while armed, keeps its old value and says why in a STATUSTEXT. Every wait is bounded."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from quadgen.errors import QuadgenError
from quadgen.host.runlog import Link


class ParamError(QuadgenError):
    pass


@dataclass
class Value:
    name: str
    value: float
    ptype: int
    index: int
    count: int


def _value(m) -> Value:
    name = m.param_id.rstrip("\x00") if isinstance(m.param_id, str) else m.param_id.decode().rstrip("\x00")
    return Value(name, float(m.param_value), int(m.param_type), int(m.param_index), int(m.param_count))


def fetch_all(link: Link, timeout_s: float = 5.0) -> list[Value]:
    """Every parameter, in the board's order (missing ones asked for again by index, bounded)."""
    link.send(mavlink.MAVLink_param_request_list_message(1, 1))
    got: dict[int, Value] = {}
    count = None
    deadline = time.monotonic() + timeout_s
    asked_again = False
    for m in link.messages(timeout_s):
        if m.get_type() == "PARAM_VALUE":
            v = _value(m)
            got[v.index] = v
            count = v.count
        if count is not None and len(got) >= count:
            return [got[i] for i in range(count)]
        if count is not None and not asked_again and time.monotonic() > deadline - timeout_s / 2:
            for i in range(count):            # a frame lost on the way: ask for it by its index
                if i not in got:
                    link.send(mavlink.MAVLink_param_request_read_message(1, 1, b"", i))
            asked_again = True
    raise ParamError(f"the board sent {len(got)} of {count if count is not None else '?'} parameters in "
                     f"{timeout_s:g} s: is this quadgen firmware with the parameter service? (raise --timeout "
                     "for a board slower than real time)")


def get(link: Link, name: str, timeout_s: float = 3.0) -> Value:
    link.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    for m in link.messages(timeout_s):
        if m.get_type() == "PARAM_VALUE" and _value(m).name == name:
            return _value(m)
    raise ParamError(f"the board has no parameter {name!r} (no PARAM_VALUE in {timeout_s:g} s): "
                     "`quadgen param list` shows its names")


def set_value(link: Link, name: str, value: float, timeout_s: float = 3.0) -> Value:
    """Set and read back; ParamError with the board's reason if it kept another value."""
    if not math.isfinite(value):
        raise ParamError(f"{name}: {value} is not a finite number")
    link.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    reason = None
    for m in link.messages(timeout_s):
        if m.get_type() == "STATUSTEXT" and m.text.startswith("param:"):
            reason = m.text
        if m.get_type() == "PARAM_VALUE" and _value(m).name == name:
            v = _value(m)
            if abs(v.value - value) > 1e-6 * max(1.0, abs(value)):
                # the reason follows the PARAM_VALUE's text closely: give it a moment
                for m2 in link.messages(0.3 if reason is None else 0.0):
                    if m2.get_type() == "STATUSTEXT" and m2.text.startswith("param:"):
                        reason = m2.text
                        break
                raise ParamError(f"the board kept {name} = {v.value:g} ({reason or 'refused'})")
            return v
    raise ParamError(f"the board did not answer PARAM_SET {name} in {timeout_s:g} s: "
                     "is the name right (`quadgen param list`)?")


def config_values(path) -> dict:
    """The parameters a config file gives, {name: services.Param} (the platform's settings; the
    law's gains are compiled in)."""
    from quadgen.codegen.model.params import load_config
    from quadgen.codegen.build.services import settings_table
    cfg = load_config(path)
    return {p.name: p for p in settings_table(cfg, float(cfg.controller["ctrl_rate"]))}


def load(link: Link, path, timeout_s: float = 3.0) -> tuple[list[str], list[str]]:
    """Set every writable parameter the board has to the config file's value; returns (lines of
    what was set, lines of read-only values that differ: compiled in, a rebuild changes them)."""
    want = config_values(path)
    board = fetch_all(link, timeout_s)
    done, differ = [], []
    for v in board:
        if v.name not in want:
            continue
        new = float(want[v.name].value)
        if want[v.name].writable:
            if abs(v.value - new) > 1e-6 * max(1.0, abs(new)):
                set_value(link, v.name, new, timeout_s)
                done.append(f"{v.name}: {v.value:g} -> {new:g}")
        elif abs(v.value - new) > 1e-6 * max(1.0, abs(new)):
            differ.append(f"{v.name}: board {v.value:g}, file {new:g} (compiled in: rebuild to change)")
    return done, differ
