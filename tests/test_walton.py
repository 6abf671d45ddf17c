"""Walton point insertion: the properties method.md says must hold.

Measured with this code (recorded here, asserted with margin below):

- Two equilateral triangles on the unit sphere, vertices at polar angle 0.2351 rad (edge
  ~0.406 rad, 23.3 deg), exact normals: centroid 1.332e-4 off the sphere against 2.75e-2
  for the flat centroid (method.md: 1.3e-4 vs 2.75e-2). Normals across the shared edge
  agree to ~3e-8 deg (finite differences); with the pairing swapped they kink by up to
  0.144 deg at the edge midpoint (method.md reports 0.19 for its configuration).
- Exact normals, one shrinking triangle: centroid error slope 4.0 on the sphere and on
  the cylinder (flat: 2.0).
- Normals from :func:`vertex_normals`, lat-long sphere band and cylinder grids (n = 4..64):
  triangles without a border node: slope 3.0 (sphere), 4.0 (cylinder); all triangles:
  slope 2.0, because one-sided normals at the border nodes are only first-order accurate
  (the border triangles' error is then about 0.6 of the flat error on the sphere band).
  Icosphere (closed, irregular valence) levels 1-5: max error slope 1.8-1.9, mean 2.3-2.7,
  with the error ~30x below the flat centroid's (3.8e-5 vs 1.1e-3 at level 4).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshcad_vtk.core.insertion import walton as W
from meshcad_vtk.core.topology.normals import vertex_normals
from meshcad_vtk.errors import InputError
from helpers import (border_nodes, cylinder_error, cylinder_surface, grid, icosphere, radial_error,
                     slope, sph, sphere_surface)


# ---------------------------------------------------------------------------------------
# fixtures built in code




def two_sphere_triangles(s):
    """Equilateral triangle around the pole at polar angle s, and its mirror image."""
    P = sph(np.full(3, s), np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3]))
    plane = np.cross(P[0], P[1])
    plane /= np.linalg.norm(plane)
    P3 = P[2] - 2 * np.dot(P[2], plane) * plane  # on the sphere, across edge P0P1
    pts = np.vstack([P, P3])
    return pts, np.array([[0, 1, 2], [1, 0, 3]])














def patch_normal(patches, tri, bary, along, into, *, swap=False, h=1e-5):
    """Unit patch normal from finite differences: central along an edge, one-sided into."""
    def ev(b):
        return W.evaluate_patches(patches, b, _swap_pairing=swap)[tri]

    b = np.atleast_2d(bary)
    t1 = (ev(b + h * along) - ev(b - h * along)) / (2 * h)
    t2 = (-3 * ev(b) + 4 * ev(b + h * into) - ev(b + 2 * h * into)) / (2 * h)
    n = np.cross(t1, t2)
    return n / np.linalg.norm(n, axis=1)[:, None]


def angle_deg(a, b):
    """Angle between unit vectors up to orientation, accurate for tiny angles."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.abs(np.sum(a * b, -1))))




# ---------------------------------------------------------------------------------------
# edge cubics and normals


def test_edge_cubic_leaves_each_end_perpendicular_to_its_normal():
    rng = np.random.default_rng(1)
    e = 200
    P0, P3 = rng.normal(size=(e, 3)), rng.normal(size=(e, 3))
    N0, N3 = rng.normal(size=(e, 3)), rng.normal(size=(e, 3))
    N0 /= np.linalg.norm(N0, axis=1)[:, None]
    N3 /= np.linalg.norm(N3, axis=1)[:, None]
    for T0, T3 in [(None, None), tuple(rng.normal(size=(2, e, 3)))]:
        if T0 is not None:
            T0 /= np.linalg.norm(T0, axis=1)[:, None]
            T3 /= np.linalg.norm(T3, axis=1)[:, None]
        V0, V1, V2, V3 = W.edge_cubics(P0, P3, N0, N3, T0, T3)
        assert np.array_equal(V0, P0) and np.array_equal(V3, P3)
        assert np.abs(np.sum(N0 * (V1 - P0), 1)).max() < 1e-12
        assert np.abs(np.sum(N3 * (P3 - V2), 1)).max() < 1e-12


