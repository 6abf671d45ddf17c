"""Loop subdivision: masks, counts, and the shrinkage the paper blames it for."""

from __future__ import annotations

import numpy as np
import pytest

from meshcad_vtk.core.insertion.subdivision import loop_matrix, loop_subdivide
from meshcad_vtk.errors import InputError


def plane_grid(n, rng=None):
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)
    if rng is not None:  # jitter interior nodes in the plane
        inner = (pts[:, 0] > 0) & (pts[:, 0] < 1) & (pts[:, 1] > 0) & (pts[:, 1] < 1)
        pts[inner, :2] += rng.uniform(-0.2, 0.2, size=(inner.sum(), 2)) / n
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return pts, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def octahedron():
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                  [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return v, f


def sphere(levels):
    """Octahedron refined by midpoints projected onto the unit sphere."""
    v, f = octahedron()
    for _ in range(levels):
        _, f, e = loop_matrix(len(v), f)
        v = np.vstack([v, 0.5 * (v[e[:, 0]] + v[e[:, 1]])])
        v /= np.linalg.norm(v, axis=1)[:, None]
    return v, f


def n_edges(f):
    return len(np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1), axis=0))


def signed_area_normals(p, f):
    return np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])


def test_counts_and_orientation():
    v, f = sphere(1)
    p2, f2 = loop_subdivide(v, f)
    assert p2.shape == (len(v) + n_edges(f), 3)
    assert f2.shape == (4 * len(f), 3)
    # Children keep the orientation: outward normals stay outward on a convex surface.
    n2 = signed_area_normals(p2, f2)
    assert np.all(np.sum(n2 * p2[f2].mean(1), 1) > 0)
    p3, f3 = loop_subdivide(v, f, levels=2)
    assert f3.shape == (16 * len(f), 3)
    assert len(p3) == len(p2) + n_edges(f2)
    # Closed mesh stays closed: every edge in exactly two triangles, V - E + F = 2.
    assert len(p3) - n_edges(f3) + len(f3) == 2


def test_rows_are_affine_combinations():
    v, f = plane_grid(3)
    S, _, _ = loop_matrix(len(v), f)
    np.testing.assert_allclose(np.asarray(S.sum(axis=1)).ravel(), 1.0, atol=1e-15)


def test_flat_plane_stays_flat_and_border_stays_on_border():
    rng = np.random.default_rng(7)
    v, f = plane_grid(6, rng)
    p, f2 = loop_subdivide(v, f, levels=2)
    np.testing.assert_array_equal(p[:, 2], 0.0)
    # Straight border edges stay straight away from the corners (cubic B-spline mask).
    p1, _ = loop_subdivide(v, f)
    corner = np.isin(v[:, 0], [0, 1]) & np.isin(v[:, 1], [0, 1])
    x0 = np.isclose(v[:, 0], 0.0) & ~corner
    np.testing.assert_allclose(p1[: len(v)][x0, 0], 0.0, atol=1e-15)
    # Untagged corners are border nodes like any other: Loop rounds them (1/8 + 1/8 in).
    np.testing.assert_allclose(p1[np.flatnonzero(corner)[0], :2], [1 / 48, 1 / 48], atol=1e-15)
    area = 0.5 * np.abs(signed_area_normals(p, f2)[:, 2]).sum()
    assert area < 1.0


def test_interior_masks_on_a_regular_valence_six_node():
    # Node 0 with six neighbours on a hexagon: beta = 3/(8*6) = 1/16.
    ring = np.stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3), np.zeros(6)], 1)
    v = np.vstack([[0, 0, 1.0], ring])
    f = np.array([[0, 1 + i, 1 + (i + 1) % 6] for i in range(6)])
    S, _, edges = loop_matrix(len(v), f)
    row = S.toarray()
    np.testing.assert_allclose(row[0, 0], 1 - 6 / 16)
    np.testing.assert_allclose(row[0, 1:], 1 / 16)
    # Interior edge 0-1: 3/8 on its ends, 1/8 on the two opposite nodes.
    e01 = int(np.flatnonzero((edges == [0, 1]).all(1))[0])
    r = row[len(v) + e01]
    np.testing.assert_allclose(r[[0, 1]], 3 / 8)
    np.testing.assert_allclose(r[[2, 6]], 1 / 8)
    # Border edge 1-2: midpoint. Border node 1: 3/4, 1/8, 1/8.
    e12 = int(np.flatnonzero((edges == [1, 2]).all(1))[0])
    np.testing.assert_allclose(row[len(v) + e12, [1, 2]], 0.5)
    np.testing.assert_allclose(row[1, [1, 2, 6]], [3 / 4, 1 / 8, 1 / 8])


def test_loop_shrinks_a_sphere():
    v, f = sphere(2)
    p, _ = loop_subdivide(v, f)
    r = np.linalg.norm(p, axis=1)
    assert r.mean() < 1.0 - 1e-3  # the paper's point: Loop moves points inside
    assert np.all(r[: len(v)] < 1.0)  # every original node moved in (convex surface)
    # Edge points are inside too.
    assert np.all(r[len(v):] < 1.0)


def test_validation():
    v, f = octahedron()
    with pytest.raises(InputError, match="levels"):
        loop_subdivide(v, f, levels=-1)
    with pytest.raises(InputError, match="shape"):
        loop_subdivide(v[:, :2], f)
    with pytest.raises(InputError, match="contain"):
        loop_subdivide(v, f + 10)
    p, t = loop_subdivide(v, f, levels=0)
    np.testing.assert_array_equal(p, v)
    np.testing.assert_array_equal(t, f)
