"""Split feature-angle regions where the surface curvature jumps (tangent junctions).

Faces that meet tangentially (a fillet on a plane) show no dihedral angle, so region
growing over the feature angle merges them. Their principal curvatures jump instead: from
0 on the plane to ``1/r`` on the fillet. This module finds those jumps; the method is the
curvature-based region growing of CAD mesh segmentation (Lavoue, Dupont & Baskurt 2005,
"A new CAD mesh segmentation method, based on curvature tensor analysis"), with the
curvature of each triangle from the change of the node normals across it (see
:mod:`meshcad_vtk.core.topology.curvature`), which keeps a tangent junction's jump within about one
row of triangles.

Steps, all on arrays (Python loops only over sweeps, passes and pairs of regions):

1. Node normals from a one-ring jet fit inside each region (nodes on a region border are
   duplicated, so no neighbourhood reaches over a sharp edge); each triangle's principal
   curvatures from those normals. One ring, not two: a node one row off a tangent line
   then sees only its own surface, and the jump stays sharp.
2. Two scale-free features per triangle, with ``L`` the bounding-box diagonal and
   ``k_dom``, ``k_sub`` the principal curvatures of larger and smaller magnitude:
   ``f1 = asinh(k_dom L / KNEE)`` (about ``k L / KNEE`` for gentle curvature,
   ``log(2 k L / KNEE)`` for strong, so a jump counts relative to the curvature itself)
   and ``f2 = k_sub / max(|k_dom|, KNEE / L)`` (the shape: 0 on a cylinder, 1 on a sphere;
   relative, because the error of ``k_sub`` grows with ``k_dom``). Both are the same in mm
   or m. A plane next to a fillet of radius ``r`` gives a jump of ``asinh(L / (KNEE r))``
   in ``f1``: about 1.2 for ``r = L / 6``, so blends much flatter than that stay merged.
3. Cores. An edge is *rough* when a feature changes across it by more than ``jump``. A
   triangle is stable when no node of it has a fan (its triangles in the region) spanning
   more than ``jump``; stable triangles linked over smooth edges form cores, and a core of
   fewer than ``min_triangles`` triangles is dropped. The fan test sees a jump spread over
   two rows of triangles, which edge steps alone could creep through. A fillet only a few
   rows wide has no fan-stable triangle, so a second pass takes cores from the edge test
   alone where they hold no triangle of a first-pass core. Neighbours are compared, not a
   region mean, so a curvature that varies slowly (a torus, a cone) stays one core.
4. The other triangles (the rows along each junction) join the neighbouring core whose
   adjacent triangle's curvature is closest, sweep by sweep. Neighbouring regions whose
   median features differ by no more than ``jump`` join (one surface cut by a noisy row).
5. Borders. Each border between two regions is re-drawn as a minimum s-t cut (scipy's
   ``maximum_flow``) over a band of triangles either side of it: border length plus each
   triangle's curvature misfit to the two regions. The cut runs along the tangent line
   as a smooth chain, not a staircase through the row that straddles it. Then a few
   sweeps in which a triangle joins the region it shares most border with, where that
   shortens the border (an independent set of movers per sweep, so it cannot oscillate).
6. Every label is made edge-connected and pieces of fewer than ``min_triangles`` triangles
   merge into the neighbour they share the longest border with.

What it cannot see: a junction where the curvature is continuous too (G2), or continuous
along part of the junction. A torus bend continuing into a straight cylinder of the same
tube radius has the same curvatures on the bend's flanks as the cylinder, so the two stay
one face here; :mod:`~meshcad_vtk.core.topology.bends` splits them afterwards by how fast
the gentle principal direction turns.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

from .boundary import MeshEdges, components
from .curvature import jet_curvatures, split_by_label, triangle_curvatures

__all__ = ["CURVATURE_JUMP", "CURVATURE_KNEE", "MIN_FACE_TRIANGLES", "curvature_features",
           "curvature_split", "graph_cut", "grow_unassigned", "merge_small", "triangle_pairs"]

#: Largest change of a curvature feature between neighbouring triangles of one face.
CURVATURE_JUMP = 0.5
#: ``k L`` below which a curvature counts as gentle (``L``: bounding-box diagonal); a
#: fillet of radius above about ``L / KNEE`` is hard to tell from its plane.
CURVATURE_KNEE = 3.0
#: Fewest triangles of a face found by the curvature split.
MIN_FACE_TRIANGLES = 10

_SMOOTH_SWEEPS = 50
#: Rings of triangles on each side of a junction that the graph cut may relabel.
_BAND_RINGS = 3
#: Weight of the curvature (data) term against border length in the graph cut.
_DATA_WEIGHT = 0.5


def triangle_pairs(triangles: np.ndarray, n_points: int):
    """Triangles across every edge used by exactly two triangles: (e,) t1, t2, a, b."""
    edges = MeshEdges(triangles, n_points)
    h1, h2 = edges.manifold_pairs()
    return edges.tri[h1], edges.tri[h2], edges.a[h1], edges.b[h1]


def curvature_features(points, triangles, regions, *, rings: int = 1) -> np.ndarray:
    """Scale-free principal-curvature features of each triangle.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
        Outward-oriented triangles.
    regions : (m,) int
        Region per triangle; curvature is estimated inside each region only.
    rings : int, optional
        Neighbourhood of the node jet fit, in edge rings. default: 1.

    Returns
    -------
    (m, 2) float
        ``asinh(k_dom L / CURVATURE_KNEE)`` and ``k_sub / max(|k_dom|, CURVATURE_KNEE / L)``
        (module docstring, step 2), ``L`` the bounding-box diagonal of the used points.
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    if len(triangles) == 0:
        return np.zeros((0, 2))
    tri, node = split_by_label(triangles, regions)
    p = points[node]
    normals, _, _ = jet_curvatures(p, tri, rings=rings)
    k1, k2 = triangle_curvatures(p, tri, normals)
    used = points[np.unique(triangles)]
    diag = float(np.linalg.norm(used.max(0) - used.min(0)))
    diag = diag if diag > 0 else 1.0
    swap = np.abs(k2) > np.abs(k1)
    dom = np.where(swap, k2, k1)
    sub = np.where(swap, k1, k2)
    knee = CURVATURE_KNEE / diag
    return np.column_stack([np.arcsinh(dom / knee), sub / np.maximum(np.abs(dom), knee)])