def test_edge_cubic_with_orthogonal_tangents_is_the_hermite_third():
    # N.T = 0 at both ends -> rho = sigma = 0 -> V1 = P0 + d T0 / 3 (method.md borders).
    P0, P3 = np.array([[0.0, 0, 0]]), np.array([[2.0, 0, 0]])
    T0, T3 = np.array([[1.0, 1, 0]]) / 2**0.5, np.array([[1.0, -1, 0]]) / 2**0.5
    N = np.array([[0.0, 0, 1]])
    V0, V1, V2, V3 = W.edge_cubics(P0, P3, N, N, T0, T3)
    np.testing.assert_allclose(V1, P0 + 2 * T0 / 3, atol=1e-15)
    np.testing.assert_allclose(V2, P3 - 2 * T3 / 3, atol=1e-15)


def test_edge_cubic_is_the_same_curve_both_ways():
    rng = np.random.default_rng(2)
    P0, P3, N0, N3 = rng.normal(size=(4, 50, 3))
    fwd = W.edge_cubics(P0, P3, N0, N3)
    bwd = W.edge_cubics(P3, P0, N3, N0)
    for a, b in zip(fwd, bwd[::-1]):
        np.testing.assert_allclose(a, b, atol=1e-13)


def test_vertex_normals_angle_weighted_on_a_cube_corner():
    # Corner of a cube: three unit squares split into 6 triangles. The corner node sees
    # angles pi/4 + pi/4 per square: equal weights, normal (1, 1, 1)/sqrt(3).
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1], [1, 0, 1]], float)
    tri = np.array([[0, 2, 1], [0, 3, 2], [0, 4, 3], [0, 5, 4], [0, 1, 6], [0, 6, 5]])
    n = vertex_normals(pts, tri)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(n[0], -np.ones(3) / 3**0.5, atol=1e-15)  # outward is -(1,1,1)


def test_vertex_normals_exact_on_a_regular_sphere_node():
    # A node surrounded by a regular fan on the sphere: the normal is the radius.
    ring = sph(np.full(6, 0.3), np.arange(6) * np.pi / 3)
    pts = np.vstack([[0, 0, 1.0], ring])
    tri = np.array([[0, 1 + i, 1 + (i + 1) % 6] for i in range(6)])
    n = vertex_normals(pts, tri)
    np.testing.assert_allclose(n[0], [0, 0, 1], atol=1e-15)


# ---------------------------------------------------------------------------------------
# one patch


def test_patch_interpolates_nodes_with_tangent_plane_normal_to_given_normals():
    rng = np.random.default_rng(3)
    pts = np.array([[0, 0, 0], [1, 0, 0.1], [0.2, 0.9, -0.1]])
    nrm = np.array([[0, 0, 1.0], [0.2, 0.1, 1.0], [-0.1, 0.3, 1.0]]) + 0.05 * rng.normal(size=(3, 3))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    tri = np.array([[0, 1, 2]])
    patches = W.patch_control_points(pts, tri, nrm, boundary_tangents="none")
    corners = W.evaluate_patches(patches, np.eye(3))[0]
    np.testing.assert_array_equal(corners, pts)  # exactly, despite the 0/0 blends
    h = 1e-5
    for c in range(3):
        for other in ((c + 1) % 3, (c + 2) % 3):
            b0 = np.eye(3)[c]
            d = np.eye(3)[other] - b0  # along the edge, into the triangle
            f = W.evaluate_patches(patches, np.stack([b0, b0 + h * d, b0 + 2 * h * d]))[0]
            tangent = (-3 * f[0] + 4 * f[1] - f[2]) / (2 * h)
            cos = abs(tangent @ nrm[c]) / np.linalg.norm(tangent)
            assert cos < 1e-8, (c, other, cos)


def test_flat_triangle_with_flat_normals_stays_flat_and_linear():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0.3, 0.8, 0]], float)
    nrm = np.tile([0, 0, 1.0], (3, 1))
    patches = W.patch_control_points(pts, [[0, 1, 2]], nrm, boundary_tangents="none")
    rng = np.random.default_rng(4)
    b = rng.dirichlet(np.ones(3), size=50)
    x = W.evaluate_patches(patches, b)[0]
    np.testing.assert_allclose(x, b @ pts, atol=1e-14)  # linear precision


