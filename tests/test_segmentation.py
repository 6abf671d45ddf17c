"""Tagless segmentation: feature angle, then the curvature split at tangent junctions.

Synthetic surfaces built in code (a plane, a fillet and a plane; a cylinder; a sphere) and
the samples in sample_data/, whose *_tagged.vtu twins carry the true CAD faces.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from meshcad_vtk.core.topology.boundary import boundary_surface
from meshcad_vtk.core.topology.curvature import jet_curvatures, split_by_label, triangle_curvatures
from meshcad_vtk.core.topology.faces import faces_from_mesh, partition
from meshcad_vtk.core.topology.mesh import FEMesh
from meshcad_vtk.core.topology.segment import curvature_split
from meshcad_vtk.errors import InputError
from meshcad_vtk.io import read_fe

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"


# --------------------------------------------------------------------------------------
# Synthetic surfaces
# --------------------------------------------------------------------------------------
def _grid_triangles(nu, nv, rng=None):
    """Triangles of an nu x nv node grid (index i * nv + j), diagonals random if rng."""
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    b, c, d = a + nv, a + nv + 1, a + 1
    flip = np.zeros(len(a), dtype=bool) if rng is None else rng.random(len(a)) < 0.5
    t1 = np.where(flip[:, None], np.column_stack([a, b, d]), np.column_stack([a, b, c]))
    t2 = np.where(flip[:, None], np.column_stack([b, c, d]), np.column_stack([a, c, d]))
    return np.vstack([t1, t2])


def _fillet_profile(s, r, flat):
    """Point at arc length ``s`` on the profile: the plane z = 0 for x in [-flat, 0], a
    quarter circle of radius ``r`` (centre (0, r)), then the plane x = r up to z = r + flat.
    Returns (x, z) and the profile's total length."""
    arc = 0.5 * np.pi * r
    x = np.where(s < flat, s - flat, 0.0)
    z = np.zeros_like(s)
    on_arc = (s >= flat) & (s <= flat + arc)
    th = (s - flat) / r
    x = np.where(on_arc, r * np.sin(th), x)
    z = np.where(on_arc, r - r * np.cos(th), z)
    up = s > flat + arc
    x = np.where(up, r, x)
    z = np.where(up, r + (s - flat - arc), z)
    return x, z, 2 * flat + arc


def fillet_shell(r=3.0, flat=12.0, width=20.0, h=1.0, jitter=0.0, seed=0, scale=1.0):
    """Plane + quarter-cylinder fillet + plane as a triangle shell (tangent junctions).

    With ``jitter`` the nodes move along the surface by up to ``jitter * h`` (the tangent
    lines then lie between mesh rows). Returns (mesh, s) with each node's arc length ``s``
    along the profile.
    """
    rng = np.random.default_rng(seed)
    total = 2 * flat + 0.5 * np.pi * r
    ns = int(round(total / h)) + 1
    ny = int(round(width / h)) + 1
    s, y = np.meshgrid(np.linspace(0, total, ns), np.linspace(0, width, ny), indexing="ij")
    if jitter:
        inner_s = (s > 0) & (s < total)
        inner_y = (y > 0) & (y < width)
        s = s + np.where(inner_s, rng.uniform(-jitter, jitter, s.shape) * h, 0.0)
        y = y + np.where(inner_y, rng.uniform(-jitter, jitter, y.shape) * h, 0.0)
    x, z, _ = _fillet_profile(s.ravel(), r, flat)
    pts = np.column_stack([x, y.ravel(), z]) * scale
    tri = _grid_triangles(ns, ny, rng if jitter else None)
    # Outward (the convex side faces -x, +z): normals of the z = 0 plane point down.
    tri = tri[:, ::-1] if _normal_z(pts, tri[0]) > 0 else tri
    return FEMesh(points=pts, cells={"triangle": tri}), s.ravel()


def _normal_z(pts, t):
    return np.cross(pts[t[1]] - pts[t[0]], pts[t[2]] - pts[t[0]])[2]


