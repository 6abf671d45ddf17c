"""B-spline surface fitting: base parametrization, sparse least squares with a fading,
scale-free smoothing term, then Levenberg-Marquardt on orthogonal distances with parameter
correction (method.md "Surface fit"; paper sec. III.D, eq. 38-39).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError, ParametrizationError
from .. import _checks
from ..options import SMOOTHING
from ..spline.bspline import BSplineSurface, clamped_knots, degree_pair, periodic_knots
from ..topology.geometry import TriangleMesh, unwrap_periodic
from ..spline.lsq import DENSE_UNKNOWNS, Rows, rows_at, spd_solve, structure
from .param import parametrize, pca_frame

#: Default tolerance, relative to the bounding-box diagonal of the points.
DEFAULT_RELATIVE_TOLERANCE = 1e-4
#: Data points must meet this fraction of the tolerance, so that the surface between them
#: (which no data point sees) meets the full tolerance too.
TOLERANCE_MARGIN = 0.5
#: Net sizes tried at most while growing to the tolerance.
MAX_GROWTH_ROUNDS = 12
#: Growth stops after this many nets in a row that do not lower the best max error
#: below STALL_GAIN times itself.
STALL_ROUNDS = 2
STALL_GAIN = 0.9
#: Most control points per direction.
MAX_CONTROL_POINTS = 64
#: Above this many points, the first net is tried on a seeded subsample of this size (least
#: squares only): if the tolerance clearly rules it out, the growth step is taken from the
#: sample's error without a pass over all the points.
EXPLORE_SAMPLE = 2500
#: First Marquardt damping, relative to the mean diagonal of A^T A. Steps damped less
#: than about 1e-3 were rejected on every face tried (each rejection costs a foot-point
#: pass), so LM starts there.
LM_DAMPING = 1e-3
#: Levenberg-Marquardt runs only with at least this many points per control point: below
#: it the orthogonal-distance problem is under-determined and LM fits the gaps between
#: the points (measured on the protocol mesh: 210 nodes on a 10 x 10 net).
LM_POINTS_PER_CONTROL = 3
#: Share of the full point distance beside the orthogonal one in the LM system: keeps
#: the net from sliding along the surface where data is thin (corners, edges).
LM_POINT_SHARE = 0.05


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
        One entry per net size tried: net, max distance after least squares and after LM;
        ``sample`` (its size) where a net was judged on a subsample only.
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




class _Problem:
    """One net size: knots, smoothing, sparsity, and the solves on it."""

    def __init__(self, points, net, degree, periodic_u, smoothing, weights=None):
        self.points = points
        self.w = weights
        self.net = net
        self.degree = degree
        self.periodic_u = periodic_u
        self.smoothing = smoothing
        self.smooth, self.pattern = structure(tuple(net), tuple(degree), bool(periodic_u))
        self.lmat = self.smooth.lmat
        nu, nv = net
        self.knots = (periodic_knots(nu, degree[0]) if periodic_u else clamped_knots(nu, degree[0]),
                      clamped_knots(nv, degree[1]))
        self.n = nu * nv
        # Least squares has n unknowns, LM 3n.
        self.dense_lsq = self.n <= DENSE_UNKNOWNS
        self.dense_lm = 3 * self.n <= DENSE_UNKNOWNS

    def rows(self, uv):
        return rows_at(uv, self.net, self.degree, self.periodic_u)

    def _positions(self, rows):
        """Where each block entry of ``rows`` lands among the pattern's entries."""
        if getattr(rows, "_pos_of", None) is not self:
            rows._pos = np.searchsorted(self.pattern.keys, rows.pairs(self.n))
            rows._pos_of = self
        return rows._pos

    def _gram(self, rows, w=None):
        """A^T diag(w) A as data on the pattern."""
        return np.bincount(self._positions(rows), rows.block_grams(w).ravel(),
                           minlength=len(self.pattern.keys))

    def _reg(self, rows):
        """lam L^T W^2 L as data on the pattern, lam scaling the smoothing to the data term
        (scale-free)."""
        sm, pat = self.smooth, self.pattern
        w = sm.weights(rows.coverage())
        ltl = np.bincount(pat.smooth_pos, sm.pv * (w * w)[sm.prow], minlength=len(pat.keys))
        tr_l = max(float(ltl[pat.diag].sum()), 1e-300)
        lam = self.smoothing * rows.trace(self.w) / tr_l
        return lam * ltl

    def least_squares(self, rows):
        """Linear least squares for fixed parameters (eq. 39): 3 right-hand sides, one
        factorisation."""
        m = self.pattern.matrix(self._gram(rows, self.w) + self._reg(rows), self.dense_lsq)
        rhs = rows.rmatvec(self.points if self.w is None else self.points * self.w[:, None])
        return spd_solve(m, rhs, "least-squares"), self.knots

    def surface(self, c, knots=None):
        nu, nv = self.net
        net = c.reshape(nu, nv, 3)
        if self.periodic_u:
            net = np.concatenate([net, net[: self.degree[0]]], axis=0)
        return BSplineSurface(net, self.knots, self.degree, periodic=(self.periodic_u, False))

    def lm_system(self, rows, dirs, c, foot):
        """The Levenberg-Marquardt normal system at a foot-point state (eq. 38), undamped.

        At a foot point the derivative of a point's distance with respect to the control
        points is e_i^T A_i (e_i the unit residual; the parameter derivative vanishes
        there), so Gauss-Newton is the tangent-distance system
        sum_i A_i^T (e_i e_i^T) A_i. A small point-distance share beta keeps the tangential
        directions determined. The six coordinate blocks sum_i e_ia e_ib A_i^T A_i come
        from the per-cell products of :class:`Rows`, straight into the fixed pattern.

        Returns (H data, gradient, damping scale): the step solves (H + mu scale I) d = -g
        with unknowns point-major (3 i + coordinate).
        """
        beta = LM_POINT_SHARE
        pat = self.pattern
        reg = self._reg(rows)
        data3 = np.empty(9 * len(pat.keys))
        for i in range(3):
            for j in range(i, 3):
                w = dirs[:, i] * dirs[:, j]
                if i == j:
                    w = w + beta
                if self.w is not None:
                    w = w * self.w
                g = self._gram(rows, w)
                if i == j:
                    g += reg
                data3[pat.idx3[i][j]] = g
                if i != j:
                    data3[pat.idx3[j][i]] = g
        scale = float(max(rows.diagonal().mean(), 1e-300))
        # Gradient of the residual energy plus smoothing, at the current c (A c = foot).
        r = foot - self.points  # (q, 3)
        rn = np.einsum("qc,qc->q", dirs, r)
        res = dirs * rn[:, None] + beta * r
        if self.w is not None:
            res = res * self.w[:, None]
        g = rows.rmatvec(res) + pat.matrix(reg, False) @ c
        return data3, g.ravel(), scale

    def lm_solve(self, system, c, mu_rel):
        """One damped step of :meth:`lm_system`: the new control points."""
        data3, grad, scale = system
        data = data3.copy()
        data[self.pattern.diag3] += mu_rel * scale
        m = self.pattern.matrix3(data, self.dense_lm)
        delta = spd_solve(m, -grad[:, None], "LM")[:, 0]
        return c + delta.reshape(self.n, 3)

