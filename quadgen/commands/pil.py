"""`quadgen pil`: build the MEGA 2560 firmware, fly it in simavr (processor in the loop)."""
from __future__ import annotations

from quadgen.commands._common import (add_firmware_rate_argument, add_json_argument, add_law_argument,
                                      add_numeric_argument, add_out_argument, add_params_argument, add_templates_argument)
from quadgen.commands._numbers import STEP_DEGREES, number, rotation
from quadgen.codegen.build.platform import GROUND_SLOPE_MAX_DEG

GROUND_SLOPE_DEG = number(-GROUND_SLOPE_MAX_DEG, GROUND_SLOPE_MAX_DEG, low_open=False, what="a slope in degrees")

SCENARIO_MAX_S, SERVE_MAX_S = 120.0, 3600.0


def register(sub) -> None:
    from quadgen.pil.driver import SCENARIOS

    p = sub.add_parser("pil", help="processor in the loop: the real .elf in simavr, simulated MPU-6050, UART on a pty",
                       description="Build the firmware (generated law + MEGA platform), run it in simavr as an "
                                   "atmega2560 at 16 MHz against the plant in lock step, arm it over MAVLink and "
                                   "fly the scenario. Writes the sim CSV/JSON plus the firmware's telemetry log.")
    add_law_argument(p, allow_all=False)
    add_numeric_argument(p)
    p.add_argument("--scenario", choices=tuple(SCENARIOS), default="bench-pitch-step",
                   help="; ".join(f"{name}: {s.help} ({s.mode}-mode firmware)" for name, s in SCENARIOS.items()))
    p.add_argument("--duration", type=number(0, SERVE_MAX_S, what="a length in seconds"), metavar="S",
                   help="simulated seconds (default: " + ", ".join(
                       f"{name} {s.duration_s:g}" for name, s in SCENARIOS.items()) + "; flight mode from the take-off; "
                       f"at most {SCENARIO_MAX_S:g}; --serve: 60, at most {SERVE_MAX_S:g})")
    p.add_argument("--amplitude", type=STEP_DEGREES, default=10.0, metavar="DEG", help="step amplitude (default: 10 deg)")
    p.add_argument("--ground-slope", type=GROUND_SLOPE_DEG, default=0.0, metavar="DEG",
                   help="the ground the vehicle stands on before take-off, nose up positive; on the bench the "
                        "pitch the rig rests at (default: 0)")
    add_params_argument(p)
    add_firmware_rate_argument(p, what="loop rate built into the firmware")
    p.add_argument("--imu-mount", type=rotation, default="none", metavar="ROTATION",
                   help="how the simulated MPU-6050 sits on the frame, an ArduPilot board rotation in lower case "
                        "(default: none); the firmware flies it when [imu] rotation says the same")
    add_out_argument(p, "runs/pil")
    add_json_argument(p)
    p.add_argument("--serve", action="store_true",
                   help="no scenario: the board's UART on a pty for outside programs (quadgen telemetry/"
                        "experiment/level, pymavlink, MAVProxy); prints the pty path as the first line of "
                        "stdout, runs until --duration simulated seconds (default 60) or Ctrl-C, then writes "
                        "the flight CSV and the UART capture to --out (bench-* scenarios: the rig; hover: free)")
    p.add_argument("--no-auto-reset", action="store_true",
                   help="with --serve: the board's DTR auto-reset disabled (the 10 uF capacitor); by default "
                        "every open of the pty resets the board, as on a MEGA")
    add_templates_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from quadgen.codegen.sim.outputs import flight_summary, write_csv, write_json
    from quadgen.pil.driver import FAULT_BITS, SCENARIOS, PilError, build_firmware, run_pil

    if args.serve:
        return serve(args)
    if args.no_auto_reset:
        raise PilError("--no-auto-reset is a --serve option (a scenario's driver opens the pty once, at power-on)")
    if args.duration is not None and args.duration > SCENARIO_MAX_S:
        raise PilError(f"--duration {args.duration:g}: a scenario runs at most {SCENARIO_MAX_S:g} simulated s "
                       "(longer runs are --serve's)")
    spec = SCENARIOS[args.scenario]
    seed = args.scenario == "seed"
    out = Path(args.out)
    fw = build_firmware(args.law, args.numeric, args.params, args.ctrl_rate, out / "firmware", mode=spec.mode,
                        log=None if args.json else print)
    args.ctrl_rate = fw.rate_hz
    run_ = run_pil(args.law, args.numeric, args.scenario, args.duration, out=out, amplitude_deg=args.amplitude, fw=fw,
                   ground_slope_deg=args.ground_slope, imu_mount=args.imu_mount)
    flight = run_.flight
    stem = f"{flight.law}_{args.numeric}_{args.scenario}"
    write_csv(flight, out / f"{stem}.csv")
    metrics: dict[str, float] = {}
    if seed:
        metrics = seed_metrics(flight, fw.law, args.numeric, out / "sil")
    elif run_.step_time is not None:
        metrics = run_.step_response().as_dict()
    else:
        t_end = run_.disarm_time or flight.t[-1]
        tail = (flight.t >= t_end - 1.0) & (flight.t < t_end)
        metrics = {"rms_tilt_deg_last_1s_armed": float(np.degrees(np.sqrt(np.mean(
            flight.state[tail, 6] ** 2 + flight.state[tail, 7] ** 2))))}
    timing = {n: v for n in ("c_imu", "c_est", "c_law", "c_mix", "c_tlm", "c_loop")
              for _, v in run_.named(n)[-1:]}
    from quadgen.pil.driver import latest_faults
    faults = latest_faults(run_.telemetry)
    summary = flight_summary(flight, metrics, source="pil", numeric=args.numeric, firmware=str(fw.elf),
                             flash_bytes=fw.flash, ram_bytes=fw.ram, firmware_rate_hz=args.ctrl_rate,
                             arm_time_s=run_.arm_time, takeoff_time_s=run_.takeoff_time,
                             ground_slope_deg=run_.ground_slope_deg, step_time_s=run_.step_time,
                             loop_cycles_max=timing, overruns=(run_.named("ovr") or [(0, float("nan"))])[-1][1],
                             faults=[name for bit, name in FAULT_BITS.items() if faults & bit],
                             telemetry_frames=len(run_.telemetry), events=run_.events,
                             telemetry_log=str(out / f"{flight.law}_{fw.elf.stem}.tlog"))
    write_json(summary, out / f"{stem}.json")
    try:
        from quadgen.codegen.report.figures import pil_figure
        pil_figure(flight, run_.messages("ATTITUDE"), out / f"{stem}.png")
    except Exception as exc:  # a plot is a convenience; the CSV/JSON are the record
        print(f"note: no PNG ({exc})")
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        print(f"PIL: {flight.law} ({args.numeric}) on simavr atmega2560, firmware {args.ctrl_rate:g} Hz, "
              f"flash {fw.flash} B, RAM {fw.ram} B; scenario {args.scenario}; outputs in {out}/")
        for k, v in metrics.items():
            print(f"  {k} = {v:.4g}")
        print("  loop cycles (max/s): " + ", ".join(f"{k}={v:.0f}" for k, v in timing.items()))
    return 0


