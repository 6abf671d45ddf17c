"""Run ``meshcad reconstruct`` on the cases of a corpus, score each result, tabulate.

Each run is ``sys.executable -m meshcad_vtk.cli reconstruct IN -o OUT.step --report
R.json`` in a subprocess (one meshcad job, one BLAS thread, a timeout, stderr kept in
``<case>/runs/<kind>.stderr.txt``); the STEP file is then scored against the case's
truth (:mod:`.score`) and the targets evaluated (:mod:`.targets`). Runs go in parallel
over ``jobs`` processes.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .targets import TARGETS, evaluate

__all__ = ["INPUTS", "load_cases", "subset", "run_corpus", "table", "worst"]

#: Input kind -> file in the case folder.
INPUTS = {"msh": "tagged.msh", "vtu": "untagged.vtu", "inp": "deformed.inp",
          "exo": "exodus.exo", "frd": "ccx.frd"}
#: Characters of stderr kept in a run's record.
STDERR_TAIL = 600


def load_cases(out):
    """case.json of every case folder of a corpus, in folder order."""
    out = Path(out)
    return [json.loads(p.read_text()) for p in sorted(out.glob("*/case.json"))]


def subset(cases, k):
    """A deterministic, family-stratified subset of k cases: families taken in turn
    (sorted by name), each family's cases in folder order."""
    by_family = defaultdict(list)
    for c in cases:
        by_family[c["family"]].append(c)
    queues = [by_family[f] for f in sorted(by_family)]
    picked = []
    while len(picked) < min(k, len(cases)):
        for q in queues:
            if q and len(picked) < k:
                picked.append(q.pop(0))
    return sorted(picked, key=lambda c: c["id"])


def _run_one(task):
    """Reconstruct one input file, score it, evaluate the targets: the run's record."""
    from .score import Truth, fe_volume, score_step

    case_dir, kind, extra, timeout = task
    case_dir = Path(case_dir)
    case = json.loads((case_dir / "case.json").read_text())
    runs = case_dir / "runs"
    runs.mkdir(exist_ok=True)
    step, report = runs / f"{kind}.step", runs / f"{kind}.report.json"
    for p in (step, report):
        p.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "meshcad_vtk.cli", "reconstruct",
           str(case_dir / INPUTS[kind]), "-o", str(step), "--report", str(report), *extra]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        code, stderr = proc.returncode, proc.stderr
    except subprocess.TimeoutExpired as exc:
        code = "timeout"
        stderr = (exc.stderr or b"").decode(errors="replace") if isinstance(
            exc.stderr, bytes) else (exc.stderr or "")
    seconds = time.perf_counter() - t0
    (runs / f"{kind}.stderr.txt").write_text(stderr[-20000:])
    rec = dict(case=case["id"], family=case["family"], element=case["element"],
               order=case["order"], input=kind, exit=code, seconds=round(seconds, 2),
               stderr=stderr.strip()[-STDERR_TAIL:], report=None, score=None)
    if report.exists():
        rec["report"] = json.loads(report.read_text()).get("model")
    if kind == "frd":
        rec["mesh_volume"] = fe_volume(case_dir / INPUTS[kind])
    if step.exists():
        try:
            rec["score"] = score_step(case_dir, step, truth=Truth(case_dir))
            rec["score"].pop("mesh", None)  # in case.json already
        except Exception as exc:  # a file OCCT cannot read back is a result too
            rec["failure"] = f"scoring failed: {type(exc).__name__}: {exc}"
    else:
        last = stderr.strip().splitlines()[-1] if stderr.strip() else ""
        rec["failure"] = f"no STEP (exit {code}): {last[:300]}"
    rec["targets"] = evaluate(case, kind, rec)
    return rec


