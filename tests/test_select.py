"""Sparse faces: the net and degree the node rows determine, the net and stiffness chosen
by held-out nodes, and Walton points kept within reach of their triangles."""

import numpy as np
import pytest

from meshcad_vtk import fit_surface
from meshcad_vtk.core.fitting.fit import _fitting_degree, _node_rows
from meshcad_vtk.core.fitting.param import cylinder_parametrization
from meshcad_vtk.core.fitting.select import HoldOut, choose_net, folds, held_out_error
from meshcad_vtk.core.insertion.walton import WALTON_REACH, walton_points


def cylinder_wall(n_around=8, n_rows=2, r=3.0, height=2.0):
    """A closed tube wall: n_rows rows of n_around nodes exactly on the cylinder."""
    th, z = np.meshgrid(np.arange(n_around) * 2 * np.pi / n_around,
                        np.linspace(0, height, n_rows), indexing="ij")
    pts = np.column_stack([r * np.cos(th.ravel()), r * np.sin(th.ravel()), z.ravel()])
    idx = np.arange(n_around * n_rows).reshape(n_around, n_rows)
    nxt = np.roll(idx, -1, axis=0)
    a, b, c, d = idx[:, :-1], nxt[:, :-1], nxt[:, 1:], idx[:, 1:]
    tri = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                          np.stack([a, c, d], -1).reshape(-1, 3)])
    return pts, tri


@pytest.mark.parametrize("n_rows, want", [(2, 2), (3, 3), (6, 6)])
def test_node_rows_count_the_elements_across(n_rows, want):
    pts, tri = cylinder_wall(n_around=12, n_rows=n_rows)
    par = cylinder_parametrization(pts, tri)
    assert par.periodic_u
    rows = _node_rows(par.uv, tri, par.aspect, True)
    assert rows[0] == 12 and rows[1] == want
    # A direction of two rows is ruled (degree 1); three allow a quadratic.
    assert _fitting_degree((3, 3), rows, True)[1] == min(3, want - 1)


def test_a_wall_one_element_deep_is_ruled_and_round():
    """Two rings of 8 nodes on a cylinder: a cubic across would be undetermined; the
    fit is degree 1 across and within the rings' own chord error of the cylinder."""
    r = 3.0
    pts, tri = cylinder_wall(n_around=8, n_rows=2, r=r)
    s = fit_surface(pts, triangles=tri)
    assert s.degree[1] == 1 and s.fit_report.control_net[1] == 2
    u, v = np.meshgrid(np.linspace(0, 1, 200, endpoint=False), np.linspace(0, 1, 5))
    radial = np.hypot(*s.evaluate(u.ravel(), v.ravel())[:, :2].T)
    sagitta = r * (1 - np.cos(np.pi / 8))  # the facets' own error
    assert np.abs(radial - r).max() < 0.25 * sagitta


def test_held_out_error_sees_what_the_fitted_points_do_not():
    """Sparse nodes of a smooth bump: a large net threads them and swings between; the
    held-out error says so, and the choice lands on a smaller net than the largest."""
    rng = np.random.default_rng(3)
    g = np.linspace(0, 1, 9)
    x, y = np.meshgrid(g, g)
    uv = np.column_stack([x.ravel(), y.ravel()]) + rng.uniform(-0.02, 0.02, (81, 2))
    uv = np.clip(uv, 0, 1)
    pts = np.column_stack([uv, 0.2 * np.sin(np.pi * uv[:, 0]) * np.sin(np.pi * uv[:, 1])])
    hold = HoldOut(nodes=np.arange(81))
    splits = folds(hold, 81)
    assert sum(len(nodes) for nodes, _ in splits) == 81
    small = held_out_error(pts, uv, None, (6, 6), (3, 3), False, 1e-4, [0.0], splits)[0.0]
    large = held_out_error(pts, uv, None, (9, 9), (3, 3), False, 1e-4, [0.0], splits)[0.0]
    assert small < large
    choice = choose_net(pts, uv, None, (9, 9), (3, 3), False, 1e-4, hold)
    assert choice.net[0] * choice.net[1] < 81 and choice.error <= large