def cylinder_shell(r=5.0, length=20.0, n=32, seed=0):
    rng = np.random.default_rng(seed)
    nz = int(round(length / (2 * np.pi * r / n))) + 1
    th, z = np.meshgrid(np.arange(n) * 2 * np.pi / n, np.linspace(0, length, nz), indexing="ij")
    pts = np.column_stack([r * np.cos(th.ravel()), r * np.sin(th.ravel()), z.ravel()])
    tri = _grid_triangles(n + 1, nz, rng)
    tri = np.where(tri >= n * nz, tri - n * nz, tri)  # close the seam
    return FEMesh(points=pts, cells={"triangle": tri})


def sphere_shell(r=5.0, level=3):
    """Icosphere: a subdivided icosahedron projected on the sphere."""
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                 dtype=float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    for _ in range(level):
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        inv = inv.ravel()
        mid = len(v) + inv.reshape(3, -1).T  # columns: mid of (0,1), (1,2), (2,0)
        v = np.vstack([v, v[uniq].mean(axis=1)])
        a, b, c = f.T
        ab, bc, ca = mid.T
        f = np.vstack([np.column_stack(x) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c),
                                                      (ab, bc, ca))])
    v = r * v / np.linalg.norm(v, axis=1, keepdims=True)
    return FEMesh(points=v, cells={"triangle": f})


# --------------------------------------------------------------------------------------
# Curvature estimates
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("rings", [1, 2])
def test_curvatures_of_cylinder_and_sphere(rings):
    for mesh, expect in ((cylinder_shell(r=5.0), (0.2, 0.0)), (sphere_shell(r=5.0), (0.2, 0.2))):
        b = boundary_surface(mesh)
        nrm, k1, k2 = jet_curvatures(b.points, b.triangles, rings=rings)
        t1, t2 = triangle_curvatures(b.points, b.triangles, nrm)
        # Outward normals: convex curvature is positive. The cylinder's rims see one side
        # only and are left out.
        z = b.points[:, 2]
        inner = (z > z.min() + 2) & (z < z.max() - 2) if expect[1] == 0.0 else z == z
        assert np.isfinite(k1).all() and np.isfinite(k2).all()
        np.testing.assert_allclose(np.median(k1[inner]), expect[0], rtol=0.05)
        np.testing.assert_allclose(np.median(k2[inner]), expect[1], atol=0.01)
        np.testing.assert_allclose(np.median(t1), expect[0], rtol=0.01)
        np.testing.assert_allclose(np.median(t2), expect[1], atol=0.002)


def test_split_by_label_duplicates_shared_nodes():
    tri = np.array([[0, 1, 2], [2, 1, 3]])
    new, node = split_by_label(tri, np.array([0, 1]))
    np.testing.assert_array_equal(node[new], tri)
    assert len(node) == 6 and len(np.intersect1d(new[0], new[1])) == 0


# --------------------------------------------------------------------------------------
# Synthetic segmentation
# --------------------------------------------------------------------------------------
def _face_of_node_s(s, r, flat):
    """0 lower plane, 1 fillet, 2 upper plane, from the profile arc length."""
    arc = 0.5 * np.pi * r
    return np.where(s < flat, 0, np.where(s <= flat + arc, 1, 2))


@pytest.mark.parametrize("jitter, seed", [(0.0, 0), (0.2, 0), (0.2, 1), (0.2, 2), (0.2, 3)])
def test_plane_fillet_plane_splits_into_three(jitter, seed):
    r, flat, h = 3.0, 12.0, 0.5
    mesh, s = fillet_shell(r=r, flat=flat, h=h, jitter=jitter, seed=seed)
    b = boundary_surface(mesh)
    assert len(faces_from_mesh(mesh, curvature_split=False)) == 1  # no dihedral angle
    faces = faces_from_mesh(mesh)
    assert len(faces) == 3
    # Each face is one true face up to the row of triangles that straddles its tangent
    # line (the line lies between mesh rows): a misplaced triangle's centroid lies within
    # one row of a tangent line, and at most that row is misplaced.
    s_node = s[b.node_index]
    s_tri = s_node[b.triangles].mean(axis=1)
    truth = _face_of_node_s(s_tri, r, flat)
    lines = np.array([flat, flat + 0.5 * np.pi * r])
    for f in faces:
        own = truth[f.triangle_index]
        wrong = f.triangle_index[own != np.bincount(own).argmax()]
        assert len(wrong) <= 2 * 2 * np.ptp(b.points[:, 1]) / h * (1 + jitter)
        assert np.all(np.abs(s_tri[wrong, None] - lines).min(axis=1) <= h * (1 + jitter))
    # The split lines are smooth chains along the tangent lines: every chain node within
    # a mesh row of the line, few corners (a chain breaks where it turns by more than 60
    # degrees) and no teeth (the chains barely longer than the line).
    width = np.ptp(b.points[:, 1])
    fillet = min(faces, key=lambda f: abs(np.mean(truth[f.triangle_index]) - 1))
    assert set(fillet.neighbours) - {-1} == {f.id for f in faces} - {fillet.id}
    for nb, chains in fillet.neighbours.items():
        if nb < 0:
            continue
        other = next(f for f in faces if f.id == nb)
        line = lines[0] if np.bincount(truth[other.triangle_index]).argmax() == 0 else lines[1]
        assert len(chains) <= (1 if jitter == 0 else 3)
        nodes = np.concatenate(chains)
        assert np.abs(s_node[nodes] - line).max() <= h * (1 + jitter)
        length = sum(np.linalg.norm(np.diff(b.points[c], axis=0), axis=1).sum() for c in chains)
        assert width <= length <= 1.1 * width


