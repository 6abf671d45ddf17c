"""annulus_parametrization and its place in parametrize: a bent tube (torus section), a cone
frustum and a straight tube get a flip-free periodic base; disks, flat rings and faces with
more loops do not get it."""

import numpy as np
import pytest

from meshcad_vtk import fit_surface
from meshcad_vtk.core.fitting.param import (
    _border_loops, _mean_value_weights, _weight_matrix, annulus_parametrization,
    distortion, parametrize)
from meshcad_vtk.errors import ParametrizationError


def tube_grid(n_around, n_along):
    """Triangles of a grid periodic in its first index: vertex j * n_around + i."""
    i, j = np.meshgrid(np.arange(n_around), np.arange(n_along), indexing="ij")
    a = j * n_around + i
    b = j * n_around + (i + 1) % n_around
    c = a + n_around
    d = b + n_around
    return np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                           np.stack([a, d, c], -1).reshape(-1, 3)])


def tube(fn, n_around=48, n_along=40, jitter=0.0, seed=0):
    """Points fn(phi, s) on a grid, phi around in [0, 2 pi), s along in [0, 1]."""
    phi, s = np.meshgrid(np.linspace(0, 2 * np.pi, n_around, endpoint=False),
                         np.linspace(0, 1, n_along + 1))
    phi, s = phi.ravel(), s.ravel()
    if jitter:
        inner = (s > 0) & (s < 1)
        rng = np.random.default_rng(seed)
        phi[inner] += jitter * 2 * np.pi / n_around * rng.uniform(-1, 1, inner.sum())
        s[inner] += jitter / n_along * rng.uniform(-1, 1, inner.sum())
    return fn(phi, s), tube_grid(n_around, n_along), phi, s


# Outward normals (triangles oriented counter-clockwise seen from outside).
BEND_R, TUBE_R = 3.5, 1.0  # bend radius over tube radius ~3


def bend(phi, s, angle=np.pi / 2):
    """A 90-degree pipe bend: torus section about z, tube angle phi, bend angle s * angle."""
    th = s * angle
    rho = BEND_R + TUBE_R * np.cos(phi)
    return np.column_stack([rho * np.cos(th), rho * np.sin(th), TUBE_R * np.sin(phi)])


def frustum(phi, s):
    """Cone frustum wall: radius 1 at z = 0 down to 0.4 at z = 1.2."""
    r = 1.0 - 0.6 * s
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), 1.2 * s])


def straight(phi, s):
    return np.column_stack([np.cos(phi), np.sin(phi), 2.5 * s])


def orient_outward(points, tri):
    """Flip the triangles if their normals point at the tube's centre line on average."""
    p0, p1, p2 = (points[tri[:, k]] for k in range(3))
    nrm = np.cross(p1 - p0, p2 - p0)
    return tri if np.sum(nrm * (p0 - p0.mean(0))) > 0 else tri[:, ::-1]


def unwrap_spread(uv, tri):
    """Largest u spread of a triangle after unwrapping across the seam."""
    u = uv[tri, 0]
    du = np.mod(u - u[:, :1] + 0.5, 1.0) - 0.5
    return np.ptp(du, axis=1).max()


def winding(u_ring):
    """Net number of turns of u (mod 1) along a closed ring of vertices."""
    d = np.diff(np.append(u_ring, u_ring[0]))
    return np.sum(np.mod(d + 0.5, 1.0) - 0.5)


def check_periodic_base(points, tri, par, n_around):
    assert par.kind == "annulus" and par.periodic_u
    u, v = par.uv[:, 0], par.uv[:, 1]
    assert (u >= 0).all() and (u < 1).all()
    assert v.min() == 0.0 and v.max() == 1.0
    # Continuous mod 1: no triangle spans more than a few edges' worth of u.
    assert unwrap_spread(par.uv, tri) < 4.0 / n_around
    # Once round per ring of the grid (u really wraps, in the positive sense).
    rings = u.reshape(-1, n_around)
    turns = np.array([winding(r) for r in rings])
    assert np.allclose(np.abs(turns), 1.0, atol=1e-9)
    # Positively oriented on the triangles: distortion() sees no flips, and the signed
    # uv areas are positive (not merely consistent).
    keep = np.ptp(u[tri], axis=1) < 0.5
    _, flipped = distortion(points, tri[keep], par.uv)
    assert flipped == 0
    w0, w1, w2 = (par.uv[tri[keep, k]] for k in range(3))
    auv = (w1 - w0)[:, 0] * (w2 - w0)[:, 1] - (w1 - w0)[:, 1] * (w2 - w0)[:, 0]
    assert (auv > 0).all()


