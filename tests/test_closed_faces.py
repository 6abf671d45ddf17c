"""Closed faces with no border: a star-shaped topological sphere is one face on the
sphere base (spherical angles about its centre, a pole at each end of v)."""

import numpy as np

from helpers import icosphere, radial_error
from meshcad_vtk.core.fitting.fit import fit_surface
from meshcad_vtk.core.fitting.param import parametrize, sphere_parametrization

R = 10.0


def _facet_error(v, f, scale):
    """The facets' own error against the exact surface, at their centroids."""
    return radial_error(v[f].mean(axis=1) / scale)


def test_the_sphere_base_maps_a_closed_face_one_to_one_with_its_poles_on_the_surface():
    v, f = icosphere(2)
    p = R * v
    par = parametrize(p, f)  # a closed face has this base only
    assert par.kind == "sphere" and par.periodic_u and par.flipped == 0
    assert par.uv.min() >= 0.0 and par.uv.max() <= 1.0
    # The poles: on the axis, and on the sphere (not a facet's sag inside it).
    sag = R * _facet_error(v, f, 1.0).max()
    for pole, sign in zip(par.info["poles"], (1.0, -1.0)):
        assert abs(np.linalg.norm(pole) - R) < 0.2 * sag
        assert np.dot(pole / np.linalg.norm(pole), sign * par.info["axis"]) > 1 - 1e-9


def test_the_poles_sit_on_the_long_axis_of_a_prolate_body():
    v, f = icosphere(2)
    p = R * v * np.array([1.0, 1.0, 2.5])
    par = sphere_parametrization(p, f)
    assert abs(par.info["axis"][2]) > 0.999


def test_a_sphere_fit_closes_at_its_poles_and_is_closer_to_the_sphere_than_the_facets():
    v, f = icosphere(3)
    p = R * v
    s = fit_surface(p, triangles=f)
    rep = s.fit_report
    assert rep.base == "sphere" and s.periodic == (True, False)
    net = s.control_points
    for j in (0, -1):  # each end row one point: a pole, no hole
        assert np.ptp(net[:, j], axis=0).max() == 0.0
    # The surface over the whole domain against the exact sphere, beside the facets.
    u, w = np.meshgrid(np.linspace(0, 1, 60), np.linspace(0, 1, 61), indexing="ij")
    err = R * radial_error(s.evaluate(u.ravel(), w.ravel()) / R)
    facets = R * _facet_error(v, f, 1.0)
    assert err.max() < 0.5 * facets.max()
    assert np.sqrt(np.mean(err ** 2)) < 0.25 * np.sqrt(np.mean(facets ** 2))


def _torus_error(x, major, minor):
    return np.abs(np.hypot(np.hypot(x[..., 0], x[..., 1]) - major, x[..., 2]) - minor)


def test_the_torus_base_maps_a_torus_one_to_one_and_a_fit_is_closer_than_its_facets():
    from helpers import torus_mesh

    major, minor = 3.0, 1.0
    pts, tri = torus_mesh(20, 10, major, minor)
    par = parametrize(pts, tri)
    assert par.kind == "torus" and par.periodic_u and par.periodic_v and par.flipped == 0
    assert abs(abs(par.info["axis"][2]) - 1.0) < 1e-9
    s = fit_surface(pts, triangles=tri)
    assert s.fit_report.base == "torus" and s.periodic == (True, True)
    u, w = np.meshgrid(np.linspace(0, 1, 80), np.linspace(0, 1, 41), indexing="ij")
    err = _torus_error(s.evaluate(u.ravel(), w.ravel()), major, minor)
    facets = _torus_error(pts[tri].mean(axis=1), major, minor)
    assert err.max() < 0.5 * facets.max()
    assert np.sqrt(np.mean(err ** 2)) < 0.25 * np.sqrt(np.mean(facets ** 2))


def test_a_closed_face_no_base_maps_is_refused_by_both():
    """A sphere base needs a star about the centroid, a torus base a core circle whose
    rays meet the face once; an L-shaped closed surface has neither."""
    import pytest

    from helpers import box_grid, hex_to_tets
    from meshcad_vtk.core.topology.boundary import boundary_surface
    from meshcad_vtk.core.topology.mesh import FEMesh
    from meshcad_vtk.errors import ParametrizationError

    pts, hexes = box_grid((4, 4, 1), (4.0, 4.0, 1.0))
    centre = pts[hexes].mean(axis=1)
    hexes = hexes[~((centre[:, 0] > 1.0) & (centre[:, 1] > 1.0))]
    b = boundary_surface(FEMesh(points=pts, cells={"tetra": hex_to_tets(pts, hexes)}))
    with pytest.raises(ParametrizationError, match="star-shaped|Euler"):
        sphere_parametrization(b.points, b.triangles)
    with pytest.raises(ParametrizationError, match="No base"):
        parametrize(b.points, b.triangles)
