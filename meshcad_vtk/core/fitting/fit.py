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
from ..spline.bspline import BSplineSurface, degree_pair
from ..topology.geometry import TriangleMesh, unwrap_periodic
from .problem import NetProblem, least_squares_stage, lm_stage
from .select import choose_net
from .param import parametrize, pca_frame, sphere_uv, torus_uv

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
#: Faces of up to this many points choose their net by held-out nodes; above it the data
#: is dense against any net the tolerance asks for, and the growth's net stands.
SELECT_MAX_POINTS = 6000
#: Above this many points, the first net is tried on a seeded subsample of this size (least
#: squares only): if the tolerance clearly rules it out, the growth step is taken from the
#: sample's error without a pass over all the points.
EXPLORE_SAMPLE = 2500
#: Levenberg-Marquardt runs only with at least this many points per control point: below
#: it the orthogonal-distance problem is under-determined and LM fits the gaps between
#: the points (measured on the protocol mesh: 210 nodes on a 10 x 10 net).
LM_POINTS_PER_CONTROL = 3
#: Samples per pole of a sphere base along u: two per control column of the largest net,
#: so every column of the pole row is held to the pole.
POLE_SAMPLES = 2 * MAX_CONTROL_POINTS
#: A pole sample's weight, as an edge-curve sample's: the net's end row must close to a
#: point (a degenerate edge of the B-rep face), not merely near one.
POLE_WEIGHT = 100.0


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


def _base(points, triangles, kinds=None):
    """Base parametrization of the fitted points, extended to points off the triangles."""
    kw = {} if kinds is None else {"kinds": tuple(kinds)}
    if triangles is None or len(triangles) == 0:
        return parametrize(points, None, **kw)
    used = np.zeros(len(points), dtype=bool)
    used[triangles.ravel()] = True
    if used.all():
        return parametrize(points, triangles, **kw)
    # Parametrize the triangulated points, then place the others by barycentric transfer.
    idx = np.flatnonzero(used)
    remap = np.full(len(points), -1)
    remap[idx] = np.arange(len(idx))
    sub = parametrize(points[idx], remap[triangles], **kw)
    if sub.kind in ("sphere", "torus"):
        # The angles place every point (interpolating u across a pole does not).
        sub.uv = (sphere_uv if sub.kind == "sphere" else torus_uv)(points, sub.info)
        return sub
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


def _with_poles(p, base, weights):
    """The points, base and weights with :data:`POLE_SAMPLES` heavy samples of each pole
    of a sphere base at v = 0 and v = 1 (the surface's points on the base's axis)."""
    from dataclasses import replace

    u = (np.arange(POLE_SAMPLES) + 0.5) / POLE_SAMPLES
    poles = np.repeat(np.asarray(base.info["poles"], dtype=float), POLE_SAMPLES, axis=0)
    uv = np.column_stack([np.tile(u, 2), np.repeat([0.0, 1.0], POLE_SAMPLES)])
    w = np.ones(len(p)) if weights is None else weights
    return (np.concatenate([p, poles]), replace(base, uv=np.concatenate([base.uv, uv])),
            np.concatenate([w, np.full(len(poles), POLE_WEIGHT)]))


def _collapse_poles(g, degree):
    """Set each end row of a sphere fit's net to its mean, so the surface closes exactly
    at its poles; the largest shift goes into the history."""
    net = g.surf.control_points
    distinct = net.shape[0] - degree[0]  # periodic u: the last ku rows repeat the first
    shift = 0.0
    for j in (0, -1):
        mean = net[:distinct, j].mean(axis=0)
        shift = max(shift, float(np.linalg.norm(net[:, j] - mean, axis=1).max()))
        net[:, j] = mean
    g.history.append({"poles_collapsed": shift})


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