def run_corpus(out, *, jobs=1, k=None, inputs=("msh", "vtu", "inp", "exo", "frd"),
               extra=(), timeout=900, alternate=False, log=print):
    """Run every (case, input) of a corpus (or of a subset of k cases).

    With ``alternate``, case i runs only input ``inputs[i % len(inputs)]`` (the CI
    subset: every kind covered at a fraction of the time).

    Returns
    -------
    dict
        ``runs`` (one record per run: exit, seconds, stderr tail, the report's model
        block, the score, the targets with reasons), ``seconds``, ``cases``, ``inputs``.
    """
    out = Path(out)
    cases = load_cases(out)
    if k:
        cases = subset(cases, k)
    tasks = [(str(out / c["id"]), kind, list(extra), timeout)
             for i, c in enumerate(cases)
             for kind in ([inputs[i % len(inputs)]] if alternate else inputs)
             if (out / c["id"] / INPUTS[kind]).exists()]
    t0 = time.perf_counter()
    runs = []
    # One BLAS thread per process: the cores go to the parallel runs.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        results = pool.map(_run_one, tasks) if pool else map(_run_one, tasks)
        for rec in results:
            runs.append(rec)
            failed = [n for n, t in rec["targets"].items() if not t["ok"]]
            log(f"{rec['case']} {rec['input']}: exit {rec['exit']} in {rec['seconds']} s"
                + (f", failed {', '.join(failed)}" if failed else ""))
    finally:
        if pool:
            pool.shutdown()
    return dict(corpus=str(out), cases=[c["id"] for c in cases], inputs=list(inputs),
                extra=list(extra), seconds=round(time.perf_counter() - t0, 1), runs=runs)


def _rate(runs, name):
    got = [r["targets"][name]["ok"] for r in runs if name in r["targets"]]
    return (sum(got), len(got)) if got else None


def summary(runs):
    """Pass count, applicable count, rate and goal of every target over the runs."""
    out = {}
    for t in TARGETS:
        r = _rate(runs, t.name)
        if r:
            out[t.name] = dict(passed=r[0], n=r[1], rate=r[0] / r[1], goal=t.goal,
                               met=r[0] / r[1] >= t.goal, text=t.text)
    return out


def table(runs):
    """The markdown table: one row per (family, element, input), pass counts per target,
    then a totals row and the goals."""
    names = [t.name for t in TARGETS]
    head = ["family", "element", "input", "runs", "exit 0"] + names
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups = defaultdict(list)
    for r in runs:
        groups[(r["family"], r["element"], r["input"])].append(r)

    def row(label, rs):
        cells = list(label) + [str(len(rs)), f"{sum(r['exit'] == 0 for r in rs)}/{len(rs)}"]
        for n in names:
            rt = _rate(rs, n)
            cells.append("-" if rt is None else f"{rt[0]}/{rt[1]}")
        return "| " + " | ".join(cells) + " |"

    for key in sorted(groups):
        lines.append(row(key, groups[key]))
    lines.append(row(("**total**", "", ""), runs))
    rates = []
    for n in names:
        rt = _rate(runs, n)
        rates.append("-" if rt is None else f"{100 * rt[0] / rt[1]:.0f}%")
    lines.append("| **pass rate** | | | | | " + " | ".join(rates) + " |")
    lines.append("| **goal** | | | | | " + " | ".join(
        f"{100 * t.goal:.0f}%" for t in TARGETS) + " |")
    return "\n".join(lines)


def worst(runs, *, count=10):
    """The ``count`` worst failed runs per target (by severity), as markdown."""
    lines = []
    for t in TARGETS:
        failed = [r for r in runs if t.name in r["targets"] and not r["targets"][t.name]["ok"]]
        if not failed:
            continue
        failed.sort(key=lambda r: -r["targets"][t.name]["severity"])
        lines.append(f"\n**{t.name}** ({t.text}): {len(failed)} failed; worst:")
        for r in failed[:count]:
            sev = r["targets"][t.name]["severity"]
            lines.append(f"- `{r['case']}` {r['input']} ({r['element']}): "
                         f"{r['targets'][t.name]['reason']}"
                         + ("" if math.isinf(sev) else f" [severity {sev:.3g}]"))
    return "\n".join(lines)