def _rough_fans(triangles, regions, feat, jump):
    """Triangles with a node whose fan (its triangles in the same region) spans more than
    ``jump`` in a feature: (m,) bool. Wider than the edge test, so a jump spread over two
    rows of triangles is seen as well."""
    tri, _ = split_by_label(triangles, regions)
    k = int(tri.max()) + 1
    node = tri.ravel()
    out = np.zeros(len(triangles), dtype=bool)
    for c in range(feat.shape[1]):  # loop over the feature columns
        f = np.repeat(feat[:, c], 3)
        hi = np.full(k, -np.inf)
        lo = np.full(k, np.inf)
        np.maximum.at(hi, node, f)
        np.minimum.at(lo, node, f)
        out |= ((hi - lo)[tri] > jump).any(axis=1)
    return out


def grow_unassigned(label, t1, t2, feat):
    """Give unassigned (-1) triangles the label of their closest-curvature neighbour."""
    tt = np.concatenate([t1, t2])
    nn = np.concatenate([t2, t1])
    for _ in range(len(label)):  # sweeps: about the width of the junction rows
        cand = (label[tt] < 0) & (label[nn] >= 0)
        if not cand.any():
            break
        t, n = tt[cand], nn[cand]
        cost = np.abs(feat[t] - feat[n]).max(axis=1)
        o = np.lexsort((cost, t))
        first = o[np.r_[True, t[o][1:] != t[o][:-1]]]
        label[t[first]] = label[n[first]]
    return label


