"""B-spline curves through the node chains of CAD edges (paper eq. 1-4, method.md step 5).

Open chains: clamped B-splines on [0, 1] with centripetal parameters (eq. 2-3, with
``u_n = 1``; the paper misprints ``u_n = 0``) and averaged knots (eq. 4).

Closed chains (first point == last point) give a **periodic** B-spline of period 1:
C^(k-1) across the seam. Its full knot vector ``t`` extends the breakpoints in [0, 1) by
one period's worth on each side, and ``control_points`` holds ``n + k`` rows whose last
``k`` repeat the first ``k`` (scipy's periodic layout). The distinct poles of a periodic
curve for a CAD kernel are ``control_points[:-k]``, with breakpoints
``knots[k : len(control_points) + 1]`` (one period; for even degree it starts at the first
breakpoint, not at 0).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.interpolate import BSpline

from ...errors import FitError, InputError, MeshcadWarning
from .. import _checks

__all__ = [
    "BSplineCurve",
    "chord_parameters",
    "averaged_knots",
    "interpolate_curve",
    "approximate_curve",
    "fit_edge_curve",
    "DENSE_CHAIN",
]

#: fit_edge_curve interpolates chains up to this many points and approximates longer ones.
DENSE_CHAIN = 40
# Default approximation tolerance of fit_edge_curve, relative to the chain's length.
_REL_TOLERANCE = 1e-4


@dataclass
class BSplineCurve:
    """A B-spline curve in 3-D, in scipy's vocabulary.

    Attributes
    ----------
    degree : int
        Polynomial degree k.
    knots : (n + k + 1,) float64
        Full knot vector t. Clamped curves repeat 0 and 1 k + 1 times.
    control_points : (n, 3) float64
        Coefficients. For a periodic curve the last k rows repeat the first k.
    periodic : bool
        Periodic (closed, C^(k-1) at the seam) with period ``domain[1] - domain[0]``.
    """

    degree: int
    knots: np.ndarray
    control_points: np.ndarray
    periodic: bool = False

    def __post_init__(self):
        self.knots = np.asarray(self.knots, dtype=np.float64)
        self.control_points = np.asarray(self.control_points, dtype=np.float64)
        k, n = int(self.degree), len(self.control_points)
        if k < 0 or len(self.knots) != n + k + 1:
            raise InputError(
                f"a degree-{k} B-spline with {n} control points needs {n + k + 1} knots, "
                f"got {len(self.knots)}"
            )
        self._spline = BSpline(
            self.knots, self.control_points, k,
            extrapolate="periodic" if self.periodic else False,
        )

    @property
    def domain(self) -> tuple:
        """Parameter interval ``(t[k], t[n])``."""
        k, n = self.degree, len(self.control_points)
        return float(self.knots[k]), float(self.knots[n])

    def _params(self, u) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=np.float64))
        if not self.periodic:
            lo, hi = self.domain
            span = hi - lo
            if np.any(u < lo - 1e-12 * span) or np.any(u > hi + 1e-12 * span):
                raise InputError(f"curve parameters must lie in the domain [{lo}, {hi}]")
            u = np.clip(u, lo, hi)
        return u

    def evaluate(self, u) -> np.ndarray:
        """Points at parameters ``u`` (q,), shape (q, 3)."""
        return np.asarray(self._spline(self._params(u)))

    def __call__(self, u) -> np.ndarray:
        return self.evaluate(u)

    def derivative(self, u, order: int = 1) -> np.ndarray:
        """Derivative of the given order at ``u`` (q,), shape (q, 3)."""
        if order < 0:
            raise InputError(f"order={order}: derivatives are of order >= 0")
        if order > self.degree:
            return np.zeros((len(np.atleast_1d(u)), 3))
        return np.asarray(self._spline(self._params(u), nu=order))


# ---------------------------------------------------------------------------------------


def _check_degree(degree) -> int:
    if isinstance(degree, (bool, np.bool_)) or not isinstance(degree, (int, np.integer)) or degree < 1:
        raise InputError(f"degree={degree!r}: give an integer >= 1")
    return int(degree)


def _dedupe(pts: np.ndarray) -> np.ndarray:
    """Drop consecutive repeated points (their parameters would coincide)."""
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    scale = max(float(np.linalg.norm(pts.max(0) - pts.min(0))), 1e-300)
    rep = step <= 1e-14 * scale
    if np.any(rep):
        warnings.warn(
            f"dropped {int(rep.sum())} repeated consecutive point(s) from the chain",
            MeshcadWarning, stacklevel=3,
        )
    keep = np.concatenate([[True], ~rep])
    return pts[keep]


def _is_closed_raw(pts: np.ndarray) -> bool:
    scale = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return len(pts) > 2 and bool(np.linalg.norm(pts[0] - pts[-1]) <= 1e-12 * max(scale, 1e-300))


def chord_parameters(points, *, alpha=0.5) -> np.ndarray:
    """Chord-power parameters of a chain (paper eq. 2-3 for ``alpha = 0.5``, centripetal).

    ``u_0 = 0``, ``u_k = u_(k-1) + |Q_k - Q_(k-1)|^alpha / d``, ``u_n = 1`` (eq. 2 prints
    ``u_n = 0``), with ``d`` the sum of all ``|Q_k - Q_(k-1)|^alpha``. ``alpha = 1`` gives
    chord length, ``alpha = 0`` uniform parameters.

    Parameters
    ----------
    points : (n, 3) float
        The chain.
    alpha : float, default: 0.5
        Exponent of the chord lengths, in [0, 1].

    Returns
    -------
    (n,) float64
        Non-decreasing parameters from 0 to 1.
    """
    pts = _checks.points(points, min_count=2)
    if not 0.0 <= float(alpha) <= 1.0:
        raise InputError(f"alpha={alpha}: use a value in [0, 1] (0.5 = centripetal)")
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1) ** float(alpha)
    total = steps.sum()
    if not total > 0:
        raise InputError("all points of the chain coincide; a curve needs distinct points")
    u = np.concatenate([[0.0], np.cumsum(steps) / total])
    u[-1] = 1.0
    return u


def averaged_knots(u, k) -> np.ndarray:
    """Clamped knot vector by averaging (paper eq. 4; Piegl & Tiller eq. 9.8).

    ``t_0 = ... = t_k = 0``, ``t_(j+k) = (u_j + ... + u_(j+k-1)) / k`` for j = 1 .. n-k,
    and ``t_(m-k) = ... = t_m = 1``, for parameters ``u_0 .. u_n``.

    Parameters
    ----------
    u : (n + 1,) float
        Non-decreasing parameters from 0 to 1.
    k : int
        Degree, at most n.

    Returns
    -------
    (n + k + 2,) float64
        The full knot vector.
    """
    u = np.asarray(u, dtype=np.float64).reshape(-1)
    k = _check_degree(k)
    n = len(u) - 1
    if n < k:
        raise InputError(f"{n + 1} parameters cannot carry a degree-{k} spline; need >= {k + 1}")
    if np.any(np.diff(u) < 0):
        raise InputError("parameters u must be non-decreasing")
    # Moving average of k consecutive parameters u_j .. u_(j+k-1), j = 1 .. n-k.
    c = np.concatenate([[0.0], np.cumsum(u)])
    inner = (c[1 + k:n + 1] - c[1:n + 1 - k]) / k
    return np.concatenate([np.full(k + 1, u[0]), inner, np.full(k + 1, u[-1])])


def _periodic_knots(breaks: np.ndarray, k: int) -> np.ndarray:
    """Full knot vector of a period-1 spline with breakpoints (M,) in [0, 1), b_0 = 0."""
    M = len(breaks)
    i = np.arange(-k, M + k + 1)
    return breaks[i % M] + np.floor_divide(i, M)


def _periodic_design(x: np.ndarray, t: np.ndarray, k: int, M: int):
    """Collocation matrix (q, M) of a periodic spline: columns j and j + M folded."""
    B = BSpline.design_matrix(np.clip(x, t[k], t[-k - 1]), t, k).tocoo()
    return sp.coo_matrix((B.data, (B.row, B.col % M)), shape=(len(x), M)).tocsr()


def interpolate_curve(points, *, degree=3, closed=None) -> BSplineCurve:
    """The B-spline curve through a chain of points (paper eq. 1-4).

    Parameters
    ----------
    points : (n, 3) float
        The chain, in order. Consecutive repeats are dropped (with a warning).
    degree : int, default: 3
        Degree; lowered to ``n - 1`` for short open chains (2 points give a line).
    closed : bool, optional
        Closed periodic curve (needs first point == last point). Default: closed when the
        first point equals the last.

    Returns
    -------
    BSplineCurve
        Open: clamped, domain [0, 1], centripetal parameters, averaged knots; the curve
        passes through every point at its parameter. Closed: periodic (module notes),
        breakpoints at the parameters (odd degree) or midway between them (even degree).
    """
    pts = _dedupe(_checks.points(points, min_count=2))
    k = _check_degree(degree)
    is_closed = _is_closed_raw(pts) if closed is None else bool(closed)
    if is_closed:
        if not _is_closed_raw(pts):
            raise InputError(
                "closed=True needs a closed chain: repeat the first point at the end"
            )
        return _interpolate_periodic(pts, k)
    if len(pts) < 2:
        raise InputError("the chain has fewer than 2 distinct points")
    k = min(k, len(pts) - 1)
    u = chord_parameters(pts)
    t = averaged_knots(u, k)
    B = BSpline.design_matrix(u, t, k).toarray()
    try:
        c = scipy.linalg.solve(B, pts)
    except (np.linalg.LinAlgError, ValueError) as exc:  # pragma: no cover - Schoenberg-Whitney holds
        raise FitError(f"curve interpolation failed: {exc}") from None
    return BSplineCurve(k, t, c, periodic=False)


def _interpolate_periodic(pts: np.ndarray, k: int) -> BSplineCurve:
    uniq = pts[:-1]
    M = len(uniq)
    if M < 3:
        raise InputError(f"a closed chain needs at least 3 distinct points, got {M}")
    k = min(k, M - 1)
    u = chord_parameters(pts)  # (M + 1,), u[M] = 1 at the seam
    # Breakpoints at the parameters (odd k) or midway (even k), as in open interpolation;
    # for even k the period starts at the first breakpoint (domain [shift, shift + 1]).
    breaks = u[:-1] if k % 2 == 1 else 0.5 * (u[:-1] + u[1:])
    shift = float(breaks[0])
    breaks = breaks - shift
    t = _periodic_knots(breaks, k) + shift
    B = _periodic_design(np.mod(u[:-1] - shift, 1.0) + shift, t, k, M).toarray()
    try:
        c = scipy.linalg.solve(B, uniq)
    except (np.linalg.LinAlgError, ValueError) as exc:  # pragma: no cover
        raise FitError(f"closed curve interpolation failed: {exc}") from None
    return BSplineCurve(k, t, np.concatenate([c, c[:k]]), periodic=True)


def _spread_knots(u: np.ndarray, n_ctrl: int, k: int) -> np.ndarray:
    """Clamped knots for least squares (Piegl & Tiller eq. 9.68-9.69): every span has data."""
    m = len(u) - 1
    n = n_ctrl - 1
    d = (m + 1) / (n - k + 1)
    j = np.arange(1, n - k + 1)
    i = np.floor(j * d).astype(int)
    a = j * d - i
    inner = (1.0 - a) * u[i - 1] + a * u[np.minimum(i, m)]
    return np.concatenate([np.zeros(k + 1), inner, np.ones(k + 1)])


def _lsq_open(pts, u, n_ctrl, k) -> BSplineCurve:
    """Least squares with the end points interpolated (Piegl & Tiller 9.4.1)."""
    t = _spread_knots(u, n_ctrl, k)
    B = BSpline.design_matrix(u, t, k).tocsc()
    R = pts - B[:, [0]].toarray() * pts[0] - B[:, [n_ctrl - 1]].toarray() * pts[-1]
    A = B[1:-1, 1:n_ctrl - 1]
    c = np.empty((n_ctrl, 3))
    c[0], c[-1] = pts[0], pts[-1]
    if n_ctrl > 2:
        AtA = (A.T @ A).tocsc()
        c[1:-1] = np.asarray(spla.spsolve(AtA, A.T @ R[1:-1])).reshape(-1, 3)
    return BSplineCurve(k, t, c, periodic=False)


def _lsq_periodic(pts, u, M, k) -> BSplineCurve:
    """Periodic least squares with M distinct poles; breakpoints spread over the data."""
    uniq, uu = pts[:-1], u[:-1]
    # Breakpoints at quantiles of the data parameters, so every span holds data; the
    # origin moves to the first breakpoint (period 1 all the same).
    q = (np.arange(M) + 0.5) * len(uu) / M
    raw = np.interp(q, np.arange(len(uu)) + 0.5, uu)
    shift = float(raw[0])
    t = _periodic_knots(raw - shift, k) + shift
    x = np.mod(uu - shift, 1.0) + shift
    B = _periodic_design(x, t, k, M)
    AtA = (B.T @ B).tocsc()
    c = np.asarray(spla.spsolve(AtA, B.T @ uniq)).reshape(-1, 3)
    return BSplineCurve(k, t, np.concatenate([c, c[:k]]), periodic=True)


def _max_deviation(curve: BSplineCurve, pts: np.ndarray, u: np.ndarray) -> float:
    # Distance at the data parameter: an upper bound of the distance to the curve.
    return float(np.max(np.linalg.norm(curve.evaluate(u) - pts, axis=1)))


def approximate_curve(points, *, degree=3, tolerance, max_ctrl=None, closed=None) -> BSplineCurve:
    """A least-squares B-spline with as few control points as meet ``tolerance``.

    For dense or noisy chains. Parameters are centripetal; open curves interpolate the
    end points and use Piegl & Tiller's knot placement (every knot span holds data). The
    control count grows (doubling, then bisection) until the largest distance from a
    point to the curve at its parameter is at most ``tolerance``.

    Parameters
    ----------
    points : (n, 3) float
        The chain, in order.
    degree : int, default: 3
        Degree (lowered for very short chains).
    tolerance : float
        Largest allowed deviation, in the points' units (> 0).
    max_ctrl : int, optional
        Most distinct control points to try. Default: the number of points (for an open
        chain that is interpolation, which meets any tolerance).
    closed : bool, optional
        As in :func:`interpolate_curve`.

    Returns
    -------
    BSplineCurve
        The smallest curve found that meets ``tolerance``; if none up to ``max_ctrl``
        does, the one with ``max_ctrl`` poles, with a :class:`MeshcadWarning`.
    """
    pts = _dedupe(_checks.points(points, min_count=2))
    k = _check_degree(degree)
    try:
        tol = float(tolerance)
    except (TypeError, ValueError):
        raise InputError(f"tolerance={tolerance!r}: give a positive length") from None
    if not tol > 0 or not np.isfinite(tol):
        raise InputError(f"tolerance={tolerance!r}: give a positive length")
    is_closed = _is_closed_raw(pts) if closed is None else bool(closed)
    if is_closed and not _is_closed_raw(pts):
        raise InputError("closed=True needs a closed chain: repeat the first point at the end")
    u = chord_parameters(pts)
    if is_closed:
        n_avail = len(pts) - 1
        if n_avail < 3:
            raise InputError(f"a closed chain needs at least 3 distinct points, got {n_avail}")
        k = min(k, n_avail - 1)
        lo = k + 1
        fit = lambda nc: _lsq_periodic(pts, u, nc, k)  # noqa: E731
    else:
        n_avail = len(pts)
        k = min(k, n_avail - 1)
        lo = k + 1
        fit = lambda nc: _lsq_open(pts, u, nc, k)  # noqa: E731
    hi = n_avail if max_ctrl is None else int(max_ctrl)
    if hi < lo:
        raise InputError(f"max_ctrl={max_ctrl}: a degree-{k} curve needs at least {lo} control points")
    hi = min(hi, n_avail)

    def attempt(nc):
        if nc >= n_avail:  # as many poles as points: interpolation
            c = interpolate_curve(pts, degree=k, closed=is_closed)
        else:
            c = fit(nc)
        return c, _max_deviation(c, pts, u)

    # Doubling until the tolerance is met, then bisection for the smallest count.
    nc, fail, best = lo, lo - 1, None
    while True:
        curve, dev = attempt(nc)
        if dev <= tol:
            best = (nc, curve)
            break
        fail = nc
        if nc >= hi:
            warnings.warn(
                f"no curve with up to {hi} control points meets tolerance {tol:g} "
                f"(deviation {dev:.3g}); returning the {hi}-pole fit",
                MeshcadWarning, stacklevel=2,
            )
            return curve
        nc = min(2 * nc, hi)
    good = best[0]
    while good - fail > 1:
        mid = (good + fail) // 2
        curve, dev = attempt(mid)
        if dev <= tol:
            good, best = mid, (mid, curve)
        else:
            fail = mid
    return best[1]


def fit_edge_curve(points, *, degree=3, tolerance=None) -> BSplineCurve:
    """The curve of a CAD edge: interpolation for short chains, approximation for dense.

    Chains of up to :data:`DENSE_CHAIN` points are interpolated (FE nodes are exact
    samples). Longer chains are approximated to ``tolerance`` (default: 1e-4 of the
    chain's polyline length), which keeps the control count proportional to the shape's
    detail, not the mesh density. A closed chain (first == last) gives a periodic curve.

    Parameters
    ----------
    points : (n, 3) float
        The chain, in order.
    degree : int, default: 3
        Degree.
    tolerance : float, optional
        Approximation tolerance, in the points' units. Given: approximation is used for
        chains longer than ``DENSE_CHAIN``; always met (or warned about).

    Returns
    -------
    BSplineCurve
    """
    pts = _checks.points(points, min_count=2)
    if len(pts) <= DENSE_CHAIN:
        return interpolate_curve(pts, degree=degree)
    if tolerance is None:
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        if not length > 0:
            raise InputError("all points of the chain coincide; a curve needs distinct points")
        tolerance = _REL_TOLERANCE * length
    return approximate_curve(pts, degree=degree, tolerance=tolerance)
