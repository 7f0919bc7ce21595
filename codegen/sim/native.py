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

import ctypes

import casadi as ca
import numpy as np

from quadgen.errors import ToolchainError

CFLAGS = ("-O2", "-fPIC", "-shared", "-fno-math-errno")


def cache_root() -> Path:
    """quadgen's cache folder ($QUADGEN_CACHE, else ~/.cache/quadgen)."""
    return Path(os.environ.get("QUADGEN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "quadgen"))


def cache_dir() -> Path:
    path = cache_root() / "native"
    path.mkdir(parents=True, exist_ok=True)
    return path


def build_library(fn: ca.Function) -> Path:
    """Generate C for `fn` with CasADi, build it with gcc once per distinct source; the path."""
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
    return library


class NativeFunction:
    """Call a compiled CasADi Function through its C entry point with numpy buffers.

    Going through casadi.DM costs more than the flight itself for long outputs; here inputs and
    outputs are numpy arrays in CasADi's column-major layout (a (n, N) CasADi matrix is an
    (N, n) C-ordered numpy array), so nothing is converted or copied. Dense inputs only.
    """

    def __init__(self, fn: ca.Function):
        self.name = fn.name()
        self.lib = ctypes.CDLL(str(build_library(fn)))
        self.in_shapes = [(fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())]
        self.out_shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ValueError(f"{self.name}: input {i} is sparse; NativeFunction takes dense inputs")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(self.lib, f"{self.name}_work")(*[ctypes.byref(v) for v in sizes])
        n_arg, n_res, n_iw, n_w = (v.value for v in sizes)
        self.iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self.w = np.zeros(max(n_w, 1), dtype=np.float64)
        self.arg = (ctypes.c_void_p * max(n_arg, 1))()
        self.res = (ctypes.c_void_p * max(n_res, 1))()
        self.entry = getattr(self.lib, self.name)
        self.entry.restype = ctypes.c_int
        self._iw, self._w = self.iw.ctypes.data_as(ctypes.c_void_p), self.w.ctypes.data_as(ctypes.c_void_p)
        self._in = self._out = None

    def step(self, *inputs) -> list[np.ndarray]:
        """The same evaluation for a call made thousands of times with small inputs (a plant
        step): inputs copied into buffers kept from call to call, pointers set once; the outputs
        are new arrays, as from __call__."""
        if self._in is None:
            self._in = [np.zeros((cols, rows)) for rows, cols in self.in_shapes]
            self._out = [np.zeros((cols, rows)) for rows, cols in self.out_shapes]
            for i, buf in enumerate(self._in):
                self.arg[i] = buf.ctypes.data
            for i, buf in enumerate(self._out):
                self.res[i] = buf.ctypes.data
        for buf, value in zip(self._in, inputs):
            buf.flat[:] = value
        if self.entry(self.arg, self.res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self.name}: native evaluation failed")
        return [out.copy() for out in self._out]

    def __call__(self, *inputs) -> list[np.ndarray]:
        keep = []
        for i, (value, (rows, cols)) in enumerate(zip(inputs, self.in_shapes)):
            buf = np.ascontiguousarray(value, dtype=np.float64)
            if buf.size != rows * cols:
                raise ValueError(f"{self.name}: input {i} has {buf.size} elements, expected {rows}x{cols}")
            keep.append(buf)
            self.arg[i] = buf.ctypes.data
        outputs = [np.empty((cols, rows)) for rows, cols in self.out_shapes]  # column-major view
        for i, out in enumerate(outputs):
            self.res[i] = out.ctypes.data
        status = self.entry(self.arg, self.res, self._iw, self._w, 0)
        if status != 0:
            raise RuntimeError(f"{self.name}: native evaluation failed (status {status})")
        return outputs
