"""Writing results: sampled surfaces through meshio, reports; always atomically."""

from __future__ import annotations

import os

import numpy as np

from .._files import atomic_folder, atomic_path, atomic_write_text  # noqa: F401  (re-exported)
from ..errors import InputError

#: Surface sample formats meshio writes for ParaView.
SURFACE_FORMATS = {".vtu": "vtu", ".vtk": "vtk"}


def write_surface(path, points, triangles, *, point_data=None):
    """Write a triangulated surface with point arrays as .vtu or .vtk (meshio).

    Parameters
    ----------
    path : str
    points : (n, 3) float
    triangles : (m, 3) int
    point_data : dict of (n,) or (n, c) arrays, optional
    """
    import meshio

    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in SURFACE_FORMATS:
        raise InputError(
            f"{path}: cannot write surface samples as '{ext}'; use one of {', '.join(SURFACE_FORMATS)}.")
    mesh = meshio.Mesh(np.asarray(points, dtype=float),
                       [("triangle", np.asarray(triangles, dtype=np.int64))],
                       point_data={k: np.asarray(v) for k, v in (point_data or {}).items()})
    with atomic_path(path) as tmp:
        try:
            meshio.write(tmp, mesh, file_format=SURFACE_FORMATS[ext])
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc}).") from exc


def write_multiblock(path, blocks):
    """Write named surface blocks as a VTK multiblock: ``OUT.vtm`` plus ``OUT/<name>.vtu``.

    Parameters
    ----------
    path : str
        The .vtm file.
    blocks : sequence of (name, (p, 3) points, (t, 3) triangles, point_data dict)

    The block folder is written first (as a temporary folder, then renamed) and the .vtm
    last, so a reader never sees an index naming files that are not there.
    """
    from xml.sax.saxutils import quoteattr

    path = os.fspath(path)
    if not path.lower().endswith(".vtm"):
        raise InputError(f"{path}: a multiblock file must end in .vtm.")
    folder = os.path.splitext(path)[0]
    rel = os.path.basename(folder)
    entries = []
    # A new folder replaces the old one whole: no block of an earlier run stays beside.
    with atomic_folder(folder) as tmp:
        for i, (name, pts, tris, data) in enumerate(blocks):
            write_surface(os.path.join(tmp, f"{name}.vtu"), pts, tris, point_data=data)
            entries.append(f'    <DataSet index="{i}" name={quoteattr(name)} '
                           f'file={quoteattr(rel + "/" + name + ".vtu")}/>')
    text = ('<?xml version="1.0"?>\n'
            '<VTKFile type="vtkMultiBlockDataSet" version="1.0" byte_order="LittleEndian">\n'
            '  <vtkMultiBlockDataSet>\n' + "\n".join(entries) + "\n"
            '  </vtkMultiBlockDataSet>\n</VTKFile>\n')
    atomic_write_text(path, text)
