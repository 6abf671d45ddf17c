"""Loop subdivision, the paper's baseline for point insertion (method.md, Table 1).

Loop's scheme moves the original nodes towards their neighbours' average, so it shrinks a
convex surface; that is why the paper finds it worse than inserting nothing. It is here to
reproduce that comparison, not as a method we recommend.

Masks (Loop 1987, Warren's simplified beta):

- interior edge a-b with opposite nodes c, d: 3/8 (a + b) + 1/8 (c + d);
- border edge (one triangle) or non-manifold edge (three or more): the midpoint (the
  cubic B-spline mask on the border curve);
- interior node of valence n: (1 - n beta) v + beta * sum(neighbours), beta = 3/16 for
  n = 3, else 3 / (8 n);
- border node with two border neighbours b1, b2: 3/4 v + 1/8 (b1 + b2) (cubic B-spline);
  corners of the border are not tagged, so Loop rounds them like the paper's baseline;
- any other node on a border or non-manifold edge (a pinch or crease junction): fixed.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...errors import InputError
from .. import _checks

__all__ = ["loop_subdivide", "loop_matrix"]


def loop_matrix(n: int, triangles):
    """The sparse matrix of one Loop step and the new triangles.

    Parameters
    ----------
    n : int
        Number of points.
    triangles : (m, 3) int
        Triangles, indices into the points.

    Returns
    -------
    S : (n + E, n) scipy.sparse.csr_matrix
        New points = ``S @ points``: the n moved nodes, then one point per unique edge.
    new_triangles : (4 m, 3) int64
        Children of every triangle (orientation kept): the three corner triangles, then
        the middle one.
    edges : (E, 2) int64
        The unique edges (sorted node pairs); edge i becomes new point ``n + i``.
    """
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    m = len(tri)
    half = np.stack([tri, np.roll(tri, -1, axis=1)], axis=2).reshape(-1, 2)
    opposite = np.roll(tri, -2, axis=1).reshape(-1)  # node opposite edge e: v_{e+2}
    key = np.sort(half, axis=1)
    base = int(key.max()) + 1 if len(key) else 1
    code, inverse, count = np.unique(key[:, 0] * base + key[:, 1], return_inverse=True,
                                     return_counts=True)
    edges = np.stack([code // base, code % base], axis=1)
    inverse = np.asarray(inverse).reshape(-1)
    E = len(edges)
    interior = count == 2

    # Edge points.
    rows, cols, vals = [], [], []
    e_int = np.flatnonzero(interior)
    e_bnd = np.flatnonzero(~interior)
    for end in range(2):
        rows += [e_int, e_bnd]
        cols += [edges[e_int, end], edges[e_bnd, end]]
        vals += [np.full(len(e_int), 3.0 / 8.0), np.full(len(e_bnd), 0.5)]
    he_int = interior[inverse]
    rows.append(inverse[he_int])
    cols.append(opposite[he_int])
    vals.append(np.full(int(he_int.sum()), 1.0 / 8.0))
    S_edge = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(E, n)
    ).tocsr()

    # Node points.
    valence = np.bincount(edges.ravel(), minlength=n)
    bnd_edges = edges[~interior]
    bnd_deg = np.bincount(bnd_edges.ravel(), minlength=n)
    on_border = bnd_deg > 0
    used = valence > 0
    smooth_border = bnd_deg == 2
    # Count how many non-manifold edges touch a node: those are creases, not borders.
    nonmanifold = np.bincount(edges[count > 2].ravel(), minlength=n) > 0
    smooth_border &= ~nonmanifold
    inner = used & ~on_border
    corner = used & on_border & ~smooth_border

    nv = valence.astype(np.float64)
    beta = np.zeros(n)
    beta[inner] = np.where(nv[inner] == 3, 3.0 / 16.0, 3.0 / (8.0 * np.maximum(nv[inner], 1)))
    # Interior nodes: beta to every edge neighbour.
    src = np.concatenate([edges[:, 0], edges[:, 1]])
    dst = np.concatenate([edges[:, 1], edges[:, 0]])
    keep = inner[src]
    rows = [src[keep]]
    cols = [dst[keep]]
    vals = [beta[src[keep]]]
    # Border nodes: 1/8 to the two border neighbours.
    bsrc = np.concatenate([bnd_edges[:, 0], bnd_edges[:, 1]])
    bdst = np.concatenate([bnd_edges[:, 1], bnd_edges[:, 0]])
    bkeep = smooth_border[bsrc]
    rows.append(bsrc[bkeep])
    cols.append(bdst[bkeep])
    vals.append(np.full(int(bkeep.sum()), 1.0 / 8.0))
    diag = np.ones(n)
    diag[inner] = 1.0 - nv[inner] * beta[inner]
    diag[smooth_border] = 3.0 / 4.0
    diag[corner] = 1.0
    idx = np.arange(n)
    rows.append(idx)
    cols.append(idx)
    vals.append(diag)
    S_node = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()

    # Children: corner triangles (v_c, e_c, e_{c-1}) and the middle (e_0, e_1, e_2).
    ep = n + inverse.reshape(m, 3)  # new point of triangle edge e (v_e -> v_e+1)
    children = [np.stack([tri[:, c], ep[:, c], ep[:, (c - 1) % 3]], axis=1) for c in range(3)]
    children.append(ep)
    new_tri = np.stack(children, axis=1).reshape(-1, 3)
    return sp.vstack([S_node, S_edge]).tocsr(), new_tri, edges


def loop_subdivide(points, triangles, *, levels=1):
    """Loop subdivision, ``levels`` times.

    Parameters
    ----------
    points : (n, 3) float
        Node coordinates.
    triangles : (m, 3) int
        Consistently oriented triangles.
    levels : int, default: 1
        Number of subdivision steps (0 returns copies of the input).

    Returns
    -------
    points : (n + E, 3) float64
        After one step: the n moved nodes first, then one point per unique edge (edges
        in sorted node-pair order). Further steps repeat this on the result.
    triangles : (4^levels m, 3) int64
        The refined triangles.
    """
    pts = _checks.points(points)
    tri = _checks.triangles(triangles, len(pts))
    if isinstance(levels, (bool, np.bool_)) or not isinstance(levels, (int, np.integer)) or levels < 0:
        raise InputError(f"levels={levels!r}: give a non-negative integer")
    for _ in range(int(levels)):
        if len(tri) == 0:
            break
        S, tri, _ = loop_matrix(len(pts), tri)
        pts = np.asarray(S @ pts)
    return pts.copy(), tri.copy()