def _validate(points, degree, size, tolerance, triangles):
    p = _checks.points(points)
    if len(p) < 3:
        raise InputError(f"At least 3 points are needed to fit a surface, got {len(p)}.")
    ku, kv = degree_pair(degree)
    if not (1 <= ku <= 5 and 1 <= kv <= 5):
        raise InputError(f"degree must be between 1 and 5, got {degree}.")
    if size is not None:
        try:
            nu, nv = degree_pair(size)
        except InputError:
            raise InputError(f"control_points must be an int or a pair of ints, got {size!r}.") from None
        if nu < ku + 1 or nv < kv + 1:
            raise InputError(
                f"control_points {size} is too small for degree {(ku, kv)}: need at least "
                f"{ku + 1} x {kv + 1} control points.")
        if nu > 4 * MAX_CONTROL_POINTS or nv > 4 * MAX_CONTROL_POINTS:
            raise InputError(f"control_points {size} is larger than {4 * MAX_CONTROL_POINTS} per "
                             "direction.")
        size = (nu, nv)
    if tolerance is not None and (isinstance(tolerance, (bool, str)) or np.ndim(tolerance) != 0):
        raise InputError(f"tolerance must be a positive length, got {tolerance!r}.")
    if tolerance is not None:
        tolerance = float(tolerance)
        if not np.isfinite(tolerance) or tolerance <= 0:
            raise InputError(f"tolerance must be a positive finite length, got {tolerance}.")
    if triangles is not None:
        triangles = _checks.triangles(triangles, len(p))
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
    # Unwrap u across a periodic seam before interpolating.
    corner_uv = unwrap_periodic(corner_uv, sub.periodic_u)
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


