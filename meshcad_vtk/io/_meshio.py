"""meshio -> plain arrays, behind one exception boundary.

meshio's own ``meshio.read`` prints and calls ``sys.exit`` when every candidate format
fails, so each format's reader module is called directly instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import meshio
import numpy as np

from ..errors import MeshcadError, MeshReadError

#: File extension -> (format name for messages, meshio submodule with ``read``).
FORMATS = {
    ".vtu": ("VTU", "vtu"),
    ".vtk": ("legacy VTK", "vtk"),
    ".msh": ("gmsh", "gmsh"),
    ".inp": ("Abaqus", "abaqus"),
    ".med": ("MED", "med"),
    ".xdmf": ("XDMF", "xdmf"),
    ".xmf": ("XDMF", "xdmf"),
}


@dataclass
class Block:
    """One meshio cell block: type, connectivity (list for polyhedra) and dimension."""

    type: str
    data: object
    dim: int | None


@dataclass
class RawMesh:
    """What meshio read, before filtering: per-block lists as meshio gives them."""

    points: np.ndarray
    blocks: list
    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)
    cell_sets: dict = field(default_factory=dict)
    field_data: dict = field(default_factory=dict)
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
        dim = meshio.topological_dimension.get(cell_type)
    return dim


def raw_from_cells(points, cells, point_data, cell_data, cell_sets=None, field_data=None,
                   time=None) -> RawMesh:
    """Wrap meshio's points, ``CellBlock`` list and data dicts as a :class:`RawMesh`."""
    blocks = [Block(c.type, c.data, block_dim(c.type, c)) for c in cells]
    return RawMesh(
        points=points,
        blocks=blocks,
        point_data=dict(point_data or {}),
        cell_data=dict(cell_data or {}),
        cell_sets=dict(cell_sets or {}),
        field_data=dict(field_data or {}),
        time=time,
    )


def read_meshio(path: Path) -> RawMesh:
    """Read ``path`` with the meshio reader its extension selects.

    Every failure inside meshio becomes a :class:`MeshReadError` naming the file, with the
    original exception chained.
    """
    fmt, module = FORMATS[path.suffix.lower()]
    reader = getattr(meshio, module).read
    try:
        mesh = reader(str(path))
        return raw_from_cells(
            mesh.points, mesh.cells, mesh.point_data, mesh.cell_data,
            mesh.cell_sets, mesh.field_data,
        )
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
            f"{path}: not a readable {fmt} file ({describe(exc)}); it is corrupt, "
            "truncated or not a mesh"
        ) from exc
