"""Tube bends: a torus section between straight tubes, which the curvature split cannot see.

A pipe bend's torus meets its straight legs tangentially, and its curvature across the
tube (``1/r``) is the legs'. Along the tube the torus bends by ``cos v / (R + r cos v)``
(``R`` the bend radius, ``v`` the angle around the tube), which is zero on the bend's
flanks: the jump in principal curvature that the curvature split looks for
(:mod:`~meshcad_vtk.core.topology.segment`) vanishes along part of every junction, so
wall, bend and wall stay one region.

What does jump all the way round is how fast the *gentle* principal direction (the one
along the tube) turns as one walks along it: 0 on a cylinder or cone, whose gentle lines
are straight; ``1 / (R + r cos v)`` on a torus, whose gentle lines are its parallels, so
never 0. Times the tube radius ``r`` it is scale-free: ``r / (R + r cos v)`` on the bend,
at least ``r / (R + r)``, against 0 on the legs.

For each region that is no single plane or surface of revolution and where one curvature
dominates (a tube), the turn rate is split into two classes (Otsu's threshold over the
region), the classes become connected pieces whose borders are re-drawn as minimum cuts
(the shortest loop round a tube is a cross-section), and the pieces are kept only where
:func:`~meshcad_vtk.core.topology.primitives.keep_real_junctions` finds a real junction:
each piece fits a cylinder or a torus much better than their union does. A freeform face
whose directions happen to turn unevenly fits no better in pieces, so it stays whole.
"""

from __future__ import annotations

import numpy as np

from .curvature import jet_curvatures, split_by_label, triangle_curvatures
from .primitives import MERGE_RESIDUAL, facet_frames, primitive_residual
from .boundary import MeshEdges, components
from .segment import CURVATURE_KNEE, graph_cut, grow_unassigned, merge_small, triangle_pairs

__all__ = ["SAME_TUBE", "STRAIGHT", "TUBE_SHAPE", "turn_rate", "split_bends"]

#: Largest median ratio of the lesser principal curvature to the dominant one for a region
#: to read as a tube: where the two are within a factor of two, the gentle direction is
#: ill-defined (a sphere, a saddle) and its turn rate means nothing.
TUBE_SHAPE = 0.5
#: A region needs this many times ``min_triangles`` to hold a bend and a leg.
#: Largest ratio of a straight leg's median turn rate to its bend's: 0 in theory (a
#: cylinder's gentle lines are straight); a quarter stays below the third that Otsu's two
#: halves of a uniform spread give (a freeform face whose directions turn unevenly).
STRAIGHT = 0.25
#: Largest ratio of the tube radii either side of a leg-to-bend junction: one tube, so 1
#: in theory (the dominant curvature's median agreed to 4 % on the development seed's pipe
#: bends; a boss wall and its base fillet, two tubes, differ by 2.5 times).
SAME_TUBE = 1.25
_MIN_PIECES = 4
_OTSU_BINS = 64


def turn_rate(points, triangles, gentle):
    """How fast a unit direction field (per node, sign arbitrary) turns along itself over
    each triangle, in radians per length: ``|D_t t|`` with ``t`` the triangle's mean
    direction and ``D`` the field's linear gradient in the triangle's plane from its three
    corners (signs aligned with the first corner's).

    Returns
    -------
    (m,) float
        0 where the triangle is degenerate.
    """
    t = gentle[triangles]
    sign = np.sign(np.einsum("mkj,mj->mk", t, t[:, 0]))
    t = t * np.where(sign == 0, 1.0, sign)[..., None]
    c = points[triangles]
    ea, eb = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
    nf = np.cross(ea, eb)
    nf /= np.maximum(np.linalg.norm(nf, axis=1, keepdims=True), 1e-300)
    u = ea / np.maximum(np.linalg.norm(ea, axis=1, keepdims=True), 1e-300)
    v = np.cross(nf, u)
    frame = np.stack([np.column_stack([np.einsum("ij,ij->i", ea, u), np.einsum("ij,ij->i", ea, v)]),
                      np.column_stack([np.einsum("ij,ij->i", eb, u), np.einsum("ij,ij->i", eb, v)])],
                     axis=1)
    det = frame[:, 0, 0] * frame[:, 1, 1] - frame[:, 0, 1] * frame[:, 1, 0]
    ok = np.abs(det) > 1e-12 * np.einsum("mij,mij->m", frame, frame)
    frame[~ok] = np.eye(2)
    change = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=1)
    grad = np.linalg.solve(frame, change)  # (m, 2, 3): d(direction) / d(u, v)
    mean = t.mean(axis=1)
    along = np.column_stack([np.einsum("ij,ij->i", mean, u), np.einsum("ij,ij->i", mean, v)])
    along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-300)
    rate = np.linalg.norm(np.einsum("mi,mij->mj", along, grad), axis=1)
    return np.where(ok, rate, 0.0)


def _otsu(values):
    """Otsu's threshold of ``values`` (the cut maximising the between-class variance) and
    the two class means."""
    count, edges = np.histogram(values, bins=_OTSU_BINS)
    centre = 0.5 * (edges[1:] + edges[:-1])
    w0 = np.cumsum(count)
    w1 = w0[-1] - w0
    s0 = np.cumsum(count * centre)
    m0 = s0 / np.maximum(w0, 1)
    m1 = (s0[-1] - s0) / np.maximum(w1, 1)
    k = int(np.argmax(w0 * w1 * (m0 - m1) ** 2))
    return edges[k + 1], m0[k], m1[k]


