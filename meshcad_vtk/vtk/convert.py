"""numpy arrays and meshcad objects <-> VTK data objects, through ``vtkmodules`` only
(inside ParaView that is ParaView's own VTK; only VTK 9.2 API is used).

- :func:`polydata`, :func:`multiblock`: triangles and named blocks.
- :func:`unstructured_grid` / :func:`fe_mesh`: an :class:`FEMesh` as a
  ``vtkUnstructuredGrid`` (cells, point data, cell data, cell sets as ``cell_set:NAME``
  0/1 arrays, meshio field data as ``field_data:NAME``) and back; :func:`fe_mesh` takes any
  ``vtkDataSet``.
- :func:`boundary_polydata` / :func:`faces_from_polydata`: the boundary with its face ids
  (``face_id`` cells, ``boundary_index`` points, face names in field data) and back to the
  core :class:`~meshcad_vtk.core.topology.faces.Face` objects.
- :func:`fit_blocks` / :func:`model_from_blocks`: the fitted faces, one block per
  face with its B-spline and its mesh in field data, and back to a
  :class:`~meshcad_vtk.core.model.Model` that builds the same B-rep without
  refitting. The field-data layout is listed in :data:`BLOCK_FIELDS`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from ..core.options import OPTIONS, FitOptions
from ..core.topology.mesh import SURFACE_CELLS, VOLUME_CELLS, FEMesh
from .._files import json_default
from ..errors import InputError
from ..io import apply_displacement, check_scale, pick_displacement

#: meshio cell type -> VTK cell type id (node order is the same: meshio uses VTK's).
MESHIO_TO_VTK = {
    "tetra": 10, "tetra10": 24, "hexahedron": 12, "hexahedron20": 25, "hexahedron27": 29,
    "wedge": 13, "wedge15": 26, "wedge18": 32, "pyramid": 14, "pyramid13": 27,
    "pyramid14": 37, "triangle": 5, "triangle6": 22, "triangle7": 34, "quad": 9,
    "quad8": 23, "quad9": 28,
}
_NODES = {"tetra": 4, "tetra10": 10, "hexahedron": 8, "hexahedron20": 20, "hexahedron27": 27,
          "wedge": 6, "wedge15": 15, "wedge18": 18, "pyramid": 5, "pyramid13": 13,
          "pyramid14": 14, "triangle": 3, "triangle6": 6, "triangle7": 7, "quad": 4,
          "quad8": 8, "quad9": 9}
_VTK_TO_MESHIO = {v: k for k, v in MESHIO_TO_VTK.items()}
# Other VTK cells read as meshio types: (vtk id, nodes) -> (type, node permutation).
_VTK_POLYGON, _VTK_PIXEL, _VTK_VOXEL = 7, 8, 11
_EXTRA = {(_VTK_POLYGON, 3): ("triangle", None), (_VTK_POLYGON, 4): ("quad", None),
          (_VTK_PIXEL, 4): ("quad", [0, 1, 3, 2]),
          (_VTK_VOXEL, 8): ("hexahedron", [0, 1, 3, 2, 4, 5, 7, 6])}

#: Prefixes of the grid arrays that carry cell sets and meshio field data.
CELL_SET_PREFIX = "cell_set:"
FIELD_DATA_PREFIX = "field_data:"

#: Field data of each FitFaces block (``face_<id>``), for :func:`model_from_blocks`.
#: Name -> what it holds; "(k,)" arrays are tuples of k components.
BLOCK_FIELDS = {
    "model": "str: JSON {source, displacement, scale, diagonal, options} of the whole model",
    "face_id": "int64 (1,)", "name": "str ('' for none)", "body": "int64 (1,)",
    "closed": "int64 (1,): 1 for a face without border",
    "status": "str: ok, tolerance_missed, plane_fallback or failed", "reason": "str",
    "points": "int64 (1,): mesh nodes", "inserted": "int64 (1,)",
    "seconds": "float (1,)", "insert_seconds": "float (1,)",
    # the face's own mesh and topology (core.faces.Face)
    "face_points": "float (n, 3)", "face_triangles": "int64 (m, 3)",
    "vertex_index": "int64 (n,): index in the model's boundary points",
    "triangle_index": "int64 (m,)",
    "loops": "int64: local point indices of all loops, concatenated",
    "loop_offsets": "int64 (L + 1,)",
    "chain_neighbour": "int64 (C,): neighbour face id of each chain (-1: free border)",
    "chain_nodes": "int64: boundary point indices of all chains, concatenated",
    "chain_offsets": "int64 (C + 1,)",
    # the surface (absent when status is failed)
    "degree": "int64 (2,)", "knots_u": "float", "knots_v": "float",
    "control_points": "float (nu * nv, 3): the net, u major",
    "control_shape": "int64 (3,): nu, nv, 3", "periodic": "int64 (2,)",
    "uv": "float (n, 2): fitted parameters of the face's nodes",
    "control_net": "int64 (2,)", "base": "str", "tolerance": "float (1,)",
    "tolerance_met": "int64 (1,): the fit's error at the nodes within the tolerance",
    "data_max_dist": "float (1,): fit_surface's figures at all the points it fitted",
    "data_mean_dist": "float (1,)", "data_rms": "float (1,)", "lm_iterations": "int64 (1,)",
    "fit_seconds": "float (1,)",
    # the fit's error at the FE nodes, and the two-sided deviation against the facets
    # (the mesh's chordal error included); absent when failed
    "fit_mean_dist": "float (1,)", "fit_mrms": "float (1,)", "fit_max_dist": "float (1,)",
    "volume_change": "float (1,): signed volume between the facets and the surface",
    "mean_dist": "float (1,): chordal", "mrms": "float (1,): chordal",
    "max_dist": "float (1,): chordal",
    "max_dist_rel": "float (1,)", "rms_to_surface": "float (1,)", "rms_to_mesh": "float (1,)",
    "diagonal": "float (1,): the face's bounding-box diagonal",
    "point_deviation": "float (n,): distance of each node to the surface",
}


# --------------------------------------------------------------------------------------
# Arrays
# --------------------------------------------------------------------------------------
def _vtk_array(values, name):
    """A named VTK data array (deep copy); bool becomes uint8, (n, a, b) becomes (n, a*b)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk

    a = np.asarray(values)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if a.ndim > 2:
        a = a.reshape(len(a), -1)
    arr = numpy_to_vtk(np.ascontiguousarray(a), deep=True)
    arr.SetName(name)
    return arr


