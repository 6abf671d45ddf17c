"""Regions of a coarse mesh that are one curved face: merged when their nodes lie on one
cone, cylinder or sphere.

A hole of eight segments turns 45 degrees from facet to facet, more than any feature
angle that still separates a chamfer from its planes: region growing over the dihedral
angle cuts it into strips. Those strips are one face because their nodes (which lie on
the true surface) lie on one surface of revolution; a chamfer and its plane do not: the
plane's nodes are off every cylinder through the chamfer's. So adjacent regions merge
when the nodes of both fit one cone (a cylinder is the cone of zero angle) or one sphere
within :data:`MERGE_RESIDUAL` of their mean edge length, and do not fit one plane (two
coplanar regions are a plane's business, not this).

The threshold, relative to the element size: the chord of a circle cut in n segments
lies ``(1 - cos(pi/n)) / (2 sin(pi/n))`` of its length inside the circle (0.10 at n = 8,
0.14 at n = 6). Nodes on one cylinder fit it far closer than that (only the deformation
bends it); a crease leaves residuals of that order or more.
"""

from __future__ import annotations

import heapq

import numpy as np

from .geometry import unit_rows

__all__ = ["MERGE_RESIDUAL", "revolution_axis", "fit_revolution", "merge_curved_regions",
           "keep_real_junctions", "facet_frames", "primitive_residual"]

#: Largest RMS distance of a union's nodes to its cone or sphere, relative to the mean
#: edge length, for the union to be one face: half the chordal sagitta of an
#: eight-segment circle (module docstring).
MERGE_RESIDUAL = 0.05
#: Largest mean turn (degrees) across a border for its regions to be strips of one round
#: face: a circle in six segments turns 60 degrees, with a tenth for an irregular mesh.
#: Coarser turns are a polygon's corners (a box's nodes lie on a sphere too).
MAX_TURN = 66.0


