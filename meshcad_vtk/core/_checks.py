"""Argument checks shared by the core's public functions: one text per mistake.

Each returns the array in the dtype the caller computes with, or raises
:class:`~meshcad_vtk.errors.InputError` naming the argument and what is wrong with it.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def points(values, *, name="points", min_count=0):
    """(n, 3) finite float64 coordinates."""
    try:
        pts = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an (n, 3) float array: {exc}") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{name} must have shape (n, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError(f"{name} contain {int((~np.isfinite(pts)).any(1).sum())} rows with "
                         "NaN or inf; clean the coordinates first")
    if len(pts) < min_count:
        raise InputError(f"{name} must hold at least {min_count} points, got {len(pts)}")
    return pts


def triangles(values, n, *, name="triangles"):
    """(m, 3) int64 indices into n points; an empty input gives (0, 3)."""
    tri = np.asarray(values)
    if tri.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if tri.ndim != 2 or tri.shape[1] != 3:
        raise InputError(f"{name} must have shape (m, 3), got {tri.shape}")
    if not np.issubdtype(tri.dtype, np.integer):
        if not np.issubdtype(tri.dtype, np.floating) or np.any(tri != np.round(tri)):
            raise InputError(f"{name} must hold integer point indices, got dtype {tri.dtype}")
    tri = tri.astype(np.int64)
    if tri.min() < 0 or tri.max() >= n:
        raise InputError(
            f"{name} index points 0..{n - 1} but contain {tri.min()}..{tri.max()}; "
            "indices must be 0-based into points")
    return tri
