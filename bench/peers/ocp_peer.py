"""OpenCASCADE ``GeomAPI_PointsToBSplineSurface`` (through OCP) as an in-process peer.

It approximates a *grid* of points (``TColgp_Array2OfPnt``), so it runs on the gridded data
sets only. Degree 3 (DegMin = DegMax = 3), C2, and a sweep of ``Tol3D`` and parametrization
types: OCCT grows the net until the tolerance is met, so the net size is an output here.

Scoring: every configuration is scored with the shared numpy projector
(:func:`score.distance_to_bspline`); the most accurate one per data set is then re-scored
with ``GeomAPI_ProjectPointOnSurf`` on every exact sample, which is the reported number
(the two agree; the numpy one is the cross-check).

Needs ``cadquery-ocp-novtk==7.8.1.1.post1`` (``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import time

import numpy as np

import score

# Relative to the points' bbox diagonal.
TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
PAR_TYPES = ("ChordLength", "IsoParametric")
REPEATS = 5


def available():
    """True when OCP imports."""
    try:
        import OCP.GeomAPI  # noqa: F401
    except ImportError:
        return False
    return True


def _grid_array(grid):
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt

    m, n, _ = grid.shape
    arr = TColgp_Array2OfPnt(1, m, 1, n)
    for i in range(m):  # building OCCT input: not timed, not a hot path of ours
        for j in range(n):
            arr.SetValue(i + 1, j + 1, gp_Pnt(*grid[i, j]))
    return arr


def fit(grid, tol3d, par_type="ChordLength"):
    """Approximate a (m, n, 3) grid; returns the Geom_BSplineSurface."""
    from OCP.Approx import Approx_ParametrizationType
    from OCP.GeomAbs import GeomAbs_C2
    from OCP.GeomAPI import GeomAPI_PointsToBSplineSurface

    arr = _grid_array(np.asarray(grid, dtype=float))
    ptype = getattr(Approx_ParametrizationType, "Approx_" + par_type)

    def run():
        f = GeomAPI_PointsToBSplineSurface()
        f.Init(arr, ptype, 3, 3, GeomAbs_C2, float(tol3d))
        if not f.IsDone():
            raise RuntimeError("GeomAPI_PointsToBSplineSurface: not done")
        return f.Surface()

    return run


def surface_arrays(surf):
    """(degree, full knot vectors, poles (nu, nv, 3)) of a Geom_BSplineSurface."""
    if surf.IsURational() or surf.IsVRational():
        raise ValueError("rational surface: the numpy cross-check handles B-splines only")
    tu = [surf.UKnot(i) for i in range(1, surf.NbUKnots() + 1)
          for _ in range(surf.UMultiplicity(i))]
    tv = [surf.VKnot(i) for i in range(1, surf.NbVKnots() + 1)
          for _ in range(surf.VMultiplicity(i))]
    nu, nv = surf.NbUPoles(), surf.NbVPoles()
    poles = np.empty((nu, nv, 3))
    for i in range(nu):
        for j in range(nv):
            p = surf.Pole(i + 1, j + 1)
            poles[i, j] = (p.X(), p.Y(), p.Z())
    return (surf.UDegree(), surf.VDegree()), (np.array(tu), np.array(tv)), poles


def occt_distances(surf, samples):
    """Distance from each sample to ``surf`` via GeomAPI_ProjectPointOnSurf; (m,) float.

    Samples with no extremum (foot beyond the boundary) get the numpy projector's
    domain-clamped distance instead; their count is returned too.
    """
    from OCP.gp import gp_Pnt
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf

    u0, u1, v0, v1 = surf.Bounds()
    proj = GeomAPI_ProjectPointOnSurf()
    proj.Init(surf, u0, u1, v0, v1)
    out = np.full(len(samples), np.nan)
    for i, p in enumerate(np.asarray(samples, float).tolist()):
        proj.Perform(gp_Pnt(*p))
        if proj.NbPoints() > 0:
            out[i] = proj.LowerDistance()
    missing = ~np.isfinite(out)
    if missing.any():
        deg, knots, poles = surface_arrays(surf)
        out[missing] = score.distance_to_bspline(samples[missing], deg, knots, poles)
    return out, int(missing.sum())


def run(dataset, *, samples=None, tolerances=TOLERANCES, par_types=PAR_TYPES, repeats=REPEATS):
    """Sweep the settings on a gridded data set; return one record per configuration.

    Each record: ``method``, ``net``, ``seconds`` (median fit time), ``score`` (numpy
    projector), and on the best one (``best=True``) ``score_occt`` from
    GeomAPI_ProjectPointOnSurf. Returns [] for a data set with no grid.
    """
    if dataset.grid_shape is None:
        return []
    grid = dataset.points.reshape(dataset.grid_shape + (3,))
    samples = dataset.exact_samples() if samples is None else samples
    diag = dataset.diagonal
    records = []
    surfaces = []
    for ptype in par_types:
        for tol in tolerances:
            run_fit = fit(grid, tol * diag, ptype)
            rec = {"method": f"ocp grid {ptype} tol={tol:g}", "tol3d_rel": tol, "par_type": ptype}
            try:
                surf, med, alls = score.timed(run_fit, repeats)
            except Exception as exc:  # OCCT raises Standard_Failure subclasses
                rec.update(status="failed", error=f"{type(exc).__name__}: {exc}")
                records.append(rec)
                surfaces.append(None)
                continue
            deg, knots, poles = surface_arrays(surf)
            d = score.distance_to_bspline(samples, deg, knots, poles)
            rec.update(status="ok", seconds=med, seconds_all=alls,
                       net=[surf.NbUPoles(), surf.NbVPoles()], degree=list(deg),
                       score=score.summarize(d, diag), projection="numpy")
            records.append(rec)
            surfaces.append(surf)
    ok = [i for i, r in enumerate(records) if r["status"] == "ok"]
    if ok:
        best = min(ok, key=lambda i: records[i]["score"]["max"])
        t0 = time.perf_counter()
        d, fallbacks = occt_distances(surfaces[best], samples)
        records[best].update(best=True, score_numpy=records[best]["score"],
                             score=score.summarize(d, diag), projection="GeomAPI_ProjectPointOnSurf",
                             projection_fallbacks=fallbacks,
                             score_seconds=time.perf_counter() - t0)
    return records
