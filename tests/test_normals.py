"""Jet normals: second-order node normals make Walton insertion converge as h^4.

Measured with this code (asserted with margin below), centroid insertion, max error:

- lat-long sphere band and cylinder grids, n = 4..32, all triangles (border ones too):
  slope 3.9 (sphere) and 4.1 (cylinder) with jet normals, against 2.0 with the paper's
  angle-weighted normals and 2.0 for flat centroids;
- icosphere levels 2-4: slope 3.8 with jet normals (9.3e-5 -> 5.3e-7), 2.4 with
  angle-weighted normals (1.0e-3 -> 3.8e-5).
"""

import numpy as np
import pytest

from meshcad_vtk.core.insertion import walton as W
from meshcad_vtk.core.topology.normals import vertex_normals
from meshcad_vtk.core.topology.normals import quadric_normals
from helpers import (cylinder_error, cylinder_surface, grid, icosphere, radial_error, slope,
                     sphere_surface)


@pytest.mark.parametrize("surface, err, box", [
    (sphere_surface, radial_error, (0.6, 1.4, 0.0, 1.6)),
    (cylinder_surface, cylinder_error, (0.0, 1.5, 0.0, 1.5)),
])
def test_walton_with_jet_normals_converges_as_h4_border_included(surface, err, box):
    hs, jet, angle = [], [], []
    for n in (4, 8, 16, 32):
        pts, tri, _ = grid(n, n, box, surface)
        hs.append(np.linalg.norm(pts[tri[:, 0]] - pts[tri[:, 1]], axis=1).mean())
        jet.append(err(W.walton_points(pts, tri, normals=quadric_normals(pts, tri))).max())
        angle.append(err(W.walton_points(pts, tri)).max())
    assert slope(hs, jet) >= 3.5
    assert slope(hs, angle) < 2.5
    assert jet[-1] < angle[-1] / 50


def test_jet_normals_on_an_icosphere():
    hs, jet = [], []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        hs.append(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean())
        nrm = quadric_normals(v, f)
        # Against the exact normals of the unit sphere: second order.
        assert np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", nrm, v), -1, 1))).max() < 2.0
        jet.append(radial_error(W.walton_points(v, f, normals=nrm)).max())
    assert slope(hs, jet) >= 3.3


def test_jet_normals_keep_orientation_and_handle_tiny_faces():
    pts, tri, _ = grid(6, 6, (0.6, 1.4, 0.0, 1.6), sphere_surface)
    n0 = vertex_normals(pts, tri)
    nq = quadric_normals(pts, tri)
    assert np.all(np.einsum("ij,ij->i", n0, nq) > 0.9)
    np.testing.assert_allclose(np.linalg.norm(nq, axis=1), 1.0, atol=1e-12)
    # One triangle: too few neighbours for a jet, the angle-weighted normal stands.
    one = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(quadric_normals(one, [[0, 1, 2]]), [[0, 0, 1]] * 3, atol=1e-12)


@pytest.mark.parametrize("cols, amp", [(3, 1e-3), (6, 1e-3), (3, 1e-2)])
def test_jet_normals_of_a_strip_one_element_across(cols, amp):
    # Two rows of nodes (a face one element across, a hole one element deep) cannot carry
    # a quadric's terms across the rows; solved anyway, those nearly free terms tilted the
    # normals of this gently curved strip by 80 degrees or more (measured 79-87). The jet
    # now falls back to the angle-weighted normal there.
    h = 3.5

    def surface(x, y):
        z = amp * (x ** 2 + 0.5 * x * y - 0.3 * y ** 2 + 0.2 * y ** 3)
        g = amp * np.stack([-(2 * x + 0.5 * y), -(0.5 * x - 0.6 * y + 0.6 * y ** 2),
                            np.ones_like(x) / amp], 1)
        return np.stack([x, y, z], 1), g / np.linalg.norm(g, axis=1, keepdims=True)

    pts, tri, exact = grid(1, cols, (0.0, h, 0.0, h * cols), surface)

    def err(n):
        return np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", n, exact)), 0, 1)))

    jet, angle = err(quadric_normals(pts, tri)), err(vertex_normals(pts, tri))
    assert jet.max() <= angle.max() + 1e-9
    assert jet.max() < 10.0
