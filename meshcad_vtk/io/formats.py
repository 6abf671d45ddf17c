"""The readers by file suffix, written once (as meshio's ``_helpers.py`` keeps its
registry): :func:`~meshcad_vtk.io.read_fe`, :func:`~meshcad_vtk.io.time_steps` and
:func:`point_fields` dispatch through :data:`FORMATS`.

Each format has three entries: ``read(path, step) -> RawMesh`` (the step checked against
the file's), ``times(path) -> list`` (one entry per step, None where the file gives no
time; [] for a file of one state) and ``fields(path) -> {name: components}`` (the point
fields, cheaply: from the header where the format allows it).
"""

from __future__ import annotations

import mmap
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import MeshReadError
from ._meshio import describe, read_meshio
from .exodus import EXTENSIONS as EXODUS_EXTENSIONS
from .exodus import exodus_fields, exodus_times, read_exodus
from .frd import frd_fields, frd_times, read_frd
from .xdmf import is_time_series, read_time_series, resolve_step, time_series_times


@dataclass(frozen=True)
class Format:
    """One file format: its name (for messages) and its three readers."""

    name: str
    read: Callable
    times: Callable
    fields: Callable


def _components(values):
    shape = getattr(values, "shape", ())
    return int(shape[1]) if len(shape) == 2 else 1


def _fields_by_reading(path):
    """Point fields of a file read whole (the formats with no cheap header)."""
    raw = FORMATS[path.suffix.lower()].read(path, None)
    return {name: _components(v) for name, v in raw.point_data.items()}


# -- meshio formats ----------------------------------------------------------------------

def _read_single(path, step):
    resolve_step(step, 1, path)
    return read_meshio(path)


def _no_times(path):
    return []


def _vtu_fields(path):
    """Names and component counts of a .vtu's point arrays, from its XML header (the
    DataArray tags inside PointData), without decoding any data."""
    head = bytearray()
    with open(path, "rb") as fh:
        while True:
            chunk = fh.read(1 << 20)
            if not chunk:
                break
            head += chunk
            if b"</PointData>" in head or b"<PointData/>" in head or b"<AppendedData" in head:
                break
    text = head.decode("latin-1")
    block = re.search(r"<PointData[^>]*?(/>|>(.*?)</PointData>)", text, re.S)
    if block is None:
        if "<UnstructuredGrid" not in text and "<PolyData" not in text:
            raise MeshReadError(f"{path}: not a readable VTU file (no UnstructuredGrid)")
        return {}
    out = {}
    for tag in re.findall(r"<DataArray\b[^>]*>", block.group(2) or ""):
        name = re.search(r'\bName="([^"]*)"', tag)
        comps = re.search(r'\bNumberOfComponents="(\d+)"', tag)
        if name:
            out[name.group(1)] = int(comps.group(1)) if comps else 1
    return out


def _msh_fields(path):
    """Names and component counts of a gmsh file's ``$NodeData`` blocks, from their
    headers (ASCII in binary files too); the node values are skipped."""
    out = {}
    with open(path, "rb") as fh:
        try:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:  # an empty file
            return out
        with mm:
            pos = mm.find(b"$NodeData")
            while pos >= 0:
                header = mm[pos:pos + 4096].decode("latin-1").splitlines()[1:]
                try:
                    n_str = int(header[0])
                    name = header[1].strip().strip('"')
                    n_real = int(header[1 + n_str])
                    at = 2 + n_str + n_real
                    ints = [int(x) for x in header[at + 1:at + 1 + int(header[at])]]
                    out[name] = ints[1]
                except (IndexError, ValueError) as exc:
                    raise MeshReadError(f"{path}: a $NodeData header is malformed "
                                        f"({describe(exc)})") from exc
                pos = mm.find(b"$NodeData", pos + 9)
    return out


def _inp_fields(path):
    # An Abaqus input deck holds the model, not results: no point fields.
    return {}


# -- XDMF: one state (meshio) or a time series (ours) -------------------------------------

def _read_xdmf(path, step):
    if is_time_series(path):
        return read_time_series(path, step)
    return _read_single(path, step)


def _xdmf_times(path):
    return time_series_times(path) if is_time_series(path) else []


_XDMF_COMPONENTS = {"Scalar": 1, "Vector": 3, "Tensor": 9, "Tensor6": 6, "Matrix": None}


def _xdmf_fields(path):
    """Node-centred Attributes of an XDMF file, from its XML (no HDF5 data read)."""
    try:
        root = ET.parse(str(path)).getroot()
    except (ET.ParseError, OSError, UnicodeDecodeError, ValueError) as exc:
        raise MeshReadError(f"{path}: not a readable XDMF file ({describe(exc)})") from exc
    out = {}
    for att in root.iter("Attribute"):
        if att.get("Center", "Node") != "Node" or not att.get("Name"):
            continue
        comps = _XDMF_COMPONENTS.get(att.get("AttributeType", "Scalar"))
        item = att.find("DataItem")
        if item is not None and item.get("Dimensions"):
            dims = item.get("Dimensions").split()
            comps = int(dims[1]) if len(dims) > 1 else 1
        out[att.get("Name")] = comps if comps is not None else 1
    return out


# -- CalculiX and Exodus: our own readers -------------------------------------------------

def _read_frd(path, step):
    raw, n_steps = read_frd(path, step)
    resolve_step(step, max(n_steps, 1), path)
    return raw


_MESHIO = {".vtu": ("VTU", _vtu_fields), ".vtk": ("legacy VTK", _fields_by_reading),
           ".msh": ("gmsh", _msh_fields), ".inp": ("Abaqus", _inp_fields),
           ".med": ("MED", _fields_by_reading), ".rmed": ("MED", _fields_by_reading)}

#: File suffix -> Format.
FORMATS = {ext: Format(name, _read_single, _no_times, fields)
           for ext, (name, fields) in _MESHIO.items()}
FORMATS.update({ext: Format("XDMF", _read_xdmf, _xdmf_times, _xdmf_fields)
                for ext in (".xdmf", ".xmf")})
FORMATS[".frd"] = Format("CalculiX", _read_frd, frd_times, frd_fields)
FORMATS.update({ext: Format("Exodus II", read_exodus, exodus_times, exodus_fields)
                for ext in EXODUS_EXTENSIONS})


def format_of(path: Path) -> Format:
    """The Format of a path's suffix (the path is checked by the caller)."""
    return FORMATS[path.suffix.lower()]
