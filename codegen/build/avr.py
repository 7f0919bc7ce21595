"""Compile C/C++ sources and arduino-cli sketch folders for the ATmega2560 (used by build, bench, PIL, flash).

arduino-cli is used when installed; otherwise avr-gcc directly against Debian's Arduino core
(/usr/share/arduino). Generated files are compiled with warnings as errors.
"""
from __future__ import annotations

import functools
import hashlib
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from quadgen.cache import user_cache
from quadgen.errors import ToolchainError

MCU, F_CPU, FQBN = "atmega2560", "16000000L", "arduino:avr:mega:cpu=atmega2560"
FLASH_BYTES, RAM_BYTES, RAM_LIMIT = 256 * 1024, 8 * 1024, 6 * 1024
ARDUINO_AVR = Path("/usr/share/arduino/hardware/arduino/avr")
DEBIAN_PACKAGES = "gcc-avr avr-libc binutils-avr arduino-core-avr"
WARN = ["-Wall", "-Wextra", "-Wdouble-promotion"]
# Debian's avr-gcc 5.4 does not define DECIMAL_DIG, which Debian's Arduino core uses.
CORE_DEFS = ["-DDECIMAL_DIG=__DECIMAL_DIG__", "-DARDUINO=10819", "-DARDUINO_AVR_MEGA2560", "-DARDUINO_ARCH_AVR"]
COMMON = [f"-mmcu={MCU}", f"-DF_CPU={F_CPU}", "-Os", "-g", "-ffunction-sections", "-fdata-sections"]
CFLAGS = ["-std=gnu11"]
CXXFLAGS = ["-std=gnu++11", "-fpermissive", "-fno-exceptions", "-fno-threadsafe-statics"]


@dataclass
class Size:
    flash: int  # .text + .data (bytes in program memory)
    ram: int    # .data + .bss + .noinit (static RAM)

    def report(self) -> str:
        return (f"flash {self.flash} B of {FLASH_BYTES} ({100 * self.flash / FLASH_BYTES:.1f} %), "
                f"static RAM {self.ram} B of {RAM_BYTES} ({100 * self.ram / RAM_BYTES:.1f} %; limit {RAM_LIMIT})")


@dataclass
class Firmware:
    elf: Path
    hex: Path
    size: Size


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ToolchainError(f"{name} not found: install the AVR toolchain (Debian: apt-get install {DEBIAN_PACKAGES})")
    return path


def _run(cmd: list[str], what: str) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise ToolchainError(f"{what} failed:\n{' '.join(cmd)}\n{(done.stderr or done.stdout).strip()[-4000:]}")
    return done.stdout


def compile_object(src: Path, obj: Path, includes: list[Path], werror: bool, extra: list[str] = ()) -> Path:
    cxx = src.suffix in (".cpp", ".ino")
    cmd = [tool("avr-g++" if cxx else "avr-gcc"), "-c", *COMMON, *CORE_DEFS, *(CXXFLAGS if cxx else CFLAGS), *WARN,
           *(["-Werror"] if werror else []), *extra, *[f"-I{d}" for d in includes]]
    if src.suffix == ".ino":
        cmd += ["-x", "c++"]
    if src.suffix == ".S":
        cmd = [tool("avr-gcc"), "-c", *COMMON, *CORE_DEFS, "-x", "assembler-with-cpp", *[f"-I{d}" for d in includes]]
    obj.parent.mkdir(parents=True, exist_ok=True)
    cached = _object_cache(cmd, src)
    if cached is not None and cached.exists():
        shutil.copyfile(cached, obj)
        return obj
    _run(cmd + [str(src), "-o", str(obj)], f"avr compile of {src.name}")
    if cached is not None:
        tmp = cached.with_name(f"{cached.name}.{os.getpid()}")
        shutil.copyfile(obj, tmp)
        tmp.replace(cached)
    return obj


@functools.lru_cache(maxsize=None)
def _version(compiler: str) -> str:
    return _run([compiler, "--version"], f"{Path(compiler).name} --version").splitlines()[0]


def _object_cache(cmd: list[str], src: Path) -> Path | None:
    """Where the object of this compile is kept, keyed by the compiler, its flags and the source
    as preprocessed (every header it includes, by content, not by name or date); None when
    QUADGEN_OBJ_CACHE is "off". Identical sources give identical code, so a cached object is the
    one the compiler would make again (only its debug info may name another source path)."""
    if os.environ.get("QUADGEN_OBJ_CACHE", "") == "off":
        return None
    pre = subprocess.run(cmd + ["-E", "-P", str(src)], capture_output=True)
    if pre.returncode != 0:
        return None  # the real compile reports the error
    flags = [a for a in cmd[1:] if not a.startswith("-I")]  # where headers are found: in the text
    key = hashlib.sha256(repr((_version(cmd[0]), flags, src.suffix)).encode() + b"\0" + pre.stdout).hexdigest()[:24]
    root = user_cache() / "avr-obj"
    root.mkdir(parents=True, exist_ok=True)
    return root / f"{src.stem}-{key}.o"


