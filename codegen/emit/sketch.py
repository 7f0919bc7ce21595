"""Write the arduino-cli sketch folder of a law: DIR/<name>/<name>.ino, sketch.yaml, law C, platform sources."""
from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from quadgen.codegen.model.params import law_key

from quadgen.errors import EmitError

from quadgen.codegen.emit.render import render
from quadgen.codegen.emit.sources import banner, law_sources

FQBN = "arduino:avr:mega:cpu=atmega2560"
PLATFORM_SUFFIXES = (".c", ".h", ".cpp")


def sketch_name(law: str, numeric: str) -> str:
    return f"qg_{law_key(law)}_{numeric}"


def platform_dir() -> Path:
    return Path(str(resources.files("quadgen.firmware.arduino_mega")))


def platform_sources() -> list[Path]:
    """The firmware platform's sources (copied into every sketch beside the generated files)."""
    root = platform_dir()
    if not (root / "qg_platform.h").exists():
        raise EmitError(f"the firmware platform is missing ({root / 'qg_platform.h'}): reinstall quadgen")
    return sorted(p for p in root.iterdir() if p.suffix in PLATFORM_SUFFIXES)


def sketch_ino(law, numeric: str) -> str:
    """The .ino: the firmware platform's setup and loop."""
    return render("sketch.ino.j2", banner=banner(law.name, numeric, law.config))


def write_sketch(law, numeric: str, out: Path) -> Path:
    """Render the sketch folder under `out`; returns the folder. Existing generated files are replaced."""
    name = sketch_name(law.name, numeric)
    folder = Path(out) / name
    folder.mkdir(parents=True, exist_ok=True)
    files = law_sources(law, numeric)
    platform = platform_sources()
    # the platform's estimator, in the law's numeric back end
    from quadgen.codegen.emit.estimator_c import estimator_sources
    files.update(estimator_sources(law, numeric, banner(law.name, numeric, law.config, ".estimator_c")))
    from quadgen.codegen.build.services import services_header
    files["qg_mav_gen.h"] = services_header(law, banner(law.name, numeric, law.config))
    files[f"{name}.ino"] = sketch_ino(law, numeric)
    files["sketch.yaml"] = render("sketch.yaml.j2", banner=banner(law.name, numeric, law.config), fqbn=FQBN)
    for src in platform:
        if src.name in files:
            raise EmitError(f"firmware platform file {src.name} clashes with a generated file")
    for fname, text in files.items():
        (folder / fname).write_text(text, encoding="utf-8")
    for src in platform:
        shutil.copyfile(src, folder / src.name)
    # the platform's telemetry (and so arming) needs the mavgen headers beside it
    from quadgen.codegen.build.platform import prepare_sketch
    prepare_sketch(folder)
    return folder
