"""`quadgen emit`: any CasADi Function plus its inputs' ranges -> float or fixed-point C (codegen/emit/anyfn.py)."""
from __future__ import annotations

from quadgen.commands._common import add_templates_argument
from quadgen.commands._numbers import count


def register(sub) -> None:
    p = sub.add_parser("emit", help="any CasADi Function + its inputs' ranges -> float or fixed-point C, header, report",
                       description="Emit a CasADi SX Function (FILE.casadi from Function.save, or MODULE.py:NAME) "
                                   "as straight-line C with the laws' back ends; the fixed back end states each "
                                   "output's error bound for inputs inside the ranges.")
    p.add_argument("function", metavar="FUNCTION", help="FILE.casadi or MODULE.py:NAME (a Function or a callable returning one)")
    p.add_argument("--ranges", required=True, metavar="TOML",
                   help="per input: name = [lo, hi] (every element) or [[lo, hi], ...] (one pair per element)")
    p.add_argument("--numeric", choices=("float", "fixed"), default="fixed", help="numeric back end (default: fixed)")
    p.add_argument("--prefix", default=None, metavar="NAME", help="C prefix (default: the function's name)")
    p.add_argument("--out", metavar="DIR", default="emit", help="output folder (default: emit)")
    p.add_argument("--check", type=count(10_000_000, "a number of points"), metavar="N",
                   help="compile the host harness and compare N random points of the ranges with CasADi")
    p.add_argument("--json", action="store_true", help="with --check: print the check as JSON")
    add_templates_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    from quadgen.atomic import atomic_write
    from quadgen.codegen.emit import anyfn
    from quadgen.errors import ToolchainError

    fn = anyfn.load_function(args.function)
    ranges = anyfn.load_ranges(args.ranges, fn)
    emitted = anyfn.emit(fn, ranges, args.numeric, args.prefix or fn.name(), Path(args.function).name)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in emitted.files.items():
        with atomic_write(out / name) as handle:
            handle.write(text)
    prefix = args.prefix or fn.name()
    print(f"{fn.name()} ({args.numeric}): " + ", ".join(sorted(emitted.files)) + f" in {out}/")
    if not args.check:
        return 0
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise ToolchainError("--check needs a host C compiler: install gcc")
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "harness"
        done = subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Wdouble-promotion", "-Werror", f"-I{out}",
                               str(out / f"{prefix}.c"), str(out / f"{prefix}_harness.c"), "-lm", "-o", str(exe)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise ToolchainError(f"host compile of {out / (prefix + '.c')} failed: {' '.join(done.stderr.split())[:300]}")
        rows = anyfn.check(fn, emitted, exe, args.check)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        what = "stated bound" if args.numeric == "fixed" else f"limit {anyfn.FLOAT_REL_LIMIT:g} x range"
        print(f"--check {args.check} random points of the ranges, against CasADi ({what}):")
        for r in rows:
            worst = max(r["worst_error"])
            print(f"  {r['output']}: worst |error| {worst:.3g}, at most {r['worst_share']:.3f} of its bound"
                  f" ({'within' if r['within'] else 'OUTSIDE'})")
    return 0 if all(r["within"] for r in rows) else 1