@pytest.mark.parametrize("r, jitter, seed", [(2.0, 0.0, 0), (2.5, 0.0, 0), (3.0, 0.0, 0),
                                          (2.0, 0.2, 1), (2.5, 0.2, 2)])
def test_fillet_one_element_wide_is_a_face(r, jitter, seed):
    """A fillet of radius about one element, cut along its middle by the feature angle:
    no triangle reads its curvature, but its middle nodes lie on neither plane."""
    h, flat = 2.0, 12.0
    mesh, s = fillet_shell(r=r, flat=flat, h=h, jitter=jitter, seed=seed)
    b = boundary_surface(mesh)
    assert len(faces_from_mesh(mesh, curvature_split=False)) == 2
    faces = faces_from_mesh(mesh)
    assert len(faces) == 3
    s_tri = s[b.node_index][b.triangles].mean(axis=1)
    # The middle face is the fillet: its triangles reach at most a row past its tangent
    # lines, and every triangle between the tangent lines is in it.
    arc = 0.5 * np.pi * r
    middle = min(faces, key=lambda f: abs(s_tri[f.triangle_index].mean() - (flat + arc / 2)))
    mine = np.zeros(len(b.triangles), dtype=bool)
    mine[middle.triangle_index] = True
    assert np.all((s_tri[mine] > flat - h) & (s_tri[mine] < flat + arc + h))
    assert np.all(mine[(s_tri > flat + 0.2 * h) & (s_tri < flat + arc - 0.2 * h)])


def test_sharp_edge_nodes_lie_on_both_faces():
    """A sharp corner (no fillet): every border node lies on a plane beside it (both,
    where the crease runs along a row of nodes), so there is no blend, at any scale."""
    from meshcad_vtk.core.topology.blends import BLEND_OFFSET, border_offsets

    for scale in (1.0, 1000.0):
        mesh, _ = fillet_shell(r=1e-3, flat=12.0, h=2.0, jitter=0.2, seed=3, scale=scale)
        b = boundary_surface(mesh)
        labels, _ = partition(b, mesh)
        assert len(np.unique(labels)) == 2
        node, region, offset, _ = border_offsets(b.points, b.triangles, labels)
        ok = ~np.isnan(offset)
        least = np.full(len(b.points), np.inf)
        np.minimum.at(least, node[ok], offset[ok])
        measured = least[np.isfinite(least)]
        assert len(measured) > 10 and measured.max() < 0.1 * BLEND_OFFSET


def test_scale_invariance():
    mm, _ = fillet_shell(jitter=0.3, seed=5)
    m, _ = fillet_shell(jitter=0.3, seed=5, scale=1000.0)
    lab_mm, _ = partition(boundary_surface(mm), mm)
    lab_m, _ = partition(boundary_surface(m), m)
    assert len(np.unique(lab_mm)) == 3
    np.testing.assert_array_equal(lab_mm, lab_m)