def core_library(cache: Path | None = None) -> Path:
    """Debian's Arduino core for the Mega, compiled once into core.a (cached by compiler + flags)."""
    core, variant = ARDUINO_AVR / "cores" / "arduino", ARDUINO_AVR / "variants" / "mega"
    if not (core / "Arduino.h").exists():
        raise ToolchainError(f"Arduino core not found at {core}: install arduino-cli, or on Debian apt-get install {DEBIAN_PACKAGES}")
    key = hashlib.sha256(repr((_version(tool("avr-gcc")), COMMON, CORE_DEFS, str(core))).encode()).hexdigest()[:12]
    root = cache or user_cache() / f"avr-core-{key}"
    lib = root / "core.a"
    if lib.exists():
        return lib
    objs = [compile_object(src, root / f"{src.name}.o", [core, variant], werror=False)
            for src in sorted(core.iterdir()) if src.suffix in (".c", ".cpp", ".S")]
    tmp = root / f"core.{os.getpid()}.a"
    _run([tool("avr-ar"), "rcs", str(tmp), *map(str, objs)], "avr-ar of the Arduino core")
    tmp.replace(lib)
    return lib


def size_of(elf: Path) -> Size:
    out = _run([tool("avr-size"), "-A", str(elf)], "avr-size")
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\.\w+)\s+(\d+)\s+\d+", out, re.M)}
    return Size(flash=sec.get(".text", 0) + sec.get(".data", 0),
                ram=sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".noinit", 0))


def linked_size(elf: Path, obj: Path) -> Size:
    """Flash and static RAM of the symbols `obj` defines, as linked into `elf` (unused sections
    dropped by --gc-sections; libgcc/libm routines it calls are not counted)."""
    own = {line.split()[-1] for line in _run([tool("avr-nm"), "--defined-only", str(obj)], "avr-nm").splitlines()
           if len(line.split()) == 3 and line.split()[1] in "TtDdBbRr"}
    flash = ram = 0
    for line in _run([tool("avr-nm"), "-S", str(elf)], "avr-nm").splitlines():
        parts = line.split()
        if len(parts) != 4 or parts[3] not in own:
            continue
        size, kind = int(parts[1], 16), parts[2]
        if kind in "Tt":
            flash += size
        elif kind in "DdRr":
            flash, ram = flash + size, ram + size
        elif kind in "Bb":
            ram += size
    return Size(flash=flash, ram=ram)


def link(objs: list[Path], elf: Path, libs: list[Path] = ()) -> Firmware:
    _run([tool("avr-gcc"), f"-mmcu={MCU}", "-Os", "-Wl,--gc-sections", *map(str, objs), *map(str, libs), "-lm",
          "-o", str(elf)], f"link of {elf.name}")
    hexfile = elf.with_suffix(".hex")
    _run([tool("avr-objcopy"), "-O", "ihex", "-R", ".eeprom", str(elf), str(hexfile)], "avr-objcopy")
    return Firmware(elf, hexfile, size_of(elf))


def compile_program(sources: list[Path], elf: Path, includes: list[Path], werror: set[str] = frozenset(),
                    extra: list[str] = ()) -> Firmware:
    """Bare-metal program (no Arduino core), e.g. the benchmark's cycle-count harness."""
    objs = [compile_object(s, elf.parent / "obj" / f"{s.name}.o", includes, s.name in werror, list(extra)) for s in sources]
    return link(objs, elf)


def compile_sketch(sketch: Path, build: Path | None = None) -> Firmware:
    """An arduino-cli sketch folder -> .elf/.hex (arduino-cli if installed, else avr-gcc + Debian core)."""
    sketch = Path(sketch).resolve()
    build = Path(build or sketch / "build").resolve()
    name = sketch.name
    if shutil.which("arduino-cli"):
        _run(["arduino-cli", "compile", "--fqbn", FQBN, "--warnings", "all", "--output-dir", str(build), str(sketch)],
             "arduino-cli compile")
        elf = build / f"{name}.ino.elf"
        return Firmware(elf, build / f"{name}.ino.hex", size_of(elf))
    core = core_library()
    includes = [sketch, ARDUINO_AVR / "cores" / "arduino", ARDUINO_AVR / "variants" / "mega"]
    generated = {f"{name}.ino", "qg_law.c"}
    sources = sorted(p for p in sketch.iterdir() if p.suffix in (".ino", ".c", ".cpp", ".S"))
    objs = [compile_object(s, build / f"{s.name}.o", includes, werror=s.name in generated) for s in sources]
    return link(objs, build / f"{name}.elf", [core])
