"""The law registry: one record per law, the only place a law is named.

A record says what a law is called, which gains it takes (the `[gains.<key>]` schema and its
defaults) and how it is built, in one of two ways:

- a **channel design** (`channels`): nu per channel from (e, de, ddref, chi); the shared cascade
  (codegen/laws/cascade.py) inverts the model around it, as for the chapter's three laws;
- a **full step** (`full_step`): the law's two CasADi Functions with the standard interface,
  `(state, reference, memory) -> (command, memory_next)` and its attitude step, for laws that do
  not invert the model (the PID cascade, codegen/laws/pid.py).

Like a firmware's controller table (init, update) the interface is small and the same for every
law. The CLI's choices, the config schema's gain sections, the reports and the tests' law lists
are read from here. Laws come from three places: the built-in records below, installed packages
(entry point group `quadgen.laws`, each naming a LawRecord), and a user's file (`--law my_law.py`,
a Python file defining `LAW = LawRecord(...)`).
"""
from __future__ import annotations

import importlib.metadata
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from quadgen.codegen.model import params
from quadgen.errors import ConfigError, QuadgenError
from quadgen.usercode import load_module, one_line

Validator = Callable[[str, Any], Any]
ENTRY_POINT_GROUP = "quadgen.laws"
ALL = "all"
_NAME = re.compile(r"^[a-z][a-z0-9_-]{0,30}$")


class LawError(ConfigError):
    """A law's definition (a user's file, an entry point, a record) is wrong: one line naming it."""


@dataclass(frozen=True)
class StepContext:
    """What a full step's builder gets: the vehicle, the guards, its validated gains, the config."""

    quad: Mapping[str, float]
    limits: Any               # codegen.laws.cascade.Limits (dt, max_tilt, integrator_limit, ...)
    gains: Mapping[str, Any]
    config: Any               # codegen.params.Config


@dataclass
class FullStep:
    """A full step's two Functions and what the emitter and reports read from it.

    memory_names, initial_memory and memory_range replace the chapter's layout (QG_NM elements:
    six integrators, then the last rotor command w2) when the law keeps other things; the memory
    has QG_NM elements in any case (the C interface's size)."""

    step: Any                 # ca.Function (state[12], reference[12], memory[10]) -> (command[10], memory_next[10])
    attitude_step: Any        # ca.Function (state[12], attitude_reference[4], memory[10]) -> (command[10], memory_next[10])
    gains: dict[str, Any]     # the numbers it flies, per name (qg_params.h)
    memory_names: tuple[str, ...] | None = None
    initial_memory: Any = None            # sequence of QG_NM floats
    memory_range: tuple[Any, Any] | None = None  # (lo, hi), QG_NM each: the fixed back end's input range


@dataclass(frozen=True)
class LawRecord:
    """One law. Exactly one of `channels` and `full_step` is given.

    channels(gains, dt) -> ChannelDesign, or (ChannelDesign, flown gains, extra)
    full_step(StepContext) -> FullStep
    """

    name: str
    schema: Mapping[str, Validator]
    defaults: Mapping[str, Any]
    channels: Callable[..., Any] | None = None
    full_step: Callable[[StepContext], FullStep] | None = None
    summary: str = ""
    origin: str = "quadgen (built in)"
    # the reports' law-specific notes: (summary, records, cfg) -> dict merged into the law's entry
    report: Callable[..., dict] | None = None
    # per gain key "unit: meaning" for docs/config.md (codegen/report/configdoc.py)
    notes: Mapping[str, str] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """The config section's name: [gains.<key>] ("fl-lqi" -> "fl_lqi")."""
        return self.name.replace("-", "_")

    @property
    def kind(self) -> str:
        return "channel design" if self.channels is not None else "full step"

    def gains(self, overlay: Mapping[str, Any] | None = None, origin: str | None = None) -> dict[str, Any]:
        """The validated gains: the record's defaults overlaid by `overlay` (a config's section)."""
        clean = validate_gains(self, self.defaults, origin or self.origin)
        if overlay:
            clean.update(validate_gains(self, overlay, origin or self.origin))
        return clean


def validate_gains(record: LawRecord, table: Mapping[str, Any], origin: str) -> dict[str, Any]:
    section = f"gains.{record.key}"
    if not isinstance(table, Mapping):
        raise ConfigError(f"{origin}: [{section}] must be a table of keys")
    clean = {}
    for key, value in table.items():
        if key not in record.schema:
            raise ConfigError(f"{origin}: unknown key {key!r} in [{section}] (allowed: {', '.join(record.schema)})")
        clean[key] = record.schema[key](f"{origin}: [{section}] {key}", value)
    return clean