def _edge_share(label, t1, t2, length, m):
    """For each triangle: the other label it shares most border length with, and that
    length: (m,) best label or -1, (m,) length."""
    diff = label[t1] != label[t2]
    tt = np.concatenate([t1[diff], t2[diff]])
    ll = np.concatenate([label[t2[diff]], label[t1[diff]]])
    ww = np.concatenate([length[diff], length[diff]])
    best = np.full(m, -1, dtype=np.int64)
    share = np.zeros(m)
    if len(tt) == 0:
        return best, share
    key = np.column_stack([tt, ll])
    o = np.lexsort((ll, tt))
    key, ww = key[o], ww[o]
    new = np.r_[True, np.any(key[1:] != key[:-1], axis=1)]
    start = np.flatnonzero(new)
    tot = np.add.reduceat(ww, start)
    kt, kl = key[start, 0], key[start, 1]
    o2 = np.lexsort((-tot, kt))
    first = o2[np.r_[True, kt[o2][1:] != kt[o2][:-1]]]
    best[kt[first]] = kl[first]
    share[kt[first]] = tot[first]
    return best, share


def _median_by_label(label, values):
    """Median of each column of ``values`` (m, c) per label 0..k-1: (k, c)."""
    k = int(label.max()) + 1
    count = np.bincount(label, minlength=k)
    start = np.r_[0, np.cumsum(count)[:-1]]
    mid = start + (count - 1) // 2
    out = np.zeros((k, values.shape[1]))
    for c in range(values.shape[1]):  # loop over the feature columns
        o = np.lexsort((values[:, c], label))
        out[:, c] = np.where(count > 0, values[o[np.minimum(mid, len(o) - 1)], c], 0.0)
    return out


def _merge_similar(label, t1, t2, feat, jump):
    """Join neighbouring regions whose median curvature features differ by <= ``jump``
    (one surface cut in two by a noisy row, for example next to a free border)."""
    label = _relabel_consecutive(label)
    med = _median_by_label(label, feat)
    a, b = label[t1], label[t2]
    cross = a != b
    a, b = a[cross], b[cross]
    close = np.abs(med[a] - med[b]).max(axis=1) <= jump
    k = int(label.max()) + 1
    return components(k, a[close], b[close])[label]


def _cut_two(n, i, j, cap, src, snk):
    """Minimum s-t cut on band nodes 0..n-1 (edges i-j of capacity ``cap``, terminal
    capacities ``src`` and ``snk``): True for the nodes on the source side."""
    s_node, t_node = n, n + 1
    rows = np.concatenate([i, j, np.full(n, s_node), np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n), np.full(n, t_node)])
    caps = np.concatenate([cap, cap, src, snk]).astype(np.int32)
    keep = caps > 0
    graph = csr_matrix((caps[keep], (rows[keep], cols[keep])), shape=(n + 2, n + 2))
    graph.sum_duplicates()
    flow = maximum_flow(graph, s_node, t_node).flow
    residual = (graph - flow).tocsr()
    residual.data = np.where(residual.data > 0, 1, 0).astype(np.int8)
    residual.eliminate_zeros()
    reach = breadth_first_order(residual, s_node, directed=True, return_predecessors=False)
    side = np.zeros(n + 2, dtype=bool)
    side[reach] = True
    return side[:n]


