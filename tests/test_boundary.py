"""Boundary extraction: facets used once, outward orientation, quadratic nodes kept."""

import numpy as np
import pytest

from meshcad_vtk.core.topology.boundary import boundary_surface, unique_rows
from meshcad_vtk.core.topology.mesh import FEMesh
from meshcad_vtk.errors import MeshTopologyError
from helpers import HEX_EDGES, TET_EDGES, add_nodes, box_grid, hex_to_tets, triangle_normals

# ---------------------------------------------------------------------------------------
# Mesh builders (also used by test_faces.py)
# ---------------------------------------------------------------------------------------
WEDGE_EDGES = ((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5))
PYRAMID_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (1, 4), (2, 4), (3, 4))
# hexahedron27 face centres in VTK/meshio order: -x, +x, -y, +y, -z, +z; then the body centre.
HEX27_GROUPS = ((0, 3, 4, 7), (1, 2, 5, 6), (0, 1, 4, 5), (2, 3, 6, 7), (0, 1, 2, 3),
                (4, 5, 6, 7), tuple(range(8)))












def tube_volume(nt=16, r=(1.0, 2.0), h=1.0):
    return 0.5 * nt * np.sin(2 * np.pi / nt) * (r[1] ** 2 - r[0] ** 2) * h


def enclosed_volume(points, triangles):
    """Divergence theorem: volume enclosed by a closed, outward-oriented triangulation."""
    p = points[triangles]
    return np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2])) / 6.0




# ---------------------------------------------------------------------------------------
# Linear cells
# ---------------------------------------------------------------------------------------
def _assert_outward_box(b, size, origin=(0.0, 0.0, 0.0)):
    centre = np.asarray(origin) + 0.5 * np.asarray(size)
    cen = b.points[b.triangles].mean(axis=1)
    nrm = triangle_normals(b.points, b.triangles)
    assert np.all(np.einsum("ij,ij->i", nrm, cen - centre) > 0)
    assert enclosed_volume(b.points, b.triangles) == pytest.approx(np.prod(size), rel=1e-12)


def test_hex_box_boundary():
    n, size = (3, 2, 2), (1.0, 2.0, 1.5)
    pts, hexes = box_grid(n, size)
    b = boundary_surface(FEMesh(points=pts, cells={"hexahedron": hexes}))
    n_quads = 2 * (n[0] * n[1] + n[1] * n[2] + n[0] * n[2])
    assert b.solid
    assert len(b.facet_nodes) == n_quads
    assert b.triangles.shape == (2 * n_quads, 3) and b.triangles.dtype == np.int64
    assert len(b.points) == n_quads + 2  # Euler: V = Q + 2 on a closed quad surface
    np.testing.assert_array_equal(b.points, pts[b.node_index])
    assert np.all(b.facet_nodes[:, 3] >= 0)
    assert np.all(np.diff(b.facet_nodes, axis=1) > 0)  # sorted corner ids
    assert set(b.cell_type.tolist()) == {"hexahedron"}
    # Each facet's corners are nodes of its owning hex.
    owner = hexes[b.cell_index]
    assert all(np.isin(b.facet_nodes[f], owner[f]).all() for f in range(len(owner)))
    _assert_outward_box(b, size)


def test_tet_box_boundary():
    n, size = (2, 2, 3), (1.0, 2.0, 1.5)
    pts, hexes = box_grid(n, size)
    tets = hex_to_tets(pts, hexes)
    b = boundary_surface(FEMesh(points=pts, cells={"tetra": tets}))
    n_quads = 2 * (n[0] * n[1] + n[1] * n[2] + n[0] * n[2])
    assert len(b.triangles) == 2 * n_quads == len(b.facet_nodes)
    assert np.all(b.facet_nodes[:, 3] == -1)
    np.testing.assert_array_equal(b.facet, np.arange(len(b.triangles)))
    _assert_outward_box(b, size)


def test_inverted_cells_still_outward():
    rng = np.random.default_rng(3)
    pts, hexes = box_grid((3, 3, 2), (1.0, 1.0, 1.0))
    flip = rng.random(len(hexes)) < 0.5
    hexes[flip] = hexes[flip][:, [4, 5, 6, 7, 0, 1, 2, 3]]  # mirrored: negative volume
    b = boundary_surface(FEMesh(points=pts, cells={"hexahedron": hexes}))
    _assert_outward_box(b, (1.0, 1.0, 1.0))


@pytest.mark.parametrize("convention", ["vtk", "gmsh"])
def test_wedge_box_either_convention(convention):
    pts, hexes = box_grid((2, 2, 2), (1.0, 1.0, 1.0))
    w = np.concatenate([hexes[:, [0, 1, 2, 4, 5, 6]], hexes[:, [0, 2, 3, 4, 6, 7]]])
    if convention == "vtk":  # VTK: base (0, 1, 2) normal points away from the top
        w = w[:, [0, 2, 1, 3, 5, 4]]
    b = boundary_surface(FEMesh(points=pts, cells={"wedge": w}))
    assert len(b.facet_nodes) == 2 * 4 * 2 + 4 * 4  # triangles on z faces + quads on the sides
    _assert_outward_box(b, (1.0, 1.0, 1.0))