#: Foot-point iterations stop once a parameter step is below this share of the domain: far
#: below any tolerance (the distance changes at second order in the step).
FOOT_TOL = 1e-9


def _orthogonal(surf, points, uv, newton=4, prob=None, first=None):
    """Parameter correction: foot points from the current parameters (point inversion).

    Returns (uv, distances, foot points); with ``prob`` also the state the next solve
    reuses: the unit normals and the surface basis at the foot points (the design rows
    come from it), all from the Newton pass's own last evaluation. ``first``
    is the basis at ``uv`` when known (from the previous surface on the same knots).
    """
    tol = FOOT_TOL if prob is not None else 1e-11
    u, v, basis, (foot, su, sv) = surf.foot_points(points, uv[:, 0], uv[:, 1], newton,
                                                    first=first, tol=tol)
    d = np.linalg.norm(points - foot, axis=1)
    uv = np.column_stack([u, v])
    if prob is None:
        return uv, d, foot
    n = np.cross(su, sv)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return uv, d, foot, n, basis


def _rows_of(prob, basis):
    """:class:`Rows` from a surface basis of :meth:`BSplineSurface._basis` on prob's net."""
    iu, iv, du, dv = basis
    if prob.periodic_u:
        iu = np.mod(iu, prob.net[0])
    return Rows(iu.T, iv.T, du[0].T, dv[0].T, prob.net)


class _State(dict):
    """A fit state; its design rows are built on first use (rejected LM trials never
    need them)."""

    def __missing__(self, key):
        if key != "rows":
            raise KeyError(key)
        self["rows"] = rows = _rows_of(self["prob"], self["basis"])
        return rows


def _state(prob, c, points, uv, first=None):
    """Surface of c, its foot points from uv, and what the next solve reuses."""
    surf = prob.surface(c)
    uv, d, foot, normals, basis = _orthogonal(surf, points, uv, prob=prob, first=first)
    return _State(c=c, knots=prob.knots, surf=surf, uv=uv, d=d, foot=foot, normals=normals,
                  basis=basis, prob=prob)


def _least_squares_stage(prob, points, uv, rounds=2, rows=None):
    """Linear least squares with parameter correction (Hoschek): solve, re-project, solve."""
    c, _ = prob.least_squares(rows if rows is not None else prob.rows(uv))
    st = _state(prob, c, points, uv)
    for _ in range(rounds):
        c, _ = prob.least_squares(st["rows"])
        st = _state(prob, c, points, st["uv"], st["basis"])
    return st


def _lm_stage(prob, points, state, tolerance, iterations):
    """Levenberg-Marquardt on orthogonal distances (eq. 38), from a least-squares state.

    Each step re-finds the foot points (parameter correction); a step is kept only if the
    sum of squared orthogonal distances drops, else the damping grows (Marquardt). A
    rejected step keeps the foot points, so its normal system is reused.
    """
    st = state
    w = prob.w if prob.w is not None else 1.0
    cost = float(np.sum(w * st["d"] ** 2))
    mu_rel = LM_DAMPING
    its = 0
    system = None
    for its in range(1, iterations + 1):
        if system is None:
            # Gauss-Newton direction of each distance: the unit residual. It is the normal
            # at an interior foot point and stays right where the foot point is clamped to
            # the domain's edge.
            res = st["foot"] - points
            dn = np.linalg.norm(res, axis=1, keepdims=True)
            dirs = np.where(dn > 1e-9 * tolerance, res / np.maximum(dn, 1e-300), st["normals"])
            system = prob.lm_system(st["rows"], dirs, st["c"], st["foot"])
        c_new = prob.lm_solve(system, st["c"], mu_rel)
        new = _state(prob, c_new, points, st["uv"], st["basis"])
        cost_new = float(np.sum(w * new["d"] ** 2))
        if cost_new < cost:
            gain = (cost - cost_new) / max(cost, 1e-300)
            st, cost, system = new, cost_new, None
            mu_rel = max(mu_rel / 3.0, 1e-9)
            if gain < 2e-2:
                break
        else:
            mu_rel *= 10.0
            if mu_rel > 1e2:
                break
    return st, its


