"""Exodus II: every time step, component vectors, element types, side sets, broken files.

Files are written into tmp_path by :func:`write_exodus` below, which lays out the netCDF
variables as the Exodus II API does (classic 64-bit offset by default, netCDF-4 on
request), or by meshio's own Exodus writer.
"""

from __future__ import annotations

import sys

import meshio
import numpy as np
import pytest

netCDF4 = pytest.importorskip("netCDF4")

from meshcad_vtk.core.topology.faces import faces_from_mesh  # noqa: E402
from meshcad_vtk.errors import (  # noqa: E402
    FieldError,
    InputError,
    MeshcadWarning,
    MeshReadError,
    MeshTopologyError,
)
from meshcad_vtk.io import SUPPORTED_EXTENSIONS, read_fe  # noqa: E402
from meshcad_vtk.io.exodus import (  # noqa: E402
    BLOCK_ID,
    SIDE_SET_ID,
    assemble_components,
    cell_type,
)

TOL = 1e-12

# A 2 x 1 x 1 box: two hexes (block 10) side by side, and a tetra (block 20) on nodes of
# the first hex, so two element types share nodes; node 12 is used by nothing.
BOX = np.array([[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0, 2.0)]
               + [[9.0, 9.0, 9.0]])
HEXES = np.array([[0, 1, 4, 3, 6, 7, 10, 9], [1, 2, 5, 4, 7, 8, 11, 10]])
TETS = np.array([[0, 1, 3, 6]])
TIMES = np.array([0.0, 0.5, 1.25])


def disp(k: int) -> np.ndarray:
    """The known displacement of step k: (13, 3), different per step and per node."""
    rng = np.random.default_rng(100 + k)
    return rng.uniform(-0.05, 0.05, size=BOX.shape) * (k + 1)


def _chars(var, names):
    var.set_auto_mask(False)
    for i, name in enumerate(names):
        for j, c in enumerate(name.encode()):
            var[i, j] = bytes([c])