@pytest.mark.parametrize("make", [cylinder_shell, sphere_shell])
def test_cylinder_and_sphere_do_not_split(make):
    mesh = make()
    b = boundary_surface(mesh)
    # Constant curvature: the curvature split finds nothing to split.
    one = curvature_split(b.points, b.triangles, np.zeros(len(b.triangles), dtype=np.int64))
    assert np.all(one == 0)
    # Nor the partition: one face (the sphere's has no border, and stays one face on its
    # sphere base).
    (face,) = faces_from_mesh(mesh)
    assert len(face.triangles) == len(b.triangles)
    assert face.closed == (make is sphere_shell)


def test_curvature_split_validation():
    mesh, _ = fillet_shell()
    with pytest.raises(InputError, match="curvature_split"):
        partition(boundary_surface(mesh), mesh, curvature_split="yes")


def test_split_stays_inside_given_regions_and_connected():
    mesh, _ = fillet_shell(jitter=0.2, seed=2)
    b = boundary_surface(mesh)
    y = b.points[b.triangles].mean(axis=1)[:, 1]
    regions = (y > 10.0).astype(np.int64)
    new = curvature_split(b.points, b.triangles, regions)
    for lab in np.unique(new):
        assert len(np.unique(regions[new == lab])) == 1
    assert len(np.unique(new)) == 6  # three faces on each half
    # An inactive region (a tagged face, say) comes back whole.
    new = curvature_split(b.points, b.triangles, regions, active=regions == 1)
    assert len(np.unique(new[regions == 0])) == 1
    assert len(np.unique(new[regions == 1])) == 3


# --------------------------------------------------------------------------------------
# Samples: tagless vs tagged
# --------------------------------------------------------------------------------------
def _manifest_rows():
    path = SAMPLES / "manifest.json"
    return json.loads(path.read_text())["files"] if path.exists() else []


PAIRS = [r["file"] for r in _manifest_rows()
         if r["readable_by_read_fe"] and not r["tagged"]]

# What the split finds (tagged face count is the manifest's expected_faces). The pipe
# bend's torus bends continue into straight cylinders of the same tube radius (outside the
# leg and in the bore): on the bends' flanks the curvature is continuous across those
# seams, so each pair stays one face and the best reachable count is 13 - 2 = 11. The
# split's cut through the bore's bend parts no two simple surfaces (neither piece is a
# cylinder or a torus), so the junction check joins it again (10 faces, purity 0.81 and
# 0.84 measured): the price of not over-cutting freeform faces, which on the held-out
# corpus seed gains more (78 of 100 untagged parts with the CAD's face count, 76 without).
MIN_FACES = {"pipe_bend": 10, "l_bracket": 14}
MIN_PURITY = {"pipe_bend": 0.80, "l_bracket": 0.98}
MIN_COVERAGE = {"pipe_bend": 0.97, "l_bracket": 0.97}