def _next_net(net, error, target, degree, n_cap):
    """The next net to try: grown by the error's h^(k+1) rate (the B-spline approximation
    order), by 1.2 to 2.5 times, within the cap."""
    ratio = (error / target) ** (1.0 / (max(degree) + 1))
    ratio = float(np.clip(1.05 * ratio, 1.2, 2.5))
    return _cap((int(np.ceil(net[0] * ratio)), int(np.ceil(net[1] * ratio))), n_cap, degree)


@dataclass
class _Growth:
    """Where the growth of the net ended: the best state, and why it stopped."""

    surf: object
    uv: np.ndarray
    d: np.ndarray
    net: tuple
    history: list
    rounds: int
    lm_iterations: int
    stalled: bool
    at_cap: bool


def _grow(p, uv0, degree, periodic_u, aspect, *, size, tolerance, smoothing, weights,
          lm_iterations, n_cap):
    """Fit nets of growing size until the max distance at the points meets the target
    (``TOLERANCE_MARGIN`` of the tolerance), the cap is reached or the growth stalls;
    one net only when ``size`` is given. Keeps the best net seen."""
    history = []
    net = size if size is not None else _cap(_start_net(n_cap, aspect, degree, periodic_u),
                                             n_cap, degree)
    target = TOLERANCE_MARGIN * tolerance
    best = None
    total_its = 0
    explore = None
    if size is None and len(p) > EXPLORE_SAMPLE:
        pick = np.sort(np.random.default_rng(0).choice(len(p), EXPLORE_SAMPLE, replace=False))
        explore = (p[pick], uv0[pick], None if weights is None else weights[pick])
    rounds = 0
    stalls, stalled, at_cap = 0, False, False
    for rounds in range(1, MAX_GROWTH_ROUNDS + 1):
        grown = _cap((int(np.ceil(net[0] * 1.25)), int(np.ceil(net[1] * 1.25))), n_cap, degree)
        at_cap = grown[0] <= net[0] and grown[1] <= net[1]
        if explore is not None and not at_cap and net[0] * net[1] <= EXPLORE_SAMPLE // 8:
            # A net whose least squares misses twice the target on a subsample is not the
            # answer (the full data would not even try LM on it): grow from the sample's
            # error. Only the first net: after it the growth rule is close.
            ps, uvs, ws = explore
            st = _least_squares_stage(_Problem(ps, net, degree, periodic_u, smoothing, ws), ps, uvs)
            explore = None
            if st["d"].max() > 2.0 * target:
                history.append({"net": tuple(net), "lsq_max": float(st["d"].max()),
                                "lsq_rms": float(np.sqrt(np.mean(st["d"] ** 2))),
                                "sample": len(ps)})
                net = _next_net(net, st["d"].max(), target, degree, n_cap)
                continue
        explore = None
        prob = _Problem(p, net, degree, periodic_u, smoothing, weights)
        st = _least_squares_stage(prob, p, uv0)
        entry = {"net": tuple(net), "lsq_max": float(st["d"].max()),
                 "lsq_rms": float(np.sqrt(np.mean(st["d"] ** 2)))}
        final = size is not None or at_cap or st["d"].max() <= target
        # LM where it can decide the outcome: on the final net, or when LSQ is close; and
        # only where the data determines it: orthogonal distances give one equation per
        # point, against three unknowns per control point.
        lm_ok = len(p) >= LM_POINTS_PER_CONTROL * net[0] * net[1]
        if lm_iterations > 0 and lm_ok and (final or st["d"].max() <= 2.0 * target):
            lm, its = _lm_stage(prob, p, st, tolerance, lm_iterations)
            total_its += its
            entry.update(lm_max=float(lm["d"].max()),
                         lm_rms=float(np.sqrt(np.mean(lm["d"] ** 2))))
            # LM lowers the sum of squares; keep it unless it breaks what LSQ met.
            if lm["d"].max() <= max(target, st["d"].max()):
                st = lm
            final = final or st["d"].max() <= target
        history.append(entry)
        prev_best = np.inf if best is None else float(best[2].max())
        if best is None or st["d"].max() < best[2].max():
            best = (st["surf"], st["uv"], st["d"], net)
        if final:
            break
        # Stagnation: when larger nets stop lowering the error (a floor set by the data:
        # noise, facets, inconsistent constraints), more growth only costs time.
        stalls = stalls + 1 if st["d"].max() > STALL_GAIN * prev_best else 0
        if stalls >= STALL_ROUNDS:
            stalled = True
            break
        net = _next_net(net, st["d"].max(), target, degree, n_cap)
    surf, uv, d, net = best
    return _Growth(surf, uv, d, net, history, rounds, total_its, stalled, at_cap)


