"""FreeCAD ``ReverseEngineering.approxSurface`` as a benchmark peer (run in a subprocess).

Run it with Debian's interpreter, never inside the harness process (FreeCAD links its own
OpenCASCADE, the harness may have OCP's)::

    /usr/bin/python3 bench/peers/freecad_peer.py JOB.npz [--out RESULT.json]

``JOB.npz`` holds ``points`` (n, 3), optionally ``samples`` (m, 3) to score against,
``diagonal`` (the points' bbox diagonal) and ``config``: a JSON string with ``variants``
(list of ``{"name", "kwargs", "uvdirs"}``), ``repeats`` and ``score``. The JSON result goes
to stdout, or to ``--out``.

What approxSurface does (FreeCAD 0.20, src/Mod/ReverseEngineering/App/ApproxSurface.cpp):
points are cast to float32, projected on their PCA plane, the projected bounding box is
mapped to [0, 1]^2 with uniform clamped knots, then least squares (Householder; or normal
equations plus a smoothing matrix when Smooth=True) with ``Iterations`` rounds of per-point
Newton parameter correction. ``Weight`` only matters when Smooth=True.

The in-plane axes come from the PCA. On a square patch its two in-plane eigenvalues are
nearly equal, so the axes can land at any angle; the uv box then overhangs the data at its
corners, corner knot spans get no points, the system is rank deficient and the call fails
("Computation of B-spline surface failed"). Variant ``uvdirs="minrect"`` passes the
(undocumented but accepted in 0.20) ``UVDirs`` keyword with the axes of the minimum-area
rectangle around the projected points, computed from the data alone.

Scoring: for each exact sample, ``Geom_BSplineSurface.parameter`` (GeomAPI_ProjectPointOnSurf,
lower-distance parameters) then ``value``; where that raises, ``Part.Face.distToShape``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

FREECAD_LIB = "/usr/lib/freecad-python3/lib"
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # bench/, for score.py

import numpy as np  # noqa: E402

from score import summarize  # noqa: E402


def _import_freecad():
    if FREECAD_LIB not in sys.path:
        sys.path.append(FREECAD_LIB)
    import FreeCAD  # noqa: F401
    import Part  # noqa: F401
    import ReverseEngineering  # noqa: F401
    return FreeCAD, Part, ReverseEngineering


def pca_frame(points):
    """Centroid and PCA axes (major, minor, normal) of (n, 3) points."""
    c = points.mean(axis=0)
    w, vecs = np.linalg.eigh(np.cov((points - c).T))
    return c, vecs[:, 2], vecs[:, 1], vecs[:, 0]


def min_rect_axes(points):
    """In-plane axes of the minimum-area rectangle around the PCA-plane projection.

    Returns
    -------
    u, v : (3,) float
        Orthonormal, in the PCA plane, u along the rectangle's longer side.
    """
    from scipy.spatial import ConvexHull

    c, e1, e2, _ = pca_frame(points)
    xy = np.column_stack([(points - c) @ e1, (points - c) @ e2])
    hull = xy[ConvexHull(xy).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    ang = np.arctan2(edges[:, 1], edges[:, 0])
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (h, 2) candidate u directions
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    pu = hull @ d.T  # (points, h)
    pv = hull @ n.T
    ext_u = pu.max(0) - pu.min(0)
    ext_v = pv.max(0) - pv.min(0)
    k = int(np.argmin(ext_u * ext_v))
    du, dv = (d[k], n[k]) if ext_u[k] >= ext_v[k] else (n[k], d[k])
    u = du[0] * e1 + du[1] * e2
    v = dv[0] * e1 + dv[1] * e2
    return u, v


def surface_arrays(surf):
    """(degree, full knot vectors, poles (nu, nv, 3)) of a Part.BSplineSurface."""
    if surf.isURational() or surf.isVRational():
        raise ValueError("rational surface: the numpy cross-check handles B-splines only")

    def full(knots, mults):
        return [float(k) for k, m in zip(knots, mults) for _ in range(m)]

    tu = full(surf.getUKnots(), surf.getUMultiplicities())
    tv = full(surf.getVKnots(), surf.getVMultiplicities())
    poles = [[[p.x, p.y, p.z] for p in row] for row in surf.getPoles()]
    return [surf.UDegree, surf.VDegree], [tu, tv], poles


def project_distances(surf, samples, FreeCAD, Part):
    """Distance from each sample to ``surf`` by OCCT projection; (m,) float."""
    out = np.empty(len(samples))
    face = None
    fallbacks = 0
    for i, p in enumerate(samples.tolist()):
        vec = FreeCAD.Vector(*p)
        try:
            u, v = surf.parameter(vec)
            out[i] = (surf.value(u, v) - vec).Length
        except Exception:  # no extremum found: fall back to the exact shape distance
            if face is None:
                face = Part.Face(surf)
            out[i] = face.distToShape(Part.Vertex(vec))[0]
            fallbacks += 1
    return out, fallbacks


def run(job):
    FreeCAD, Part, RE = _import_freecad()
    points = np.asarray(job["points"], dtype=float)
    samples = job.get("samples")
    config = json.loads(str(job["config"]))
    diagonal = float(job.get("diagonal", np.linalg.norm(np.ptp(points, axis=0))))
    repeats = int(config.get("repeats", 3))
    pts = [tuple(p) for p in points.tolist()]
    results = []
    for var in config["variants"]:
        kwargs = dict(var.get("kwargs", {}))
        rec = {"variant": var["name"], "kwargs": dict(kwargs), "n_points": len(pts)}
        if var.get("uvdirs") == "minrect":
            u, v = min_rect_axes(points)
            kwargs["UVDirs"] = (FreeCAD.Vector(*u), FreeCAD.Vector(*v))
            rec["uvdirs"] = [u.tolist(), v.tolist()]
        times = []
        surf = None
        try:
            for _ in range(repeats):
                t0 = time.perf_counter()
                surf = RE.approxSurface(Points=pts, **kwargs)
                times.append(time.perf_counter() - t0)
        except Exception as exc:  # approxSurface reports failure as a bare RuntimeError
            rec.update(status="failed", error=f"{type(exc).__name__}: {exc}")
            results.append(rec)
            continue
        rec.update(status="ok", seconds=float(np.median(times)), seconds_all=times,
                   net=[surf.NbUPoles, surf.NbVPoles])
        rec["degree"], rec["knots"], rec["poles"] = surface_arrays(surf)
        if samples is not None and config.get("score", True):
            t0 = time.perf_counter()
            d, fallbacks = project_distances(surf, np.asarray(samples, float), FreeCAD, Part)
            rec["score"] = summarize(d, diagonal)
            rec["score_seconds"] = time.perf_counter() - t0
            rec["projection_fallbacks"] = fallbacks
        results.append(rec)
    return {"freecad_version": ".".join(FreeCAD.Version()[:3]), "python": sys.version.split()[0],
            "numpy": np.__version__, "results": results}


DEBIAN_PYTHON = "/usr/bin/python3"

# The harness's settings: 10x10 cubic, no smoothing (its most accurate setting here),
# FreeCAD's defaults otherwise (Iterations=5, Correction=True, PatchFactor=1.0).
FIT_KWARGS = {"UDegree": 3, "VDegree": 3, "NbUPoles": 10, "NbVPoles": 10, "Smooth": False}
VARIANTS = [
    {"name": "freecad 10x10", "kwargs": FIT_KWARGS, "uvdirs": None},
    {"name": "freecad 10x10 uvdirs", "kwargs": FIT_KWARGS, "uvdirs": "minrect"},
]


def run_subprocess(points, *, samples=None, diagonal=None, variants=VARIANTS, repeats=3,
                   score=True, python=DEBIAN_PYTHON, timeout=1800):
    """Run this peer under Debian's Python in a child process and return its JSON.

    Parameters
    ----------
    points : (n, 3) float
    samples : (m, 3) float, optional
        Exact surface samples to score against.
    diagonal : float, optional
        Scale for the relative scores; default the points' bbox diagonal.
    variants : list of dict
    repeats : int
        Fits per variant; the median time is reported.

    Returns
    -------
    dict
        ``{"freecad_version", "results": [...]}``, or ``{"error": ...}`` when the child
        could not run (FreeCAD missing, crash).
    """
    import subprocess
    import tempfile

    points = np.asarray(points, dtype=float)
    if diagonal is None:
        diagonal = float(np.linalg.norm(points.max(0) - points.min(0)))
    config = json.dumps({"variants": variants, "repeats": int(repeats), "score": bool(score)})
    with tempfile.TemporaryDirectory(prefix="meshcad-bench-") as tmp:
        job = os.path.join(tmp, "job.npz")
        out = os.path.join(tmp, "result.json")
        arrays = {"points": points, "diagonal": np.float64(diagonal), "config": np.array(config)}
        if samples is not None:
            arrays["samples"] = np.asarray(samples, dtype=float)
        np.savez(job, **arrays)
        if not os.path.exists(python):
            return {"error": f"{python} not found (apt-get install freecad-python3)"}
        proc = subprocess.run([python, os.path.abspath(__file__), job, "--out", out],
                              capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0 or not os.path.exists(out):
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            return {"error": f"freecad peer exited {proc.returncode}: " + " | ".join(tail)}
        with open(out) as fh:
            return json.load(fh)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("job", help=".npz with points, samples, diagonal, config")
    ap.add_argument("--out", help="write the JSON here instead of stdout")
    args = ap.parse_args(argv)
    with np.load(args.job, allow_pickle=False) as z:
        job = {k: z[k] for k in z.files}
    text = json.dumps(run(job))
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
