"""Base parametrizations of a face: plane, cylinder, harmonic (mesh) map of a disk,
periodic harmonic map of an annulus, and for a closed face with no border the angles of
a sphere (about its centre) or of a torus (about its axis and core circle).

Each maps the face's points to (u, v) in [0, 1]^2 (u in [0, 1) and periodic for a closed
cylinder, an annulus, a sphere or a torus; v periodic too for a torus). :func:`parametrize` tries every base that applies and keeps the
one with the least distortion and no flipped triangles (method.md, "Surface fit").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import Delaunay

from ...errors import InputError, MeshTopologyError, ParametrizationError
from ..topology.boundary import MeshEdges, border_cycles
from ..topology.normals import vertex_normals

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
        "plane", "cylinder", "harmonic", "annulus", "bend", "sphere" or "torus".
    uv : (n, 2) float
        Parameters in [0, 1]^2.
    periodic_u : bool
        u wraps around (a closed cylinder, an annulus, a sphere or a torus).
    periodic_v : bool
        v wraps around too (a torus).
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
    periodic_v: bool = False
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
    # Singular values of each 2 x 2 Jacobian in closed form (a batched SVD costs more than
    # the rest of the map): with J = [[a, b], [c, d]], s1,2 = (|(a+d, b-c)| +- |(a-d, b+c)|) / 2.
    a, b, c, d = jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0], jac[:, 1, 1]
    p_ = np.hypot(a + d, b - c)
    q_ = np.hypot(a - d, b + c)
    s1 = 0.5 * (p_ + q_)
    s2 = 0.5 * np.abs(p_ - q_)
    s1[~ok] = 0.0
    s2[~ok] = 0.0
    return s1, s2, a3, auv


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
    # Orientation by the majority (by 3-D area) of the triangles. A triangle whose image
    # has no area (an ear of three border nodes on one side of the square) is not a fold:
    # only the reversed ones count.
    sign = np.sign(np.sum(a3 * np.sign(auv)))
    tiny = 1e-12 * max(float(np.abs(auv).max()), 1e-300)
    flipped = int(np.count_nonzero((auv * sign < -tiny) & (a3 > 1e-14 * a3.max())))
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
    try:
        tri = Delaunay(q).simplices
    except Exception as exc:  # scipy's QhullError: collinear or coincident points
        raise ParametrizationError(f"points span no surface ({type(exc).__name__})") from exc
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
        n = vertex_normals(points, triangles)
        return n, np.linalg.norm(n, axis=1) > 0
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
    loops = _border_loops(triangles, n)
    if not loops:
        raise ParametrizationError("face has no border: not a disk")
    if len(loops) != 1:
        raise ParametrizationError(f"face border has {len(loops)} loops: not a disk")
    return loops[0]


#: A border vertex turning more than this, and CORNER_CONTRAST times more than the
#: vertices beside it, is a corner of the face for the square map.
CORNER_TURN_DEG = 25.0
CORNER_CONTRAST = 2.0


def _border_corners(ring):
    """The face's four corners on a closed border ``ring`` (j, 3), to map to the
    square's corners, or None for a face without four.

    A corner turns by more than CORNER_TURN_DEG and by CORNER_CONTRAST times more than
    its neighbours along the border (a coarse circle turns alike at every node and has
    none); the four sharpest, kept apart, are taken.
    """
    j = len(ring)
    a = ring - np.roll(ring, 1, axis=0)
    b = np.roll(ring, -1, axis=0) - ring
    cosang = np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    turn = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    beside = np.maximum(np.roll(turn, 1), np.roll(turn, -1))
    corner = (turn >= CORNER_TURN_DEG) & (turn > CORNER_CONTRAST * beside)
    sep = max(1, j // 8)
    chosen = []
    for i in np.argsort(-turn):
        if not corner[i] or len(chosen) == 4:
            break
        if all(min(abs(i - c), j - abs(i - c)) >= sep for c in chosen):
            chosen.append(int(i))
    return sorted(chosen) if len(chosen) == 4 else None


def _fill_holes(points, triangles):
    """A disk face with holes made a disk: every border loop but the longest (the outer
    one, in 3-D) closed by a fan of triangles around a new vertex at its centroid.

    Returns (points, triangles, number of holes); the face's own points come first.
    """
    n = len(points)
    loops = _border_loops(triangles, n)
    if len(loops) < 2:
        return points, triangles, 0
    length = [np.linalg.norm(points[np.roll(lp, -1)] - points[lp], axis=1).sum() for lp in loops]
    outer = int(np.argmax(length))
    holes = [lp for i, lp in enumerate(loops) if i != outer]
    centres = np.array([points[lp].mean(0) for lp in holes])
    fans = []
    for k, lp in enumerate(holes):
        # A border loop follows its triangles' orientation (edge a -> b belongs to a
        # triangle): the fan uses each edge the other way, so the fill is consistent.
        fans.append(np.column_stack([np.roll(lp, -1), lp, np.full(len(lp), n + k)]))
    return np.vstack([points, centres]), np.vstack([triangles] + fans), len(holes)


def harmonic_parametrization(points, triangles, *, corners=None):
    """Floater's mean-value map of a disk face onto the unit square.

    The border goes to the square's border by chord length, its four corners at the face's
    sharpest border turns (or ``corners``, border vertex ids); the
    interior solves the mean-value (Floater 2003) linear system, which cannot flip for a
    convex target border. A face with holes (a plate around a hole) is mapped as the disk
    its holes' fill makes of it (:func:`_fill_holes`): it is a disk with holes, not a
    tube, and its trim curves leave the holes out (method.md, "Faces with holes").
    """
    if triangles is None or len(triangles) == 0:
        raise ParametrizationError("harmonic map needs triangles")
    n = len(points)
    used = np.zeros(n, dtype=bool)
    used[triangles.ravel()] = True
    if not used.all():
        raise ParametrizationError("points outside the triangulation")
    filled_points, filled, holes = _fill_holes(points, triangles)
    if holes:
        par = harmonic_parametrization(filled_points, filled, corners=corners)
        par.uv = par.uv[:n]
        par.info["holes"] = holes
        return par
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
    if len(loop) < 4:
        raise ParametrizationError("border too short for a disk map")
    if corners is None:
        # A round face (no four corners): its border on the circle inscribed in the unit
        # square, by chord length. The square's corners then hold no data (the trim
        # leaves them out), but no part of the face is squeezed into a corner.
        seg = np.linalg.norm(np.diff(points[np.append(loop, loop[0])], axis=0), axis=1)
        ang = 2 * np.pi * np.concatenate([[0.0], np.cumsum(seg)[:-1]]) / max(seg.sum(), 1e-300)
        buv = 0.5 + 0.5 * np.column_stack([np.cos(ang), np.sin(ang)])
        return _mean_value_interior(points, triangles, loop, buv, {"border": "circle"})
    if len(set(corners)) < 4:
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
    return _mean_value_interior(points, triangles, loop, buv, {"border": "square"})


def _mean_value_interior(points, triangles, loop, buv, info):
    """The mean-value map with the border ``loop`` fixed at ``buv`` (Floater 2003): the
    interior solves one sparse system per coordinate."""
    n = len(points)
    w = _weight_matrix(triangles, _mean_value_weights(points, triangles), n)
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
    return Parametrization("harmonic", uv, info=dict(info))


def _mean_value_weights(points, triangles):
    """Floater's mean-value weights, per triangle: (m, 3, 3) float.

    ``w[t, a, b]`` is the weight of corner b in the row of corner a of triangle t:
    tan(alpha/2) / |p_a - p_b|, alpha the angle at a. Summed over the two triangles on
    edge ab this is w_ab = (tan(a_ab/2) + tan(b_ab/2)) / |p_a - p_b| (Floater 2003,
    eq. 3.4). The diagonal is zero.
    """
    w = np.zeros((len(triangles), 3, 3))
    for k in range(3):
        i, j, l = triangles[:, k], triangles[:, (k + 1) % 3], triangles[:, (k + 2) % 3]
        eij = points[j] - points[i]
        eil = points[l] - points[i]
        lij = np.linalg.norm(eij, axis=1)
        lil = np.linalg.norm(eil, axis=1)
        cosang = np.einsum("ij,ij->i", eij, eil) / np.maximum(lij * lil, 1e-300)
        half_tan = np.tan(0.5 * np.arccos(np.clip(cosang, -1, 1)))
        w[:, k, (k + 1) % 3] = half_tan / np.maximum(lij, 1e-300)
        w[:, k, (k + 2) % 3] = half_tan / np.maximum(lil, 1e-300)
    return w


def _cotangent_weights(points, triangles):
    """Cotangent weights, per triangle: (m, 3, 3) float, symmetric in (a, b).

    ``w[t, a, b]`` = cot(gamma) / 2, gamma the angle of triangle t opposite edge ab: the
    P1 finite-element stiffness of the Dirichlet energy (Pinkall-Polthier), positive
    semi-definite on any triangulation though single weights can be negative.
    """
    w = np.zeros((len(triangles), 3, 3))
    for k in range(3):
        i, j, l = triangles[:, k], triangles[:, (k + 1) % 3], triangles[:, (k + 2) % 3]
        eli, elj = points[i] - points[l], points[j] - points[l]
        cross = np.linalg.norm(np.cross(eli, elj), axis=1)
        cot = np.einsum("ij,ij->i", eli, elj) / np.maximum(cross, 1e-300)
        w[:, k, (k + 1) % 3] = w[:, (k + 1) % 3, k] = 0.5 * cot
    return w


def _weight_matrix(triangles, w, n):
    """Assemble per-triangle weights ``w`` (m, 3, 3) into a sparse (n, n) matrix."""
    a, b = np.nonzero(~np.eye(3, dtype=bool))
    rows = triangles[:, a].ravel()
    cols = triangles[:, b].ravel()
    return sp.csr_matrix((w[:, a, b].ravel(), (rows, cols)), shape=(n, n))


def _border_loops(triangles, n):
    """All border loops of a manifold triangulation, each an ordered vertex array.

    A loop follows the triangles' orientation. Empty list for a closed surface; raises
    ParametrizationError for a pinched border (a vertex on two border edges out).
    """
    edges = MeshEdges(triangles, n)
    h = edges.border_half_edges()
    # Side-major order (all first sides, then second, third), as the loops were found
    # before: the order decides where each loop starts.
    m = len(triangles)
    h = h[np.argsort((h % 3) * m + h // 3, kind="stable")]
    border = np.column_stack([edges.a[h], edges.b[h]])
    if len(border) == 0:
        return []
    if np.bincount(border[:, 0], minlength=n).max() > 1:
        raise ParametrizationError("border is not a set of simple loops (a pinched vertex)")
    try:
        cycles = border_cycles(border[:, 0], border[:, 1], -1)
    except MeshTopologyError as exc:
        raise ParametrizationError("border does not close into loops") from exc
    return [border[c, 0] for c in cycles]


def _cut_path(points, triangles, n, loop_a, loop_b):
    """Shortest edge path (by 3-D length) from ``loop_a`` to ``loop_b``: vertex array
    starting on loop A, ending on loop B, its inner vertices on neither loop."""
    from scipy.sparse.csgraph import dijkstra

    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    length = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
    # Duplicate directed edges would be summed: keep one length per edge (a tiny floor
    # keeps zero-length edges in the graph).
    g = sp.coo_matrix((np.maximum(length, 1e-300), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    g.sum_duplicates()
    g = g.maximum(g.T)
    dist, pred, _ = dijkstra(g, directed=False, indices=loop_a, min_only=True,
                             return_predecessors=True)
    end = int(loop_b[np.argmin(dist[loop_b])])
    if not np.isfinite(dist[end]):
        raise ParametrizationError("the two border loops are not connected")
    path = [end]
    # A loop over the path's vertices (tens), not over the mesh.
    while pred[path[-1]] >= 0 and len(path) <= n:
        path.append(int(pred[path[-1]]))
    return np.asarray(path[::-1])


def _cut_offsets(triangles, n, path):
    """Which corners see the far side of the cut: (m, 3) float of 0 / 1.

    Opening the annulus along ``path`` duplicates its vertices. A triangle that holds a
    cut edge p_i -> p_(i+1) in its own orientation lies left of the path and uses the
    "+1" copy; the rest of each cut vertex's fan follows by connectivity that does not
    cross a cut edge.
    """
    from scipy.sparse.csgraph import connected_components

    m = len(triangles)
    inc = sp.csr_matrix((np.ones(3 * m), (triangles.ravel(), np.repeat(np.arange(m), 3))),
                        shape=(n, m))
    offset = np.zeros((m, 3))
    k = len(path) - 1
    for i, c in enumerate(path):
        fan = inc.indices[inc.indptr[c]:inc.indptr[c + 1]]
        ft = triangles[fan]
        pos = np.argmax(ft == c, axis=1)
        r = np.arange(len(fan))
        nxt_v = ft[r, (pos + 1) % 3]  # the corner after c in the triangle's orientation
        prv_v = ft[r, (pos + 2) % 3]
        left = np.zeros(len(fan), dtype=bool)
        right = np.zeros(len(fan), dtype=bool)
        cut_nb = []
        if i < k:  # edge c -> p_(i+1)
            left |= nxt_v == path[i + 1]
            right |= prv_v == path[i + 1]
            cut_nb.append(path[i + 1])
        if i > 0:  # edge p_(i-1) -> c
            left |= prv_v == path[i - 1]
            right |= nxt_v == path[i - 1]
            cut_nb.append(path[i - 1])
        # Fan triangles joined through a shared spoke (c, x) that is not a cut edge.
        others = np.concatenate([nxt_v, prv_v])
        tri_id = np.concatenate([r, r])
        keep = ~np.isin(others, cut_nb)
        verts, vid = np.unique(others[keep], return_inverse=True)
        nf = len(fan)
        adj = sp.coo_matrix((np.ones(int(keep.sum())), (tri_id[keep], nf + vid.ravel())),
                            shape=(nf + len(verts), nf + len(verts)))
        _, comp = connected_components(adj, directed=False)
        comp = comp[:nf]
        lc, rc = np.unique(comp[left]), np.unique(comp[right])
        if len(lc) == 0 or len(rc) == 0 or np.intersect1d(lc, rc).size:
            raise ParametrizationError(
                f"the cut from loop to loop does not split the fan of vertex {int(c)}")
        on_left = np.isin(comp, lc)
        offset[fan[on_left], pos[on_left]] = 1.0
    return offset


def _periodic_harmonic(triangles, n, c, offset, v, pin):
    """u with sum_j c_ij (U_j - U_i) = 0 at every vertex, U = u + offset on the corners
    beyond the cut (a unit jump); u[pin] = 0. Oriented so that (U, v) is positive.

    ``c`` (m, 3, 3) must be symmetric per triangle: then the system is singular only by a
    constant, and per triangle sum_ab c_ab (o_b - o_a) = 0, so its right-hand side is
    consistent and the equation dropped at ``pin`` holds too.

    Returns (u, number of triangles against the majority orientation).
    """
    cm = _weight_matrix(triangles, c, n)
    lap = (sp.diags(np.asarray(cm.sum(1)).ravel()) - cm).tocsr()
    r = np.einsum("tab,tb->ta", c, offset) - c.sum(2) * offset
    rhs = np.bincount(triangles.ravel(), r.ravel(), minlength=n)
    keep = np.ones(n, dtype=bool)
    keep[pin] = False
    u = np.zeros(n)
    u[keep] = spla.spsolve(lap[keep][:, keep].tocsc(), rhs[keep])
    # Orientation from the opened (continuous) corner values.
    uc = u[triangles] + offset
    vc = v[triangles]
    auv = ((uc[:, 1] - uc[:, 0]) * (vc[:, 2] - vc[:, 0])
           - (uc[:, 2] - uc[:, 0]) * (vc[:, 1] - vc[:, 0]))
    if np.sum(auv) < 0:
        u, auv = -u, -auv
    tiny = 1e-14 * np.abs(auv).max()
    return u, int(np.count_nonzero(auv < -tiny))


def annulus_parametrization(points, triangles):
    """A periodic harmonic map of an annulus face (two border loops) onto [0, 1) x [0, 1].

    v is the mean-value harmonic function with v = 0 on one loop and v = 1 on the other
    (the weights of :func:`harmonic_parametrization`). u goes round the tube: it is
    harmonic everywhere with a unit jump across a cut from loop to loop (the shortest
    edge path), so u mod 1 is a periodic harmonic coordinate whose iso-lines run from
    loop to loop, whatever the cut; its borders are free (natural). The jump system is
    singular by a constant only and consistent for symmetric weights: it is solved with
    cotangent weights and with the mean-value weights made symmetric, and the map with
    fewer flipped triangles, then less distortion, is kept. u is flipped, if needed, so
    that (u, v) is positively oriented on the triangles.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
        An oriented, connected triangulation of an annulus using every point.

    Returns
    -------
    Parametrization
        kind "annulus", ``periodic_u`` True; ``info`` holds the two loops ("loops", v = 0
        first), the cut path ("cut", loop to loop) and the weights u was solved with
        ("u_weights": "cotangent" or "mean_value").

    Raises
    ------
    ParametrizationError
        No triangles, unused points, not exactly two border loops, or not an annulus.
    """
    if triangles is None or len(triangles) == 0:
        raise ParametrizationError("annulus map needs triangles")
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    n, m = len(points), len(triangles)
    used = np.zeros(n, dtype=bool)
    used[triangles.ravel()] = True
    if not used.all():
        raise ParametrizationError("points outside the triangulation")
    edges = MeshEdges(triangles, n)
    n_edges = len(edges.count)
    if edges.count.max() > 2:
        raise ParametrizationError("triangulation is not manifold (an edge on three triangles)")
    loops = _border_loops(triangles, n)
    if len(loops) != 2:
        raise ParametrizationError(
            f"annulus map needs exactly two border loops, the face has {len(loops)}")
    from scipy.sparse.csgraph import connected_components

    adj = sp.coo_matrix((np.ones(2 * m), (triangles[:, [0, 1]].ravel(),
                                          triangles[:, [1, 2]].ravel())), shape=(n, n))
    n_parts, _ = connected_components(adj, directed=False)
    # Euler characteristic V - E + F is 0 for a connected annulus.
    chi = n - n_edges + m
    if n_parts != 1 or chi != 0:
        raise ParametrizationError(
            f"face is not an annulus ({n_parts} parts, Euler characteristic {chi}, need 1 and 0)")
    loops.sort(key=lambda lp: int(lp.min()))
    loop_a, loop_b = loops
    wt = _mean_value_weights(points, triangles)

    # v: Dirichlet 0 / 1 on the loops, mean-value Laplace inside (Floater 2003, eq. 3.4).
    w = _weight_matrix(triangles, wt, n)
    fixed = np.concatenate([loop_a, loop_b])
    vfix = np.concatenate([np.zeros(len(loop_a)), np.ones(len(loop_b))])
    is_f = np.zeros(n, dtype=bool)
    is_f[fixed] = True
    inner = np.flatnonzero(~is_f)
    v = np.zeros(n)
    v[fixed] = vfix
    if len(inner):
        wi = w[inner]
        lap = sp.diags(np.asarray(wi.sum(1)).ravel()) - wi[:, inner]
        v[inner] = spla.spsolve(lap.tocsc(), wi[:, fixed] @ vfix)

    # u: harmonic with a unit jump across a cut from loop to loop (the one period of a
    # harmonic 1-form), borders free.
    path = _cut_path(points, triangles, n, loop_a, loop_b)
    off = _cut_offsets(triangles, n, path)
    # Two weightings: cotangent is the Dirichlet energy itself (a surface of revolution
    # gets u = angle / 2 pi exactly) but single weights can be negative on obtuse meshes;
    # symmetrised mean-value weights are positive. Keep the one with fewer flips, then
    # less distortion.
    best = None
    for name, c in (("cotangent", _cotangent_weights(points, triangles)),
                    ("mean_value", 0.5 * (wt + wt.transpose(0, 2, 1)))):
        u, flipped = _periodic_harmonic(triangles, n, c, off, v, path[0])
        uv = np.column_stack([np.mod(u, 1.0), v])
        uv[uv[:, 0] >= 1.0, 0] = 0.0  # mod can round a tiny negative up to 1.0
        seam = np.ptp(uv[triangles, 0], axis=1) > 0.5
        score = (flipped, distortion(points, triangles[~seam], uv)[0])
        if best is None or score < best[0]:
            best = (score, uv, name)
    _, uv, weights = best
    return Parametrization("annulus", uv, periodic_u=True,
                           info={"loops": (loop_a, loop_b), "cut": path, "u_weights": weights})


def _ray_hits(centre, direction, points, triangles):
    """Where the ray from ``centre`` along ``direction`` meets a surface that is
    star-shaped about the centre: on the nearest triangle whose corner rays span it."""
    c = points[triangles] - centre  # (m, 3 corners, 3)
    m = c.transpose(0, 2, 1)  # columns are the corners' rays
    ok = np.abs(np.linalg.det(m)) > 1e-300
    lam = np.full((len(c), 3), -1.0)
    rhs = np.broadcast_to(direction, (int(ok.sum()), 3))[..., None]
    lam[ok] = np.linalg.solve(m[ok], rhs)[..., 0]
    s = lam.sum(axis=1)
    inside = (lam >= -1e-9 * np.abs(lam).max(axis=1, keepdims=True)).all(axis=1) & (s > 0)
    if not inside.any():
        raise ParametrizationError("no triangle meets the pole ray: not star-shaped")
    # direction = sum(lam_i c_i), so direction / sum(lam) lies on the triangle's plane.
    hit = np.flatnonzero(inside)[np.argmin(1.0 / s[inside])]
    return hit, centre + direction / s[hit]


def pole_point(points, centre, direction, near):
    """The surface's point on the ray from ``centre`` along ``direction``: the height at
    the ray of the least-squares quadric (6 coefficients) through the ``near`` points,
    in the frame whose third axis is the ray. A facet's point lies a chordal sag inside
    a curved face; the quadric through the nodes (and the points inserted on the smooth
    patches between them) does not."""
    a = direction / np.linalg.norm(direction)
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    q = points[near] - centre
    x, y, h = q @ e1, q @ e2, q @ a
    design = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
    coef, *_ = np.linalg.lstsq(design, h, rcond=None)
    return centre + float(coef[0]) * a


def _check_closed(triangles, n, euler, base):
    """Raise ParametrizationError unless the triangles are a closed surface (no border)
    of Euler characteristic ``euler`` (2 a sphere, 0 a torus)."""
    from ..topology.geometry import euler_characteristic

    if triangles is None or len(triangles) == 0:
        raise ParametrizationError(f"the {base} base needs the face's triangles")
    if _border_loops(triangles, n):
        raise ParametrizationError("face has a border: not a closed surface")
    got = euler_characteristic(triangles)
    if got != euler:
        raise ParametrizationError(f"closed face of Euler characteristic {got}: not a {base}")


def sphere_uv(points, info):
    """(u, v) of points on the spherical angles of a sphere base's ``info``."""
    from ..topology.geometry import unit_rows

    r = unit_rows(points - info["centre"])
    v = np.arccos(np.clip(r @ info["axis"], -1.0, 1.0)) / np.pi
    u = np.mod(np.arctan2(r @ info["e2"], r @ info["e1"]) / (2 * np.pi), 1.0)
    u[u >= 1.0] = 0.0  # mod can round a tiny negative up to 1.0
    return np.column_stack([u, v])