def _frame(axis):
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 0.5:
        e1 = np.cross(axis, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _cone_residual(p, axis):
    """RMS radial residual of points p (n, 3) about the best axis line of direction
    ``axis`` whose radius varies linearly along it (a cone; a cylinder when constant).

    Algebraic fit in the frame (x, y across, z along): x^2 + y^2 = 2 a x + 2 b y + c0 +
    c1 z + c2 z^2, which is (x - a)^2 + (y - b)^2 = (r0 + k z)^2 expanded."""
    e1, e2 = _frame(axis)
    q = p - p.mean(0)
    x, y, z = q @ e1, q @ e2, q @ axis
    a = np.column_stack([2 * x, 2 * y, np.ones(len(p)), z, z * z])
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    ox, oy, c0, c1, c2 = sol
    rho2 = c0 + ox * ox + oy * oy + c1 * z + c2 * z * z
    if np.any(rho2 <= 0):
        return np.inf, None, None, 0.0
    rho = np.hypot(x - ox, y - oy)
    res = float(np.sqrt(np.mean((rho - np.sqrt(rho2)) ** 2)))
    return res, p.mean(0) + ox * e1 + oy * e2, axis, float(np.sqrt(rho2.mean()))


def _sphere_residual(p):
    """RMS residual of points p (n, 3) to their best sphere (Kasa's algebraic fit), its
    centre and radius."""
    c = p.mean(0)
    q = p - c
    a = np.column_stack([2 * q, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(a, np.einsum("ij,ij->i", q, q), rcond=None)
    r2 = sol[3] + sol[:3] @ sol[:3]
    if r2 <= 0:
        return np.inf, None, None, 0.0
    res = float(np.sqrt(np.mean((np.linalg.norm(q - sol[:3], axis=1) - np.sqrt(r2)) ** 2)))
    return res, c + sol[:3], None, float(np.sqrt(r2))


#: The facets' normal lines of a surface of revolution meet its axis (a sphere's: its
#: centre): each may turn out of its meridian plane (through the axis) by this sine, a
#: normal about 6 degrees off.
NORMAL_AIM = 0.1


def _aims(centres, normals, weights, point, axis, radius):
    """Whether the facets' normal lines meet the axis line (point, axis), or the centre
    ``point`` when ``axis`` is None, to within NORMAL_AIM (weighted mean): the sine of
    the angle by which each normal leaves the plane through its centroid and the axis (or
    its line through the centre). An angle, not the distance between the lines: a normal
    nearly parallel to the axis (the crown of a torus) meets it far away, so a small
    turn moves that distance by much."""
    d = centres - point
    if axis is None:
        off = np.linalg.norm(np.cross(unit_rows(d), normals), axis=1)
    else:
        t = np.cross(axis, d)  # across the meridian plane
        size = np.linalg.norm(t, axis=1)
        off = np.where(size > 1e-12 * max(float(radius), 1e-300),
                       np.abs(np.einsum("ij,ij->i", normals, t)) / np.maximum(size, 1e-300), 0.0)
    return float(weights @ off / max(weights.sum(), 1e-300)) <= NORMAL_AIM


def revolution_axis(centres, normals, weights=None):
    """The axis of the surface of revolution a region best belongs to, from its facets'
    normal lines: every normal of a surface of revolution meets its axis, so the normal
    lines (c_i, n_i) satisfy a . (c_i x n_i) + abar . n_i = 0 for the axis' Pluecker
    coordinates (a, abar) (Pottmann & Randrup 1998). Least squares with |a| = 1, abar
    eliminated: the least eigenvector of a 3 x 3 matrix.

    Returns
    -------
    point : (3,) float
        A point of the axis.
    direction : (3,) float
        Its unit direction.
    """
    w = np.ones(len(normals)) if weights is None else np.asarray(weights, dtype=float)
    m = np.cross(centres, normals)
    mm = (m * w[:, None]).T @ m
    mn = (m * w[:, None]).T @ normals
    nn = (normals * w[:, None]).T @ normals
    reduced = mm - mn @ np.linalg.pinv(nn) @ mn.T
    a = np.linalg.eigh(reduced)[1][:, 0]
    abar = -np.linalg.pinv(nn) @ mn.T @ a
    return np.cross(a, abar), a


def _meridian_residual(points, point, direction):
    """RMS distance of points to their best meridian, a circle (a sphere, a torus) or a
    line (a cylinder, a cone), in the (distance from the axis, height) plane; and the
    mean distance from the axis."""
    q = points - point
    z = q @ direction
    rho = np.linalg.norm(np.cross(q, direction), axis=1)
    pts = np.column_stack([rho, z])
    c = pts.mean(0)
    d = pts - c
    line = float(np.linalg.svd(d, compute_uv=False)[-1] / np.sqrt(len(pts)))
    a = np.column_stack([2 * d, np.ones(len(d))])
    sol, *_ = np.linalg.lstsq(a, np.einsum("ij,ij->i", d, d), rcond=None)
    r2 = sol[2] + sol[:2] @ sol[:2]
    circle = np.inf if r2 <= 0 else float(
        np.sqrt(np.mean((np.linalg.norm(d - sol[:2], axis=1) - np.sqrt(r2)) ** 2)))
    return min(line, circle), float(rho.mean())


#: Facet normals this far apart (degrees) face different ways: a coarse strip is planar,
#: its neighbour turns by at least the feature angle.
NORMAL_SPREAD = 10.0


def _directions(normals, axis, fan=True):
    """How many distinct directions (NORMAL_SPREAD apart) the normals face about axis:
    one per cluster (a coarse strip's facets face one way), plus, with ``fan``, the span
    covered inside the clusters in steps of NORMAL_SPREAD (a finely meshed cylinder's
    normals fan out with no gap at all, and face every way)."""
    e1, e2 = _frame(axis)
    ang = np.sort(np.arctan2(normals @ e2, normals @ e1))
    gaps = np.diff(np.append(ang, ang[0] + 2 * np.pi))
    step = np.radians(NORMAL_SPREAD)
    apart = gaps > step
    inside = int(gaps[~apart].sum() / step) if fan else 0
    return max(1, int(np.count_nonzero(apart)) + inside)


def _plane_residual(p):
    q = p - p.mean(0)
    return float(np.linalg.svd(q, compute_uv=False)[-1] / np.sqrt(len(p)))


def fit_revolution(points, centres, normals, weights=None, *, fan=True):
    """The RMS distance of points to their best surface of revolution with a straight or
    circular meridian (a cylinder, a cone, a sphere, a torus), and whether the region
    determines it: a circle passes through any three points, so the nodes of two planar
    strips (three rows) lie on some cylinder whatever they are; three facet directions
    (four rows) or more are needed.

    Parameters
    ----------
    points : (n, 3) float
        Nodes.
    centres, normals : (m, 3) float
        Facet centroids and unit normals of the region.
    weights : (m,) float, optional
        Facet areas.
    fan : bool, optional
        Count the directions a fine fan of normals faces within one cluster (default). Off,
        only the clusters count, so a finely meshed patch is never determined: how
        :func:`keep_real_junctions` was calibrated (its pieces are small fine patches, and
        a small patch fits some surface of revolution whatever it is).

    Returns
    -------
    (float, bool)
    """
    if len(points) < 6:
        return np.inf, False
    w = np.ones(len(normals)) if weights is None else np.asarray(weights, dtype=float)
    nn = (normals * w[:, None]).T @ normals
    m = (w @ normals) / max(w.sum(), 1e-300)
    cov = nn / max(w.sum(), 1e-300) - np.outer(m, m)
    # Axes to try: perpendicular to every normal (a cylinder), at one angle to them all
    # (a cone), and the one every normal line meets (any surface of revolution: a torus);
    # and a sphere. Each must also have the facets' normals aim at it: a few nodes of
    # planar faces meeting at corners can lie near some cone by chance, their normals do
    # not meet its axis.
    point, rev = revolution_axis(centres, normals, w)
    res, radius = _meridian_residual(points, point, rev)
    # With each: how many of its parameters the nodes fixed (the axis directions come from
    # the normals). The residual is scaled by sqrt(n / (n - p)), the unbiased estimate:
    # a handful of nodes lie on any surface with nearly as many parameters.
    candidates = [((res, point, rev, radius), 3)]
    for mat in (nn, cov):
        candidates.append((_cone_residual(points, np.linalg.eigh(mat)[1][:, 0]), 5))
    candidates.append((_sphere_residual(points), 4))
    n = len(points)
    best, best_axis = np.inf, None
    for (res, point, axis, radius), params in candidates:
        res = res * np.sqrt(n / max(n - params, 1))
        if res < best and point is not None and _aims(centres, normals, w, point, axis, radius):
            best, best_axis = res, axis
    if best_axis is None:  # a sphere, or nothing: directions about the first axis
        best_axis = np.linalg.eigh(nn)[1][:, 0]
    return best, _directions(normals, best_axis, fan) >= 3


def _members(regions):
    """The region ids (sorted) and each one's triangle indices."""
    order = np.argsort(regions, kind="stable")
    ids, starts = np.unique(regions[order], return_index=True)
    return ids, {int(i): order[s:e] for i, s, e in
                 zip(ids, starts, np.append(starts[1:], len(order)))}


def _finder(parent):
    """Union-find's root lookup on ``parent`` (id -> parent id), halving paths."""
    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    return find


def merge_curved_regions(points, triangles, regions, *, active=None, t1=None, t2=None,
                         residual=MERGE_RESIDUAL):
    """Merge adjacent regions whose nodes lie on one cone, cylinder or sphere (module
    docstring), greedily, the best-fitting pair first.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    regions : (m,) int
        Region per triangle (from dihedral growth).
    active : (m,) bool, optional
        Triangles whose regions may merge (tagged faces are left alone). Default all.
    t1, t2 : (e,) int, optional
        The two triangles of every manifold edge (the region graph's links).
    residual : float
        The threshold, relative to the mean edge length.

    Returns
    -------
    (m,) int64
        Region per triangle, merged regions sharing the smaller id.
    """
    regions = np.asarray(regions, dtype=np.int64)
    m = len(triangles)
    if active is None:
        active = np.ones(m, dtype=bool)
    corners = points[triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal = normal / np.maximum(2 * area[:, None], 1e-300)
    edge_len = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).mean(axis=1)
    centre = corners.mean(axis=1)
    if t1 is None:
        from .boundary import MeshEdges

        edges = MeshEdges(triangles, len(points))
        h1, h2 = edges.manifold_pairs()
        t1, t2 = edges.tri[h1], edges.tri[h2]
    # Region graph over the active triangles, with the mean turn across each border.
    a, b = regions[t1], regions[t2]
    link = (a != b) & active[t1] & active[t2]
    lo, hi = np.minimum(a[link], b[link]), np.maximum(a[link], b[link])
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normal[t1[link]], normal[t2[link]]),
                                        -1.0, 1.0)))
    pairs, inv = np.unique(np.column_stack([lo, hi]), axis=0, return_inverse=True)
    if len(pairs) == 0:
        return regions
    inv = np.asarray(inv).ravel()
    border = {(int(i), int(j)): (float(s), float(c)) for (i, j), s, c in
              zip(pairs, np.bincount(inv, turn), np.bincount(inv))}
    ids, members = _members(regions)
    parent = {int(i): int(i) for i in ids}
    find = _finder(parent)

    def fit(tri):
        nodes = points[np.unique(triangles[tri])]
        h = float(np.mean(edge_len[tri]))
        if h <= 0 or _plane_residual(nodes) <= residual * h:
            return np.inf, True  # coplanar: not a curved face's strips
        res, determined = fit_revolution(nodes, centre[tri], normal[tri], area[tri])
        return res / h, determined

    def score(i, j):
        total, count = border.get((i, j), (0.0, 0.0))
        if count == 0 or total / count > MAX_TURN:
            return np.inf
        tri = np.concatenate([members[i], members[j]])
        s, determined = fit(tri)
        if determined or s > residual:
            return s
        # Two strips (three rows of nodes) lie on some cylinder whatever they are: a third
        # neighbour must confirm it (a hole's next strip does; a chamfer's plane does not).
        best = np.inf
        for k in (neighbours[i] | neighbours[j]) - {i, j}:  # loop over a few neighbours
            s3, det3 = fit(np.concatenate([tri, members[k]]))
            if det3:
                best = min(best, max(s, s3))
        return best

    neighbours = {int(i): set() for i in ids}
    for i, j in pairs.tolist():
        neighbours[i].add(j)
        neighbours[j].add(i)
    heap = []
    for i, j in pairs.tolist():  # loop over region pairs (a few per region)
        s = score(i, j)
        if s <= residual:
            heapq.heappush(heap, (s, i, j))
    while heap:  # loop over merges (fewer than the regions)
        _, i, j = heapq.heappop(heap)
        if parent[i] != i or parent[j] != j:
            continue  # stale: one of them merged since; its new pairs were pushed then
        parent[j] = i  # i < j: the smaller id stays
        members[i] = np.concatenate([members[i], members.pop(j)])
        neighbours[i] = (neighbours[i] | neighbours.pop(j)) - {i, j}
        for k in neighbours[i]:
            neighbours[k].discard(j)
            neighbours[k].add(i)
            a_, b_ = min(i, k), max(i, k)
            # The merged region's border with k: both old borders.
            s1, c1 = border.pop((min(j, k), max(j, k)), (0.0, 0.0))
            s0, c0 = border.get((a_, b_), (0.0, 0.0))
            border[(a_, b_)] = (s0 + s1, c0 + c1)
            s = score(a_, b_)
            if s <= residual:
                heapq.heappush(heap, (s, a_, b_))
    root = np.array([find(int(i)) for i in ids])
    return root[np.searchsorted(ids, regions)]