# -- helpers --------------------------------------------------------------------------------

def test_mean_value_weights_reproduce_a_planar_interior_vertex():
    # Floater's mean-value weights reproduce linear functions: at an interior vertex of a
    # planar mesh, sum_j w_ij (p_j - p_i) = 0 (the property harmonic maps rely on).
    rng = np.random.default_rng(3)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 9))
    ring = np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(0.5, 1.5, (9, 1))
    pts = np.vstack([[0.1, -0.05], ring])
    pts3 = np.column_stack([pts, np.zeros(len(pts))])
    tri = np.array([[0, 1 + k, 1 + (k + 1) % 9] for k in range(9)])
    w = _weight_matrix(tri, _mean_value_weights(pts3, tri), len(pts)).toarray()
    assert (w[0, 1:] > 0).all() and w[0, 0] == 0
    assert np.allclose(w[0] @ (pts3 - pts3[0]), 0.0, atol=1e-12)


def test_border_loops_of_an_annulus_and_a_disk():
    pts, tri, _, _ = tube(straight, 12, 5)
    loops = _border_loops(tri, len(pts))
    assert sorted(len(lp) for lp in loops) == [12, 12]
    assert {frozenset(lp.tolist()) for lp in loops} == {
        frozenset(range(12)), frozenset(range(60, 72))}
    # A fan (disk): one loop; a closed surface (tetrahedron): none.
    fan = np.array([[0, 1 + k, 1 + (k + 1) % 6] for k in range(6)])
    assert [len(lp) for lp in _border_loops(fan, 7)] == [6]
    tet = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    assert _border_loops(tet, 4) == []


# -- the annulus base -------------------------------------------------------------------------

@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_bend_gets_a_flip_free_periodic_annulus_base(jitter):
    pts, tri, phi, s = tube(bend, jitter=jitter)
    tri = orient_outward(pts, tri)
    # Among the bases for any two-loop face (the torus angles of the bend base win
    # outright: test_bends.py).
    par = parametrize(pts, tri, kinds=("plane", "cylinder", "harmonic", "annulus"))
    assert par.kind == "annulus", par.info["tried"]
    check_periodic_base(pts, tri, par, 48)
    # v runs from one end to the other: nearly the bend angle fraction (exact harmonic v
    # on a torus section is linear in the bend angle; mean-value weights are close to it).
    v = par.uv[:, 1]
    sv = s if v[np.argmin(s)] == 0.0 else 1.0 - s
    assert np.abs(v - sv).max() < 0.05


@pytest.mark.parametrize("base", ["annulus", "bend"])
def test_bend_fit_is_periodic_and_close_to_the_torus_between_the_nodes(base):
    pts, tri, _, _ = tube(bend)
    tri = orient_outward(pts, tri)
    surf = fit_surface(pts, triangles=tri, bases=(base,))
    rep = surf.fit_report
    assert rep.base == base and rep.status == "ok"
    assert surf.periodic == (True, False)
    # Continuous across the seam: u = 0 and u = 1 give the same points and tangents.
    v = np.linspace(0, 1, 17)
    assert np.allclose(surf.evaluate(np.zeros(17), v), surf.evaluate(np.ones(17), v), atol=1e-12)
    d0 = surf.derivatives(np.zeros(17), v)
    d1 = surf.derivatives(np.ones(17), v)
    assert np.allclose(np.asarray(d0), np.asarray(d1), atol=1e-9)
    # Dense exact torus samples inside the patch (v in [0.03, 0.97] of the bend angle).
    phi, s = np.meshgrid(np.linspace(0, 2 * np.pi, 240, endpoint=False),
                         np.linspace(0.03, 0.97, 120))
    exact = bend(phi.ravel(), s.ravel())
    _, _, foot = surf.project(exact)
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    # Measured 2.9e-5 of the diagonal (numpy 2.4 and 1.24); the fit's tolerance is 1e-4.
    assert np.linalg.norm(foot - exact, axis=1).max() < 1e-4 * diag


