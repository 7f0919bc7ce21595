"""Code from a user's own file (a law, a function to emit): loaded as a module under a stable name,
and whatever goes wrong in it said in one line that names the file and, where known, the line."""
from __future__ import annotations

import hashlib
import importlib.util
import re
import sys
import traceback
from pathlib import Path
from types import ModuleType

from quadgen.errors import QuadgenError


def one_line(exc: BaseException) -> str:
    """An exception's text on one line (its type's name if it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def line_in(exc: BaseException, path: str | Path) -> int | None:
    """The line of the innermost frame of `exc`'s traceback that ran in `path`, if any did."""
    path = Path(path)
    if not path.exists():
        return None
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if Path(frame.filename).resolve() == path.resolve():
            line = frame.lineno
    return line


def failure(exc: BaseException, path: str | Path) -> str:
    """'<file>[:<line>]: <Type>: <text>' for an exception raised by the user's code; a quadgen
    error raised from it keeps its own words."""
    if isinstance(exc, SyntaxError):
        return f"{path}:{exc.lineno}: syntax error: {exc.msg}"
    if isinstance(exc, QuadgenError):
        return f"{path}: {one_line(exc)}"
    line = line_in(exc, path)
    return f"{path}{'' if line is None else f':{line}'}: {type(exc).__name__}: {one_line(exc)}"


def load_module(path: str | Path, prefix: str, error: type[QuadgenError]) -> ModuleType:
    """Run the Python file `path` as a module named after it (the same file, the same name: a
    second process re-imports it under the name pickles refer to). `error` in one line if it
    cannot be loaded or raises."""
    path = Path(path)
    key = path.resolve()
    digest = hashlib.sha256(str(key).encode()).hexdigest()[:12]
    name = f"{prefix}_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise error(f"{path}: cannot be loaded as Python (give a .py file)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - anything failing in the user's file is bad input about it
        sys.modules.pop(name, None)
        raise error(failure(exc, path)) from None
    return module
