"""Deviation figures between a fitted surface and a triangulated face (paper sec. IV).

Distances are true projections, not nearest samples: onto the B-spline by point
inversion, onto the mesh by closest point on its triangles. Root-mean-square figures are
area-weighted integrals (eq. 41-43), taken both ways and combined into MRMS; the maximum
(two-sided Hausdorff) is reported beside them, since engineers sign off on that one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from .. import _checks
from ..topology.geometry import TriangleMesh, unwrap_periodic


@dataclass
class Deviation:
    """How far a surface S is from a face: from its FE nodes (the fit's error), and from
    its facets both ways (which includes the mesh's own chordal error).

    The FE nodes (and quadratic mid-side nodes) lie on the true surface; the facets
    between them do not. So the node figures measure the fit, and the facet figures
    the fit plus the mesh's chordal error (method.md, "Faces with holes, sparse faces").

    Attributes
    ----------
    mean_dist : float
        Larger of the two area-weighted mean distances to the facets (chordal).
    mrms : float
        max(d_RMS(S', S), d_RMS(S, S')) against the facets (eq. 43; chordal).
    max_dist : float
        Two-sided Hausdorff distance to the facets, the largest of
        :func:`lattice_deviation`'s samples (chordal): the figure a view of those
        samples shows as its range.
    rms_to_surface, rms_to_mesh : float
        The two one-sided RMS figures.
    diagonal : float
        Bounding-box diagonal of the face, the scale of the relative figures.
    point_deviation : (n,) float
        Distance of each mesh vertex to the surface.
    fit_mean_dist, fit_mrms, fit_max_dist : float
        The nodes' distances to the surface: area-weighted (each node by a third of its
        triangles' area) mean and RMS, and the max.
    volume_change : float
        The signed volume between the facets and the surface, positive where the surface
        lies outside (on the side of the facets' normals).
    lattice : LatticeSamples or None
        The samples the max was taken over, kept for the sampled view (which shows
        them: :meth:`~meshcad_vtk.core.model.Model.sampled`).
    """

    mean_dist: float
    mrms: float
    max_dist: float
    rms_to_surface: float
    rms_to_mesh: float
    diagonal: float
    point_deviation: np.ndarray
    fit_mean_dist: float = 0.0
    fit_mrms: float = 0.0
    fit_max_dist: float = 0.0
    volume_change: float = 0.0
    lattice: object = None

    @property
    def relative(self):
        """The figures divided by the bounding-box diagonal."""
        d = self.diagonal if self.diagonal > 0 else 1.0
        return {"mean_dist": self.mean_dist / d, "mrms": self.mrms / d, "max_dist": self.max_dist / d,
                "fit_max_dist": self.fit_max_dist / d}

    def as_dict(self):
        out = {"fit_mean_dist": self.fit_mean_dist, "fit_mrms": self.fit_mrms,
               "fit_max_dist": self.fit_max_dist,
               "chordal_mean_dist": self.mean_dist, "chordal_mrms": self.mrms,
               "chordal_max_dist": self.max_dist,
               "rms_to_surface": self.rms_to_surface, "rms_to_mesh": self.rms_to_mesh,
               "diagonal": self.diagonal}
        out.update({k + "_rel": v for k, v in self.relative.items()})
        return out


def node_figures(point_deviation, points, triangles):
    """Area-weighted mean and RMS, and the max, of the nodes' distances (the lumped
    weight of a node is a third of the area of its triangles)."""
    corners = points[triangles]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1)
    w = np.bincount(triangles.ravel(), np.repeat(area / 3.0, 3), minlength=len(points))
    tot = max(float(w.sum()), 1e-300)
    d = np.asarray(point_deviation, dtype=float)
    return (float(np.sum(w * d) / tot), float(np.sqrt(np.sum(w * d * d) / tot)),
            float(d.max()) if len(d) else 0.0)


def subtriangle_rule(n):
    """Midpoint rule on a uniform ``n x n`` split of the reference triangle.

    Returns
    -------
    bary : (n*n, 3) float
        Barycentric centroids of the n^2 sub-triangles (equal weights 1/n^2).
    """
    pts = []
    for i in range(n):
        for j in range(n - i):
            pts.append(((i + 1 / 3) / n, (j + 1 / 3) / n))
            if i + j < n - 1:
                pts.append(((i + 2 / 3) / n, (j + 2 / 3) / n))
    a = np.array(pts)
    return np.column_stack([1 - a.sum(1), a[:, 0], a[:, 1]])


def lattice(n):
    """Barycentric lattice of order ``n`` (vertices and edges included): (q, 3)."""
    pts = [(i / n, j / n) for i in range(n + 1) for j in range(n + 1 - i)]
    a = np.array(pts)
    return np.column_stack([1 - a.sum(1), a[:, 0], a[:, 1]])


def pole_triangles(tri_uv, periodic_u):
    """Triangles whose corners go once around a periodic u (their wrapped steps in u add
    up to a whole turn): they contain a pole of a sphere base, and no (u, v) triangle
    is their image, so (u, v) cannot be interpolated over them. (m,) bool."""
    if not periodic_u:
        return np.zeros(len(tri_uv), dtype=bool)
    du = np.diff(tri_uv[:, [0, 1, 2, 0], 0], axis=1)
    du -= np.round(du)
    return np.abs(np.round(du.sum(axis=1))) >= 1


def view_split(m):
    """Default lattice order for a face of m triangles: 4, fewer on faces denser than
    2500 triangles (about 40,000 sub-triangles a face, at least 1). Both the deviation's
    max and the sampled view use it, so the two agree."""
    return int(np.clip(np.floor(np.sqrt(40000.0 / max(m, 1))), 1, 4))


@dataclass
class LatticeSamples:
    """A face's surface sampled on the order-n lattice of every facet (:func:`lattice`).

    Attributes
    ----------
    uv : (t * q, 2) float
        The lattice points mapped to (u, v) through the facets' corner parameters.
    points : (t * q, 3) float
        The samples on the surface: ``S(uv)``, or on a closed face (and inside a pole's
        facets) the facet's lattice point projected onto the surface.
    chordal : (t * q,) float
        At each sample the larger of the surface's distance to the facets and the
        facet lattice point's distance to the surface: the fit's error plus the mesh's
        chordal error.
    fit : (t * q,) float
        The FE nodes' distances to the surface, interpolated over the facet linearly. The
        nodes lie on the true surface, so this is the fit's own error; its max is the
        nodes' max, since the facets' corners are lattice points.
    order : int
        The lattice's order n.
    """

    uv: np.ndarray
    points: np.ndarray
    chordal: np.ndarray
    fit: np.ndarray
    order: int = 1


def _feet(surface, points, uv, pole):
    """Foot points of facet points on the surface, by Newton from their facets' (u, v);
    inside a pole's facets (``pole``, (q,) bool) from the nearest samples of a parameter
    grid instead, since no (u, v) triangle is their image."""
    foot = np.empty_like(points)
    _, _, foot[~pole] = surface.project(points[~pole], u0=uv[~pole, 0], v0=uv[~pole, 1],
                                        iterations=20)
    if pole.any():
        _, _, foot[pole] = surface.project(points[pole])
    return foot


def lattice_deviation(surface, points, triangles, uv, node_distance, n, *, closed=False,
                      distances=True):
    """:class:`LatticeSamples` of a fitted face at lattice order n (vectorised).

    ``uv`` (n, 2) are the nodes' parameters on the surface and ``node_distance`` (n,)
    their distances to it. ``closed`` (a face with no border, on a sphere or torus
    base): the (u, v) triangles near a pole are no image of the facets, so every sample
    is the projection of its facet point, which tiles the surface with no crack.
    ``distances=False``: the samples only, the deviations zero (the projections and the
    closest-point search are the cost; the B-rep's reference measures need none).
    """
    lat = lattice(n)
    periodic_u, periodic_v = (bool(x) for x in surface.periodic)
    tuv = unwrap_periodic(uv[triangles], periodic_u, periodic_v)
    q_uv = np.einsum("rk,mkc->mrc", lat, tuv).reshape(-1, 2)
    flat = np.einsum("rk,mkc->mrc", lat, points[triangles]).reshape(-1, 3)
    pole = np.repeat(pole_triangles(tuv, periodic_u), len(lat))
    # Foot points where a sample is one (closed faces, poles) or a distance needs them.
    need = np.ones(len(flat), dtype=bool) if (closed or distances) else pole
    foot = np.zeros_like(flat)
    foot[need] = _feet(surface, flat[need], q_uv[need], pole[need])
    if closed:
        samples = foot
    else:
        samples = surface.evaluate(q_uv[:, 0], q_uv[:, 1])
        samples[pole] = foot[pole]
    if not distances:
        zero = np.zeros(len(flat))
        return LatticeSamples(uv=q_uv, points=samples, chordal=zero, fit=zero.copy(),
                              order=int(n))
    chordal = np.linalg.norm(flat - foot, axis=1)
    if not closed:
        to_mesh, *_ = TriangleMesh(points, triangles).closest(samples)
        chordal = np.maximum(chordal, to_mesh)
    fit = np.einsum("rk,mk->mr", lat, np.asarray(node_distance, float)[triangles]).ravel()
    return LatticeSamples(uv=q_uv, points=samples, chordal=chordal, fit=fit, order=int(n))


def surface_distance(surface, points, *, uv=None):
    """Distance of each point to the surface by point inversion. (n,) float."""
    points = np.asarray(points, dtype=float)
    if uv is None:
        _, _, closest = surface.project(points)
    else:
        _, _, closest = surface.project(points, u0=uv[:, 0], v0=uv[:, 1], iterations=20)
    return np.linalg.norm(points - closest, axis=1)


def deviation(surface, points, triangles, *, uv=None, samples=3, diagonal=None,
              lattice_order=None, closed=False):
    """Two-sided deviation between ``surface`` and the triangulated face.

    Parameters
    ----------
    surface : BSplineSurface
    points : (n, 3) float
        The face's mesh vertices (or a dense triangulation of an exact surface).
    triangles : (m, 3) int
    uv : (n, 2) float, optional
        Parameters of ``points`` on the surface (foot points). They define the trimmed
        part of the surface that belongs to the face: the mesh triangles mapped to (u, v).
        Default: found by projection.
    samples : int
        Each triangle is split ``samples x samples`` for the area integrals.
    diagonal : float, optional
        Scale for the relative figures; default the points' bounding-box diagonal.
    lattice_order : int, optional
        Order of the lattice the max is taken over (:func:`lattice_deviation`); default
        :func:`view_split`, the sampled view's, so the view's range is this max.
    closed : bool
        The face has no border (see :func:`lattice_deviation`).

    Returns
    -------
    Deviation
    """
    points = _checks.points(points)
    triangles = _checks.triangles(triangles, len(points))
    if len(triangles) == 0:
        raise InputError("triangles must not be empty: a deviation needs the face's mesh.")
    if samples < 1:
        raise InputError(f"samples must be >= 1, got {samples}.")
    if diagonal is None:
        diagonal = float(np.linalg.norm(points.max(0) - points.min(0)))
    if uv is None:
        u, v, _ = surface.project(points)
        uv = np.column_stack([u, v])
    periodic_u, periodic_v = (bool(x) for x in surface.periodic)
    rule = subtriangle_rule(samples)
    corners = points[triangles]  # (m, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)

    # Mesh -> surface: quadrature on the mesh triangles, plus the vertices for the max.
    q = np.einsum("rk,mkc->mrc", rule, corners).reshape(-1, 3)
    tuv = unwrap_periodic(uv[triangles], periodic_u, periodic_v)
    around = pole_triangles(tuv, periodic_u)
    pole = np.repeat(around, len(rule))
    q_uv = np.einsum("rk,mkc->mrc", rule, tuv).reshape(-1, 2)
    foot = _feet(surface, q, q_uv, pole)
    d_q = np.linalg.norm(q - foot, axis=1)
    w_q = np.repeat(area / len(rule), len(rule))
    # The volume between the facets and the surface, outward positive: what the fit adds
    # to (a convex round) or takes from (a hole's wall) the mesh's volume.
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    volume_change = float(np.sum(w_q * np.einsum("qi,qi->q", foot - q,
                                                 np.repeat(normal, len(rule), axis=0))))
    d_v = surface_distance(surface, points, uv=uv)
    tot = max(w_q.sum(), 1e-300)
    rms_to_surface = float(np.sqrt(np.sum(w_q * d_q ** 2) / tot))
    mean_to_surface = float(np.sum(w_q * d_q) / tot)

    # Surface -> mesh: the trimmed surface sampled over the mesh's image in (u, v),
    # weighted by the surface's own area element |Su x Sv| du dv.
    keep = ~around
    s_uv = np.einsum("rk,mkc->mrc", rule, tuv[keep]).reshape(-1, 2)
    s_pts, su, sv = surface.derivatives(s_uv[:, 0], s_uv[:, 1], order=1)
    t = tuv[keep]
    duv_area = 0.5 * np.abs((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                            - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1]))
    w_s = np.repeat(duv_area / len(rule), len(rule)) * np.linalg.norm(np.cross(su, sv), axis=1)
    if pole.any():
        # The surface over a pole's triangles: their samples' foot points, by facet area.
        s_pts = np.concatenate([s_pts, foot[pole]])
        w_s = np.concatenate([w_s, w_q[pole]])
    mesh = TriangleMesh(points, triangles)
    d_s, *_ = mesh.closest(s_pts)
    tot_s = max(w_s.sum(), 1e-300)
    rms_to_mesh = float(np.sqrt(np.sum(w_s * d_s ** 2) / tot_s))
    mean_to_mesh = float(np.sum(w_s * d_s) / tot_s)

    fit_mean, fit_rms, fit_max = node_figures(d_v, points, triangles)
    # The max both ways over the lattice the sampled view shows (the vertices included).
    order = view_split(len(triangles)) if lattice_order is None else int(lattice_order)
    grid = lattice_deviation(surface, points, triangles, uv, d_v, order, closed=closed)
    return Deviation(
        mean_dist=max(mean_to_surface, mean_to_mesh),
        mrms=max(rms_to_surface, rms_to_mesh),
        max_dist=float(grid.chordal.max()),
        rms_to_surface=rms_to_surface,
        rms_to_mesh=rms_to_mesh,
        diagonal=float(diagonal),
        point_deviation=d_v,
        fit_mean_dist=fit_mean, fit_mrms=fit_rms, fit_max_dist=fit_max,
        volume_change=volume_change, lattice=grid,
    )
