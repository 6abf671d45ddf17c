"""numpy arrays <-> VTK data objects, through ``vtkmodules`` only (inside ParaView that is
ParaView's own VTK)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def polydata(points, triangles, *, point_data=None, field_data=None):
    """A ``vtkPolyData`` of triangles.

    Parameters
    ----------
    points : (p, 3) float
    triangles : (t, 3) int
    point_data : dict[str, (p,) or (p, k) array], optional
    field_data : dict[str, str or number], optional
        Small metadata (status, reason, ...), as one-tuple arrays.
    """
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints, vtkStringArray
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

    p = np.ascontiguousarray(points, dtype=np.float64)
    t = np.ascontiguousarray(triangles, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must have shape (p, 3), got {p.shape}.")
    if t.ndim != 2 or t.shape[1] != 3 or (len(t) and (t.min() < 0 or t.max() >= len(p))):
        raise InputError(f"triangles must be (t, 3) indices into the {len(p)} points.")
    out = vtkPolyData()
    vp = vtkPoints()
    vp.SetData(numpy_to_vtk(p, deep=True))
    out.SetPoints(vp)
    cells = vtkCellArray()
    offsets = np.arange(0, 3 * len(t) + 1, 3, dtype=np.int64)
    cells.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                  numpy_to_vtkIdTypeArray(t.ravel().copy(), deep=True))
    out.SetPolys(cells)
    for name, values in (point_data or {}).items():
        a = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        a.SetName(name)
        out.GetPointData().AddArray(a)
    for name, value in (field_data or {}).items():
        if isinstance(value, str):
            a = vtkStringArray()
            a.SetName(name)
            a.InsertNextValue(value)
        else:
            a = numpy_to_vtk(np.atleast_1d(np.asarray(value, dtype=float)), deep=True)
            a.SetName(name)
        out.GetFieldData().AddArray(a)
    return out


def multiblock(blocks):
    """A ``vtkMultiBlockDataSet`` of named blocks: sequence of (name, vtkDataObject)."""
    from vtkmodules.vtkCommonDataModel import vtkMultiBlockDataSet

    mb = vtkMultiBlockDataSet()
    mb.SetNumberOfBlocks(len(blocks))
    for i, (name, data) in enumerate(blocks):
        mb.SetBlock(i, data)
        mb.GetMetaData(i).Set(vtkMultiBlockDataSet.NAME(), str(name))
    return mb
