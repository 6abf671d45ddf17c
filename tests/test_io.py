"""read_fe: formats, displacement, compaction and typed errors on bad files.

Every fixture is a tiny mesh written into tmp_path by meshio's own writers, or by hand
as text where a writer cannot express the data (Abaqus decks; gmsh ASCII point data,
which meshio 5.3 with numpy 2 writes as ``np.float64(...)``).
"""

from __future__ import annotations

import warnings

import meshio
import numpy as np
import pytest

from meshcad_vtk.errors import (
    FieldError,
    InputError,
    MeshcadWarning,
    MeshReadError,
    MeshTopologyError,
)
from meshcad_vtk.io import SUPPORTED_EXTENSIONS, read_fe

# File nodes: 2 is unused by any cell, 6 only by a vertex and a line (a mass/spring
# reference node). Both are far away, so a bounding box that saw them would show it.
P = np.array([
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [50.0, 50.0, 50.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 1.0],
    [-40.0, -40.0, -40.0],
])
TETRA = np.array([[0, 1, 3, 4], [1, 3, 4, 5]])
TRIANGLE = np.array([[0, 1, 3], [1, 3, 5]])
VERTEX = np.array([[6]])
LINE = np.array([[5, 6]])
KEPT = np.array([0, 1, 3, 4, 5])  # file indices a 2-D/3-D cell uses
U = np.random.default_rng(7).uniform(-0.01, 0.01, size=(len(P), 3))
T = np.arange(len(P), dtype=float)
TAGS = {"tetra": [1, 1], "triangle": [2, 2], "vertex": [3], "line": [4]}
TOL = 1e-12


def _cells(types=("tetra", "triangle", "vertex", "line")):
    table = {"tetra": TETRA, "triangle": TRIANGLE, "vertex": VERTEX, "line": LINE}
    return [(t, table[t]) for t in types]


def _gmsh_tags(types):
    tags = [np.array(TAGS[t]) for t in types]
    return {"gmsh:physical": tags, "gmsh:geometrical": tags}


def _append_gmsh_node_data(path, name, values):
    """A $NodeData block as gmsh writes it (identical in MSH 2.2 and 4.1 ASCII)."""
    rows = "".join(
        f"{k + 1} " + " ".join(repr(float(x)) for x in row) + "\n"
        for k, row in enumerate(values)
    )
    block = (f'$NodeData\n1\n"{name}"\n1\n0.0\n3\n0\n{values.shape[1]}\n{len(values)}\n'
             f"{rows}$EndNodeData\n")
    with open(path, "a") as fh:
        fh.write(block)


ABAQUS_DECK = """*HEADING
tiny deck: solid, skin, a spring to a reference node, an unused node
*NODE
{nodes}
*ELEMENT, TYPE=C3D4, ELSET=SOLID
1, 1, 2, 4, 5
2, 2, 4, 5, 6
*ELEMENT, TYPE=S3, ELSET=SKIN
11, 1, 2, 4
12, 2, 4, 6
*ELEMENT, TYPE=T3D2, ELSET=SPRING
21, 6, 7
*ELSET, ELSET=MIXED
2, 11
"""