def _start_net(n_points, aspect, degree, periodic_u, periodic_v=False):
    """A first net: a few spans, shaped like the face (aspect = u-length / v-length)."""
    ku, kv = degree
    base = 4
    a = float(np.clip(aspect, 1 / 8, 8))
    nu = int(round(base * np.sqrt(a))) + ku
    nv = int(round(base / np.sqrt(a))) + kv
    return max(nu, ku + 1 + int(periodic_u)), max(nv, kv + 1 + int(periodic_v))


@dataclass(frozen=True)
class _Cap:
    """How many control points the data determines: ``points`` fitted points allow at most
    half as many control points, and each direction at most ``u`` / ``v``."""

    points: int
    u: int = MAX_CONTROL_POINTS
    v: int = MAX_CONTROL_POINTS

    @property
    def total(self):
        return self.points // 2


def _cap(net, cap, degree):
    """No more control points than the data determines, at most MAX per direction."""
    nu, nv = net
    ku, kv = degree
    nu = int(min(nu, MAX_CONTROL_POINTS, cap.u))
    nv = int(min(nv, MAX_CONTROL_POINTS, cap.v))
    limit = max(cap.total, (ku + 1) * (kv + 1))
    while nu * nv > limit and (nu > ku + 1 or nv > kv + 1):
        if nu >= nv and nu > ku + 1:
            nu -= 1
        elif nv > kv + 1:
            nv -= 1
        else:
            nu -= 1
    return nu, nv


def _node_rows(uv, triangles, aspect, periodic_u, periodic_v=False):
    """The rows of nodes across each direction of the face: a direction the mesh crosses
    in m elements holds m + 1 rows (m around a closed u). A net with more control points
    than rows swings between them, where no node (only points inserted from the nodes)
    holds it; a degree above rows - 1 is not determined at all.

    The element size along a direction is the median extent in it of the mesh edges
    that run mostly along it (u scaled by the face's aspect, so that both directions are
    in 3-D length). None without triangles."""
    if triangles is None or len(triangles) == 0:
        return None
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    d = uv[e[:, 1]] - uv[e[:, 0]]
    if periodic_u:
        d[:, 0] -= np.round(d[:, 0])
    if periodic_v:
        d[:, 1] -= np.round(d[:, 1])
    du, dv = np.abs(d[:, 0]) * max(aspect, 1e-12), np.abs(d[:, 1])
    out = []
    for along, across, span, closed in ((du, dv, max(aspect, 1e-12), periodic_u),
                                        (dv, du, 1.0, periodic_v)):
        sel = along >= across
        h = float(np.median(along[sel])) if sel.any() else 0.0
        rows = span / h + (0 if closed else 1) if h > 0 else MAX_CONTROL_POINTS
        out.append(int(min(MAX_CONTROL_POINTS, max(2, np.floor(rows + 0.5)))))
    return tuple(out)


def _fitting_degree(degree, rows, periodic_u):
    """The degree each direction's node rows determine: at most rows - 1 (a wall one
    element deep is ruled, degree 1 across), the asked degree otherwise."""
    if rows is None:
        return degree
    return (int(max(1, min(degree[0], rows[0] - 1))), int(max(1, min(degree[1], rows[1] - 1))))


