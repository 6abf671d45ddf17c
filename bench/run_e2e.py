"""End-to-end time of ``meshcad reconstruct`` per stage, with peak memory, vs a faceted STEP.

    .venv/bin/python bench/run_e2e.py [--sizes 10000 30000 100000 150000] [--jobs 1 2 auto]
        [--output-ext .step|.vtu] [--repeat 1] [--no-samples] [--inputs FILE ...]
        [--peer-max 40000] [--peer-timeout 180] [--json OUT]

Inputs: the sample parts (``sample_data/``: pipe bend and L-bracket as tet4 and tet10 .msh,
the CalculiX block .frd) and refined pipe bends with about ``--sizes`` boundary triangles
(``bench/refined.py``, cached in ``bench/.cache/refined/``, made on first use).

For each input, each in a fresh child process:

- ours: ``meshcad reconstruct IN -o OUT --report R.json [--jobs N]``; the stage seconds
  come from the report's ``timings`` (whatever keys it has; printed in the order read,
  faces, insertion, fit, brep, step, then the others), the wall time is the child's
  (interpreter start and imports included), the peak RSS is the child's own ``ru_maxrss``
  (``os.wait4`` in a small launcher process, see ``run_child``). With ``--output-ext .step`` and a CLI that does not take .step yet,
  the run falls back to .vtu and says so; ``--jobs`` is passed only when the CLI has it.
- the floor: ``meshio.read(IN)`` alone (timed inside the child; the .frd, which meshio
  does not read, by meshcad's own reader, marked ``*``).
- the peer: the same boundary triangles as a faceted STEP (``bench/peers/faceted_step.py``:
  a planar face per triangle, OCCT sewing, solid, STEPControl_Writer), up to
  ``--peer-max`` triangles and ``--peer-timeout`` seconds (its sewing grows faster than
  linearly); ``peer/ours`` is its wall time over ours, in the same run.

The growth is the slope of a least-squares line through (log triangles, log time) over the
refined inputs (one part, one field, so only the size changes): 1.0 is linear.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
if ROOT not in sys.path:
    sys.path.append(ROOT)

import numpy as np  # noqa: E402

VENV = os.path.join(ROOT, ".venv", "bin")
MESHCAD = os.path.join(VENV, "meshcad")
PYTHON = os.path.join(VENV, "python") if os.path.exists(os.path.join(VENV, "python")) \
    else sys.executable
PEER = os.path.join(HERE, "peers", "faceted_step.py")
SAMPLES = ("pipe_bend_tet4.msh", "pipe_bend_tet10.msh", "l_bracket_tet4.msh",
           "l_bracket_tet10.msh", "block_hole_ccx.frd")
STAGE_ORDER = ("read", "faces", "insertion", "fit", "brep", "step")
TOTAL_KEYS = ("total", "wall", "elapsed")  # whole-run times, if a report has them
#: Issue 3: at least 100,000 boundary triangles end to end in under 20 s with --jobs 2.
TARGET = (100_000, 20.0, 2)

_MESHIO_FLOOR = r"""
import contextlib, io, json, sys, time
path = sys.argv[1]
t0 = time.perf_counter()
if path.lower().endswith(".frd"):
    from meshcad_vtk.io import read_fe
    read_fe(path); how = "meshcad_vtk.read_fe"
else:
    import meshio
    with contextlib.redirect_stdout(io.StringIO()):
        meshio.read(path)
    how = "meshio.read"
print(json.dumps({"seconds": time.perf_counter() - t0, "how": how}))
"""


# ----------------------------------------------------------------------------- children

# A small launcher between the harness and each measured child: it forks (from its own
# few-MB process) and execs the command, then reports the child's wait4 rusage. Spawning
# the command straight from the harness would not do: Python spawns with vfork, and Linux
# carries the spawning process's RSS high-water mark across exec into ru_maxrss, so every
# child would report at least the harness's own size.
_LAUNCHER = r"""
import json, os, sys, time
out = sys.argv[1]
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    try:
        os.execvp(sys.argv[2], sys.argv[2:])
    finally:
        os._exit(127)
_, status, ru = os.wait4(pid, 0)
wall = time.perf_counter() - t0
with open(out, "w") as fh:
    json.dump({"status": status, "wall": wall, "maxrss_kb": ru.ru_maxrss}, fh)