def graph_cut(label, t1, t2, length, feat, jump):
    """Re-draw each border between two regions as a minimum cut: border length (in
    median edge lengths) plus the curvature misfit of each triangle to the two regions,
    over a band of ``_BAND_RINGS`` triangles either side. The cut is the shortest border
    the curvature allows, a smooth chain instead of a staircase through the junction row.
    Triangles of the two regions outside the band hang on the source and the sink."""
    m = len(label)
    h = float(np.median(length)) if len(length) else 1.0
    units = 100.0 / h  # integer capacities for maximum_flow: 1/100 of an edge length
    adj = coo_matrix((np.ones(2 * len(t1)), (np.r_[t1, t2], np.r_[t2, t1])), shape=(m, m)).tocsr()
    pairs = np.unique(np.sort(np.column_stack([label[t1], label[t2]]), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    for la, lb in pairs:  # loop over pairs of neighbouring regions
        on_a, on_b = label == la, label == lb
        touch = (on_a[t1] & on_b[t2]) | (on_b[t1] & on_a[t2])
        if not touch.any():
            continue
        band = np.zeros(m, dtype=bool)
        band[t1[touch]] = band[t2[touch]] = True
        for _ in range(_BAND_RINGS - 1):
            band |= (adj @ band.astype(np.float64)) > 0
        band &= on_a | on_b
        idx = np.full(m, -1, dtype=np.int64)
        idx[band] = np.arange(band.sum())
        n = int(band.sum())
        med_a = np.median(feat[on_a], axis=0)
        med_b = np.median(feat[on_b], axis=0)
        cost_a = np.minimum(np.abs(feat[band] - med_a).max(axis=1) / jump, 2.0)
        cost_b = np.minimum(np.abs(feat[band] - med_b).max(axis=1) / jump, 2.0)
        # Data: a triangle labelled B pays cost_b (cut from the source), A pays cost_a.
        perim = np.bincount(idx[np.r_[t1, t2]][band[np.r_[t1, t2]]],
                            np.r_[length, length][band[np.r_[t1, t2]]], minlength=n)
        src = _DATA_WEIGHT * cost_b * perim / 3.0
        snk = _DATA_WEIGHT * cost_a * perim / 3.0
        # Band triangles next to fixed A (B) triangles hang on the source (sink).
        inner = band[t1] & band[t2]
        for u, v in ((t1, t2), (t2, t1)):
            fix = band[u] & ~band[v]
            src += np.bincount(idx[u[fix & on_a[v]]], length[fix & on_a[v]], minlength=n)
            snk += np.bincount(idx[u[fix & on_b[v]]], length[fix & on_b[v]], minlength=n)
        cap = np.maximum(np.rint(length[inner] * units), 1)
        side = _cut_two(n, idx[t1[inner]], idx[t2[inner]], cap,
                        np.rint(src * units), np.rint(snk * units))
        label[band] = np.where(side, la, lb)
    return label


def _relabel_consecutive(label):
    _, inv = np.unique(label, return_inverse=True)
    return inv.ravel().astype(np.int64)


def merge_small(label, t1, t2, length, min_triangles):
    """Make labels connected; merge pieces below ``min_triangles`` into the neighbour
    they share the longest border with."""
    m = len(label)
    for _ in range(m):  # merge passes; each removes at least one piece
        same = label[t1] == label[t2]
        comp = components(m, t1[same], t2[same])
        n_comp = int(comp.max()) + 1
        size = np.bincount(comp, minlength=n_comp)
        diff = comp[t1] != comp[t2]
        a = np.concatenate([comp[t1[diff]], comp[t2[diff]]])
        b = np.concatenate([comp[t2[diff]], comp[t1[diff]]])
        w = np.concatenate([length[diff], length[diff]])
        keep = size[a] < min_triangles
        if not keep.any():
            return _relabel_consecutive(comp)
        a, b, w = a[keep], b[keep], w[keep]
        mat = coo_matrix((w, (a, b)), shape=(n_comp, n_comp)).tocsr()
        movers = np.flatnonzero(np.diff(mat.indptr))
        target = np.arange(n_comp)
        target[movers] = np.asarray(mat[movers].argmax(axis=1)).ravel()
        # Pieces moving into a piece that stays go together; otherwise only the smallest
        # piece moves this pass (no swaps, no chains).
        into_stay = np.zeros(n_comp, dtype=bool)
        into_stay[movers] = size[target[movers]] >= min_triangles
        if not into_stay.any():
            smallest = movers[np.argmin(size[movers])]
            into_stay[smallest] = True
        target = np.where(into_stay, target, np.arange(n_comp))
        label = target[comp]
    return _relabel_consecutive(label)


def curvature_split(points, triangles, regions, *, active=None, jump: float = CURVATURE_JUMP,
                    min_triangles: int = MIN_FACE_TRIANGLES, rings: int = 1) -> np.ndarray:
    """Split regions of a triangulated surface where the principal curvatures jump.

    Parameters
    ----------
    points, triangles, regions
        As :func:`curvature_features`; the regions (for example from feature-angle
        growing) never merge, each is split into connected pieces of similar curvature.
    active : (m,) bool, optional
        Triangles whose regions may be split (others are returned as given, relabelled).
        default: all.
    jump : float, optional
        Largest change of either curvature feature between neighbouring triangles of one
        face. default: ``CURVATURE_JUMP``.
    min_triangles : int, optional
        Fewest triangles of a piece; smaller pieces merge into a neighbour.
        default: ``MIN_FACE_TRIANGLES``.
    rings : int, optional
        Neighbourhood of the node jet fit, in edge rings. default: 1.

    Returns
    -------
    (m,) int64
        New region ids 0..k-1; every region is edge-connected and inside one input region.
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    regions = _relabel_consecutive(np.asarray(regions, dtype=np.int64))
    m = len(triangles)
    if m == 0:
        return regions
    active = np.ones(m, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    t1, t2, a, b = triangle_pairs(triangles, len(points))
    inner = (regions[t1] == regions[t2]) & active[t1] & active[t2]
    t1, t2, a, b = t1[inner], t2[inner], a[inner], b[inner]
    length = np.linalg.norm(points[a] - points[b], axis=1)
    corner = points[triangles]
    perimeter = np.linalg.norm(corner - corner[:, [1, 2, 0]], axis=2).sum(axis=1)
    feat = curvature_features(points, triangles, regions, rings=rings)
    feat = np.where(np.isfinite(feat), feat, 0.0)

    # 3. Cores: stable triangles linked by small curvature changes. First with the wide
    # (fan) stability test, which no two-row junction leaks through; then narrow faces
    # (a fillet a few rows wide has no fan-stable triangle) from the edge test, where
    # such a core holds no triangle of a first-pass core.
    rough = np.abs(feat[t1] - feat[t2]).max(axis=1) > jump
    edge_unstable = np.zeros(m, dtype=bool)
    edge_unstable[t1[rough]] = True
    edge_unstable[t2[rough]] = True
    label = np.full(m, -1, dtype=np.int64)
    next_id = 0
    for unstable in (edge_unstable | _rough_fans(triangles, regions, feat, jump), edge_unstable):
        link = ~rough & ~unstable[t1] & ~unstable[t2]
        core = components(m, t1[link], t2[link])
        n_core = int(core.max()) + 1
        ok = (np.bincount(core[~unstable & active], minlength=n_core) >= min_triangles)
        taken = np.zeros(n_core, dtype=bool)
        taken[core[label >= 0]] = True
        ok &= ~taken
        new = ~unstable & active & ok[core] & (label < 0)
        label[new] = next_id + core[new]
        next_id += n_core
    core_max = next_id

    # A region with no core (all rough, or tiny) keeps itself whole.
    has_core = np.zeros(regions.max() + 1, dtype=bool)
    has_core[regions[label >= 0]] = True
    whole = ~has_core[regions] | ~active
    label = np.where(whole, core_max + regions, label)

    # 4. Junction rows join the closest-curvature neighbouring core.
    label = grow_unassigned(label, t1, t2, feat)
    label = np.where(label < 0, core_max + regions, label)  # unreachable: keep region

    label = _merge_similar(label, t1, t2, feat, jump)

    # 5. Borders as minimum cuts. Then no teeth: a triangle joins the region it shares
    # most border with when that shortens the border. Only triangles that gain more than
    # every moving neighbour move in one sweep (an independent set), so the border length
    # falls strictly and a sawtooth row cannot swap back and forth.
    label = graph_cut(label, t1, t2, length, feat, jump)
    for _ in range(_SMOOTH_SWEEPS):
        best, share = _edge_share(label, t1, t2, length, m)
        same = label[t1] == label[t2]
        own = np.bincount(np.concatenate([t1[same], t2[same]]),
                          np.concatenate([length[same], length[same]]), minlength=m)
        gain = np.where(best >= 0, share - own, 0.0)
        move = gain > 1e-9 * perimeter
        if not move.any():
            break
        # Ties broken by index: compare (gain, index) pairs across each edge.
        rank = np.argsort(np.argsort(np.lexsort((np.arange(m), gain)), kind="stable"))
        beaten = np.zeros(m, dtype=bool)
        both = move[t1] & move[t2]
        lo = np.where(rank[t1] < rank[t2], t1, t2)
        beaten[lo[both]] = True
        move &= ~beaten
        label = np.where(move, best, label)

    # 6. Connected pieces, small ones merged; inactive triangles keep their regions.
    label = merge_small(label, t1, t2, length, min_triangles)
    return _relabel_consecutive(np.where(active, label, m + regions))