def _string_array(name, values):
    from vtkmodules.vtkCommonCore import vtkStringArray

    a = vtkStringArray()
    a.SetName(name)
    for v in values:
        a.InsertNextValue(str(v))
    return a


def _numpy(arr):
    """A VTK data array as numpy (copy), (n,) or (n, c)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    out = np.array(vtk_to_numpy(arr))
    if arr.GetNumberOfComponents() > 1:
        out = out.reshape(-1, arr.GetNumberOfComponents())
    return out


def _strings(arr):
    return [arr.GetValue(i) for i in range(arr.GetNumberOfValues())]


def _is_string(arr):
    from vtkmodules.vtkCommonCore import vtkStringArray

    return isinstance(arr, vtkStringArray)


def set_field(fd, name, value):
    """Add ``value`` (a string, a number or an array) to field data ``fd`` as ``name``."""
    if isinstance(value, str):
        fd.AddArray(_string_array(name, [value]))
    else:
        fd.AddArray(_vtk_array(np.atleast_1d(np.asarray(value)), name))


def field_dict(obj):
    """Field data of a VTK data object as a dict: numpy arrays, or str for one-value
    string arrays (a list of str for longer ones)."""
    fd = obj.GetFieldData()
    out = {}
    for i in range(fd.GetNumberOfArrays()):
        arr = fd.GetAbstractArray(i)
        if arr is None or arr.GetName() is None:
            continue
        if _is_string(arr):
            s = _strings(arr)
            out[arr.GetName()] = s[0] if len(s) == 1 else s
        else:
            out[arr.GetName()] = _numpy(arr)
    return out


def polydata(points, triangles, *, point_data=None, field_data=None, cell_data=None):
    """A ``vtkPolyData`` of triangles.

    Parameters
    ----------
    points : (p, 3) float
    triangles : (t, 3) int
    point_data : dict[str, (p,) or (p, k) array], optional
    field_data : dict[str, str or number or array], optional
        Metadata, as one-value arrays (strings, numbers) or whole arrays.
    cell_data : dict[str, (t,) or (t, k) array], optional
    """
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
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
        out.GetPointData().AddArray(_vtk_array(values, name))
    for name, values in (cell_data or {}).items():
        out.GetCellData().AddArray(_vtk_array(values, name))
    for name, value in (field_data or {}).items():
        if isinstance(value, str):
            set_field(out.GetFieldData(), name, value)
        elif np.ndim(value) == 0:
            set_field(out.GetFieldData(), name, float(value))
        else:
            set_field(out.GetFieldData(), name, value)
    return out


def point_cloud(points, *, point_data=None):
    """A ``vtkPolyData`` of points, one vertex cell each (so that they render)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    out = vtkPolyData()
    vp = vtkPoints()
    vp.SetData(numpy_to_vtk(p, deep=True))
    out.SetPoints(vp)
    verts = vtkCellArray()
    verts.SetData(numpy_to_vtkIdTypeArray(np.arange(len(p) + 1, dtype=np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(np.arange(len(p), dtype=np.int64), deep=True))
    out.SetVerts(verts)
    for name, values in (point_data or {}).items():
        out.GetPointData().AddArray(_vtk_array(values, name))
    return out


def multiblock(blocks):
    """A ``vtkMultiBlockDataSet`` of named blocks: sequence of (name, vtkDataObject or
    None); a None block leaves its slot empty (named)."""
    from vtkmodules.vtkCommonDataModel import vtkMultiBlockDataSet

    mb = vtkMultiBlockDataSet()
    mb.SetNumberOfBlocks(len(blocks))
    for i, (name, data) in enumerate(blocks):
        mb.SetBlock(i, data)
        mb.GetMetaData(i).Set(vtkMultiBlockDataSet.NAME(), str(name))
    return mb


def _points_of(ds):
    from vtkmodules.util.numpy_support import vtk_to_numpy

    if ds.GetNumberOfPoints() == 0 or ds.GetPoints() is None:
        return np.zeros((0, 3))
    return np.array(vtk_to_numpy(ds.GetPoints().GetData()), dtype=np.float64).reshape(-1, 3)


# --------------------------------------------------------------------------------------
# FEMesh <-> vtkUnstructuredGrid
# --------------------------------------------------------------------------------------
def unstructured_grid(mesh):
    """An :class:`FEMesh` as a ``vtkUnstructuredGrid``.

    Points are ``mesh.points`` (deformed); cells keep their blocks' order. Point data are
    ``mesh.point_data`` (the displacement among them); each cell array spans all cells,
    -1 (integers) or NaN (floats) on the cell types that do not carry it; each cell set
    is a uint8 cell array ``cell_set:NAME`` (1 for members); meshio field data (gmsh
    physical names) are field arrays ``field_data:NAME``; field data ``source``,
    ``displacement`` ("" for none), ``scale`` and, when known, ``TimeValue``.
    :func:`fe_mesh` turns it back into the same :class:`FEMesh`.
    """
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import VTK_UNSIGNED_CHAR, vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkUnstructuredGrid

    if not isinstance(mesh, FEMesh):
        raise InputError(f"unstructured_grid needs an FEMesh, got {type(mesh).__name__}.")
    grid = vtkUnstructuredGrid()
    vp = vtkPoints()
    vp.SetData(numpy_to_vtk(np.ascontiguousarray(mesh.points, dtype=np.float64), deep=True))
    grid.SetPoints(vp)
    kinds = [t for t in mesh.cells if t in MESHIO_TO_VTK]
    sizes = {t: len(mesh.cells[t]) for t in kinds}
    total = sum(sizes.values())
    types = np.concatenate([np.full(sizes[t], MESHIO_TO_VTK[t], dtype=np.uint8) for t in kinds]
                           or [np.zeros(0, np.uint8)])
    npc = np.concatenate([np.full(sizes[t], _NODES[t], dtype=np.int64) for t in kinds]
                         or [np.zeros(0, np.int64)])
    conn = np.concatenate([np.asarray(mesh.cells[t], dtype=np.int64).ravel() for t in kinds]
                          or [np.zeros(0, np.int64)])
    offsets = np.concatenate([[0], np.cumsum(npc)]).astype(np.int64)
    ca = vtkCellArray()
    ca.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True), numpy_to_vtkIdTypeArray(conn, deep=True))
    grid.SetCells(numpy_to_vtk(types, deep=True, array_type=VTK_UNSIGNED_CHAR), ca)

    for name, values in mesh.point_data.items():
        v = np.asarray(values)
        if v.dtype.kind in "biuf" and len(v) == len(mesh.points):
            grid.GetPointData().AddArray(_vtk_array(v, name))
    start = dict(zip(kinds, np.concatenate([[0], np.cumsum([sizes[t] for t in kinds])])))
    for name, by_type in mesh.cell_data.items():
        full = _spread(by_type, kinds, sizes, total)
        if full is not None:
            grid.GetCellData().AddArray(_vtk_array(full, name))
    for name, by_type in mesh.cell_sets.items():
        member = np.zeros(total, dtype=np.uint8)
        for t, idx in by_type.items():
            if t in start:
                member[start[t] + np.asarray(idx, dtype=np.int64)] = 1
        grid.GetCellData().AddArray(_vtk_array(member, CELL_SET_PREFIX + str(name)))
    fd = grid.GetFieldData()
    for name, value in mesh.field_data.items():
        v = np.asarray(value)
        if v.dtype.kind in "biuf":
            fd.AddArray(_vtk_array(np.atleast_1d(v).ravel(), FIELD_DATA_PREFIX + str(name)))
    set_field(fd, "source", mesh.source or "")
    set_field(fd, "displacement", mesh.displacement or "")
    set_field(fd, "scale", float(mesh.scale))
    if mesh.time is not None:
        set_field(fd, "TimeValue", float(mesh.time))
    return grid


