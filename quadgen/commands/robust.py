"""`quadgen robust`: Monte Carlo over plant mismatch, wind, IMU noise and rotor lag (codegen/robust/__init__.py)."""
from __future__ import annotations

import json
from pathlib import Path

from quadgen.commands._common import add_json_argument, add_law_argument, add_out_argument, add_params_argument


def register(sub) -> None:
    p = sub.add_parser("robust", help="Monte Carlo: mismatched plant, gusty wind, IMU noise, rotor lag; success rates",
                       description="Fly N random draws of the true plant (and wind, noise) with each law on the "
                                   "seed scenario; results are appended to DIR/runs.jsonl as they finish, so an "
                                   "interrupted sweep resumes.")
    add_law_argument(p, default="all")
    p.add_argument("--runs", required=True, metavar="N", help="number of draws per law")
    p.add_argument("--mismatch", default="0.2", metavar="F",
                   help="true m, Ixx, Iyy, Izz, b, d uniform within +-F of the model (default 0.2)")
    p.add_argument("--wind", default="0", metavar="MPS", help="mean wind at 20 ft in m/s, with turbulence and gusts (default 0)")
    p.add_argument("--noise", action="store_true", help="IMU noise and bias on the angles and rates the law sees")
    p.add_argument("--rotor-lag", default="40", metavar="MS", help="rotor time constant uniform in 0..MS ms (default 40)")
    p.add_argument("--seed", default="0", metavar="K", help="sweep seed; run k is the same draw for any executor (default 0)")
    p.add_argument("--duration", metavar="S", help="flight length in seconds (default: the scenario's, 60 s)")
    add_params_argument(p)
    p.add_argument("--workers", metavar="W", help="local worker processes (default: all cores)")
    p.add_argument("--executor", default="local", metavar="local|dask://HOST:PORT",
                   help="where the runs fly (default: local multiprocessing pool)")
    add_out_argument(p, "runs/robust")
    add_json_argument(p)
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.codegen import robust
    from quadgen.codegen.robust.report import format_table
    from quadgen.errors import ConfigError

    # Every check before anything is written.
    runs = robust.parse_runs(args.runs)
    tau_ms = robust._finite("--rotor-lag", args.rotor_lag, 0.0, 1000.0)
    settings = robust.make_settings(mismatch=args.mismatch, wind=args.wind, noise=args.noise, seed=args.seed,
                                    duration=args.duration, tau_max=tau_ms / 1e3, params=args.params)
    workers = robust.parse_workers(args.workers)
    executor = robust.parse_executor(args.executor)
    laws = robust.selected(args.law)
    robust._config(settings.params)  # the configuration loads (ConfigError otherwise)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a folder")
    robust.check_executor(executor)

    summary = robust.sweep(settings, laws, runs, out, workers=workers, executor=executor,
                           progress=not args.no_progress)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_table(summary))
        print(f"\nruns in {out / robust.RUNS_FILE}; summary, table and box plot in {out}/")
    return 0