# --- the chapter's three laws ---------------------------------------------------------------


def _backstepping(gains, dt):
    from quadgen.codegen.laws import channels
    return channels.backstepping(gains), {ch: tuple(g) for ch, g in gains.items()}, {}


def _smc(gains, dt):
    from quadgen.codegen.laws import channels
    return channels.sliding_mode(gains), {ch: tuple(gains[ch]) for ch in params.CHANNELS}, {}


def _fl_lqi(gains, dt):
    from quadgen.codegen.laws import channels, lqi
    designs = lqi.design_all(gains, dt)
    flown = {ch: d.nu_gains for ch, d in designs.items()}
    return channels.lqi(flown), flown, {"lqi": designs}


def _smc_report(entry: dict, records: list[dict], cfg) -> dict:
    from quadgen.codegen.robust.report import smc_offset_check
    return smc_offset_check(records, cfg.law_gains("smc"), cfg.quad["g"])


BUILTIN = (
    LawRecord(
        "backstepping", {ch: params.positive_triple for ch in params.CHANNELS},
        # per channel: k1 (error), k2 (rate error), c1 (integral)
        {"z": [4.0, 6.0, 2.0], "xy": [2.5, 2.5, 1.0], "phi": [20.0, 30.0, 10.0], "theta": [20.0, 30.0, 10.0],
         "psi": [8.0, 12.0, 2.0]},
        channels=_backstepping, summary="integral backstepping (chapter 4.1), per channel [k1 (error), "
                                        "k2 (rate error), c1 (integral)]"),
    LawRecord(
        "fl-lqi", {ch: params.lqi_weights for ch in params.CHANNELS},
        # LQI weights on [error, rate error, integral of error] and the input weight R
        {"z": {"Q": [100.0, 10.0, 20.0], "R": 1.0}, "xy": {"Q": [10.0, 2.0, 2.0], "R": 1.0},
         "phi": {"Q": [100000.0, 100.0, 20000.0], "R": 1.0}, "theta": {"Q": [100000.0, 100.0, 20000.0], "R": 1.0},
         "psi": {"Q": [100.0, 5.0, 10.0], "R": 1.0}},
        channels=_fl_lqi, summary="feedback linearization + LQI (chapter 4.2): weights on [error, rate error, "
                                  "integral of error] and the input weight R per channel"),
    LawRecord(
        "smc", {"switch": params.smc_switch, "boundary": params.positive, **{ch: params.smc_channel for ch in params.CHANNELS}},
        # switch "sat" (boundary layer, default) or "sgn" (as printed), boundary: the layer's width;
        # per channel [c (surface), K (proportional reaching), Q (constant reaching)] or [c, K, Q, lambda]:
        # s = c e + de + lambda * integral(e), an integral sliding surface (not in the chapter)
        {"switch": "sat", "boundary": 0.05, "z": [3.0, 3.0, 0.2], "xy": [1.2, 2.0, 0.05], "phi": [20.0, 15.0, 0.5],
         "theta": [20.0, 15.0, 0.5], "psi": [8.0, 8.0, 0.2]},
        channels=_smc, report=_smc_report,
        summary="sliding mode (chapter 4.3): [c (surface), K (proportional reaching), Q (constant reaching)] or "
                "[c, K, Q, lambda]: s = c e + de + lambda * integral(e), an integral sliding surface (not in the "
                "chapter; removes the offset under model mismatch)",
        notes={"switch": '"sat" (boundary layer, default) or "sgn" (as printed)',
               "boundary": "boundary-layer width of sat(s/boundary)"}),
)
# a built-in law defined as a user defines one: a file with LAW = LawRecord(...)
BUILTIN_FILES = (Path(__file__).parent / "pid.py",)

_REGISTRY: dict[str, LawRecord] = {}
_FILES: dict[Path, LawRecord] = {}
_BROKEN: dict[str, str] = {}
_SPECS: dict[str, str] = {}