def _spread(by_type, kinds, sizes, total):
    """Per-type cell values -> one array over all cells (-1 / NaN where a type has none)."""
    present = {t: np.asarray(v) for t, v in by_type.items() if t in sizes}
    if not present or any(v.dtype.kind not in "biuf" for v in present.values()):
        return None
    shapes = {v.shape[1:] for v in present.values()}
    if len(shapes) != 1 or any(len(v) != sizes[t] for t, v in present.items()):
        return None
    dtype = np.result_type(*present.values())
    if dtype == bool:
        dtype = np.dtype(np.int64)
    fill = -1 if dtype.kind in "iu" else np.nan
    if dtype.kind == "u":
        dtype = np.dtype(np.int64)
    (tail,) = shapes
    parts = [present[t].astype(dtype) if t in present else np.full((sizes[t],) + tail, fill, dtype)
             for t in kinds]
    return np.concatenate(parts) if parts else np.zeros((total,) + tail, dtype)


def is_dataset(obj):
    """Whether ``obj`` is a ``vtkDataSet`` (a pyvista dataset is one); False where VTK is
    not installed."""
    try:
        from vtkmodules.vtkCommonDataModel import vtkDataSet
    except ImportError:
        return False
    return isinstance(obj, vtkDataSet)


def fe_mesh(dataset, *, displacement=None, scale=1.0):
    """Any ``vtkDataSet`` (an unstructured grid, a polydata, ...) as an :class:`FEMesh`.

    Volume and surface cells become meshio-typed blocks in the order of their first
    appearance (polygons of 3/4 points as triangles/quads, pixels and voxels reordered
    as quads and hexahedra; strips and larger polygons are triangulated first); other
    cells (vertices, lines, polyhedra) are dropped. Cell arrays are split by type; a type
    whose values are all -1 (integers) or NaN (floats) does not carry the array (as
    :func:`unstructured_grid` writes them); ``cell_set:NAME`` arrays become cell sets,
    ``field_data:NAME`` field arrays meshio field data, field data ``source``,
    ``displacement``, ``scale`` and ``TimeValue`` the mesh's attributes.

    Parameters
    ----------
    dataset : vtkDataSet
    displacement : str, optional
        A point array to add to the points (times ``scale``); ``"none"``: the points as
        they are. Default None detects one, as :func:`meshcad_vtk.read_fe` does, unless
        the dataset is already deformed: meshcad's own output (FEReader,
        :func:`unstructured_grid`) says so in its field data ``displacement``, and its
        undeformed points are the points less ``scale`` times that field. A name on
        such a dataset is an InputError (it would be applied twice).
    scale : float

    Returns
    -------
    FEMesh
        Only the points the kept cells use (``node_ids`` their index in the dataset).
    """
    from vtkmodules.vtkCommonDataModel import vtkDataSet

    if not isinstance(dataset, vtkDataSet):
        raise InputError(f"fe_mesh needs a vtkDataSet, got {type(dataset).__name__}.")
    scale = check_scale(scale)
    grid = _as_unstructured(dataset)
    cells_by_type, index_by_type = _cell_blocks(grid)
    used = np.unique(np.concatenate([c.ravel() for c in cells_by_type.values()])) \
        if cells_by_type else np.zeros(0, np.int64)
    points = _points_of(grid)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    cells = {t: remap[c] for t, c in cells_by_type.items()}
    point_data = {name: values[used] for name, values in _arrays(grid.GetPointData())}
    cell_data, cell_sets = _cell_arrays(grid, index_by_type)
    meta = field_dict(dataset)
    field_data = {k[len(FIELD_DATA_PREFIX):]: np.asarray(v) for k, v in meta.items()
                  if k.startswith(FIELD_DATA_PREFIX)}
    source = meta.get("source", "") if isinstance(meta.get("source"), str) else ""
    pts, reference = points[used], None
    shown = meta.get("displacement")
    if isinstance(shown, str) and shown and displacement not in (None, "none"):
        # The field was applied once already (the reader's output): twice moves it 2x.
        raise InputError(
            f"{source or 'the dataset'}: the points are already deformed by {shown!r} "
            f"(meshcad's reader applied it); adding {displacement!r} would move them "
            "again. Leave Displacement at (auto), or read the file undeformed.")
    if displacement is None and isinstance(shown, str):
        # Already deformed by meshcad (or found to need none): taken as shown; the
        # undeformed points are recovered where the field is still there (for morph).
        disp, scl = shown or None, float(np.ravel(meta.get("scale", [1.0]))[0])
        if disp is not None and disp in point_data:
            _, vectors = pick_displacement(point_data, disp, source or "the dataset")
            if vectors is not None:
                reference = pts - scl * vectors
    else:
        disp, vectors = pick_displacement(point_data, displacement, source or "the dataset")
        scl = scale if vectors is not None else 1.0
        if vectors is not None:
            reference, pts = pts, apply_displacement(pts, vectors, scale, disp, source)
    t = meta.get("TimeValue")
    return FEMesh(points=pts, cells=cells, cell_data=cell_data, point_data=point_data,
                  cell_sets=cell_sets, field_data=field_data, source=source,
                  reference_points=reference, node_ids=used, displacement=disp, scale=scl,
                  time=None if t is None else float(np.ravel(t)[0]))


