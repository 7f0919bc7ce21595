"""The AVR object cache: a compile is reused only when the compiler, its flags and every byte the
preprocessor reads are the same; a changed header is a new compile."""
import os
import shutil

import pytest

from quadgen.codegen.build import avr as avrbuild

pytestmark = pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc not installed")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("QUADGEN_OBJ_CACHE", raising=False)
    return tmp_path / "xdg" / "quadgen" / "avr-obj"


def _sources(root, value):
    root.mkdir(parents=True, exist_ok=True)
    (root / "k.h").write_text(f"#define K {value}\n")
    (root / "f.c").write_text('#include "k.h"\nint f(int x) { return x * K; }\n')
    return root / "f.c"


def test_same_sources_in_another_folder_reuse_the_object(cache, tmp_path):
    a = avrbuild.compile_object(_sources(tmp_path / "a", 3), tmp_path / "a.o", [tmp_path / "a"], werror=True)
    assert len(list(cache.iterdir())) == 1
    b = avrbuild.compile_object(_sources(tmp_path / "b", 3), tmp_path / "b.o", [tmp_path / "b"], werror=True)
    assert len(list(cache.iterdir())) == 1 and a.read_bytes() == b.read_bytes()


def test_a_changed_header_or_flag_is_compiled_again(cache, tmp_path):
    src = _sources(tmp_path / "s", 3)
    first = avrbuild.compile_object(src, tmp_path / "1.o", [src.parent], werror=True).read_bytes()
    _sources(tmp_path / "s", 5)  # only the header changes
    second = avrbuild.compile_object(src, tmp_path / "2.o", [src.parent], werror=True).read_bytes()
    avrbuild.compile_object(src, tmp_path / "3.o", [src.parent], werror=True, extra=["-DUNUSED=1"])
    assert first != second and len(list(cache.iterdir())) == 3


def test_the_cache_can_be_switched_off(cache, tmp_path, monkeypatch):
    monkeypatch.setenv("QUADGEN_OBJ_CACHE", "off")
    avrbuild.compile_object(_sources(tmp_path / "s", 3), tmp_path / "1.o", [tmp_path / "s"], werror=True)
    assert not cache.exists() or not any(cache.iterdir())


def test_a_compile_error_is_still_reported(cache, tmp_path):
    src = tmp_path / "bad.c"
    src.write_text("int f(void) { return undefined_name; }\n")
    with pytest.raises(avrbuild.ToolchainError, match="avr compile of bad.c failed"):
        avrbuild.compile_object(src, tmp_path / "bad.o", [tmp_path], werror=True)
    assert not cache.exists() or not any(cache.iterdir())


def test_mavgen_runs_once_and_each_sketch_gets_its_whole_output(cache, tmp_path, monkeypatch):
    """The MAVLink headers beside a sketch: generated once into the cache, then copied; each copy
    is what mavgen writes (the cache switched off runs it into the folder itself) and is the
    sketch's own."""
    import filecmp
    from quadgen.codegen.build import platform
    runs = []
    real = platform._run_mavgen
    monkeypatch.setattr(platform, "_run_mavgen", lambda out: runs.append(out) or real(out))
    a, b = platform.generate_mavlink(tmp_path / "a"), platform.generate_mavlink(tmp_path / "b")
    assert len(runs) == 1 and len(list((cache.parent / "mavlink").iterdir())) == 1
    monkeypatch.setenv("QUADGEN_OBJ_CACHE", "off")
    own = platform.generate_mavlink(tmp_path / "own")
    assert runs[-1] == own and len(runs) == 2
    for copy in (a, b):
        cmp = filecmp.dircmp(own, copy)
        assert not (cmp.left_only or cmp.right_only or cmp.diff_files) and set(cmp.subdirs) == {"common", "standard", "minimal"}
        for sub in cmp.subdirs.values():
            assert not (sub.left_only or sub.right_only or sub.diff_files)
        assert filecmp.cmp(own / "common" / "common.h", copy / "common" / "common.h", shallow=False)
    (a / "common" / "mavlink.h").write_text("edited")
    assert (b / "common" / "mavlink.h").read_text() != "edited"