def test_pyramids_and_mixed_types():
    # Unit cube: six pyramids around the centre, plus a hex block beside it at x in [1, 2].
    pts, hexes = box_grid((1, 1, 1), (1.0, 1.0, 1.0))
    pts = np.vstack([pts, [[0.5, 0.5, 0.5]]])
    outward = ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))
    pyr = np.array([[hexes[0, q] for q in face[::-1]] + [8] for face in outward])
    p2, h2 = box_grid((1, 1, 1), (1.0, 1.0, 1.0), origin=(1.0, 0.0, 0.0))
    # Glue the hex to the cube's +x face by reusing those nodes.
    remap = np.arange(len(p2)) + len(pts)
    for i, q in enumerate(p2):
        hit = np.flatnonzero(np.all(np.isclose(pts, q), axis=1))
        if len(hit):
            remap[i] = hit[0]
    keep = remap >= len(pts)
    remap[keep] = len(pts) + np.arange(keep.sum())
    allpts = np.vstack([pts, p2[keep]])
    mesh = FEMesh(points=allpts, cells={"pyramid": pyr, "hexahedron": remap[h2]})
    b = boundary_surface(mesh)
    assert len(b.facet_nodes) == 5 + 5  # 5 pyramid bases + 5 outer hex sides
    assert len(b.triangles) == 2 * 10
    assert set(b.cell_type.tolist()) == {"pyramid", "hexahedron"}
    _assert_outward_box(b, (2.0, 1.0, 1.0))
    assert 8 not in b.node_index  # the interior apex is not on the boundary


# ---------------------------------------------------------------------------------------
# Quadratic cells: mid-side nodes stay on the surface
# ---------------------------------------------------------------------------------------
def _assert_in_box_faces(b, size):
    """Every boundary triangle lies in one face plane of the box (mid-side and face-centre
    nodes were taken from the right facet)."""
    p = b.points[b.triangles]  # (m, 3, 3)
    on = np.zeros(len(p), dtype=bool)
    for ax in range(3):
        for val in (0.0, size[ax]):
            on |= np.all(np.abs(p[:, :, ax] - val) < 1e-12, axis=1)
    assert on.all()


def _quadratic_box(kind, n=(2, 2, 1), size=(1.0, 2.0, 1.5)):
    pts, hexes = box_grid(n, size)
    if kind == "tetra10":
        tets = hex_to_tets(pts, hexes)
        pts, cells = add_nodes(pts, tets, TET_EDGES)
    elif kind == "hexahedron20":
        pts, cells = add_nodes(pts, hexes, HEX_EDGES)
    elif kind == "hexahedron27":
        pts, cells = add_nodes(pts, hexes, HEX_EDGES + HEX27_GROUPS)
    elif kind == "wedge15":
        w = np.concatenate([hexes[:, [0, 2, 1, 4, 6, 5]], hexes[:, [0, 3, 2, 4, 7, 6]]])
        pts, cells = add_nodes(pts, w, WEDGE_EDGES)
    return FEMesh(points=pts, cells={kind: cells}), n, size


@pytest.mark.parametrize("kind, per_facet, extra", [
    ("tetra10", 4, lambda f, q: 2 * f + 2),          # V + E, E = 3F/2, V = F/2 + 2
    ("hexahedron20", 6, lambda f, q: 3 * q + 2),     # V + E, E = 2Q, V = Q + 2
    ("hexahedron27", 8, lambda f, q: 4 * q + 2),     # V + E + Q
])
def test_quadratic_boxes(kind, per_facet, extra):
    mesh, n, size = _quadratic_box(kind)
    b = boundary_surface(mesh)
    n_quads = 2 * (n[0] * n[1] + n[1] * n[2] + n[0] * n[2])
    f = len(b.facet_nodes)
    assert len(b.triangles) == per_facet * f
    assert len(b.points) == extra(f, n_quads)
    _assert_in_box_faces(b, size)
    _assert_outward_box(b, size)
    # Every triangle uses at least one mid-side node: the quadratic nodes are on the surface.
    corner_ids = np.unique(b.facet_nodes[b.facet_nodes >= 0])
    is_corner = np.isin(b.node_index[b.triangles], corner_ids)
    assert np.all(~is_corner.all(axis=1))


def test_wedge15_box():
    mesh, _, size = _quadratic_box("wedge15")
    b = boundary_surface(mesh)
    _assert_in_box_faces(b, size)
    _assert_outward_box(b, size)