def write_exodus(path, points, blocks, *, times=(), nodal=None, elem_vars=None,
                 side_sets=(), fmt="NETCDF3_64BIT_OFFSET", coord="split", old_nodal=False):
    """Write an Exodus II file the way the Exodus API lays it out in netCDF.

    blocks : list of (elem_type, (m, k) 0-based connectivity in Exodus order, id, name)
    nodal : dict name -> (n_steps, n_nodes) values
    elem_vars : dict name -> {block index: (n_steps, m)}
    side_sets : list of (id, name, elements 1-based, sides 1-based)
    """
    nodal = nodal or {}
    elem_vars = elem_vars or {}
    with netCDF4.Dataset(str(path), "w", format=fmt) as nc:
        nc.title = "meshcad test"
        nc.api_version = np.float32(8.03)
        nc.version = np.float32(8.03)
        nc.floating_point_word_size = np.int32(8)
        nc.file_size = np.int32(1)
        n, dim = points.shape
        nc.createDimension("len_string", 33)
        nc.createDimension("len_name", 33)
        nc.createDimension("len_line", 81)
        nc.createDimension("four", 4)
        nc.createDimension("num_dim", dim)
        nc.createDimension("num_nodes", n)
        nc.createDimension("num_elem", sum(len(b[1]) for b in blocks))
        nc.createDimension("num_el_blk", len(blocks))
        nc.createDimension("time_step", None)
        t = nc.createVariable("time_whole", "f8", ("time_step",))
        t[:] = np.asarray(times, dtype=float)
        _chars(nc.createVariable("coor_names", "S1", ("num_dim", "len_name")), "XYZ"[:dim])
        if coord == "split":
            for a in range(dim):
                nc.createVariable("coord" + "xyz"[a], "f8", ("num_nodes",))[:] = points[:, a]
        else:
            nc.createVariable("coord", "f8", ("num_dim", "num_nodes"))[:] = points.T
        nc.createVariable("eb_status", "i4", ("num_el_blk",))[:] = 1
        prop = nc.createVariable("eb_prop1", "i4", ("num_el_blk",))
        prop.setncattr("name", "ID")
        prop[:] = [b[2] for b in blocks]
        _chars(nc.createVariable("eb_names", "S1", ("num_el_blk", "len_name")),
               [b[3] for b in blocks])
        for i, (etype, conn, _, _) in enumerate(blocks, start=1):
            nc.createDimension(f"num_el_in_blk{i}", len(conn))
            nc.createDimension(f"num_nod_per_el{i}", conn.shape[1])
            c = nc.createVariable(f"connect{i}", "i4", (f"num_el_in_blk{i}", f"num_nod_per_el{i}"))
            c.elem_type = etype
            c[:] = conn + 1
        if side_sets:
            nc.createDimension("num_side_sets", len(side_sets))
            nc.createVariable("ss_status", "i4", ("num_side_sets",))[:] = 1
            p = nc.createVariable("ss_prop1", "i4", ("num_side_sets",))
            p.setncattr("name", "ID")
            p[:] = [s[0] for s in side_sets]
            _chars(nc.createVariable("ss_names", "S1", ("num_side_sets", "len_name")),
                   [s[1] for s in side_sets])
            for j, (_, _, elems, sides) in enumerate(side_sets, start=1):
                nc.createDimension(f"num_side_ss{j}", len(elems))
                nc.createVariable(f"elem_ss{j}", "i4", (f"num_side_ss{j}",))[:] = elems
                nc.createVariable(f"side_ss{j}", "i4", (f"num_side_ss{j}",))[:] = sides
        if nodal:
            nc.createDimension("num_nod_var", len(nodal))
            _chars(nc.createVariable("name_nod_var", "S1", ("num_nod_var", "len_name")),
                   list(nodal))
            if old_nodal:
                v = nc.createVariable("vals_nod_var", "f8", ("time_step", "num_nod_var",
                                                             "num_nodes"))
                v[:] = np.stack(list(nodal.values()), axis=1)
            else:
                for j, values in enumerate(nodal.values(), start=1):
                    nc.createVariable(f"vals_nod_var{j}", "f8",
                                      ("time_step", "num_nodes"))[:] = values
        if elem_vars:
            nc.createDimension("num_elem_var", len(elem_vars))
            _chars(nc.createVariable("name_elem_var", "S1", ("num_elem_var", "len_name")),
                   list(elem_vars))
            for j, per_block in enumerate(elem_vars.values(), start=1):
                for b, values in per_block.items():
                    nc.createVariable(f"vals_elem_var{j}eb{b + 1}", "f8",
                                      ("time_step", f"num_el_in_blk{b + 1}"))[:] = values


def _components(stem_x, stem_y, stem_z, steps=range(3)):
    u = np.stack([disp(k) for k in steps])
    return {stem_x: u[:, :, 0], stem_y: u[:, :, 1], stem_z: u[:, :, 2]}


@pytest.fixture
def series(tmp_path):
    """Hexes + a tet, 3 time steps of DISPLX/DISPLY/DISPLZ, a temperature and a stress."""
    p = tmp_path / "box.e"
    nodal = {"TEMP": np.stack([np.full(len(BOX), 20.0 + k) for k in range(3)]),
             **_components("DISPLX", "DISPLY", "DISPLZ")}
    write_exodus(p, BOX, [("HEX8", HEXES, 10, "solid"), ("TETRA", TETS, 20, "")],
                 times=TIMES, nodal=nodal,
                 elem_vars={"VON_MISES": {0: np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])}})
    return p


# ---------------------------------------------------------------------------------------
# Time steps
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("step", [0, 1, 2, -1, -2, -3])
def test_each_step_is_coordinates_plus_its_displacement(series, step):
    m = read_fe(series, step=step)
    k = step % 3
    assert m.displacement == "DISPL"
    np.testing.assert_allclose(m.reference_points, BOX[m.node_ids], atol=TOL)
    np.testing.assert_allclose(m.points, BOX[m.node_ids] + disp(k)[m.node_ids], atol=TOL)
    assert m.time == pytest.approx(TIMES[k])
    np.testing.assert_allclose(m.point_data["TEMP"], 20.0 + k, atol=TOL)
    np.testing.assert_allclose(m.cell_data["VON_MISES"]["hexahedron"], [2 * k + 1, 2 * k + 2])
    assert np.isnan(m.cell_data["VON_MISES"]["tetra"]).all()  # the tet block has none