def write_fixture(tmp_path, fmt, points=P, point_data=None):
    """Write the base mesh in ``fmt``; returns (path, has_point_data)."""
    point_data = {"U": U, "T": T} if point_data is None else point_data
    all_types = ("tetra", "triangle", "vertex", "line")
    if fmt in ("vtu", "vtk", "med"):
        path = tmp_path / f"mesh.{fmt}"
        meshio.write(path, meshio.Mesh(points, _cells(), point_data=point_data,
                                       cell_data=_gmsh_tags(all_types)))
        return path, True
    if fmt in ("gmsh22", "gmsh22-binary", "gmsh41", "gmsh41-binary"):
        path = tmp_path / f"{fmt}.msh"
        binary = fmt.endswith("binary")
        pd = dict(point_data) if binary else {}
        if fmt.startswith("gmsh41"):
            # MSH 4.1 needs node entities; sorted (dim, tag) rows keep the node order.
            pd["gmsh:dim_tags"] = np.array([[0, 3], [1, 4], [2, 2]] + [[3, 1]] * 4)
        meshio.write(path, meshio.Mesh(points, _cells(), point_data=pd,
                                       cell_data=_gmsh_tags(all_types)),
                     file_format="gmsh22" if fmt.startswith("gmsh22") else "gmsh",
                     binary=binary)
        if not binary:
            for name, values in point_data.items():
                _append_gmsh_node_data(path, name, np.asarray(values).reshape(len(points), -1))
        return path, True
    if fmt == "abaqus":
        path = tmp_path / "deck.inp"
        nodes = "\n".join(f"{k + 1}, " + ", ".join(repr(float(x)) for x in p)
                          for k, p in enumerate(points))
        path.write_text(ABAQUS_DECK.format(nodes=nodes))
        return path, False  # meshio reads no point data from .inp
    if fmt == "xdmf":
        # meshio's XDMF reader cannot read back a vertex block in a Mixed topology.
        path = tmp_path / "mesh.xdmf"
        types = ("tetra", "triangle", "line")
        meshio.write(path, meshio.Mesh(points, _cells(types), point_data=point_data,
                                       cell_data=_gmsh_tags(types)))
        return path, True
    raise ValueError(fmt)


FORMATS = ["vtu", "vtk", "gmsh22", "gmsh22-binary", "gmsh41", "gmsh41-binary",
           "abaqus", "med", "xdmf"]


def quiet_read(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshcadWarning)
        return read_fe(path, **kw)


def check_topology(mesh):
    """Cells are the file's 2-D/3-D cells, renumbered onto the kept nodes only."""
    assert set(mesh.cells) == {"tetra", "triangle"}
    np.testing.assert_array_equal(mesh.node_ids, KEPT)
    assert mesh.points.shape == (len(KEPT), 3) and mesh.points.dtype == np.float64
    ref = mesh.points if mesh.reference_points is None else mesh.reference_points
    np.testing.assert_allclose(ref, P[KEPT], atol=TOL)
    for t, orig in (("tetra", TETRA), ("triangle", TRIANGLE)):
        assert mesh.cells[t].dtype == np.int64
        np.testing.assert_allclose(ref[mesh.cells[t]], P[orig], atol=TOL)
    for arrays in mesh.cell_data.values():
        assert set(arrays) <= {"tetra", "triangle"}
        for t, a in arrays.items():
            assert len(a) == len(mesh.cells[t])
    for a in mesh.point_data.values():
        assert len(a) == len(KEPT)


# ---------------------------------------------------------------- formats

@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip(tmp_path, fmt):
    path, has_data = write_fixture(tmp_path, fmt)
    if has_data:
        mesh = read_fe(path)
        assert mesh.displacement == "U"
        np.testing.assert_allclose(mesh.points, P[KEPT] + U[KEPT], atol=1e-12)
        np.testing.assert_allclose(mesh.point_data["T"].ravel(), T[KEPT], atol=TOL)
    else:
        with pytest.warns(MeshcadWarning, match="no displacement field"):
            mesh = read_fe(path)
        assert mesh.displacement is None and mesh.reference_points is None
    check_topology(mesh)
    assert mesh.source == str(path)
    assert mesh.time is None
    # The unused and the reference node are outside the unit cube: never in the box.
    assert mesh.points.min() > -0.1 and mesh.points.max() < 1.1
    np.testing.assert_allclose(mesh.diagonal, np.sqrt(3.0), atol=0.05)


@pytest.mark.parametrize("fmt", ["vtu", "gmsh22", "gmsh41-binary", "med"])
def test_tags_follow_the_kept_cells(tmp_path, fmt):
    path, _ = write_fixture(tmp_path, fmt)
    mesh = read_fe(path)
    for name in ("gmsh:physical", "gmsh:geometrical"):
        np.testing.assert_array_equal(mesh.cell_data[name]["tetra"], TAGS["tetra"])
        np.testing.assert_array_equal(mesh.cell_data[name]["triangle"], TAGS["triangle"])


