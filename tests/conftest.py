import os
import sys

import pytest

# Native builds of the simulator are cached in ~/.cache/quadgen-tests (kept between runs) unless the user set a cache.
os.environ.setdefault("QUADGEN_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "quadgen-tests"))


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


def run_cli(*args, cwd=None, timeout=600):
    """Run the installed console script as a user would; returns CompletedProcess."""
    import subprocess
    return subprocess.run([sys.executable, "-m", "quadgen.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)
