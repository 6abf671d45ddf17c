"""Faces: partition by tags or feature angle, loops, shared chains, corners, bodies."""

import warnings

import numpy as np
import pytest

from meshcad_vtk.core.topology.boundary import boundary_surface
from meshcad_vtk.core.topology.faces import (FREE_BORDER, build_faces, corner_vertices,
                                    faces_from_mesh, partition)
from meshcad_vtk.core.topology.mesh import FEMesh
from meshcad_vtk.errors import InputError, MeshcadWarning
from helpers import (HEX_EDGES, TET_EDGES, add_nodes, box_grid, hex_to_tets, triangle_normals,
                     tube_mesh)

SIZE = (1.0, 2.0, 1.5)


def _hex_box(n=(3, 2, 2), size=SIZE, origin=(0.0, 0.0, 0.0)):
    pts, hexes = box_grid(n, size, origin)
    return FEMesh(points=pts, cells={"hexahedron": hexes})


def _tet_box(n=(2, 2, 2), size=SIZE):
    pts, hexes = box_grid(n, size)
    return FEMesh(points=pts, cells={"tetra": hex_to_tets(pts, hexes)})


def _face_normal(face):
    n = triangle_normals(face.points, face.triangles).sum(axis=0)
    return n / np.linalg.norm(n)


def _side(face):
    """Box side of a planar face as (axis, +1/-1)."""
    n = _face_normal(face)
    ax = int(np.argmax(np.abs(n)))
    return ax, int(np.sign(n[ax]))


def _all_chains(faces):
    """Each chain once, keyed by (face pair, vertex tuple), with both faces' copies."""
    seen = {}
    for f in faces:
        for nb, chains in f.neighbours.items():
            for c in chains:
                seen.setdefault((tuple(sorted((f.id, nb))), tuple(c.tolist())), []).append(f.id)
    return seen


def _loop_area_vector(points):
    """Vector area of a closed polygon (points in order)."""
    return 0.5 * np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)


def _assert_box_topology(mesh, size=SIZE):
    b = boundary_surface(mesh)
    faces = faces_from_mesh(mesh)
    assert len(faces) == 6
    assert sorted(_side(f) for f in faces) == [(a, s) for a in range(3) for s in (-1, 1)]
    chains = _all_chains(faces)
    assert len(chains) == 12
    # Every chain is held, identically, by both faces it separates.
    assert all(sorted(ids) == list(key[0]) for key, ids in chains.items())
    labels = np.empty(len(b.triangles), dtype=np.int64)
    for f in faces:
        labels[f.triangle_index] = f.id
    corners = corner_vertices(b, labels)
    assert len(corners) == 8
    cp = b.points[corners]
    assert np.all(np.isclose(cp, 0.0) | np.isclose(cp, size))
    ends = {c[0] for _, c in chains} | {c[-1] for _, c in chains}
    assert ends == set(corners.tolist())
    for f in faces:
        assert len(f.neighbours) == 4 and all(len(v) == 1 for v in f.neighbours.values())
        assert len(f.loops) == 1 and not f.closed and f.body == 0
        loop = f.loops[0]
        assert loop[0] != loop[-1]
        # The loop turns counter-clockwise about the outward normal.
        assert np.dot(_loop_area_vector(f.points[loop]), _face_normal(f)) > 0
        ax, _ = _side(f)
        others = [a for a in range(3) if a != ax]
        perimeter = np.linalg.norm(np.diff(f.points[np.r_[loop, loop[:1]]], axis=0), axis=1).sum()
        assert perimeter == pytest.approx(2 * (size[others[0]] + size[others[1]]), rel=1e-12)
        np.testing.assert_array_equal(f.points, b.points[f.vertex_index])
        np.testing.assert_array_equal(f.vertex_index[f.triangles], b.triangles[f.triangle_index])
    return b, faces


def test_hex_box_six_faces():
    b, faces = _assert_box_topology(_hex_box())
    assert sum(len(f.triangles) for f in faces) == len(b.triangles)


def test_tet_box_six_faces():
    _assert_box_topology(_tet_box())


