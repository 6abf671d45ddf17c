"""Node normals of a triangulated face, second-order accurate.

The paper's angle-weighted normals (eq. 5-6, :func:`vertex_normals`) are only
first-order accurate on irregular meshes, and Walton's patches inherit that error: with
them the inserted points are barely better than a spline through the nodes. A local
quadric fit over each node's two-ring (the osculating-jet idea of Cazals & Pouget 2005)
gives O(h^2) normals from the same nodes, so the inserted points land an order closer to
the true surface. Measured on the protocol mesh: see ``tests/test_protocol.py``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .. import _checks
from .boundary import MeshEdges
from .geometry import unit_rows

#: Fewest neighbours a node needs for its quadric (5 unknowns); a cubic jet needs 12.
MIN_NEIGHBOURS = 6
#: Cosine of the widest angle between a node's normal and a neighbour's that the jet fit
#: still takes (45 degrees: the height function's slope at most 1).
NORMAL_COS = float(np.cos(np.pi / 4))


#: A jet's direction is free (left out of its minimum-norm solution) where the eigenvalue
#: of its scaled normal equations is below JET_RANK times the largest.
JET_RANK = 1e-6
#: Largest share (squared length) of a free direction in the slope terms for the jet's
#: slope to stand: a free direction that is mostly curvature. Measured: the corners of a
#: regular 4 x 4 grid leave a cubic direction free with 0.06 of it in the slope, and their
#: normals stay right; two rows of nodes (a face one element across, a hole one element
#: deep) free one with 0.17 to 0.5, and solving it tilted the normals by tens of degrees.
SLOPE_LEAK = 0.1
#: Largest variance inflation of the jet's slope over a tangent plane's through the same
#: neighbours, tr(A^+ [:2, :2]) / tr(A[:2, :2]^-1), for the jet to be taken: its slope no
#: more than about 30x as uncertain. Measured over 40 corpus faces: cubic jets 8-10
#: (median) and at most 132, quadrics at most 17; rows that are nearly, not exactly,
#: degenerate (two rows on a curved face) 5e3 to 1e12, with normals 25-37 degrees off.
JET_VIF = 1e3


def quadric_terms(x, y):
    """Monomials x, y, x^2, xy, y^2 of a quadric height function: (..., 5)."""
    return np.stack([x, y, x * x, x * y, y * y], axis=2)


def cubic_terms(x, y):
    """The quadric's monomials and the cubic ones: (..., 9)."""
    return np.stack([x, y, x * x, x * y, y * y, x ** 3, x * x * y, x * y * y, y ** 3], axis=2)


def pad_columns(idx, mask, c):
    """Pad padded neighbour arrays to ``c`` columns."""
    extra = c - idx.shape[1]
    if extra <= 0:
        return idx, mask
    return (np.pad(idx, ((0, 0), (0, extra))), np.pad(mask, ((0, 0), (0, extra))))


