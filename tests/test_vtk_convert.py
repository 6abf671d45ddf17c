"""numpy <-> VTK (meshcad_vtk.vtk.convert) and Reconstruction.to_vtk."""

import os

import numpy as np
import pytest

pytest.importorskip("vtkmodules")

from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
from vtkmodules.vtkCommonDataModel import vtkMultiBlockDataSet  # noqa: E402

from meshcad_vtk.errors import InputError  # noqa: E402
from meshcad_vtk.pipeline import reconstruct  # noqa: E402
from meshcad_vtk.vtk.convert import multiblock, polydata  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "..", "sample_data")


def test_polydata_round_trip():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], float)
    t = np.array([[0, 1, 2], [1, 3, 2]])
    pd = polydata(p, t, point_data={"deviation": np.arange(4.0)}, field_data={"status": "ok", "mrms": 0.5})
    assert pd.GetNumberOfPoints() == 4 and pd.GetNumberOfCells() == 2
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetPoints().GetData()), p)
    conn = vtk_to_numpy(pd.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    np.testing.assert_array_equal(conn, t)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetPointData().GetArray("deviation")), np.arange(4.0))
    assert pd.GetFieldData().GetAbstractArray("status").GetValue(0) == "ok"
    assert vtk_to_numpy(pd.GetFieldData().GetArray("mrms"))[0] == 0.5
    with pytest.raises(InputError, match="indices"):
        polydata(p, np.array([[0, 1, 9]]))


def test_multiblock_names():
    a = polydata(np.eye(3), np.array([[0, 1, 2]]))
    mb = multiblock([("face_1", a), ("face_7", a)])
    assert mb.GetNumberOfBlocks() == 2
    assert mb.GetMetaData(1).Get(vtkMultiBlockDataSet.NAME()) == "face_7"


def test_reconstruction_to_vtk_has_one_block_per_face_with_deviation():
    rec = reconstruct(os.path.join(DATA, "block_hole_ccx.frd"))
    mb = rec.to_vtk(samples=3)
    assert mb.GetNumberOfBlocks() == len(rec.faces) == 7
    for i, fr in enumerate(rec.faces):
        block = mb.GetBlock(i)
        assert mb.GetMetaData(i).Get(vtkMultiBlockDataSet.NAME()) == f"face_{fr.id}"
        dev = vtk_to_numpy(block.GetPointData().GetArray("deviation"))
        fid = vtk_to_numpy(block.GetPointData().GetArray("face_id"))
        assert len(dev) == block.GetNumberOfPoints() > 0
        assert np.all(fid == fr.id) and np.all(dev >= 0)
        # The deviation colours what the report says: its largest value is within the
        # face's two-sided max distance.
        assert dev.max() <= fr.deviation.max_dist * (1 + 1e-9)
        assert block.GetFieldData().GetAbstractArray("status").GetValue(0) == fr.status
