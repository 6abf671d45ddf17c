"""meshcad_vtk.io.time_steps: the step times of a file without reading its mesh, one per
step read_fe can read (FEReader reports them to VTK as TIME_STEPS)."""

import os

import meshio
import numpy as np
import pytest

from meshcad_vtk.errors import MeshReadError
from meshcad_vtk.io import read_fe, time_steps

DATA = os.path.join(os.path.dirname(__file__), "..", "sample_data")
FRD = os.path.join(DATA, "block_hole_ccx.frd")

P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
TETS = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
U = 0.01 * P[:, [1, 2, 0]]


def test_xdmf_time_series(tmp_path):
    path = tmp_path / "series.xdmf"
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp_path)  # meshio puts the .h5 file in the working directory
        with meshio.xdmf.TimeSeriesWriter(str(path)) as w:
            w.write_points_cells(P, [("tetra", TETS)])
            for k, t in enumerate((0.0, 0.25, 1.5)):
                w.write_data(t, point_data={"U": (k + 1) * U})
    times = time_steps(path)
    assert times == [0.0, 0.25, 1.5]
    for k, t in enumerate(times):
        assert read_fe(path, step=k).time == t


def frd_two_steps(tmp_path):
    """The sample .frd with its DISP step repeated at time 2.0 and 1.5 x the displacement."""
    lines = open(FRD, encoding="latin-1").read().splitlines()
    head = next(i for i, l in enumerate(lines) if l.startswith(" -4  DISP"))
    start = head - 2  # the 1PSTEP line, then 100C
    assert lines[start].lstrip().startswith("1PSTEP") and lines[head - 1].startswith("  100C")
    end = next(i for i in range(head, len(lines)) if lines[i].startswith(" -3"))
    block = lines[start:end + 1]
    block[1] = block[1][:12] + f"{2.0:12.9f}" + block[1][24:]
    for j, l in enumerate(block):
        if l.startswith(" -1"):  # node label (3 + 10 chars), then 3 x 12-char values
            v = [float(l[13 + 12 * c:25 + 12 * c]) * 1.5 for c in range(3)]
            block[j] = l[:13] + "".join(f"{x:12.5E}" for x in v) + l[49:]
    path = tmp_path / "two.frd"
    path.write_text("\n".join(lines[:end + 1] + block + lines[end + 1:]) + "\n", encoding="latin-1")
    return path


def test_frd_steps(tmp_path):
    assert time_steps(FRD) == [1.0]
    path = frd_two_steps(tmp_path)
    assert time_steps(path) == [1.0, 2.0]
    a, b = read_fe(path, step=0), read_fe(path, step=1)
    assert (a.time, b.time) == (1.0, 2.0)
    np.testing.assert_allclose(b.points - b.reference_points, 1.5 * (a.points - a.reference_points),
                               rtol=1e-5, atol=1e-12)


def test_single_state_files_have_one_step(tmp_path):
    path = tmp_path / "m.vtu"
    meshio.write(path, meshio.Mesh(P, [("tetra", TETS)], point_data={"U": U}))
    assert time_steps(path) == [0.0]
    assert time_steps(os.path.join(DATA, "l_bracket_tet4.msh")) == [0.0]


def test_exodus_steps(tmp_path):
    netCDF4 = pytest.importorskip("netCDF4")
    path = tmp_path / "box.e"
    with netCDF4.Dataset(str(path), "w", format="NETCDF3_64BIT_OFFSET") as nc:
        nc.createDimension("num_nodes", 4)
        nc.createDimension("num_dim", 3)
        nc.createDimension("time_step", None)
        nc.createVariable("time_whole", "f8", ("time_step",))[:] = [0.0, 0.5, np.nan]
        for a in "xyz":
            nc.createVariable("coord" + a, "f8", ("num_nodes",))[:] = 0.0
    # A step without a finite time is numbered by its index.
    assert time_steps(path) == [0.0, 0.5, 2.0]


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(MeshReadError, match="no such file"):
        time_steps(tmp_path / "nothere.frd")
    bad = tmp_path / "x.txt"
    bad.write_text("1")
    with pytest.raises(MeshReadError, match="unknown file extension"):
        time_steps(bad)