def test_cone_frustum_annulus_u_is_the_angle():
    pts, tri, phi, s = tube(frustum, 40, 24)
    tri = orient_outward(pts, tri)
    par = annulus_parametrization(pts, tri)
    check_periodic_base(pts, tri, par, 40)
    # By symmetry the periodic harmonic u of a surface of revolution is the angle / 2 pi
    # (up to a shift and the sense), and v depends on the height only. The cotangent
    # solve gets it to rounding (the sheared grid twists a mean-value u).
    assert par.info["u_weights"] == "cotangent"
    u = par.uv[:, 0]
    turn = phi / (2 * np.pi)
    err = [np.abs(np.mod(u - sense * turn - (u[0] - sense * turn[0]) + 0.5, 1.0) - 0.5).max()
           for sense in (1.0, -1.0)]
    assert min(err) < 1e-9
    v = par.uv[:, 1].reshape(-1, 40)
    assert np.ptp(v, axis=1).max() < 1e-9
    assert np.all(np.diff(v[:, 0]) * np.sign(v[-1, 0] - v[0, 0]) > 0)  # monotone in height
    chosen = parametrize(pts, tri)
    assert chosen.periodic_u and chosen.flipped == 0 and chosen.kind in ("cylinder", "annulus")


def test_straight_tube_still_gets_a_flip_free_periodic_base():
    pts, tri, _, _ = tube(straight, 32, 20, jitter=0.3, seed=5)
    tri = orient_outward(pts, tri)
    par = parametrize(pts, tri)
    assert par.kind in ("cylinder", "annulus") and par.periodic_u and par.flipped == 0
    assert isinstance(par.info["tried"]["annulus"], tuple)
    assert par.info["tried"]["annulus"][1] == 0
    check_periodic_base(pts, tri, annulus_parametrization(pts, tri), 32)
    surf = fit_surface(pts, triangles=tri)
    assert surf.periodic == (True, False) and surf.fit_report.status == "ok"


def test_reversed_triangles_still_give_positive_orientation():
    pts, tri, _, _ = tube(bend, 24, 16)
    for t in (tri, tri[:, ::-1]):
        check_periodic_base(pts, t, annulus_parametrization(pts, t), 24)


# -- where it does not apply ----------------------------------------------------------------

def disk_mesh(n_rings=6, n_around=24):
    """A polar-grid disk on a spherical cap: one border loop."""
    pts = [[0.0, 0.0, 1.0]]
    for k in range(1, n_rings + 1):
        a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
        r = 0.8 * k / n_rings
        pts += np.column_stack([r * np.cos(a), r * np.sin(a),
                                np.full(n_around, np.sqrt(1 - r * r))]).tolist()
    tri = [[0, 1 + (i + 1) % n_around, 1 + i] for i in range(n_around)]  # as the grid
    g = tube_grid(n_around, n_rings - 1) + 1
    return np.asarray(pts), np.vstack([tri, g])


def test_disk_face_does_not_get_the_annulus_base():
    pts, tri = disk_mesh()
    with pytest.raises(ParametrizationError, match="two border loops, the face has 1"):
        annulus_parametrization(pts, tri)
    par = parametrize(pts, tri)
    assert par.kind != "annulus"
    assert "two border loops" in par.info["tried"]["annulus"]


def test_other_topologies_raise_parametrization_error():
    pts, tri, _, _ = tube(straight, 12, 4)
    # Two tubes side by side: four loops.
    two = np.vstack([pts, pts + [5.0, 0, 0]])
    with pytest.raises(ParametrizationError, match="the face has 4"):
        annulus_parametrization(two, np.vstack([tri, tri + len(pts)]))
    # A point no triangle uses, and no triangles at all.
    with pytest.raises(ParametrizationError, match="outside"):
        annulus_parametrization(np.vstack([pts, [[9.0, 9, 9]]]), tri)
    with pytest.raises(ParametrizationError):
        annulus_parametrization(pts, np.zeros((0, 3), dtype=int))
    # A pinched border (two disks sharing one vertex).
    bow = np.array([[0, 1, 2], [0, 3, 4]])
    with pytest.raises(ParametrizationError, match="pinched"):
        annulus_parametrization(np.random.default_rng(0).random((5, 3)), bow)


def test_flat_ring_keeps_the_plane():
    def washer(phi, s):
        r = 1.0 + s
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)])

    pts, tri, _, _ = tube(washer, 32, 6)
    par = parametrize(pts, tri)
    # The annulus map of a flat ring is valid, but the plane is an isometry: it wins.
    assert par.info["tried"]["annulus"][1] == 0
    assert par.kind == "plane" and par.distortion < 1e-9
    # Without the plane, the annulus map takes over (the cylinder refuses a flat face).
    assert parametrize(pts, tri, kinds=("cylinder", "annulus")).kind == "annulus"
