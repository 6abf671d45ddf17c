"""Vectorised point-to-triangle geometry: closest points, barycentric coordinates, and
distances from points to a triangle mesh."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def closest_point_on_triangles(p, a, b, c):
    """Closest point of each triangle ``(a, b, c)`` to ``p`` (Ericson, RTCD 5.1.5).

    Parameters
    ----------
    p, a, b, c : (q, 3) float

    Returns
    -------
    closest : (q, 3) float
    bary : (q, 3) float
        Barycentric coordinates of ``closest`` with respect to (a, b, c).
    """
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    with np.errstate(divide="ignore", invalid="ignore"):
        v_ab = d1 / (d1 - d3)
        w_ac = d2 / (d2 - d6)
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        den = va + vb + vc
        den = np.where(np.abs(den) > 0, den, 1.0)
        v_in, w_in = vb / den, vc / den
        # The Voronoi regions in Ericson's order (the first that holds wins): vertex a, b,
        # c, edge ab, ac, bc, else the inside; np.select, not masked writes (15 % faster).
        regions = [(d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6),
                   (vc <= 0) & (d1 >= 0) & (d3 <= 0), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
                   (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)]
        bary = np.stack([
            np.select(regions, [1.0, 0.0, 0.0, 1 - v_ab, 1 - w_ac, 0 * w_bc], 1 - v_in - w_in),
            np.select(regions, [0.0, 1.0, 0.0, v_ab, 0 * w_ac, 1 - w_bc], v_in),
            np.select(regions, [0.0, 0.0, 1.0, 0 * v_ab, w_ac, w_bc], w_in)], axis=1)
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    closest = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return closest, bary


class TriangleMesh:
    """A triangle mesh ready for closest-point queries.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    """

    def __init__(self, points, triangles):
        self.points = np.asarray(points, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        corners = self.points[self.triangles]  # (m, 3, 3)
        self._centroids = corners.mean(1)
        # Largest distance from a centroid to its corners bounds the candidate search.
        self._radius = np.linalg.norm(corners - self._centroids[:, None], axis=2).max(1)
        self._tree = cKDTree(self._centroids)
        self._corners = [np.ascontiguousarray(corners[:, i]) for i in range(3)]

    def closest(self, query, *, k=None):
        """Closest points on the mesh.

        Parameters
        ----------
        query : (q, 3) float
        k : int, optional
            Candidate triangles per query (default 16), nearest centroids first. A
            candidate is tried only where it can beat the best so far (its centroid's
            distance minus its own radius is below it), so most queries try 2 to 4 of
            them. Queries the k candidates cannot settle (the k-th centroid is nearer
            than the best plus the largest radius) are searched again with four times
            more, so the answer is exact whatever ``k``.

        Returns
        -------
        distance : (q,) float
        closest : (q, 3) float
        triangle : (q,) int
        bary : (q, 3) float
        """
        query = np.asarray(query, dtype=float)
        m = len(self.triangles)
        k = min(k or 16, m)
        best_d = np.full(len(query), np.inf)
        best_c = np.zeros((len(query), 3))
        best_t = np.zeros(len(query), dtype=np.int64)
        best_b = np.zeros((len(query), 3))
        todo = np.arange(len(query))
        while len(todo):
            dc, idx = self._tree.query(query[todo], k=k)
            dc = dc.reshape(len(todo), -1)
            idx = idx.reshape(len(todo), -1)
            for j in range(idx.shape[1]):  # loop over candidate ranks (k of them)
                live = np.flatnonzero(dc[:, j] - self._radius[idx[:, j]] < best_d[todo])
                if not len(live):
                    continue
                t = idx[live, j]
                q = query[todo[live]]
                a, b, c = (x[t] for x in self._corners)
                cl, ba = closest_point_on_triangles(q, a, b, c)
                d = np.linalg.norm(cl - q, axis=1)
                better = d < best_d[todo[live]]
                sel = todo[live[better]]
                best_d[sel], best_c[sel], best_t[sel], best_b[sel] = d[better], cl[better], t[better], ba[better]
            if k >= m:
                break
            # Any triangle not yet seen has its centroid beyond the k-th one; it can be
            # closer only if that centroid distance minus its radius beats the best.
            unsure = best_d[todo] > dc[:, -1] - self._radius.max()
            todo = todo[unsure]
            k = min(4 * k, m)
        return best_d, best_c, best_t, best_b


def unwrap_periodic(tri_uv, periodic_u, periodic_v=False):
    """Triangle corner parameters (m, 3, 2) with u (and v) unwrapped across a periodic
    seam, so each triangle's corners lie within half a period of its first corner."""
    if not (periodic_u or periodic_v):
        return tri_uv
    tri_uv = tri_uv.copy()
    for axis, flag in ((0, periodic_u), (1, periodic_v)):
        if flag:
            ref = tri_uv[:, :1, axis]
            tri_uv[:, :, axis] = ref + (np.mod(tri_uv[:, :, axis] - ref + 0.5, 1.0) - 0.5)
    return tri_uv