def serve(args) -> int:
    """`quadgen pil --serve`: the pty path first on stdout, then the run; the flight and the UART
    capture in --out."""
    import functools
    import json
    import sys
    from pathlib import Path

    from quadgen.codegen.sim.outputs import write_csv, write_json
    from quadgen.pil.driver import SCENARIOS, PilError, build_firmware, serve as serve_board

    spec = SCENARIOS[args.scenario]
    if spec.mode != "bench":
        raise PilError("--serve runs the bench or free flight (a bench-* scenario or hover): the seed's host "
                       "position stream would have to come from the outside program")
    duration = 60.0 if args.duration is None else args.duration
    out = Path(args.out)
    fw = build_firmware(args.law, args.numeric, args.params, args.ctrl_rate, out / "firmware", mode=spec.mode,
                        log=functools.partial(print, file=sys.stderr))
    rate = fw.rate_hz

    stem = f"{fw.law.name}_{args.numeric}_serve"
    out.mkdir(parents=True, exist_ok=True)

    def ready(pty: str) -> None:
        print(pty, flush=True)
        print(f"PIL board ({fw.law.name}, {args.numeric}, {rate:g} Hz) on {pty}; stock bootloader, auto-reset "
              f"{'off' if args.no_auto_reset else 'on (every open of the pty resets it)'}; "
              f"{duration:g} simulated s or Ctrl-C", file=sys.stderr, flush=True)
    run_ = serve_board(fw, duration, out / f"{stem}.uart.raw", bench=spec.rig,
                       auto_reset=not args.no_auto_reset, on_ready=ready, ground_slope_deg=args.ground_slope,
                       imu_mount=args.imu_mount,
                       log=lambda text: print(text, file=sys.stderr, flush=True))
    write_csv(run_.flight, out / f"{stem}.csv")
    st = run_.stats
    facts = {"reason": run_.reason, "sim_time_s": float(st["t_us"]) * 1e-6,
             "external_resets": int(st["external_resets"]), "pty_opens": int(st["pty_opens"]),
             "last_reset_s": float(st["reset_us"]) * 1e-6, "app_started_s": float(st["app_entry_us"]) * 1e-6,
             "uart_tx_bytes": int(st["uart_tx"]), "uart_rx_bytes": int(st["uart_rx"])}
    write_json(facts, out / f"{stem}.json")
    print(json.dumps(facts) if args.json else
          f"served {facts['sim_time_s']:.1f} simulated s ({run_.reason}); {facts['pty_opens']} opens of the pty; "
          f"the application last started {facts['app_started_s'] - facts['last_reset_s']:.3f} s after the last "
          f"reset; flight {out / (stem + '.csv')}, UART {out / (stem + '.uart.raw')}", flush=True)
    return 0                        # Ctrl-C is how a serve is meant to end


def seed_metrics(flight, law, numeric: str, workdir) -> dict[str, float]:
    """The seed's tracking metrics of the PIL flight beside SIL's (the same generated C on the host,
    perfect state, same rate and scenario, same duration): rms/max per axis and the 3-D RMS error
    after the settling time, the whole-flight 3-D RMS error and the convergence time."""
    import numpy as np

    from quadgen.codegen.sim.metrics import compute_metrics, position_error
    from quadgen.codegen.sim.scenarios import make_scenario
    from quadgen.codegen.sim.sil import sil_flight

    sil = sil_flight(law, numeric, make_scenario("seed"), workdir, duration=float(flight.t[-1]))
    out: dict[str, float] = {}
    for name, f in (("pil", flight), ("sil", sil)):
        m = compute_metrics(f)
        for k in ("rms_x", "rms_y", "rms_z", "max_x", "max_y", "max_z", "converge_time"):
            out[f"{name}_{k}"] = m[k]
        e2 = np.sum(position_error(f) ** 2, axis=1)
        out[f"{name}_rms_3d"] = float(np.sqrt(np.mean(e2[f.t > f.settle_time])))
        out[f"{name}_rms_3d_whole"] = float(np.sqrt(np.mean(e2)))
    return out
