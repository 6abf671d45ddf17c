"""Walton point insertion: a G1 quartic triangular patch over every mesh triangle.

The method is the paper's section III.C (Walton & Meek 1996; Owen et al. 2002) as fixed in
``method.md`` ("Walton point insertion"): every mesh edge becomes a cubic that leaves each
node perpendicular to that node's normal, degree-elevated to a quartic; every edge adds two
interior points G; the patch's three interior control points are rational blends of the G
points. Adjacent patches then share position *and* tangent plane along every shared edge.

Conventions
-----------
Barycentric coordinates ``(u, v, w)`` weight the triangle's vertices ``(P0, P1, P2)``.
Edge ``e`` of a triangle runs from its vertex ``e`` to vertex ``(e + 1) % 3``: edge 0 is
P0P1 (``w = 0``), edge 1 is P1P2 (``u = 0``), edge 2 is P2P0 (``v = 0``). The quartic
control point ``P_ijk`` multiplies ``4!/(i! j! k!) u^i v^j w^k`` (paper eq. 7); the order
of the 15 points in a control net is :data:`QUARTIC_INDEX`.

Face borders
------------
A mesh edge on the border of the triangle set is shared with another CAD face, which builds
its own patches from its own normals. Both faces give it the same curve when it is built
from the unit tangents of the border chain at its two nodes and each face's node normal is
made orthogonal to those tangents (then rho = sigma = 0 and V1 = P0 + d T0 / 3, method.md).
The tangents come from ``boundary_tangents`` or are estimated from the border loops of the
triangles themselves: a centripetal three-point (Catmull-Rom / Bessel) tangent at a smooth
border node, and a one-sided tangent along the chain at a corner (a turn sharper than
:data:`BORDER_CORNER_ANGLE` degrees, or a node with other than two border neighbours). Two
faces that share a chain and see the same corners compute the same tangents. A node where a
third face meets without a visible turn is not detectable here; pass the reconstructed edge
curve's tangents as ``boundary_tangents`` in that case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from .. import _checks
from ..options import INSERTION
from ..topology.boundary import MeshEdges
from ..topology.geometry import unit_rows
from ..topology.normals import vertex_normals

__all__ = [
    "QUARTIC_INDEX",
    "BORDER_CORNER_ANGLE",
    "WaltonPatches",
    "edge_cubics",
    "patch_control_points",
    "evaluate_patches",
    "walton_points",
    "insert_points",
]

#: Exponents ``(i, j, k)`` of the 15 quartic control points, in control-net order.
QUARTIC_INDEX = np.array(
    [(i, j, 4 - i - j) for i in range(4, -1, -1) for j in range(4 - i, -1, -1)], dtype=np.int64
)
_NET = {tuple(int(x) for x in ijk): n for n, ijk in enumerate(QUARTIC_INDEX)}
_FACT = np.array([1.0, 1.0, 2.0, 6.0, 24.0])
_MULTINOMIAL = 24.0 / _FACT[QUARTIC_INDEX].prod(axis=1)

#: A border turn sharper than this (degrees) is a corner: tangents there are one-sided.
BORDER_CORNER_ANGLE = 45.0
# Tangents at a node count as parallel (smooth border) below this angle (degrees).
_PARALLEL_ANGLE = 5.0
# Relative area below which a triangle is degenerate and evaluated flat.
_DEGENERATE_AREA = 1e-12

INSERT_METHODS = INSERTION


def _net_index(e: int, s: int) -> int:
    """Control-net index of quartic point ``Q_s`` (s = 0..4) of triangle edge ``e``."""
    ijk = [0, 0, 0]
    ijk[e] = 4 - s
    ijk[(e + 1) % 3] = s
    return _NET[tuple(ijk)]


_EDGE_NET = np.array([[_net_index(e, s) for s in range(5)] for e in range(3)])
# Interior point near vertex c has exponent 2 at c and 1 elsewhere.
_INTERIOR_NET = np.array([_NET[(2, 1, 1)], _NET[(1, 2, 1)], _NET[(1, 1, 2)]])


@dataclass
class WaltonPatches:
    """The quartic triangular Bezier patches of a triangle set (paper eq. 7, 16-34).

    Attributes
    ----------
    net : (m, 15, 3) float64
        Control net per triangle in :data:`QUARTIC_INDEX` order. The 12 border points are
        the edge quartics (eq. 16-18). The 3 interior points depend on ``(u, v, w)`` (the
        blends of eq. 32-34); ``net`` holds their value at the centroid, where the two
        blended G points weigh equally. Use :func:`evaluate_patches` anywhere else.
    g : (m, 3, 2, 3) float64
        Interior points G per triangle edge ``e``: ``g[:, e, 0]`` next to the edge's first
        vertex ``e``, ``g[:, e, 1]`` next to its last vertex ``(e + 1) % 3``.
    normals : (m, 3, 3) float64
        The unit node normals each triangle was built with (after border treatment).
    flat : (m,) bool
        Triangles that were degenerate (zero area, zero normal, non-finite construction)
        and are evaluated as the flat triangle.
    """

    net: np.ndarray
    g: np.ndarray
    normals: np.ndarray
    flat: np.ndarray

    def __len__(self) -> int:
        return len(self.net)


# ---------------------------------------------------------------------------------------
# validation and small helpers


def _check_normals(normals, n: int) -> np.ndarray:
    nrm = np.asarray(normals, dtype=np.float64)
    if nrm.shape != (n, 3):
        raise InputError(f"normals must have shape ({n}, 3) like points, got {nrm.shape}")
    if not np.all(np.isfinite(nrm)):
        raise InputError("normals contain NaN or inf")
    return unit_rows(nrm)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


# ---------------------------------------------------------------------------------------
# normals and edge cubics


def edge_cubics(P0, P3, N0, N3, T0=None, T3=None):
    """Cubic Bezier curves of mesh edges that leave each end perpendicular to its normal.

    method.md ("Walton point insertion"), paper eq. 9-15 with sigma defined and the sign
    of eq. 15 corrected::

        rho   = 6 (2 a0 + a a3) / (4 - a^2),   sigma = 6 (2 a3 + a a0) / (4 - a^2)
        V1 = P0 + d (6 T0 - 2 rho N0 + sigma N3) / 18
        V2 = P3 - d (6 T3 + rho N0 - 2 sigma N3) / 18

    with d = |P3 - P0|, a = N0.N3, a0 = N0.T0, a3 = N3.T3. Then N0.(V1 - P0) = 0 and
    N3.(P3 - V2) = 0.

    Parameters
    ----------
    P0, P3 : (e, 3) float
        Edge end points.
    N0, N3 : (e, 3) float
        Normals at the ends (normalised here).
    T0, T3 : (e, 3) float, optional
        Unit tangents at the ends, both pointing from P0 towards P3. Default: the chord
        direction (eq. 8).

    Returns
    -------
    V0, V1, V2, V3 : (e, 3) float64
        Control points; ``V0 = P0`` and ``V3 = P3``. A zero-length edge gives a point.
    """
    P0 = np.atleast_2d(np.asarray(P0, dtype=np.float64))
    P3 = np.atleast_2d(np.asarray(P3, dtype=np.float64))
    N0 = unit_rows(np.atleast_2d(np.asarray(N0, dtype=np.float64)))
    N3 = unit_rows(np.atleast_2d(np.asarray(N3, dtype=np.float64)))
    shapes = {P0.shape, P3.shape, N0.shape, N3.shape}
    chord = P3 - P0
    T0 = unit_rows(chord) if T0 is None else unit_rows(np.atleast_2d(np.asarray(T0, dtype=np.float64)))
    T3 = unit_rows(chord) if T3 is None else unit_rows(np.atleast_2d(np.asarray(T3, dtype=np.float64)))
    shapes |= {T0.shape, T3.shape}
    if len(shapes) != 1 or P0.shape[-1] != 3:
        raise InputError(f"edge_cubics needs equal (e, 3) arrays, got shapes {sorted(shapes)}")
    d = np.linalg.norm(chord, axis=1)[:, None]
    a = _dot(N0, N3)[:, None]
    a0 = _dot(N0, T0)[:, None]
    a3 = _dot(N3, T3)[:, None]
    den = 4.0 - a * a  # >= 3 for unit normals with a >= -1; > 0 always for unit vectors
    rho = 6.0 * (2.0 * a0 + a * a3) / den
    sigma = 6.0 * (2.0 * a3 + a * a0) / den
    V1 = P0 + d * (6.0 * T0 - 2.0 * rho * N0 + sigma * N3) / 18.0
    V2 = P3 - d * (6.0 * T3 + rho * N0 - 2.0 * sigma * N3) / 18.0
    return P0.copy(), V1, V2, P3.copy()


# ---------------------------------------------------------------------------------------
# topology: unique edges, border tangents


def _border_tangents_estimate(pts: np.ndarray, border: np.ndarray) -> np.ndarray:
    """Unit tangents (b, 2, 3) at both ends of border edges (b, 2), directed a -> b.

    Smooth node (two border neighbours, turn below BORDER_CORNER_ANGLE): the derivative at
    the node of the parabola through (prev, node, next) with centripetal parameter steps
    sqrt(|chord|) -- the Catmull-Rom / Bessel tangent, symmetric in the two neighbours.
    Corner: the one-sided derivative of the parabola through (node, next, next-but-one)
    along the edge's own chain, or the chord when the next node is a corner too.
    """
    n = len(pts)
    deg = np.bincount(border.ravel(), minlength=n)
    # Neighbour lists of degree-2 border nodes.
    src = np.concatenate([border[:, 0], border[:, 1]])
    dst = np.concatenate([border[:, 1], border[:, 0]])
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    first = np.searchsorted(src, np.arange(n))
    two = deg == 2
    nb1 = np.full(n, -1)
    nb2 = np.full(n, -1)
    nb1[two] = dst[first[two]]
    nb2[two] = dst[first[two] + 1]
    smooth = np.zeros(n, dtype=bool)
    tangent = np.zeros((n, 3))
    idx = np.flatnonzero(two)
    if len(idx):
        a = pts[idx] - pts[nb1[idx]]
        b = pts[nb2[idx]] - pts[idx]
        la = np.linalg.norm(a, axis=1)
        lb = np.linalg.norm(b, axis=1)
        ok = (la > 0) & (lb > 0)
        cos_turn = np.divide(_dot(a, b), la * lb, out=np.full(len(idx), -1.0), where=ok)
        smooth[idx] = ok & (cos_turn > np.cos(np.radians(BORDER_CORNER_ANGLE)))
        h0, h1 = np.sqrt(la), np.sqrt(lb)
        with np.errstate(divide="ignore", invalid="ignore"):
            m = (a * (h1 / (h0 * (h0 + h1)))[:, None] + b * (h0 / (h1 * (h0 + h1)))[:, None])
        tangent[idx] = unit_rows(np.where(ok[:, None], m, 0.0))

    out = np.zeros((len(border), 2, 3))
    for end in range(2):
        node, other = border[:, end], border[:, 1 - end]
        direction = pts[other] - pts[node]  # from this end along the edge
        t = tangent[node]
        # One-sided at corners: parabola (node, other, beyond) if `other` is smooth.
        corner = ~smooth[node]
        beyond = np.where(nb1[other] == node, nb2[other], nb1[other])
        use_q = corner & smooth[other] & (beyond >= 0)
        one = unit_rows(direction)
        if np.any(use_q):
            p0, p1, p2 = pts[node[use_q]], pts[other[use_q]], pts[beyond[use_q]]
            h0 = np.sqrt(np.linalg.norm(p1 - p0, axis=1))[:, None]
            h1 = np.sqrt(np.linalg.norm(p2 - p1, axis=1))[:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                d0 = (
                    -p0 * (1.0 / h0 + 1.0 / (h0 + h1))
                    + p1 * ((h0 + h1) / (h0 * h1))
                    - p2 * (h0 / (h1 * (h0 + h1)))
                )
            d0 = unit_rows(np.nan_to_num(d0, nan=0.0, posinf=0.0, neginf=0.0))
            good = np.linalg.norm(d0, axis=1) > 0
            sel = np.flatnonzero(use_q)
            one[sel[good]] = d0[good]
        t = np.where(corner[:, None], one, t)
        # Orient along the edge: at end 0 towards b, at end 1 away from a.
        sign = np.sign(_dot(t, direction))
        sign[sign == 0] = 1.0
        out[:, end] = t * (sign if end == 0 else -sign)[:, None]
    return out


def _parse_tangents(boundary_tangents, n: int):
    """Given tangents as (edges (b, 2) int, tangents (b, 2, 3) float) arrays."""
    if isinstance(boundary_tangents, dict):
        keys = list(boundary_tangents.keys())
        edges = np.asarray(keys, dtype=np.int64).reshape(-1, 2)
        tang = np.asarray([boundary_tangents[k] for k in keys], dtype=np.float64)
    elif isinstance(boundary_tangents, (tuple, list)) and len(boundary_tangents) == 2:
        edges = np.asarray(boundary_tangents[0])
        tang = np.asarray(boundary_tangents[1], dtype=np.float64)
        if edges.size and not np.issubdtype(edges.dtype, np.integer):
            raise InputError("boundary_tangents edges must be integer point indices")
        edges = edges.astype(np.int64).reshape(-1, 2)
    else:
        raise InputError(
            "boundary_tangents must be None/'estimate', 'none', a dict {(i, j): (Ti, Tj)} or "
            f"a pair (edges (b, 2), tangents (b, 2, 3)); got {type(boundary_tangents).__name__}"
        )
    tang = tang.reshape(-1, 2, 3) if tang.size else np.zeros((0, 2, 3))
    if len(tang) != len(edges):
        raise InputError(
            f"boundary_tangents has {len(edges)} edges but {len(tang)} tangent pairs"
        )
    if len(edges) and (edges.min() < 0 or edges.max() >= n):
        raise InputError(f"boundary_tangents edges must index points 0..{n - 1}")
    if not np.all(np.isfinite(tang)):
        raise InputError("boundary_tangents contain NaN or inf")
    if np.any(np.linalg.norm(tang, axis=2) == 0):
        raise InputError("boundary_tangents contain a zero vector; give unit tangents")
    return edges, unit_rows(tang)


@dataclass
class _Setup:
    pts: np.ndarray
    tri: np.ndarray
    normals: np.ndarray  # (n, 3) unit, border-adjusted
    topo: MeshEdges
    cubic: np.ndarray  # (E, 4, 3) per unique edge, edges[:, 0] -> edges[:, 1]


def _setup(points, triangles, normals, boundary_tangents) -> _Setup:
    pts = _checks.points(points)
    tri = _checks.triangles(triangles, len(pts))
    nrm = vertex_normals(pts, tri) if normals is None else _check_normals(normals, len(pts))
    topo = MeshEdges(tri, len(pts))
    E = len(topo.edges)
    a_idx, b_idx = topo.edges[:, 0], topo.edges[:, 1]
    chord = unit_rows(pts[b_idx] - pts[a_idx])
    tang = np.stack([chord, chord], axis=1)  # (E, 2, 3), default eq. 8
    constrained = np.zeros(E, dtype=bool)

    mode = boundary_tangents
    if isinstance(mode, str) and mode not in ("estimate", "none"):
        raise InputError(
            f"boundary_tangents={mode!r} is not understood; use 'estimate', 'none', a "
            "dict {(i, j): (Ti, Tj)} or (edges, tangents) arrays"
        )
    if not (isinstance(mode, str) or mode is None):
        given_e, given_t = _parse_tangents(mode, len(pts))
        if len(given_e) and E:
            # Store each given pair on the sorted edge, oriented along a -> b.
            flip = given_e[:, 0] > given_e[:, 1]
            key = np.sort(given_e, axis=1)
            given_t = np.where(flip[:, None, None], given_t[:, ::-1], given_t)
            code = topo.edges[:, 0] * len(pts) + topo.edges[:, 1]
            gcode = key[:, 0] * len(pts) + key[:, 1]
            pos = np.clip(np.searchsorted(code, gcode), 0, E - 1)
            hit = code[pos] == gcode
            pos = pos[hit]
            direction = pts[topo.edges[pos, 1]] - pts[topo.edges[pos, 0]]
            t = given_t[hit]
            s = np.sign(_dot(t, direction[:, None, :]))
            s[s == 0] = 1.0
            tang[pos] = t * s[..., None]
            constrained[pos] = True
    if not (isinstance(mode, str) and mode == "none"):
        # Border edges without given tangents are estimated from the border loops.
        border = topo.count == 1
        missing = border & ~constrained
        if np.any(missing):
            est = _border_tangents_estimate(pts, topo.edges[border])
            tang[missing] = est[missing[border]]
            constrained |= missing

    if np.any(constrained):
        nrm = _orthogonalise_normals(nrm, topo.edges[constrained], tang[constrained])
    V = edge_cubics(
        pts[a_idx], pts[b_idx], nrm[a_idx], nrm[b_idx], tang[:, 0], tang[:, 1]
    ) if E else tuple(np.zeros((0, 3)) for _ in range(4))
    cubic = np.stack(V, axis=1)
    return _Setup(pts=pts, tri=tri, normals=nrm, topo=topo, cubic=cubic)


def _orthogonalise_normals(nrm, edges, tang) -> np.ndarray:
    """Make node normals orthogonal to the tangents of constrained edges at the node.

    Nearly parallel tangents (a smooth border): project the tangent out of the normal.
    Otherwise (a corner): the unit vector orthogonal to the tangents (least squares for
    three or more), on the side of the original normal.
    """
    n = len(nrm)
    M = np.zeros((n, 3, 3))
    for end in range(2):
        t = tang[:, end]
        np.add.at(M, edges[:, end], t[:, :, None] * t[:, None, :])
    nodes = np.flatnonzero(np.einsum("nii->n", M) > 0)
    if not len(nodes):
        return nrm
    lam, vec = np.linalg.eigh(M[nodes])  # ascending eigenvalues
    old = nrm[nodes]
    parallel = lam[:, 1] <= np.tan(np.radians(_PARALLEL_ANGLE) / 2) ** 2 * lam[:, 2]
    main = vec[:, :, 2]
    projected = unit_rows(old - _dot(old, main)[:, None] * main)
    ortho = vec[:, :, 0]
    s = np.sign(_dot(ortho, old))
    s[s == 0] = 1.0
    ortho = ortho * s[:, None]
    # A normal parallel to the border tangent has no projection: fall back to `ortho`.
    bad = np.linalg.norm(projected, axis=1) == 0
    new = np.where((parallel & ~bad)[:, None], projected, ortho)
    out = nrm.copy()
    out[nodes] = new
    return out


# ---------------------------------------------------------------------------------------
# patches


def _flat_net(p: np.ndarray) -> np.ndarray:
    """Degree-elevated flat triangles: P_ijk = (i P0 + j P1 + k P2) / 4, shape (m, 15, 3)."""
    return np.einsum("kc,mcd->mkd", QUARTIC_INDEX / 4.0, p)


def _build(setup: _Setup) -> WaltonPatches:
    pts, tri, topo = setup.pts, setup.tri, setup.topo
    m = len(tri)
    p = pts[tri]  # (m, 3, 3)
    N = setup.normals[tri]
    # Edge cubics per triangle edge, oriented vertex e -> e+1 (the shared cubic, reversed
    # where the triangle runs the edge backwards: both neighbours get the identical curve).
    V = setup.cubic[topo.tri_edge]  # (m, 3, 4, 3)
    V = np.where(topo.tri_flip[:, :, None, None], V[:, :, ::-1], V)
    # Degree elevation, eq. 16-18.
    Q = np.empty((m, 3, 5, 3))
    Q[:, :, 0] = V[:, :, 0]
    Q[:, :, 1] = (V[:, :, 0] + 3.0 * V[:, :, 1]) / 4.0
    Q[:, :, 2] = (V[:, :, 1] + V[:, :, 2]) / 2.0
    Q[:, :, 3] = (3.0 * V[:, :, 2] + V[:, :, 3]) / 4.0
    Q[:, :, 4] = V[:, :, 3]
    # Vertices exactly (the cubic ends are the points themselves).
    net = np.zeros((m, 15, 3))
    for e in range(3):
        net[:, _EDGE_NET[e]] = Q[:, e]

    G = np.empty((m, 3, 2, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        for e in range(3):
            W0 = V[:, e, 1] - V[:, e, 0]
            W1 = V[:, e, 2] - V[:, e, 1]
            W2 = V[:, e, 3] - V[:, e, 2]
            # From the midpoints of the first/last quartic segments to the neighbouring
            # edges' quartic points at the same corner (method.md, eq. 22 fixed).
            D0 = Q[:, (e - 1) % 3, 3] - (Q[:, e, 0] + Q[:, e, 1]) / 2.0
            D1 = Q[:, (e + 1) % 3, 1] - (Q[:, e, 3] + Q[:, e, 4]) / 2.0
            N0, N3 = N[:, e], N[:, (e + 1) % 3]
            A0 = np.cross(N0, W0) / np.linalg.norm(W0, axis=1)[:, None]  # eq. 23
            A2 = np.cross(N3, W2) / np.linalg.norm(W2, axis=1)[:, None]  # eq. 24
            A1 = A0 + A2
            A1 = A1 / np.linalg.norm(A1, axis=1)[:, None]
            lam0 = (_dot(D0, W0) / _dot(W0, W0))[:, None]  # eq. 26-29
            lam1 = (_dot(D1, W2) / _dot(W2, W2))[:, None]
            mu0 = _dot(D0, A0)[:, None]
            mu1 = _dot(D1, A2)[:, None]
            q1, q2, q3 = Q[:, e, 1], Q[:, e, 2], Q[:, e, 3]
            # method.md's consistent eq. 30-31: the Bernstein coefficients c1, c2 of the
            # cubic cross-boundary field lambda(t) W(t) + mu(t) A(t).
            G[:, e, 0] = ((q1 + q2) / 2.0 + 2.0 / 3.0 * lam0 * W1 + 1.0 / 3.0 * lam1 * W0
                          + 2.0 / 3.0 * mu0 * A1 + 1.0 / 3.0 * mu1 * A0)
            G[:, e, 1] = ((q2 + q3) / 2.0 + 1.0 / 3.0 * lam0 * W2 + 2.0 / 3.0 * lam1 * W1
                          + 1.0 / 3.0 * mu0 * A2 + 2.0 / 3.0 * mu1 * A1)

    # Degenerate triangles: the flat patch.
    edge_len = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2)
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    scale = edge_len.max(axis=1) ** 2
    flat = (
        (area2 <= _DEGENERATE_AREA * scale)
        | (edge_len.min(axis=1) == 0)
        | np.any(np.linalg.norm(N, axis=2) == 0, axis=1)
        | ~np.all(np.isfinite(G), axis=(1, 2, 3))
        | ~np.all(np.isfinite(net), axis=(1, 2))
    )
    if np.any(flat):
        fnet = _flat_net(p[flat])
        net[flat] = fnet
        for c in range(3):
            G[flat, c, 0] = fnet[:, _INTERIOR_NET[c]]
            G[flat, (c - 1) % 3, 1] = fnet[:, _INTERIOR_NET[c]]
    for c in range(3):
        net[:, _INTERIOR_NET[c]] = (G[:, c, 0] + G[:, (c - 1) % 3, 1]) / 2.0
    return WaltonPatches(net=net, g=G, normals=N, flat=flat)


def patch_control_points(points, triangles, normals=None, *, boundary_tangents=None):
    """Quartic triangular Bezier patches of every triangle (paper eq. 7, 16-34).

    Parameters
    ----------
    points : (n, 3) float
        Node coordinates.
    triangles : (m, 3) int
        Consistently oriented triangles of one face, indices into ``points``.
    normals : (n, 3) float, optional
        Node normals (normalised here). Default: :func:`vertex_normals` of the triangles.
    boundary_tangents : None, 'estimate', 'none', dict or (edges, tangents), optional
        Tangents of border edges (see the module notes). None or ``'estimate'``: estimated
        from the triangles' border loops. ``'none'``: border edges are treated like
        interior ones (chord tangents, normals untouched). A dict ``{(i, j): (Ti, Tj)}``
        or a pair ``(edges (b, 2) int, tangents (b, 2, 3) float)`` gives the unit tangents
        at both ends of the listed edges; border edges it misses are estimated. Node
        normals are made orthogonal to the tangents at their nodes.

    Returns
    -------
    WaltonPatches
        Control nets ``(m, 15, 3)``, interior points G ``(m, 3, 2, 3)``, the node normals
        used and the degenerate (flat) triangles.
    """
    return _build(_setup(points, triangles, normals, boundary_tangents))


def _check_bary(bary) -> np.ndarray:
    b = np.atleast_2d(np.asarray(bary, dtype=np.float64))
    if b.ndim != 2 or b.shape[1] != 3:
        raise InputError(f"bary must have shape (q, 3), got {b.shape}")
    if not np.all(np.isfinite(b)) or np.any(b < -1e-12) or np.any(np.abs(b.sum(1) - 1) > 1e-9):
        raise InputError("bary rows must be barycentric coordinates: >= 0, summing to 1")
    return np.clip(b, 0.0, None)


def evaluate_patches(patches: WaltonPatches, bary, *, _swap_pairing: bool = False) -> np.ndarray:
    """Evaluate every patch at the same barycentric points (paper eq. 7 and 32-34).

    The interior control point near vertex c blends two G points: the one from the edge
    c -> c+1 weighted by ``b[c+1]`` and the one from the edge c-1 -> c weighted by
    ``b[c+2]`` (method.md: near vertex 0 the point from edge P0P1, w = 0, takes weight v;
    the point from edge P2P0, v = 0, takes weight w). Each blend reduces to that edge's own
    G on the edge, which gives one tangent plane along shared edges. At the vertex the
    blend is 0/0, but its Bernstein weight is 0 there too, so the vertex comes out exactly.

    Parameters
    ----------
    patches : WaltonPatches
        From :func:`patch_control_points`.
    bary : (q, 3) float
        Barycentric coordinates ``(u, v, w)`` (>= 0, rows summing to 1).

    Returns
    -------
    (m, q, 3) float64
        Patch points per triangle and barycentric point.
    """
    b = _check_bary(bary)
    basis = _MULTINOMIAL[None, :] * np.prod(b[:, None, :] ** QUARTIC_INDEX[None], axis=2)
    border = np.ones(15, dtype=bool)
    border[_INTERIOR_NET] = False
    out = np.einsum("qk,mkd->mqd", basis[:, border], patches.net[:, border])
    G = patches.g
    for c in range(3):
        wa = b[:, (c + 1) % 3]  # weight of the point from edge c -> c+1
        wb = b[:, (c + 2) % 3]  # weight of the point from edge c-1 -> c
        if _swap_pairing:  # the wrong pairing, kept to prove the right one in tests
            wa, wb = wb, wa
        den = wa + wb
        zero = den == 0  # vertex c: weight irrelevant (basis 0); any finite blend will do
        wa = np.where(zero, 0.5, wa / np.where(zero, 1.0, den))
        wb = 1.0 - wa
        blend = (wa[None, :, None] * G[:, c, 0][:, None, :]
                 + wb[None, :, None] * G[:, (c - 1) % 3, 1][:, None, :])
        out += basis[None, :, _INTERIOR_NET[c], None] * blend
    return out


# ---------------------------------------------------------------------------------------
# inserted points


def _check_level(level):
    if isinstance(level, str):
        if level != "centroid":
            raise InputError(f"level={level!r}: use 'centroid' or an integer order k >= 2")
        return "centroid"
    if isinstance(level, (bool, np.bool_)) or not isinstance(level, (int, np.integer)):
        raise InputError(f"level={level!r}: use 'centroid' or an integer order k >= 2")
    if level < 2:
        raise InputError(f"level={level}: the lattice order must be >= 2 (2 = edge midpoints)")
    return int(level)


def _lattice_interior(k: int) -> np.ndarray:
    """Barycentric points (i, j, l) / k with i, j, l >= 1, i + j + l = k; shape (q, 3)."""
    ijl = [(i, j, k - i - j) for i in range(1, k - 1) for j in range(1, k - i)]
    return np.asarray(ijl, dtype=np.float64).reshape(-1, 3) / k


def _edge_points(setup: _Setup, k: int) -> np.ndarray:
    """Points at t = 1/k .. (k-1)/k on every unique edge cubic, shape (E * (k-1), 3)."""
    t = np.arange(1, k) / k
    s = 1.0 - t
    bern = np.stack([s**3, 3 * s**2 * t, 3 * s * t**2, t**3], axis=1)  # (k-1, 4)
    cubic = setup.cubic.copy()
    # Degenerate edges (zero length or non-finite): straight.
    bad = ~np.all(np.isfinite(cubic), axis=(1, 2))
    if np.any(bad):
        a, b = setup.pts[setup.topo.edges[bad, 0]], setup.pts[setup.topo.edges[bad, 1]]
        cubic[bad] = a[:, None] + (b - a)[:, None] * (np.arange(4) / 3.0)[None, :, None]
    return np.einsum("qj,ejd->eqd", bern, cubic).reshape(-1, 3)


def walton_points(points, triangles, *, normals=None, level="centroid", boundary_tangents=None):
    """New points on the Walton patches of a face's triangles.

    Parameters
    ----------
    points : (n, 3) float
        Node coordinates.
    triangles : (m, 3) int
        Consistently oriented triangles of one face.
    normals : (n, 3) float, optional
        Node normals. Default: :func:`vertex_normals`.
    level : 'centroid' or int, default: 'centroid'
        ``'centroid'``: one point per triangle at u = v = w = 1/3 (the paper). An integer
        k >= 2: the barycentric lattice (i, j, l) / k, i + j + l = k, without the vertices.
        Points on a mesh edge are made once per unique edge (first, ``E * (k - 1)`` rows,
        edges in sorted order, each from its lower to its higher node index), then the
        interior lattice points of each triangle (``m * (k - 1)(k - 2) / 2`` rows).
    boundary_tangents : see :func:`patch_control_points`.

    Returns
    -------
    (q, 3) float64
        The inserted points. Degenerate triangles give their flat points.
    """
    lvl = _check_level(level)
    setup = _setup(points, triangles, normals, boundary_tangents)
    if len(setup.tri) == 0:
        return np.zeros((0, 3))
    corners = setup.pts[setup.tri]  # (m, 3, 3)
    longest = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    if lvl == "centroid":
        bary = np.full((1, 3), 1.0 / 3.0)
        new = evaluate_patches(_build(setup), bary)[:, 0]
        return _within_reach(new, corners.mean(axis=1), longest)
    edge = _edge_points(setup, lvl)
    e = setup.topo.edges
    f = (np.arange(1, lvl) / lvl)[None, :, None]
    a, b = setup.pts[e[:, 0]][:, None], setup.pts[e[:, 1]][:, None]
    flat_edge = (a * (1 - f) + b * f).reshape(-1, 3)
    length = np.repeat(np.linalg.norm(setup.pts[e[:, 1]] - setup.pts[e[:, 0]], axis=1), lvl - 1)
    parts = [_within_reach(edge, flat_edge, length)]
    inner = _lattice_interior(lvl)
    if len(inner):
        new = evaluate_patches(_build(setup), inner)  # (m, q, 3)
        flat = np.einsum("qk,mkd->mqd", inner, corners)
        parts.append(_within_reach(new, flat, longest[:, None]).reshape(-1, 3))
    return np.concatenate(parts, axis=0)


#: A patch point farther than this share of its triangle's longest edge from the flat
#: point is no surface the nodes describe (a circle's arc between normals 90 degrees apart
#: bulges 0.2 of its chord), but a patch that normals at odds with their triangles threw
#: off: the flat point stands in for it.
WALTON_REACH = 0.5


def _within_reach(new, flat, size):
    """``new`` points, the flat ones where a new point is beyond WALTON_REACH x size."""
    far = np.linalg.norm(new - flat, axis=-1) > WALTON_REACH * np.asarray(size)
    if np.any(far):
        new = np.where(far[..., None], flat, new)
    return new


def insert_points(points, triangles, *, method="walton", level="centroid", normals=None,
                  boundary_tangents=None):
    """The nodes plus inserted points, for the surface fit (paper Table 1).

    Parameters
    ----------
    points, triangles
        As :func:`walton_points`: the nodes (n, 3) and one face's triangles (m, 3).
    method : {'walton', 'loop', 'none'}, default: 'walton'
        ``'walton'``: :func:`walton_points` at ``level``. ``'loop'``: the vertices of one
        Loop subdivision step (the paper's baseline): the original nodes *moved* by the
        Loop mask, then one point per edge. ``'none'``: the nodes only.
    level : 'centroid' or int, default: 'centroid'
        Passed to :func:`walton_points` (method 'walton' only).
    normals : (n, 3) float, optional
        Node normals for 'walton'. Default: :func:`vertex_normals`.
    boundary_tangents : optional
        Passed to :func:`walton_points`.

    Returns
    -------
    all_points : (n + q, 3) float64
        Nodes first (moved by Loop for 'loop'), then the inserted points.
    inserted : (n + q,) bool
        True for the inserted rows.
    """
    if method not in INSERT_METHODS:
        raise InputError(f"method={method!r} is unknown; choose one of {', '.join(INSERT_METHODS)}")
    pts = _checks.points(points)
    n = len(pts)
    if method == "none":
        _checks.triangles(triangles, n)
        return pts.copy(), np.zeros(n, dtype=bool)
    if method == "loop":
        from .subdivision import loop_subdivide

        all_pts, _ = loop_subdivide(pts, triangles, levels=1)
    else:
        new = walton_points(pts, triangles, normals=normals, level=level,
                            boundary_tangents=boundary_tangents)
        all_pts = np.concatenate([pts, new], axis=0)
    inserted = np.zeros(len(all_pts), dtype=bool)
    inserted[n:] = True
    return all_pts, inserted
