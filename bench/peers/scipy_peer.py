"""scipy's FITPACK bivariate splines as peers: a height field over the points' PCA plane.

The points are written in their PCA frame ``(a, b, h)`` (``h`` along the plane normal),
then ``h = f(a, b)`` is fitted with

- ``LSQBivariateSpline``: cubic, 6 uniform interior knots per direction, so a 10 x 10
  coefficient net, the same size as approxSurface's;
- ``SmoothBivariateSpline`` at its default ``s`` (= number of points, i.e. unit weights
  read as unit noise: on exact data it keeps almost no knots);
- ``SmoothBivariateSpline`` with ``s`` tuned: a sweep of ``s = m (sigma d)^2`` where ``d``
  is the diagonal, keeping the ``s`` with the smallest max error. That choice looks at the
  exact surface, so it is an oracle: the best this fitter can do here, not what a user gets.

Scores are true orthogonal distances from each exact sample to the surface
``(a, b, f(a, b))``, by a vectorised projected Newton iteration on the spline's own partial
derivatives (``ev(..., dx, dy)``), seeded from a dense table; never the vertical distance.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.interpolate import LSQBivariateSpline, SmoothBivariateSpline
from scipy.spatial import cKDTree

import score

INTERIOR_KNOTS = 6
SMOOTH_SIGMAS = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
REPEATS = 5


def pca_frame(points):
    """Centroid and orthonormal axes (e1, e2, normal) of (n, 3) points, right-handed."""
    c = points.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((points - c).T))
    e1, e2 = vecs[:, 2], vecs[:, 1]
    return c, e1, e2, np.cross(e1, e2)


def to_frame(points, frame):
    """(n, 3) world points -> (n, 3) frame coordinates (a, b, h)."""
    c, e1, e2, n = frame
    q = np.asarray(points, float) - c
    return np.column_stack([q @ e1, q @ e2, q @ n])


def fit_lsq(ab_h, n_interior=INTERIOR_KNOTS):
    """Cubic least-squares spline with uniform interior knots; returns a callable fit."""
    a, b, h = ab_h.T

    def run():
        tx = np.linspace(a.min(), a.max(), n_interior + 2)[1:-1]
        ty = np.linspace(b.min(), b.max(), n_interior + 2)[1:-1]
        return LSQBivariateSpline(a, b, h, tx, ty, kx=3, ky=3)

    return run


def fit_smooth(ab_h, s=None):
    """Cubic smoothing spline (FITPACK surfit); ``s=None`` is scipy's default."""
    a, b, h = ab_h.T

    def run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # FITPACK's "s too small" warnings: scored anyway
            return SmoothBivariateSpline(a, b, h, kx=3, ky=3, s=s)

    return run


def net_size(spl):
    tx, ty = spl.get_knots()
    return [len(tx) - 4, len(ty) - 4]


def height_field_distances(spl, q, *, seed_grid=200, iterations=30):
    """Orthogonal distance from frame points q (m, 3) to the graph of ``spl`` on its box.

    Projected Newton on ``0.5 |(a, b, f(a, b)) - q|^2`` with the spline's partial
    derivatives, an active set at the box bounds, and the Gauss-Newton matrix where the
    Hessian is not positive definite; seeded from the nearest point of a dense table.
    """
    tx, ty = spl.get_knots()
    lo = np.array([tx[0], ty[0]])
    hi = np.array([tx[-1], ty[-1]])
    ga = np.linspace(lo[0], hi[0], seed_grid)
    gb = np.linspace(lo[1], hi[1], seed_grid)
    A, B = np.meshgrid(ga, gb, indexing="ij")
    table = np.column_stack([A.ravel(), B.ravel(), spl.ev(A.ravel(), B.ravel())])
    seed_d, idx = cKDTree(table).query(q)
    x = table[idx, :2].copy()
    for _ in range(iterations):
        f = spl.ev(x[:, 0], x[:, 1])
        fa = spl.ev(x[:, 0], x[:, 1], dx=1)
        fb = spl.ev(x[:, 0], x[:, 1], dy=1)
        faa = spl.ev(x[:, 0], x[:, 1], dx=2)
        fab = spl.ev(x[:, 0], x[:, 1], dx=1, dy=1)
        fbb = spl.ev(x[:, 0], x[:, 1], dy=2)
        r = f - q[:, 2]
        ga_ = (x[:, 0] - q[:, 0]) + r * fa
        gb_ = (x[:, 1] - q[:, 1]) + r * fb
        h11 = 1 + fa * fa + r * faa
        h12 = fa * fb + r * fab
        h22 = 1 + fb * fb + r * fbb
        bad = (h11 <= 0) | (h11 * h22 - h12 * h12 <= 0)
        h11 = np.where(bad, 1 + fa * fa, h11)
        h12 = np.where(bad, fa * fb, h12)
        h22 = np.where(bad, 1 + fb * fb, h22)
        det = h11 * h22 - h12 * h12  # >= 1 for the Gauss-Newton matrix
        da = -(h22 * ga_ - h12 * gb_) / det
        db = -(h11 * gb_ - h12 * ga_) / det
        fix_a = ((x[:, 0] <= lo[0]) & (ga_ > 0)) | ((x[:, 0] >= hi[0]) & (ga_ < 0))
        fix_b = ((x[:, 1] <= lo[1]) & (gb_ > 0)) | ((x[:, 1] >= hi[1]) & (gb_ < 0))
        da = np.where(fix_a, 0.0, np.where(fix_b, -ga_ / h11, da))
        db = np.where(fix_b, 0.0, np.where(fix_a, -gb_ / h22, db))
        x = np.clip(x + np.column_stack([da, db]), lo, hi)
        if max(np.max(np.abs(da)), np.max(np.abs(db))) < 1e-13 * np.max(hi - lo):
            break
    d = np.linalg.norm(np.column_stack([x, spl.ev(x[:, 0], x[:, 1])]) - q, axis=1)
    return np.minimum(d, seed_d)


