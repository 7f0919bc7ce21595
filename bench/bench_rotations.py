"""Every IMU mounting flown: for each of ArduPilot's board rotations that [imu] rotation offers, the
firmware built with it and the simulated chip mounted the same way fly the PIL bench pitch step.

    python bench/bench_rotations.py [--law smc] [--numeric float] [--json] [ROTATION ...]

The suite flies a representative four (tests/pil/test_pil_imu.py); this flies all of them (a
firmware build and a 6.5 s flight each: about a minute a rotation on the 2-core machine). Per
rotation: whether it armed, the pitch it settled at after the 10 deg step (mean from 1.5 s after
the step), the largest roll after the step, and the step's overshoot and rise time
(quadgen.codegen.sim.stepresponse)."""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadgen.codegen.model.imu import ROTATION_NAMES
from quadgen.codegen.model.params import default_config_path
from quadgen.codegen.sim.stepresponse import step_metrics
from quadgen.pil.driver import PilError, build_firmware, run_pil


def fly(rotation: str, law: str, numeric: str, folder: Path) -> dict:
    params = folder / f"{rotation}.toml"
    params.write_text(re.sub(r'^rotation = "none"', f'rotation = "{rotation}"', default_config_path().read_text(),
                             count=1, flags=re.M))
    fw = build_firmware(law, numeric, str(params), 250.0, folder / rotation)
    try:
        run = run_pil(law, numeric, "bench-pitch-step", duration=6.5, fw=fw, imu_mount=rotation)
    except PilError as exc:
        return {"rotation": rotation, "armed": False, "error": " ".join(str(exc).split())}
    f = run.flight
    after = f.t >= run.step_time + 1.5
    m = step_metrics(f.t, f.state[:, 7], run.amplitude, t_step=run.step_time)
    return {"rotation": rotation, "armed": True,
            "pitch_settled_deg": float(np.degrees(f.state[after, 7]).mean()),
            "roll_max_deg": float(np.degrees(np.abs(f.state[f.t >= run.step_time, 6])).max()),
            "overshoot_pct": float(m.overshoot_pct), "rise_s": float(m.rise_time)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rotations", nargs="*", help="default: every rotation")
    ap.add_argument("--law", default="smc")
    ap.add_argument("--numeric", default="float")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    unknown = [r for r in args.rotations if r not in ROTATION_NAMES]
    if unknown:
        print(f"bench_rotations: unknown rotation {unknown[0]!r}: one of {', '.join(ROTATION_NAMES)}", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for rotation in args.rotations or ROTATION_NAMES:
            row = fly(rotation, args.law, args.numeric, Path(tmp))
            rows.append(dict(row, law=args.law, numeric=args.numeric))
            if not args.json:
                print(rotation, "did not arm: " + row["error"] if not row["armed"] else
                      f"pitch {row['pitch_settled_deg']:.2f} deg, |roll| <= {row['roll_max_deg']:.2f} deg, "
                      f"overshoot {row['overshoot_pct']:.1f} %, rise {row['rise_s']:.3f} s", flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
