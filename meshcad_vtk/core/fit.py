"""B-spline surface fitting: base parametrization, sparse least squares with a fading,
scale-free smoothing term, then Levenberg-Marquardt on orthogonal distances with parameter
correction (method.md "Surface fit"; paper sec. III.D, eq. 38-39).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import FitError, InputError, ParametrizationError
from .bspline import BSplineSurface, basis_functions, clamped_knots, periodic_knots
from .geometry import TriangleMesh
from .param import Parametrization, parametrize, pca_frame

#: Default tolerance, relative to the bounding-box diagonal of the points.
DEFAULT_RELATIVE_TOLERANCE = 1e-4
#: Data points must meet this fraction of the tolerance, so that the surface between them
#: (which no data point sees) meets the full tolerance too.
TOLERANCE_MARGIN = 0.5
#: Most control points per direction.
MAX_CONTROL_POINTS = 64
#: Thin-plate weight relative to the data term (scale-free: both are quadratic in length).
SMOOTHING = 1e-4


@dataclass
class FitReport:
    """What a fit did and how well it met its tolerance.

    Attributes
    ----------
    uv : (n, 2) float
        Foot-point parameters of the data points on the final surface.
    distances : (n,) float
        Orthogonal distance of each data point to the surface.
    max_dist, mean_dist, rms : float
    tolerance : float
        The absolute tolerance asked for.
    tolerance_met : bool
    control_net : (int, int)
        Distinct control points per direction.
    base : str
        Base parametrization kind.
    status : str
        "ok", "tolerance_missed" or "plane_fallback".
    reason : str
        Why the status is not "ok" (empty when it is).
    history : list of dict
        One entry per net size tried: net, max distance after least squares and after LM.
    seconds : float
    """

    uv: np.ndarray
    distances: np.ndarray
    max_dist: float
    mean_dist: float
    rms: float
    tolerance: float
    tolerance_met: bool
    control_net: tuple
    base: str
    status: str
    reason: str = ""
    history: list = field(default_factory=list)
    seconds: float = 0.0
    lm_iterations: int = 0


# -- linear algebra pieces ------------------------------------------------------------------------

def _basis_1d(n_unique, k, periodic, x):
    """Knots, and the (q, k+1) column indices and values of the 1-D basis at x in [0,1]."""
    if periodic:
        t = periodic_knots(n_unique, k)
        n_total = n_unique + k
        span, ders = basis_functions(t, k, n_total, np.mod(x, 1.0), 0)
        cols = np.mod(span[:, None] - k + np.arange(k + 1), n_unique)
    else:
        t = clamped_knots(n_unique, k)
        span, ders = basis_functions(t, k, n_unique, np.clip(x, 0.0, 1.0), 0)
        cols = span[:, None] - k + np.arange(k + 1)
    return t, cols, ders[0]


def design_matrix(uv, net, degree, periodic_u=False):
    """Collocation matrix of a tensor-product basis over [0, 1]^2 on distinct control points.

    Parameters
    ----------
    uv : (q, 2) float
    net : (nu, nv)
        Distinct control points per direction (a periodic u folds its repeated rows).
    degree : (ku, kv)

    Returns
    -------
    scipy.sparse.csr_matrix of shape (q, nu * nv), and the knots (tu, tv).
    """
    nu, nv = net
    ku, kv = degree
    tu, cu, bu = _basis_1d(nu, ku, periodic_u, uv[:, 0])
    tv, cv, bv = _basis_1d(nv, kv, False, uv[:, 1])
    q = len(uv)
    cols = (cu[:, :, None] * nv + cv[:, None, :]).reshape(q, -1)
    vals = (bu[:, :, None] * bv[:, None, :]).reshape(q, -1)
    rows = np.repeat(np.arange(q), cols.shape[1])
    a = sp.csr_matrix((vals.ravel(), (rows, cols.ravel())), shape=(q, nu * nv))
    a.sum_duplicates()
    return a, (tu, tv)


def _difference(n, order, periodic):
    """(rows, n) matrix of ``order``-th forward differences along one direction."""
    d = sp.identity(n, format="csr")
    for _ in range(order):
        if periodic:
            step = sp.diags([-np.ones(n), np.ones(n - 1), np.ones(1)], [0, 1, -(n - 1)], shape=(n, n))
        else:
            m = d.shape[0]
            step = sp.diags([-np.ones(m - 1), np.ones(m - 1)], [0, 1], shape=(m - 1, m))
        d = step @ d
    return d.tocsr()


def smoothing_matrix(net, periodic_u=False):
    """Thin-plate energy on the control net: second differences uu, uv and vv.

    Returns a sparse (r, nu * nv) matrix L; the energy is |L c|^2. It acts on control
    points, so with unit-free weights it is the same for a part in mm or in m.
    """
    nu, nv = net
    iu, iv = sp.identity(nu), sp.identity(nv)
    blocks = []
    if nu >= 3:
        blocks.append(sp.kron(_difference(nu, 2, periodic_u), iv))
    if nv >= 3:
        blocks.append(sp.kron(iu, _difference(nv, 2, False)))
    if nu >= 2 and nv >= 2:
        blocks.append(np.sqrt(2.0) * sp.kron(_difference(nu, 1, periodic_u), _difference(nv, 1, False)))
    if not blocks:
        return sp.csr_matrix((0, nu * nv))
    return sp.vstack(blocks).tocsr()


def _smoothing_weights(a, lmat):
    """Per-row weights of L that fade where data covers the control points.

    A control point's coverage is the sum of its basis values over the data; where that is
    a good share of the average, the smoothing row fades to a small fraction, so faces with
    data everywhere are not biased (method.md: "let it fade where data covers the spans").
    """
    cover = np.asarray(a.sum(0)).ravel()
    ref = cover.sum() / max(len(cover), 1)
    # A row involves several control points; it fades only if all of them are covered.
    lab = abs(lmat)
    row_cover = np.asarray((lab @ sp.diags(1.0 / np.maximum(cover, 1e-12 * ref))).max(1).todense()).ravel()
    # row_cover is 1 / (least coverage in the row) up to the stencil weight.
    least = 1.0 / np.maximum(row_cover, 1e-300)
    x = least / (0.1 * ref)
    return 1.0 / (1.0 + x * x) + 1e-3


class _Problem:
    """One net size: design matrices, smoothing, and the solves on it."""

    def __init__(self, points, net, degree, periodic_u, smoothing):
        self.points = points
        self.net = net
        self.degree = degree
        self.periodic_u = periodic_u
        self.smoothing = smoothing
        self.lmat = smoothing_matrix(net, periodic_u)

    def _reg(self, a):
        ata = (a.T @ a).tocsr()
        w = _smoothing_weights(a, self.lmat)
        lw = sp.diags(w) @ self.lmat
        ltl = (lw.T @ lw).tocsr()
        tr_a = ata.diagonal().sum()
        tr_l = max(ltl.diagonal().sum(), 1e-300)
        lam = self.smoothing * tr_a / tr_l
        return ata, lam * ltl

    def least_squares(self, uv):
        """Linear least squares for fixed parameters (eq. 39): 3 right-hand sides, one LU."""
        a, knots = design_matrix(uv, self.net, self.degree, self.periodic_u)
        ata, reg = self._reg(a)
        m = (ata + reg).tocsc()
        try:
            solve = spla.factorized(m)
        except RuntimeError as exc:
            raise FitError(f"least-squares system is singular ({exc})") from exc
        rhs = a.T @ self.points
        c = np.column_stack([solve(rhs[:, j]) for j in range(3)])
        return c, knots

    def surface(self, c, knots):
        nu, nv = self.net
        net = c.reshape(nu, nv, 3)
        if self.periodic_u:
            net = np.concatenate([net, net[: self.degree[0]]], axis=0)
        return BSplineSurface(net, knots, self.degree, periodic=(self.periodic_u, False))

    def greville(self, knots):
        """Greville abscissae (u*, v*) of every distinct control point, (nu * nv, 2)."""
        (tu, tv), (ku, kv) = knots, self.degree
        nu, nv = self.net
        gu = np.array([tu[j + 1:j + ku + 1].mean() for j in range(nu)])
        gv = np.array([tv[j + 1:j + kv + 1].mean() for j in range(nv)])
        if self.periodic_u:
            gu = np.mod(gu, 1.0)
        uu, vv = np.meshgrid(gu, gv, indexing="ij")
        return np.column_stack([uu.ravel(), vv.ravel()])

    def lm_step(self, uv, dirs, c, mu_rel):
        """One Levenberg-Marquardt step on orthogonal distances (eq. 38).

        At a foot point the derivative of a point's distance with respect to the control
        points is e_i^T A_i (e_i the unit residual; the parameter derivative vanishes
        there), so Gauss-Newton is the tangent-distance system
        sum_i A_i^T (e_i e_i^T) A_i. A small point-distance share beta keeps the tangential
        directions determined; mu is the Marquardt damping, relative to the mean diagonal.
        """
        a, _ = design_matrix(uv, self.net, self.degree, self.periodic_u)
        ata, reg = self._reg(a)
        beta = 0.02
        ncp = a.shape[1]
        at = a.T.tocsr()
        blocks = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(i, 3):
                w = dirs[:, i] * dirs[:, j]
                h = (at @ (a.multiply(w[:, None]))).tocsr()
                if i == j:
                    h = h + beta * ata
                blocks[i][j] = h
                if i != j:
                    blocks[j][i] = h.T
        mu = mu_rel * float(max(ata.diagonal().mean(), 1e-300))
        for i in range(3):
            blocks[i][i] = blocks[i][i] + reg + mu * sp.identity(ncp)
        h = sp.bmat(blocks, format="csc")
        # Gradient of the residual energy plus smoothing, at the current c.
        r = a @ c - self.points  # (q, 3)
        rn = np.einsum("qc,qc->q", dirs, r)
        grad = np.concatenate([at @ (dirs[:, i] * rn + beta * r[:, i]) + reg @ c[:, i]
                               for i in range(3)])
        try:
            delta = spla.spsolve(h, -grad, permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:
            raise FitError(f"LM system is singular ({exc})") from exc
        if not np.all(np.isfinite(delta)):
            raise FitError("LM step is not finite")
        return c + delta.reshape(3, ncp).T


def _validate(points, degree, size, tolerance, triangles):
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {p.shape}.")
    if len(p) < 3:
        raise InputError(f"At least 3 points are needed to fit a surface, got {len(p)}.")
    if not np.all(np.isfinite(p)):
        raise InputError(f"points contain {int((~np.isfinite(p)).any(1).sum())} rows with NaN or inf.")
    if isinstance(degree, (tuple, list)):
        ku, kv = (int(d) for d in degree)
    else:
        ku = kv = int(degree)
    if not (1 <= ku <= 5 and 1 <= kv <= 5):
        raise InputError(f"degree must be between 1 and 5, got {degree}.")
    if size is not None:
        nu, nv = (size, size) if np.isscalar(size) else size
        nu, nv = int(nu), int(nv)
        if nu < ku + 1 or nv < kv + 1:
            raise InputError(
                f"size {size} is too small for degree {(ku, kv)}: need at least "
                f"{ku + 1} x {kv + 1} control points.")
        if nu > 4 * MAX_CONTROL_POINTS or nv > 4 * MAX_CONTROL_POINTS:
            raise InputError(f"size {size} is larger than {4 * MAX_CONTROL_POINTS} per direction.")
        size = (nu, nv)
    if tolerance is not None:
        tolerance = float(tolerance)
        if not np.isfinite(tolerance) or tolerance <= 0:
            raise InputError(f"tolerance must be a positive finite length, got {tolerance}.")
    if triangles is not None:
        t = np.asarray(triangles)
        if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
            raise InputError(f"triangles must be an (m, 3) integer array, got {t.shape} {t.dtype}.")
        if len(t) and (t.min() < 0 or t.max() >= len(p)):
            raise InputError(f"triangles index points out of range [0, {len(p)}).")
        triangles = t.astype(np.int64)
    return p, (ku, kv), size, tolerance, triangles


def _base(points, triangles):
    """Base parametrization of the fitted points, extended to points off the triangles."""
    if triangles is None or len(triangles) == 0:
        return parametrize(points, None)
    used = np.zeros(len(points), dtype=bool)
    used[triangles.ravel()] = True
    if used.all():
        return parametrize(points, triangles)
    # Parametrize the triangulated points, then place the others by barycentric transfer.
    idx = np.flatnonzero(used)
    remap = np.full(len(points), -1)
    remap[idx] = np.arange(len(idx))
    sub = parametrize(points[idx], remap[triangles])
    uv_full = np.zeros((len(points), 2))
    uv_full[idx] = sub.uv
    extra = np.flatnonzero(~used)
    tri_sub = remap[triangles]
    mesh = TriangleMesh(points[idx], tri_sub)
    _, _, t, bary = mesh.closest(points[extra])
    corner_uv = sub.uv[tri_sub[t]]  # (e, 3, 2)
    if sub.periodic_u:
        # Unwrap u across the seam before interpolating.
        ref = corner_uv[:, :1, 0]
        corner_uv = corner_uv.copy()
        corner_uv[:, :, 0] = ref + (np.mod(corner_uv[:, :, 0] - ref + 0.5, 1.0) - 0.5)
    ext = np.einsum("qk,qkj->qj", bary, corner_uv)
    if sub.periodic_u:
        ext[:, 0] = np.mod(ext[:, 0], 1.0)
    uv_full[extra] = ext
    sub.uv = uv_full
    return sub


def _plane_patch(points, tolerance, t0, reason):
    """A degree-1, 2 x 2 patch on the best-fit plane: the fallback for tiny faces."""
    c, ax = pca_frame(points)
    q = (points - c) @ ax[:2].T
    lo, hi = q.min(0), q.max(0)
    pad = 1e-9 * max(np.ptp(q[:, 0]), np.ptp(q[:, 1]), 1e-300)
    lo, hi = lo - pad, hi + pad
    corners = np.array([[[lo[0], lo[1]], [lo[0], hi[1]]], [[hi[0], lo[1]], [hi[0], hi[1]]]])
    net = c + corners[..., :1] * ax[0] + corners[..., 1:] * ax[1]
    t = np.array([0.0, 0.0, 1.0, 1.0])
    surf = BSplineSurface(net, (t, t.copy()), (1, 1))
    uv = (q - lo) / np.maximum(hi - lo, 1e-300)
    d = np.abs((points - c) @ ax[2])
    met = bool(d.max() <= tolerance)
    surf.fit_report = FitReport(
        uv=uv, distances=d, max_dist=float(d.max()), mean_dist=float(d.mean()),
        rms=float(np.sqrt(np.mean(d ** 2))), tolerance=tolerance, tolerance_met=met,
        control_net=(2, 2), base="plane", status="plane_fallback",
        reason=reason + ("" if met else f"; max deviation {d.max():.3g} exceeds tolerance {tolerance:.3g}"),
        seconds=time.perf_counter() - t0)
    return surf


def _start_net(n_points, aspect, degree, periodic_u):
    """A first net: a few spans, shaped like the face (aspect = u-length / v-length)."""
    ku, kv = degree
    base = 4
    a = float(np.clip(aspect, 1 / 8, 8))
    nu = int(round(base * np.sqrt(a))) + ku
    nv = int(round(base / np.sqrt(a))) + kv
    return max(nu, ku + 1 + (1 if periodic_u else 0)), max(nv, kv + 1)


def _cap(net, n_points, degree):
    """No more control points than the data determines, at most MAX per direction."""
    nu, nv = net
    ku, kv = degree
    nu = int(min(nu, MAX_CONTROL_POINTS))
    nv = int(min(nv, MAX_CONTROL_POINTS))
    limit = max(n_points // 2, (ku + 1) * (kv + 1))
    while nu * nv > limit and (nu > ku + 1 or nv > kv + 1):
        if nu >= nv and nu > ku + 1:
            nu -= 1
        elif nv > kv + 1:
            nv -= 1
        else:
            nu -= 1
    return nu, nv


def _orthogonal(surf, points, uv, newton=4):
    """Parameter correction: foot points from the current parameters (point inversion)."""
    u, v, closest = surf.project(points, u0=uv[:, 0], v0=uv[:, 1], iterations=newton, order=1)
    d = np.linalg.norm(points - closest, axis=1)
    return np.column_stack([u, v]), d, closest


def _least_squares_stage(prob, points, uv, rounds=2):
    """Linear least squares with parameter correction (Hoschek): solve, re-project, solve."""
    c, knots = prob.least_squares(uv)
    surf = prob.surface(c, knots)
    for _ in range(rounds):
        uv, d, _ = _orthogonal(surf, points, uv)
        c, knots = prob.least_squares(uv)
        surf = prob.surface(c, knots)
    uv, d, foot = _orthogonal(surf, points, uv)
    return {"c": c, "knots": knots, "surf": surf, "uv": uv, "d": d, "foot": foot}


def _lm_stage(prob, points, state, tolerance, iterations):
    """Levenberg-Marquardt on orthogonal distances (eq. 38), from a least-squares state.

    Each step re-finds the foot points (parameter correction); a step is kept only if the
    sum of squared orthogonal distances drops, else the damping grows (Marquardt).
    """
    c, knots, surf = state["c"], state["knots"], state["surf"]
    uv, d, foot = state["uv"], state["d"], state["foot"]
    cost = float(np.sum(d ** 2))
    mu_rel = 1e-6
    its = 0
    for its in range(1, iterations + 1):
        # Gauss-Newton direction of each distance: the unit residual. It is the normal at
        # an interior foot point and stays right where the foot point is clamped to the
        # domain's edge.
        res = foot - points
        dn = np.linalg.norm(res, axis=1, keepdims=True)
        normals = surf.normals(uv[:, 0], uv[:, 1])
        dirs = np.where(dn > 1e-9 * tolerance, res / np.maximum(dn, 1e-300), normals)
        c_new = prob.lm_step(uv, dirs, c, mu_rel)
        s_new = prob.surface(c_new, knots)
        uv_new, d_new, foot_new = _orthogonal(s_new, points, uv)
        cost_new = float(np.sum(d_new ** 2))
        if cost_new < cost:
            gain = (cost - cost_new) / max(cost, 1e-300)
            c, surf, uv, d, foot, cost = c_new, s_new, uv_new, d_new, foot_new, cost_new
            mu_rel = max(mu_rel / 3.0, 1e-9)
            if gain < 2e-2:
                break
        else:
            mu_rel *= 10.0
            if mu_rel > 1e2:
                break
    return {"c": c, "knots": knots, "surf": surf, "uv": uv, "d": d, "foot": foot}, its


def fit_on_net(points, uv, net, degree, periodic_u, *, tolerance, lm_iterations=8,
               smoothing=SMOOTHING):
    """Fit at a fixed net: least squares with parameter correction, then LM.

    Returns (surface, uv, distances, history entry, LM iterations).
    """
    prob = _Problem(points, net, degree, periodic_u, smoothing)
    st = _least_squares_stage(prob, points, uv)
    entry = {"net": tuple(net), "lsq_max": float(st["d"].max()),
             "lsq_rms": float(np.sqrt(np.mean(st["d"] ** 2)))}
    its = 0
    if lm_iterations > 0:
        lm, its = _lm_stage(prob, points, st, tolerance, lm_iterations)
        # LM lowers the sum of squares; keep it unless it breaks a tolerance LSQ met.
        if lm["d"].max() <= max(TOLERANCE_MARGIN * tolerance, st["d"].max()):
            st = lm
        entry.update(lm_max=float(lm["d"].max()), lm_rms=float(np.sqrt(np.mean(lm["d"] ** 2))))
    return st["surf"], st["uv"], st["d"], entry, its


def fit_surface(points, *, degree=3, size=None, tolerance=None, triangles=None,
                parametrization=None, lm_iterations=8, smoothing=SMOOTHING):
    """Fit a B-spline surface to points.

    Parameters
    ----------
    points : (n, 3) float
        The face's points (mesh nodes, inserted points).
    degree : int or (int, int), keyword-only
        ``(ku, kv)``; default 3.
    size : int or (int, int), optional
        Control points per direction. None grows the net until the max deviation meets
        ``tolerance`` (capped by the data and by 64 per direction).
    tolerance : float, optional
        Absolute, in the points' units. Default 1e-4 of the points' bounding-box diagonal.
    triangles : (m, 3) int, optional
        The face's triangulation over (a subset of) ``points``; enables the mesh
        (harmonic) parametrization and the flip check. Points no triangle uses (inserted
        points) get their parameters from the triangle they lie on.
    parametrization : Parametrization, optional
        A base to use instead of choosing one.
    lm_iterations : int, optional
        Levenberg-Marquardt iterations at most per net size (0: least squares with
        parameter correction only).
    smoothing : float, optional
        Thin-plate weight relative to the data term.

    Returns
    -------
    BSplineSurface
        With ``fit_report`` (:class:`FitReport`): foot-point parameters, distances,
        status and reason.
    """
    t0 = time.perf_counter()
    p, degree, size, tolerance, triangles = _validate(points, degree, size, tolerance, triangles)
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    if diag == 0:
        raise InputError("All points coincide: there is no surface to fit.")
    if tolerance is None:
        tolerance = DEFAULT_RELATIVE_TOLERANCE * diag
    # Too few points for the requested degree: a plane patch, not an error.
    ku, kv = degree
    if len(p) < (ku + 1) * (kv + 1) and size is None:
        return _plane_patch(p, tolerance, t0, f"only {len(p)} points: plane patch")
    try:
        base = parametrization if parametrization is not None else _base(p, triangles)
    except ParametrizationError as exc:
        surf = _plane_patch(p, tolerance, t0, f"no parametrization ({exc}): plane patch")
        return surf
    periodic_u = bool(base.periodic_u)
    uv0 = base.uv
    history = []
    net = size if size is not None else _cap(_start_net(len(p), base.aspect, degree, periodic_u), len(p), degree)
    target = TOLERANCE_MARGIN * tolerance
    best = None
    total_its = 0
    for _ in range(12):
        prob = _Problem(p, net, degree, periodic_u, smoothing)
        st = _least_squares_stage(prob, p, uv0)
        entry = {"net": tuple(net), "lsq_max": float(st["d"].max()),
                 "lsq_rms": float(np.sqrt(np.mean(st["d"] ** 2)))}
        grown = _cap((int(np.ceil(net[0] * 1.25)), int(np.ceil(net[1] * 1.25))), len(p), degree)
        at_cap = grown[0] <= net[0] and grown[1] <= net[1]
        final = size is not None or at_cap or st["d"].max() <= target
        # LM where it can decide the outcome: on the final net, or when LSQ is close.
        if lm_iterations > 0 and (final or st["d"].max() <= 2.0 * target):
            lm, its = _lm_stage(prob, p, st, tolerance, lm_iterations)
            total_its += its
            entry.update(lm_max=float(lm["d"].max()),
                         lm_rms=float(np.sqrt(np.mean(lm["d"] ** 2))))
            # LM lowers the sum of squares; keep it unless it breaks what LSQ met.
            if lm["d"].max() <= max(target, st["d"].max()):
                st = lm
            final = final or st["d"].max() <= target
        history.append(entry)
        if best is None or st["d"].max() < best[2].max():
            best = (st["surf"], st["uv"], st["d"], net)
        if final:
            break
        # Grow by the error's h^(k+1) rate (B-spline approximation order), with a floor.
        ratio = (st["d"].max() / target) ** (1.0 / (max(degree) + 1))
        ratio = float(np.clip(1.05 * ratio, 1.2, 2.5))
        net = _cap((int(np.ceil(net[0] * ratio)), int(np.ceil(net[1] * ratio))), len(p), degree)
    surf, uv, d, net = best
    met = bool(d.max() <= tolerance)
    status, reason = "ok", ""
    if not met:
        status = "tolerance_missed"
        reason = (f"max deviation {d.max():.4g} exceeds tolerance {tolerance:.4g} "
                  f"by {d.max() / tolerance:.3g}x at net {net[0]}x{net[1]}")
        if size is None:
            reason += " (growth stopped at the cap: data points or 64 per direction)"
    surf.fit_report = FitReport(
        uv=uv, distances=d, max_dist=float(d.max()), mean_dist=float(d.mean()),
        rms=float(np.sqrt(np.mean(d ** 2))), tolerance=float(tolerance), tolerance_met=met,
        control_net=tuple(int(x) for x in net), base=base.kind, status=status, reason=reason,
        history=history, seconds=time.perf_counter() - t0, lm_iterations=total_its)
    return surf
