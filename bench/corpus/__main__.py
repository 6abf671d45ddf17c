"""``python -m bench.corpus make|run|score|ci``: the randomized corpus and its scorer.

    python -m bench.corpus make OUT --n 240 --seed S [--jobs N] [--families a,b] [--quick]
    python -m bench.corpus run OUT [--jobs N] [--subset K] [--inputs msh,vtu,inp]
                               [--json RESULT.json] [--timeout S] [-- meshcad options]
    python -m bench.corpus score CASE_DIR STEP_FILE [--report R.json]
    python -m bench.corpus ci OUT [--jobs N] [--floors FLOORS.json]
    python -m bench.corpus morph OUT [--jobs N] [--subset K] [--json R.json] [--no-compare]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

#: The CI subset: 20 quick cases of a fixed seed (neither 0 nor 1, the corpus seeds),
#: tagged and untagged inputs on alternate cases (3 minutes on 2 cores).
CI_SEED, CI_CASES, CI_INPUTS = 2, 20, ("msh", "vtu")


def _clean(obj):
    """JSON without NaN/inf (as null)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def _parser():
    p = argparse.ArgumentParser(prog="python -m bench.corpus",
                                description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("make", help="build N cases into OUT")
    m.add_argument("out", type=Path)
    m.add_argument("--n", type=int, default=240)
    m.add_argument("--seed", type=int, required=True)
    m.add_argument("--jobs", type=int, default=1)
    m.add_argument("--families", help="comma-separated family names (default all)")
    m.add_argument("--quick", action="store_true",
                   help="coarse meshes, a coarser truth, no Exodus/CalculiX files")
    r = sub.add_parser("run", help="reconstruct and score the cases of OUT")
    r.add_argument("out", type=Path)
    r.add_argument("--jobs", type=int, default=1)
    r.add_argument("--subset", type=int, help="a family-stratified subset of K cases")
    r.add_argument("--inputs", default="msh,vtu,inp,exo,frd",
                   help="input kinds: msh (tagged), vtu (untagged), inp, exo, frd")
    r.add_argument("--json", type=Path, help="write every run's figures here")
    r.add_argument("--timeout", type=float, default=900, help="seconds per meshcad run")
    r.add_argument("extra", nargs="*", help="after --: options for meshcad reconstruct")
    s = sub.add_parser("score", help="score one STEP file of a case")
    s.add_argument("case_dir", type=Path)
    s.add_argument("step", type=Path)
    s.add_argument("--report", type=Path)
    c = sub.add_parser("ci", help=f"make {CI_CASES} quick cases (seed {CI_SEED}), run, "
                                  "print the table")
    c.add_argument("out", type=Path)
    c.add_argument("--jobs", type=int, default=2)
    c.add_argument("--json", type=Path)
    c.add_argument("--floors", type=Path,
                   help="JSON {target: passes}: exit 1 if a target passes fewer runs")
    mo = sub.add_parser("morph", help="morph every case's cad.step by its tagged.msh, score "
                                      "it, beside reconstruct on the same file")
    mo.add_argument("out", type=Path)
    mo.add_argument("--jobs", type=int, default=1)
    mo.add_argument("--subset", type=int, help="a family-stratified subset of K cases")
    mo.add_argument("--json", type=Path)
    mo.add_argument("--timeout", type=float, default=900)
    mo.add_argument("--no-compare", action="store_true", help="skip the reconstruct runs")
    return p


def below_floors(summary, floors):
    """The targets whose pass count fell under its floor (a ratchet: the floors are the
    counts last measured, raised as the engine improves, never lowered to let a change
    in), as lines naming the target, the count and the floor."""
    out = []
    for name, floor in sorted(floors.items()):
        got = summary.get(name, {}).get("passed", 0)
        if got < floor:
            out.append(f"{name}: {got} runs pass, the floor is {floor}")
    return out


def _report(result, json_path):
    from .run import summary, table, worst

    runs = result["runs"]
    print()
    print(table(runs))
    print(worst(runs))
    result["summary"] = summary(runs)
    if json_path:
        json_path.write_text(json.dumps(_clean(result), indent=1) + "\n")
        print(f"\nwrote {json_path}")


def main(argv=None):
    args = _parser().parse_args(argv)
    if args.command == "make":
        from .make import make_corpus

        fams = args.families.split(",") if args.families else None
        res = make_corpus(args.out, n=args.n, seed=args.seed, jobs=args.jobs, families=fams,
                          quick=args.quick)
        return 0 if any(r["status"] == "ok" for r in res) else 1
    if args.command == "run":
        from .run import INPUTS, run_corpus

        inputs = args.inputs.split(",")
        bad = set(inputs) - set(INPUTS)
        if bad:
            print(f"unknown inputs {sorted(bad)}; known: {', '.join(INPUTS)}", file=sys.stderr)
            return 2
        res = run_corpus(args.out, jobs=args.jobs, k=args.subset, inputs=inputs,
                         extra=args.extra, timeout=args.timeout)
        _report(res, args.json)
        return 0
    if args.command == "morph":
        from .morph import failures, morph_table, run_morph_corpus

        res = run_morph_corpus(args.out, jobs=args.jobs, k=args.subset, timeout=args.timeout,
                               compare=not args.no_compare)
        print()
        print(morph_table(res["runs"]))
        print(failures(res["runs"]))
        if args.json:
            args.json.write_text(json.dumps(_clean(res), indent=1, default=str) + "\n")
            print(f"\nwrote {args.json}")
        return 0
    if args.command == "score":
        from .score import score_step

        print(json.dumps(_clean(score_step(args.case_dir, args.step, report=args.report)),
                         indent=1))
        return 0
    if args.command == "ci":
        from .make import make_corpus
        from .run import run_corpus

        t0 = time.perf_counter()
        make_corpus(args.out, n=CI_CASES, seed=CI_SEED, jobs=args.jobs, quick=True)
        res = run_corpus(args.out, jobs=args.jobs, inputs=CI_INPUTS, timeout=120,
                         alternate=True)
        _report(res, args.json)
        print(f"\nci: {time.perf_counter() - t0:.1f} s wall")
        if args.floors:
            low = below_floors(res["summary"], json.loads(args.floors.read_text()))
            for line in low:
                print(f"ci: below the floor: {line}", file=sys.stderr)
            return 1 if low else 0
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
