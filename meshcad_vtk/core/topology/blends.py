"""Blends too narrow for the curvature split: a fillet one or two elements wide.

A fillet meshed with one element across has no row of triangles of its own: the feature
angle cuts it along its middle (its arc turns 90 degrees in one or two steps), and each
half joins the face beside it. No triangle then reads the fillet's curvature, so the
curvature split (:mod:`~meshcad_vtk.core.topology.segment`) has no core to grow.

The nodes still tell. Every node lies on the true surface, so a node on a sharp edge
between faces A and B lies on both A's and B's surfaces, while a node on the middle line of
a blend lies on neither: it is off A's surface by about ``r (1 - cos 45 deg) = 0.29 r``.
Each node on a region border is measured against each region beside it with a quadric
height function fitted to that region's own inner nodes (nodes on no border) nearest it,
relative to the node's mean edge length ``h``:

- on a sharp edge the offset is the quadric's extrapolation error: at most 0.005 on the
  development corpus's bosses, brackets and plates, 0.09 at a coarse tube's end (a
  one-sided quadric over a 20-segment circle);
- on a one-element fillet's middle line it is 0.17-0.42.

A node is inside a blend when it is off both regions beside it by more than
:data:`BLEND_OFFSET`: the sagitta of a circle in eight segments over its chord, the
coarsest circle the partition still takes for round. A border between two regions is a
blend's middle line when at least half of its nodes measured against both (and two at
least) are inside: the triangles of either region at that border's nodes form the blend,
and each connected blend of at least ``min_triangles`` triangles becomes a face.

A region whose inner nodes near the border span too few rows to fix a quadric (a chamfer
or a wall one element wide: the design's condition ratio below :data:`BLEND_CONDITION`)
is not measured, so it cannot vote a node off.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .boundary import MeshEdges, components, unique_rows

__all__ = ["BLEND_OFFSET", "BLEND_CONDITION", "BLEND_NEIGHBOURS", "border_offsets",
           "split_blends"]

#: A node farther than this (relative to its mean edge length) from every face beside it
#: is inside a blend: ``(1 - cos(pi/8)) / (2 sin(pi/8))``, an eight-segment circle's sagitta
#: over its chord.
BLEND_OFFSET = float((1 - np.cos(np.pi / 8)) / (2 * np.sin(np.pi / 8)))
#: Smallest condition ratio (least over largest singular value) of the quadric's design in
#: scaled coordinates: 0.13 on three rows of nodes, 0 on two; a quarter of the three-row
#: figure still fixes the cross curvature.
BLEND_CONDITION = 0.03
#: Inner nodes a border node's quadric is fitted to: about two rings of one side.
BLEND_NEIGHBOURS = 15
#: Fewest inner nodes a region needs to be measured (a quadric has 6 coefficients).
_MIN_INNER = 10


def _mean_edge_length(points, triangles):
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    length = np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)
    n = len(points)
    total = np.bincount(e.ravel(), np.repeat(length, 2), minlength=n)
    return total / np.maximum(np.bincount(e.ravel(), minlength=n), 1)


def _quadric_offsets(query, near):
    """Distance of each query point (b, 3) from the quadric height function fitted to its
    neighbours (b, k, 3), and the fit's condition ratio."""
    centre = near.mean(1)
    x3 = near - centre[:, None]
    # Frame: the neighbours' principal directions, the normal the least spread one.
    _, _, vt = np.linalg.svd(x3, full_matrices=False)
    e1, e2, nrm = vt[:, 0], vt[:, 1], vt[:, 2]
    x = np.einsum("bkj,bj->bk", x3, e1)
    y = np.einsum("bkj,bj->bk", x3, e2)
    z = np.einsum("bkj,bj->bk", x3, nrm)
    scale = np.sqrt(np.mean(x * x + y * y, axis=1, keepdims=True))
    scale = np.where(scale > 0, scale, 1.0)
    xs, ys = x / scale, y / scale
    design = np.stack([np.ones_like(xs), xs, ys, xs * xs, xs * ys, ys * ys], axis=2)
    u, s, wt = np.linalg.svd(design, full_matrices=False)
    cond = s[:, -1] / np.maximum(s[:, 0], 1e-300)
    inv = np.where(s > 1e-12 * s[:, :1], 1.0 / np.maximum(s, 1e-300), 0.0)
    coef = np.einsum("bji,bj,bkj,bk->bi", wt, inv, u, z)
    q = query - centre
    xq = np.einsum("bj,bj->b", q, e1) / scale[:, 0]
    yq = np.einsum("bj,bj->b", q, e2) / scale[:, 0]
    zq = np.einsum("bj,bj->b", q, nrm)
    row = np.stack([np.ones_like(xq), xq, yq, xq * xq, xq * yq, yq * yq], axis=1)
    return np.abs(zq - np.einsum("bi,bi->b", row, coef)), cond