@pytest.mark.parametrize("kind", ["tetra10", "hexahedron20"])
def test_quadratic_boxes_keep_midside_nodes_in_chains(kind):
    n = (2, 2, 1)
    pts, hexes = box_grid(n, SIZE)
    if kind == "tetra10":
        pts, cells = add_nodes(pts, hex_to_tets(pts, hexes), TET_EDGES)
    else:
        pts, cells = add_nodes(pts, hexes, HEX_EDGES)
    b, faces = _assert_box_topology(FEMesh(points=pts, cells={kind: cells}))
    # A box edge along axis `ax` has n[ax] linear segments, so 2 n[ax] + 1 nodes.
    for _, chain in _all_chains(faces):
        d = b.points[chain[-1]] - b.points[chain[0]]
        ax = int(np.argmax(np.abs(d)))
        assert len(chain) == 2 * n[ax] + 1


def test_tube_inner_wall_is_one_face_with_two_loops():
    nt = 16
    mesh = tube_mesh(nt=nt)
    b = boundary_surface(mesh)
    faces = faces_from_mesh(mesh)
    assert len(faces) == 4
    radial = {}
    for f in faces:
        nz = _face_normal(f)[2]
        if abs(nz) > 0.99:
            radial["top" if nz > 0 else "bottom"] = f
        else:
            r = np.linalg.norm(f.points[:, :2], axis=1)
            radial["inner" if np.allclose(r, 1.0) else "outer"] = f
    assert set(radial) == {"top", "bottom", "inner", "outer"}
    inner, top, bottom = radial["inner"], radial["top"], radial["bottom"]
    assert len(inner.loops) == 2 and not inner.closed
    assert set(inner.neighbours) == {top.id, bottom.id}
    for nb in (top, bottom):
        (chain,) = inner.neighbours[nb.id]
        assert chain[0] == chain[-1] and len(chain) == nt + 1  # closed chain, no corner
        assert len(np.unique(chain)) == nt
        np.testing.assert_array_equal(chain, nb.neighbours[inner.id][0])
    assert len(corner_vertices(b, _labels(b, faces))) == 0
    # Top annulus: outer rim first, counter-clockwise about +z; the hole clockwise.
    outer_loop, hole = top.loops
    assert np.linalg.norm(top.points[outer_loop[0], :2]) == pytest.approx(2.0)
    assert _loop_area_vector(top.points[outer_loop])[2] > 0
    assert _loop_area_vector(top.points[hole])[2] < 0


def _labels(b, faces):
    labels = np.empty(len(b.triangles), dtype=np.int64)
    for f in faces:
        labels[f.triangle_index] = f.id
    return labels


def test_shell_patch_free_border():
    pts, hexes = box_grid((3, 2, 1), (1.5, 1.0, 1.0))
    quads = hexes[:, :4]
    used, inv = np.unique(quads, return_inverse=True)
    mesh = FEMesh(points=pts[used], cells={"quad": inv.reshape(quads.shape)})
    b = boundary_surface(mesh)
    (face,) = faces_from_mesh(mesh)
    assert set(face.neighbours) == {FREE_BORDER}
    assert len(face.neighbours[FREE_BORDER]) == 4  # split at the four 90-degree turns
    corners = b.points[corner_vertices(b, np.zeros(len(b.triangles), dtype=np.int64))]
    np.testing.assert_allclose(np.sort(corners[:, 0]), [0, 0, 1.5, 1.5])
    assert len(face.loops) == 1 and len(face.loops[0]) == 2 * (3 + 2)


def test_shell_two_patches_corner_where_free_border_meets_face_border():
    # An L-shaped shell: two flat strips at 90 degrees sharing one straight edge.
    pts = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0],
                    [0, 1, 1], [1, 1, 1], [2, 1, 1]], dtype=float)
    quads = np.array([[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]])
    mesh = FEMesh(points=pts, cells={"quad": quads})
    b = boundary_surface(mesh)
    faces = faces_from_mesh(mesh)
    assert len(faces) == 2
    for f in faces:
        other = [g.id for g in faces if g.id != f.id][0]
        assert set(f.neighbours) == {other, FREE_BORDER}
        (shared,) = f.neighbours[other]
        assert len(shared) == 3  # along y = 1, z = 0 from x = 0 to 2
        assert len(f.neighbours[FREE_BORDER]) == 3
    shared_ends = set(b.node_index[[shared[0], shared[-1]]].tolist())
    corners = set(b.node_index[corner_vertices(b, _labels(b, faces))].tolist())
    assert shared_ends == {3, 5} and shared_ends <= corners


