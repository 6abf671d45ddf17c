"""Accuracy and speed of our B-spline fit against its peers, in one run, on the same points.

    python bench/run_fit.py [--only NAME] [--json OUT] [--repeats N] [--samples N]

For each data set (bench/datasets.py) it runs:

- ours at default settings (net grown to 1e-4 of the diagonal) and at a fixed 10x10 net,
  if ``meshcad_vtk.fit_surface`` is importable (else: "ours: not available");
- FreeCAD ``ReverseEngineering.approxSurface`` 10x10, Smooth=False, in a child process under
  Debian's /usr/bin/python3 (its own OpenCASCADE), with the PCA axes it picks itself and
  with ``UVDirs`` from the points' minimum-area rectangle;
- scipy LSQBivariateSpline 10x10 and SmoothBivariateSpline (default s, tuned s), as height
  fields over the points' PCA plane;
- OpenCASCADE GeomAPI_PointsToBSplineSurface (OCP) on the gridded sets, best of a sweep.

Every score is the distance from the exact surface, sampled on [0.03, 0.97]^2 of its own
parameters (``--samples`` per direction), to the fit, by true projection.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
if ROOT not in sys.path:
    sys.path.append(ROOT)  # an installed meshcad_vtk wins; the checkout is the fallback

import numpy as np  # noqa: E402

import datasets  # noqa: E402
import score  # noqa: E402
from peers import freecad_peer, ocp_peer, scipy_peer  # noqa: E402

FREECAD_REFERENCE = ("freecad 10x10", "freecad 10x10 uvdirs")  # first that succeeded


def load_ours():
    """``meshcad_vtk.fit_surface``, or (None, reason) while it is not there yet."""
    try:
        import meshcad_vtk
    except Exception as exc:  # the package is under construction: any import failure
        return None, f"import meshcad_vtk failed: {type(exc).__name__}: {exc}"
    fit = getattr(meshcad_vtk, "fit_surface", None)
    if fit is None:
        return None, "meshcad_vtk.fit_surface is missing"
    return fit, None


def _net(surface):
    try:
        return [int(n) for n in np.shape(surface.control_points)[:2]]
    except Exception:
        return None


def run_ours(fit, ds, samples, *, size, repeats, tolerance=None):
    """Fit with ours, time it (median of ``repeats``), score by ``surface.project``."""
    name = "ours default" if size is None else f"ours {size}x{size}"
    rec = {"method": name}
    kwargs = {} if size is None else {"control_points": size}
    if tolerance is not None:
        kwargs["tolerance"] = tolerance
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            surf, med, alls = score.timed(lambda: fit(ds.points, **kwargs), repeats)
        d = score.distance_to_ours(surf, samples)
    except Exception as exc:  # report and go on: the other methods still run
        rec.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return rec
    rec.update(status="ok", seconds=med, seconds_all=alls, net=_net(surf),
               score=score.summarize(d, ds.diagonal), projection="BSplineSurface.project",
               warnings=sorted({str(w.message)[:200] for w in caught}))
    # Independent check of our own projection, where the surface is a plain clamped B-spline.
    try:
        if not any(getattr(surf, "periodic", (False, False))):
            dn = score.distance_to_bspline(samples, surf.degree, surf.knots, surf.control_points)
            rec["score_numpy"] = score.summarize(dn, ds.diagonal)
    except Exception as exc:
        rec["score_numpy_error"] = f"{type(exc).__name__}: {exc}"
    return rec


def run_freecad(ds, samples, *, repeats):
    out = freecad_peer.run_subprocess(ds.points, samples=samples, diagonal=ds.diagonal,
                                      repeats=repeats)
    if "error" in out:
        return [{"method": "freecad", "status": "failed", "error": out["error"]}]
    recs = []
    for r in out["results"]:
        rec = {"method": r["variant"], "status": r["status"], "freecad": out["freecad_version"]}
        if r["status"] != "ok":
            rec["error"] = r.get("error")
            recs.append(rec)
            continue
        rec.update(seconds=r["seconds"], seconds_all=r["seconds_all"], net=r["net"],
                   score=r["score"], projection="Geom_BSplineSurface.parameter + value",
                   projection_fallbacks=r.get("projection_fallbacks"),
                   uvdirs=r.get("uvdirs"))
        dn = score.distance_to_bspline(samples, r["degree"], r["knots"], np.array(r["poles"]))
        rec["score_numpy"] = score.summarize(dn, ds.diagonal)
        recs.append(rec)
    return recs


def run_dataset(ds, fit, *, repeats, n_samples):
    samples = ds.exact_samples(n_samples)
    recs = []
    if fit is not None:
        recs.append(run_ours(fit, ds, samples, size=None, repeats=repeats))
        recs.append(run_ours(fit, ds, samples, size=10, repeats=repeats))
    recs += run_freecad(ds, samples, repeats=repeats)
    recs += scipy_peer.run(ds, samples=samples, repeats=repeats)
    if ds.grid_shape is not None:
        if ocp_peer.available():
            recs += ocp_peer.run(ds, samples=samples, repeats=repeats)
        else:
            recs.append({"method": "ocp grid", "status": "failed",
                         "error": "OCP not importable: pip install -e '.[bench]'"})
    ref = next((r for name in FREECAD_REFERENCE for r in recs
                if r["method"] == name and r["status"] == "ok"), None)
    for r in recs:
        r["dataset"] = ds.name
        r["n_points"] = int(len(ds.points))
        r["diagonal"] = ds.diagonal
        if ref is not None and r["status"] == "ok":
            r["speedup_vs_freecad"] = ref["seconds"] / r["seconds"]
            r["freecad_reference"] = ref["method"]
    return recs


def _fmt(x, spec):
    return format(x, spec) if isinstance(x, (int, float)) and np.isfinite(x) else "-"


def print_table(records, file=sys.stdout):
    head = (f"{'dataset':<14} {'method':<40} {'net':>7} {'max/diag':>9} {'rms/diag':>9} "
            f"{'seconds':>9} {'FC/t':>8}")
    print(head, file=file)
    print("-" * len(head), file=file)
    for r in records:
        if r.get("method", "").startswith("ocp grid") and not r.get("best"):
            continue  # the sweep is in the JSON and below
        net = "x".join(map(str, r["net"])) if r.get("net") else "-"
        if r["status"] != "ok":
            print(f"{r['dataset']:<14} {r['method']:<40} {'FAILED':>7}  {r.get('error', '')[:70]}",
                  file=file)
            continue
        method = r["method"] + (" (best)" if r.get("best") else "")
        print(f"{r['dataset']:<14} {method:<40} {net:>7} {_fmt(r['score']['max_rel'], '9.2e')} "
              f"{_fmt(r['score']['rms_rel'], '9.2e')} {_fmt(r['seconds'], '9.4f')} "
              f"{_fmt(r.get('speedup_vs_freecad'), '8.1f')}", file=file)
    sweep = [r for r in records if r.get("method", "").startswith("ocp grid")]
    if sweep:
        print("\nOCP GeomAPI_PointsToBSplineSurface sweep (degree 3, C2; score by numpy "
              "projector, best re-scored by GeomAPI_ProjectPointOnSurf):", file=file)
        for r in sweep:
            if r["status"] == "ok":
                net = "x".join(map(str, r["net"]))
                print(f"  {r['dataset']:<14} {r['method']:<40} {net:>7} "
                      f"{r['score']['max_rel']:9.2e} {r['score']['rms_rel']:9.2e} "
                      f"{r['seconds']:9.4f}", file=file)


def check_targets(records, file=sys.stdout):
    """The issue's targets for ours on the scattered sets; printed, not asserted."""
    by = {(r["dataset"], r["method"]): r for r in records}
    lines = []
    for name in ("wave", "cylinder"):
        ours_d = by.get((name, "ours default"))
        ours_10 = by.get((name, "ours 10x10"))
        fc = next((by[(name, m)] for m in FREECAD_REFERENCE
                   if (name, m) in by and by[(name, m)]["status"] == "ok"), None)
        if ours_d and ours_d["status"] == "ok":
            v = ours_d["score"]["max_rel"]
            lines.append(f"{name}: default max/diag {v:.2e} <= 1e-4: {'PASS' if v <= 1e-4 else 'FAIL'}")
        if ours_10 and ours_10["status"] == "ok" and fc:
            factor = 1.0 if name == "wave" else 0.1
            v, f = ours_10["score"]["max_rel"], fc["score"]["max_rel"]
            ok = v <= factor * f
            lines.append(f"{name}: 10x10 max/diag {v:.2e} <= {factor:g} x FreeCAD {f:.2e}: "
                         f"{'PASS' if ok else 'FAIL'}")
            s = fc["seconds"] / ours_10["seconds"]
            lines.append(f"{name}: 10x10 {s:.1f}x faster than FreeCAD (>= 10): "
                         f"{'PASS' if s >= 10 else 'FAIL'}")
    if lines:
        print("\nTargets (issue 2, scattered sets):", file=file)
        for line in lines:
            print("  " + line, file=file)


