"""Compile a law's generated C for the host (gcc) into a small stdin/stdout executable, and talk to it.

The executable (host_harness.c.j2) keeps the law's memory between steps for closed-loop SIL, or
takes the memory with each request for point-wise comparisons. Sanitizers are an option
(-fsanitize=undefined,address): with an executable they need no LD_PRELOAD.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

from quadgen.errors import ToolchainError

from quadgen.codegen.emit import api
from quadgen.codegen.emit.render import render

WARNINGS = ["-Wall", "-Wextra", "-Wdouble-promotion", "-Werror"]
SANITIZE = ["-fsanitize=undefined,address", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
NX, NR, NA, NM, NU = (v.size for v in (api.STATE, api.REFERENCE, api.ATTITUDE_REFERENCE, api.MEMORY, api.COMMAND))


def compile_host(src_dir: Path, out: Path, sanitize: bool = False, banner: str = "") -> Path:
    """gcc the generated qg_law.c (+ harness) in `src_dir` into the executable `out`."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise ToolchainError("no host C compiler: install gcc (Debian: apt-get install gcc)")
    src_dir, out = Path(src_dir), Path(out)
    harness = out.with_suffix(".harness.c")
    harness.write_text(render("host_harness.c.j2", banner=banner or "SIL host harness"), encoding="utf-8")
    cmd = [cc, "-std=c99", "-O2", "-g", *WARNINGS, *(SANITIZE if sanitize else []), f"-I{src_dir}",
           str(src_dir / "qg_law.c"), str(harness), "-lm", "-o", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise ToolchainError(f"host compile of {src_dir / 'qg_law.c'} failed:\n{done.stderr.strip()}")
    return out


def _records(op: bytes, *arrays: np.ndarray) -> bytes:
    rows = np.hstack([np.atleast_2d(np.asarray(a, dtype="<f4")) for a in arrays])
    return b"".join(op + row.tobytes() for row in rows)


def batch(exe: Path, x: np.ndarray, ref: np.ndarray, mem: np.ndarray, attitude: bool = False):
    """Evaluate N points (rows) with given memory: returns (command[N,NU], memory_next[N,NM], valid[N])."""
    data = _records(b"A" if attitude else b"S", x, ref, mem) + b"q"
    done = subprocess.run([str(exe)], input=data, capture_output=True)
    if done.returncode != 0:
        raise ToolchainError(f"{exe} exited with {done.returncode}: {done.stderr.decode(errors='replace')[-2000:]}")
    out = np.frombuffer(done.stdout, dtype="<f4").reshape(-1, NU + NM + 1).astype(float)
    return out[:, :NU], out[:, NU:NU + NM], out[:, -1]


class Controller:
    """A running harness for closed loop: `step(x, r) -> (command, memory)` with memory kept in C."""

    def __init__(self, exe: Path, attitude: bool = False):
        self.op = b"a" if attitude else b"s"
        self.proc = subprocess.Popen([str(exe)], stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def step(self, x, ref):
        out = self._ask(_records(self.op, x, ref), NU + NM + 1)
        return out[:NU], out[NU:NU + NM]

    def memory(self) -> np.ndarray:
        """The memory the harness keeps (after qg_law_init: the law's initial memory)."""
        return self._ask(b"m", NM)

    def _ask(self, request: bytes, n_floats: int) -> np.ndarray:
        self.proc.stdin.write(request)
        self.proc.stdin.flush()
        raw = self.proc.stdout.read(4 * n_floats)
        if len(raw) != 4 * n_floats:
            self.proc.wait()
            raise ToolchainError(f"SIL harness stopped (exit {self.proc.returncode})")
        return np.frombuffer(raw, dtype="<f4").astype(float)

    def close(self):
        if self.proc.poll() is None:
            self.proc.stdin.write(b"q")
            self.proc.stdin.close()
            self.proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