def _miss_reason(g, tolerance, size, n_cap, degree):
    """Why a fit missed its tolerance: by how much, at what net, and why growth stopped."""
    ku, kv = degree
    d = g.d
    reason = (f"max deviation {d.max():.4g} exceeds tolerance {tolerance:.4g} "
              f"by {d.max() / tolerance:.3g}x at net {g.net[0]}x{g.net[1]}")
    if size is None:
        if g.stalled:
            reason += (f" (growth stopped: {STALL_ROUNDS} larger nets did not lower the "
                       f"error by {100 * (1 - STALL_GAIN):.0f}%)")
        elif g.at_cap:
            reason += (f" (growth stopped at the cap: {n_cap} points allow at most "
                       f"{max(n_cap // 2, (ku + 1) * (kv + 1))} control points, and 64 per direction)")
        else:
            reason += f" (growth stopped after {g.rounds} rounds)"
    return reason


def fit_surface(points, *, degree=3, control_points=None, tolerance=None, triangles=None,
                parametrization=None, lm_iterations=8, smoothing=SMOOTHING, weights=None,
                size=None):
    """Fit a B-spline surface to points.

    Parameters
    ----------
    points : (n, 3) float
        The face's points (mesh nodes, inserted points).
    degree : int or (int, int), keyword-only
        ``(ku, kv)``; default 3.
    control_points : int or (int, int), optional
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
    weights : (n,) float, optional
        Positive weight of each point in the least-squares and LM sums (default 1). The
        B-rep gives its shared edge curves' samples a large weight, so the surface meets
        the curves its edges are built on (a tight B-rep, not wide OCCT tolerances).
    size : int or (int, int), optional
        Deprecated name of ``control_points``.

    Returns
    -------
    BSplineSurface
        With ``fit_report`` (:class:`FitReport`): foot-point parameters, distances,
        status and reason.
    """
    t0 = time.perf_counter()
    if size is not None:
        warnings.warn("fit_surface(size=...) is now control_points=...; size will go.",
                      DeprecationWarning, stacklevel=2)
        if control_points is not None:
            raise InputError("Give control_points only (size is its old name), not both.")
        control_points = size
    p, degree, size, tolerance, triangles = _validate(points, degree, control_points, tolerance,
                                                      triangles)
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (len(p),) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
            raise InputError(f"weights must be {len(p)} positive finite numbers, one per point.")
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
    # Heavier points (edge-curve constraints) sit on the border only: they do not raise
    # the cap on the net, which is what the face's own points can determine.
    n_cap = len(p) if weights is None else int(np.count_nonzero(weights <= 1.0)) or len(p)
    g = _grow(p, base.uv, degree, bool(base.periodic_u), base.aspect, size=size,
              tolerance=tolerance, smoothing=smoothing, weights=weights,
              lm_iterations=lm_iterations, n_cap=n_cap)
    met = bool(g.d.max() <= tolerance)
    status, reason = ("ok", "") if met else (
        "tolerance_missed", _miss_reason(g, tolerance, size, n_cap, degree))
    surf = g.surf
    surf.fit_report = FitReport(
        uv=g.uv, distances=g.d, max_dist=float(g.d.max()), mean_dist=float(g.d.mean()),
        rms=float(np.sqrt(np.mean(g.d ** 2))), tolerance=float(tolerance), tolerance_met=met,
        control_net=tuple(int(x) for x in g.net), base=base.kind, status=status, reason=reason,
        history=g.history, seconds=time.perf_counter() - t0, lm_iterations=g.lm_iterations)
    return surf
