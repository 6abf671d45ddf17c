"""``read_fe``: one FE result file -> :class:`~meshcad_vtk.core.topology.mesh.FEMesh`."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core.topology.mesh import FEMesh
from ..errors import InputError, MeshReadError
from . import _compact
from ._fields import apply_displacement, check_scale, pick_displacement
from .formats import FORMATS, format_of
from .xdmf import check_step

#: File extensions ``read_fe`` accepts: meshio's, and CalculiX and Exodus II results (our
#: own readers).
SUPPORTED_EXTENSIONS = tuple(sorted(FORMATS))


def read_fe(path, *, displacement=None, scale=1.0, step=None) -> FEMesh:
    """Read an FE mesh (and result) and return its deformed 2-D/3-D cells.

    Parameters
    ----------
    path : str or os.PathLike
        A .vtu, .vtk, .msh (gmsh 2.2 / 4.1), .inp (Abaqus), .med, .xdmf/.xmf, CalculiX
        .frd or Exodus II (.e, .exo, .ex2, .exii, .g) file. An XDMF time series is
        detected and read one step at a time; in a .frd each DISP block is a step; an
        Exodus file's steps are its ``time_whole`` entries.
    displacement : str, optional
        Point field to add to the coordinates, (n, 3) or (n, 2) for a 2-D model;
        ``"none"``: the coordinates as they are, without a warning. default: None, which
        detects a 2- or 3-component point field named U, u,
        displacement, Displacement, DISPLACEMENT, DISP, disp, DISPL or displ (Exodus
        components such as DISPLX/DISPLY/DISPLZ are joined first); with none found the
        coordinates are used as they are (many exports are already deformed) and a
        :class:`~meshcad_vtk.errors.MeshcadWarning` is issued.
    scale : float, optional
        Factor on the displacement, finite and > 0. default: 1.0.
    step : int, optional
        0-based time-step index; negative counts from the end. default: None, the last
        step. A file with a single state accepts only None, 0 and -1.

    Returns
    -------
    FEMesh
        ``points`` (n, 3) deformed, ``reference_points`` (n, 3) undeformed when a
        displacement was applied, ``cells`` by type; only nodes that a kept cell uses
        (``node_ids`` gives their 0-based index in the file).

    Raises
    ------
    MeshReadError
        Missing, empty, unreadable, truncated or malformed file, unknown extension, or
        non-finite coordinates.
    MeshTopologyError
        No 2-D or 3-D cells, or connectivity out of range.
    FieldError
        Displacement field missing, ambiguous, of the wrong shape, or not finite.
    InputError
        Bad ``scale`` or ``step``.
    """
    scale = check_scale(scale)
    step = check_step(step)
    if displacement is not None and not isinstance(displacement, str):
        raise InputError(f"displacement must be a point-field name or None, got {displacement!r}")
    path = _check_path(path)
    raw = format_of(path).read(path, step)
    return _build(raw, path, displacement, scale)


def time_steps(path) -> list:
    """The time value of each step :func:`read_fe` can read from a file, cheaply (the
    mesh is not read).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    list of float
        One entry per step, in step order (``read_fe(path, step=k)`` reads entry k): the
        file's time of the step (a .frd step's ``100C`` time, Exodus ``time_whole``, an
        XDMF step's ``Time``), or the step index k where the file gives none. A file with
        a single state (every meshio format but an XDMF time series, a .frd with at most
        one DISP block, an Exodus file without time steps) gives one entry: its time if
        it has one, else 0.0.

    Raises
    ------
    MeshReadError
        Missing, empty or unreadable file, or unknown extension.
    """
    times = _format_call(path, "times")
    if not times:
        return [0.0]
    return [float(k) if t is None else float(t) for k, t in enumerate(times)]


def point_fields(path) -> dict:
    """The point fields of a file and their component counts, cheaply: from the file's
    header where the format allows it (.vtu, .msh, .xdmf, .frd, Exodus), by reading it
    otherwise. The names are those :func:`read_fe` gives (Exodus components joined);
    the displacement candidates are the fields of 2 or 3 components.

    Returns
    -------
    dict[str, int]

    Raises
    ------
    MeshReadError
        As :func:`time_steps`.
    """
    fields = _format_call(path, "fields")
    # meshio's bookkeeping (gmsh:dim_tags) is no field of the user's.
    return {k: v for k, v in fields.items() if not k.startswith("gmsh:")}


def _format_call(path, what):
    """The path checked, then its format's ``times`` or ``fields`` reader on it."""
    path = _check_path(path)
    return getattr(format_of(path), what)(path)


