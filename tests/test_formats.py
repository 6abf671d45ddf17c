"""The format registry (meshcad_vtk.io.formats) and io.point_fields: the point fields of a
file from its header, the same names and component counts a full read_fe gives."""

import os
import warnings

import meshio
import numpy as np
import pytest

from meshcad_vtk.errors import MeshReadError
from meshcad_vtk.io import SUPPORTED_EXTENSIONS, point_fields, read_fe
from meshcad_vtk.io.formats import FORMATS

DATA = os.path.join(os.path.dirname(__file__), "..", "sample_data")
P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
TETS = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])


def _from_full_read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = read_fe(path)
    # meshio's own bookkeeping (gmsh:dim_tags) is not a field of the user's.
    return {n: (v.shape[1] if np.ndim(v) == 2 else 1) for n, v in mesh.point_data.items()
            if not n.startswith("gmsh:")}


def test_every_extension_has_a_reader_times_and_fields():
    assert set(FORMATS) == set(SUPPORTED_EXTENSIONS)
    for ext, fmt in FORMATS.items():
        assert callable(fmt.read) and callable(fmt.times) and callable(fmt.fields), ext


@pytest.mark.parametrize("name", ["l_bracket_tet4.vtu", "pipe_bend_tet10.vtu",
                                  "l_bracket_tet4.msh", "exact_block_tet4.msh",
                                  "exact_block_tet10.msh",
                                  "block_hole_ccx.frd", "block_hole_ccx.inp"])
def test_sample_fields_match_a_full_read(name):
    path = os.path.join(DATA, name)
    assert point_fields(path) == _from_full_read(path)


def test_vtu_fields_come_from_the_header_without_meshio(monkeypatch):
    path = os.path.join(DATA, "l_bracket_tet4.vtu")
    want = _from_full_read(path)

    def no_read(*a, **k):
        raise AssertionError("point_fields read the whole file")

    monkeypatch.setattr(meshio.vtu, "read", no_read)
    monkeypatch.setattr(meshio.gmsh, "read", no_read)
    assert point_fields(path) == want and "U" in want
    assert point_fields(os.path.join(DATA, "l_bracket_tet4.msh"))["U"] == 3


# ASCII .msh: gmsh's own files in sample_data (meshio's ASCII writer prints numpy 2
# reprs, np.float64(0.0), that no reader takes).
@pytest.mark.parametrize("ext, binary", [(".vtu", False), (".vtu", True), (".msh", True),
                                         (".xdmf", None), (".exo", None)])
def test_written_files_list_their_fields(tmp_path, ext, binary, monkeypatch):
    if ext == ".exo":
        pytest.importorskip("netCDF4")
    if ext == ".xdmf":
        pytest.importorskip("h5py")
        monkeypatch.chdir(tmp_path)
    data = {"U": 0.01 * P, "T": P[:, 0].copy(), "V2": P[:, :2].copy()}
    if ext == ".msh":
        data.pop("V2")  # gmsh takes 1, 3 or 9 components
    if ext == ".exo":
        # Exodus stores components: DISPLX/Y/Z are joined into DISPL.
        data = {"DISPLX": P[:, 0], "DISPLY": P[:, 1], "DISPLZ": P[:, 2], "T": P[:, 0].copy()}
    mesh = meshio.Mesh(P, [("tetra", TETS)], point_data=data)
    path = tmp_path / f"m{ext}"
    kw = {}
    if ext == ".msh":
        kw = {"file_format": "gmsh", "binary": binary}
    elif ext == ".vtu":
        kw = {"binary": binary}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        meshio.write(str(path), mesh, **kw)
    got = point_fields(path)
    assert got == _from_full_read(path)
    if ext == ".exo":
        assert got["DISPL"] == 3
    else:
        assert got["U"] == 3 and got["T"] == 1


def test_a_file_without_point_fields_lists_none(tmp_path):
    path = tmp_path / "bare.vtu"
    meshio.write(str(path), meshio.Mesh(P, [("tetra", TETS)]))
    assert point_fields(path) == {}


def test_point_fields_refuses_what_read_fe_refuses(tmp_path):
    with pytest.raises(MeshReadError, match="no such file"):
        point_fields(tmp_path / "missing.vtu")
    bad = tmp_path / "part.txt"
    bad.write_text("x")
    with pytest.raises(MeshReadError, match="unknown file extension"):
        point_fields(bad)
    junk = tmp_path / "junk.vtu"
    junk.write_text("not xml at all")
    with pytest.raises(MeshReadError):
        point_fields(junk)
