"""Shared by the emitter tests: host-compile a law's C and evaluate it beside CasADi."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from quadgen.codegen import hostbuild
from quadgen.codegen.emit.envelope import sample
from quadgen.codegen.sil import build_host_controller

N_POINTS = 10_000


def compare(law, numeric: str, tmp: Path, attitude: bool, n: int = N_POINTS, seed: int = 1):
    """(C outputs, CasADi outputs, valid flags) at n random points; outputs = command ++ memory_next."""
    exe = build_host_controller(law, numeric, tmp, sanitize=True)
    pts = sample(law, n, seed)
    ref = pts["attitude_reference"] if attitude else pts["reference"]
    u, mn, valid = hostbuild.batch(exe, pts["state"], ref, pts["memory"], attitude=attitude)
    fn = (law.attitude_step if attitude else law.step).map(n)
    ur, mr = (np.asarray(a).T for a in fn(pts["state"].T, ref.T, pts["memory"].T))
    return np.hstack([u, mn]), np.hstack([ur, mr]), valid