def test_default_is_the_last_step_and_scale_applies(series):
    last = read_fe(series)
    np.testing.assert_allclose(last.points, read_fe(series, step=2).points, atol=TOL)
    half = read_fe(series, scale=0.5)
    np.testing.assert_allclose(half.points, BOX[:12] + 0.5 * disp(2)[:12], atol=TOL)
    assert np.array_equal(last.node_ids, np.arange(12))  # node 12 is used by no cell


@pytest.mark.parametrize("step", [3, -4, 100])
def test_step_out_of_range(series, step):
    with pytest.raises(InputError, match=r"3 time steps; use 0\.\.2"):
        read_fe(series, step=step)


@pytest.mark.parametrize("step", [1.0, "1", True])
def test_step_must_be_an_integer(series, step):
    with pytest.raises(InputError, match="integer time-step index"):
        read_fe(series, step=step)


def test_mesh_without_time_steps_is_a_single_state(tmp_path):
    p = tmp_path / "mesh.g"
    write_exodus(p, BOX, [("HEX", HEXES, 1, "")])
    for step in (None, 0, -1):
        with pytest.warns(MeshcadWarning, match="no displacement"):
            m = read_fe(p, step=step)
        np.testing.assert_allclose(m.points, BOX[:12], atol=TOL)
        assert m.time is None and m.reference_points is None
    with pytest.raises(InputError, match="single state"):
        read_fe(p, step=1)


@pytest.mark.parametrize("fmt", ["NETCDF3_CLASSIC", "NETCDF3_64BIT_DATA", "NETCDF4",
                                 "NETCDF4_CLASSIC"])
def test_old_layout_and_other_netcdf_formats(tmp_path, fmt):
    """``coord`` (num_dim, num_nodes) and ``vals_nod_var`` (time, var, node)."""
    p = tmp_path / "old.exo"
    write_exodus(p, BOX, [("HEX8", HEXES, 1, "")], times=TIMES, fmt=fmt, coord="joined",
                 old_nodal=True, nodal=_components("DISP_X", "DISP_Y", "DISP_Z"))
    for k in range(3):
        m = read_fe(p, step=k)
        assert m.displacement == "DISP"
        np.testing.assert_allclose(m.points, BOX[:12] + disp(k)[:12], atol=TOL)


# ---------------------------------------------------------------------------------------
# Components -> vectors
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("names, stem", [
    (("DISPLX", "DISPLY", "DISPLZ"), "DISPL"),
    (("DISP_X", "DISP_Y", "DISP_Z"), "DISP"),
    (("disp_x", "disp_y", "disp_z"), "disp"),
    (("displacement_x", "displacement_y", "displacement_z"), "displacement"),
    (("DISPLACEMENT_X", "DISPLACEMENT_Y", "DISPLACEMENT_Z"), "DISPLACEMENT"),
])
def test_component_styles_are_joined_and_detected(tmp_path, names, stem):
    p = tmp_path / "c.exo"
    write_exodus(p, BOX, [("HEX8", HEXES, 1, "")], times=TIMES[:2],
                 nodal=_components(*names, steps=range(2)))
    m = read_fe(p)
    assert m.displacement == stem
    assert m.point_data[stem].shape == (12, 3)
    assert not set(names) & set(m.point_data)
    np.testing.assert_allclose(m.points - m.reference_points, disp(1)[:12], atol=TOL)


def test_assemble_components_rules():
    n = 4
    v = {name: np.full(n, float(i)) for i, name in enumerate(
        ["VELX", "VELZ", "VELY", "ACC_X", "ACC_Y", "MAX", "S", "SX", "SY", "SZ",
         "X", "Y", "Z"])}
    out = assemble_components(list(v), list(v.values()))
    # VEL: components found in any order, stacked as X, Y, Z where VELX stood.
    np.testing.assert_array_equal(out["VEL"], np.column_stack([v["VELX"], v["VELY"],
                                                               v["VELZ"]]))
    assert list(out)[0] == "VEL"
    # ACC has no Z in 3-D, MAX is not a component, S is taken, "" is no name.
    for kept in ("ACC_X", "ACC_Y", "MAX", "S", "SX", "SY", "SZ", "X", "Y", "Z"):
        assert out[kept].shape == (n,)
    assert "ACC" not in out
    out2 = assemble_components(["ACC_X", "ACC_Y"], [v["ACC_X"], v["ACC_Y"]], num_dim=2)
    assert out2["ACC"].shape == (n, 2)


