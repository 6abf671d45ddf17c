"""Base parametrizations of a face: plane, cylinder, harmonic (mesh) map.

Each maps the face's points to (u, v) in [0, 1]^2 (u in [0, 1) and periodic for a closed
cylinder). :func:`parametrize` tries every base that applies and keeps the one with the
least distortion and no flipped triangles (method.md, "Surface fit").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import Delaunay

from ..errors import InputError, ParametrizationError

#: Scattered point sets above this size choose their base on a subsample of it.
JUDGE_SAMPLE = 3000
#: A base is rejected when more than this fraction of the face's area maps flipped.
FLIP_TOLERANCE = 0.0


@dataclass
class Parametrization:
    """Parameters of a face's points on one base surface.

    Attributes
    ----------
    kind : str
        "plane", "cylinder" or "harmonic".
    uv : (n, 2) float
        Parameters in [0, 1]^2.
    periodic_u : bool
        u wraps around (a closed cylinder).
    distortion : float
        Area-weighted mean of the conformal and area distortion of the map (0 = isometry
        up to scale).
    flipped : int
        Triangles whose image is reversed.
    aspect : float
        Mean 3-D length of u-lines over that of v-lines (chooses the net's shape).
    """

    kind: str
    uv: np.ndarray
    periodic_u: bool = False
    distortion: float = np.inf
    flipped: int = 0
    aspect: float = 1.0
    info: dict = field(default_factory=dict)


# -- helpers ----------------------------------------------------------------------------------

def pca_frame(points):
    """Centroid and principal axes (rows, by decreasing variance) of ``points`` (n, 3)."""
    c = points.mean(0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    if vt.shape[0] < 3:
        vt = np.vstack([vt, np.cross(vt[0], vt[1] if len(vt) > 1 else [0, 0, 1])])
    return c, vt


def _triangle_jacobians(points, triangles, uv):
    """Singular values of the 3-D -> 2-D map on each triangle, plus 3-D area and uv sign.

    Returns (s1, s2, area3, signed_area_uv), each (m,).
    """
    p0, p1, p2 = (points[triangles[:, i]] for i in range(3))
    e1, e2 = p1 - p0, p2 - p0
    n = np.cross(e1, e2)
    a3 = 0.5 * np.linalg.norm(n, axis=1)
    # Local orthonormal frame in the triangle's plane.
    x = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    y = np.cross(n / np.maximum(2 * a3[:, None], 1e-300), x)
    q1 = np.stack([np.einsum("ij,ij->i", e1, x), np.zeros(len(x))], 1)
    q2 = np.stack([np.einsum("ij,ij->i", e2, x), np.einsum("ij,ij->i", e2, y)], 1)
    w0, w1, w2 = (uv[triangles[:, i]] for i in range(3))
    d1, d2 = w1 - w0, w2 - w0
    auv = 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    # J maps local 3-D coordinates to uv: J [q1 q2] = [d1 d2].
    qm = np.stack([q1, q2], 2)  # (m, 2, 2) columns q1, q2
    dm = np.stack([d1, d2], 2)
    det = qm[:, 0, 0] * qm[:, 1, 1] - qm[:, 0, 1] * qm[:, 1, 0]
    ok = np.abs(det) > 1e-300
    inv = np.zeros_like(qm)
    inv[:, 0, 0], inv[:, 1, 1] = qm[:, 1, 1], qm[:, 0, 0]
    inv[:, 0, 1], inv[:, 1, 0] = -qm[:, 0, 1], -qm[:, 1, 0]
    inv /= np.where(ok, det, 1.0)[:, None, None]
    jac = dm @ inv
    s = np.linalg.svd(jac, compute_uv=False)
    s[~ok] = 0.0
    return s[:, 0], s[:, 1], a3, auv


def distortion(points, triangles, uv):
    """Distortion of a parametrization over a triangulation.

    The conformal part is the area-weighted mean of (s1/s2 + s2/s1)/2 - 1; the area part
    is the area-weighted standard deviation of log(s1 s2) (a uniform scale costs nothing).

    Returns
    -------
    value : float
    flipped : int
        Triangles whose uv image has the opposite orientation of the majority.
    """
    s1, s2, a3, auv = _triangle_jacobians(points, triangles, uv)
    good = (a3 > 0) & (s2 > 0)
    if not good.any():
        return np.inf, len(triangles)
    w = a3[good] / a3[good].sum()
    conf = np.sum(w * (0.5 * (s1[good] / s2[good] + s2[good] / s1[good]) - 1.0))
    la = np.log(s1[good] * s2[good])
    area = np.sqrt(np.sum(w * (la - np.sum(w * la)) ** 2))
    # Orientation by the majority (by 3-D area) of the triangles.
    sign = np.sign(np.sum(a3 * np.sign(auv)))
    flipped = int(np.count_nonzero((np.sign(auv) != sign) & (a3 > 1e-14 * a3.max())))
    return float(conf + area), flipped


def _normalise(uv, periodic_u=False):
    """Map uv to [0, 1]^2 by its bounding box (u already in [0, 1) when periodic)."""
    uv = uv.copy()
    lo, hi = uv.min(0), uv.max(0)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    if periodic_u:
        uv[:, 1] = (uv[:, 1] - lo[1]) / span[1]
    else:
        uv = (uv - lo) / span
    return uv, span


def _aspect(points, triangles, uv):
    """Mean 3-D length per unit u over that per unit v (from the triangles' Jacobians)."""
    if triangles is None or len(triangles) == 0:
        return 1.0
    p0, p1, p2 = (points[triangles[:, i]] for i in range(3))
    w0, w1, w2 = (uv[triangles[:, i]] for i in range(3))
    dp = np.stack([p1 - p0, p2 - p0], 1)  # (m, 2, 3)
    duv = np.stack([w1 - w0, w2 - w0], 1)  # (m, 2, 2)
    det = duv[:, 0, 0] * duv[:, 1, 1] - duv[:, 0, 1] * duv[:, 1, 0]
    ok = np.abs(det) > 1e-14
    if not ok.any():
        return 1.0
    inv = np.stack([np.stack([duv[ok, 1, 1], -duv[ok, 0, 1]], 1),
                    np.stack([-duv[ok, 1, 0], duv[ok, 0, 0]], 1)], 1) / det[ok, None, None]
    g = inv @ dp[ok]  # rows: dP/du, dP/dv
    a = np.abs(det[ok])
    lu = np.sum(a * np.linalg.norm(g[:, 0], axis=1)) / a.sum()
    lv = np.sum(a * np.linalg.norm(g[:, 1], axis=1)) / a.sum()
    return float(lu / lv) if lv > 0 else 1.0


def scatter_triangulation(points):
    """A triangulation of scattered points for judging a parametrization: Delaunay on the
    best-fit plane, with needle triangles at the hull removed. (m, 3) int."""
    c, ax = pca_frame(points)
    q = (points - c) @ ax[:2].T
    tri = Delaunay(q).simplices
    # Drop hull slivers: triangles whose longest edge is far above the typical one.
    e = np.stack([np.linalg.norm(q[tri[:, i]] - q[tri[:, (i + 1) % 3]], axis=1) for i in range(3)], 1)
    longest = e.max(1)
    keep = longest <= 4.0 * np.median(longest)
    return tri[keep]


# -- bases --------------------------------------------------------------------------------------

def min_area_rectangle(q):
    """Rotation (2, 2) that aligns 2-D points ``q`` with their minimum-area bounding
    rectangle (rotating calipers over the convex hull edges)."""
    from scipy.spatial import ConvexHull

    try:
        hull = q[ConvexHull(q).vertices]
    except Exception:  # degenerate (collinear) input: keep the axes as they are
        return np.eye(2)
    e = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    ang = np.arctan2(e[:, 1], e[:, 0])
    c, s = np.cos(ang), np.sin(ang)
    rot = np.stack([np.stack([c, s], 1), np.stack([-s, c], 1)], 1)  # (h, 2, 2)
    r = np.einsum("hij,pj->hpi", rot, hull)
    area = np.ptp(r[:, :, 0], axis=1) * np.ptp(r[:, :, 1], axis=1)
    return rot[int(np.argmin(area))]


def plane_parametrization(points, triangles=None):
    """Projection on the least-squares (average) plane: the paper's base (sec. III.D).

    In the plane, the axes follow the minimum-area bounding rectangle, so a rectangular
    face fills the parameter square instead of a rotated part of it.
    """
    c, ax = pca_frame(points)
    q = (points - c) @ ax[:2].T
    rot = min_area_rectangle(q)
    ax = np.vstack([rot @ ax[:2], ax[2:]])
    uv, span = _normalise((points - c) @ ax[:2].T)
    return Parametrization("plane", uv, info={"origin": c, "axes": ax, "span": span})


def _estimate_normals(points, triangles):
    if triangles is not None and len(triangles):
        p0, p1, p2 = (points[triangles[:, i]] for i in range(3))
        fn = np.cross(p1 - p0, p2 - p0)
        n = np.zeros_like(points)
        for i in range(3):
            np.add.at(n, triangles[:, i], fn)
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        return n / np.maximum(ln, 1e-300), ln[:, 0] > 0
    from scipy.spatial import cKDTree

    k = min(12, len(points))
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx] - points[idx].mean(1, keepdims=True)
    cov = np.einsum("qki,qkj->qij", nb, nb)
    _, vec = np.linalg.eigh(cov)
    return vec[:, :, 0], np.ones(len(points), dtype=bool)


def cylinder_parametrization(points, triangles=None):
    """Angle about a fitted axis and height along it (a cylinder or cone base).

    The axis is the direction most perpendicular to the normals (smallest eigenvector of
    sum n n^T); the centre is an algebraic circle fit of the points projected across it.
    u is the angle (periodic when the face wraps all the way round), v the height.
    """
    n, ok = _estimate_normals(points, triangles)
    m = n[ok]
    w, vec = np.linalg.eigh(m.T @ m)
    axis = vec[:, 0]
    # A plane has every normal parallel: then there is no axis to speak of.
    if w[1] < 1e-3 * max(w[2], 1e-300):
        raise ParametrizationError("face is flat: no cylinder axis")
    e1 = vec[:, 2] - axis * (vec[:, 2] @ axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    q = np.stack([points @ e1, points @ e2], 1)
    # Kasa circle fit: x^2 + y^2 + D x + E y + F = 0.
    a = np.column_stack([q, np.ones(len(q))])
    b = -(q ** 2).sum(1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    cen = -0.5 * sol[:2]
    r2 = cen @ cen - sol[2]
    if not np.isfinite(r2) or r2 <= 0:
        raise ParametrizationError("circle fit failed")
    radius = float(np.sqrt(r2))
    d = q - cen
    ang = np.arctan2(d[:, 1], d[:, 0])
    # Rotate the seam into the largest angular gap, so an open patch is not cut.
    s = np.sort(ang)
    gaps = np.diff(np.concatenate([s, [s[0] + 2 * np.pi]]))
    g = int(np.argmax(gaps))
    seam = s[g] + 0.5 * gaps[g]
    ang = np.mod(ang - seam, 2 * np.pi)
    span_needed = 2 * np.pi - gaps[g]
    # Closed when the largest gap is no wider than a few mesh edges.
    periodic = False
    if triangles is not None and len(triangles):
        el = np.linalg.norm(points[triangles[:, 0]] - points[triangles[:, 1]], axis=1)
        periodic = gaps[g] * radius < 3.0 * np.median(el)
    height = points @ axis
    if periodic:
        # Seam through the origin of angle: u in [0, 1), 2 pi <-> 1.
        u = ang / (2 * np.pi)
        uv = np.stack([u, height], 1)
        uv, span = _normalise(uv, periodic_u=True)
    else:
        uv, span = _normalise(np.stack([ang, height], 1))
    info = {"axis": axis, "centre": cen[0] * e1 + cen[1] * e2, "radius": radius,
            "angle": float(span_needed)}
    return Parametrization("cylinder", uv, periodic_u=bool(periodic), info=info)


def _border_loop(triangles, n):
    """The single border loop of a disk triangulation, as an ordered vertex array."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.sort(e, 1)
    _, inv, cnt = np.unique(key[:, 0] * n + key[:, 1], return_inverse=True, return_counts=True)
    border = e[cnt[inv.ravel()] == 1]
    if len(border) == 0:
        raise ParametrizationError("face has no border: not a disk")
    nxt = np.full(n, -1)
    if np.bincount(border[:, 0], minlength=n).max() > 1:
        raise ParametrizationError("border is not a simple loop")
    nxt[border[:, 0]] = border[:, 1]
    start = border[0, 0]
    loop = [start]
    cur = nxt[start]
    while cur != start and cur >= 0 and len(loop) <= len(border):
        loop.append(cur)
        cur = nxt[cur]
    if len(loop) != len(border):
        raise ParametrizationError(
            f"face border has {len(border)} edges but its first loop {len(loop)}: not a disk")
    return np.asarray(loop)


#: A border vertex turning more than this is a corner of the face for the square map.
CORNER_TURN_DEG = 25.0


def _border_corners(ring):
    """Four positions on a closed border ``ring`` (j, 3) to map to the square's corners.

    The face's own corners (the sharpest turns, kept apart) where it has four; otherwise
    the sharpest turn and arc-length quarters from it, so a round face maps evenly.
    """
    j = len(ring)
    a = ring - np.roll(ring, 1, axis=0)
    b = np.roll(ring, -1, axis=0) - ring
    cosang = np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    turn = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    sep = max(1, j // 8)
    chosen = []
    for i in np.argsort(-turn):
        if turn[i] < CORNER_TURN_DEG or len(chosen) == 4:
            break
        if all(min(abs(i - c), j - abs(i - c)) >= sep for c in chosen):
            chosen.append(int(i))
    if len(chosen) == 4:
        return sorted(chosen)
    start = int(np.argmax(turn))
    seg = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
    order = (start + np.arange(j)) % j
    arc = np.concatenate([[0.0], np.cumsum(seg[order])[:-1]])
    total = seg.sum()
    picks = [int(order[np.argmin(np.abs(arc - f * total))]) for f in (0, 0.25, 0.5, 0.75)]
    return sorted(set(picks))


def harmonic_parametrization(points, triangles, *, corners=None):
    """Floater's mean-value map of a disk face onto the unit square.

    The border goes to the square's border by chord length, its four corners at the face's
    sharpest border turns (or ``corners``, border vertex ids); the
    interior solves the mean-value (Floater 2003) linear system, which cannot flip for a
    convex target border.
    """
    if triangles is None or len(triangles) == 0:
        raise ParametrizationError("harmonic map needs triangles")
    n = len(points)
    used = np.zeros(n, dtype=bool)
    used[triangles.ravel()] = True
    if not used.all():
        raise ParametrizationError("points outside the triangulation")
    loop = _border_loop(triangles, n)
    # Orient the loop counter-clockwise in the best-fit plane.
    c, ax = pca_frame(points)
    q = (points - c) @ ax[:2].T
    ql = q[loop]
    if 0.5 * np.sum(ql[:, 0] * np.roll(ql[:, 1], -1) - np.roll(ql[:, 0], -1) * ql[:, 1]) < 0:
        loop = loop[::-1]
        ql = ql[::-1]
    if corners is None:
        corners = _border_corners(points[loop])
    else:
        pos = {int(v): i for i, v in enumerate(loop)}
        corners = [pos[int(v)] for v in corners]
    if len(set(corners)) < 4 or len(loop) < 4:
        raise ParametrizationError("border too short for four corners")
    # Start the loop at the first corner; corners must follow in loop order.
    loop = np.roll(loop, -corners[0])
    cidx = sorted((cc - corners[0]) % len(loop) for cc in corners)
    if cidx[0] != 0:
        raise ParametrizationError("corner ordering failed")
    seg = np.linalg.norm(np.diff(points[np.append(loop, loop[0])], axis=0), axis=1)
    side_uv = [((0, 0), (1, 0)), ((1, 0), (1, 1)), ((1, 1), (0, 1)), ((0, 1), (0, 0))]
    buv = np.zeros((len(loop), 2))
    bounds = cidx + [len(loop)]
    for s in range(4):
        i0, i1 = bounds[s], bounds[s + 1]
        length = np.concatenate([[0.0], np.cumsum(seg[i0:i1])])
        t = length / length[-1] if length[-1] > 0 else np.linspace(0, 1, len(length))
        a, b = np.array(side_uv[s][0], float), np.array(side_uv[s][1], float)
        buv[i0:i1] = a + t[:-1, None] * (b - a)
    # Mean-value weights: w_ij = (tan(a_ij/2) + tan(b_ij/2)) / |p_i - p_j|, with a, b the
    # angles at i of the two triangles on edge ij (Floater 2003, eq. 3.4).
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, l = triangles[:, k], triangles[:, (k + 1) % 3], triangles[:, (k + 2) % 3]
        eij = points[j] - points[i]
        eil = points[l] - points[i]
        lij = np.linalg.norm(eij, axis=1)
        lil = np.linalg.norm(eil, axis=1)
        cosang = np.einsum("ij,ij->i", eij, eil) / np.maximum(lij * lil, 1e-300)
        half_tan = np.tan(0.5 * np.arccos(np.clip(cosang, -1, 1)))
        rows += [i, i]
        cols += [j, l]
        vals += [half_tan / np.maximum(lij, 1e-300), half_tan / np.maximum(lil, 1e-300)]
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    w = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    is_b = np.zeros(n, dtype=bool)
    is_b[loop] = True
    inner = np.flatnonzero(~is_b)
    uv = np.zeros((n, 2))
    uv[loop] = buv
    if len(inner):
        wi = w[inner]
        lap = sp.diags(np.asarray(wi.sum(1)).ravel()) - wi[:, inner]
        rhs = wi[:, loop] @ buv
        solve = spla.factorized(lap.tocsc())
        uv[inner, 0] = solve(rhs[:, 0])
        uv[inner, 1] = solve(rhs[:, 1])
    return Parametrization("harmonic", uv)


def parametrize(points, triangles=None, *, kinds=("plane", "cylinder", "harmonic")):
    """Pick the base with the least distortion and no flipped triangles.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int, optional
        The face's triangulation. Without it, a Delaunay triangulation on the best-fit
        plane judges the candidates, and the harmonic map is not tried.

    Returns
    -------
    Parametrization
    """
    points = np.asarray(points, dtype=float)
    if triangles is None and len(points) > JUDGE_SAMPLE:
        # Choose the base on a seeded subsample of scattered points, then map them all.
        pick = np.random.default_rng(0).choice(len(points), JUDGE_SAMPLE, replace=False)
        sub = parametrize(points[pick], None, kinds=kinds)
        full = {"plane": plane_parametrization, "cylinder": cylinder_parametrization}[sub.kind](points)
        full.distortion, full.flipped, full.aspect = sub.distortion, sub.flipped, sub.aspect
        full.info["tried"] = sub.info.get("tried", {})
        full.info["judged_on"] = JUDGE_SAMPLE
        return full
    judge = triangles
    if judge is None:
        judge = scatter_triangulation(points)
    builders = {
        "plane": lambda: plane_parametrization(points, triangles),
        "cylinder": lambda: cylinder_parametrization(points, triangles),
        "harmonic": lambda: harmonic_parametrization(points, triangles),
    }
    unknown = set(kinds) - set(builders)
    if unknown:
        raise InputError(f"Unknown parametrization {sorted(unknown)}; choose from {sorted(builders)}.")
    best, tried = None, {}
    for kind in kinds:
        if kind == "harmonic" and triangles is None:
            continue
        try:
            cand = builders[kind]()
        except ParametrizationError as exc:
            tried[kind] = str(exc)
            continue
        uvj = cand.uv.copy()
        if cand.periodic_u:
            # Judge a periodic map on triangles that do not straddle the seam.
            tu = uvj[judge, 0]
            straddle = tu.max(1) - tu.min(1) > 0.5
            tri = judge[~straddle]
        else:
            tri = judge
        cand.distortion, cand.flipped = distortion(points, tri, uvj)
        cand.aspect = _aspect(points, tri, uvj)
        tried[kind] = (cand.distortion, cand.flipped)
        if cand.flipped > FLIP_TOLERANCE * len(tri):
            continue
        # A periodic cylinder is the only base for a closed (annular) face: prefer it.
        if best is None or cand.periodic_u or (not best.periodic_u and cand.distortion < best.distortion):
            best = cand
    if best is None:
        raise ParametrizationError(
            f"No base parametrizes this face without flipped triangles (tried: {tried}).")
    best.info["tried"] = tried
    return best