def sphere_parametrization(points, triangles):
    """Spherical angles about the centre of a closed face that is star-shaped about it:
    u the azimuth about an axis through the centre (periodic), v the polar angle over pi,
    the poles at v = 0 and v = 1 (where the fit closes the net's end rows to the
    surface's points on the axis, ``info["poles"]``). The axis is the principal direction
    of the points whose spread stands furthest from the other two (the long axis of a
    prolate body, the short one of an oblate), so the poles sit where the shape is round
    about them."""
    from ..topology.geometry import star_centre

    _check_closed(triangles, len(points), 2, "sphere")
    centre, least = star_centre(points, triangles)
    if not least > 0.0:
        raise ParametrizationError(
            f"closed face is not star-shaped about its centroid (least cosine {least:.3g})")
    d = points - centre
    w, vec = np.linalg.eigh(d.T @ d)
    axis = vec[:, 2] if w[2] - w[1] >= w[1] - w[0] else vec[:, 0]
    e1 = vec[:, 1]
    info = {"centre": centre, "axis": axis, "e1": e1, "e2": np.cross(axis, e1)}
    # Each pole from the quadric through the ring of nodes about its triangle (a wider
    # cap biases the quadric more than its noise averages out: 4% of the sag at 642 nodes
    # on a sphere, 13% at 162, against 18% and 63% with two rings).
    poles = []
    for direction in (axis, -axis):
        hit, _ = _ray_hits(centre, direction, points, triangles)
        near = np.zeros(len(points), dtype=bool)
        near[triangles[hit]] = True
        for _ in range(1):  # one ring
            near[triangles[near[triangles].any(axis=1)]] = True
        poles.append(pole_point(points, centre, direction, np.flatnonzero(near)))
    info["poles"] = tuple(poles)
    return Parametrization("sphere", sphere_uv(points, info), periodic_u=True, info=info)