def test_two_dimensional_model(tmp_path):
    p = tmp_path / "plate.exo"
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [2.0, 0.5]])
    u = np.array([[[0.0, 0.0], [0.1, 0.0], [0.1, 0.2], [0.0, 0.2], [0.3, 0.1]]])
    write_exodus(p, pts, [("QUAD4", np.array([[0, 1, 2, 3]]), 1, ""),
                          ("TRI3", np.array([[1, 4, 2]]), 2, "")],
                 times=[1.0], nodal={"DISPLX": u[:, :, 0], "DISPLY": u[:, :, 1]})
    m = read_fe(p)
    assert m.displacement == "DISPL"
    np.testing.assert_allclose(m.points[:, :2], pts + u[0], atol=TOL)
    np.testing.assert_allclose(m.points[:, 2], 0.0, atol=TOL)


# ---------------------------------------------------------------------------------------
# Element types and node order
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("elem_type, nodes, expected", [
    ("TETRA", 4, "tetra"), ("TETRA4", 4, "tetra"), ("TET4", 4, "tetra"),
    ("tetra", 4, "tetra"), ("TETRA10", 10, "tetra10"), ("TETRA", 10, "tetra10"),
    ("HEX", 8, "hexahedron"), ("HEX8", 8, "hexahedron"), ("HEXAHEDRON", 8, "hexahedron"),
    ("HEX20", 20, "hexahedron20"), ("HEX27", 27, "hexahedron27"),
    ("WEDGE", 6, "wedge"), ("WEDGE15", 15, "wedge15"), ("PYRAMID", 5, "pyramid"),
    ("PYRAMID13", 13, "pyramid13"),
    ("TRI", 3, "triangle"), ("TRI3", 3, "triangle"), ("TRISHELL", 3, "triangle"),
    ("TRISHELL6", 6, "triangle6"), ("TRIANGLE", 3, "triangle"), ("TRI7", 7, "triangle7"),
    ("QUAD", 4, "quad"), ("QUAD4", 4, "quad"), ("SHELL4", 4, "quad"), ("SHELL", 4, "quad"),
    ("QUAD8", 8, "quad8"), ("SHELL9", 9, "quad9"),
    ("BEAM", 2, "line"), ("BAR2", 2, "line"), ("TRUSS", 2, "line"), ("SHELL2", 2, "line"),
    ("SPHERE", 1, "vertex"),
])
def test_element_type_names(elem_type, nodes, expected):
    assert cell_type(elem_type, nodes)[0] == expected


def test_unknown_element_type_is_dropped_with_a_warning(tmp_path):
    p = tmp_path / "odd.e"
    write_exodus(p, BOX, [("HEX8", HEXES, 1, ""), ("TETRA14", np.tile(TETS, (1, 4))[:, :14],
                                                    2, "")], times=[0.0],
                 nodal=_components("DX", "DY", "DZ", steps=[0]))
    with pytest.warns(MeshcadWarning, match="exodus:TETRA14"):
        m = read_fe(p, displacement="D")
    assert set(m.cells) == {"hexahedron"}


def _quadratic(corners, edges):
    """Points of a quadratic cell: its corners, then its edge mid-points in ``edges`` order."""
    return np.vstack([corners, [corners[list(e)].mean(0) for e in edges]])


HEX_CORNERS = BOX[[0, 1, 4, 3, 6, 7, 10, 9]]
WEDGE_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1.]])
# Exodus (Ioss) edge and face-centre orders.
EXO_HEX_EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (1, 5), (2, 6), (3, 7),
                 (4, 5), (5, 6), (6, 7), (7, 4)]
EXO_HEX_FACES = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 4, 7, 3), (1, 2, 6, 5), (0, 1, 5, 4),
                 (2, 3, 7, 6)]  # nodes 21..26 (1-based 22..27); node 20 is the centroid
EXO_WEDGE_EDGES = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 4), (2, 5), (3, 4), (4, 5), (5, 3)]
# VTK's edge tables, which the reader must produce.
VTK_HEX_EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
                 (0, 4), (1, 5), (2, 6), (3, 7)]