def test_companions_leave_the_fold_with_their_node():
    import scipy.sparse as sp

    comp = sp.csr_matrix((np.ones(2), ([0, 1], [10, 11])), shape=(12, 12))
    hold = HoldOut(nodes=np.arange(12), companions=comp)
    for nodes, drop in folds(hold, 12, k=3):
        for i in nodes:
            assert i in drop
            if i in (0, 1):
                assert 10 + i in drop


def test_walton_points_stay_within_reach_of_their_triangle():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    tri = np.array([[0, 1, 2]])
    flat = pts.mean(0)
    good = walton_points(pts, tri, normals=np.tile([0, 0, 1.0], (3, 1)),
                         boundary_tangents="none")
    np.testing.assert_allclose(good[0], flat, atol=1e-12)
    # Normals at odds with the triangle and each other: the patch swings 2.8 edge lengths
    # out of the triangle (checked on the patch itself); the flat point stands in.
    from meshcad_vtk.core.insertion import walton as W

    wild = np.array([[0.9616, 0.2069, -0.1805], [-0.3579, -0.7222, 0.5919],
                     [-0.0822, 0.9097, 0.407]])
    wild /= np.linalg.norm(wild, axis=1, keepdims=True)
    raw = W.evaluate_patches(W._build(W._setup(pts, tri, wild, "none")), np.full((1, 3), 1 / 3))
    longest = np.sqrt(2.0)
    assert np.linalg.norm(raw[0, 0] - flat) > 2 * WALTON_REACH * longest
    out = walton_points(pts, tri, normals=wild, boundary_tangents="none")
    np.testing.assert_allclose(out[0], flat, atol=1e-12)


def test_the_held_out_error_is_the_distance_to_the_surface_not_a_parameter_drift():
    """Nodes of a plane whose parameters drift along it (as an orthogonal fit leaves
    them): every net fits the plane, so every held-out node lies on its refit. The error
    is the node's distance to the surface, zero here for every net; the point at the
    drifted parameters, which other nets cannot follow, is no measure of the fit."""
    rng = np.random.default_rng(5)
    g = np.linspace(0, 1, 12)
    x, y = np.meshgrid(g, g)
    true = np.column_stack([x.ravel(), y.ravel()])
    pts = np.column_stack([10.0 * true, np.zeros(len(true))])
    uv = np.clip(true + rng.uniform(-0.01, 0.01, true.shape), 0, 1)
    # Interior nodes, as a face holds out (a border node may lie beyond a refit's edge).
    inner = np.flatnonzero((true > 0).all(axis=1) & (true < 1).all(axis=1))
    hold = HoldOut(nodes=inner)
    splits = folds(hold, len(pts))
    for net in ((4, 4), (6, 6), (8, 8)):
        err = held_out_error(pts, uv, None, net, (3, 3), False, 1e-4, [0.0], splits)[0.0]
        assert err < 1e-9


def test_a_near_exact_mesh_is_fitted_nearer_than_its_facets():
    """A dense, smooth shell: the automatic tolerance (1e-4 of the diagonal) is met by a
    fit no nearer the nodes than the facets are to the surface; the fit is then grown once
    more, to CHORD_SHARE of the facets' error, and keeps the tolerance it reports."""
    from meshcad_vtk.core.model import CHORD_SHARE, FitOptions, fit_face
    from meshcad_vtk.core.topology.faces import faces_from_mesh
    from meshcad_vtk.core.topology.mesh import FEMesh

    from helpers import grid

    def bumps(x, y):
        return np.column_stack([x, y, np.sin(x / 8) * np.cos(y / 10.4)]), None

    pts, tri, _ = grid(119, 119, (0.0, 100.0, 0.0, 100.0), bumps)
    (face,) = faces_from_mesh(FEMesh(points=pts, cells={"triangle": tri}), curvature_split=False)
    auto = fit_face(face, FitOptions())
    tol = auto.surface.fit_report.tolerance
    plain = fit_face(face, FitOptions(tolerance=tol))  # an explicit tolerance: no rule
    assert plain.deviation.fit_mrms > CHORD_SHARE * plain.deviation.mrms
    assert auto.deviation.fit_mrms < 0.5 * plain.deviation.fit_mrms
    assert auto.deviation.fit_mrms <= 1.5 * CHORD_SHARE * auto.deviation.mrms
    assert any("tightened" in h for h in auto.surface.fit_report.history)
    assert auto.status == "ok" and auto.surface.fit_report.tolerance == tol