def _as_unstructured(dataset):
    """The dataset as a vtkUnstructuredGrid (polydata strips and polygons triangulated)."""
    from vtkmodules.vtkCommonDataModel import vtkPolyData, vtkUnstructuredGrid

    if isinstance(dataset, vtkPolyData) and _needs_triangulation(dataset):
        dataset = _triangulate(dataset)
    if isinstance(dataset, vtkUnstructuredGrid):
        return dataset
    from vtkmodules.vtkFiltersCore import vtkAppendFilter

    app = vtkAppendFilter()
    app.AddInputData(dataset)
    app.Update()
    return app.GetOutput()


def _cell_blocks(grid):
    """meshio-typed connectivity of the grid's cells, by type in order of first
    appearance, and each block's cell indices in the grid."""
    n_cells = grid.GetNumberOfCells()
    if n_cells:
        from vtkmodules.util.numpy_support import vtk_to_numpy

        vtypes = np.array(vtk_to_numpy(_cell_types(grid)), dtype=np.int64)
        cells = grid.GetCells()
        offsets = np.array(vtk_to_numpy(cells.GetOffsetsArray()), dtype=np.int64)
        conn = np.array(vtk_to_numpy(cells.GetConnectivityArray()), dtype=np.int64)
    else:
        vtypes = np.zeros(0, np.int64)
        offsets = np.zeros(1, np.int64)
        conn = np.zeros(0, np.int64)
    npc = np.diff(offsets)
    # meshio type and permutation of every cell kind present (loop over cell kinds).
    groups = {}
    kinds_present = np.unique(vtypes * (1 << 20) + npc)
    for vt, k in zip((kinds_present >> 20).tolist(), (kinds_present & ((1 << 20) - 1)).tolist()):
        name = _VTK_TO_MESHIO.get(vt)
        perm = None
        if name is None or _NODES[name] != k:
            name, perm = _EXTRA.get((vt, k), (None, None))
        if name is None:
            continue
        groups.setdefault(name, []).append((vt, k, perm))
    first = {}
    for name, kinds in groups.items():
        sel = np.zeros(len(vtypes), dtype=bool)
        for vt, k, _ in kinds:
            sel |= (vtypes == vt) & (npc == k)
        first[name] = int(np.flatnonzero(sel)[0])
    cells_by_type, index_by_type = {}, {}
    for name in sorted(groups, key=first.get):
        idx_parts, rows_parts = [], []
        for vt, k, perm in groups[name]:
            idx = np.flatnonzero((vtypes == vt) & (npc == k))
            rows = conn[offsets[idx][:, None] + np.arange(k)]
            if perm is not None:
                rows = rows[:, perm]
            idx_parts.append(idx)
            rows_parts.append(rows)
        idx = np.concatenate(idx_parts)
        rows = np.concatenate(rows_parts)
        o = np.argsort(idx, kind="stable")
        cells_by_type[name], index_by_type[name] = rows[o], idx[o]
    return cells_by_type, index_by_type


def _arrays(attrs):
    """(name, numpy values) of every named data array of point or cell data."""
    for i in range(attrs.GetNumberOfArrays()):
        arr = attrs.GetArray(i)
        if arr is not None and arr.GetName() is not None:
            yield arr.GetName(), _numpy(arr)


def _cell_arrays(grid, index_by_type):
    """Cell data split by cell type, and the ``cell_set:NAME`` arrays as cell sets."""
    cell_data, cell_sets = {}, {}
    for name, values in _arrays(grid.GetCellData()):
        if name.startswith(CELL_SET_PREFIX):
            by_type = {t: np.flatnonzero(values[idx] != 0).astype(np.int64)
                       for t, idx in index_by_type.items()}
            cell_sets[name[len(CELL_SET_PREFIX):]] = {t: v for t, v in by_type.items() if len(v)}
            continue
        by_type = {}
        for t, idx in index_by_type.items():
            v = values[idx]
            fill = np.isnan(v) if v.dtype.kind == "f" else (v == -1)
            if len(v) and not np.all(fill):
                by_type[t] = v
        if by_type:
            cell_data[name] = by_type
    return cell_data, cell_sets


def _cell_types(grid):
    """The per-cell type array: ``GetCellTypes()`` from VTK 9.6 on (where
    ``GetCellTypesArray`` is deprecated), ``GetCellTypesArray()`` before (VTK 9.2)."""
    from vtkmodules.vtkCommonCore import vtkUnsignedCharArray

    try:
        types = grid.GetCellTypes()
    except TypeError:  # VTK < 9.6: GetCellTypes(vtkCellTypes) fills distinct types
        types = None
    return types if isinstance(types, vtkUnsignedCharArray) else grid.GetCellTypesArray()


def _needs_triangulation(pd):
    from vtkmodules.util.numpy_support import vtk_to_numpy

    if pd.GetNumberOfStrips():
        return True
    if not pd.GetNumberOfPolys():
        return False
    off = vtk_to_numpy(pd.GetPolys().GetOffsetsArray())
    return bool(np.any(np.diff(off) > 4))


def _triangulate(pd):
    from vtkmodules.vtkFiltersCore import vtkTriangleFilter

    tf = vtkTriangleFilter()
    tf.SetInputData(pd)
    tf.PassVertsOff()
    tf.PassLinesOff()
    tf.Update()
    out = tf.GetOutput()
    out.GetFieldData().ShallowCopy(pd.GetFieldData())
    return out


# --------------------------------------------------------------------------------------
# Boundary <-> polydata
# --------------------------------------------------------------------------------------
@dataclass(kw_only=True)
class SurfaceMesh(FEMesh):
    """An :class:`FEMesh` of boundary triangles that remembers the whole model's
    bounding-box diagonal (which sets the B-rep precision)."""

    model_diagonal: float | None = None

    @property
    def diagonal(self) -> float:
        if self.model_diagonal is not None:
            return float(self.model_diagonal)
        return FEMesh.diagonal.fget(self)


