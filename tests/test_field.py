"""The FE field at any point (core.field): shape functions per element type, point
location, and the field reproduced exactly where the element's polynomial space holds it."""

import numpy as np
import pytest

from meshcad_vtk.core.field import ELEMENTS, DisplacementField, Element
from meshcad_vtk.errors import MeshTopologyError
from tests.helpers import box_grid, hex_to_tets


@pytest.mark.parametrize("name", list(ELEMENTS))
def test_shape_functions_are_a_partition_of_unity_and_nodal(name):
    el = Element.of(name)
    n = el.shape(el.nodes)
    np.testing.assert_allclose(n, np.eye(len(el.nodes)), atol=1e-12)
    xi = np.random.default_rng(0).random((20, 3)) * 0.3
    np.testing.assert_allclose(el.shape(xi).sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(el.gradient(xi).sum(axis=1), 0.0, atol=1e-10)


@pytest.mark.parametrize("name", list(ELEMENTS))
def test_gradients_match_finite_differences(name):
    el = Element.of(name)
    xi = np.random.default_rng(1).random((5, 3)) * 0.3 + 0.1
    h = 1e-6
    for d in range(3):
        e = np.zeros(3)
        e[d] = h
        fd = (el.shape(xi + e) - el.shape(xi - e)) / (2 * h)
        np.testing.assert_allclose(el.gradient(xi)[:, :, d], fd, atol=1e-7)


def _edges_midnodes(points, cells, pairs):
    """Append a mid-node on each listed corner pair, shared between cells."""
    keys = np.sort(np.stack([cells[:, list(p)] for p in pairs], axis=1), axis=2)
    uniq, inv = np.unique(keys.reshape(-1, 2), axis=0, return_inverse=True)
    mids = points[uniq].mean(axis=1)
    return (np.concatenate([points, mids]),
            np.concatenate([cells, len(points) + inv.reshape(len(cells), len(pairs))], axis=1))


TET10_EDGES = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]
HEX20_EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
               (0, 4), (1, 5), (2, 6), (3, 7)]


def _mesh(kind, warp=0.0):
    pts, hexes = box_grid((3, 2, 2), size=(30.0, 20.0, 10.0))
    if kind == "tetra":
        return pts, {"tetra": hex_to_tets(pts, hexes)}
    if kind == "tetra10":
        p, c = _edges_midnodes(pts, hex_to_tets(pts, hexes), TET10_EDGES)
        return p, {"tetra10": c}
    if kind == "hexahedron":
        return pts, {"hexahedron": hexes}
    if kind == "hexahedron20":
        p, c = _edges_midnodes(pts, hexes, HEX20_EDGES)
        return p, {"hexahedron20": c}
    raise KeyError(kind)


def _quadratic(x):
    return np.column_stack([0.01 * x[:, 0] ** 2 + 0.1 * x[:, 1],
                            0.02 * x[:, 0] * x[:, 2] - 0.3,
                            0.005 * x[:, 1] ** 2 + 0.01 * x[:, 0] * x[:, 1]])


def _linear(x):
    return x @ np.array([[0.1, 0.0, 0.02], [0.0, -0.05, 0.0], [0.03, 0.0, 0.01]]) + [1, 2, 3]


@pytest.mark.parametrize("kind,field", [("tetra", _linear), ("hexahedron", _linear),
                                        ("tetra10", _quadratic), ("hexahedron20", _quadratic)])
def test_the_field_is_reproduced_inside_the_mesh(kind, field):
    pts, cells = _mesh(kind)
    f = DisplacementField(pts, cells, field(pts))
    x = np.random.default_rng(2).random((500, 3)) * [30, 20, 10]
    np.testing.assert_allclose(f(x), field(x), atol=1e-9)
    assert np.all(f.distance_outside(x) == 0.0)


def test_a_point_just_outside_takes_the_element_continued():
    """A curved CAD face lies off the facets by their chordal error: a point 0.1 outside
    the box takes the (linear) field continued, and its distance outside is measured."""
    pts, cells = _mesh("tetra")
    f = DisplacementField(pts, cells, _linear(pts))
    x = np.array([[15.0, 10.0, 10.1], [-0.1, 5.0, 5.0], [30.2, 19.0, 1.0]])
    np.testing.assert_allclose(f(x), _linear(x), atol=1e-9)
    np.testing.assert_allclose(f.distance_outside(x), [0.1, 0.1, 0.2], atol=1e-9)


def test_a_point_far_outside_takes_the_nearest_value_not_a_wild_extrapolation():
    pts, cells = _mesh("tetra10")
    f = DisplacementField(pts, cells, _quadratic(pts))
    far = np.array([[15.0, 10.0, 60.0]])
    assert f.distance_outside(far)[0] == pytest.approx(50.0, rel=1e-9)
    top = np.array([[15.0, 10.0, 10.0]])
    np.testing.assert_allclose(f(far), f(top), atol=1e-6)


def test_a_mesh_without_volume_cells_is_refused():
    with pytest.raises(MeshTopologyError, match="no volume cells"):
        DisplacementField(np.zeros((3, 3)), {"triangle": np.array([[0, 1, 2]])}, np.zeros((3, 3)))


LINEAR = ("tetra", "hexahedron", "wedge")


