"""The exact deformed CAD faces of a case, sampled densely (``truth.npz``).

The part is built again in a fresh gmsh model (no mesh constraints) and its faces are
meshed finely with curvature refinement, all in one model so that neighbouring faces
share their border nodes (the triangulation of a body is closed). The nodes lie on the
CAD faces; phi maps them onto the exact deformed faces. Two errors are recorded:

* chord: per triangle, the distance from the deformed triangle's centroid to phi of the
  foot point of the undeformed centroid on its CAD face (how far the samples' facets sit
  from the exact deformed face: the truth's own error floor);
* volume: the deformed volume of each body by the divergence theorem on the closed
  deformed triangulation, with the same sum on the undeformed triangulation checked
  against OCC's exact volume (``volume_check``: the relative error of the method on this
  triangulation; phi is smooth, so the deformed sum errs by about as much).

File layout (``truth.npz``): ``points`` (n, 3) float32 deformed, ``triangles`` (m, 3)
int32 oriented outward for solids, ``triangle_face`` (m,) int32 the CAD face tag,
``face_tags``, ``face_body`` (body index of each face), ``chord_max``, ``chord_rms``
(per face, mm), ``body_volume`` (exact deformed volume per body, NaN for a shell),
``body_volume_cad`` (undeformed, OCC), ``volume_check`` (relative), ``diagonal`` (of the
deformed part), ``body_faces`` (CAD face count per body).
"""

from __future__ import annotations

import gmsh
import numpy as np

__all__ = ["fine_faces", "orient_outward", "divergence_volume", "write_truth",
           "read_truth"]

#: Ray directions for the inside/outside vote (generic: no axis, no diagonal).
_RAYS = np.array([[0.5377, 0.8319, 0.1365], [-0.2741, 0.3117, 0.9098],
                  [0.7712, -0.5236, 0.3621]])


def fine_faces(bodies, phi, *, size_max, curvature_points):
    """Mesh every face of the current model finely; map by phi.

    Parameters
    ----------
    bodies : list of dict
        ``faces`` (surface tags) and ``volume`` per body.
    phi : callable
        (n, 3) -> (n, 3), the deformation map.
    size_max : float
        Largest triangle size, mm.
    curvature_points : int
        Triangles per 2 pi of curvature.

    Returns
    -------
    dict
        ``reference`` (n, 3) undeformed nodes, ``points`` deformed, ``triangles``,
        ``triangle_face``, ``face_tags``, ``chord_max``, ``chord_rms`` (arrays over
        face_tags).
    """
    for key, value in [
        ("Mesh.MeshSizeMin", size_max / 50), ("Mesh.MeshSizeMax", size_max),
        ("Mesh.MeshSizeFromCurvature", curvature_points),
        ("Mesh.MinimumCirclePoints", curvature_points), ("Mesh.MinimumCurvePoints", 3),
        ("Mesh.MeshSizeFromPoints", 0), ("Mesh.Algorithm", 6), ("Mesh.RandomSeed", 1),
        ("General.NumThreads", 1), ("Mesh.RecombineAll", 0),
    ]:
        gmsh.option.setNumber(key, value)
    gmsh.model.mesh.generate(2)
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    order = np.argsort(node_tags)
    node_tags, coords = node_tags[order], coords.reshape(-1, 3)[order]
    faces = [s for b in bodies for s in b["faces"]]
    points = phi(coords)
    tris, tri_face, chord_max, chord_rms = [], [], [], []
    for s in faces:
        types, _, conn = gmsh.model.mesh.getElements(2, s)
        if [int(t) for t in types] != [2]:
            raise RuntimeError(f"truth: face {s} has element types {list(types)}")
        t = np.searchsorted(node_tags, conn[0]).reshape(-1, 3)
        # phi of the foot of each undeformed centroid on the CAD face is a point of the
        # exact deformed face next to the deformed centroid.
        foot = np.asarray(gmsh.model.getClosestPoint(2, s, coords[t].mean(1).ravel())[0])
        chord = np.linalg.norm(points[t].mean(1) - phi(foot.reshape(-1, 3)), axis=1)
        tris.append(t)
        tri_face.append(np.full(len(t), s))
        chord_max.append(float(chord.max()))
        chord_rms.append(float(np.sqrt(np.mean(chord ** 2))))
    tris = np.concatenate(tris)
    used, inv = np.unique(tris, return_inverse=True)
    return dict(reference=coords[used], points=points[used], triangles=inv.reshape(-1, 3),
                triangle_face=np.concatenate(tri_face), face_tags=np.array(faces),
                chord_max=np.array(chord_max), chord_rms=np.array(chord_rms))


def _ray_hits(origin, direction, corners):
    """Number of triangles a ray crosses (Moller-Trumbore over all triangles at once)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    e1, e2 = b - a, c - a
    pv = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-14 * np.abs(e1).max() ** 2
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = origin - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = qv @ direction * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    return int(np.count_nonzero(ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)))


def orient_outward(points, triangles, triangle_face, faces, *, offset):
    """Flip whole faces of a closed body so that its triangles face outward.

    Each face's largest triangle gets a point just off its centroid along its normal;
    rays from there cross the body's surface an odd number of times when the normal
    points inward (three rays vote).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    triangle_face : (m,) int
    faces : sequence of int
        The body's face tags.
    offset : float
        How far off the surface the test point goes (well below the wall thickness).

    Returns
    -------
    (m, 3) int
        ``triangles`` with the body's inward faces reversed.
    """
    triangles = triangles.copy()
    in_body = np.isin(triangle_face, faces)
    corners = points[triangles[in_body]]
    for s in faces:
        sel = np.flatnonzero(triangle_face == s)
        c = points[triangles[sel]]
        n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        k = int(np.argmax(np.linalg.norm(n, axis=1)))
        q = c[k].mean(0) + offset * n[k] / np.linalg.norm(n[k])
        inside = sum(_ray_hits(q, d / np.linalg.norm(d), corners) % 2 for d in _RAYS)
        if inside >= 2:
            triangles[sel] = triangles[sel][:, ::-1]
    return triangles


def divergence_volume(points, triangles):
    """Volume enclosed by outward triangles: sum of a . (b x c) / 6."""
    c = points[triangles]
    return float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum() / 6.0)


def write_truth(path, truth):
    """Write the truth dict as a compressed .npz (points as float32: 6e-8 relative)."""
    data = {k: np.asarray(v) for k, v in truth.items() if k != "reference"}
    data["points"] = data["points"].astype(np.float32)
    data["triangles"] = data["triangles"].astype(np.int32)
    data["triangle_face"] = data["triangle_face"].astype(np.int32)
    np.savez_compressed(path, **data)


def read_truth(path):
    """Read ``truth.npz``: a dict of arrays (points as float64)."""
    with np.load(path) as z:
        out = {k: z[k] for k in z.files}
    out["points"] = out["points"].astype(np.float64)
    out["triangles"] = out["triangles"].astype(np.int64)
    out["diagonal"] = float(out["diagonal"])
    return out
