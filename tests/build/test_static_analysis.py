"""cppcheck over the generated law (both back ends) and the firmware platform (bench mode for every
law, flight mode once): no findings (warning, style, performance, portability), as the sketch
`quadgen build` renders it."""
import shutil
import subprocess

import pytest

from quadgen.codegen.laws import LAWS


def _law(laws, law_name, mode):
    if mode == "bench":
        return laws[law_name]
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.model.params import load_config, with_firmware_mode
    return build_law(law_name, with_firmware_mode(load_config(), mode), 500.0)


@pytest.mark.parametrize("numeric", ["float", "fixed"])
@pytest.mark.parametrize("law_name, mode", [(law, "bench") for law in LAWS] + [("smc", "flight")])
def test_cppcheck_finds_nothing(laws, tmp_path, law_name, mode, numeric):
    if shutil.which("cppcheck") is None:
        pytest.skip("cppcheck not installed (scripts/setup.sh installs it)")
    from quadgen.codegen.emit.sketch import write_sketch
    folder = write_sketch(_law(laws, law_name, mode), numeric, tmp_path)
    sources = sorted(str(p.name) for p in folder.glob("*.c"))
    assert "qg_law.c" in sources and "qg_platform.c" in sources
    done = subprocess.run(["cppcheck", "--enable=warning,style,performance,portability", "--std=c99",
                           "--inline-suppr", "--quiet", "--error-exitcode=1", "--suppress=missingIncludeSystem",
                           "-D__AVR_ATmega2560__", "-DF_CPU=16000000L", "-I.", "-Imavlink", *sources],
                          cwd=folder, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0 and done.stderr.strip() == "", done.stderr