VTK_HEX_FACES = [(0, 3, 7, 4), (1, 2, 6, 5), (0, 1, 5, 4), (3, 2, 6, 7), (0, 1, 2, 3),
                 (4, 5, 6, 7)]
VTK_WEDGE_EDGES = [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5)]


@pytest.mark.parametrize("elem_type, corners, exo_edges, vtk_edges, faces", [
    ("HEX20", HEX_CORNERS, EXO_HEX_EDGES, VTK_HEX_EDGES, None),
    ("HEX27", HEX_CORNERS, EXO_HEX_EDGES, VTK_HEX_EDGES, (EXO_HEX_FACES, VTK_HEX_FACES)),
    ("WEDGE15", WEDGE_CORNERS, EXO_WEDGE_EDGES, VTK_WEDGE_EDGES, None),
    ("TETRA10", BOX[[0, 1, 3, 6]], [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)],
     [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)], None),
])
def test_quadratic_node_order_becomes_vtk(tmp_path, elem_type, corners, exo_edges,
                                          vtk_edges, faces):
    """Mid-side nodes written in Exodus order land where VTK's order expects them."""
    pts = _quadratic(corners, exo_edges)
    if faces is not None:  # hex27 in Exodus: the centroid, then the six face centres
        pts = np.vstack([pts, corners.mean(0), [corners[list(f)].mean(0) for f in faces[0]]])
    p = tmp_path / "q.e"
    write_exodus(p, pts, [(elem_type, np.arange(len(pts))[None], 1, "")])
    with pytest.warns(MeshcadWarning, match="no displacement"):
        m = read_fe(p)
    (t, conn), = m.cells.items()
    x = m.points[conn[0]]
    nc = len(corners)
    np.testing.assert_allclose(x[:nc], corners, atol=TOL)
    for i, e in enumerate(vtk_edges):
        np.testing.assert_allclose(x[nc + i], corners[list(e)].mean(0), atol=TOL)
    if faces is not None:
        for i, f in enumerate(faces[1]):
            np.testing.assert_allclose(x[nc + 12 + i], corners[list(f)].mean(0), atol=TOL)
        np.testing.assert_allclose(x[26], corners.mean(0), atol=TOL)


# ---------------------------------------------------------------------------------------
# Blocks and side sets
# ---------------------------------------------------------------------------------------
def test_block_ids_and_names(series):
    m = read_fe(series)
    np.testing.assert_array_equal(m.cell_data[BLOCK_ID]["hexahedron"], [10, 10])
    np.testing.assert_array_equal(m.cell_data[BLOCK_ID]["tetra"], [20])
    np.testing.assert_array_equal(m.cell_sets["solid"]["hexahedron"], [0, 1])
    np.testing.assert_array_equal(m.cell_sets["block_20"]["tetra"], [0])  # unnamed block
    assert SIDE_SET_ID not in m.cell_data


# The box's six planes as side sets: (name, [(hex 1-based, side)]) with Exodus hex sides
# 1: y=0, 2: x=+, 3: y=1, 4: x=-, 5: z=0, 6: z=1.
PLANES = [("xmin", [(1, 4)]), ("xmax", [(2, 2)]), ("ymin", [(1, 1), (2, 1)]),
          ("ymax", [(1, 3), (2, 3)]), ("zmin", [(1, 5), (2, 5)]), ("zmax", [(1, 6), (2, 6)])]