def register(record: LawRecord) -> LawRecord:
    """Add a record (checked: name, builder, defaults through its own schema)."""
    where = record.origin
    if not isinstance(record, LawRecord):
        raise LawError(f"{where}: LAW must be a quadgen.codegen.laws.registry.LawRecord, got {type(record).__name__}")
    if not isinstance(record.name, str) or not _NAME.match(record.name) or record.name == ALL:
        raise LawError(f"{where}: law name {record.name!r} must be 1-31 lowercase letters, digits, '-' or '_', "
                       "starting with a letter (and not 'all')")
    if (record.channels is None) == (record.full_step is None):
        raise LawError(f"{where}: law {record.name}: give exactly one of channels= (a channel design) "
                       "or full_step= (a full step)")
    if not isinstance(record.schema, Mapping) or not all(callable(v) for v in record.schema.values()):
        raise LawError(f"{where}: law {record.name}: schema must map each gain key to a validator (where, value) -> value")
    known = _REGISTRY.get(record.name)
    if known is not None and known.origin != record.origin:
        raise LawError(f"{where}: law name {record.name!r} is already taken by {known.origin}; choose another name")
    for other in _REGISTRY.values():
        if other.key == record.key and other.name != record.name:
            raise LawError(f"{where}: law {record.name!r} has the config section [gains.{record.key}] of "
                           f"{other.name!r}; choose another name")
    try:
        record.gains()
    except LawError:
        raise
    except ConfigError as exc:
        raise LawError(f"{where}: law {record.name}: its defaults are refused by its schema: {exc}") from None
    _REGISTRY[record.name] = record
    return record


def load_file(path: str | Path) -> LawRecord:
    """The record a user's Python file defines (LAW = LawRecord(...)), registered. LawError if broken."""
    path = Path(path)
    key = path.resolve() if path.exists() else path
    if key in _FILES:
        return _FILES[key]
    if not path.is_file():
        raise LawError(f"--law {path}: no such file; give a law name ({', '.join(LAWS)}) or a Python file defining LAW")
    module = load_module(path, "quadgen_law", LawError)
    record = getattr(module, "LAW", None)
    if record is None:
        raise LawError(f"{path}: defines no law: give LAW = LawRecord(name=..., schema=..., defaults=..., "
                       "channels=... or full_step=...)")
    if isinstance(record, LawRecord) and record.origin == LawRecord.origin:
        record = _with_origin(record, str(path))
    record = register(record)
    _FILES[key] = record
    _SPECS[record.name] = str(key)
    return record


def spec(name: str) -> str:
    """What another process passes to build_law for law `name`: the name, or its file's path."""
    return _SPECS.get(name, name)


def _with_origin(record: LawRecord, origin: str) -> LawRecord:
    from dataclasses import replace
    return replace(record, origin=origin)


def _entry_points() -> None:
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            record = ep.load()
            if not isinstance(record, LawRecord):
                record = getattr(record, "LAW", record)
            if isinstance(record, LawRecord) and record.origin == LawRecord.origin:
                record = _with_origin(record, f"entry point {ep.name} ({ep.value})")
            register(record)
        except LawError as exc:
            _BROKEN[ep.name] = str(exc)
        except Exception as exc:  # noqa: BLE001 - a broken plug-in must not break every command
            _BROKEN[ep.name] = f"entry point {ep.name} ({ep.value}): {type(exc).__name__}: {one_line(exc)}"


def is_file_spec(spec: str) -> bool:
    return spec.endswith(".py") or "/" in spec or "\\" in spec


def record(spec: str) -> LawRecord:
    """The record of a law name or a law file's path (loaded and registered). LawError if unknown."""
    if spec in _REGISTRY:
        return _REGISTRY[spec]
    if spec in _BROKEN:
        raise LawError(_BROKEN[spec])
    if is_file_spec(spec):
        return load_file(spec)
    raise LawError(f"unknown law {spec!r}: choose one of {', '.join(LAWS)}, or give a Python file defining LAW")


def records() -> tuple[LawRecord, ...]:
    """Every registered record (the built-in and installed ones, then the files loaded so far)."""
    return tuple(_REGISTRY.values())


def by_key(key: str) -> LawRecord | None:
    return next((r for r in _REGISTRY.values() if r.key == key), None)


def selected(spec: str) -> tuple[str, ...]:
    """The law names `--law` selects: `all` (every built-in and installed law), a name or a file."""
    if spec == ALL:
        return LAWS
    return (record(spec).name,)


def finite_gains(value: Any, where: str) -> None:
    """Every number in a law's flown gains is finite (a NaN gain is refused before anything is emitted)."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            finite_gains(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            finite_gains(v, f"{where}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(float(value)):
            raise LawError(f"{where} is {value}: every gain must be finite")


for _r in BUILTIN:
    register(_r)
for _f in BUILTIN_FILES:
    load_file(_f)
BUILTIN_NAMES = tuple(r.name for r in BUILTIN) + tuple(load_file(f).name for f in BUILTIN_FILES)
_entry_points()
# `all`: the built-in and installed laws (files given by path are selected by their path)
LAWS: tuple[str, ...] = tuple(_REGISTRY)
