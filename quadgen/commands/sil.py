"""`quadgen sil`: fly the generated C (host-compiled) against the simulator's plant; same outputs as `sim`."""
from __future__ import annotations

from quadgen.commands._common import add_templates_argument, add_flight_arguments, add_law_argument, add_numeric_argument


def register(sub) -> None:
    p = sub.add_parser("sil", help="software in the loop: the generated C, host-compiled, against the plant",
                       description="Compile the generated law C for the host and fly it in closed loop "
                                   "against the Python/CasADi plant at the controller rate.")
    add_law_argument(p, allow_all=False)
    add_numeric_argument(p)
    add_flight_arguments(p, out_default="runs/sil")
    p.add_argument("--sanitize", action="store_true", help="compile with -fsanitize=undefined,address")
    add_templates_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    from pathlib import Path

    from quadgen.codegen.laws import build_law
    from quadgen.codegen.sim.outputs import format_table, write_run
    from quadgen.codegen.model.params import load_config
    from quadgen.codegen.sim.scenarios import make_scenario
    from quadgen.codegen.sim.sil import sil_flight

    cfg = load_config(args.params)
    law = build_law(args.law, cfg, args.ctrl_rate)
    scenario = make_scenario(args.scenario)
    out = Path(args.out)
    flight = sil_flight(law, args.numeric, scenario, out / "c" / f"{law.name}_{args.numeric}", args.duration,
                        sanitize=args.sanitize)
    summaries = write_run([flight], out, source="sil", config=cfg.source, numeric=args.numeric)
    if args.json:
        print(json.dumps([{"law": s["law"], "numeric": args.numeric, **s["metrics"]} for s in summaries], indent=2))
    else:
        print(f"SIL: {law.name} ({args.numeric} C), scenario {scenario.name}, {law.ctrl_rate:g} Hz; outputs in {out}/")
        print(format_table(summaries))
    return 0