def torus_uv(points, info):
    """(u, v) of points on the angles of a torus base's ``info``: u about the axis, v
    about the core circle, both in [0, 1) and periodic."""
    q = points - info["centre"]
    h = q @ info["axis"]
    x, y = q @ info["e1"], q @ info["e2"]
    rho = np.hypot(x, y)
    u = np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0)
    v = np.mod(np.arctan2(h, rho - info["radius"]) / (2 * np.pi), 1.0)
    uv = np.column_stack([u, v])
    uv[uv >= 1.0] = 0.0  # mod can round a tiny negative up to 1.0
    return uv


def torus_parametrization(points, triangles):
    """The angles of a closed genus-1 face about its axis (u) and about its core circle
    (v), both periodic: one-to-one when every ray from the core circle meets the face
    once (:func:`~meshcad_vtk.core.topology.geometry.torus_frame`)."""
    from ..topology.geometry import torus_frame

    _check_closed(triangles, len(points), 0, "torus")
    frame, least = torus_frame(points, triangles)
    if not least > 0.0:
        raise ParametrizationError(
            f"closed face is not met once by the rays from its core circle (least cosine "
            f"{least:.3g})")
    return Parametrization("torus", torus_uv(points, frame), periodic_u=True, periodic_v=True,
                           info=frame)