def test_degenerate_triangles_fall_back_to_the_flat_point_without_nan():
    pts = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 1]], float)
    tri = np.array([[0, 1, 2], [0, 0, 3], [0, 1, 3], [1, 4, 3]])  # collinear, repeated, fine
    nrm = np.tile([0, 0, 1.0], (5, 1))
    nrm[4] = 0.0  # a zero normal makes its triangle flat too
    patches = W.patch_control_points(pts, tri, nrm, boundary_tangents="none")
    np.testing.assert_array_equal(patches.flat, [True, True, False, True])
    c = W.walton_points(pts, tri, normals=nrm, level="centroid", boundary_tangents="none")
    assert np.all(np.isfinite(c))
    np.testing.assert_allclose(c[[0, 1, 3]], pts[tri[[0, 1, 3]]].mean(axis=1), atol=1e-15)
    q = W.walton_points(pts, tri, normals=nrm, level=4, boundary_tangents="none")
    assert np.all(np.isfinite(q))


# ---------------------------------------------------------------------------------------
# two patches on a sphere: continuity and the pairing


S_METHOD = np.arccos(1 - 2.75e-2)  # flat centroid 2.75e-2 off the sphere, as in method.md


def test_shared_edge_same_position_and_tangent_plane_and_swap_kinks():
    pts, tri = two_sphere_triangles(S_METHOD)
    patches = W.patch_control_points(pts, tri, pts, boundary_tangents="none")
    t = np.linspace(0.05, 0.95, 19)
    bA = np.stack([1 - t, t, 0 * t], 1)  # edge P0 -> P1 in triangle (0, 1, 2)
    bB = np.stack([t, 1 - t, 0 * t], 1)  # the same points in triangle (1, 0, 3)
    xA = W.evaluate_patches(patches, bA)[0]
    xB = W.evaluate_patches(patches, bB)[1]
    np.testing.assert_allclose(xA, xB, atol=1e-15)
    into = np.array([-0.5, -0.5, 1.0])
    kinks = {}
    for swap in (False, True):
        nA = patch_normal(patches, 0, bA, np.array([-1.0, 1, 0]), into, swap=swap)
        nB = patch_normal(patches, 1, bB, np.array([1.0, -1, 0]), into, swap=swap)
        kinks[swap] = angle_deg(nA, nB).max()
    assert kinks[False] < 1e-4  # measured ~3e-8 deg (finite-difference noise)
    assert kinks[True] > 0.05  # measured 0.144 deg: the swapped pairing is not G1
    # At the centroid both pairings agree, so centroid insertion alone cannot tell.
    c = np.full((1, 3), 1 / 3)
    np.testing.assert_allclose(W.evaluate_patches(patches, c),
                               W.evaluate_patches(patches, c, _swap_pairing=True), atol=1e-15)


def test_centroid_much_closer_to_sphere_than_flat_centroid():
    pts, tri = two_sphere_triangles(S_METHOD)
    c = W.walton_points(pts, tri, normals=pts, boundary_tangents="none")
    patch_err = radial_error(c)
    flat_err = radial_error(pts[tri].mean(axis=1))
    np.testing.assert_allclose(flat_err, 2.75e-2, rtol=1e-12)
    # method.md's own figure for this configuration (two triangles on the unit sphere,
    # exact normals): a deterministic value, not a bound, so it is pinned (2%) to catch a
    # change of pairing or border handling. Theory gives only its order, h^4 against the
    # flat centroid's h^2 (test_exact_normals_converge_at_least_cubically).
    np.testing.assert_allclose(patch_err, 1.33e-4, rtol=0.02)
    assert np.all(patch_err < flat_err / 50)


def test_patch_normals_follow_the_sphere_inside():
    pts, tri = two_sphere_triangles(S_METHOD)
    patches = W.patch_control_points(pts, tri, pts, boundary_tangents="none")
    rng = np.random.default_rng(5)
    b = rng.dirichlet(np.ones(3), size=20)
    x = W.evaluate_patches(patches, b)
    assert radial_error(x).max() < 3e-4  # vs up to 2.75e-2 flat


