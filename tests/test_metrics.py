"""Deviation figures: true projections both ways, area weighting, the max, and the
closest-point queries behind them."""

import numpy as np
import pytest

from meshcad_vtk.core.spline.bspline import BSplineSurface
from meshcad_vtk.core.topology.geometry import TriangleMesh, closest_point_on_triangles
from meshcad_vtk.core.fitting.metrics import deviation, lattice, subtriangle_rule


def plane_patch(z=0.0, size=1.0):
    t = np.array([0.0, 0.0, 1.0, 1.0])
    c = np.array([[[0, 0, z], [0, size, z]], [[size, 0, z], [size, size, z]]], dtype=float)
    return BSplineSurface(c, (t, t.copy()), (1, 1))


def grid(n=11, size=1.0, fn=lambda x, y: 0 * x):
    g = np.linspace(0, size, n)
    x, y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), fn(x.ravel(), y.ravel())])
    idx = np.arange(n * n).reshape(n, n)
    tri = np.concatenate([np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
                          np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3)])
    return pts, tri


def test_rules_cover_the_triangle():
    for n in (1, 2, 5):
        r = subtriangle_rule(n)
        assert len(r) == n * n
        np.testing.assert_allclose(r.sum(1), 1)
        # The midpoint rule integrates linear functions exactly: the mean is the centroid.
        np.testing.assert_allclose(r.mean(0), 1 / 3)
        assert len(lattice(n)) == (n + 1) * (n + 2) // 2


def test_identical_surfaces_have_zero_deviation():
    pts, tri = grid()
    d = deviation(plane_patch(), pts, tri)
    assert d.mrms < 1e-12 and d.max_dist < 1e-12 and d.mean_dist < 1e-12


def test_offset_surface_deviates_by_the_offset_everywhere():
    pts, tri = grid()
    d = deviation(plane_patch(z=0.01), pts, tri)
    for v in (d.mrms, d.mean_dist, d.max_dist, d.rms_to_mesh, d.rms_to_surface):
        assert v == pytest.approx(0.01, rel=1e-9)
    assert d.relative["mrms"] == pytest.approx(0.01 / d.diagonal)
    np.testing.assert_allclose(d.point_deviation, 0.01, rtol=1e-9)


def test_a_shrunken_surface_shows_up_on_the_mesh_side():
    # The fit covers only half of the face: from the surface side all is well, from the
    # mesh side the uncovered half is far off. MRMS takes the larger side.
    pts, tri = grid()
    half = plane_patch(size=0.5)
    d = deviation(half, pts, tri)
    assert d.rms_to_mesh < 1e-12
    assert d.rms_to_surface > 0.1
    assert d.mrms == d.rms_to_surface
    # The farthest mesh point, (1, 1), is sqrt(2)/2 from the half patch's corner.
    assert d.max_dist == pytest.approx(np.sqrt(0.5), rel=1e-6)


def test_rms_is_an_area_integral():
    # A step: half the face at 0.01 above the plane, a one-cell ramp in between. The RMS
    # is the area integral, close to 0.01 / sqrt(2); the vertex mean would be the same only
    # by accident of a uniform mesh, so also check the grading of a non-uniform one.
    pts, tri = grid(21)
    pts[:, 2] = 0.01 * (pts[:, 0] > 0.5)
    d = deviation(plane_patch(), pts, tri, samples=4)
    assert d.rms_to_surface == pytest.approx(0.01 / np.sqrt(2), rel=0.06)
    # Squeeze the x spacing towards x = 1 (more vertices on the raised half): the
    # area-weighted figure must not move.
    graded = pts.copy()
    graded[:, 0] = 1 - (1 - pts[:, 0]) ** 1.5
    graded[:, 2] = 0.01 * (graded[:, 0] > 0.5)
    d2 = deviation(plane_patch(), graded, tri, samples=4)
    raised = np.mean(graded[:, 2] > 0)
    assert raised > 0.6  # most vertices are raised ...
    assert d2.rms_to_surface == pytest.approx(0.01 / np.sqrt(2), rel=0.1)  # ... not most area


def test_closest_point_on_triangles_matches_brute_force():
    rng = np.random.default_rng(0)
    a, b, c = (rng.standard_normal((500, 3)) for _ in range(3))
    p = 2 * rng.standard_normal((500, 3))
    cl, bary = closest_point_on_triangles(p, a, b, c)
    np.testing.assert_allclose(bary.sum(1), 1, atol=1e-12)
    assert bary.min() >= -1e-12
    # Brute force over a dense barycentric lattice of each triangle.
    lat = lattice(60)
    cand = np.einsum("lk,qkc->qlc", lat, np.stack([a, b, c], 1))
    brute = np.linalg.norm(cand - p[:, None], axis=2).min(1)
    ours = np.linalg.norm(cl - p, axis=1)
    assert np.all(ours <= brute + 1e-12)
    assert np.all(brute - ours < 0.05 * np.linalg.norm(b - a, axis=1).max())


