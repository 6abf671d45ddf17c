"""read_fe: formats, displacement, compaction and typed errors on bad files.

Every fixture is a tiny mesh written into tmp_path by meshio's own writers, or by hand
as text where a writer cannot express the data (Abaqus decks; gmsh ASCII point data,
which meshio 5.3 with numpy 2 writes as ``np.float64(...)``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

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


@pytest.mark.parametrize("name", [
    "U", "u", "displacement", "Displacement", "DISP", "disp",
    # code_aster (result name padded to 8), OpenFOAM, FEniCS, Exodus stems, any case
    "resu____DEPL", "result__DEPL", "RESU____DEPL", "DEPL", "D", "pointD", "Displacements",
    "DISPLACEMENT", "displ", "DISPL"])
def test_displacement_detected_by_name(tmp_path, name):
    mesh = read_fe(_vtu(tmp_path, {name: U, "T": T}))
    assert mesh.displacement == name
    np.testing.assert_allclose(mesh.points, P[KEPT] + U[KEPT], atol=TOL)
    np.testing.assert_allclose(mesh.reference_points, P[KEPT], atol=TOL)


def test_detection_ignores_fields_that_are_not_vectors(tmp_path):
    mesh = read_fe(_vtu(tmp_path, {"u": T, "U": U}))  # scalar 'u' is not a displacement
    assert mesh.displacement == "U"


@pytest.mark.parametrize("name", ["resu___DEPL", "stress", "DEPLACEMENT", "Ux", "velocity"])
def test_names_that_are_no_displacement(tmp_path, name):
    with pytest.warns(MeshcadWarning, match="no displacement field"):
        mesh = read_fe(_vtu(tmp_path, {name: U}))
    assert mesh.displacement is None


@pytest.mark.parametrize("width", [4, 6])
def test_a_wide_field_named_like_a_displacement_is_an_error_that_names_it(tmp_path, width):
    path = _vtu(tmp_path, {"resu____DEPL": np.ones((len(P), width))})
    with pytest.raises(FieldError, match=f"'resu____DEPL'.*{width} components"):
        read_fe(path)
    # Saying which field (or none) settles it.
    assert read_fe(path, displacement="none").displacement is None


def test_one_field_under_two_names_is_one_candidate(tmp_path):
    # OpenFOAM's foamToVTK writes the displacement as D and as pointD.
    mesh = read_fe(_vtu(tmp_path, {"D": U, "pointD": U.copy()}))
    assert mesh.displacement == "D"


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
    if fmt == "abaqus":  # a short node line is legal: the cut itself is what tells
        assert "truncated" in str(info.value)
    else:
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


# ---------------------------------------------------------------- Abaqus decks meshio cannot take

from meshcad_vtk.io import _abaqus  # noqa: E402
from meshcad_vtk.io._compact import concat_cell_sets  # noqa: E402
from meshcad_vtk.io._meshio import Block, raw_from_cells  # noqa: E402

# Node labels 1..5 are P[KEPT]; 900 is a reference node far away, in its own *NODE block
# after the solid as preprocessors write it (meshio alone keeps only the last block).
REAL_DECK = """*HEADING
tets, a point mass and axial springs on a reference node
*NODE, NSET=PART
{nodes}
*Element, type=C3D4, elset=Solid
1, 1, 2, 3, 4
** a comment inside the block (meshio alone stops the block here)
2, 2, 3, 4, 5
*NODE, NSET=REF
900, 40., 40., 40.
*ELEMENT, TYPE=MASS, ELSET=MASSES
101, 900
*MASS, ELSET=MASSES
2.5
*ELEMENT, TYPE=SPRINGA, ELSET=SPRINGS
201, 5, 900
202, 4,
900
*SPRING, ELSET=SPRINGS

