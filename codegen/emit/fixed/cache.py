"""The fixed-point back end's analysis, cached on disk: it takes 10-25 s a law, and a build, a SIL
run or a bench of the same law repeats it with the same inputs.

The key is everything the analysis reads: the two Programs, the law's envelope as the analysis
sees it (cfixed's input ranges, difference ranges and output full scales, and its tunables: what a
bench or a test may replace), the banner, and the source of the back end itself (codegen/emit and
the templates), so a changed law, config or emitter computes anew. Entries are written atomically; one that cannot be read is computed again.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from pathlib import Path

import numpy as np

try:
    import fcntl
except ImportError:            # Windows: no lock, concurrent builds may analyse the same law twice
    fcntl = None

from quadgen.codegen.sim.native import cache_root
from quadgen.codegen.emit.fixed import backend as cfixed

# The whole emitter (its instruction walk, rewrites and ranges as well as the fixed back end), its
# templates and its verbatim runtime: an edit to any of them invalidates the cached analysis.
_EMIT = Path(__file__).parent.parent


def _code_digest() -> bytes:
    h = hashlib.sha256()
    for path in sorted(_EMIT.rglob("*")):
        if path.suffix in (".py", ".j2", ".h", ".inc") and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(_EMIT)).encode() + b"\0" + path.read_bytes())
    from quadgen.codegen.emit.render import override_digest
    h.update(override_digest())  # a user's templates (--templates) replace bundled ones
    return h.digest()


def _key(law, step, attitude, banner: str) -> str:
    envelope = ({k: (np.asarray(lo).tolist(), np.asarray(hi).tolist()) for k, (lo, hi) in cfixed.input_ranges(law).items()},
                sorted(cfixed.difference_ranges(law).items()), [np.asarray(v).tolist() for v in cfixed.output_full_scale(law)],
                [cfixed.BUDGET, cfixed.UPGRADE_SHARE, cfixed.DOWNGRADE_SLACK, cfixed.TABLE_FLASH, cfixed.FLOAT_OUT_REL,
                 cfixed.horizon_steps(law)])
    parts = (_code_digest(), repr(step).encode(), repr(attitude).encode(), repr(envelope).encode(),
             repr((law.name, law.command_names, law.memory_names)).encode(), banner.encode())
    return hashlib.sha256(b"\0".join(parts)).hexdigest()[:24]


def context(law, step, attitude, banner: str) -> dict:
    """cfixed.context, from the cache when the same inputs were analysed before."""
    folder = cache_root() / "fixed"
    path = folder / f"{law.name}_{_key(law, step, attitude, banner)}.pickle"
    ctx = _read(path)
    if ctx is not None:
        return ctx
    # one process analyses, the others (parallel builds, test workers) wait for its entry; the
    # kernel drops the lock of a process that dies
    try:
        if fcntl is None:
            raise OSError("no file locks")
        folder.mkdir(parents=True, exist_ok=True)
        lock = open(path.with_suffix(".lock"), "a")
    except OSError:
        return _compute(path, law, step, attitude, banner)
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        ctx = _read(path)
        return ctx if ctx is not None else _compute(path, law, step, attitude, banner)


def _read(path: Path) -> dict | None:
    try:
        return pickle.loads(path.read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ValueError):
        return None


def _compute(path: Path, law, step, attitude, banner: str) -> dict:
    folder = path.parent
    ctx = cfixed.context(law, step, attitude, banner)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, delete=False) as tmp:
            tmp.write(pickle.dumps(ctx))
        os.replace(tmp.name, path)  # a concurrent reader never sees half an entry
    except OSError:
        pass  # a read-only cache only costs the time
    return ctx