def unit_rows(v):
    """Rows scaled to unit length; zero rows stay zero (no warning, no NaN)."""
    v = np.asarray(v, dtype=np.float64)
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def star_centre(points, triangles):
    """The area-weighted centroid of a closed triangulated surface, and how well the
    surface is star-shaped about it: the least cosine, over the triangles, between a
    triangle's outward normal and the ray from the centre to its centroid.

    A closed genus-0 surface with that cosine above 0 is met once by every ray from the
    centre (the radial projection onto a sphere is then a local homeomorphism of degree
    1, so a bijection): its spherical angles are a one-to-one parametrization.

    Returns
    -------
    centre : (3,) float
    least_cos : float
        In [-1, 1]; above 0 when star-shaped.
    """
    corners = points[triangles]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    mid = corners.mean(axis=1)
    centre = area @ mid / max(area.sum(), 1e-300)
    ray = unit_rows(mid - centre)
    normal = unit_rows(cross)
    cos = np.einsum("ij,ij->i", ray, normal)
    # Normals may run inward (orientation is the caller's): the sign of the majority.
    sign = 1.0 if np.sum(area * cos) >= 0 else -1.0
    return centre, float((sign * cos).min()) if len(cos) else -1.0


def euler_characteristic(triangles):
    """V - E + F of a triangulation: 2 for a closed topological sphere, 0 for a torus."""
    triangles = np.asarray(triangles)
    if len(triangles) == 0:
        return 0
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                triangles[:, [2, 0]]]), axis=1).astype(np.int64)
    n_edges = len(np.unique(e[:, 0] * (int(e.max()) + 1) + e[:, 1]))
    return len(np.unique(triangles)) - n_edges + len(triangles)


def torus_frame(points, triangles):
    """The core circle of a closed surface shaped like a torus, and how well the surface
    is met by the rays from it: the least cosine, over the triangles, between a
    triangle's outward normal and the ray from the nearest core-circle point (in its
    meridian half-plane) to its centroid.

    The core circle lies in the plane through the area-weighted centroid across the
    direction of least spread (the axis), at the area-weighted mean distance from the
    axis. A closed genus-1 surface with the cosine above 0 is transverse to those rays,
    which fibre space around the circle: its angle about the axis and its angle about
    the circle then parametrize it one-to-one (as for :func:`star_centre`).

    Returns
    -------
    frame : dict
        ``centre``, ``axis``, ``e1``, ``e2`` (an orthonormal frame, axis last) and
        ``radius`` (the core circle's).
    least_cos : float
    """
    corners = points[triangles]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    mid = corners.mean(axis=1)
    w = area / max(area.sum(), 1e-300)
    centre = w @ mid
    d = (mid - centre) * np.sqrt(w)[:, None]
    _, vec = np.linalg.eigh(d.T @ d)
    axis, e1 = vec[:, 0], vec[:, 1]
    q = mid - centre
    radial = q - np.outer(q @ axis, axis)
    rho = np.linalg.norm(radial, axis=1)
    radius = float(w @ rho)
    frame = {"centre": centre, "axis": axis, "e1": e1, "e2": np.cross(axis, e1),
             "radius": radius}
    return frame, core_ray_cosine(mid, cross, area, centre, radial, radius)


def core_ray_cosine(mid, cross, area, centre, radial, radius):
    """The least cosine, over triangles (centroids ``mid``, normals ``cross``, ``area``),
    between a triangle's normal and the ray to its centroid from the nearest point of the
    core circle (``centre``, ``radius``; ``radial``: each centroid's offset across the
    axis), the normals' sense taken by the area-weighted majority (an inner wall faces its
    core). Above 0: the rays meet the surface once."""
    core = centre + unit_rows(radial) * radius
    cos = np.einsum("ij,ij->i", unit_rows(mid - core), unit_rows(cross))
    sign = 1.0 if np.sum(area * cos) >= 0 else -1.0
    return float((sign * cos).min()) if len(cos) else -1.0