def boundary_polydata(mesh, boundary, labels, names):
    """The boundary triangles of a mesh with their face ids, as ``vtkPolyData``.

    Points are ``boundary.points`` (point array ``boundary_index``: 0..n-1, the index in
    the core :class:`~meshcad_vtk.core.topology.boundary.Boundary`, and the mesh's point arrays
    at those nodes), triangles ``boundary.triangles`` (cell array ``face_id``); field
    data ``face_ids`` (int64) and ``face_names`` (str, "" for none) side by side, and
    ``source``, ``displacement``, ``scale``, ``diagonal`` of the model.
    """
    point_data = {}
    for name, values in mesh.point_data.items():
        v = np.asarray(values)
        if v.dtype.kind in "biuf" and len(v) == len(mesh.points) and name != "boundary_index":
            point_data[name] = v[boundary.node_index]
    point_data["boundary_index"] = np.arange(len(boundary.points), dtype=np.int64)
    out = polydata(boundary.points, boundary.triangles, point_data=point_data,
                   cell_data={"face_id": np.asarray(labels, dtype=np.int64)})
    fd = out.GetFieldData()
    ids = sorted(int(i) for i in names)
    fd.AddArray(_vtk_array(np.array(ids, dtype=np.int64), "face_ids"))
    fd.AddArray(_string_array("face_names", [names[i] or "" for i in ids]))
    set_field(fd, "source", mesh.source or "")
    set_field(fd, "displacement", mesh.displacement or "")
    set_field(fd, "scale", float(mesh.scale))
    set_field(fd, "diagonal", float(mesh.diagonal))
    return out


#: Cell arrays a face array is usually one of, first in the list a panel offers.
TAG_ARRAYS = ("gmsh:physical", "gmsh:geometrical")


def _natural(name):
    """Sort key: digit runs as numbers, so face_2 comes before face_10."""
    import re

    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def face_array_choices(dataset):
    """The dataset's cell arrays that can hold a face id (one integer component), in the
    order a user looks for them: gmsh's tags, other arrays (a face_id), then the cell
    sets (``cell_set:NAME``), each group in natural order. [] for no dataset."""
    if dataset is None or not hasattr(dataset, "GetCellData"):
        return []
    cd = dataset.GetCellData()
    names = []
    for i in range(cd.GetNumberOfArrays()):
        a = cd.GetArray(i)
        if a is None or a.GetNumberOfComponents() != 1 or not a.GetName():
            continue
        if a.GetDataTypeAsString() in ("float", "double"):
            continue
        names.append(a.GetName())
    tags = [n for n in TAG_ARRAYS if n in names]
    sets = sorted((n for n in names if n.startswith(CELL_SET_PREFIX)), key=_natural)
    other = sorted((n for n in names if n not in tags and n not in sets), key=_natural)
    return tags + other + sets


def faces_from_polydata(pd, *, face_array="face_id"):
    """Rebuild the core faces from a polydata with a face-id cell array.

    The polydata is :func:`boundary_polydata`'s (or any triangulated, consistently
    oriented surface with integer face ids >= 0); points are put back in
    ``boundary_index`` order when that array is a permutation, so the faces and their
    chains are the ones :func:`~meshcad_vtk.core.topology.faces.faces_from_mesh` gave.

    Returns
    -------
    faces : list of Face
        :func:`~meshcad_vtk.core.topology.faces.build_faces` of the surface.
    mesh : SurfaceMesh
        The surface as a triangle mesh with the model's source, displacement, scale and
        diagonal (from the field data when present), for the Model.
    """
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonDataModel import vtkPolyData

    from ..core.topology.boundary import Boundary
    from ..core.topology.faces import build_faces

    if not isinstance(pd, vtkPolyData):
        raise InputError(f"faces_from_polydata needs a vtkPolyData, got {type(pd).__name__}.")
    if pd.GetNumberOfVerts() or pd.GetNumberOfLines() or _needs_triangulation(pd):
        pd = _triangulate(pd)
    arr = pd.GetCellData().GetArray(face_array)
    if arr is None:
        raise InputError(
            f"the surface has no {face_array!r} cell array (cell arrays: "
            f"{_names(pd.GetCellData())}); put BoundaryFaces before this filter.")
    labels = _numpy(arr)
    if labels.ndim != 1 or (labels.dtype.kind == "f" and not np.all(labels == np.round(labels))):
        raise InputError(f"cell array {face_array!r} must hold one integer face id per cell.")
    labels = labels.astype(np.int64)
    points = _points_of(pd)
    m = pd.GetNumberOfPolys()
    if m == 0:
        raise InputError("the surface has no triangles.")
    tri = np.array(vtk_to_numpy(pd.GetPolys().GetConnectivityArray()), dtype=np.int64).reshape(-1, 3)
    used = np.unique(tri)
    bi = pd.GetPointData().GetArray("boundary_index")
    order = None
    if bi is not None:
        b = _numpy(bi).astype(np.int64).ravel()
        if len(b) == len(points) and np.array_equal(np.sort(b), np.arange(len(points))):
            order = b
    if order is None:
        # No boundary order: keep the points the triangles use, in their order.
        order = np.full(len(points), -1, dtype=np.int64)
        order[used] = np.arange(len(used))
    pts = np.zeros((int(order.max()) + 1, 3))
    keep = order >= 0
    pts[order[keep]] = points[keep]
    tri = order[tri]
    boundary = Boundary(points=pts, node_index=np.arange(len(pts), dtype=np.int64),
                        triangles=tri, facet=np.arange(m, dtype=np.int64),
                        facet_nodes=np.full((m, 4), -1, dtype=np.int64),
                        cell_type=np.full(m, "triangle"), cell_index=np.arange(m, dtype=np.int64),
                        solid=True)
    meta = field_dict(pd)
    names = {}
    if "face_ids" in meta and "face_names" in meta:
        fnames = meta["face_names"]
        fnames = [fnames] if isinstance(fnames, str) else fnames
        for i, n in zip(np.ravel(meta["face_ids"]).tolist(), fnames):
            names[int(i)] = n or None
    faces = build_faces(boundary, labels, names)
    diag = meta.get("diagonal")
    mesh = SurfaceMesh(points=pts, cells={"triangle": tri},
                       source=meta["source"] if isinstance(meta.get("source"), str) else "",
                       displacement=(meta.get("displacement") or None)
                       if isinstance(meta.get("displacement", ""), str) else None,
                       scale=float(np.ravel(meta.get("scale", [1.0]))[0]),
                       model_diagonal=None if diag is None else float(np.ravel(diag)[0]))
    return faces, mesh


def _names(attrs):
    return [attrs.GetArrayName(i) for i in range(attrs.GetNumberOfArrays())]