def _tagged_tet_box(rng, drop=0):
    """Tet box whose boundary triangles are also given as surface cells carrying a
    gmsh:geometrical tag (11..16 by side), shuffled and with rotated node orders."""
    mesh = _tet_box()
    b = boundary_surface(mesh)
    tri = b.node_index[b.triangles]
    cen = b.points[b.triangles].mean(axis=1)
    nrm = triangle_normals(b.points, b.triangles)
    ax = np.argmax(np.abs(nrm), axis=1)
    side = 11 + 2 * ax + (nrm[np.arange(len(nrm)), ax] > 0)
    perm = rng.permutation(len(tri))[drop:]
    cells = tri[perm]
    roll = rng.integers(0, 3, len(cells))
    cells = np.stack([np.roll(c, r) for c, r in zip(cells, roll)])
    cells[::2] = cells[::2, ::-1]
    mesh.cells["triangle"] = cells
    mesh.cell_data["gmsh:geometrical"] = {"triangle": side[perm]}
    return mesh, side, cen


def test_gmsh_geometrical_tags_matched_by_node_sets():
    rng = np.random.default_rng(7)
    mesh, side, _ = _tagged_tet_box(rng)
    b = boundary_surface(mesh)
    labels, names = partition(b, mesh)
    np.testing.assert_array_equal(labels, side)
    assert names == {k: None for k in range(11, 17)}


def test_tags_beat_feature_angle():
    # Two sides carrying one tag stay one face although they meet at 90 degrees.
    rng = np.random.default_rng(1)
    mesh, side, _ = _tagged_tet_box(rng)
    tags = mesh.cell_data["gmsh:geometrical"]["triangle"]
    tags[tags == 13] = 11  # x = 0 and y = 0
    faces = faces_from_mesh(mesh)
    assert len(faces) == 5
    f11 = [f for f in faces if f.id == 11][0]
    assert len(f11.triangles) == np.count_nonzero(np.isin(side, (11, 13)))
    assert len(f11.loops) == 1 and len(f11.neighbours) == 4


def test_untagged_triangles_get_fresh_ids_with_warning():
    rng = np.random.default_rng(2)
    mesh, side, _ = _tagged_tet_box(rng, drop=3)
    b = boundary_surface(mesh)
    with pytest.warns(MeshcadWarning, match="3 of .* carry no 'gmsh:geometrical'"):
        labels, _ = partition(b, mesh)
    fresh = labels > 16
    assert fresh.sum() == 3
    np.testing.assert_array_equal(labels[~fresh], side[~fresh])


def test_disconnected_tag_is_split():
    rng = np.random.default_rng(4)
    mesh, side, _ = _tagged_tet_box(rng)
    tags = mesh.cell_data["gmsh:geometrical"]["triangle"]
    tags[tags == 16] = 15  # top and bottom: one tag, two regions
    b = boundary_surface(mesh)
    with pytest.warns(MeshcadWarning, match=r"\[15\] cover disconnected"):
        labels, _ = partition(b, mesh)
    assert len(np.unique(labels)) == 6
    assert len(np.unique(labels[side == 15])) == 1 and len(np.unique(labels[side == 16])) == 1
    assert np.unique(labels[side == 16])[0] != np.unique(labels[side == 15])[0]