# ---------------------------------------------------------------------------------------
# Shells, surface cells beside volume cells, errors
# ---------------------------------------------------------------------------------------
def _quad_patch(nx=3, ny=2):
    pts, hexes = box_grid((nx, ny, 1), (1.5, 1.0, 1.0))
    bottom = hexes[:, :4]  # counter-clockwise seen from +z
    used, inv = np.unique(bottom, return_inverse=True)
    return pts[used], inv.reshape(bottom.shape)


def test_shell_is_taken_as_is():
    pts, quads = _quad_patch()
    b = boundary_surface(FEMesh(points=pts, cells={"quad": quads}))
    assert not b.solid
    assert len(b.triangles) == 2 * len(quads)
    nrm = triangle_normals(b.points, b.triangles)
    assert np.all(nrm[:, 2] > 0) and np.allclose(nrm[:, :2], 0.0, atol=1e-15)
    np.testing.assert_array_equal(b.cell_index, np.arange(len(quads)))
    area = 0.5 * np.linalg.norm(nrm, axis=1).sum()
    assert area == pytest.approx(1.5, rel=1e-12)


def test_quad_split_uses_shorter_diagonal():
    pts = np.array([[0, 0, 0], [4, 0, 0], [4.5, 1, 0], [0, 1, 0]], dtype=float)
    for quad, short in (([0, 1, 2, 3], {1, 3}), ([1, 2, 3, 0], {1, 3})):
        b = boundary_surface(FEMesh(points=pts, cells={"quad": np.array([quad])}))
        shared = set(b.node_index[b.triangles[0]]) & set(b.node_index[b.triangles[1]])
        assert shared == short  # |1-3| = 4.12 < |0-2| = 4.61
        nrm = triangle_normals(b.points, b.triangles)
        assert np.all(nrm[:, 2] > 0)  # orientation kept


def test_surface_cells_do_not_change_volume_boundary():
    pts, hexes = box_grid((2, 2, 2), (1.0, 1.0, 1.0))
    ref = boundary_surface(FEMesh(points=pts, cells={"hexahedron": hexes}))
    quads = ref.node_index[ref.triangles[::2]]  # some triangles as surface cells
    both = boundary_surface(FEMesh(points=pts, cells={"hexahedron": hexes, "triangle": quads}))
    assert both.solid
    np.testing.assert_array_equal(both.triangles, ref.triangles)


def test_non_manifold_facet_raises():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [0.3, 0.3, 1]],
                   dtype=float)
    tets = np.array([[0, 1, 2, 3], [0, 2, 1, 4], [0, 1, 2, 5]])
    with pytest.raises(MeshTopologyError, match="1 facet.*more than two"):
        boundary_surface(FEMesh(points=pts, cells={"tetra": tets}))


def test_bad_meshes_raise():
    pts = np.zeros((4, 3))
    with pytest.raises(MeshTopologyError, match="node 7"):
        boundary_surface(FEMesh(points=pts, cells={"tetra": np.array([[0, 1, 2, 7]])}))
    with pytest.raises(MeshTopologyError, match="needs 4 nodes"):
        boundary_surface(FEMesh(points=pts, cells={"tetra": np.array([[0, 1, 2]])}))
    with pytest.raises(MeshTopologyError, match="no volume or surface cells"):
        boundary_surface(FEMesh(points=pts, cells={"line": np.array([[0, 1]])}))


def test_unique_rows_matches_numpy():
    rng = np.random.default_rng(0)
    rows = rng.integers(0, 4, size=(200, 3))
    inv, counts, first = unique_rows(rows)
    ref, ref_inv, ref_counts = np.unique(rows, axis=0, return_inverse=True, return_counts=True)
    np.testing.assert_array_equal(counts, ref_counts)
    np.testing.assert_array_equal(inv, np.ravel(ref_inv))
    np.testing.assert_array_equal(rows[first], ref)


@pytest.mark.parametrize("kind, groups, per_cell", [
    ("triangle6", ((0, 1), (1, 2), (2, 0)), 4),
    ("triangle7", ((0, 1), (1, 2), (2, 0), (0, 1, 2)), 6),
])
def test_quadratic_triangle_shells(kind, groups, per_cell):
    rng = np.random.default_rng(11)
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    pts, cells = add_nodes(pts, tris, groups)
    pts[4:, 2] = rng.normal(0.0, 0.01, len(pts) - 4)  # lift the extra nodes off the plane
    b = boundary_surface(FEMesh(points=pts, cells={kind: cells}))
    assert len(b.triangles) == per_cell * len(cells)
    assert len(b.points) == len(pts)  # every mid-side / centre node is on the surface
    nrm = triangle_normals(b.points, b.triangles)
    assert np.all(nrm[:, 2] > 0)  # sub-triangles keep the cell's orientation