def to_bspline(spl, frame):
    """The height field as a 3-D tensor B-spline: (degree, knots, control net (nu, nv, 3)).

    A cubic reproduces linear functions exactly with control values at the Greville
    abscissae, so a and b become control coordinates and h the spline's coefficients.
    """
    c, e1, e2, n = frame
    tx, ty = spl.get_knots()
    kx = ky = 3
    full_x, full_y = np.asarray(tx, float), np.asarray(ty, float)  # FITPACK: full, clamped
    nx, ny = len(full_x) - kx - 1, len(full_y) - ky - 1
    gx = np.array([full_x[i + 1:i + kx + 1].mean() for i in range(nx)])
    gy = np.array([full_y[j + 1:j + ky + 1].mean() for j in range(ny)])
    coef = spl.get_coeffs().reshape(nx, ny)
    ctrl = (c + gx[:, None, None] * e1 + gy[None, :, None] * e2
            + coef[:, :, None] * n)
    return (kx, ky), (full_x, full_y), ctrl


def run(dataset, *, samples=None, repeats=REPEATS, sigmas=SMOOTH_SIGMAS):
    """LSQ 10x10, Smooth at default s, Smooth at the best s; one record each."""
    samples = dataset.exact_samples() if samples is None else samples
    diag = dataset.diagonal
    frame = pca_frame(dataset.points)
    ab_h = to_frame(dataset.points, frame)
    q = to_frame(samples, frame)
    m = len(ab_h)
    records = []

    def scored(name, runner, **extra):
        rec = {"method": name, **extra}
        try:
            spl, med, alls = score.timed(runner, repeats)
        except Exception as exc:  # FITPACK raises ValueError on bad knots / too few points
            rec.update(status="failed", error=f"{type(exc).__name__}: {exc}")
            return rec
        d = height_field_distances(spl, q)
        rec.update(status="ok", seconds=med, seconds_all=alls, net=net_size(spl),
                   score=score.summarize(d, diag), projection="height-field Newton")
        return rec

    records.append(scored("scipy LSQBivariateSpline 10x10", fit_lsq(ab_h)))
    records.append(scored("scipy SmoothBivariateSpline s=default", fit_smooth(ab_h), s=float(m)))
    sweep = [scored("scipy SmoothBivariateSpline s=tuned", fit_smooth(ab_h, m * (sig * diag) ** 2),
                    s=m * (sig * diag) ** 2, sigma_rel=sig)
             for sig in sigmas]
    ok = [r for r in sweep if r["status"] == "ok"]
    if ok:
        best = min(ok, key=lambda r: r["score"]["max"])
        best["sweep"] = [{"sigma_rel": r["sigma_rel"], "net": r.get("net"),
                          "max_rel": r["score"]["max_rel"] if r["status"] == "ok" else None}
                         for r in sweep]
        records.append(best)
    else:
        records.append(sweep[-1])
    return records