def _next_net(net, error, target, degree, cap):
    """The next net to try: grown by the error's h^(k+1) rate (the B-spline approximation
    order), by 1.2 to 2.5 times, within the cap."""
    ratio = (error / target) ** (1.0 / (max(degree) + 1))
    ratio = float(np.clip(1.05 * ratio, 1.2, 2.5))
    return _cap((int(np.ceil(net[0] * ratio)), int(np.ceil(net[1] * ratio))), cap, degree)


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
          lm_iterations, cap, fixed=None, periodic_v=False):
    """Fit nets of growing size until the max distance at the points meets the target
    (``TOLERANCE_MARGIN`` of the tolerance), the cap is reached or the growth stalls;
    one net only when ``size`` is given. Keeps the best net seen."""
    history = []
    net = size if size is not None else _cap(_start_net(cap.points, aspect, degree, periodic_u,
                                                        periodic_v),
                                             cap, degree)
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
        grown = _cap((int(np.ceil(net[0] * 1.25)), int(np.ceil(net[1] * 1.25))), cap, degree)
        at_cap = grown[0] <= net[0] and grown[1] <= net[1]
        if explore is not None and not at_cap and net[0] * net[1] <= EXPLORE_SAMPLE // 8:
            # A net whose least squares misses twice the target on a subsample is not the
            # answer (the full data would not even try LM on it): grow from the sample's
            # error. Only the first net: after it the growth rule is close.
            ps, uvs, ws = explore
            st = least_squares_stage(NetProblem(ps, net, degree, periodic_u, smoothing, ws,
                                                periodic_v=periodic_v), ps, uvs)
            explore = None
            if st["d"].max() > 2.0 * target:
                history.append({"net": tuple(net), "lsq_max": float(st["d"].max()),
                                "lsq_rms": float(np.sqrt(np.mean(st["d"] ** 2))),
                                "sample": len(ps)})
                net = _next_net(net, st["d"].max(), target, degree, cap)
                continue
        explore = None
        prob = NetProblem(p, net, degree, periodic_u, smoothing, weights, fixed=fixed,
                          periodic_v=periodic_v)
        st = least_squares_stage(prob, p, uv0)
        entry = {"net": tuple(net), "lsq_max": float(st["d"].max()),
                 "lsq_rms": float(np.sqrt(np.mean(st["d"] ** 2)))}
        final = size is not None or at_cap or st["d"].max() <= target
        # LM where it can decide the outcome: on the final net, or when LSQ is close; and
        # only where the data determines it: orthogonal distances give one equation per
        # point, against three unknowns per control point.
        lm_ok = len(p) >= LM_POINTS_PER_CONTROL * net[0] * net[1]
        if lm_iterations > 0 and lm_ok and (final or st["d"].max() <= 2.0 * target):
            lm, its = lm_stage(prob, p, st, tolerance, lm_iterations)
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
        net = _next_net(net, st["d"].max(), target, degree, cap)
    surf, uv, d, net = best
    return _Growth(surf, uv, d, net, history, rounds, total_its, stalled, at_cap)


def _miss_reason(g, tolerance, size, cap, degree):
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
            reason += (f" (growth stopped at the cap: {cap.points} points allow at most "
                       f"{max(cap.total, (ku + 1) * (kv + 1))} control points, and the face's "
                       f"node rows {cap.u} x {cap.v})")
        else:
            reason += f" (growth stopped after {g.rounds} rounds)"
    return reason


def _select(p, g, degree, periodic_u, *, smoothing, weights, lm_iterations, tolerance,
            holdout, cap, fixed=None, periodic_v=False):
    """The net and stiffness with the least error at held-out nodes (:mod:`.select`),
    fitted on all the points; ``g`` (the grown net's state) updated in place."""
    limit = max(cap.total, (degree[0] + 1) * (degree[1] + 1))
    choice = choose_net(p, g.uv, weights, g.net, degree, periodic_u, smoothing, holdout,
                        cap=(cap.u, cap.v), max_total=limit, periodic_v=periodic_v)
    if choice is None:
        return None
    entry = {"net": tuple(choice.net), "selected": True, "stiffness": choice.stiffness,
             "held_out_rms": choice.error, "tried": choice.tried}
    if tuple(choice.net) != tuple(g.net) or choice.stiffness > 0:
        prob = NetProblem(p, choice.net, degree, periodic_u, smoothing, weights,
                          stiffness=choice.stiffness, fixed=fixed, periodic_v=periodic_v)
        st = least_squares_stage(prob, p, g.uv)
        entry.update(lsq_max=float(st["d"].max()))
        if lm_iterations > 0 and len(p) >= LM_POINTS_PER_CONTROL * choice.net[0] * choice.net[1]:
            lm, its = lm_stage(prob, p, st, tolerance, lm_iterations)
            g.lm_iterations += its
            if np.sum(lm["d"] ** 2) < np.sum(st["d"] ** 2):
                st = lm
        g.surf, g.uv, g.d, g.net = st["surf"], st["uv"], st["d"], tuple(choice.net)
    g.history.append(entry)
    return choice


