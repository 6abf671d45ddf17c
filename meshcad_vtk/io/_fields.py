"""Choose, check and apply the displacement point field."""

from __future__ import annotations

import numbers
import re
import warnings

import numpy as np

from ..errors import FieldError, InputError, MeshcadWarning

#: The ``displacement`` that asks for none: the coordinates as they are (None detects one).
NO_DISPLACEMENT = "none"

#: Point-field names detected as a displacement when none is named, in any case, as solvers
#: write them: ``U`` (CalculiX, ccx2paraview, Abaqus, FEniCS), ``D`` and ``pointD``
#: (OpenFOAM's solidDisplacementFoam), ``displacement``/``Displacement(s)`` (Elmer, FEniCS,
#: dolfinx), ``disp``, ``displ`` and ``displacement`` (Exodus writers such as MOOSE, their
#: ``_x``/``_y``/``_z`` components joined), ``DEPL``; and code_aster's result name padded to
#: eight characters before ``DEPL`` (``resu____DEPL``, ``result__DEPL``).
DISPLACEMENT_NAMES = ("U", "D", "pointD", "displacement", "displacements", "DISP", "DISPL",
                      "DEPL")
_FOLDED = {n.casefold() for n in DISPLACEMENT_NAMES}
_CODE_ASTER = re.compile(r"[A-Za-z0-9_]{8}DEPL", re.IGNORECASE)


def is_displacement_name(name) -> bool:
    """Whether a point field's name is one of :data:`DISPLACEMENT_NAMES` (any case) or
    code_aster's ``<name padded to 8>DEPL``."""
    name = str(name)
    return name.casefold() in _FOLDED or _CODE_ASTER.fullmatch(name) is not None


def check_scale(scale) -> float:
    """``scale`` as a float; 0, negative, NaN and inf are rejected."""
    if isinstance(scale, bool) or not isinstance(scale, numbers.Real):
        raise InputError(f"scale must be a real number > 0, got {scale!r}")
    value = float(scale)
    if not np.isfinite(value) or value <= 0.0:
        raise InputError(
            f"scale must be finite and > 0 (it multiplies the displacement), got {scale!r}"
        )
    return value


def _names(point_data) -> str:
    return ", ".join(repr(k) for k in point_data) or "none"


def _as_vectors(values) -> np.ndarray | None:
    """(n, 3) float64 from an (n, 3) or (n, 2) field; None if it has another shape."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        return None
    if arr.shape[1] == 2:  # 2-D model: the displacement has no z part
        arr = np.column_stack([arr, np.zeros(len(arr))])
    return arr


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and bool(np.array_equal(a, b))


def pick_displacement(point_data: dict, name: str | None, source):
    """The displacement field: the one named, else (None) the one detected, else none;
    :data:`NO_DISPLACEMENT` asks for none.

    Returns
    -------
    name : str or None
    vectors : (n, 3) float64 or None
    """
    if name == NO_DISPLACEMENT and name not in point_data:
        return None, None
    if name is not None:
        if not isinstance(name, str):
            raise InputError(f"displacement must be a point-field name or None, got {name!r}")
        if name not in point_data:
            raise FieldError(
                f"{source}: no point field {name!r}; point fields in the file: "
                f"{_names(point_data)}"
            )
        candidates = [name]
    else:
        candidates = [k for k in point_data if is_displacement_name(k)
                      and _as_vectors(point_data[k]) is not None]
        # The same values under two names (OpenFOAM's D beside pointD) are one field.
        candidates = [k for i, k in enumerate(candidates)
                      if not any(_same(point_data[k], point_data[j]) for j in candidates[:i])]
        if len(candidates) > 1:
            raise FieldError(
                f"{source}: several point fields look like a displacement: "
                f"{', '.join(repr(k) for k in candidates)}; pass displacement=<name> "
                "to choose one"
            )
        wide = [k for k in point_data if is_displacement_name(k)
                and np.ndim(point_data[k]) == 2 and np.shape(point_data[k])[1] > 3]
        if not candidates and wide:
            # A displacement with rotations or an extra magnitude column: which columns
            # are x, y, z is the writer's convention, not something to guess.
            raise FieldError(
                f"{source}: point field {wide[0]!r} is named like a displacement but has "
                f"{np.shape(point_data[wide[0]])[1]} components (a displacement has 3); "
                "pass displacement=<name> of a 3-component field, or 'none' for the "
                "coordinates as they are"
            )
        if not candidates:
            warnings.warn(
                f"{source}: no displacement field found (looked for a 3-component point "
                f"field named {', '.join(DISPLACEMENT_NAMES)} in any case, or code_aster's "
                f"<result>DEPL; point fields in the file: "
                f"{_names(point_data)}); using the coordinates as they are. Pass "
                "displacement=<name> if the file holds one.",
                MeshcadWarning,
                stacklevel=4,  # the caller of read_fe
            )
            return None, None
    chosen = candidates[0]
    vectors = _as_vectors(point_data[chosen])
    if vectors is None:
        shape = np.shape(point_data[chosen])
        raise FieldError(
            f"{source}: point field {chosen!r} has shape {shape}; a displacement needs "
            "3 numeric components per node, (n, 3), or (n, 2) for a 2-D model"
        )
    bad = ~np.isfinite(vectors).all(axis=1)
    if bad.any():
        raise FieldError(
            f"{source}: point field {chosen!r} has NaN or infinite values at "
            f"{int(bad.sum())} of {len(vectors)} nodes"
        )
    return chosen, vectors


def apply_displacement(points, vectors, scale: float, name: str, source) -> np.ndarray:
    """Deformed coordinates ``points + scale * vectors``, checked for overflow."""
    with np.errstate(over="ignore", invalid="ignore"):
        deformed = points + scale * vectors
    if not np.isfinite(deformed).all():
        raise InputError(
            f"{source}: scale={scale!r} times point field {name!r} overflows to "
            "infinity; use a smaller scale"
        )
    return deformed