#: Largest RMS spread, relative to the tube radius, of a bend's nodes stepped in along
#: their normals about its core circle.
BEND_SPINE = 0.1


def _spine_residual(points, normals, r):
    """Circle through the points ``p - r n`` (a tube's core when r is its radius): centre,
    unit axis, radius and RMS distance of those points to it."""
    c = points - r * normals
    mid = c.mean(axis=0)
    _, _, vt = np.linalg.svd(c - mid, full_matrices=False)
    e1, e2, axis = vt
    x, y, z = (c - mid) @ e1, (c - mid) @ e2, (c - mid) @ axis
    a = np.column_stack([x, y, np.ones(len(c))])
    sol, *_ = np.linalg.lstsq(a, -(x * x + y * y), rcond=None)
    cx, cy = -0.5 * sol[0], -0.5 * sol[1]
    r2 = cx * cx + cy * cy - sol[2]
    if not np.isfinite(r2) or r2 <= 0:
        return mid, axis, 0.0, np.inf
    radius = float(np.sqrt(r2))
    off = np.hypot(x - cx, y - cy) - radius
    return mid + cx * e1 + cy * e2, axis, radius, float(np.sqrt(np.mean(off * off + z * z)))


def bend_parametrization(points, triangles):
    """A tube bent about an axis (a torus section between two loops around the tube, as a
    pipe bend): u the angle about its core circle (periodic), v the angle about the bend's
    axis across the bend. Exact angles of the torus, so a bend of any angle maps without
    the fold a cylinder's height would need.

    The core circle is the circle through the points ``p - r n`` (each node stepped
    inwards by the tube radius along its normal), with r the radius that puts them on one
    circle best. The map is one-to-one when every ray from the core circle meets the face
    once (the least cosine between a facet's normal and its ray is above 0): a straight
    tube has no core circle, and a face that is no tube fails the test."""
    from scipy.optimize import minimize_scalar

    from ..topology.geometry import core_ray_cosine, unit_rows

    if triangles is None or len(triangles) == 0:
        raise ParametrizationError("the bend base needs the face's triangles")
    if len(_border_loops(triangles, len(points))) != 2:
        raise ParametrizationError("the bend base needs a face with two border loops")
    normals = unit_rows(vertex_normals(points, triangles))
    size = float(np.linalg.norm(points.max(0) - points.min(0)))
    best = minimize_scalar(lambda r: _spine_residual(points, normals, r)[3],
                           bounds=(-size, size), method="bounded",
                           options={"xatol": 1e-6 * size})
    centre, axis, radius, res = _spine_residual(points, normals, float(best.x))
    tube = abs(float(best.x))
    # The nodes stepped in by the tube radius must meet on one circle (to a tenth of that
    # radius: normals off by some 6 degrees), which must be wider than the tube.
    if not (np.isfinite(res) and res <= BEND_SPINE * tube and radius > tube):
        raise ParametrizationError(
            f"no core circle through the face's normals (spread {res:.3g} about a circle of "
            f"radius {radius:.3g}, tube radius {tube:.3g})")
    corners = points[triangles]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    mid = corners.mean(axis=1)
    q = mid - centre
    radial = q - np.outer(q @ axis, axis)
    least = core_ray_cosine(mid, cross, area, centre, radial, radius)
    if not least > 0.0:
        raise ParametrizationError(
            f"face is not met once by the rays from its core circle (least cosine {least:.3g})")
    e1 = unit_rows(radial[np.argmax(area)][None])[0]
    frame = {"centre": centre, "axis": axis, "e1": e1, "e2": np.cross(axis, e1),
             "radius": radius}
    ang = torus_uv(points, frame)
    # Across the bend: its angle about the axis, cut in the widest gap (the bend's
    # open side), then scaled to [0, 1].
    turn = ang[:, 0] * 2 * np.pi
    s = np.sort(turn)
    gaps = np.diff(np.concatenate([s, [s[0] + 2 * np.pi]]))
    g = int(np.argmax(gaps))
    across = np.mod(turn - (s[g] + 0.5 * gaps[g]), 2 * np.pi)
    uv, _ = _normalise(np.column_stack([ang[:, 1], across]), periodic_u=True)
    frame["angle"] = float(2 * np.pi - gaps[g])
    frame["tube"] = tube
    return Parametrization("bend", uv, periodic_u=True, info=frame)