def _candidates(points, triangles, regions, active, min_triangles):
    """Regions that may hold a bend: big enough, active, and no one plane or surface of
    revolution already."""
    frames = facet_frames(points, triangles)
    ids, count = np.unique(regions[active], return_counts=True)
    out = []
    for r in ids[count >= _MIN_PIECES * min_triangles].tolist():  # loop over regions (a few)
        tri = np.flatnonzero((regions == r) & active)
        if primitive_residual(points, triangles, tri, frames) > MERGE_RESIDUAL:
            out.append(tri)
    return out


def _real_junctions(label, i1, i2, g, shape, strength):
    """Join the pieces of one region across every border that is no leg-to-bend junction:
    both pieces must read as tubes (TUBE_SHAPE, and a dominant curvature above the
    segmentation's knee) of one radius (SAME_TUBE), and one must be straight, its median turn rate at most
    STRAIGHT times the other's."""
    k = int(label.max()) + 1
    med = np.array([np.median(g[label == q]) for q in range(k)])  # loop over pieces (a few)
    tube = np.array([np.median(shape[label == q]) <= TUBE_SHAPE
                     and np.median(strength[label == q]) >= CURVATURE_KNEE for q in range(k)])
    a, b = label[i1], label[i2]
    cross = a != b
    a, b = a[cross], b[cross]
    lo, hi = np.minimum(med[a], med[b]), np.maximum(med[a], med[b])
    # A bend's gentle lines (its parallels, radius R + r cos v) curve less tightly than
    # its tube (radius r): the median of r / (R + r cos v) is below 1 on any torus bend.
    # One tube on both sides: the same radius (a wall and its fillet are two tubes, and
    # the curvature split's business).
    curv = np.array([np.median(strength[label == q]) for q in range(k)])
    same = np.maximum(curv[a], curv[b]) <= SAME_TUBE * np.minimum(curv[a], curv[b])
    real = tube[a] & tube[b] & same & (lo <= STRAIGHT * hi) & (hi < 1.0)
    join = ~real
    comp = components(k, a[join], b[join])
    _, fresh = np.unique(comp, return_inverse=True)
    return fresh.ravel()[label]


def split_bends(points, triangles, regions, *, active=None, min_triangles: int = 10):
    """Split tube regions into their straight legs and bends (module docstring).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
        Outward-oriented triangles.
    regions : (m,) int
        Regions (feature angle and curvature split done); each is split on its own.
    active : (m,) bool, optional
        Triangles whose regions may be split. default: all.
    min_triangles : int, optional
        Fewest triangles of a piece. default: 10.

    Returns
    -------
    (m,) int64
        ``regions`` with each new piece under a new label above the largest.
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    regions = np.asarray(regions, dtype=np.int64)
    m = len(triangles)
    active = np.ones(m, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    out = regions.copy()
    if m == 0 or not active.any():
        return out
    cand = _candidates(points, triangles, regions, active, min_triangles)
    if not cand:
        return out
    # Curvatures and gentle directions inside the candidate regions only (nodes on a
    # region border duplicated, as in the curvature split).
    sel = np.concatenate(cand)
    tri, node = split_by_label(triangles[sel], regions[sel])
    p = points[node]
    normals, _, _, gentle = jet_curvatures(p, tri, rings=1, directions=True)
    k1, k2 = triangle_curvatures(p, tri, normals)
    dom = np.where(np.abs(k2) > np.abs(k1), k2, k1)
    sub = np.where(np.abs(k2) > np.abs(k1), k1, k2)
    turn = turn_rate(p, tri, gentle)
    used = points[np.unique(triangles)]
    diag = float(np.linalg.norm(used.max(0) - used.min(0)))
    where = np.full(m, -1, dtype=np.int64)
    where[sel] = np.arange(len(sel))
    t1, t2, a, b = triangle_pairs(triangles, len(points))
    length = np.linalg.norm(points[a] - points[b], axis=1)
    for idx in cand:  # loop over candidate regions (a few per model)
        j = where[idx]
        big = np.maximum(np.abs(dom[j]), 1e-300)
        if not np.median(np.abs(sub[j]) / big) <= TUBE_SHAPE:
            continue
        if not np.median(big) * diag >= CURVATURE_KNEE:
            continue
        # Turn rate times the tube radius: r / (R + r cos v) on a bend, 0 on a leg.
        g = np.clip(turn[j] * np.median(1.0 / big), 0.0, 1.0)
        if not np.all(np.isfinite(g)) or np.ptp(g) == 0:
            continue
        threshold, low, high = _otsu(g)
        local = np.full(m, -1, dtype=np.int64)
        local[idx] = np.arange(len(idx))
        inner = (local[t1] >= 0) & (local[t2] >= 0)
        i1, i2, li = local[t1[inner]], local[t2[inner]], length[inner]
        # The rows along the region's border read one-sided jets (a tube's free end turns
        # as much as a bend): they take the class of the triangles inside.
        label = (g > threshold).astype(np.int64)
        sub_edges = MeshEdges(triangles[idx], len(points))
        rim = np.zeros(len(points), dtype=bool)
        rim[sub_edges.lo[sub_edges.count == 1]] = True
        rim[sub_edges.hi[sub_edges.count == 1]] = True
        on_rim = rim[triangles[idx]].any(axis=1)
        if on_rim.all():
            continue
        label[on_rim] = -1
        label = grow_unassigned(label, i1, i2, g[:, None])
        label = merge_small(np.maximum(label, 0), i1, i2, li, min_triangles)
        if label.max() == 0:
            continue
        label = graph_cut(label, i1, i2, li, g[:, None], max(high - low, 1e-9))
        label = merge_small(label, i1, i2, li, min_triangles)
        label = _real_junctions(label, i1, i2, g, np.abs(sub[j]) / big, big * diag)
        if label.max() > 0:
            out[idx] = out.max() + 1 + label
    return out
