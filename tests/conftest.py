import os
import sys

import pytest

# Native builds of the simulator are cached in ~/.cache/quadgen-tests (kept between runs) unless the user set a cache.
os.environ.setdefault("QUADGEN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "quadgen-tests"))


# Scheduling on workers (scripts/test.sh: pytest-xdist --dist loadgroup): a module is one unit of
# work, so its module-scoped boards and builds are made once, unless its tests name a group of their
# own (@pytest.mark.xdist_group: one booted board's tests, or one long flight) so that two workers
# share a long file. Units start longest first, as estimated from the marks in seconds on one
# core (@pytest.mark.long(minutes), slow, other): a long test left for the end would finish the run
# alone.
WEIGHT_SLOW, WEIGHT_OTHER = 20, 1
_GROUP = pytest.StashKey[str]()


def _weight(item) -> float:
    long = item.get_closest_marker("long")
    if long:
        return 60.0 * (long.args[0] if long.args else 2)
    return WEIGHT_SLOW if item.get_closest_marker("slow") else WEIGHT_OTHER


@pytest.hookimpl(trylast=True)   # after pytest's own order (module-scoped parameters kept together)
def pytest_collection_modifyitems(config, items):
    groups: dict[str, float] = {}
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
        name = "_".join(sorted({str(m.args[0] if m.args else m.kwargs.get("name", "default"))
                                for m in item.iter_markers("xdist_group")}))
        item.stash[_GROUP] = name
        groups[name] = groups.get(name, 0) + _weight(item)
    items.sort(key=lambda item: -groups[item.stash[_GROUP]])   # stable: each group's own order kept



@pytest.fixture(autouse=True)
def _signals_left_as_found():
    """A test leaves Ctrl-C as it found it: an ignored or blocked SIGINT is inherited by every
    process the worker starts afterwards (a later test's Ctrl-C would never arrive)."""
    import signal
    before = signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, [])
    yield
    after = signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, [])
    assert after == before, f"SIGINT handler/mask changed by this test: {before} -> {after}"


@pytest.fixture(scope="session")
def config():
    from quadgen.codegen.model.params import load_config
    return load_config()


@pytest.fixture(scope="session")
def laws(config):
    from quadgen.codegen.laws import LAWS, build_law
    return {name: build_law(name, config) for name in LAWS}


@pytest.fixture(scope="session")
def example_law(tmp_path_factory):
    """The documented example law (docs/examples/my_law.py) copied to a temporary folder outside the
    package; a law's name is registered once per process, so every test shares this copy."""
    import shutil
    from pathlib import Path
    path = tmp_path_factory.mktemp("user_law") / "my_law.py"
    shutil.copyfile(Path(__file__).parent.parent / "docs" / "examples" / "my_law.py", path)
    return path


def sigint_default():
    """preexec_fn of a child a test will Ctrl-C: SIGINT at its default whatever the run's own (a
    run started in the background by a non-interactive shell ignores SIGINT, and an ignored signal
    is inherited across exec, so the child would never see the Ctrl-C)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_cli(*args, cwd=None, timeout=600):
    """Run the installed console script as a user would; returns CompletedProcess."""
    import subprocess
    return subprocess.run([sys.executable, "-m", "quadgen.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)