def test_gmsh_physical_names_and_cell_sets():
    rng = np.random.default_rng(5)
    mesh, side, _ = _tagged_tet_box(rng)
    mesh.cell_data["gmsh:physical"] = mesh.cell_data.pop("gmsh:geometrical")
    mesh.field_data = {f"side{k}": np.array([k, 2]) for k in range(11, 17)}
    mesh.field_data["body"] = np.array([1, 3])
    b = boundary_surface(mesh)
    labels, names = partition(b, mesh)
    np.testing.assert_array_equal(labels, side)
    assert names == {k: f"side{k}" for k in range(11, 17)}

    # The same partition from Abaqus-style cell sets (a volume set is ignored).
    tags = mesh.cell_data.pop("gmsh:physical")["triangle"]
    mesh.cell_sets = {"SOLID": {"tetra": np.arange(len(mesh.cells["tetra"]))}}
    for k in range(11, 17):
        mesh.cell_sets[f"S{k}"] = {"triangle": np.flatnonzero(tags == k)}
    faces = faces_from_mesh(mesh)
    assert sorted(f.name for f in faces) == [f"S{k}" for k in range(11, 17)]
    for f in faces:
        assert np.all(side[f.triangle_index] == int(f.name[1:]))


def test_face_array_on_surface_and_on_volume_cells():
    rng = np.random.default_rng(6)
    mesh, side, _ = _tagged_tet_box(rng)
    mesh.cell_data["my_faces"] = {"triangle": mesh.cell_data["gmsh:geometrical"]["triangle"] - 10}
    mesh.cell_data["material"] = {"tetra": np.ones(len(mesh.cells["tetra"]), dtype=np.int64)}
    b = boundary_surface(mesh)
    labels, _ = partition(b, mesh, face_array="my_faces")
    np.testing.assert_array_equal(labels, side - 10)
    expected = r"volume cells \(tetra\).*body tag.*'gmsh:geometrical', 'my_faces'"
    with pytest.raises(InputError, match=expected):
        partition(b, mesh, face_array="material")
    with pytest.raises(InputError, match="no such cell array"):
        partition(b, mesh, face_array="nothing")


def test_two_boxes_two_bodies():
    p1, h1 = box_grid((2, 2, 2), (1.0, 1.0, 1.0))
    p2, h2 = box_grid((1, 2, 1), (1.0, 1.0, 1.0), origin=(3.0, 0.0, 0.0))
    mesh = FEMesh(points=np.vstack([p1, p2]), cells={"hexahedron": np.vstack([h1, h2 + len(p1)])})
    faces = faces_from_mesh(mesh)
    assert len(faces) == 12
    bodies = {}
    for f in faces:
        bodies.setdefault(f.body, []).append(f)
    assert sorted(bodies) == [0, 1]
    for fs in bodies.values():
        assert len(fs) == 6
        xs = np.concatenate([f.points[:, 0] for f in fs])
        assert xs.max() - xs.min() == pytest.approx(1.0)
        assert all(set(f.neighbours) <= {g.id for g in fs} for f in fs)


@pytest.mark.parametrize("bad", [0, 180, -5, 200, float("nan"), float("inf"), "30", True, None])
def test_feature_angle_validation(bad):
    mesh = _hex_box((1, 1, 1))
    b = boundary_surface(mesh)
    with pytest.raises(InputError, match="feature_angle"):
        partition(b, mesh, feature_angle=bad)


def test_feature_angle_controls_segmentation():
    mesh = tube_mesh(nt=16)  # neighbouring wall quads meet at 22.5 degrees
    assert len(faces_from_mesh(mesh, feature_angle=30.0)) == 4
    # Below 22.5 degrees the growth cuts each wall into its 16 strips; their nodes lie on
    # one cylinder, so they are one face again.
    from meshcad_vtk.core.topology import faces as faces_mod
    from meshcad_vtk.core.topology.boundary import MeshEdges

    b = boundary_surface(mesh)
    strips = faces_mod._grow(b, MeshEdges(b.triangles, len(b.points)),
                             np.ones(len(b.triangles), dtype=bool), np.cos(np.radians(20.0)))
    assert len(np.unique(strips)) == 2 + 2 * 16
    assert len(faces_from_mesh(mesh, feature_angle=20.0)) == 4
    # Nearly flat everywhere allowed: the whole closed surface is one face without border.
    # Star-shaped about its centre, it stays one face (a sphere base on natural bounds).
    mesh = _tet_box()
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshcadWarning)
        whole = faces_from_mesh(mesh, feature_angle=100.0)
    assert len(whole) == 1 and whole[0].closed and not whole[0].loops