def test_side_sets_become_named_faces(tmp_path):
    p = tmp_path / "sides.e"
    sets = [(100 + i, name, [e for e, _ in es], [s for _, s in es])
            for i, (name, es) in enumerate(PLANES)]
    write_exodus(p, BOX, [("HEX8", HEXES, 1, "body")], times=[0.0], side_sets=sets,
                 nodal=_components("DISPLX", "DISPLY", "DISPLZ", steps=[0]))
    m = read_fe(p)
    quads = m.cells["quad"]
    assert len(quads) == 10
    np.testing.assert_array_equal(m.cell_data[BLOCK_ID]["quad"], -1)
    ref = m.reference_points
    for i, (name, es) in enumerate(PLANES):
        idx = m.cell_sets[name]["quad"]
        assert len(idx) == len(es)
        np.testing.assert_array_equal(m.cell_data[SIDE_SET_ID]["quad"][idx], 100 + i)
        axis, value = "xyz".index(name[0]), 0.0 if name.endswith("min") else \
            (2.0 if name[0] == "x" else 1.0)
        facet = ref[quads[idx]]
        np.testing.assert_allclose(facet[:, :, axis], value, atol=TOL)
        # Outward: the corner cycle's normal points away from the box.
        normal = np.cross(facet[:, 1] - facet[:, 0], facet[:, 2] - facet[:, 0])
        sign = -1.0 if name.endswith("min") else 1.0
        assert np.all(sign * normal[:, axis] > 0.5)
    faces = faces_from_mesh(m)
    assert sorted(f.name for f in faces) == sorted(n for n, _ in PLANES)


def test_side_set_on_tets_and_bad_side(tmp_path):
    p = tmp_path / "t.e"
    write_exodus(p, BOX, [("TETRA", TETS, 1, "")], side_sets=[(1, "base", [1], [4])])
    with pytest.warns(MeshcadWarning):
        m = read_fe(p)
    tri = m.points[m.cells["triangle"]]
    np.testing.assert_allclose(tri[:, :, 2], 0.0, atol=TOL)  # side 4 = nodes 1,3,2: z = 0
    normal = np.cross(tri[0, 1] - tri[0, 0], tri[0, 2] - tri[0, 0])
    assert normal[2] < 0  # outward, down
    write_exodus(p, BOX, [("TETRA", TETS, 1, "")], side_sets=[(1, "bad", [1], [5])])
    with pytest.raises(MeshReadError, match="side 5 of a tetra"):
        read_fe(p)
    write_exodus(p, BOX, [("TETRA", TETS, 1, "")], side_sets=[(1, "bad", [2], [1])])
    with pytest.raises(MeshReadError, match="elements outside 1..1"):
        read_fe(p)


def test_side_set_on_shells_is_ignored_with_a_warning(tmp_path):
    p = tmp_path / "s.e"
    write_exodus(p, BOX, [("SHELL4", np.array([[0, 1, 4, 3]]), 1, "skin")], times=[0.0],
                 side_sets=[(1, "top", [1], [1])],
                 nodal=_components("DISPLX", "DISPLY", "DISPLZ", steps=[0]))
    with pytest.warns(MeshcadWarning, match="volume elements only"):
        m = read_fe(p)
    assert {t: len(c) for t, c in m.cells.items()} == {"quad": 1}
    assert set(m.cell_sets) == {"skin"}  # the shell block: a face tag of its own


# ---------------------------------------------------------------------------------------
# meshio's writer
# ---------------------------------------------------------------------------------------
def test_file_written_by_meshio_reads_like_the_same_mesh_as_vtu(tmp_path):
    rng = np.random.default_rng(3)
    u = rng.uniform(-0.02, 0.02, size=BOX.shape)
    mesh = meshio.Mesh(BOX, [("hexahedron", HEXES), ("tetra", TETS)],
                       point_data={"DISP": u, "T": np.arange(len(BOX), dtype=float)})
    meshio.exodus.write(str(tmp_path / "m.e"), mesh)
    meshio.vtu.write(str(tmp_path / "m.vtu"), mesh)
    a = read_fe(tmp_path / "m.e")
    b = read_fe(tmp_path / "m.vtu")
    assert a.displacement == b.displacement == "DISP"
    np.testing.assert_allclose(a.points, b.points, atol=TOL)
    np.testing.assert_allclose(a.reference_points, b.reference_points, atol=TOL)
    np.testing.assert_array_equal(a.node_ids, b.node_ids)
    assert a.cells.keys() == b.cells.keys()
    for t in a.cells:
        np.testing.assert_array_equal(a.cells[t], b.cells[t])
    assert a.point_data.keys() == b.point_data.keys()
    for k in a.point_data:
        np.testing.assert_allclose(a.point_data[k], b.point_data[k], atol=TOL)
    np.testing.assert_allclose(a.points, BOX[:12] + u[:12], atol=TOL)