def test_abaqus_cell_sets_index_the_concatenated_blocks(tmp_path):
    path, _ = write_fixture(tmp_path, "abaqus")
    mesh = quiet_read(path)
    sets = {k: {t: v.tolist() for t, v in d.items()} for k, d in mesh.cell_sets.items()}
    assert sets["SOLID"] == {"tetra": [0, 1]}
    assert sets["SKIN"] == {"triangle": [0, 1]}
    assert sets["MIXED"] == {"tetra": [1], "triangle": [0]}
    assert "SPRING" not in sets  # only 1-D cells
    for d in mesh.cell_sets.values():
        for v in d.values():
            assert v.dtype == np.int64


def test_blocks_of_one_type_are_concatenated(tmp_path):
    path = tmp_path / "two_blocks.vtu"
    cells = [("tetra", TETRA[:1]), ("line", LINE), ("tetra", TETRA[1:]), ("triangle", TRIANGLE)]
    tag = {"id": [np.array([10]), np.array([99]), np.array([20]), np.array([30, 31])]}
    meshio.write(path, meshio.Mesh(P, cells, point_data={"U": U}, cell_data=tag))
    mesh = read_fe(path)
    check_topology(mesh)
    np.testing.assert_array_equal(mesh.cell_data["id"]["tetra"], [10, 20])
    np.testing.assert_array_equal(mesh.cell_data["id"]["triangle"], [30, 31])


def test_2d_points_get_z_zero_and_2d_displacement_is_padded(tmp_path):
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [9.0, 9.0], [0.0, 1.0], [1.0, 1.0]])
    disp = np.array([[0.1, 0.2], [0.3, 0.4], [5.0, 5.0], [0.5, 0.6], [0.7, 0.8]])
    path = tmp_path / "plane.vtu"
    meshio.write(path, meshio.Mesh(pts, [("triangle", np.array([[0, 1, 3], [1, 4, 3]]))],
                                   point_data={"disp": disp}))
    mesh = read_fe(path)
    keep = [0, 1, 3, 4]
    assert mesh.points.shape == (4, 3) and mesh.displacement == "disp"
    np.testing.assert_allclose(mesh.points[:, :2], pts[keep] + disp[keep], atol=TOL)
    np.testing.assert_array_equal(mesh.points[:, 2], 0.0)


# ---------------------------------------------------------------- XDMF time series

def write_time_series(tmp_path, n_steps=3):
    path = tmp_path / "series.xdmf"
    # meshio's TimeSeriesWriter puts the .h5 file in the working directory.
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp_path)
        _write_series(path, n_steps)
    return path


def _write_series(path, n_steps):
    with meshio.xdmf.TimeSeriesWriter(str(path)) as writer:
        # meshio's TimeSeriesWriter cannot write line cells in a Mixed topology.
        writer.write_points_cells(P, _cells(("tetra", "triangle")))
        for k in range(n_steps):
            writer.write_data(0.5 * k, point_data={"U": (k + 1) * U, "T": T + k})


@pytest.mark.parametrize("step, k", [(None, 2), (0, 0), (1, 1), (-2, 1), (-3, 0)])
def test_time_series_step(tmp_path, step, k):
    mesh = read_fe(write_time_series(tmp_path), step=step)
    check_topology(mesh)
    assert mesh.time == pytest.approx(0.5 * k)
    np.testing.assert_allclose(mesh.points, P[KEPT] + (k + 1) * U[KEPT], atol=1e-12)
    np.testing.assert_allclose(mesh.point_data["T"], T[KEPT] + k, atol=TOL)


@pytest.mark.parametrize("step", [3, -4, 100])
def test_time_series_step_out_of_range(tmp_path, step):
    path = write_time_series(tmp_path)
    with pytest.raises(InputError, match="3 time steps") as info:
        read_fe(path, step=step)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("step", [None, 0, -1])
def test_single_state_accepts_the_only_step(tmp_path, step):
    path, _ = write_fixture(tmp_path, "vtu")
    np.testing.assert_allclose(read_fe(path, step=step).points, P[KEPT] + U[KEPT], atol=TOL)