"""


def run_child(cmd, *, timeout=None, cwd=None):
    """Run ``cmd`` in a fresh child; returns dict(rc, wall, maxrss_mb, stdout, stderr).

    ``maxrss_mb`` is that child's own peak RSS (``ru_maxrss`` from ``os.wait4`` in
    ``_LAUNCHER``), ``wall`` its wall time from fork to exit. On timeout the child's whole
    process group is killed and rc is None.
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, \
            tempfile.TemporaryDirectory() as tmp:
        usage_file = os.path.join(tmp, "usage.json")
        proc = subprocess.Popen([sys.executable, "-S", "-E", "-c", _LAUNCHER, usage_file,
                                 *cmd], stdout=out, stderr=err, cwd=cwd,
                                start_new_session=True)
        try:
            proc.wait(timeout=timeout)
            killed = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the launcher's own group: it and its child
            proc.wait()
            killed = True
        out.seek(0)
        err.seek(0)
        res = {"stdout": out.read().decode(errors="replace"),
               "stderr": err.read().decode(errors="replace")}
        try:
            with open(usage_file) as fh:
                u = json.load(fh)
        except (OSError, json.JSONDecodeError):
            u = None
        if killed or u is None:
            return {**res, "rc": None, "wall": float("nan"), "maxrss_mb": float("nan")}
        return {**res, "rc": os.waitstatus_to_exitcode(u["status"]), "wall": u["wall"],
                "maxrss_mb": u["maxrss_kb"] / 1024.0}


