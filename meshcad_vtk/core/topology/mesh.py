"""The in-memory FE mesh shared by io/ and core/: plain numpy arrays, no readers."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Cell types (meshio names) by topological dimension. Others are ignored.
VOLUME_CELLS = (
    "tetra", "tetra10", "hexahedron", "hexahedron20", "hexahedron27",
    "wedge", "wedge15", "wedge18", "pyramid", "pyramid13", "pyramid14",
)
SURFACE_CELLS = ("triangle", "triangle6", "triangle7", "quad", "quad8", "quad9")


@dataclass(kw_only=True)
class MeshData:
    """What a mesh carries besides its points and cells: point and cell arrays, named
    cell sets, field data. Shared by :class:`FEMesh` and the readers' raw meshes."""

    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)
    cell_sets: dict = field(default_factory=dict)
    field_data: dict = field(default_factory=dict)


@dataclass(kw_only=True)
class FEMesh(MeshData):
    """A (deformed) finite-element mesh as arrays (keyword arguments only).

    Attributes
    ----------
    points : (n, 3) float64
        Deformed node coordinates. Only nodes used by a 2-D or 3-D cell are kept.
    cells : dict[str, (m, k) int64]
        Connectivity by meshio cell type, indices into ``points``. Blocks of one type
        are concatenated in file order. Only 2-D and 3-D cells are kept.
    cell_data : dict[str, dict[str, (m,) or (m, c) ndarray]]
        Cell arrays by name, then by cell type, aligned with ``cells``.
    point_data : dict[str, (n,) or (n, c) ndarray]
        Point arrays aligned with ``points``.
    cell_sets : dict[str, dict[str, (j,) int64]]
        Named cell sets (Abaqus ELSET/SURFACE, gmsh physical names): set name -> cell
        type -> indices into ``cells[type]``.
    field_data : dict
        meshio's field data (for example gmsh physical names -> [tag, dim]).
    source : str
        The file the mesh came from ("" when built in memory).
    reference_points : (n, 3) float64 or None
        Undeformed coordinates when a displacement was applied.
    node_ids : (n,) int64
        Index of each kept node in the file's own node list (0-based).
    displacement : str or None
        The point field that was applied, if any.
    scale : float
        The factor the displacement was multiplied by.
    time : float or None
        Time value of the step that was read, when the file has one.
    """

    points: np.ndarray
    cells: dict
    source: str = ""
    reference_points: np.ndarray | None = None
    node_ids: np.ndarray | None = None
    displacement: str | None = None
    scale: float = 1.0
    time: float | None = None

    @property
    def volume_cells(self) -> dict:
        """The 3-D cell blocks, by type."""
        return {k: v for k, v in self.cells.items() if k in VOLUME_CELLS}

    @property
    def surface_cells(self) -> dict:
        """The 2-D cell blocks, by type."""
        return {k: v for k, v in self.cells.items() if k in SURFACE_CELLS}

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal of ``points``."""
        if len(self.points) == 0:
            return 0.0
        return float(np.linalg.norm(self.points.max(0) - self.points.min(0)))