def facet_frames(points, triangles):
    corners = points[triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal = normal / np.maximum(2 * area[:, None], 1e-300)
    edge_len = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).mean(axis=1)
    return corners.mean(axis=1), normal, area, edge_len


def primitive_residual(points, triangles, tri, frames, fan=True):
    """RMS distance of the nodes of triangles ``tri`` to their best plane or determined
    surface of revolution, over their mean edge length."""
    centre, normal, area, edge_len = frames
    nodes = points[np.unique(triangles[tri])]
    h = float(np.mean(edge_len[tri]))
    if h <= 0:
        return 0.0
    best = _plane_residual(nodes) / h
    res, determined = fit_revolution(nodes, centre[tri], normal[tri], area[tri], fan=fan)
    if determined:
        best = min(best, res / h)
    return best


#: A junction parts two simple surfaces: joined, their nodes fit a plane or a surface of
#: revolution at least JUNCTION_WORSE times worse than the worse piece alone, or
#: JUNCTION_BETTER times worse than the better (a clean plane beside a fillet cut a row
#: off). One smooth freeform surface cut in two fits about as badly joined as apart. Set
#: on the development seed's splits (30 borders of 12 parts: the spurious ones joined at
#: 1.0-1.45 and 1.5-6.7 times, the real ones at 1.5-100 and 8-1000), checked on the
#: held-out seed.
JUNCTION_WORSE = 2.0
JUNCTION_BETTER = 8.0