@pytest.mark.parametrize("step", [1, -2, 5])
def test_single_state_rejects_other_steps(tmp_path, step):
    path, _ = write_fixture(tmp_path, "vtu")
    with pytest.raises(InputError, match="single state") as info:
        read_fe(path, step=step)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("step", [1.0, True, "0"])
def test_step_must_be_an_integer(tmp_path, step):
    path, _ = write_fixture(tmp_path, "vtu")
    with pytest.raises(InputError, match="step"):
        read_fe(path, step=step)


# ---------------------------------------------------------------- displacement

def _vtu(tmp_path, point_data, points=P):
    path = tmp_path / "fields.vtu"
    meshio.write(path, meshio.Mesh(points, _cells(), point_data=point_data))
    return path


@pytest.mark.parametrize("name", ["U", "u", "displacement", "Displacement", "DISP", "disp"])
def test_displacement_detected_by_name(tmp_path, name):
    mesh = read_fe(_vtu(tmp_path, {name: U, "T": T}))
    assert mesh.displacement == name
    np.testing.assert_allclose(mesh.points, P[KEPT] + U[KEPT], atol=TOL)
    np.testing.assert_allclose(mesh.reference_points, P[KEPT], atol=TOL)


def test_detection_ignores_fields_that_are_not_vectors(tmp_path):
    mesh = read_fe(_vtu(tmp_path, {"u": T, "U": U}))  # scalar 'u' is not a displacement
    assert mesh.displacement == "U"


def test_named_displacement(tmp_path):
    other = 2.0 * U
    mesh = read_fe(_vtu(tmp_path, {"U": U, "RESULT_V": other}), displacement="RESULT_V")
    assert mesh.displacement == "RESULT_V"
    np.testing.assert_allclose(mesh.points, P[KEPT] + other[KEPT], atol=TOL)


def test_named_displacement_missing_lists_the_fields(tmp_path):
    path = _vtu(tmp_path, {"U": U, "T": T})
    with pytest.raises(FieldError) as info:
        read_fe(path, displacement="V")
    msg = str(info.value)
    assert "'V'" in msg and "'U'" in msg and "'T'" in msg and str(path) in msg


def test_ambiguous_displacement_lists_the_candidates(tmp_path):
    path = _vtu(tmp_path, {"U": U, "disp": 2 * U, "T": T})
    with pytest.raises(FieldError, match="several") as info:
        read_fe(path)
    msg = str(info.value)
    assert "'U'" in msg and "'disp'" in msg and "'T'" not in msg
    # Naming one resolves it.
    assert read_fe(path, displacement="disp").displacement == "disp"


def test_no_displacement_warns_and_keeps_coordinates(tmp_path):
    path = _vtu(tmp_path, {"T": T})
    with pytest.warns(MeshcadWarning, match="no displacement field") as record:
        mesh = read_fe(path)
    assert str(path) in str(record[0].message)
    assert record[0].filename == __file__  # points at the caller, not at io/
    assert mesh.displacement is None and mesh.reference_points is None
    np.testing.assert_array_equal(mesh.points, P[KEPT])


@pytest.mark.parametrize("values", [T, np.ones((len(P), 4))])
def test_named_field_of_wrong_shape(tmp_path, values):
    path = _vtu(tmp_path, {"W": values})
    with pytest.raises(FieldError, match="'W'.*shape"):
        read_fe(path, displacement="W")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_displacement(tmp_path, bad):
    values = U.copy()
    values[3, 1] = bad
    path = _vtu(tmp_path, {"U": values})
    with pytest.raises(FieldError, match="'U'.*1 of 5 nodes"):
        read_fe(path)


def test_non_finite_displacement_on_a_dropped_node_is_ignored(tmp_path):
    values = U.copy()
    values[2] = np.nan  # node 2 is unused
    mesh = read_fe(_vtu(tmp_path, {"U": values}))
    np.testing.assert_allclose(mesh.points, P[KEPT] + U[KEPT], atol=TOL)