def border_offsets(points, triangles, regions):
    """Each border node's offset from each region beside it (see the module docstring).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    regions : (m,) int

    Returns
    -------
    node, region : (p,) int64
        The (node, region) pairs of every triangle corner, once each.
    offset : (p,) float
        The node's distance from the region's quadric over its mean edge length; NaN where
        not measured (the node is on no border, or the region has too few inner nodes
        there).
    inverse : (3 m,) int64
        The pair of each triangle corner (``triangles.ravel()`` order).
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    regions = np.asarray(regions, dtype=np.int64)
    pairs = np.column_stack([triangles.ravel(), np.repeat(regions, 3)])
    inverse, _, first = unique_rows(pairs)
    node, region = pairs[first, 0], pairs[first, 1]
    multi = np.bincount(node, minlength=len(points)) >= 2
    h = _mean_edge_length(points, triangles)
    offset = np.full(len(node), np.nan)
    order = np.argsort(region, kind="stable")
    starts = np.flatnonzero(np.diff(region[order], prepend=-1))
    for sel in np.split(order, starts[1:]):
        mine = node[sel]
        inner = mine[~multi[mine]]
        ask = sel[multi[mine]]
        if len(inner) < _MIN_INNER or len(ask) == 0:
            continue
        k = min(BLEND_NEIGHBOURS, len(inner))
        _, idx = cKDTree(points[inner]).query(points[node[ask]], k=k)
        near = points[inner][idx.reshape(len(ask), k)]
        off, cond = _quadric_offsets(points[node[ask]], near)
        offset[ask] = np.where(cond >= BLEND_CONDITION, off / np.maximum(h[node[ask]], 1e-300),
                               np.nan)
    return node, region, offset, inverse


def split_blends(points, triangles, regions, *, active=None, min_triangles=10):
    """New labels for the blends between regions (module docstring).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    regions : (m,) int
    active : (m,) bool, optional
        Triangles that may move to a blend (default all); the others are still measured
        against.
    min_triangles : int
        Fewest triangles of a blend.

    Returns
    -------
    (m,) int64
        ``regions`` with each blend a new label above the largest.
    """
    regions = np.asarray(regions, dtype=np.int64)
    triangles = np.asarray(triangles, dtype=np.int64)
    m = len(triangles)
    active = np.ones(m, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    if m == 0 or not active.any():
        return regions.copy()
    node, region, offset, _ = border_offsets(points, triangles, regions)
    n = len(points)
    # The border between two regions (its nodes with exactly those two) is a blend's
    # middle line when most of its nodes measured against both lie on neither: a CAD
    # blend runs the whole length of its edge, so the whole border goes (a node or two
    # that the quadrics miss would otherwise leave a gap in a ring around a boss).
    count = np.bincount(node, minlength=n)
    two = count[node] == 2
    order = np.lexsort((region[two], node[two]))
    rg, off = region[two][order], offset[two][order]
    a, b = rg[0::2], rg[1::2]
    both = ~np.isnan(off[0::2]) & ~np.isnan(off[1::2])
    inside = both & (np.fmin(off[0::2], off[1::2]) > BLEND_OFFSET)
    if not inside.any():
        return regions.copy()
    key, pair_of = np.unique(np.column_stack([a, b]), axis=0, return_inverse=True)
    pair_of = np.asarray(pair_of).ravel()
    measured = np.bincount(pair_of, both, minlength=len(key))
    votes = np.bincount(pair_of, inside, minlength=len(key))
    blend_pairs = key[(votes >= 2) & (votes >= 0.5 * measured)]
    blend = np.zeros(m, dtype=bool)
    for ra, rb in blend_pairs.tolist():  # loop over blend borders (a few per model)
        # Its nodes: every node with both regions (the ends too, where a third meets).
        on = np.zeros(n, dtype=bool)
        on[np.intersect1d(node[region == ra], node[region == rb])] = True
        mine = (regions == ra) | (regions == rb)
        blend |= active & mine & on[triangles].any(axis=1)
    if not blend.any():
        return regions.copy()
    edges = MeshEdges(triangles, n)
    h1, h2 = edges.manifold_pairs()
    t1, t2 = edges.tri[h1], edges.tri[h2]
    link = blend[t1] & blend[t2]
    ids = np.flatnonzero(blend)
    where = np.full(m, -1, dtype=np.int64)
    where[ids] = np.arange(len(ids))
    comp = components(len(ids), where[t1[link]], where[t2[link]])
    size = np.bincount(comp)
    keep = size[comp] >= min_triangles
    out = regions.copy()
    _, fresh = np.unique(comp[keep], return_inverse=True)
    out[ids[keep]] = regions.max() + 1 + fresh.ravel()
    return out