@pytest.mark.parametrize("name", list(ELEMENTS))
def test_one_element_under_an_affine_map_reproduces_its_polynomials(name):
    """Every element type, mapped affinely (a sheared, scaled, moved reference): the
    polynomials it must hold (P1 for linear types, P2 for quadratic ones) are found
    exactly at points located inside it."""
    el = Element.of(name)
    rng = np.random.default_rng(3)
    a = np.diag([20.0, 10.0, 5.0]) + rng.normal(0, 1.0, (3, 3))
    nodes = el.nodes @ a.T + [5.0, -3.0, 2.0]
    q = rng.normal(size=(10, 3))
    if name in LINEAR:
        q[4:] = 0.0

    def poly(x):
        r, s, t = (x / 10.0).T
        basis = np.column_stack([np.ones_like(r), r, s, t, r * r, s * s, t * t, r * s, r * t, s * t])
        return basis @ q

    f = DisplacementField(nodes, {name: np.arange(len(nodes))[None]}, poly(nodes))
    xi = rng.random((50, 3)) * 0.25 + 0.05  # inside every reference domain
    x = el.shape(xi) @ nodes
    block, cell, got_xi, out = f.locate(x)
    np.testing.assert_allclose(got_xi, xi, atol=1e-9)
    assert np.all(out == 0.0)
    np.testing.assert_allclose(f(x), poly(x), atol=1e-9)


def _fine_mesh(kind):
    pts, hexes = box_grid((6, 4, 3), size=(30.0, 20.0, 10.0))
    return pts, ({"tetra": hex_to_tets(pts, hexes)} if kind == "tetra" else {"hexahedron": hexes})


@pytest.mark.parametrize("kind", ["tetra", "hexahedron"])
def test_the_recovered_linear_field_is_exact_for_a_quadratic(kind):
    """On linear elements the recovered field (nodal values plus half the fitted nodal
    gradients' Taylor steps) reproduces a quadratic field everywhere, where plain linear
    interpolation errs by O(h^2); both pass through the nodal values."""
    pts, cells = _fine_mesh(kind)
    values = _quadratic(pts)
    rec = DisplacementField(pts, cells, values)
    plain = DisplacementField(pts, cells, values, recover=False)
    x = np.random.default_rng(3).random((800, 3)) * [30, 20, 10]
    np.testing.assert_allclose(rec(x), _quadratic(x), atol=1e-9)
    err = np.abs(plain(x) - _quadratic(x)).max()
    assert err > 1e-3  # what the recovery removes (h = 5: 0.01 * 25 / 8 ~ 0.03)
    np.testing.assert_allclose(rec(pts), values, atol=1e-12)
    np.testing.assert_allclose(plain(pts), values, atol=1e-12)


def test_the_recovered_field_converges_an_order_faster_on_a_smooth_non_polynomial():
    """Off the quadratics (waves 40 to 50 long) the recovered field's error falls by an
    order more than linear interpolation's when h halves (O(h^3) against O(h^2)), and at
    about 20 elements per wavelength it is several times smaller."""

    def wave(x):
        return np.column_stack([np.sin(x[:, 0] / 8.0), np.cos(x[:, 1] / 6.0), x[:, 2] * 0])

    x = np.random.default_rng(4).random((2000, 3)) * [30, 20, 10]
    errs = {}
    for n in (6, 12):
        pts, hexes = box_grid((n, 2 * n // 3, n // 2), size=(30.0, 20.0, 10.0))
        cells = {"tetra": hex_to_tets(pts, hexes)}
        for rec in (True, False):
            e = DisplacementField(pts, cells, wave(pts), recover=rec)(x) - wave(x)
            errs[n, rec] = np.sqrt(np.mean(e * e))
    assert errs[6, False] / errs[12, False] < 5.0  # O(h^2): about 4
    assert errs[6, True] / errs[12, True] > 8.0  # O(h^3) or better
    assert errs[12, True] * 4 < errs[12, False], errs


def _flat_shell():
    """A 30 x 30 flat shell in z = 0, 6 x 6 quads and the same split in triangles."""
    g = np.linspace(0.0, 30.0, 7)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    idx = np.arange(xx.size).reshape(xx.shape)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(),
                             idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    return pts, quads, np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def test_a_shell_field_interpolates_on_its_triangles():
    """A flat shell (tri3 and tri6 on the same grid): a linear field is exact on tri3, a
    quadratic one on tri6, at points just off the shell (a curved CAD face off its
    facets) as on it; quads interpolate linearly on their halves, exact for linear."""
    from meshcad_vtk.core.field import ShellField

    pts, quads, tris = _flat_shell()
    x = np.column_stack([np.random.default_rng(5).random((300, 2)) * 30.0, np.full(300, 0.05)])
    lin = ShellField(pts, {"triangle": tris}, _linear(pts))
    np.testing.assert_allclose(lin(x), _linear(x * [1, 1, 0]), atol=1e-9)
    np.testing.assert_allclose(lin.distance_outside(x), 0.05, atol=1e-12)
    p6, t6 = _edges_midnodes(pts, tris, [(0, 1), (1, 2), (2, 0)])
    quad = ShellField(p6, {"triangle6": t6}, _quadratic(p6))
    np.testing.assert_allclose(quad(x), _quadratic(x * [1, 1, 0]), atol=1e-9)
    q4 = ShellField(pts, {"quad": quads}, _linear(pts))
    np.testing.assert_allclose(q4(x), _linear(x * [1, 1, 0]), atol=1e-9)


def test_the_recovered_shell_field_is_exact_for_a_quadratic_on_a_flat_shell():
    from meshcad_vtk.core.field import ShellField

    pts, quads, tris = _flat_shell()
    x = np.column_stack([np.random.default_rng(6).random((300, 2)) * 30.0, np.zeros(300)])
    rec = ShellField(pts, {"triangle": tris}, _quadratic(pts))
    plain = ShellField(pts, {"triangle": tris}, _quadratic(pts), recover=False)
    np.testing.assert_allclose(rec(x), _quadratic(x), atol=1e-9)
    assert np.abs(plain(x) - _quadratic(x)).max() > 1e-2