@pytest.mark.parametrize("scale", [2.5, 1e-3, np.float32(4.0), 3])
def test_scale_is_applied(tmp_path, scale):
    mesh = read_fe(_vtu(tmp_path, {"U": U}), scale=scale)
    assert mesh.scale == pytest.approx(float(scale))
    np.testing.assert_allclose(mesh.points, P[KEPT] + float(scale) * U[KEPT], atol=1e-12)


@pytest.mark.parametrize("scale", [0, 0.0, -1.0, np.nan, np.inf, -np.inf, "2", None, True])
def test_invalid_scale(tmp_path, scale):
    path = _vtu(tmp_path, {"U": U})
    with pytest.raises(InputError, match="scale"):
        read_fe(path, scale=scale)


def test_scale_overflow(tmp_path):
    with pytest.raises(InputError, match="overflow"):
        read_fe(_vtu(tmp_path, {"U": 1000.0 * U}), scale=1e308)


# ---------------------------------------------------------------- compaction

def test_unused_nodes_never_reach_points_or_box(tmp_path):
    path, _ = write_fixture(tmp_path, "vtu")
    mesh = read_fe(path)
    far = P[[2, 6]]
    d = np.linalg.norm(mesh.points[:, None, :] - far[None, :, :], axis=2)
    assert d.min() > 10.0
    lo, hi = mesh.points.min(0), mesh.points.max(0)
    expected = P[KEPT] + U[KEPT]
    np.testing.assert_allclose(lo, expected.min(0), atol=TOL)
    np.testing.assert_allclose(hi, expected.max(0), atol=TOL)
    # Every kept node is used by a kept cell.
    used = np.unique(np.concatenate([c.ravel() for c in mesh.cells.values()]))
    np.testing.assert_array_equal(used, np.arange(len(mesh.points)))


def test_low_dimensional_cells_are_dropped(tmp_path):
    path, _ = write_fixture(tmp_path, "vtu")
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshcadWarning)  # dropped silently
        mesh = read_fe(path)
    assert "vertex" not in mesh.cells and "line" not in mesh.cells
    assert all("vertex" not in d and "line" not in d for d in mesh.cell_data.values())


def test_unsupported_2d_type_is_dropped_with_a_warning(tmp_path):
    path = tmp_path / "poly.vtu"
    cells = _cells(("tetra", "triangle")) + [("polygon", np.array([[0, 1, 5, 3, 4]]))]
    meshio.write(path, meshio.Mesh(P, cells, point_data={"U": U}))
    with pytest.warns(MeshcadWarning, match="polygon"):
        mesh = read_fe(path)
    check_topology(mesh)


def test_nan_coordinate_on_an_unused_node_is_ignored(tmp_path):
    pts = P.copy()
    pts[2] = np.nan
    mesh = read_fe(_vtu(tmp_path, {"U": U}, points=pts))
    assert np.isfinite(mesh.points).all()


# ---------------------------------------------------------------- bad files

def _assert_names_file(info, path):
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    path = tmp_path / "nothere.vtu"
    with pytest.raises(MeshReadError, match="no such file") as info:
        read_fe(path)
    _assert_names_file(info, path)


def test_directory(tmp_path):
    path = tmp_path / "adir.vtu"
    path.mkdir()
    with pytest.raises(MeshReadError, match="directory") as info:
        read_fe(path)
    _assert_names_file(info, path)


@pytest.mark.parametrize("ext", [".stl", ".txt", ""])
def test_unknown_extension_lists_supported(tmp_path, ext):
    path = tmp_path / f"mesh{ext}"
    path.write_text("solid x\nendsolid x\n")
    with pytest.raises(MeshReadError, match="unknown file extension") as info:
        read_fe(path)
    _assert_names_file(info, path)
    for supported in (".vtu", ".vtk", ".msh", ".inp", ".med", ".xdmf"):
        assert supported in str(info.value)
    assert set(SUPPORTED_EXTENSIONS) >= {".vtu", ".vtk", ".msh", ".inp", ".med", ".xdmf"}