def _last_json(text):
    for line in reversed(text.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                continue
    return None


def cli_features():
    """What today's CLI takes: {'step': bool, 'jobs': bool} from ``reconstruct --help``."""
    r = run_child([MESHCAD, "reconstruct", "--help"], timeout=60)
    text = r["stdout"] + r["stderr"]
    return {"step": ".step" in text.lower(), "jobs": "--jobs" in text}


def run_ours(path, workdir, *, ext, jobs, features):
    """One ``meshcad reconstruct`` in a child; returns the row (status, timings, wall, ...)."""
    base = os.path.join(workdir, os.path.splitext(os.path.basename(path))[0])
    used_ext = ext if (ext != ".step" or features["step"]) else ".vtu"
    if jobs != 1 and not features["jobs"]:
        return {"status": "n/a", "error": "the CLI has no --jobs yet"}
    cmd = [MESHCAD, "reconstruct", path, "-o", base + used_ext, "--report", base + ".json"]
    if features["jobs"]:
        cmd += ["--jobs", str(jobs)]
    r = run_child(cmd)
    if r["rc"] == 2 and used_ext == ".step":
        # The help mentioned .step but the CLI refused it: fall back, say so.
        used_ext = ".vtu"
        cmd[cmd.index(base + ".step")] = base + used_ext
        r = run_child(cmd)
    row = {"wall": r["wall"], "maxrss_mb": r["maxrss_mb"], "rc": r["rc"], "output": used_ext}
    if r["rc"] not in (0, 3):
        row.update(status="failed", error=(r["stderr"].strip().splitlines() or ["?"])[-1])
        return row
    try:
        with open(base + ".json") as fh:
            rep = json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        row.update(status="failed", error=f"report: {exc}")
        return row
    model = rep.get("model", {})
    row.update(status="ok" if r["rc"] == 0 else "partial",
               timings={k: float(v) for k, v in rep.get("timings", {}).items()},
               faces=model.get("faces"), faces_failed=model.get("faces_failed"),
               tolerance_missed=model.get("tolerance_missed"), model=model,
               bytes=os.path.getsize(base + used_ext))
    return row


def run_floor(path):
    r = run_child([PYTHON, "-c", _MESHIO_FLOOR, path], timeout=600)
    j = _last_json(r["stdout"])
    if r["rc"] != 0 or j is None:
        return {"status": "failed", "error": (r["stderr"].strip().splitlines() or ["?"])[-1]}
    return {"status": "ok", "seconds": j["seconds"], "how": j["how"], "wall": r["wall"],
            "maxrss_mb": r["maxrss_mb"]}


def run_peer(path, workdir, *, timeout):
    out = os.path.join(workdir, "faceted.step")
    r = run_child([PYTHON, PEER, path, out], timeout=timeout)
    if r["rc"] is None:
        return {"status": "timeout", "error": f"killed after {timeout:.0f} s"}
    j = _last_json(r["stdout"])
    if j is None or j.get("status") != "ok":
        err = j.get("error") if j else (r["stderr"].strip().splitlines() or ["?"])[-1]
        return {"status": "failed", "error": err}
    return {**j, "wall": r["wall"], "maxrss_mb": r["maxrss_mb"]}


# ----------------------------------------------------------------------------- helpers

def mesh_counts(path):
    """(linear boundary triangles meshcad sees, volume cells) of an FE result."""
    from meshcad_vtk.core.topology.boundary import boundary_surface
    from meshcad_vtk.io import read_fe

    mesh = read_fe(path)
    cells = sum(len(v) for v in mesh.volume_cells.values())
    return int(len(boundary_surface(mesh).triangles)), int(cells)


def loglog_slope(sizes, times):
    """Slope of log(time) against log(N); nan with fewer than two positive times."""
    pairs = [(n, t) for n, t in zip(sizes, times) if t is not None and np.isfinite(t) and t > 0]
    if len(pairs) < 2:
        return float("nan")
    n, t = np.log(np.array(pairs, dtype=float)).T
    return float(np.polyfit(n, t, 1)[0])


def _median_row(rows):
    """Median wall and stage seconds over repeats, max RSS; the first failure wins."""
    bad = [r for r in rows if r["status"] not in ("ok", "partial")]
    if bad:
        return bad[0]
    keys = [k for k in rows[0]["timings"]]
    out = dict(rows[0])
    out["wall"] = statistics.median(r["wall"] for r in rows)
    out["wall_all"] = [round(r["wall"], 3) for r in rows]
    out["maxrss_mb"] = max(r["maxrss_mb"] for r in rows)
    out["timings"] = {k: statistics.median(r["timings"].get(k, 0.0) for r in rows)
                      for k in keys}
    return out


def stage_sum(timings):
    """Sum of the stage seconds, leaving out any whole-run key the report may add."""
    return sum(v for k, v in timings.items() if k not in TOTAL_KEYS)


def stage_keys(rows):
    seen = []
    for r in rows:
        for k in (r.get("ours") or {}).get("timings", {}):
            if k not in seen:
                seen.append(k)
    return [k for k in STAGE_ORDER if k in seen] + [k for k in seen if k not in STAGE_ORDER]


def _f(x, fmt):
    return format(x, fmt) if isinstance(x, (int, float)) and np.isfinite(x) else "-"


def print_table(results, keys, stream=sys.stdout):
    cols = ["input", "tris", "cells", "jobs", *keys, "stages", "other", "wall", "MB", "floor", "peer",
            "MB", "peer/ours"]
    widths = [22, 7, 8, 4, *[max(7, len(k)) for k in keys], 7, 6, 7, 6, 7, 7, 6, 9]
    print(" ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                   enumerate(zip(cols, widths))), file=stream)
    for res in results:
        for jobs, o in res["ours"].items():
            cells = [res["name"][:22], str(res["triangles"]), str(res["volume_cells"]),
                     str(jobs)]
            if o["status"] not in ("ok", "partial"):
                cells += [f"{o['status']}: {o.get('error', '')}"]
                print(" ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                               enumerate(zip(cells, widths))), file=stream)
                continue
            t = o["timings"]
            cells += [_f(t.get(k), ".3f") for k in keys]
            # With workers the per-face stages are summed over processes: no "other" then.
            other = o["wall"] - stage_sum(t) if jobs == 1 else None
            cells += [_f(stage_sum(t), ".2f"), _f(other, ".2f"),
                      _f(o["wall"], ".2f"), _f(o["maxrss_mb"], ".0f")]
            fl = res["floor"]
            cells.append(_f(fl.get("seconds"), ".3f") + ("*" if fl.get("how", "").startswith(
                "meshcad") else "") if fl["status"] == "ok" else "-")
            p = res["peer"]
            if p["status"] == "ok":
                cells += [_f(p["wall"], ".2f"), _f(p["maxrss_mb"], ".0f"),
                          _f(p["wall"] / o["wall"], ".1f")]
            else:
                cells += [p["status"], "-", "-"]
            if o["status"] == "partial":
                cells[0] = cells[0][:21] + "!"
            print(" ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                           enumerate(zip(cells, widths))), file=stream)


# ----------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[10_000, 30_000, 100_000, 150_000],
                    help="boundary triangles of the refined pipe bends (none: samples only)")
    ap.add_argument("--jobs", type=lambda t: t if t == "auto" else int(t), nargs="+",
                    default=[1, 2, "auto"], help="job counts to run; 'auto' is the default's")
    ap.add_argument("--output-ext", choices=[".step", ".vtu"], default=".step")
    ap.add_argument("--repeat", type=int, default=1, help="runs of ours per case (median)")
    ap.add_argument("--no-samples", action="store_true")
    ap.add_argument("--inputs", nargs="+", help="these files instead of samples + refined")
    ap.add_argument("--peer-max", type=int, default=40_000,
                    help="largest triangle count the faceted peer is run on")
    ap.add_argument("--peer-timeout", type=float, default=180.0)
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--json", help="write all results here")
    args = ap.parse_args(argv)

    if not os.path.exists(MESHCAD):
        print(f"run_e2e: {MESHCAD} not found; pip install -e . into .venv", file=sys.stderr)
        return 2
    features = cli_features()
    startup = statistics.median(run_child([MESHCAD, "--version"])["wall"] for _ in range(3))
    print(f"meshcad CLI: .step output {'yes' if features['step'] else 'no'}, "
          f"--jobs {'yes' if features['jobs'] else 'no'}; output {args.output_ext}"
          + ("" if features["step"] or args.output_ext != ".step" else " -> .vtu (fallback)")
          + f"; `meshcad --version` takes {startup:.2f} s")

    inputs = []  # (name, path, refined?)
    if args.inputs:
        inputs = [(os.path.basename(p), os.path.abspath(p), False) for p in args.inputs]
    else:
        if not args.no_samples:
            inputs += [(s, os.path.join(ROOT, "sample_data", s), False) for s in SAMPLES]
        if args.sizes:
            import refined
            for info in refined.refined_samples("pipe_bend", args.sizes):
                inputs.append((os.path.basename(info["msh"]), info["msh"], True))

    peer_ok = not args.no_peer and subprocess.run(
        [PYTHON, "-c", "import OCP.BRepBuilderAPI"], capture_output=True).returncode == 0
    if not args.no_peer and not peer_ok:
        print("peer: OCP not importable in the venv; faceted STEP skipped")
    results = []
    work = tempfile.mkdtemp(prefix="meshcad_e2e_")
    try:
        for name, path, is_refined in inputs:
            print(f"... {name}", file=sys.stderr, flush=True)
            tris, cells = mesh_counts(path)
            res = {"name": name, "path": path, "refined": is_refined, "triangles": tris,
                   "volume_cells": cells, "ours": {}}
            for jobs in args.jobs:
                res["ours"][jobs] = _median_row([
                    run_ours(path, work, ext=args.output_ext, jobs=jobs, features=features)
                    for _ in range(args.repeat)])
            res["floor"] = run_floor(path)
            if not peer_ok:
                res["peer"] = {"status": "skipped"}
            elif res["triangles"] > args.peer_max:
                res["peer"] = {"status": "capped"}
            else:
                res["peer"] = run_peer(path, work, timeout=args.peer_timeout)
            results.append(res)
    finally:
        shutil.rmtree(work, ignore_errors=True)

    keys = stage_keys([{"ours": o} for r in results for o in r["ours"].values()])
    print(f"\nseconds; median of {args.repeat}; stages from the report's timings, 'stages' "
          f"their sum, 'wall' the child's wall time, 'other' = wall - stages (start-up, "
          f"imports, untimed writing), MB its peak RSS;\nfloor = meshio.read alone (* meshcad's .frd reader); peer = faceted "
          f"STEP (bench/peers/faceted_step.py), capped above {args.peer_max} triangles;\n"
          f"peer/ours = peer wall / our wall (above 1: ours is faster); ! = some faces failed;\n"
          f"tris = linear boundary triangles (a triangle6 counts 4), cells = volume cells;\n"
          f"with jobs > 1 the per-face stages (insertion, fit) are summed over the workers, "
          f"and MB is the largest process (the main one or a worker), not their sum\n")
    print_table(results, keys)
    for res in results:
        for jobs, o in res["ours"].items():
            if o["status"] == "partial":
                m = o.get("model", {})
                print(f"! {res['name']} --jobs {jobs}: exit 3, faces_failed "
                      f"{m.get('faces_failed')}, tolerance_missed {m.get('tolerance_missed')}, "
                      f"model faces {m.get('faces')}"
                      + (f", problems {m['problems']}" if m.get("problems") else ""))

    slopes = {}
    ref = [r for r in results if r["refined"]]
    for jobs in args.jobs:
        ok = [r for r in ref if r["ours"][jobs]["status"] in ("ok", "partial")]
        if len(ok) >= 2:
            n = [r["triangles"] for r in ok]
            slopes[jobs] = {
                "wall": loglog_slope(n, [r["ours"][jobs]["wall"] for r in ok]),
                "stages": loglog_slope(n, [stage_sum(r["ours"][jobs]["timings"])
                                           for r in ok]),
                "maxrss": loglog_slope(n, [r["ours"][jobs]["maxrss_mb"] for r in ok])}
            print(f"\ngrowth over the refined pipe bends (--jobs {jobs}), log-log slope vs "
                  f"triangles: wall {slopes[jobs]['wall']:.2f}, stage sum "
                  f"{slopes[jobs]['stages']:.2f}, peak RSS {slopes[jobs]['maxrss']:.2f} "
                  f"(1.0 = linear)")
            # Refining a solid grows its volume cells ~ triangles^1.5: the stages that walk
            # the volume (reading, boundary extraction) are judged against the cells too.
            c = [r["volume_cells"] for r in ok]
            print(f"  {'stage':>10}  {'vs triangles':>12}  {'vs volume cells':>15}")
            for k in keys:
                t = [r["ours"][jobs]["timings"].get(k) for r in ok]
                slopes[jobs][k] = [loglog_slope(n, t), loglog_slope(c, t)]
                print(f"  {k:>10}  {slopes[jobs][k][0]:12.2f}  {slopes[jobs][k][1]:15.2f}")
    peer_rows = [r for r in ref if r["peer"]["status"] == "ok"]
    if len(peer_rows) >= 2:
        s = loglog_slope([r["triangles"] for r in peer_rows],
                         [r["peer"]["wall"] for r in peer_rows])
        slopes["peer"] = s
        print(f"faceted STEP peer: wall slope {s:.2f} over {len(peer_rows)} refined sizes")

    n_t, s_t, j_t = TARGET
    verdict = None
    cand = [r for r in results if r["triangles"] >= n_t]
    if cand:
        r = min(cand, key=lambda r: r["triangles"])
        usable = {j: o for j, o in r["ours"].items() if o["status"] in ("ok", "partial")}
        jobs = j_t if j_t in usable else (min(usable) if usable else j_t)
        o = r["ours"].get(jobs, {"status": "not run"})
        how = f"--jobs {jobs}" if features["jobs"] else "no --jobs in the CLI yet: 1 process"
        if o["status"] in ("ok", "partial"):
            verdict = o["wall"] < s_t
            print(f"\ntarget: >= {n_t} boundary triangles end to end in < {s_t:.0f} s with "
                  f"--jobs {j_t}: {r['name']} ({r['triangles']} triangles, {how}, "
                  f"{o['output']} output): {o['wall']:.1f} s wall "
                  f"{'PASS' if verdict else 'FAIL'}"
                  + ("" if o["output"] == ".step" else " (not a STEP yet: B-rep/STEP not timed)"))
        else:
            print(f"\ntarget: {r['name']}: {o['status']} ({o.get('error', '')})")
    if args.json:
        meta = {"python": platform.python_version(), "machine": platform.machine(),
                "cpus": os.cpu_count(), "cli": features, "args": vars(args),
                "startup_seconds": startup,
                "date": time.strftime("%Y-%m-%d %H:%M:%S")}
        with open(args.json, "w") as fh:
            json.dump({"meta": meta, "results": results, "slopes": slopes,
                       "target_pass": verdict}, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
