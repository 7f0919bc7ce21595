"""Shared by the host-compiled firmware tests: gcc a few of firmware/arduino_mega's pure files with a
test's own main() or as a shared library, with warnings as errors and the sanitizers."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from quadgen.codegen.emit.sketch import platform_dir

FLAGS = ["-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror"]
SANITIZE = ["-fsanitize=undefined,address", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
# a shared library is loaded by ctypes into python, which ASan would have to be preloaded into
SANITIZE_SHARED = ["-fsanitize=undefined", "-fno-sanitize-recover=all"]
# the platform's build-time inputs for a host build: the sketch's clock, and a qg_params.h
F_CPU = "16000000UL"


def gcc() -> str:
    cc = shutil.which("gcc")
    if cc is None:
        pytest.skip("gcc not installed")
    return cc


def build(out: Path, sources: list[str], main: str | None = None, params: dict[str, str] | None = None,
          include: list[Path] = (), system: list[Path] = (), shared: bool = False) -> Path:
    """Compile the platform's `sources` (file names) and the C text `main` into the executable (or,
    with `shared`, the library) `out`; `params` become the qg_params.h beside it (#define NAME VALUE);
    `system` folders are searched as system headers (generated code's warnings are not the test's)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    (out.parent / "qg_params.h").write_text("".join(f"#define {k} {v}\n" for k, v in (params or {}).items()))
    files = [str(platform_dir() / s) for s in sources]
    if main is not None:
        (out.parent / f"{out.name}_main.c").write_text(main)
        files.append(str(out.parent / f"{out.name}_main.c"))
    cmd = [gcc(), *FLAGS, *(SANITIZE_SHARED if shared else SANITIZE), *(["-shared", "-fPIC"] if shared else []),
           f"-DF_CPU={F_CPU}", f"-I{out.parent}", *[f"-I{d}" for d in include], f"-I{platform_dir()}",
           *[a for d in system for a in ("-isystem", str(d))],
           *files, "-lm", "-o", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(cmd)}\n{done.stderr}"
    return out


def run(exe: Path, stdin: str | bytes = "") -> str:
    """Run a built test program on `stdin`; its stdout (a sanitizer's report fails the test)."""
    binary = isinstance(stdin, bytes)
    done = subprocess.run([str(exe)], input=stdin, capture_output=True, text=not binary, timeout=60)
    err = done.stderr.decode(errors="replace") if binary else done.stderr
    assert done.returncode == 0 and not err, err
    return done.stdout.decode() if binary else done.stdout
