"""`quadgen frame`: a top view of the configured frame (motors, pins, spins, the IMU's axes)."""
from __future__ import annotations

from quadgen.commands._common import add_params_argument


def register(sub) -> None:
    p = sub.add_parser("frame", help="draw the frame from above: motor numbers, ESC pins, spins, the IMU's mounting",
                       description="A top view of [quad] frame with each motor's number, place, ESC pin and spin "
                                   "direction, and the IMU chip's axes as [imu] rotation mounts it: check the build "
                                   "against it before the first spin-up.")
    add_params_argument(p)
    p.add_argument("--out", metavar="PNG", default="frame.png", help="the picture (default: frame.png)")
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.codegen import model
    from quadgen.codegen.report.framepic import frame_figure
    from quadgen.codegen.model.params import load_config

    cfg = load_config(args.params)
    path = frame_figure(cfg.frame, cfg.imu["rotation"], args.out)
    rot = cfg.imu["rotation"]
    print(f"frame {cfg.frame}, IMU {rot}: {path}")
    for r in model.FRAMES[cfg.frame].rotors:
        print(f"  motor {r.number}: {r.place:<12} pin D{r.pin}  {'clockwise' if r.spin > 0 else 'counter-clockwise'}")
    return 0