def test_triangle_mesh_closest_matches_exhaustive_search():
    pts, tri = grid(15, fn=lambda x, y: 0.2 * np.sin(3 * x) * np.cos(2 * y))
    mesh = TriangleMesh(pts, tri)
    q = np.random.default_rng(1).uniform(-0.3, 1.3, (300, 3))
    d, cl, t, bary = mesh.closest(q)
    a, b, c = (pts[tri[:, i]] for i in range(3))
    full = np.full(len(q), np.inf)
    for j in range(len(tri)):  # reference only: exhaustive over triangles
        cj, _ = closest_point_on_triangles(q, *(np.repeat(x[j:j + 1], len(q), 0) for x in (a, b, c)))
        full = np.minimum(full, np.linalg.norm(cj - q, axis=1))
    np.testing.assert_allclose(d, full, atol=1e-12)


def test_the_lattice_separates_the_fit_from_the_mesh_chords():
    """Nodes on a parabolic cylinder z = c x^2, its exact surface: the fit's error is
    nil everywhere (the nodes' distances, interpolated), the chordal one is the chords'
    sag, up to c h^2 / 4 at an x-edge's middle; the deviation's max is the lattice's."""
    from meshcad_vtk.core.fitting.metrics import lattice_deviation

    c, n = 0.3, 9
    t = np.array([0.0, 0, 0, 1, 1, 1])
    ctrl = np.zeros((3, 2, 3))
    for i, (x, z) in enumerate([(0, 0), (0.5, 0), (1, c)]):
        ctrl[i, :, 0], ctrl[i, :, 2] = x, z
    ctrl[:, 1, 1] = 1.0
    surf = BSplineSurface(ctrl, (t, np.array([0.0, 0, 1, 1])), (2, 1))
    pts, tri = grid(n, fn=lambda x, y: c * x * x)
    uv = pts[:, :2].copy()
    d = deviation(surf, pts, tri, uv=uv, lattice_order=4)
    np.testing.assert_allclose(d.point_deviation, 0, atol=1e-12)
    grid4 = lattice_deviation(surf, pts, tri, uv, d.point_deviation, 4)
    assert np.abs(grid4.fit).max() < 1e-12
    h = 1.0 / (n - 1)
    sag = c * h * h / 4
    assert grid4.chordal.max() <= sag * (1 + 1e-9)
    assert grid4.chordal.max() >= sag / np.sqrt(1 + (2 * c) ** 2)
    assert d.max_dist == grid4.chordal.max()
    # The samples lie on the surface.
    np.testing.assert_allclose(grid4.points[:, 2], c * grid4.points[:, 0] ** 2, atol=1e-12)


def test_faces_are_dealt_largest_first_to_the_least_loaded():
    from itertools import product

    from meshcad_vtk.core.model import deal

    rng = np.random.default_rng(1)
    for _ in range(30):
        sizes = rng.integers(1, 100, rng.integers(1, 9))
        for pieces in (1, 2, 3):
            parts = deal(sizes, pieces)
            assert sorted(i for p in parts for i in p) == list(range(len(sizes)))
            worst = max(sizes[p].sum() if p else 0 for p in parts)
            # Graham's bound against the best split (brute force).
            best = min(max(np.bincount(a, sizes, minlength=pieces))
                       for a in product(range(pieces), repeat=len(sizes)))
            assert worst <= 4 / 3 * best + 1e-9
    # Every n-th face would give piece 0 both large faces.
    assert deal([100, 1, 90, 1], 2) == [[0], [1, 2, 3]]


def test_lattice_samples_without_distances_are_the_same_points():
    """distances=False (the B-rep's reference measures) gives the very samples, and
    zero deviations, without the projections and the closest-point search."""
    from meshcad_vtk.core.fitting.metrics import lattice_deviation

    pts, tri = grid(7, fn=lambda x, y: 0.2 * x * y)
    surf = plane_patch(z=0.01)
    uv = pts[:, :2].copy()
    node = np.full(len(pts), 0.01)
    full = lattice_deviation(surf, pts, tri, uv, node, 3)
    bare = lattice_deviation(surf, pts, tri, uv, node, 3, distances=False)
    np.testing.assert_array_equal(bare.points, full.points)
    np.testing.assert_array_equal(bare.uv, full.uv)
    assert not bare.chordal.any() and not bare.fit.any() and full.chordal.min() > 0
