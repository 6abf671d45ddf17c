"""A .vtu's compressed payloads, checked before meshio inflates them.

A VTK XML array written with a ``compressor`` starts with a header giving its inflated
size (blocks, block size, last block's size). A file of a few MB can declare, and inflate
to, many GB (a zlib bomb), and meshio would try. So each declared size is checked first:
against what the array can hold (its piece's NumberOfPoints or NumberOfCells, its
components and its type), and all of them together against a budget of
:data:`INFLATION_BUDGET` times the file's size.
"""

from __future__ import annotations

import base64
import re

import numpy as np

from ..errors import MeshReadError

#: Inflated bytes allowed per byte of file. Real FE files compress 2-20x (coordinates and
#: fields barely compress); zeros reach zlib's limit of about 1000x, so a budget floor
#: (:data:`INFLATION_FLOOR`) keeps a small file with all-zero fields readable.
INFLATION_BUDGET = 100
INFLATION_FLOOR = 256 * 2**20
#: Nodes per cell an array of connectivity may declare (a 27-node hex; polyhedra list
#: faces too, so allow more).
_MAX_CELL_WORDS = 64
_SIZES = {"Int8": 1, "UInt8": 1, "Int16": 2, "UInt16": 2, "Int32": 4, "UInt32": 4,
          "Int64": 8, "UInt64": 8, "Float32": 4, "Float64": 8}
_TAG = re.compile(rb"<(Piece|PointData|CellData|Points|Cells|DataArray|AppendedData|"
                  rb"VTKFile)\b([^>]*)>")
_ATTR = re.compile(rb'(\w+)\s*=\s*"([^"]*)"')


def _attrs(text):
    return {k.decode(): v.decode() for k, v in _ATTR.findall(text)}


def _header(data, pos, appended_raw, width):
    """(blocks, block size, last block size) of the compressed array at ``pos``."""
    dtype = np.dtype("<u8" if width == 8 else "<u4")
    if appended_raw:
        raw = data[pos:pos + 3 * width]
    else:
        # The header is base64-encoded on its own, ahead of the data.
        chunk = re.sub(rb"\s", b"", data[pos:pos + 8 * width])[:4 * ((3 * width + 2) // 3)]
        try:
            raw = base64.b64decode(chunk)[:3 * width]
        except ValueError:
            return None
    if len(raw) < 3 * width:
        return None
    return np.frombuffer(raw, dtype=dtype).astype(np.int64)


def check_file(path):
    """:func:`check_payloads` on the file at ``path``, mapped rather than read."""
    import mmap

    with open(path, "rb") as fh:
        if fh.seek(0, 2) == 0:
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
            check_payloads(path, data)


def check_payloads(path, data):
    """Raise :class:`MeshReadError` if a compressed array of the .vtu ``data`` (bytes or
    an mmap) declares more than its piece can hold, or all of them more than the
    budget."""
    if b"compressor" not in data[:4096]:
        return
    width = 8
    counts = {"points": 0, "cells": 0}
    section = None
    arrays = []  # (name, declared inflated size, bound)
    appended = None
    cut = data.find(b"<AppendedData")
    end_xml = len(data) if cut < 0 else data.find(b">", cut) + 1
    for m in _TAG.finditer(data, 0, end_xml):
        kind, at = m.group(1).decode(), _attrs(m.group(2))
        if kind == "VTKFile":
            width = 8 if at.get("header_type", "UInt32") == "UInt64" else 4
        elif kind == "Piece":
            counts = {"points": int(at.get("NumberOfPoints", 0) or 0),
                      "cells": int(at.get("NumberOfCells", 0) or 0)}
        elif kind in ("PointData", "Points"):
            section = "points"
        elif kind in ("CellData", "Cells"):
            section = "cells"
        elif kind == "AppendedData":
            appended = (at.get("encoding", "raw") == "raw", data.find(b"_", m.end()) + 1)
        elif kind == "DataArray":
            arrays.append((at, section, dict(counts), m.end()))
    total = 0
    for at, section, cnt, end in arrays:
        fmt = at.get("format", "ascii")
        if fmt == "ascii":
            continue
        if fmt == "appended":
            if appended is None:
                continue
            raw, start = appended
            pos = start + int(at.get("offset", 0) or 0)
        else:
            raw, pos = False, end
        hdr = _header(data, pos, raw, width)
        if hdr is None:
            continue
        blocks, size, last = (int(x) for x in hdr)
        if blocks < 0 or size < 0 or last < 0:
            raise MeshReadError(f"{path}: array {at.get('Name', '?')!r} has a corrupt "
                                "compression header; the file is corrupt")
        inflated = 0 if blocks == 0 else (blocks - 1) * size + (last or size)
        name = at.get("Name", "?")
        items = cnt.get(section or "points", 0)
        words = max(int(at.get("NumberOfComponents", 1) or 1), 1)
        if name == "connectivity":
            words = _MAX_CELL_WORDS
        elif name == "faces":  # polyhedra: face streams, unbounded by the counts
            words = None
        if words is not None:
            bound = items * words * _SIZES.get(at.get("type", "Float64"), 8)
            if inflated > bound:
                raise MeshReadError(
                    f"{path}: array {name!r} inflates to {inflated} bytes, more than its "
                    f"{items} {section or 'points'} of type {at.get('type')} can hold "
                    f"({bound}); the file is corrupt or hostile")
        total += inflated
    budget = max(INFLATION_BUDGET * len(data), INFLATION_FLOOR)
    if total > budget:
        raise MeshReadError(
            f"{path}: its compressed arrays inflate to {total / 2**20:.0f} MiB, more than "
            f"{INFLATION_BUDGET}x the file's size; refused as a compression bomb")