def test_meshio_hex20_keeps_vtk_order(tmp_path):
    """meshio writes its own (VTK) node order into Exodus files; it must not be permuted."""
    pts = _quadratic(HEX_CORNERS, VTK_HEX_EDGES)
    mesh = meshio.Mesh(pts, [("hexahedron20", np.arange(20)[None])],
                       point_data={"DISP": 0.01 * pts})
    meshio.exodus.write(str(tmp_path / "h.e"), mesh)
    m = read_fe(tmp_path / "h.e")
    np.testing.assert_array_equal(m.cells["hexahedron20"], np.arange(20)[None])
    np.testing.assert_allclose(m.points, 1.01 * pts, atol=TOL)


def test_extensions_include_meshios():
    for ext in (".e", ".exo", ".ex2", ".exii", ".g"):
        assert ext in SUPPORTED_EXTENSIONS
    registered = getattr(meshio, "_helpers").extension_to_filetypes
    exodus = {e for e, kinds in registered.items() if "exodus" in kinds}
    assert exodus and exodus <= set(SUPPORTED_EXTENSIONS)


# ---------------------------------------------------------------------------------------
# Broken files
# ---------------------------------------------------------------------------------------
def test_garbage_and_empty_files(tmp_path):
    g = tmp_path / "garbage.e"
    g.write_bytes(b"this is not netCDF\n" * 50)
    with pytest.raises(MeshReadError, match="garbage.e: not a readable Exodus II"):
        read_fe(g)
    e = tmp_path / "empty.exo"
    e.write_bytes(b"")
    with pytest.raises(MeshReadError, match="empty"):
        read_fe(e)
    with pytest.raises(MeshReadError, match="no such file"):
        read_fe(tmp_path / "missing.e")


@pytest.mark.parametrize("fmt", ["NETCDF3_CLASSIC", "NETCDF3_64BIT_OFFSET",
                                 "NETCDF3_64BIT_DATA", "NETCDF4"])
@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, -1])
def test_truncated_file(tmp_path, fmt, keep):
    """Cut to a fraction of its length, or by its last byte (keep=-1)."""
    p = tmp_path / "full.e"
    nodal = {"TEMP": np.ones((3, len(BOX))), **_components("DISPLX", "DISPLY", "DISPLZ")}
    write_exodus(p, BOX, [("HEX8", HEXES, 1, "")], times=TIMES, nodal=nodal, fmt=fmt)
    read_fe(p)  # the whole file is fine
    data = p.read_bytes()
    cut = tmp_path / "cut.e"
    cut.write_bytes(data[:keep] if keep == -1 else data[:int(len(data) * keep)])
    with pytest.raises(MeshReadError, match=r"cut\.e: .*truncated"):
        read_fe(cut)


def test_missing_netcdf4_is_a_read_error(series, monkeypatch):
    monkeypatch.setitem(sys.modules, "netCDF4", None)  # import netCDF4 -> ImportError
    with pytest.raises(MeshReadError, match=r"box\.e: .*pip install netCDF4"):
        read_fe(series)


def test_netcdf_that_is_not_exodus(tmp_path):
    p = tmp_path / "weather.e"
    with netCDF4.Dataset(str(p), "w") as nc:
        nc.createDimension("lat", 3)
        nc.createVariable("temperature", "f8", ("lat",))[:] = [1.0, 2.0, 3.0]
    with pytest.raises(MeshReadError, match="not Exodus II"):
        read_fe(p)


def test_connectivity_out_of_range(tmp_path):
    p = tmp_path / "bad.e"
    write_exodus(p, BOX, [("HEX8", HEXES + 20, 1, "")])
    with pytest.raises(MeshTopologyError, match="outside"):
        read_fe(p)


def test_unwritten_step_is_a_field_error(tmp_path):
    """A run that stopped after writing the time of step 2 but not its values."""
    p = tmp_path / "stopped.e"
    nodal = _components("DISPLX", "DISPLY", "DISPLZ", steps=range(2))
    write_exodus(p, BOX, [("HEX8", HEXES, 1, "")], times=TIMES, nodal=nodal)
    np.testing.assert_allclose(read_fe(p, step=1).points, BOX[:12] + disp(1)[:12], atol=TOL)
    with pytest.raises(FieldError, match="NaN"):
        read_fe(p)