# ---------------------------------------------------------------------------------------
# convergence


def shrinking_triangle_errors(surface, err, point, hs):
    """Centroid error of one near-equilateral triangle of size h around `point` (u, v)."""
    out_patch, out_flat = [], []
    ang = np.array([0.1, 2.2, 4.3])  # not symmetric on purpose
    for h in hs:
        u = point[0] + h * np.cos(ang)
        v = point[1] + h * np.sin(ang)
        pts, nrm = surface(u, v)
        c = W.walton_points(pts, [[0, 1, 2]], normals=nrm, boundary_tangents="none")
        out_patch.append(err(c)[0])
        out_flat.append(err(pts.mean(axis=0, keepdims=True))[0])
    return np.array(out_patch), np.array(out_flat)


@pytest.mark.parametrize("surface, err", [(sphere_surface, radial_error),
                                          (cylinder_surface, cylinder_error)])
def test_exact_normals_converge_at_least_cubically(surface, err):
    hs = 0.4 / 2.0 ** np.arange(5)
    patch, flat = shrinking_triangle_errors(surface, err, (0.9, 0.3), hs)
    # Theory (method.md): about h^4 with exact normals; measured 4.0. The bar is 3, the
    # order the method.md properties demand ("h^3 or faster"), so that the test states
    # the property rather than this machine's figure.
    assert slope(hs, patch) >= 3.0
    assert 1.8 < slope(hs, flat) < 2.2
    assert np.all(patch < flat / 20)




@pytest.mark.parametrize("surface, err, box, min_slope", [
    (sphere_surface, radial_error, (0.6, 1.4, 0.0, 1.6), 2.7),  # measured 3.0
    (cylinder_surface, cylinder_error, (0.0, 1.5, 0.0, 1.5), 3.5),  # measured 4.0
])
def test_estimated_normals_convergence_on_grids(surface, err, box, min_slope):
    hs, inner_err, all_err, flat_err = [], [], [], []
    for n in (4, 8, 16, 32):
        pts, tri, _ = grid(n, n, box, surface)
        c = W.walton_points(pts, tri)  # vertex_normals, estimated border tangents
        inner = ~border_nodes(tri, len(pts))[tri].any(axis=1)
        e = err(c)
        hs.append(np.linalg.norm(pts[tri[:, 0]] - pts[tri[:, 1]], axis=1).mean())
        inner_err.append(e[inner].max())
        all_err.append(e.max())
        flat_err.append(err(pts[tri].mean(axis=1)).max())
    assert slope(hs, inner_err) >= min_slope
    # Border nodes have one-sided normals (first order): all triangles converge as h^2.
    assert slope(hs, all_err) >= 1.8  # measured 2.0
    assert np.all(np.array(all_err) < np.array(flat_err))


def test_estimated_normals_on_an_icosphere():
    hs, errs, flat = [], [], []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        c = W.walton_points(v, f)
        hs.append(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean())
        errs.append(radial_error(c).max())
        flat.append(radial_error(v[f].mean(axis=1)).max())
    # Irregular valence limits vertex_normals to first order: slope ~1.9 (recorded), but
    # the patch centroids are ~30x closer than the flat ones.
    assert slope(hs, errs) >= 1.6
    assert np.all(np.array(errs) < np.array(flat) / 10)


# ---------------------------------------------------------------------------------------
# lattice insertion


def unique_edges(tri):
    return np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), 1), axis=0)