# --------------------------------------------------------------------------------------
# Fitted faces <-> multiblock
# --------------------------------------------------------------------------------------
def _model_json(rec):
    m = rec.mesh
    return json.dumps({"source": m.source or "", "displacement": m.displacement,
                       "scale": float(m.scale), "diagonal": float(m.diagonal),
                       "options": rec.options.as_dict()}, default=json_default)


def _face_fields(fr):
    """The field-data entries of one face (:data:`BLOCK_FIELDS`)."""
    f = fr.face
    i64 = np.int64
    loops = list(f.loops)
    nb = [(int(k), np.asarray(c, dtype=i64)) for k, cl in f.neighbours.items() for c in cl]
    d = {
        "face_id": np.array([fr.id], i64), "name": fr.name or "",
        "body": np.array([f.body], i64), "closed": np.array([int(f.closed)], i64),
        "status": fr.status, "reason": fr.reason or "",
        "points": np.array([fr.points], i64), "inserted": np.array([fr.inserted], i64),
        "seconds": np.array([fr.seconds]), "insert_seconds": np.array([fr.insert_seconds]),
        "face_points": np.asarray(f.points, dtype=np.float64),
        "face_triangles": np.asarray(f.triangles, dtype=i64),
        "vertex_index": np.asarray(f.vertex_index, dtype=i64),
        "triangle_index": np.asarray(f.triangle_index, dtype=i64),
        "loops": np.concatenate(loops).astype(i64) if loops else np.zeros(0, i64),
        "loop_offsets": np.concatenate([[0], np.cumsum([len(x) for x in loops])]).astype(i64),
        "chain_neighbour": np.array([k for k, _ in nb], dtype=i64),
        "chain_nodes": np.concatenate([c for _, c in nb]).astype(i64) if nb else np.zeros(0, i64),
        "chain_offsets": np.concatenate([[0], np.cumsum([len(c) for _, c in nb])]).astype(i64),
    }
    s = fr.surface
    if s is not None:
        rep = s.fit_report
        d.update({
            "degree": np.array(s.degree, i64), "knots_u": np.asarray(s.knots[0], float),
            "knots_v": np.asarray(s.knots[1], float),
            "control_points": np.asarray(s.control_points, float).reshape(-1, 3),
            "control_shape": np.array(s.control_points.shape, i64),
            "periodic": np.array([int(p) for p in s.periodic], i64),
            "uv": np.asarray(rep.uv[: len(f.points)], float),
            "control_net": np.array(rep.control_net, i64), "base": str(rep.base),
            "tolerance": np.array([rep.tolerance]),
            "tolerance_met": np.array([int(fr.tolerance_met)], i64),
            "data_max_dist": np.array([rep.max_dist]), "data_mean_dist": np.array([rep.mean_dist]),
            "data_rms": np.array([rep.rms]), "lm_iterations": np.array([rep.lm_iterations], i64),
            "fit_seconds": np.array([rep.seconds]),
        })
    dev = fr.deviation
    if dev is not None and s is not None:
        d.update({
            "fit_mean_dist": np.array([dev.fit_mean_dist]), "fit_mrms": np.array([dev.fit_mrms]),
            "fit_max_dist": np.array([dev.fit_max_dist]),
            "volume_change": np.array([dev.volume_change]),
            "mean_dist": np.array([dev.mean_dist]), "mrms": np.array([dev.mrms]),
            "max_dist": np.array([dev.max_dist]),
            "max_dist_rel": np.array([dev.relative["max_dist"]]),
            "rms_to_surface": np.array([dev.rms_to_surface]),
            "rms_to_mesh": np.array([dev.rms_to_mesh]), "diagonal": np.array([dev.diagonal]),
            "point_deviation": np.asarray(dev.point_deviation, float),
        })
    return d


def fit_blocks(rec, *, samples=None, face_ids=None):
    """The fitted faces as a ``vtkMultiBlockDataSet``, one block per face.

    Block ``face_<id>``: the face's surface sampled over its trimmed domain (see
    :meth:`Model.sampled`; ``samples`` per triangle edge, default by face
    density), point arrays ``deviation`` and ``face_id``, and in field data the
    B-spline, figures, status and the face's own mesh (:data:`BLOCK_FIELDS`). A failed
    face's block has no points, only its field data. The multiblock's own field data hold
    ``model`` (as each block) and ``face_ids``.

    Parameters
    ----------
    rec : Model
        (or a pipeline Reconstruction, which is one)
    samples : int, optional
    face_ids : sequence of int, optional
        All face ids of the model, when ``rec`` holds only some of them (one process's
        share): the others get an empty (None) slot of their name. Default: rec's faces.
    """
    from vtkmodules.vtkCommonDataModel import vtkPolyData

    from ..core.model import FACE_STATUSES

    sampled = {b[4].id: b for b in rec.face_blocks(samples=samples)}
    model = _model_json(rec)
    by_id = {}
    for fr in rec.faces:
        if fr.id in sampled:
            _, p, t, arrays, _ = sampled[fr.id]
            block = polydata(p, t, point_data=arrays, cell_data=_status_cells(fr, len(t)))
            # What ParaView colours by on Show: the fit's own error.
            block.GetPointData().SetActiveScalars("fit_deviation")
        else:
            block = vtkPolyData()
        fd = block.GetFieldData()
        set_field(fd, "model", model)
        for name, value in _face_fields(fr).items():
            set_field(fd, name, value)
        by_id[fr.id] = block
    ids = [fr.id for fr in rec.faces] if face_ids is None else [int(i) for i in face_ids]
    mb = multiblock([(f"face_{i}", by_id.get(i)) for i in ids])
    set_field(mb.GetFieldData(), "model", model)
    mb.GetFieldData().AddArray(_vtk_array(np.array(ids, dtype=np.int64), "face_ids"))
    mb.GetFieldData().AddArray(_string_array("status_names", list(FACE_STATUSES)))
    if rec.chains is not None:
        for name, value in _chain_fields(rec.chains).items():
            set_field(mb.GetFieldData(), name, value)
    return mb


def _status_cells(fr, n):
    """Per-cell copies of a face's verdict, so that a view can threshold on them:
    ``status`` (its index in :data:`~meshcad_vtk.core.model.FACE_STATUSES`, named in the
    multiblock's ``status_names``), ``tolerance`` and ``fit_to_tolerance`` (the nodes'
    max distance over the tolerance: above 1 misses it)."""
    from ..core.model import FACE_STATUSES

    rep = fr.surface.fit_report
    tol = float(rep.tolerance) if rep.tolerance else float("nan")
    dev = fr.deviation
    ratio = dev.fit_max_dist / tol if dev is not None and tol > 0 else float("nan")
    code = FACE_STATUSES.index(fr.status) if fr.status in FACE_STATUSES else len(FACE_STATUSES) - 1
    return {"status": np.full(n, code, dtype=np.int32),
            "tolerance": np.full(n, tol), "fit_to_tolerance": np.full(n, ratio)}