def _wrapping_loops(triangles, n, u):
    """How many border loops go around a periodic u (u in [0, 1), period 1): those whose
    unwrapped u changes by a whole turn along the loop."""
    count = 0
    for loop in _border_loops(triangles, n):  # loop over a face's loops (a few)
        du = np.diff(u[np.append(loop, loop[0])])
        du -= np.round(du)
        count += int(abs(round(float(du.sum()))) >= 1)
    return count


def _prefer(cand, best):
    """Whether flip-free ``cand`` should replace the flip-free ``best`` so far: the lower
    distortion wins, periodic or not. A tube wall is no height field over any plane, and
    a plate around a hole maps to the plane (or its filled disk) with far less distortion
    than to the annulus: the comparison sorts them (method.md, "Faces with holes")."""
    return best is None or cand.distortion < best.distortion


def parametrize(points, triangles=None, *, kinds=("plane", "cylinder", "harmonic", "annulus",
                                                 "bend")):
    """Pick the base with the least distortion and no flipped triangles.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int, optional
        The face's triangulation. Without it, a Delaunay triangulation on the best-fit
        plane judges the candidates, and the harmonic and annulus maps are not tried.
    kinds : sequence of str, keyword-only
        Bases to try, from "plane", "cylinder", "harmonic" (disk faces) and "annulus"
        (faces with two border loops).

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
    elif not _border_loops(triangles, len(points)):
        # A closed face (no border) has these bases: the others need a border to map.
        kinds = ("sphere", "torus")
    builders = {
        "plane": lambda: plane_parametrization(points, triangles),
        "cylinder": lambda: cylinder_parametrization(points, triangles),
        "harmonic": lambda: harmonic_parametrization(points, triangles),
        "annulus": lambda: annulus_parametrization(points, triangles),
        "sphere": lambda: sphere_parametrization(points, triangles),
        "torus": lambda: torus_parametrization(points, triangles),
        "bend": lambda: bend_parametrization(points, triangles),
    }
    unknown = set(kinds) - set(builders)
    if unknown:
        raise InputError(f"Unknown parametrization {sorted(unknown)}; choose from {sorted(builders)}.")
    best, tried = None, {}
    for kind in kinds:
        if kind in ("harmonic", "annulus", "sphere", "torus", "bend") and triangles is None:
            continue
        try:
            cand = builders[kind]()
        except ParametrizationError as exc:
            tried[kind] = str(exc)
            continue
        uvj = cand.uv.copy()
        if cand.periodic_u and triangles is not None and kind not in ("sphere", "torus"):
            wraps = _wrapping_loops(triangles, len(points), uvj[:, 0])
            if wraps != 2:
                # A periodic surface is trimmed by a seam between two loops around it (a
                # tube); a cap (a hemisphere) or a plate around a hole is not one.
                tried[kind] = f"periodic, but {wraps} loop(s) go around it (a tube has 2)"
                continue
        if cand.periodic_u:
            # Judge a periodic map on triangles that do not straddle a seam.
            tu = uvj[judge, 0]
            straddle = tu.max(1) - tu.min(1) > 0.5
            if cand.periodic_v:
                tv = uvj[judge, 1]
                straddle |= tv.max(1) - tv.min(1) > 0.5
            tri = judge[~straddle]
        else:
            tri = judge
        cand.aspect = _aspect(points, tri, uvj)
        # Judge the shape, not the normalisation: each map was stretched to [0, 1]^2 per
        # axis, so undo the aspect first (else an isometry of a long face scores badly).
        uvs = uvj * np.array([max(cand.aspect, 1e-12), 1.0])
        cand.distortion, cand.flipped = distortion(points, tri, uvs)
        tried[kind] = (cand.distortion, cand.flipped)
        # The sphere base is one-to-one by its star-shape test; a flip in its linear (u, v)
        # triangles is the polar chart bending a triangle near a pole, not a fold.
        if cand.flipped > FLIP_TOLERANCE * len(tri) and kind != "sphere":
            continue
        if _prefer(cand, best):
            best = cand
    if best is None:
        raise ParametrizationError(
            f"No base parametrizes this face without flipped triangles (tried: {tried}).")
    best.info["tried"] = tried
    return best
