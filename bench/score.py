"""Shared scoring and timing helpers for the fitting benchmark.

numpy + scipy only, and compatible with Debian's numpy 1.24 / scipy 1.10: the FreeCAD peer
imports this module under ``/usr/bin/python3``.

Every score is a distance from an exact surface sample to the fitted surface, found by true
(orthogonal) projection onto the fit, with parameters clamped to the fit's domain. A fit that
shrinks leaves samples near the border far from it; a fit that bends away shows up inside.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from scipy.interpolate import BSpline
from scipy.spatial import cKDTree

__all__ = [
    "bbox_diagonal",
    "summarize",
    "distance_to_ours",
    "distance_to_bspline",
    "evaluate_bspline",
    "timed",
]


def bbox_diagonal(points):
    """Length of the axis-aligned bounding-box diagonal.

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    float
    """
    points = np.asarray(points, dtype=float)
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def summarize(distances, diagonal):
    """Max, mean and RMS of a distance array, absolute and relative to ``diagonal``.

    Parameters
    ----------
    distances : (m,) float
        Non-negative distances (exact sample to fit).
    diagonal : float
        The data points' bounding-box diagonal.

    Returns
    -------
    dict
        ``max``, ``mean``, ``rms`` (absolute), ``max_rel``, ``mean_rel``, ``rms_rel``,
        ``n`` (number of distances) and ``nonfinite`` (count of NaN/inf, which the
        statistics then report as inf).
    """
    d = np.asarray(distances, dtype=float).ravel()
    bad = int(np.count_nonzero(~np.isfinite(d)))
    if bad or d.size == 0:
        mx = mean = rms = float("inf")
    else:
        mx, mean, rms = float(d.max()), float(d.mean()), float(np.sqrt(np.mean(d * d)))
    return {
        "max": mx,
        "mean": mean,
        "rms": rms,
        "max_rel": mx / diagonal,
        "mean_rel": mean / diagonal,
        "rms_rel": rms / diagonal,
        "n": int(d.size),
        "nonfinite": bad,
    }


def distance_to_ours(surface, samples):
    """Distance from each sample to a ``meshcad_vtk`` surface, via its ``project``.

    Parameters
    ----------
    surface : meshcad_vtk BSplineSurface
        Anything with ``.project(points) -> (u, v, closest)``.
    samples : (m, 3) float

    Returns
    -------
    (m,) float
    """
    samples = np.asarray(samples, dtype=float)
    _, _, closest = surface.project(samples)
    return np.linalg.norm(samples - np.asarray(closest, dtype=float), axis=1)


def timed(fn, repeats=3):
    """Call ``fn()`` ``repeats`` times; return (last result, median seconds, all seconds)."""
    times = []
    result = None
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return result, statistics.median(times), times


# --------------------------------------------------------------------------------------
# An independent, vectorised point inversion for non-rational clamped B-spline surfaces.
# Used to cross-check the kernels' own projections (OCCT) and to score any peer whose
# surface can be written as (degrees, full knot vectors, control net).


def _basis(knots, degree, u, nder):
    """Basis values and derivatives: list of (m, n) arrays for orders 0..nder."""
    n = len(knots) - degree - 1
    spl = BSpline(knots, np.eye(n), degree, extrapolate=True)
    out = [spl(u)]
    for k in range(1, nder + 1):
        out.append(spl.derivative(k)(u))
    return out


def _surface_derivs(degree, knots, ctrl, u, v):
    """S, Su, Sv, Suu, Suv, Svv at (u, v); each (m, 3)."""
    (ku, kv), (tu, tv) = degree, knots
    nu, nv, _ = ctrl.shape
    bu = _basis(tu, ku, u, 2)
    bv = _basis(tv, kv, v, 2)
    flat = ctrl.reshape(nu, nv * 3)
    rows = [(b @ flat).reshape(-1, nv, 3) for b in bu]  # sum over i, per derivative in u

    def comb(a, b):
        return np.einsum("mjc,mj->mc", rows[a], bv[b])

    return comb(0, 0), comb(1, 0), comb(0, 1), comb(2, 0), comb(1, 1), comb(0, 2)


def evaluate_bspline(degree, knots, control_points, u, v):
    """Evaluate a non-rational tensor-product B-spline surface.

    Parameters
    ----------
    degree : (int, int)
    knots : (tu, tv)
        Full (clamped) knot vectors.
    control_points : (nu, nv, 3) float
    u, v : (m,) float

    Returns
    -------
    (m, 3) float
    """
    ctrl = np.asarray(control_points, dtype=float)
    (ku, kv), (tu, tv) = degree, knots
    bu = _basis(np.asarray(tu, float), ku, np.asarray(u, float), 0)[0]
    bv = _basis(np.asarray(tv, float), kv, np.asarray(v, float), 0)[0]
    nu, nv, _ = ctrl.shape
    return np.einsum("mjc,mj->mc", (bu @ ctrl.reshape(nu, nv * 3)).reshape(-1, nv, 3), bv)


def distance_to_bspline(samples, degree, knots, control_points, *, seed_grid=None,
                        iterations=30, return_params=False):
    """Orthogonal distance from samples to a clamped B-spline surface (domain-clamped).

    A dense parameter grid seeds each sample (nearest grid point), then a projected Newton
    iteration on ``0.5 |S(u, v) - p|^2`` refines it. A parameter pinned at a domain bound
    whose gradient points outward is held there (active set), so samples whose foot point
    lies beyond the patch get their distance to the boundary. Where Newton's Hessian is not
    positive definite the Gauss-Newton matrix is used. The result is never worse than the
    seeding grid's nearest point.

    Parameters
    ----------
    samples : (m, 3) float
    degree : (int, int)
    knots : (tu, tv)
        Full knot vectors; the domain is [tu[ku], tu[-ku-1]] x [tv[kv], tv[-kv-1]].
    control_points : (nu, nv, 3) float
    seed_grid : int, optional
        Grid points per direction for seeding; default ``max(150, 12 * max(nu, nv))``.
    iterations : int
    return_params : bool
        Also return the foot parameters (u, v).

    Returns
    -------
    (m,) float, or ((m,) float, (m,) float, (m,) float) with ``return_params``.
    """
    p = np.asarray(samples, dtype=float)
    ctrl = np.asarray(control_points, dtype=float)
    ku, kv = int(degree[0]), int(degree[1])
    tu, tv = np.asarray(knots[0], float), np.asarray(knots[1], float)
    nu, nv, _ = ctrl.shape
    if len(tu) != nu + ku + 1 or len(tv) != nv + kv + 1:
        raise ValueError(
            f"knot vectors of length {len(tu)}, {len(tv)} do not match a {nu}x{nv} net of "
            f"degree {ku}, {kv}; pass full knot vectors (length n + degree + 1)")
    lo = np.array([tu[ku], tv[kv]])
    hi = np.array([tu[-ku - 1], tv[-kv - 1]])

    g = seed_grid or max(150, 12 * max(nu, nv))
    gu = np.linspace(lo[0], hi[0], g)
    gv = np.linspace(lo[1], hi[1], g)
    GU, GV = np.meshgrid(gu, gv, indexing="ij")
    grid_pts = evaluate_bspline((ku, kv), (tu, tv), ctrl, GU.ravel(), GV.ravel())
    seed_d, idx = cKDTree(grid_pts).query(p)
    uv = np.column_stack([GU.ravel()[idx], GV.ravel()[idx]])

    for _ in range(iterations):
        S, Su, Sv, Suu, Suv, Svv = _surface_derivs((ku, kv), (tu, tv), ctrl, uv[:, 0], uv[:, 1])
        r = S - p
        grad = np.column_stack([np.sum(r * Su, 1), np.sum(r * Sv, 1)])
        a = np.sum(Su * Su, 1) + np.sum(r * Suu, 1)
        b = np.sum(Su * Sv, 1) + np.sum(r * Suv, 1)
        c = np.sum(Sv * Sv, 1) + np.sum(r * Svv, 1)
        det = a * c - b * b
        not_pd = (a <= 0) | (det <= 1e-14 * (a * c + 1e-300))
        # Gauss-Newton fallback where the full Hessian is indefinite.
        a = np.where(not_pd, np.sum(Su * Su, 1), a)
        b = np.where(not_pd, np.sum(Su * Sv, 1), b)
        c = np.where(not_pd, np.sum(Sv * Sv, 1), c)
        # Active set: a bound parameter with an outward gradient stays on the bound.
        fix_u = ((uv[:, 0] <= lo[0]) & (grad[:, 0] > 0)) | ((uv[:, 0] >= hi[0]) & (grad[:, 0] < 0))
        fix_v = ((uv[:, 1] <= lo[1]) & (grad[:, 1] > 0)) | ((uv[:, 1] >= hi[1]) & (grad[:, 1] < 0))
        det = a * c - b * b
        tiny = 1e-300
        du = np.where(np.abs(det) > tiny, -(c * grad[:, 0] - b * grad[:, 1]) / np.where(np.abs(det) > tiny, det, 1.0), 0.0)
        dv = np.where(np.abs(det) > tiny, -(a * grad[:, 1] - b * grad[:, 0]) / np.where(np.abs(det) > tiny, det, 1.0), 0.0)
        # 1-D Newton in the free direction where the other one is held.
        du1 = -grad[:, 0] / np.where(a > tiny, a, 1.0)
        dv1 = -grad[:, 1] / np.where(c > tiny, c, 1.0)
        du = np.where(fix_u, 0.0, np.where(fix_v, du1, du))
        dv = np.where(fix_v, 0.0, np.where(fix_u, dv1, dv))
        step = np.column_stack([du, dv])
        uv = np.clip(uv + step, lo, hi)
        if np.max(np.abs(step)) < 1e-13 * max(hi[0] - lo[0], hi[1] - lo[1]):
            break

    S = evaluate_bspline((ku, kv), (tu, tv), ctrl, uv[:, 0], uv[:, 1])
    d = np.linalg.norm(S - p, axis=1)
    # Newton can only wander to a worse local minimum; never report worse than the seed.
    worse = d > seed_d
    d = np.where(worse, seed_d, d)
    if return_params:
        uv[worse] = np.column_stack([GU.ravel()[idx], GV.ravel()[idx]])[worse]
        return d, uv[:, 0], uv[:, 1]
    return d