def _check_path(path) -> Path:
    try:
        p = Path(os.fspath(path))
    except TypeError as exc:
        raise InputError(f"path must be a file name, got {path!r}") from exc
    if not p.exists():
        raise MeshReadError(f"{p}: no such file")
    if p.is_dir():
        raise MeshReadError(f"{p} is a directory, not a mesh file")
    ext = p.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise MeshReadError(
            f"{p}: unknown file extension {ext or '(none)'!r}; supported: "
            f"{', '.join(SUPPORTED_EXTENSIONS)}"
        )
    if p.stat().st_size == 0:
        raise MeshReadError(f"{p} is empty (0 bytes)")
    return p


def _build(raw, path: Path, displacement, scale: float) -> FEMesh:
    file_points = _compact.points_3d(raw.points, path)
    n = len(file_points)
    kept = _compact.select_blocks(raw.blocks, n, path)
    used, cells, offsets = _compact.compact(raw.blocks, kept, n)

    reference = file_points[used]
    bad = ~np.isfinite(reference).all(axis=1)
    if bad.any():
        raise MeshReadError(
            f"{path}: {int(bad.sum())} of {len(reference)} nodes have NaN or infinite "
            f"coordinates (first at file node index {int(used[bad][0])})"
        )

    point_data = _compact.compact_point_data(raw.point_data, used, n, path)
    name, vectors = pick_displacement(point_data, displacement, path)
    if vectors is None:
        points, reference_points = reference, None
    else:
        points = apply_displacement(reference, vectors, scale, name, path)
        reference_points = reference

    return FEMesh(
        points=points,
        cells=cells,
        cell_data=_compact.concat_cell_data(raw.cell_data, raw.blocks, kept, path),
        point_data=point_data,
        cell_sets=_compact.concat_cell_sets(raw.cell_sets, raw.blocks, kept, offsets, path),
        field_data=dict(raw.field_data),
        source=str(path),
        reference_points=reference_points,
        node_ids=used,
        displacement=name,
        scale=scale,
        time=raw.time,
    )


def input_files(path) -> list:
    """The files reading ``path`` opens besides itself: an XDMF file's HDF5 data
    (``file.h5:/path`` items) and an Abaqus deck's ``INPUT=`` files, recursively (as far
    as :data:`._abaqus.MAX_INCLUDE_DEPTH`). Unreadable or missing ones are left out: the
    read itself reports them. For output paths that must not overwrite an input."""
    import re

    path = Path(path)
    ext = path.suffix.lower()
    out = []
    if not path.is_file():  # a FIFO or a device would block, and holds no references
        return out
    try:
        if ext in (".xdmf", ".xmf"):
            text = path.read_text(encoding="utf-8", errors="replace")
            for name in set(re.findall(r">\s*([^<>:\s]+\.(?:h5|hdf5|hdf))\s*:", text, re.I)):
                out.append(path.parent / name)
        elif ext == ".inp":
            from ._abaqus import MAX_INCLUDE_DEPTH

            todo, seen = [(path, 0)], {path.resolve()}
            while todo:
                deck, depth = todo.pop()
                text = deck.read_text(encoding="utf-8", errors="replace")
                for name in re.findall(r"^\s*\*[^\n]*?\bINPUT\s*=\s*\"?([^\",\n]+)", text,
                                       re.I | re.M):
                    p = Path(name.strip())
                    p = p if p.is_absolute() else deck.parent / p
                    if p.resolve() not in seen and p.is_file() and depth < MAX_INCLUDE_DEPTH:
                        seen.add(p.resolve())
                        out.append(p)
                        todo.append((p, depth + 1))
    except OSError:
        return out
    return out
