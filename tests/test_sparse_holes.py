"""A hole meshed the way most analysts mesh it: 7 segments around, one element deep.

Its wall is where Walton's points must do the work (method.md, "Faces with holes, sparse
faces"), and two things used to throw them off: the jet normals' neighbourhood wrapped
round to the far side of the hole (a height function over the tangent plane folds
there), and every border node turned by 51 degrees, so each passed for a corner and its
normal was tipped along the axis.
"""

import numpy as np

from helpers import tube_mesh
from meshcad_vtk.core.edges import border_tangents, edge_chains
from meshcad_vtk.core.model import face_points
from meshcad_vtk.core.options import FitOptions
from meshcad_vtk.core.topology import normals
from meshcad_vtk.core.topology.boundary import boundary_surface
from meshcad_vtk.core.topology.faces import build_faces

SEGMENTS = 7


def _hole_wall():
    """The tube's faces as its CAD has them (given, not segmented: the exact cylinder is a
    degenerate case for the tagless segmentation, whose rounding differs between LAPACK
    builds), and the hole's wall."""
    mesh = tube_mesh(nt=SEGMENTS, nr=1, nz=1, r=(1.0, 2.0), h=1.0)
    b = boundary_surface(mesh)
    c = b.points[b.triangles]
    r = np.hypot(c[..., 0], c[..., 1])
    labels = np.where((r < 1.5).all(axis=1), 0, np.where((r > 1.5).all(axis=1), 1,
                                                       np.where(c[:, 0, 2] > 0.5, 2, 3)))
    names = {0: "hole", 1: "outside", 2: "top", 3: "bottom"}
    faces = build_faces(b, labels, names)
    wall = next(f for f in faces if f.name == "hole")
    return faces, wall


def _radial(points):
    r = np.zeros_like(points)
    r[:, :2] = points[:, :2]
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def test_jet_normals_of_a_sparse_hole_stay_radial():
    _, wall = _hole_wall()
    exact = _radial(wall.points)
    jet = normals.quadric_normals(wall.points, wall.triangles)
    err = np.degrees(np.arccos(np.clip(np.abs(np.sum(jet * exact, axis=1)), 0, 1)))
    # Every neighbour of a node, the far side of the hole included (the old rule), and
    # every jet solved however ill-determined (the old solve):
    saved = normals.NORMAL_COS, normals.SLOPE_LEAK, normals.JET_VIF
    try:
        normals.NORMAL_COS, normals.SLOPE_LEAK, normals.JET_VIF = -2.0, 1.0, np.inf
        wide = normals.quadric_normals(wall.points, wall.triangles)
    finally:
        normals.NORMAL_COS, normals.SLOPE_LEAK, normals.JET_VIF = saved
    err_wide = np.degrees(np.arccos(np.clip(np.abs(np.sum(wide * exact, axis=1)), 0, 1)))
    # By symmetry the exact answer is radial; the folded neighbourhood tips it (measured
    # 1e-6 and 28.5 degrees).
    assert err.max() < 0.1
    assert err_wide.max() > 10.0


def test_walton_points_on_a_sparse_hole_lie_on_the_cylinder():
    faces, wall = _hole_wall()
    chains = edge_chains(faces)
    tangents = border_tangents(wall, chains)
    n = len(wall.points)
    # One tangent pair per border edge, along the circles.
    assert len(tangents[0]) == 2 * SEGMENTS
    assert np.abs(tangents[1][..., 2]).max() < 1e-9
    opts = FitOptions()
    given, _ = face_points(wall, opts, tangents=tangents)
    estimated, _ = face_points(wall, opts)
    flat = wall.points[wall.triangles].mean(axis=1)

    def off(p):
        return np.abs(np.hypot(p[:, 0], p[:, 1]) - 1.0)

    # The flat centroids sag by the chordal error (0.087 of the radius); the patches on the
    # edge curves' tangents close most of it (0.003), the corner-tipped ones fell back to
    # the flat points.
    assert off(given[n:]).max() < 0.1 * off(flat).max()
    assert off(estimated[n:]).max() > 2.0 * off(given[n:]).max()
