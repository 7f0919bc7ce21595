"""`quadgen sim`: fly the CasADi laws in the compiled simulator and write CSV/JSON/PNG."""
from __future__ import annotations

import json

from quadgen.commands._common import add_flight_arguments, add_law_argument, selected_laws


def register(sub) -> None:
    p = sub.add_parser("sim", help="simulate laws on a scenario (RK4 at 100 us), write CSV/JSON/PNG",
                       description="Fly the CasADi laws in the compiled simulator.")
    add_law_argument(p, default="all")
    add_flight_arguments(p, out_default="runs/sim")
    p.add_argument("--external", action="store_true", help="add external force disturbances (gusts) on the plant")
    p.add_argument("--no-disturbances", action="store_true", help="fly without the command-signal disturbances")
    p.set_defaults(func=run)


def run(args) -> int:
    from quadgen.codegen.laws import build_law
    from quadgen.codegen.sim.outputs import format_table, write_run
    from quadgen.codegen.model.params import load_config
    from quadgen.codegen.sim.scenarios import make_scenario
    from quadgen.codegen.sim import simulate

    cfg = load_config(args.params)
    scenario = make_scenario(args.scenario, external=args.external, disturbances=not args.no_disturbances)
    flights = [simulate(build_law(name, cfg, args.ctrl_rate), scenario, args.duration)
               for name in selected_laws(args.law)]
    summaries = write_run(flights, args.out, source="sim", config=cfg.source)
    if args.json:
        print(json.dumps([{"law": s["law"], **s["metrics"]} for s in summaries], indent=2))
    else:
        print(f"scenario {scenario.name}, {flights[0].ctrl_rate:g} Hz control, RK4 at 100 us; "
              f"errors after t > {scenario.settle_time:g} s; outputs in {args.out}/")
        print(format_table(summaries))
    return 0