def _offsets(parts):
    return np.concatenate([[0], np.cumsum([len(x) for x in parts])]).astype(np.int64)


def _chain_fields(chains):
    """The model's edge curves (:func:`~meshcad_vtk.core.edges.edge_chains`) as flat
    arrays, so that a writer rebuilds the B-rep from the blocks without refitting them."""
    ch = list(chains.values())
    keys = [np.asarray(c.key, dtype=np.int64) for c in ch]
    knots = [np.asarray(c.curve.knots, dtype=float) for c in ch]
    ctrl = [np.asarray(c.curve.control_points, dtype=float) for c in ch]
    return {
        "chain_keys": np.concatenate(keys) if keys else np.zeros(0, np.int64),
        "chain_key_offsets": _offsets(keys),
        "chain_params": np.concatenate([c.params for c in ch]) if ch else np.zeros(0),
        "chain_degree": np.array([c.curve.degree for c in ch], dtype=np.int64),
        "chain_periodic": np.array([int(c.curve.periodic) for c in ch], dtype=np.int64),
        # Soft chains (tangent faces) are placed differently by the B-rep (meet_chains).
        "chain_soft": np.array([int(c.soft) for c in ch], dtype=np.int64),
        "chain_knots": np.concatenate(knots) if knots else np.zeros(0),
        "chain_knot_offsets": _offsets(knots),
        "chain_control_points": np.concatenate(ctrl) if ctrl else np.zeros((0, 3)),
        "chain_control_offsets": _offsets(ctrl),
    }


def _chains_of(top, faces):
    """The edge curves :func:`_chain_fields` packed, or None when the multiblock has none."""
    from ..core.edges import Chain
    from ..core.spline.curves import BSplineCurve

    if "chain_key_offsets" not in top:
        return None
    n = 1 + max(int(f.vertex_index.max()) for f in faces if len(f.vertex_index))
    gpts = np.zeros((n, 3))
    for f in faces:
        gpts[f.vertex_index] = f.points
    ko = np.ravel(top["chain_key_offsets"]).astype(np.int64)
    keys = np.ravel(top["chain_keys"]).astype(np.int64) if ko[-1] else np.zeros(0, np.int64)
    params = np.ravel(top["chain_params"]).astype(float) if ko[-1] else np.zeros(0)
    no = np.ravel(top["chain_knot_offsets"]).astype(np.int64)
    knots = np.ravel(top["chain_knots"]).astype(float) if no[-1] else np.zeros(0)
    co = np.ravel(top["chain_control_offsets"]).astype(np.int64)
    ctrl = _as_2d(top["chain_control_points"], 3).astype(float) if co[-1] else np.zeros((0, 3))
    degree = np.ravel(top["chain_degree"]).astype(int)
    periodic = np.ravel(top["chain_periodic"]).astype(bool)
    soft = (np.ravel(top["chain_soft"]).astype(bool) if "chain_soft" in top
            else np.zeros(len(ko) - 1, dtype=bool))
    chains = {}
    for i in range(len(ko) - 1):  # loop over chains
        key = keys[ko[i]:ko[i + 1]]
        curve = BSplineCurve(int(degree[i]), knots[no[i]:no[i + 1]], ctrl[co[i]:co[i + 1]],
                             periodic=bool(periodic[i]))
        k = tuple(int(x) for x in key)
        chains[k] = Chain(key=k, points=gpts[key], closed=k[0] == k[-1], curve=curve,
                          params=params[ko[i]:ko[i + 1]].copy(), soft=bool(soft[i]))
    return chains


def _scalar(d, k, cast=float):
    return cast(np.ravel(d[k])[0])


def _as_2d(a, k):
    a = np.asarray(a)
    return a.reshape(-1, k)