def test_a_closed_face_no_sphere_or_torus_base_can_map_is_cut_in_two():
    """An L-shaped body taken as one face (feature angle above its 90 degree edges) is
    no star about its centroid, which lies in the notch, and no torus: no base maps it,
    and it has no loop to be trimmed by. It is cut in two across its longest axis."""
    pts, hexes = box_grid((4, 4, 1), (4.0, 4.0, 1.0))
    centre = pts[hexes].mean(axis=1)
    hexes = hexes[~((centre[:, 0] > 1.0) & (centre[:, 1] > 1.0))]
    mesh = FEMesh(points=pts, cells={"tetra": hex_to_tets(pts, hexes)})
    with pytest.warns(MeshcadWarning, match="no border"):
        halves = faces_from_mesh(mesh, feature_angle=100.0)
    assert len(halves) >= 2 and not any(f.closed for f in halves)
    assert all(len(f.loops) >= 1 for f in halves)
    assert sum(len(f.triangles) for f in halves) == len(boundary_surface(mesh).triangles)


def test_a_torus_stays_one_closed_face():
    """A torus is met once by the rays from its core circle: one face, no cut."""
    from helpers import torus_mesh

    pts, tri = torus_mesh()
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshcadWarning)
        faces = faces_from_mesh(FEMesh(points=pts, cells={"triangle": tri}))
    assert len(faces) == 1 and faces[0].closed and len(faces[0].triangles) == len(tri)


def _chamfered_cube(c=0.7):
    """Unit cube with the (1, 1, 1) corner cut off: tets from the centre to each fan
    triangle of the seven planar sides; the chamfer is one triangle."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, 0, 1],
                    [0, 1, 1], [1, 1, c], [1, c, 1], [c, 1, 1], [0.5, 0.5, 0.5]], dtype=float)
    P000, P100, P010, P001, P110, P101, P011, A, B, C, O = range(11)
    sides = [(P000, P010, P011, P001), (P000, P001, P101, P100), (P000, P100, P110, P010),
             (P100, P101, B, A, P110), (P010, P110, A, C, P011), (P001, P011, C, B, P101),
             (A, B, C)]
    tets = [(O, s[0], s[i], s[i + 1]) for s in sides for i in range(1, len(s) - 1)]
    return FEMesh(points=pts, cells={"tetra": np.array(tets)})


def test_one_triangle_chamfer_face_survives():
    mesh = _chamfered_cube()
    b = boundary_surface(mesh)
    p = b.points[b.triangles]
    vol = np.einsum("ij,ij->", p[:, 0], np.cross(p[:, 1], p[:, 2])) / 6.0
    assert vol == pytest.approx(1.0 - 0.3 ** 3 / 6.0, rel=1e-12)
    faces = faces_from_mesh(mesh)
    assert len(faces) == 7
    (chamfer,) = [f for f in faces if len(f.triangles) == 1]
    n = _face_normal(chamfer)
    np.testing.assert_allclose(n, np.ones(3) / np.sqrt(3), atol=1e-12)
    assert len(chamfer.loops) == 1 and len(chamfer.loops[0]) == 3
    assert len(chamfer.neighbours) == 3
    assert all(len(ch) == 1 and len(ch[0]) == 2 for ch in chamfer.neighbours.values())
    assert len(_all_chains(faces)) == 15  # 12 cube edges - 3 cut + 3 x 2 halves + 3 chamfer
    assert len(corner_vertices(b, _labels(b, faces))) == 10


def test_build_faces_validates_labels():
    mesh = _hex_box((1, 1, 1))
    b = boundary_surface(mesh)
    with pytest.raises(InputError, match="labels"):
        build_faces(b, np.zeros(3, dtype=np.int64))
    with pytest.raises(InputError, match=">= 0"):
        build_faces(b, np.full(len(b.triangles), -1))


def test_no_warning_without_tags():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        faces_from_mesh(_hex_box())