def _strip(rec):
    return {k: v for k, v in rec.items() if k not in ("poles",)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="run only data sets whose name contains this (e.g. wave-grid)")
    ap.add_argument("--json", help="write all records (and the OCP / scipy sweeps) here")
    ap.add_argument("--repeats", type=int, default=5, help="fits per method; median time (5)")
    ap.add_argument("--samples", type=int, default=200,
                    help="exact samples per direction on [0.03, 0.97]^2 (200 -> 40,000)")
    args = ap.parse_args(argv)

    sets = datasets.fit_datasets(args.only)
    if not sets:
        ap.error(f"--only {args.only!r} matches none of {datasets.NAMES}")
    fit, why = load_ours()
    if fit is None:
        print(f"ours: not available ({why})")
    records = []
    t0 = time.perf_counter()
    for ds in sets:
        print(f"... {ds.name} ({len(ds.points)} points)", file=sys.stderr, flush=True)
        records += run_dataset(ds, fit, repeats=args.repeats, n_samples=args.samples)
    print()
    print_table(records)
    check_targets(records)
    print(f"\n(max/diag, rms/diag: exact samples to fit, relative to the points' bbox diagonal; "
          f"seconds: median fit time of {args.repeats}; FC/t: FreeCAD time / this time; "
          f"total {time.perf_counter() - t0:.0f} s)")
    if args.json:
        meta = {"python": sys.version.split()[0], "numpy": np.__version__,
                "platform": platform.platform(), "cpus": os.cpu_count(),
                "repeats": args.repeats, "samples_per_direction": args.samples,
                "ours": "available" if fit is not None else why}
        with open(args.json, "w") as fh:
            json.dump({"meta": meta, "records": [_strip(r) for r in records]}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