def fit_surface(points, *, degree=3, control_points=None, tolerance=None, triangles=None,
                parametrization=None, lm_iterations=8, smoothing=SMOOTHING, weights=None,
                holdout=None, size=None, bases=None):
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
    holdout : HoldOut, optional
        The points that lie on the true surface (FE nodes) and may be held out: then the
        grown net is revised to the net and stiffness with the least error at held-out
        nodes (:func:`~meshcad_vtk.core.fitting.select.choose_net`). Not with a fixed
        ``control_points``, nor above :data:`SELECT_MAX_POINTS` points, where the data is
        dense enough for the growth to the tolerance.
    size : int or (int, int), optional
        Deprecated name of ``control_points``.
    bases : sequence of str, optional
        The bases to choose from (:func:`~meshcad_vtk.core.fitting.param.parametrize`'s
        ``kinds``; default all): the B-rep refits a face its kernel could not trim on
        the others.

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
        base = parametrization if parametrization is not None else _base(p, triangles, bases)
    except ParametrizationError as exc:
        surf = _plane_patch(p, tolerance, t0, f"no parametrization ({exc}): plane patch")
        return surf
    n_own = len(p)
    fixed = None
    if base.kind == "sphere":
        p, base, weights = _with_poles(p, base, weights)
        fixed = np.arange(len(p)) >= n_own
    # Heavier points (edge-curve constraints) sit on the border only: they do not raise
    # the cap on the net, which is what the face's own points can determine.
    n_cap = len(p) if weights is None else int(np.count_nonzero(weights <= 1.0)) or len(p)
    periodic_u, periodic_v = bool(base.periodic_u), bool(base.periodic_v)
    rows = None if size is not None else _node_rows(base.uv, triangles, base.aspect, periodic_u,
                                                    periodic_v)
    asked = degree
    degree = _fitting_degree(degree, rows, periodic_u)
    if rows is None:
        cap = _Cap(n_cap)
    else:
        cap = _Cap(n_cap, max(rows[0], degree[0] + 1 + int(periodic_u)),
                   max(rows[1], degree[1] + 1 + int(periodic_v)))
    g = _grow(p, base.uv, degree, bool(base.periodic_u), base.aspect, size=size,
              tolerance=tolerance, smoothing=smoothing, weights=weights,
              lm_iterations=lm_iterations, cap=cap, fixed=fixed, periodic_v=periodic_v)
    if tuple(degree) != tuple(asked):
        g.history.insert(0, {"degree": tuple(degree), "asked": tuple(asked), "node_rows": rows})
    if holdout is not None and size is None and len(p) <= SELECT_MAX_POINTS:
        _select(p, g, degree, bool(base.periodic_u), smoothing=smoothing, weights=weights,
                lm_iterations=lm_iterations, tolerance=tolerance, holdout=holdout, cap=cap,
                fixed=fixed, periodic_v=periodic_v)
    if base.kind == "sphere":
        _collapse_poles(g, degree)
        g.uv, g.d = g.uv[:n_own], g.d[:n_own]
    met = bool(g.d.max() <= tolerance)
    status, reason = ("ok", "") if met else (
        "tolerance_missed", _miss_reason(g, tolerance, size, cap, degree))
    surf = g.surf
    surf.fit_report = FitReport(
        uv=g.uv, distances=g.d, max_dist=float(g.d.max()), mean_dist=float(g.d.mean()),
        rms=float(np.sqrt(np.mean(g.d ** 2))), tolerance=float(tolerance), tolerance_met=met,
        control_net=tuple(int(x) for x in g.net), base=base.kind, status=status, reason=reason,
        history=g.history, seconds=time.perf_counter() - t0, lm_iterations=g.lm_iterations)
    return surf