def ring_neighbours(triangles, n, rings):
    """Neighbours within ``rings`` edges of each node, padded: (n, c) int and (n, c) mask."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    adj = sp.csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    adj = ((adj + adj.T) > 0).astype(np.float64)
    reach = adj.copy()
    for _ in range(rings - 1):
        reach = ((reach + reach @ adj) > 0).astype(np.float64)
    # Drop the diagonal on the COO triplets (LIL's setdiag loops in Python per row).
    reach = reach.tocoo()
    off = reach.row != reach.col
    reach = sp.csr_matrix((reach.data[off], (reach.row[off], reach.col[off])), shape=(n, n))
    reach.sort_indices()
    counts = np.diff(reach.indptr)
    c = int(counts.max()) if n else 0
    pos = reach.indptr[:-1, None] + np.arange(c)
    mask = np.arange(c) < counts[:, None]
    idx = np.where(mask, reach.indices[np.minimum(pos, max(len(reach.indices) - 1, 0))], 0)
    return idx, mask


def vertex_normals(points, triangles) -> np.ndarray:
    """Angle-weighted unit normals at the nodes (paper eq. 5-6).

    Each triangle's unit normal is weighted by the triangle's corner angle at the node
    (eq. 6 normalises the weights; renormalising the sum to unit length does the same).

    Parameters
    ----------
    points : (n, 3) float
        Node coordinates.
    triangles : (m, 3) int
        Consistently oriented triangles, indices into ``points``.

    Returns
    -------
    (n, 3) float64
        Unit normals. Rows of nodes used by no (non-degenerate) triangle are zero.
    """
    pts = _checks.points(points)
    tri = _checks.triangles(triangles, len(pts))
    out = np.zeros_like(pts)
    if len(tri) == 0:
        return out
    p = pts[tri]  # (m, 3, 3)
    face_n = unit_rows(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    for c in range(3):
        a = p[:, (c + 1) % 3] - p[:, c]
        b = p[:, (c + 2) % 3] - p[:, c]
        # atan2 of |a x b| and a.b is accurate for small and near-straight angles.
        angle = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
        np.add.at(out, tri[:, c], face_n * angle[:, None])
    return unit_rows(out)


def quadric_normals(points, triangles, *, rings=2):
    """Unit node normals from a local quadric fit.

    In a frame on the angle-weighted normal, fit a height function
    ``z = d x + e y + (quadratic) + (cubic)`` through the node (FE nodes lie on the
    surface) to its ``rings``-ring neighbours, by least squares weighted towards the
    nearer ones; the normal is ``(-d, -e, 1)``. The cubic terms are used where at least 12
    neighbours carry them and determine the slope (:data:`SLOPE_LEAK`, :data:`JET_VIF`),
    else the quadric terms under the same test (at least 6 neighbours); other nodes keep
    the angle-weighted normal.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
        One face's consistently oriented triangles.

    Returns
    -------
    (n, 3) float
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    n0 = vertex_normals(points, triangles)
    if len(triangles) == 0:
        return n0
    idx, mask = ring_neighbours(triangles, len(points), rings)
    # Border nodes see only one side: widen their neighbourhood by a ring so the jet has
    # about as much support as an interior node's.
    border = MeshEdges(triangles, len(points)).border_nodes(len(points))
    if border.any():
        idx_b, mask_b = ring_neighbours(triangles, len(points), rings + 1)
        c = max(idx.shape[1], idx_b.shape[1])
        idx, mask = pad_columns(idx, mask, c)
        idx_b, mask_b = pad_columns(idx_b, mask_b, c)
        idx = np.where(border[:, None], idx_b, idx)
        mask = np.where(border[:, None], mask_b, mask)
    # The jet is a height function over the node's tangent plane: single-valued only
    # where the surface faces the same way. A ring that wraps a sparse hole (7 segments,
    # one element deep) reaches the far side, which folds back over the plane; keep the
    # neighbours whose normal is within 45 degrees (|grad z| <= 1) of the node's.
    mask &= np.einsum("ncj,nj->nc", n0[idx], n0) > NORMAL_COS
    # Local frame (e1, e2, n0) at each node.
    helper = np.where(np.abs(n0[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(n0, helper)
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    e2 = np.cross(n0, e1)
    d = points[idx] - points[:, None, :]  # (n, c, 3)
    x = np.einsum("ncj,nj->nc", d, e1)
    y = np.einsum("ncj,nj->nc", d, e2)
    z = np.einsum("ncj,nj->nc", d, n0)
    r2 = x * x + y * y
    h2 = np.where(mask, r2, np.nan)
    scale = np.nanmedian(h2, axis=1, keepdims=True)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    w = np.where(mask, np.exp(-r2 / (2.0 * scale)), 0.0)
    # Columns scaled by the neighbourhood size keep the 5x5 system well conditioned.
    s = np.sqrt(scale)
    xs, ys = x / s, y / s
    cnt = mask.sum(1)
    coef = np.zeros((len(points), 2))
    ok = np.zeros(len(points), dtype=bool)
    # A cubic jet where the neighbourhood carries it (slope error O(h^3)), else a quadric,
    # else the angle-weighted normal (O(h), but from the one ring only).
    for cols, need in ((cubic_terms, 12), (quadric_terms, MIN_NEIGHBOURS)):
        sel = np.flatnonzero((cnt >= need) & ~ok)
        if not len(sel):
            continue
        basis = cols(xs[sel], ys[sel])  # (k, c, p)
        ws = w[sel]
        ata = np.einsum("nc,nci,ncj->nij", ws, basis, basis)
        atb = np.einsum("nc,nci,nc->ni", ws, basis, z[sel] / s[sel])
        # The minimum-norm solution over the determined directions; a node whose free
        # directions move the slope, or whose slope is ill-determined, tries the next,
        # lower jet.
        eig, vec = np.linalg.eigh(ata)
        free = eig <= JET_RANK * eig[:, -1:]
        leak = np.where(free, (vec[:, :2, :] ** 2).sum(axis=1), 0.0).max(axis=1)
        inv_eig = np.where(free, 0.0, 1.0 / np.where(free, 1.0, eig))
        pinv = np.einsum("npk,nk,nqk->npq", vec, inv_eig, vec)
        plane = ata[:, :2, :2]
        det2 = plane[:, 0, 0] * plane[:, 1, 1] - plane[:, 0, 1] * plane[:, 1, 0]
        plane_var = (plane[:, 0, 0] + plane[:, 1, 1]) / np.where(det2 > 0, det2, np.inf)
        vif = (pinv[:, 0, 0] + pinv[:, 1, 1]) / np.where(plane_var > 0, plane_var, np.nan)
        det = (leak <= SLOPE_LEAK) & (vif <= JET_VIF) & (eig[:, -1] > 0)
        sol = np.einsum("npq,nq->np", pinv, atb)
        coef[sel[det]] = sol[det, :2]
        ok[sel[det]] = True
    # In scaled coordinates the slope is unchanged: dz/dx = coef[0].
    nrm = -coef[:, 0:1] * e1 - coef[:, 1:2] * e2 + n0
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    good = ok & np.all(np.isfinite(nrm), axis=1)
    return np.where(good[:, None], nrm, n0)
