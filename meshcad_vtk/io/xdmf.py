"""XDMF time series (one mesh, point/cell data per time step) and step selection."""

from __future__ import annotations

import numbers
from pathlib import Path
from xml.etree import ElementTree as ET

import meshio

from ..errors import InputError, MeshcadError, MeshReadError
from ._meshio import RawMesh, describe, meshio_errors, raw_from_cells


def check_step(step):
    """Validate the type of ``step``: None or an int (not a bool)."""
    if step is None:
        return None
    if isinstance(step, bool) or not isinstance(step, numbers.Integral):
        raise InputError(
            f"step must be an integer time-step index (0-based, negative counts from "
            f"the end) or None for the last step, got {step!r}"
        )
    return int(step)


def resolve_step(step: int | None, n_steps: int, source) -> int:
    """The 0-based step index ``step`` selects out of ``n_steps``; None means the last.

    Negative indices count from the end, as in Python.
    """
    if step is None:
        return n_steps - 1
    if -n_steps <= step < n_steps:
        return step % n_steps
    if n_steps == 1:
        raise InputError(
            f"step={step} is out of range: {source} has a single state (1 step); "
            "use step=None, 0 or -1"
        )
    raise InputError(
        f"step={step} is out of range: {source} has {n_steps} time steps; use "
        f"0..{n_steps - 1}, or -{n_steps}..-1 to count from the end"
    )


def is_time_series(path: Path) -> bool:
    """True when the XDMF file holds a temporal collection of grids."""
    try:
        root = ET.parse(str(path)).getroot()
    except (ET.ParseError, OSError, UnicodeDecodeError, ValueError) as exc:
        raise MeshReadError(
            f"{path}: not a readable XDMF file ({describe(exc)}); it is corrupt, "
            "truncated or not XML"
        ) from exc
    return any(
        g.get("GridType") == "Collection" and g.get("CollectionType") == "Temporal"
        for g in root.iter("Grid")
    )


def read_time_series(path: Path, step: int | None) -> RawMesh:
    """Read the mesh and the data of one time step of an XDMF time series.

    Parameters
    ----------
    path : Path
        An XDMF file written like ``meshio.xdmf.TimeSeriesWriter`` writes them.
    step : int or None
        0-based step index; negative counts from the end; None is the last step.
    """
    with meshio_errors(path, "XDMF", "time series"):
        with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
            n_steps = reader.num_steps
            if n_steps == 0:
                raise MeshReadError(f"{path}: the XDMF time series has no time steps")
            k = resolve_step(step, n_steps, path)
            points, cells = reader.read_points_cells()
            time, point_data, cell_data = reader.read_data(k)
    return raw_from_cells(points, cells, point_data, cell_data, time=float(time))


def time_series_times(path: Path) -> list:
    """The ``Time`` value of each step of an XDMF time series, in step order (None where
    a step has none). Parses the XML only; no HDF5 data is read."""
    try:
        reader = meshio.xdmf.TimeSeriesReader(str(path))
        times = []
        for grid in reader.collection:
            t = [c.attrib.get("Value") for c in grid if c.tag == "Time"]
            times.append(float(t[0]) if t and t[0] is not None else None)
        return times
    except MeshcadError:
        raise
    except Exception as exc:  # noqa: BLE001 -- meshio raises anything on a bad file
        raise MeshReadError(
            f"{path}: not a readable XDMF time series ({describe(exc)}); the file is "
            "corrupt or truncated"
        ) from exc
