"""What an uncorrected ESC curve costs, in PIL: the simulated ESCs and motors have a thrust curve
(T = (1 - e) u + e u^2 above a start pulse, e = 0.65, start 1100 us) and the firmware's map is
either the linear default or the matching [firmware] thrust_expo / spin_min_us.

    python bench/bench_esc_curve.py [--law smc] [--numeric float]

Prints, per firmware map: the bench pitch step (overshoot, rise time, steady-state error) and the
hover scenario (free flight at the hover thrust command: height and vertical speed after 3 s)."""
from __future__ import annotations

import argparse
import math
import re
import tempfile
from pathlib import Path

import numpy as np

from quadgen.codegen.model.esc import EscModel
from quadgen.codegen.model.params import default_config_path
from quadgen.codegen.sim.stepresponse import step_metrics
from quadgen.pil.driver import build_firmware, run_pil

EXPO, START = 0.65, 1100


def config(folder: Path, matched: bool) -> str:
    text = default_config_path().read_text()
    if matched:
        text = re.sub(r"^thrust_expo = \S+", f"thrust_expo = {EXPO}", text, count=1, flags=re.M)
        text = re.sub(r"^spin_min_us = \S+", f"spin_min_us = {START}", text, count=1, flags=re.M)
    path = folder / f"esc_{'matched' if matched else 'linear'}.toml"
    path.write_text(text)
    return str(path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--law", default="smc")
    ap.add_argument("--numeric", default="float")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for label, matched, curved in (("linear ESC, linear map", False, False),
                                       ("curved ESC, linear map (uncorrected)", False, True),
                                       ("curved ESC, matching map", True, True)):
            esc_us = (1000, 2000)
            esc = EscModel(esc_us, START, EXPO) if curved else None
            params = config(folder, matched)
            rows = []
            for scenario in ("bench-pitch-step", "hover"):
                fw = build_firmware(args.law, args.numeric, params, None, folder / f"fw_{matched}_{scenario}",
                                    mode="bench")
                run = run_pil(args.law, args.numeric, scenario, 4.0, fw=fw, esc=esc)
                f = run.flight
                if scenario == "hover":
                    k = np.searchsorted(f.t, f.t[-1] - 0.06)
                    rows.append(f"hover: z {f.state[k, 2] * 100:+.1f} cm, vz {f.state[k, 5]:+.2f} m/s at the end")
                else:
                    m = step_metrics(f.t, f.state[:, 7], run.amplitude, t_step=run.step_time)
                    rows.append(f"pitch step 10 deg: overshoot {m.overshoot_pct:.1f} %, rise {m.rise_time:.3f} s, "
                                f"steady error {math.degrees(m.ss_error):+.2f} deg")
            print(f"{label}: " + "; ".join(rows))


if __name__ == "__main__":
    main()