def model_from_blocks(mb):
    """Rebuild the :class:`~meshcad_vtk.core.model.Model` that :func:`fit_blocks`
    packed: the faces, surfaces, fitted parameters, statuses and figures, and the edge
    curves (as packed; refitted from the faces only when the multiblock has none), so that
    :func:`meshcad_vtk.cad.model.build_brep` / ``write_step`` give the B-rep of the
    original without refitting any face.

    Raises
    ------
    InputError
        Not a FitFaces multiblock (a block without the B-spline field data), or an empty
        slot (a face another process holds that was not gathered).
    """
    from vtkmodules.vtkCommonDataModel import vtkMultiBlockDataSet

    from ..core.spline.bspline import BSplineSurface
    from ..core.edges import edge_chains
    from ..core.topology.faces import Face
    from ..core.fitting.fit import FitReport
    from ..core.fitting.metrics import Deviation
    from ..core.model import FaceResult, Model

    if not isinstance(mb, vtkMultiBlockDataSet):
        raise InputError(f"expected the vtkMultiBlockDataSet of FitFaces, got {type(mb).__name__}.")
    model = None
    top = field_dict(mb)
    if isinstance(top.get("model"), str):
        model = json.loads(top["model"])
    results = []
    for i in range(mb.GetNumberOfBlocks()):
        block = mb.GetBlock(i)
        name = mb.GetMetaData(i).Get(vtkMultiBlockDataSet.NAME()) if mb.HasMetaData(i) else f"#{i}"
        if block is None:
            raise InputError(f"block {name} is empty: the face was fitted elsewhere (another "
                             "process) and not gathered.")
        d = field_dict(block)
        if "face_points" not in d or "face_id" not in d:
            raise InputError(f"block {name} has no face definition in its field data; "
                             "the writer takes FitFaces' output.")
        if model is None and isinstance(d.get("model"), str):
            model = json.loads(d["model"])
        fid = _scalar(d, "face_id", int)
        lo = np.ravel(d["loop_offsets"]).astype(np.int64)
        loops_flat = np.ravel(d["loops"]).astype(np.int64)
        loops = [loops_flat[a:b].copy() for a, b in zip(lo[:-1], lo[1:])]
        co = np.ravel(d["chain_offsets"]).astype(np.int64)
        nodes = np.ravel(d["chain_nodes"]).astype(np.int64)
        neighbours = {}
        for k, a, b in zip(np.ravel(d["chain_neighbour"]).astype(np.int64).tolist(), co[:-1], co[1:]):
            neighbours.setdefault(int(k), []).append(nodes[a:b].copy())
        face = Face(id=fid, name=d.get("name") or None,
                    points=_as_2d(d["face_points"], 3).astype(np.float64),
                    triangles=_as_2d(d["face_triangles"], 3).astype(np.int64),
                    vertex_index=np.ravel(d["vertex_index"]).astype(np.int64),
                    triangle_index=np.ravel(d["triangle_index"]).astype(np.int64),
                    loops=loops, neighbours=neighbours, body=_scalar(d, "body", int),
                    closed=bool(_scalar(d, "closed", int)))
        fr = FaceResult(id=fid, name=face.name, face=face, points=_scalar(d, "points", int),
                        inserted=_scalar(d, "inserted", int), status=d.get("status", "failed"),
                        reason=d.get("reason", ""), seconds=_scalar(d, "seconds"),
                        insert_seconds=_scalar(d, "insert_seconds"))
        if "control_points" in d:
            shape = tuple(np.ravel(d["control_shape"]).astype(int).tolist())
            surf = BSplineSurface(_as_2d(d["control_points"], 3).reshape(shape),
                                  (np.ravel(d["knots_u"]).astype(float),
                                   np.ravel(d["knots_v"]).astype(float)),
                                  tuple(np.ravel(d["degree"]).astype(int).tolist()),
                                  periodic=tuple(bool(x) for x in np.ravel(d["periodic"])))
            surf.fit_report = FitReport(
                uv=_as_2d(d["uv"], 2).astype(float), distances=np.zeros(0),
                max_dist=_scalar(d, "data_max_dist"), mean_dist=_scalar(d, "data_mean_dist"),
                rms=_scalar(d, "data_rms"), tolerance=_scalar(d, "tolerance"),
                tolerance_met=bool(_scalar(d, "tolerance_met", int)),
                control_net=tuple(np.ravel(d["control_net"]).astype(int).tolist()),
                base=d.get("base", ""), status=fr.status, reason=fr.reason,
                seconds=_scalar(d, "fit_seconds"), lm_iterations=_scalar(d, "lm_iterations", int))
            fr.surface = surf
            if "mrms" in d:
                fr.deviation = Deviation(
                    mean_dist=_scalar(d, "mean_dist"), mrms=_scalar(d, "mrms"),
                    max_dist=_scalar(d, "max_dist"), rms_to_surface=_scalar(d, "rms_to_surface"),
                    rms_to_mesh=_scalar(d, "rms_to_mesh"), diagonal=_scalar(d, "diagonal"),
                    point_deviation=np.ravel(d["point_deviation"]).astype(float),
                    fit_mean_dist=_scalar(d, "fit_mean_dist"), fit_mrms=_scalar(d, "fit_mrms"),
                    fit_max_dist=_scalar(d, "fit_max_dist"),
                    volume_change=_scalar(d, "volume_change"))
        results.append(fr)
    if not results:
        raise InputError("the multiblock holds no face.")
    model = model or {}
    options = FitOptions.of({k: v for k, v in model.get("options", {}).items() if k in OPTIONS})
    faces = [fr.face for fr in results]
    n = 1 + max(int(f.vertex_index.max()) for f in faces if len(f.vertex_index))
    pts = np.zeros((n, 3))
    for f in faces:
        pts[f.vertex_index] = f.points
    tris = np.concatenate([f.vertex_index[f.triangles] for f in faces])
    mesh = SurfaceMesh(points=pts, cells={"triangle": tris}, source=model.get("source", ""),
                       displacement=model.get("displacement"), scale=float(model.get("scale", 1.0)),
                       model_diagonal=model.get("diagonal"))
    chains = _chains_of(top, faces)
    if chains is None:
        chains = edge_chains(faces, tolerance=options.tolerance,
                             feature_angle=options.feature_angle)
    return Model(mesh=mesh, faces=results, options=options, timings={}, chains=chains)


__all__ = ["polydata", "point_cloud", "multiblock", "unstructured_grid", "fe_mesh", "is_dataset",
           "boundary_polydata", "faces_from_polydata", "fit_blocks",
           "model_from_blocks", "field_dict", "face_array_choices", "SurfaceMesh", "BLOCK_FIELDS",
           "MESHIO_TO_VTK", "VOLUME_CELLS", "SURFACE_CELLS"]


# --------------------------------------------------------------------------------------
# A morphed CAD (cad.morph.Morph) -> multiblock
# --------------------------------------------------------------------------------------
#: Multiblock field array holding a morphed shape as OCCT BREP text: STEPWriter writes
#: that shape (with the names in MORPH_NAMES) instead of building a B-rep from blocks.
MORPH_SHAPE = "morph_brep"
MORPH_NAMES = "morph_face_names"


def morph_blocks(res, brep_text):
    """A morph's faces as a ``vtkMultiBlockDataSet``, one block per CAD face.

    Block ``face_<id>`` (id 1-based, in the CAD's face order): the morphed face's
    triangles, point arrays ``deviation`` (distance to the deformed FE boundary) and
    ``face_id``; field data ``name``, ``status``, ``reason``, ``kind``, ``max_dist`` and
    ``mrms`` (the face's deformed FE nodes against it) and ``sample_deviation``. The
    multiblock's field data: ``model`` (the morph's report, JSON), the shape
    (:data:`MORPH_SHAPE`) and the face names (:data:`MORPH_NAMES`).
    """
    report = res.report()
    blocks = []
    for (name, pts, tris, arrays, rec), rep in zip(res.face_blocks(), report["faces"]):
        fields = {"name": rec.name or "", "status": rec.status, "reason": rec.reason or "",
                  "kind": rec.kind, "sample_deviation": float(rec.sample_deviation),
                  "max_dist": float("nan") if rep["max_dist"] is None else rep["max_dist"],
                  "mrms": float("nan") if rep["mrms"] is None else rep["mrms"]}
        blocks.append((name, polydata(pts, tris, field_data=fields, point_data=arrays)))
    mb = multiblock(blocks)
    fd = mb.GetFieldData()
    set_field(fd, "model", json.dumps(report, default=json_default))
    set_field(fd, MORPH_SHAPE, brep_text)
    fd.AddArray(_string_array(MORPH_NAMES, [f.name or "" for f in res.morphed.faces]))
    return mb