1000.
*ELSET, ELSET=EALL, GENERATE
1, 202, 1
*ELSET, ELSET=BYLABEL
1, 2, 101, 201, 202
*ELSET, ELSET=BYNAME
SOLID, MASSES, SPRINGS
*ELSET, ELSET=ONLY_SPRINGS
201, 202
*NSET, NSET=GAPPY, GENERATE
1, 900, 1
*STEP
*STATIC
*END STEP
"""


def _deck_nodes(points=P[KEPT]):
    return "\n".join(f"{k + 1}, " + ", ".join(repr(float(x)) for x in p)
                     for k, p in enumerate(points))


def write_real_deck(tmp_path, deck=REAL_DECK, name="real.inp"):
    path = tmp_path / name
    path.write_text(deck.format(nodes=_deck_nodes()))
    return path


def _io_warnings(record, word="ignoring"):
    return [str(w.message) for w in record
            if issubclass(w.category, MeshcadWarning) and word in str(w.message)]


def test_meshio_alone_fails_on_the_real_deck(tmp_path):
    # The premise: meshio's reader rejects the whole deck over the MASS element.
    with pytest.raises(Exception, match="MASS"):
        meshio.abaqus.read(str(write_real_deck(tmp_path)))


def test_real_deck_keeps_the_solid_and_drops_mass_and_springs(tmp_path):
    path = write_real_deck(tmp_path)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        mesh = read_fe(path)
    assert set(mesh.cells) == {"tetra"}
    np.testing.assert_array_equal(mesh.node_ids, np.arange(5))  # node 900 is not kept
    np.testing.assert_allclose(mesh.points[mesh.cells["tetra"]], P[TETRA], atol=TOL)
    assert mesh.points.max() < 1.1  # the reference node never reaches the box
    dropped = _io_warnings(record)
    assert len(dropped) == 1, dropped
    assert "MASS x1" in dropped[0] and "SPRINGA x2" in dropped[0]  # 202 spans 2 lines
    assert "3 elements" in dropped[0] and str(path) in dropped[0]
    assert [w.filename for w in record if "ignoring" in str(w.message)] == [__file__]


def test_sets_over_dropped_elements_keep_their_solid_part(tmp_path):
    mesh = quiet_read(write_real_deck(tmp_path))
    sets = {k: {t: v.tolist() for t, v in d.items()} for k, d in mesh.cell_sets.items()}
    for name in ("Solid", "EALL", "BYLABEL", "BYNAME"):
        assert sets[name] == {"tetra": [0, 1]}, name
    # Sets of dropped elements only are left out, as sets of 1-D cells are.
    assert not {"MASSES", "SPRINGS", "ONLY_SPRINGS"} & set(sets)


def test_element_set_names_are_read_by_label_not_block_position(tmp_path):
    # meshio alone reads only the first name of "SKIN, SOLID" and puts an ELSET= of the
    # second block into the first when the first block has no ELSET=.
    deck = """*NODE
{nodes}
*ELEMENT, TYPE=S3
11, 1, 2, 3
*ELEMENT, TYPE=C3D4, ELSET=SOLID
1, 1, 2, 3, 4
2, 2, 3, 4, 5
*ELEMENT, TYPE=S3, ELSET=SKIN
12, 2, 3, 5
*ELSET, ELSET=ALL
SKIN, SOLID
*ELSET, elset=all
11
*ELSET, ELSET=LATE
EARLY
*ELSET, ELSET=EARLY
2, 12
"""
    mesh = quiet_read(write_real_deck(tmp_path, deck))
    sets = {k: {t: v.tolist() for t, v in d.items()} for k, d in mesh.cell_sets.items()}
    assert sets["SOLID"] == {"tetra": [0, 1]}
    assert sets["SKIN"] == {"triangle": [1]}
    # Abaqus adds a repeated *ELSET to the set; names are case-insensitive.
    assert sets["ALL"] == {"tetra": [0, 1], "triangle": [0, 1]}
    assert "all" not in sets
    assert sets["LATE"] == sets["EARLY"] == {"tetra": [1], "triangle": [1]}


def test_undefined_set_reference_warns_and_reads(tmp_path):
    deck = "*NODE\n{nodes}\n*ELEMENT, TYPE=C3D4, ELSET=SOLID\n1, 1, 2, 3, 4\n" \
           "*ELSET, ELSET=ALL\nSOLID, NOSUCH\n"
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        mesh = read_fe(write_real_deck(tmp_path, deck))
    assert len(_io_warnings(record, "NOSUCH")) == 1
    np.testing.assert_array_equal(mesh.cell_sets["ALL"]["tetra"], [0])


def test_several_node_blocks_and_gappy_nset(tmp_path):
    # meshio alone: the second *NODE block replaces the first, an *NSET GENERATE over
    # missing labels raises KeyError.
    deck = "*NODE\n{nodes}\n*ELEMENT, TYPE=C3D4\n1, 1, 2, 3, 4\n*NODE\n900, 9., 9., 9.\n" \
           "*ELEMENT, TYPE=T3D2\n7, 5, 900\n*ELEMENT, TYPE=C3D4\n2, 2, 3, 4, 5\n" \
           "*NSET, NSET=ALL, GENERATE\n1, 900, 1\n"
    path = write_real_deck(tmp_path, deck)
    with pytest.raises(Exception):  # noqa: B017 -- meshio raises KeyError here
        meshio.abaqus.read(str(path))
    mesh = quiet_read(path)
    np.testing.assert_allclose(mesh.points[mesh.cells["tetra"]], P[TETRA], atol=TOL)


def test_type_case_and_c3d4h_are_read(tmp_path):
    # meshio alone: the type lookup is case-sensitive and C3D4H maps to an undefined
    # 'tetra4'; both are 4-node tetrahedra.
    deck = "*NODE\n{nodes}\n*element, type=c3d4\n1, 1, 2, 3, 4\n" \
           "*ELEMENT, TYPE=C3D4H\n2, 2, 3, 4, 5\n"
    mesh = quiet_read(write_real_deck(tmp_path, deck))
    np.testing.assert_allclose(mesh.points[mesh.cells["tetra"]], P[TETRA], atol=TOL)


def test_every_type_meshio_maps_is_kept(tmp_path):
    table = meshio.abaqus._abaqus.abaqus_to_meshio_type
    lines = ["*NODE"] + [f"{k}, {k}., 0., 0." for k in range(1, 28)]
    for label, name in enumerate(table, start=1):
        n = meshio._common.num_nodes_per_cell.get(table[name], 4)  # C3D4H: 4 nodes
        lines += [f"*ELEMENT, TYPE={name}", f"{label}, " + ", ".join(map(str, range(1, n + 1)))]
    path = tmp_path / "all_types.inp"
    path.write_text("\n".join(lines) + "\n")
    mesh, _, notes = _abaqus.read(path)
    assert notes == []
    expected = [t if t in meshio._common.num_nodes_per_cell else "tetra" for t in table.values()]
    assert [c.type for c in mesh.cells] == expected
    assert {"C3D4H", "C3D15"} <= set(table)  # the two meshio cannot read by itself


def test_c3d15_wedges_are_read(tmp_path):
    # Two stacked unit triangles, z = 0 and z = 1, with mid-edge nodes (Abaqus order).
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
    edges = [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5)]
    pts = np.vstack([corners, [(corners[a] + corners[b]) / 2 for a, b in edges]])
    deck = "*NODE\n{nodes}\n*ELEMENT, TYPE=C3D15\n1, " + \
        ", ".join(str(k) for k in range(1, 11)) + ",\n" + \
        ", ".join(str(k) for k in range(11, 16)) + "\n"
    path = tmp_path / "wedge.inp"
    path.write_text(deck.format(nodes=_deck_nodes(pts)))
    mesh = quiet_read(path)
    assert set(mesh.cells) == {"wedge15"}
    np.testing.assert_allclose(mesh.points[mesh.cells["wedge15"][0]], pts, atol=TOL)


@pytest.mark.parametrize("etype", ["MASS", "ROTARYI", "SPRING1", "SPRING2", "SPRINGA",
                                   "DASHPOT1", "DASHPOTA", "CONN3D2", "CONN2D2", "JOINTC",
                                   "GAPUNI", "CPE4R"])
def test_unmapped_types_are_dropped_with_one_warning(tmp_path, etype):
    nodes = {"MASS": "5", "ROTARYI": "5", "SPRING1": "5", "DASHPOT1": "5"}.get(etype, "4, 5")
    deck = "*NODE\n{nodes}\n*ELEMENT, TYPE=C3D4\n1, 1, 2, 3, 4\n2, 2, 3, 4, 5\n" \
           f"*ELEMENT, TYPE={etype}, ELSET=X\n10, {nodes}\n11, {nodes}\n"
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        mesh = read_fe(write_real_deck(tmp_path, deck))
    dropped = _io_warnings(record)
    assert len(dropped) == 1 and f"{etype} x2" in dropped[0] and "2 elements" in dropped[0]
    assert len(mesh.cells["tetra"]) == 2


def test_deck_of_unmapped_types_only(tmp_path):
    deck = "*NODE\n{nodes}\n*ELEMENT, TYPE=SPRINGA\n1, 1, 2\n"
    path = write_real_deck(tmp_path, deck)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        with pytest.raises(MeshTopologyError, match="no 2-D or 3-D cells"):
            read_fe(path)
    assert len(_io_warnings(record, "SPRINGA x1")) == 1


def test_no_file_is_left_behind(tmp_path):
    path = write_real_deck(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    quiet_read(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert path.read_text() == REAL_DECK.format(nodes=_deck_nodes())  # not rewritten


def test_include_and_input_files_are_inlined(tmp_path):
    (tmp_path / "mesh").mkdir()
    (tmp_path / "mesh" / "nodes.inp").write_text(
        "** nodes of the part\n*NODE\n" + _deck_nodes() + "\n")
    (tmp_path / "mesh" / "tets.dat").write_text("1, 1, 2, 3, 4\n2, 2, 3, 4, 5\n")
    (tmp_path / "mesh" / "elements.inp").write_text(
        "*ELEMENT, TYPE=C3D4, ELSET=SOLID, INPUT=tets.dat\n"  # relative to its own deck
        "*ELEMENT, TYPE=MASS\n101, 5\n")
    deck = "*HEADING\nincludes\n*INCLUDE, INPUT=mesh/nodes.inp\n" \
           "*Include, input=\"mesh/elements.inp\"\n*ELSET, ELSET=ALL\nSOLID\n"
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        mesh = read_fe(write_real_deck(tmp_path, deck))
    assert len(_io_warnings(record, "MASS x1")) == 1
    np.testing.assert_allclose(mesh.points[mesh.cells["tetra"]], P[TETRA], atol=TOL)
    np.testing.assert_array_equal(mesh.cell_sets["ALL"]["tetra"], [0, 1])


def test_missing_include_names_it(tmp_path):
    path = write_real_deck(tmp_path, "*NODE\n{nodes}\n*INCLUDE, INPUT=gone.inp\n")
    with pytest.raises(MeshReadError, match="gone.inp") as info:
        read_fe(path)
    _assert_names_file(info, path)


def test_include_loop(tmp_path):
    (tmp_path / "b.inp").write_text("*INCLUDE, INPUT=a.inp\n")
    path = write_real_deck(tmp_path, "*NODE\n{nodes}\n*INCLUDE, INPUT=b.inp\n", "a.inp")
    with pytest.raises(MeshReadError, match="loop"):
        read_fe(path)


# ---------------------------------------------------------------- gmsh bookkeeping

# An MSH 4.1 file as gmsh writes it, with $Entities: the surface is bounded by curve 7,
# the volume by surface 1. meshio keeps those tags as a cell set gmsh:bounding_entities.
GMSH41_ENTITIES = """$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
2
2 1 "skin"
3 2 "solid"
$EndPhysicalNames
$Entities
0 1 1 1
7 0 0 0 1 1 0 0 0
1 0 0 0 1 1 1 1 1 1 7
1 0 0 0 1 1 1 1 2 1 1
$EndEntities
$Nodes
1 5 1 5
3 1 0 5
1
2
3
4
5
{coords}
$EndNodes
$Elements
2 4 1 4
2 1 2 2
1 1 2 3
2 2 3 5
3 1 4 2
3 1 2 3 4
4 2 3 4 5
$EndElements
"""


def test_gmsh41_bounding_entities_are_dropped_silently(tmp_path):
    path = tmp_path / "entities.msh"
    coords = "\n".join(" ".join(repr(float(x)) for x in p) for p in P[KEPT])
    path.write_text(GMSH41_ENTITIES.format(coords=coords))
    assert "gmsh:bounding_entities" in meshio.gmsh.read(str(path)).cell_sets
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        mesh = read_fe(path)
    assert _io_warnings(record) == []
    assert set(mesh.cell_sets) == {"skin", "solid"}
    np.testing.assert_array_equal(mesh.cell_sets["skin"]["triangle"], [0, 1])
    np.testing.assert_array_equal(mesh.cell_sets["solid"]["tetra"], [0, 1])
    np.testing.assert_allclose(mesh.points[mesh.cells["tetra"]], P[TETRA], atol=TOL)


def test_real_cell_set_warnings_are_kept():
    cells = [meshio.CellBlock("tetra", TETRA)]
    raw = raw_from_cells(P, cells, {}, {}, cell_sets={
        "gmsh:bounding_entities": [np.array([99])], "face_1": [np.array([0])],
        "face_9": [np.array([5])]})
    assert set(raw.cell_sets) == {"face_1", "face_9"}
    blocks = [Block("tetra", TETRA, 3)]
    with pytest.warns(MeshcadWarning, match="'face_9' cannot be mapped"):
        sets = concat_cell_sets(raw.cell_sets, blocks, [0], {0: 0}, "x.msh")
    np.testing.assert_array_equal(sets["face_1"]["tetra"], [0])


SAMPLES = sorted((Path(__file__).resolve().parent.parent / "sample_data").glob("*.msh"))


@pytest.mark.parametrize("path", SAMPLES, ids=[p.name for p in SAMPLES])
def test_sample_gmsh_files_read_without_warnings(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = read_fe(path)
    assert mesh.cell_sets and not any(k.startswith("gmsh:") for k in mesh.cell_sets)


# ---------------------------------------------------------------- what solvers write

def test_rmed_reads_as_med(tmp_path):
    # code_aster names its MED results .rmed (and .res.med, whose suffix is .med).
    med, _ = write_fixture(tmp_path, "med")
    rmed = tmp_path / "result.rmed"
    rmed.write_bytes(med.read_bytes())
    a, b = read_fe(med), read_fe(rmed)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.displacement == b.displacement == "U"
    assert ".rmed" in SUPPORTED_EXTENSIONS


def test_abaqus_nodes_with_two_coordinates_lie_at_z_zero(tmp_path):
    # Abaqus and ccx read a missing z (or y) as 0; blank fields are 0 too.
    path = tmp_path / "plane.inp"
    path.write_text("*NODE, NSET=ALL\n1, 0.0, 0.0\n2, 1.0, 0.0\n3, 0.0, 1.0,\n"
                    "4, 0.0, 0.0, 1.0\n5, 1.0,, 1.0\n6, 2.0\n"
                    "7, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0\n"  # a shell node's normal after z
                    "*element, type=C3D4, elset=E\n1, 1, 2, 3, 4\n2, 2, 5, 3, 4\n"
                    "3, 2, 6, 5, 4\n4, 5, 7, 3, 4\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshcadWarning)
        mesh = read_fe(path)
    np.testing.assert_array_equal(mesh.points, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1],
                                                [1, 0, 1], [2, 0, 0], [1, 1, 1]])


GMSH41_PARTIAL = """$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
1
2 7 "top"
$EndPhysicalNames
$Entities
0 0 2 1
1 0 0 0 1 1 1 1 7 0
2 0 0 0 1 1 1 0 0
1 0 0 0 1 1 1 0 2 1 2
$EndEntities
$Nodes
1 4 1 4
3 1 0 4
1
2
3
4
0 0 0
1 0 0
0 1 0
0 0 1
$EndNodes
$Elements
3 5 1 5
2 1 2 2
1 1 3 2
2 1 2 4
2 2 2 2
3 1 4 3
4 2 3 4
3 1 4 1
5 1 2 3 4
$EndElements
"""


def test_gmsh41_with_physical_tags_on_some_entities_only(tmp_path):
    # What gmsh -save_all writes with physical groups on some faces: meshio refuses its own
    # cell data ("Incompatible cell data 'gmsh:physical'"); every block is read, the
    # untagged ones at -1.
    path = tmp_path / "partial.msh"
    path.write_text(GMSH41_PARTIAL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshcadWarning)
        mesh = read_fe(path)
    assert len(mesh.cells["tetra"]) == 1 and len(mesh.cells["triangle"]) == 4
    np.testing.assert_array_equal(mesh.cell_data["gmsh:physical"]["triangle"], [7, 7, -1, -1])
    np.testing.assert_array_equal(mesh.cell_data["gmsh:geometrical"]["triangle"], [1, 1, 2, 2])
    # A file whose entities carry no physical tag at all reads as meshio reads it.
    import meshio

    bare = tmp_path / "bare.msh"
    bare.write_text(GMSH41_PARTIAL.replace("1 0 0 0 1 1 1 1 7 0", "1 0 0 0 1 1 1 0 0"))
    assert "gmsh:physical" not in read_fe(bare).cell_data
    assert "gmsh:physical" not in meshio.read(bare).cell_data
