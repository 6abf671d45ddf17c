"""meshio -> plain arrays, behind one exception boundary.

meshio's own ``meshio.read`` prints and calls ``sys.exit`` when every candidate format
fails, so each format's reader module is called directly instead. Abaqus decks go
through :mod:`._abaqus` first, which leaves out what meshio's reader cannot take.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
from meshio._mesh import topological_dimension

from ..core.topology.mesh import MeshData
from ..errors import MeshcadError, MeshcadWarning, MeshReadError
from . import _abaqus, _vtu

#: File extension -> (format name for messages, meshio submodule with ``read``).
FORMATS = {
    ".vtu": ("VTU", "vtu"),
    ".vtk": ("legacy VTK", "vtk"),
    ".msh": ("gmsh", "gmsh"),
    ".inp": ("Abaqus", "abaqus"),
    ".med": ("MED", "med"),
    ".rmed": ("MED", "med"),  # code_aster's results
    ".xdmf": ("XDMF", "xdmf"),
    ".xmf": ("XDMF", "xdmf"),
}


@dataclass
class Block:
    """One meshio cell block: type, connectivity (list for polyhedra) and dimension."""

    type: str
    data: object
    dim: int | None


@dataclass(kw_only=True)
class RawMesh(MeshData):
    """What a reader read, before filtering: per-block lists as meshio gives them (the
    data by name, then a list with one entry per block)."""

    points: np.ndarray
    blocks: list
    time: float | None = None


def describe(exc: BaseException) -> str:
    """``"KeyError: 'x'"``; meshio often raises with an empty message."""
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def block_dim(cell_type: str, cell_block=None) -> int | None:
    """Topological dimension of a meshio cell type (None when meshio does not know it)."""
    dim = getattr(cell_block, "dim", None)
    if dim is None:
        if cell_type.startswith("polyhedron"):
            return 3
        dim = topological_dimension.get(cell_type)
    return dim


def is_bookkeeping_set(name) -> bool:
    """True for a cell set meshio fills with gmsh's own bookkeeping, not a user's group.

    meshio's gmsh 4.1 reader stores, per block, the tags of the entities bounding the
    block's entity as the cell set ``gmsh:bounding_entities``: entity tags, not cell
    indices. Every ``gmsh:`` name is meshio's (physical groups come as plain names).
    """
    return str(name).startswith("gmsh:")


def raw_from_cells(points, cells, point_data, cell_data, cell_sets=None, field_data=None,
                   time=None) -> RawMesh:
    """Wrap meshio's points, ``CellBlock`` list and data dicts as a :class:`RawMesh`.

    gmsh bookkeeping cell sets (:func:`is_bookkeeping_set`) are left out.
    """
    blocks = [Block(c.type, c.data, block_dim(c.type, c)) for c in cells]
    return RawMesh(
        points=points,
        blocks=blocks,
        point_data=dict(point_data or {}),
        cell_data=dict(cell_data or {}),
        cell_sets={k: v for k, v in (cell_sets or {}).items() if not is_bookkeeping_set(k)},
        field_data=dict(field_data or {}),
        time=time,
    )


@contextmanager
def _untagged_entities_as_minus_one():
    """gmsh 4.1 files where only some entities carry a physical tag (``-save_all``, or a
    model with physical groups on some faces only): meshio lists the tags of the tagged
    blocks only and then refuses its own cell data ("Incompatible cell data
    'gmsh:physical'"). While reading, an entity without a physical tag gets -1 when
    another entity of the file has one, so every block keeps its cells and the untagged
    ones are segmented as untagged (negative tags). Reaches into meshio's gmsh 4.1 module
    (the same function in meshio 5.0 to 5.3); without it the read is unchanged."""
    try:
        from meshio.gmsh import _gmsh41
        original = _gmsh41._read_entities
    except (ImportError, AttributeError):
        yield
        return

    def read_entities(*args, **kwargs):
        physical, bounding = original(*args, **kwargs)
        if any(tags for by_dim in physical for tags in by_dim.values()):
            physical = tuple({tag: (list(tags) if len(tags) else [-1])
                              for tag, tags in by_dim.items()} for by_dim in physical)
        return physical, bounding

    _gmsh41._read_entities = read_entities
    try:
        yield
    finally:
        _gmsh41._read_entities = original


@contextmanager
def meshio_errors(path: Path, fmt: str, what: str = "file"):
    """Every failure inside meshio as a :class:`MeshReadError` naming the file (the
    original chained); ours pass through."""
    try:
        yield
    except MeshcadError:
        raise
    except ImportError as exc:
        name = exc.name or "h5py"
        raise MeshReadError(
            f"{path}: the {fmt} reader needs the '{name}' package, which is not "
            f"installed (pip install {name})"
        ) from exc
    except Exception as exc:  # noqa: BLE001 -- meshio raises anything on a bad file
        raise MeshReadError(
            f"{path}: not a readable {fmt} {what} ({describe(exc)}); it is corrupt, "
            "truncated or not a mesh"
        ) from exc


#: Field-data key under which a reader leaves the length unit its file declares.
LENGTH_UNIT = "meshcad:length_unit"
#: Unit spellings a file may use -> the STEP unit names meshcad writes.
UNIT_NAMES = {"mm": "mm", "millimeter": "mm", "millimetre": "mm", "millimeters": "mm",
              "millimetres": "mm", "m": "m", "meter": "m", "metre": "m", "meters": "m",
              "metres": "m", "in": "in", "inch": "in", "inches": "in"}


def med_length_unit(path: Path):
    """The coordinates' unit a MED file declares (its mesh's ``UNI`` attribute, 16
    characters per axis), as "mm", "m" or "in"; None when blank (what most writers
    leave), unknown, or different between axes."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            meshes = f.get("ENS_MAA")
            if meshes is None or not len(meshes):
                return None
            raw = meshes[sorted(meshes)[0]].attrs.get("UNI")
    except (OSError, KeyError, ValueError):
        return None
    if raw is None:
        return None
    text = bytes(np.asarray(raw).tobytes()).decode("latin-1")
    units = {text[i:i + 16].strip("\x00 ").lower() for i in range(0, len(text), 16)} - {""}
    if len(units) != 1:
        return None
    return UNIT_NAMES.get(units.pop())


def read_meshio(path: Path) -> RawMesh:
    """Read ``path`` with the meshio reader its extension selects.

    Every failure inside meshio becomes a :class:`MeshReadError` naming the file, with the
    original exception chained. What an Abaqus deck held that meshio cannot read (element
    types, undefined set references) is left out with a
    :class:`~meshcad_vtk.errors.MeshcadWarning`.
    """
    fmt, module = FORMATS[path.suffix.lower()]
    notes = []
    with meshio_errors(path, fmt):
        if module == "abaqus":
            mesh, cell_sets, notes = _abaqus.read(path)
        elif module == "gmsh":
            with _untagged_entities_as_minus_one():
                mesh = meshio.gmsh.read(str(path))
            cell_sets = mesh.cell_sets
        else:
            if module == "vtu":
                _vtu.check_file(path)
            mesh = getattr(meshio, module).read(str(path))
            cell_sets = mesh.cell_sets
        raw = raw_from_cells(
            mesh.points, mesh.cells, mesh.point_data, mesh.cell_data,
            cell_sets, mesh.field_data,
        )
        if module == "med":
            unit = med_length_unit(path)
            if unit is not None:
                raw.field_data[LENGTH_UNIT] = unit
    for note in notes:
        warnings.warn(f"{path}: {note}", MeshcadWarning, stacklevel=4)  # read_fe's caller
    return raw
