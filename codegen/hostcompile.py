"""Compile CasADi Functions to native code on the host and load them back (cached on disk).

The simulator's inner loop is a CasADi Function (law + RK4 plant, mapped over the flight);
CasADi's own C code generator writes it and gcc builds it, so no Python runs per step.
The cache key is a hash of the generated C, so a changed law or parameter rebuilds itself.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from quadgen.errors import ToolchainError

CFLAGS = ("-O2", "-fPIC", "-shared", "-fno-math-errno")


def cache_dir() -> Path:
    root = os.environ.get("QUADGEN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "quadgen")
    path = Path(root) / "native"
    path.mkdir(parents=True, exist_ok=True)
    return path


def compile_function(fn: ca.Function) -> ca.Function:
    """Return a native (external) version of `fn`, building it once per distinct C source."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        raise ToolchainError("no C compiler found for the simulator; install gcc (apt-get install gcc)")
    with tempfile.TemporaryDirectory() as tmp:
        source_name = f"{fn.name()}.c"
        gen = ca.CodeGenerator(source_name, {"with_header": False})
        gen.add(fn)
        gen.generate(tmp + os.sep)
        source = Path(tmp, source_name).read_bytes()
    digest = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:16]
    library = cache_dir() / f"{fn.name()}_{digest}.so"
    if not library.exists():
        with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
            src = Path(tmp, source_name)
            src.write_bytes(source)
            partial = Path(tmp, library.name)
            result = subprocess.run([compiler, *CFLAGS, str(src), "-o", str(partial), "-lm"],
                                    capture_output=True, text=True)
            if result.returncode != 0:
                raise ToolchainError(f"gcc failed on the simulator code: {result.stderr.strip()[-400:]}")
            os.replace(partial, library)  # atomic: a concurrent build never sees half a library
    return ca.external(fn.name(), str(library))
