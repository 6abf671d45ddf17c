"""Keep the 2-D/3-D cells, drop the nodes none of them uses, and renumber.

Reference and mass nodes of FE decks, and the nodes of beams, springs and point masses,
must never reach a fit or a bounding box, so points and point data keep only the nodes a
kept cell uses.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..core.topology.mesh import SURFACE_CELLS, VOLUME_CELLS
from ..errors import MeshcadWarning, MeshReadError, MeshTopologyError

KEPT_TYPES = VOLUME_CELLS + SURFACE_CELLS


def points_3d(points, source) -> np.ndarray:
    """File coordinates as (n, 3) float64; 2-D points get z = 0."""
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshReadError(f"{source}: node coordinates are not numbers ({exc})") from exc
    if pts.ndim != 2 or pts.shape[0] == 0:
        raise MeshReadError(
            f"{source}: the file holds no nodes (coordinate array of shape {pts.shape}); "
            "it is empty or not a mesh"
        )
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    elif pts.shape[1] != 3:
        raise MeshReadError(
            f"{source}: nodes have {pts.shape[1]} coordinates; expected 2 or 3"
        )
    return pts


def select_blocks(blocks, n_points: int, source) -> list:
    """Indices of the blocks to keep, after checking their connectivity.

    0-D and 1-D blocks are ignored silently; other 2-D/3-D types (polygon, polyhedron,
    ...) are dropped with a warning.
    """
    kept, dropped = [], []
    for i, b in enumerate(blocks):
        if b.type in KEPT_TYPES:
            if len(b.data):
                kept.append(i)
        elif b.dim is None or b.dim >= 2:
            dropped.append(b.type)
    if dropped:
        warnings.warn(
            f"{source}: ignoring cells of unsupported type "
            f"{', '.join(sorted(set(dropped)))}; supported 2-D/3-D types are "
            f"{', '.join(KEPT_TYPES)}",
            MeshcadWarning,
            stacklevel=4,
        )
    if not kept:
        found = sorted({b.type for b in blocks if len(b.data)})
        raise MeshTopologyError(
            f"{source}: the mesh has no 2-D or 3-D cells (cell types found: "
            f"{', '.join(found) if found else 'none'}); a surface or volume mesh is needed"
        )
    for i in kept:
        blocks[i].data = _connectivity(blocks[i], n_points, source)
    return kept


def _connectivity(block, n_points: int, source) -> np.ndarray:
    conn = np.asarray(block.data)
    if conn.ndim != 2 or (conn.size and not np.issubdtype(conn.dtype, np.integer)):
        raise MeshTopologyError(
            f"{source}: {block.type} connectivity is malformed (shape {conn.shape}, "
            f"dtype {conn.dtype})"
        )
    conn = conn.astype(np.int64, copy=False)
    bad = (conn < 0) | (conn >= n_points)
    if bad.any():
        raise MeshTopologyError(
            f"{source}: {int(bad.sum())} {block.type} connectivity entries refer to "
            f"nodes outside 0..{n_points - 1} (for example {int(conn[bad][0])}); the "
            f"file has {n_points} nodes"
        )
    return conn


def compact(blocks, kept, n_points: int):
    """Renumber the kept cells onto the nodes they use.

    Returns
    -------
    used : (n_used,) int64
        File index of each kept node, ascending.
    cells : dict[str, (m, k) int64]
        Kept blocks concatenated by type (first-appearance order), renumbered.
    offsets : dict[int, int]
        Block index -> row offset of that block inside ``cells[type]``.
    """
    counts = np.bincount(
        np.concatenate([blocks[i].data.ravel() for i in kept]), minlength=n_points
    )
    mask = counts > 0
    used = np.flatnonzero(mask).astype(np.int64)
    remap = np.cumsum(mask, dtype=np.int64) - 1

    by_type, offsets, rows = {}, {}, {}
    for i in kept:
        t = blocks[i].type
        offsets[i] = rows.get(t, 0)
        rows[t] = offsets[i] + len(blocks[i].data)
        by_type.setdefault(t, []).append(remap[blocks[i].data])
    cells = {t: np.concatenate(parts, axis=0) for t, parts in by_type.items()}
    return used, cells, offsets


def compact_point_data(point_data: dict, used, n_points: int, source) -> dict:
    """Point arrays restricted to the kept nodes; arrays of the wrong length are dropped."""
    out = {}
    for name, values in point_data.items():
        arr = np.asarray(values)
        if arr.ndim == 0 or arr.shape[0] != n_points:
            _skip(source, f"point field {name!r} has {arr.shape} values for {n_points} nodes")
            continue
        out[name] = arr[used]
    return out


def concat_cell_data(cell_data: dict, blocks, kept, source) -> dict:
    """meshio's name -> [array per block] as name -> {type -> concatenated array}."""
    out = {}
    for name, per_block in cell_data.items():
        if len(per_block) != len(blocks):
            _skip(source, f"cell field {name!r} has {len(per_block)} blocks, "
                          f"the mesh {len(blocks)}")
            continue
        parts = {}
        try:
            for i in kept:
                arr = np.asarray(per_block[i])
                if arr.ndim == 0 or len(arr) != len(blocks[i].data):
                    raise ValueError(f"{arr.shape} values for {len(blocks[i].data)} cells")
                parts.setdefault(blocks[i].type, []).append(arr)
            out[name] = {t: np.concatenate(p, axis=0) for t, p in parts.items()}
        except ValueError as exc:
            _skip(source, f"cell field {name!r} does not match the cells ({exc})")
    return out


def concat_cell_sets(cell_sets: dict, blocks, kept, offsets, source) -> dict:
    """meshio's name -> [indices per block] as name -> {type -> indices into cells[type]}.

    Sets that only hold ignored (0-D/1-D or unsupported) cells are left out.
    """
    out = {}
    for name, per_block in cell_sets.items():
        parts = {}
        try:
            for i in kept:
                if i >= len(per_block) or per_block[i] is None:
                    continue
                idx = np.asarray(per_block[i]).ravel()
                if idx.size == 0:
                    continue
                if not np.issubdtype(idx.dtype, np.integer):
                    raise ValueError(f"indices of dtype {idx.dtype}")
                if idx.min() < 0 or idx.max() >= len(blocks[i].data):
                    raise ValueError(f"indices outside the {len(blocks[i].data)} cells")
                parts.setdefault(blocks[i].type, []).append(idx.astype(np.int64) + offsets[i])
        except (TypeError, ValueError) as exc:
            _skip(source, f"cell set {name!r} cannot be mapped to the cells ({exc})")
            continue
        if parts:
            out[name] = {t: np.concatenate(p) for t, p in parts.items()}
    return out


def _skip(source, what: str) -> None:
    warnings.warn(f"{source}: ignoring {what}", MeshcadWarning, stacklevel=5)