def keep_real_junctions(points, triangles, before, after, *, t1, t2, residual=MERGE_RESIDUAL):
    """Undo the cuts of a curvature split that part one smooth surface.

    A tangent junction is real where it parts two simple surfaces a CAD model is made of
    (a plane and the fillet, cylinder or torus beside it); a freeform face whose
    curvature varies has none. So two adjacent pieces of one region of ``before`` are
    joined again when joining them costs little in fit to a plane or a surface of
    revolution (the misfits are relative: a large deformed plane is no exact plane), or
    when together
    they are one (a noisy cut through a cylinder): see JUNCTION_WORSE and JUNCTION_BETTER.

    Parameters
    ----------
    before, after : (m,) int
        Regions before and after the split (``after`` refines ``before``).
    t1, t2 : (e,) int
        The two triangles of every manifold edge.

    Returns
    -------
    (m,) int64
        ``after`` with the spurious cuts joined (the smaller id kept).
    """
    after = np.asarray(after, dtype=np.int64)
    a, b = after[t1], after[t2]
    link = (a != b) & (before[t1] == before[t2])
    if not link.any():
        return after
    pairs = np.unique(np.column_stack([np.minimum(a[link], b[link]),
                                       np.maximum(a[link], b[link])]), axis=0)
    frames = facet_frames(points, triangles)
    ids, members = _members(after)
    simple = {}
    parent = {int(i): int(i) for i in ids}
    find = _finder(parent)

    for i, j in pairs.tolist():  # loop over the split's borders (a few)
        ri, rj = find(i), find(j)
        if ri == rj:
            continue
        for r in (ri, rj):
            if r not in simple:
                simple[r] = primitive_residual(points, triangles, members[r], frames, fan=False)
        union = np.concatenate([members[ri], members[rj]])
        r_union = primitive_residual(points, triangles, union, frames, fan=False)
        real = (r_union >= JUNCTION_WORSE * max(simple[ri], simple[rj])
                or r_union >= JUNCTION_BETTER * min(simple[ri], simple[rj]))
        if r_union <= residual or not real:
            keep, gone = min(ri, rj), max(ri, rj)
            parent[gone] = keep
            members[keep] = union
            members.pop(gone)
            simple[keep] = r_union
            simple.pop(gone, None)
    root = np.array([find(int(i)) for i in ids])
    return root[np.searchsorted(ids, after)]