def test_lattice_counts_unique_edge_points_and_closer_than_flat():
    v, f = icosphere(2)
    edges = unique_edges(f)
    for k in (2, 3, 4, 5):
        q = W.walton_points(v, f, normals=v, level=k)
        n_inner = (k - 1) * (k - 2) // 2
        assert q.shape == (len(edges) * (k - 1) + len(f) * n_inner, 3)
        # No point twice: all distinct by a fair fraction of the lattice spacing.
        d, _ = cKDTree(q).query(q, k=2)
        assert d[:, 1].min() > 0.2 / k
        # The flat lattice, in the same order: edges first, then triangle interiors.
        t = np.arange(1, k) / k
        flat = [(v[edges[:, 0], None] * (1 - t)[None, :, None]
                 + v[edges[:, 1], None] * t[None, :, None]).reshape(-1, 3)]
        if n_inner:
            bary = np.array([(i, j, k - i - j) for i in range(1, k - 1)
                             for j in range(1, k - i)], float) / k
            flat.append(np.einsum("qc,mcd->mqd", bary, v[f]).reshape(-1, 3))
        flat = np.concatenate(flat)
        assert np.linalg.norm(q - flat, axis=1).max() < 0.05  # same lattice, bent
        assert radial_error(q).max() < radial_error(flat).max() / 50


def test_lattice_edge_points_lie_on_both_patches():
    pts, tri = two_sphere_triangles(0.3)
    k = 4
    q = W.walton_points(pts, tri, normals=pts, level=k, boundary_tangents="none")
    patches = W.patch_control_points(pts, tri, pts, boundary_tangents="none")
    edges = unique_edges(tri)
    row = {tuple(e): i for i, e in enumerate(edges)}
    shared = row[(0, 1)]
    t = np.arange(1, k) / k
    on_edge = q[shared * (k - 1):(shared + 1) * (k - 1)]  # from node 0 towards node 1
    xa = W.evaluate_patches(patches, np.stack([1 - t, t, 0 * t], 1))[0]
    xb = W.evaluate_patches(patches, np.stack([t, 1 - t, 0 * t], 1))[1]
    np.testing.assert_allclose(on_edge, xa, atol=1e-15)
    np.testing.assert_allclose(on_edge, xb, atol=1e-15)
    assert len(q) == len(edges) * (k - 1) + 2 * 3


# ---------------------------------------------------------------------------------------
# face borders


def split_band(n=8, rows_a=4):
    """A lat-long band cut along a latitude into two faces sharing that chain."""
    pts, tri, nrm = grid(n, n, (0.6, 1.4, 0.0, 1.6), sphere_surface)
    row = np.repeat(np.arange(n + 1), n + 1)  # theta index of each node
    in_a = (row[tri] <= rows_a).all(axis=1)
    return pts, tri[in_a], tri[~in_a], np.flatnonzero(row == rows_a)


def test_two_faces_build_the_same_curve_on_their_shared_chain():
    pts, tri_a, tri_b, chain = split_band()
    k = 3
    pa = W.walton_points(pts, tri_a, level=k)
    pb = W.walton_points(pts, tri_b, level=k)

    def chain_edge_points(tri, q):
        edges = unique_edges(tri)
        on = np.isin(edges, chain).all(axis=1)
        idx = np.flatnonzero(on)
        return q[(idx[:, None] * (k - 1) + np.arange(k - 1)).ravel()]

    ea, eb = chain_edge_points(tri_a, pa), chain_edge_points(tri_b, pb)
    assert len(ea) == len(eb) == 2 * (len(chain) - 1)
    np.testing.assert_allclose(ea, eb, atol=1e-14)
    # Without the border treatment each face bends the chain its own way.
    na = chain_edge_points(tri_a, W.walton_points(pts, tri_a, level=k, boundary_tangents="none"))
    nb = chain_edge_points(tri_b, W.walton_points(pts, tri_b, level=k, boundary_tangents="none"))
    assert np.abs(na - nb).max() > 1e-5
    # The shared curve is also far closer to the latitude circle: measured 4.8e-5 against
    # 2.1e-3 with each face's one-sided normals.
    assert radial_error(ea).max() < 1e-4
    assert radial_error(ea).max() < radial_error(na).max() / 10