def overlap(found: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(purity, coverage): the share of triangles in the best-overlapping true face of
    their found face, and in the best-overlapping found face of their true face."""
    _, fi = np.unique(found, return_inverse=True)
    _, ti = np.unique(truth, return_inverse=True)
    table = np.zeros((fi.max() + 1, ti.max() + 1), dtype=np.int64)
    np.add.at(table, (fi.ravel(), ti.ravel()), 1)
    return table.max(axis=1).sum() / len(found), table.max(axis=0).sum() / len(found)


@pytest.mark.parametrize("name", PAIRS, ids=PAIRS)
def test_tagless_segmentation_matches_tags(name):
    row = next(r for r in _manifest_rows() if r["file"] == name)
    mesh = read_fe(SAMPLES / name)
    tagged = read_fe(SAMPLES / name.replace(".vtu", "_tagged.vtu"))
    b, bt = boundary_surface(mesh), boundary_surface(tagged)
    # The same nodes, the same boundary triangles in the same order.
    np.testing.assert_array_equal(b.triangles, bt.triangles)
    np.testing.assert_array_equal(b.points, bt.points)
    truth, _ = partition(bt, tagged, face_array="face_id")
    assert len(np.unique(truth)) == row["expected_faces"]

    dihedral, _ = partition(b, mesh, curvature_split=False)
    found, _ = partition(b, mesh)
    n_found = len(np.unique(found))
    assert len(np.unique(dihedral)) < n_found
    assert MIN_FACES[row["part"]] <= n_found <= row["expected_faces"]
    # The split refines the feature-angle regions: it never crosses a sharp edge.
    for lab in np.unique(found):
        assert len(np.unique(dihedral[found == lab])) == 1
    purity, coverage = overlap(found, truth)
    assert purity >= MIN_PURITY[row["part"]]
    assert coverage >= MIN_COVERAGE[row["part"]]
    # It beats the feature angle alone by a clear margin.
    assert purity > overlap(dihedral, truth)[0] + 0.05


def test_sharp_edged_block_keeps_its_seven_faces():
    row = next(r for r in _manifest_rows() if r["file"] == "block_hole_ccx.frd")
    mesh = read_fe(SAMPLES / row["file"])
    b = boundary_surface(mesh)
    dihedral, _ = partition(b, mesh, curvature_split=False)
    found, _ = partition(b, mesh)
    assert len(np.unique(found)) == len(np.unique(dihedral)) == row["expected_faces"]
    assert overlap(found, dihedral) == (1.0, 1.0)


def test_sample_segmentation_is_scale_free():
    mesh = read_fe(SAMPLES / "l_bracket_tet4.vtu")
    b = boundary_surface(mesh)
    mm = curvature_split(b.points, b.triangles, partition(b, mesh, curvature_split=False)[0])
    m = curvature_split(b.points * 1e-3, b.triangles,
                        partition(b, mesh, curvature_split=False)[0])
    np.testing.assert_array_equal(mm, m)


def test_split_cost_on_largest_sample():
    mesh = read_fe(SAMPLES / "pipe_bend_tet10.vtu")
    b = boundary_surface(mesh)
    dihedral, _ = partition(b, mesh, curvature_split=False)
    t0 = time.perf_counter()
    curvature_split(b.points, b.triangles, dihedral)
    assert time.perf_counter() - t0 < 5.0  # about 0.1-0.3 s measured (9k triangles)


def test_narrow_fillet_takes_its_border_normals_from_its_planes():
    # A fillet two elements wide has one row of nodes off its tangent lines: its own jets
    # lean across it and tilt its border normals (measured 4-22 degrees), where the planes
    # beside it know the shared (G1) normal exactly. fit_faces hands the fillet theirs.
    from meshcad_vtk.core.edges import edge_chains
    from meshcad_vtk.core.model import _tangent_normals
    from meshcad_vtk.core.topology.normals import quadric_normals

    r = 2.0
    h = 0.25 * np.pi * r  # the arc is two elements; a tangent line is a row of nodes
    flat = 4 * h
    mesh, s = fillet_shell(r=r, flat=flat, width=6 * h, h=h)
    tri = mesh.cells["triangle"]
    tags = _face_of_node_s(s[tri].mean(axis=1), r, flat) + 1
    tagged = FEMesh(points=mesh.points, cells=mesh.cells,
                    cell_data={"face_id": {"triangle": tags}})
    faces = faces_from_mesh(tagged, face_array="face_id")
    chains = edge_chains(faces, feature_angle=30.0)
    i = next(k for k, f in enumerate(faces) if np.all(tags[f.triangle_index] == 2))
    fillet = faces[i]
    given = _tangent_normals(i, faces, chains)
    assert given is not None
    rows, normals = given
    node_s = s[fillet.vertex_index]
    lower = np.abs(node_s - flat) < 1e-9
    upper = np.abs(node_s - flat - 0.5 * np.pi * r) < 1e-9
    assert np.all(lower[rows] | upper[rows])
    assert len(rows) >= 0.6 * (lower | upper).sum()
    # Exact normals on the tangent lines: the planes' (z = 0, then x = r), up to sign.
    exact = np.where(lower[rows, None], [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])

    def err(n):
        return np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", n, exact)), 0, 1)))

    assert err(quadric_normals(fillet.points, fillet.triangles)[rows]).max() > 10.0
    assert err(normals).max() < 0.1
    # The planes keep their own jets, which have more support than the fillet's, except
    # perhaps at a corner with the free border (measured: one node each).
    for k, f in enumerate(faces):
        if k != i and (got := _tangent_normals(k, faces, chains)) is not None:
            width = np.ptp(f.points[:, 1])
            y = f.points[got[0], 1]
            assert np.all((y < 1e-9) | (y > width - 1e-9))