@pytest.mark.parametrize("ext", [".vtu", ".vtk", ".msh", ".inp", ".med", ".xdmf"])
def test_empty_file(tmp_path, ext):
    path = tmp_path / f"empty{ext}"
    path.write_bytes(b"")
    with pytest.raises(MeshReadError, match="empty") as info:
        read_fe(path)
    _assert_names_file(info, path)


GARBAGE_BYTES = np.random.default_rng(3).integers(0, 256, 3000, dtype=np.uint8).tobytes()


@pytest.mark.parametrize("ext", [".vtu", ".vtk", ".msh", ".inp", ".med", ".xdmf"])
@pytest.mark.parametrize("content", [GARBAGE_BYTES, b"this is not a mesh\n" * 20],
                         ids=["binary", "text"])
def test_garbage_file(tmp_path, ext, content):
    path = tmp_path / f"garbage{ext}"
    path.write_bytes(content)
    with pytest.raises(MeshReadError) as info:
        read_fe(path)
    _assert_names_file(info, path)


def test_meshio_error_is_chained(tmp_path):
    path = tmp_path / "garbage.msh"
    path.write_bytes(GARBAGE_BYTES)
    with pytest.raises(MeshReadError) as info:
        read_fe(path)
    assert info.value.__cause__ is not None


TRUNCATABLE = ["vtu", "vtk", "gmsh22", "gmsh41", "gmsh41-binary", "abaqus", "med", "xdmf"]


@pytest.mark.parametrize("fmt", TRUNCATABLE)
def test_truncated_file(tmp_path, fmt):
    path, _ = write_fixture(tmp_path, fmt)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshReadError) as info:
        quiet_read(path)
    _assert_names_file(info, path)
    assert info.value.__cause__ is not None  # meshio's own error, chained


def test_truncated_time_series(tmp_path):
    path = write_time_series(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshReadError) as info:
        read_fe(path)
    _assert_names_file(info, path)


def test_time_series_with_missing_hdf5(tmp_path):
    path = write_time_series(tmp_path)
    for h5 in tmp_path.glob("*.h5"):
        h5.unlink()
    with pytest.raises(MeshReadError) as info:
        read_fe(path)
    _assert_names_file(info, path)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_coordinates(tmp_path, bad):
    pts = P.copy()
    pts[[1, 4]] = bad
    path = _vtu(tmp_path, {"U": U}, points=pts)
    with pytest.raises(MeshReadError, match="2 of 5 nodes") as info:
        read_fe(path)
    _assert_names_file(info, path)


@pytest.mark.parametrize("types", [("vertex", "line"), ("line",)])
def test_no_2d_or_3d_cells(tmp_path, types):
    path = tmp_path / "beams.vtu"
    meshio.write(path, meshio.Mesh(P, _cells(types)))
    with pytest.raises(MeshTopologyError, match="no 2-D or 3-D cells") as info:
        read_fe(path)
    _assert_names_file(info, path)
    assert "line" in str(info.value)


@pytest.mark.parametrize("ext", [".vtk", ".vtu", ".med"])
@pytest.mark.parametrize("bad_index", [7, 1000, -1])
def test_connectivity_out_of_range(tmp_path, ext, bad_index):
    path = tmp_path / f"badconn{ext}"
    tetra = TETRA.copy()
    tetra[1, 2] = bad_index
    meshio.write(path, meshio.Mesh(P, [("tetra", tetra), ("triangle", TRIANGLE)]))
    with pytest.raises(MeshTopologyError, match="outside 0..6") as info:
        read_fe(path)
    _assert_names_file(info, path)
    assert str(bad_index) in str(info.value)


def test_abaqus_element_on_an_unknown_node_label(tmp_path):
    path = tmp_path / "badlabel.inp"
    deck = ABAQUS_DECK.format(nodes="\n".join(
        f"{k + 1}, " + ", ".join(repr(float(x)) for x in p) for k, p in enumerate(P)))
    path.write_text(deck.replace("2, 2, 4, 5, 6", "2, 2, 4, 5, 99"))
    with pytest.raises(MeshReadError) as info:
        read_fe(path)
    _assert_names_file(info, path)
    assert info.value.__cause__ is not None