def test_border_normals_are_orthogonal_to_border_tangents_and_given_tangents_win():
    pts, tri_a, _, chain = split_band()
    # Exact tangents of the latitude circle (direction of increasing phi) on the chain.
    phi = np.arctan2(pts[chain, 1], pts[chain, 0])
    tang = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], 1)
    given = {(int(chain[i]), int(chain[i + 1])): (tang[i], tang[i + 1]) for i in range(len(chain) - 1)}
    patches = W.patch_control_points(pts, tri_a, None, boundary_tangents=given)
    # The node normals used at chain nodes are orthogonal to the given tangent.
    checked = 0
    for c in range(3):
        node = tri_a[:, c]
        on = np.isin(node, chain)
        t_at = tang[np.searchsorted(chain, node[on])]
        checked += on.sum()
        assert np.abs(np.sum(patches.normals[on, c] * t_at, 1)).max(initial=0.0) < 1e-14
    assert checked >= len(chain)
    # The chain edges are then the Hermite cubics of the given tangents (rho = sigma = 0):
    # checked through the quartic point next to each node: Q1 = P0 + d T0 / 4.
    e0 = W._EDGE_NET[0]
    for c_tri in range(len(tri_a)):
        a, b = tri_a[c_tri, 0], tri_a[c_tri, 1]
        if a in chain and b in chain:
            d = np.linalg.norm(pts[b] - pts[a])
            ta = tang[np.searchsorted(chain, a)] * np.sign((pts[b] - pts[a]) @ tang[np.searchsorted(chain, a)])
            np.testing.assert_allclose(patches.net[c_tri, e0[1]], pts[a] + d * ta / 4, atol=1e-14)


def test_tuple_tangents_equal_dict_tangents():
    pts, tri_a, _, chain = split_band()
    phi = np.arctan2(pts[chain, 1], pts[chain, 0])
    tang = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], 1)
    edges = np.stack([chain[:-1], chain[1:]], 1)
    pair = np.stack([tang[:-1], tang[1:]], 1)
    d = {(int(a), int(b)): (ta, tb) for (a, b), (ta, tb) in zip(edges, pair)}
    # Reversed edges with reversed tangent order give the same result too.
    rev = (edges[:, ::-1], -pair[:, ::-1])
    q1 = W.walton_points(pts, tri_a, level=3, boundary_tangents=d)
    q2 = W.walton_points(pts, tri_a, level=3, boundary_tangents=(edges, pair))
    q3 = W.walton_points(pts, tri_a, level=3, boundary_tangents=rev)
    np.testing.assert_allclose(q1, q2, atol=0)
    np.testing.assert_allclose(q1, q3, atol=1e-15)


# ---------------------------------------------------------------------------------------
# insert_points and validation


def test_insert_points_methods_and_counts():
    v, f = icosphere(1)
    n, m = len(v), len(f)
    n_edges = 3 * m // 2
    allp, ins = W.insert_points(v, f)
    assert allp.shape == (n + m, 3) and ins.sum() == m and not ins[:n].any()
    np.testing.assert_array_equal(allp[:n], v)
    allp, ins = W.insert_points(v, f, method="walton", level=3, normals=v)
    assert len(allp) == n + 2 * n_edges + m
    allp, ins = W.insert_points(v, f, method="loop")
    assert allp.shape == (n + n_edges, 3) and ins.sum() == n_edges
    assert radial_error(allp[:n]).min() > 1e-3  # Loop moved the nodes off the sphere
    allp, ins = W.insert_points(v, f, method="none")
    np.testing.assert_array_equal(allp, v)
    assert not ins.any()


def test_inputs_are_validated():
    v, f = icosphere(0)
    with pytest.raises(InputError, match="walton, loop, none"):
        W.insert_points(v, f, method="butterfly")
    with pytest.raises(InputError, match=r"\(n, 3\)"):
        W.walton_points(v[:, :2], f)
    with pytest.raises(InputError, match="contain"):
        W.walton_points(v, f + 1)
    with pytest.raises(InputError, match="shape"):
        W.walton_points(v, f, normals=v[:5])
    with pytest.raises(InputError, match="level"):
        W.walton_points(v, f, level=1)
    with pytest.raises(InputError, match="level"):
        W.walton_points(v, f, level="edges")
    with pytest.raises(InputError, match="boundary_tangents"):
        W.walton_points(v, f, boundary_tangents="guess")
    with pytest.raises(InputError, match="bary"):
        W.evaluate_patches(W.patch_control_points(v, f, v), [[0.5, 0.6, 0.1]])
    bad = v.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        W.walton_points(bad, f)
    assert W.walton_points(v, np.zeros((0, 3), int)).shape == (0, 3)
