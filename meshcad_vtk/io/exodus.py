"""Exodus II results (netCDF): nodes, element blocks, side sets and every time step.

meshio's Exodus reader keeps only the first time step, so this one reads the netCDF
layout directly with ``netCDF4`` (the Exodus II API's netCDF mapping, Appendix A of the
Exodus II manual): ``coordx``/``coordy``/``coordz`` or ``coord``, ``connect<i>`` with
its ``elem_type``, ``eb_prop1``/``eb_names``, ``elem_ss<i>``/``side_ss<i>``,
``name_nod_var`` with ``vals_nod_var<j>`` or the older ``vals_nod_var`` (time, var,
node), ``name_elem_var`` with ``vals_elem_var<j>eb<i>``, and ``time_whole``.

Node orderings are Exodus' (PATRAN's); hex20, hex27 and wedge15 differ from VTK's in
their mid-side nodes and are permuted here (except in files meshio wrote, which hold VTK's
order). Vector variables stored as components
(``DISPLX``/``DISPLY``/``DISPLZ``, ``disp_x``/..., ``displacement_x``/...) are put back
together as one (n, 3) point field named by their stem (``DISPL``, ``disp``, ...).
"""

from __future__ import annotations

import re
import struct
import warnings
from pathlib import Path

import numpy as np

from ..errors import MeshcadError, MeshcadWarning, MeshReadError
from ._meshio import Block, RawMesh, describe
from .xdmf import resolve_step

#: File extensions read as Exodus II: meshio's (.e, .exo, .ex2), .exii, and .g (a
#: Genesis file: an Exodus II mesh without results).
EXTENSIONS = (".e", ".ex2", ".exii", ".exo", ".g")

#: Cell data holding each element's block ID (``eb_prop1``); -1 on side-set facets.
BLOCK_ID = "exodus:block_id"
#: Cell data holding each side-set facet's side set ID (``ss_prop1``); -1 on elements.
SIDE_SET_ID = "exodus:side_set_id"

# Exodus -> VTK node order (vtk[:, i] = exodus[:, perm[i]]). Exodus numbers the vertical
# mid-edge nodes of a hex20 before the top ones (Ioss Hex20 edge table), VTK after;
# hex27's face centres follow Exodus' side order and its centroid comes first; wedge15 as
# hex20.
_HEX20 = list(range(12)) + [16, 17, 18, 19, 12, 13, 14, 15]
_HEX27 = _HEX20 + [23, 24, 25, 26, 21, 22, 20]
_WEDGE15 = list(range(9)) + [12, 13, 14, 9, 10, 11]

# Element family -> {nodes per element: (meshio type, permutation or None)}.
_FAMILIES = {
    "TETRA": {4: ("tetra", None), 10: ("tetra10", None)},
    "HEX": {8: ("hexahedron", None), 20: ("hexahedron20", _HEX20),
            27: ("hexahedron27", _HEX27)},
    "WEDGE": {6: ("wedge", None), 15: ("wedge15", _WEDGE15)},
    "PYRAMID": {5: ("pyramid", None), 13: ("pyramid13", None)},
    "TRI": {3: ("triangle", None), 6: ("triangle6", None), 7: ("triangle7", None)},
    "QUAD": {4: ("quad", None), 8: ("quad8", None), 9: ("quad9", None)},
    # SHELL2/SHELL3 are the 2-D model's shells: lines.
    "SHELL": {2: ("line", None), 3: ("line3", None), 4: ("quad", None), 8: ("quad8", None),
              9: ("quad9", None)},
    "BAR": {2: ("line", None), 3: ("line3", None)},
    "SPHERE": {1: ("vertex", None)},
}
_ALIASES = {
    "TET": "TETRA", "TETRA": "TETRA", "HEX": "HEX", "HEXA": "HEX", "HEXAHEDRON": "HEX",
    "WEDGE": "WEDGE", "PYRAMID": "PYRAMID", "PYRA": "PYRAMID",
    "TRI": "TRI", "TRIANGLE": "TRI", "TRISHELL": "TRI", "TRIANGLESHELL": "TRI",
    "QUAD": "QUAD", "SHELL": "SHELL", "BAR": "BAR", "BEAM": "BAR", "TRUSS": "BAR",
    "SPHERE": "SPHERE", "CIRCLE": "SPHERE",
}
_FAMILY_DIM = {"TETRA": 3, "HEX": 3, "WEDGE": 3, "PYRAMID": 3, "TRI": 2, "QUAD": 2,
               "BAR": 1, "SPHERE": 0}

# Side numbering of the volume elements (Exodus element types, corner nodes 0-based),
# each cycle outward for a positively oriented element. Higher orders share their corners.
_SIDES = {
    "tetra": ((0, 1, 3), (1, 2, 3), (0, 3, 2), (0, 2, 1)),
    "hexahedron": ((0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (0, 4, 7, 3), (0, 3, 2, 1),
                   (4, 5, 6, 7)),
    "wedge": ((0, 1, 4, 3), (1, 2, 5, 4), (0, 3, 5, 2), (0, 2, 1), (3, 4, 5)),
    "pyramid": ((0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4), (0, 3, 2, 1)),
}
_LINEAR = {"tetra10": "tetra", "hexahedron20": "hexahedron", "hexahedron27": "hexahedron",
           "wedge15": "wedge", "pyramid13": "pyramid"}

# A component name: stem, optional separator, axis letter.
_COMPONENT = re.compile(r"^(.*?)([_ ]?)([XYZxyz])$")


def cell_type(elem_type: str, nodes_per_element: int) -> tuple[str, list | None, int | None]:
    """The meshio cell type of an Exodus ``elem_type`` with its node count.

    Parameters
    ----------
    elem_type : str
        The ``elem_type`` attribute of ``connect<i>``, any case ("TETRA", "hex20",
        "TRISHELL3", "SHELL4", ...).
    nodes_per_element : int
        ``num_nod_per_el<i>``, which decides the order ("TETRA" with 10 nodes is a tetra10).

    Returns
    -------
    type : str
        meshio name ("tetra", "hexahedron20", ...); ``"exodus:<ELEM_TYPE>"`` when unknown.
    permutation : list of int or None
        Column order from Exodus to VTK node order.
    dim : int or None
        Topological dimension (None when unknown).
    """
    name = elem_type.strip().upper()
    m = re.fullmatch(r"([A-Z]+?)_?(\d*)", name)
    family = _ALIASES.get(m.group(1)) if m else None
    entry = _FAMILIES.get(family, {}).get(int(nodes_per_element))
    if entry is None:
        return f"exodus:{name or '?'}", None, _FAMILY_DIM.get(family)
    meshio_type, perm = entry
    dim = 1 if meshio_type.startswith("line") else 0 if meshio_type == "vertex" else \
        2 if meshio_type.startswith(("tri", "quad")) else 3
    return meshio_type, perm, dim


def _strings(nc, name: str) -> list[str]:
    """A netCDF char array (count, len_name) as a list of str ([] when absent)."""
    if name not in nc.variables:
        return []
    var = nc.variables[name]
    var.set_auto_mask(False)
    if hasattr(var, "set_auto_chartostring"):
        var.set_auto_chartostring(False)
    arr = np.asarray(var[:])
    if arr.dtype.kind in "SU" and arr.dtype.itemsize > (1 if arr.dtype.kind == "S" else 4):
        rows = [x.encode() if isinstance(x, str) else x for x in arr.ravel().tolist()]
    else:
        rows = [b"".join(r) for r in np.atleast_2d(arr).tolist()]
    return [r.split(b"\0", 1)[0].decode("utf-8", "replace").strip() for r in rows]


def _floats(var, index=slice(None)) -> np.ndarray:
    """A numeric variable (or a slice of it) as float64, NaN where unwritten."""
    a = var[index]
    return np.ma.filled(np.ma.asarray(a).astype(np.float64), np.nan)


def _ints(var, path, what) -> np.ndarray:
    a = var[:]
    if np.ma.is_masked(a):
        raise MeshReadError(f"{path}: {what} has unwritten entries; the file is truncated "
                            "or was not closed by its writer")
    a = np.asarray(np.ma.getdata(a))
    if a.size and not np.issubdtype(a.dtype, np.integer):
        if not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
            raise MeshReadError(f"{path}: {what} is not integer-valued (dtype {a.dtype})")
    return a.astype(np.int64)


def _dim(nc, name: str) -> int:
    return len(nc.dimensions[name]) if name in nc.dimensions else 0


def _ids(nc, name: str, count: int) -> np.ndarray:
    """``eb_prop1``/``ss_prop1`` (the ID property), else 1..count."""
    if name in nc.variables and count:
        a = np.ma.filled(np.ma.asarray(nc.variables[name][:]), -1).astype(np.int64).ravel()
        if len(a) == count:
            return a
    return np.arange(1, count + 1, dtype=np.int64)


def assemble_components(names: list[str], values: list, num_dim: int = 3) -> dict:
    """Point fields by name, with X/Y/Z component variables joined into one vector.

    Parameters
    ----------
    names : list of str
        Variable names in file order.
    values : list of (n,) arrays
        One array per name (other shapes are passed through unchanged).
    num_dim : int, optional
        Spatial dimension: 3 needs X, Y and Z; 2 takes X and Y (and Z if present).
        default: 3.

    Returns
    -------
    dict
        name -> array; each complete component group ``<stem>[_]X``, ``<stem>[_]Y``,
        ``<stem>[_]Z`` (any case) becomes ``<stem>`` -> (n, 3) (or (n, 2)), placed where its
        X component was. A group whose stem is empty or already a variable's name is left
        as components.
    """
    groups: dict = {}
    for i, name in enumerate(names):
        m = _COMPONENT.match(name)
        if m and np.ndim(values[i]) == 1:
            axes = groups.setdefault((m.group(1), m.group(2)), {})
            axes.setdefault(m.group(3).upper(), i)
    taken = set(names)
    vector_at, member = {}, set()
    for (stem, _), axes in groups.items():
        need = ("X", "Y", "Z") if num_dim >= 3 or "Z" in axes else ("X", "Y")
        if not stem or stem in taken or not all(a in axes for a in need):
            continue
        idx = [axes[a] for a in need]
        if len({np.shape(values[j]) for j in idx}) != 1:
            continue
        vector_at[axes["X"]] = (stem, idx)
        member.update(idx)
        taken.add(stem)
    out = {}
    for i, name in enumerate(names):
        if i in vector_at:
            stem, idx = vector_at[i]
            out[stem] = np.column_stack([values[j] for j in idx])
        elif i not in member:
            out[name] = values[i]
    return out


def _side_facets(sides_by_block, blocks, path):
    """Side-set entries -> linear facet connectivity by facet size (3 or 4 corners)."""
    facets = {3: [], 4: []}
    skipped = set()
    for b, (local, side) in sides_by_block.items():
        linear = _LINEAR.get(blocks[b].type, blocks[b].type)
        table = _SIDES.get(linear)
        if table is None:
            skipped.add(blocks[b].type)
            continue
        conn = blocks[b].data
        bad = (side < 1) | (side > len(table))
        if bad.any():
            raise MeshReadError(f"{path}: side set refers to side {int(side[bad][0])} of a "
                                f"{blocks[b].type}, which has sides 1..{len(table)}")
        for s, corners in enumerate(table, start=1):  # at most 6 sides
            rows = local[side == s]
            if len(rows):
                facets[len(corners)].append(conn[rows][:, corners])
    if skipped:
        warnings.warn(f"{path}: ignoring side-set entries on {', '.join(sorted(skipped))} "
                      "elements (side sets are read on volume elements only)",
                      MeshcadWarning, stacklevel=5)
    return {k: np.concatenate(v) if v else np.zeros((0, k), dtype=np.int64)
            for k, v in facets.items()}


# netCDF classic external types (nc_type) -> bytes per value.
_NC_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}


def _classic_end(f) -> int | None:
    """Byte length a netCDF classic / 64-bit offset / CDF-5 file must have, from its header.

    The netCDF library reads the missing bytes of a short classic file as zeros instead
    of failing, so a truncated file would pass as all-zero data. This parses the header
    (netCDF classic format specification) and returns where the last value of the last
    variable ends, the trailing padding not counted (like netCDF-C's ``NC_calcsize``,
    slightly more lenient). None when the record count is indeterminate (streaming).
    """
    def read(n):
        data = f.read(n)
        if len(data) < n:
            raise EOFError
        return data

    version = read(4)[3]
    wide = version == 5  # CDF-5: 8-byte counts and lengths
    big = "Q" if wide else "I"

    def num():
        return struct.unpack(">" + big, read(8 if wide else 4))[0]

    def name():
        n = num()
        read(n + (-n % 4))

    def skip_atts():
        tag, n = struct.unpack(">I", read(4))[0], num()
        for _ in range(n if tag else 0):
            name()
            nc_type = struct.unpack(">I", read(4))[0]
            size = num() * _NC_SIZES[nc_type]
            read(size + (-size % 4))

    numrecs = num()
    tag, n = struct.unpack(">I", read(4))[0], num()
    lengths = []
    for _ in range(n if tag else 0):
        name()
        lengths.append(num())
    skip_atts()
    tag, n = struct.unpack(">I", read(4))[0], num()
    end_fixed, rec_vars = 0, []
    for _ in range(n if tag else 0):
        name()
        dims = [num() for _ in range(num())]
        skip_atts()
        nc_type = struct.unpack(">I", read(4))[0]
        num()  # vsize: recomputed from the shape below (it saturates for huge variables)
        begin = struct.unpack(">Q" if version != 1 else ">I", read(8 if version != 1 else 4))[0]
        is_rec = bool(dims) and lengths[dims[0]] == 0
        shape = [lengths[d] for d in (dims[1:] if is_rec else dims)]
        exact = int(np.prod(shape, dtype=np.int64)) * _NC_SIZES[nc_type]
        if is_rec:
            rec_vars.append((begin, exact))
        else:
            end_fixed = max(end_fixed, begin + exact)
    if not rec_vars or numrecs == 0:
        return end_fixed
    if numrecs == (2 ** 64 - 1 if wide else 2 ** 32 - 1):
        return None
    # One record variable is stored unpadded; several are each padded to 4 bytes.
    recsize = rec_vars[0][1] if len(rec_vars) == 1 else sum(e + (-e % 4) for _, e in rec_vars)
    return max([end_fixed] + [b + (numrecs - 1) * recsize + e for b, e in rec_vars])


def _check_classic_length(path: Path) -> None:
    try:
        with open(path, "rb") as f:
            end = _classic_end(f)
    except EOFError:
        raise MeshReadError(f"{path}: truncated Exodus II file: it ends inside its netCDF "
                            "header") from None
    except (OSError, struct.error, KeyError, IndexError, ValueError):
        return  # the netCDF library read this header; leave the verdict to it
    size = path.stat().st_size
    if end is not None and size < end:
        raise MeshReadError(f"{path}: truncated Exodus II file: {size} bytes, its netCDF "
                            f"header describes {end}")


def _with_dataset(path: Path, read):
    """``read(nc)`` on the open netCDF file, with every failure as a MeshReadError naming
    the file (netCDF4 missing, not netCDF, a truncated classic file, a netCDF error)."""
    try:
        with warnings.catch_warnings():
            # Debian's netCDF4, built against an older numpy, says so on import (Cython's
            # ABI check); harmless, and not the user's concern.
            warnings.filterwarnings("ignore", "numpy.ndarray size changed", RuntimeWarning)
            import netCDF4
    except ImportError as exc:
        raise MeshReadError(
            f"{path}: reading Exodus II needs the 'netCDF4' package, which is not installed "
            "(pip install netCDF4; Debian: apt install python3-netcdf4)"
        ) from exc
    try:
        with netCDF4.Dataset(str(path), "r") as nc:
            if nc.file_format.startswith("NETCDF3"):
                _check_classic_length(path)
            return read(nc)
    except MeshcadError:
        raise
    except Exception as exc:  # noqa: BLE001 -- netCDF raises OSError, RuntimeError, ...
        raise MeshReadError(
            f"{path}: not a readable Exodus II file ({describe(exc)}); it is corrupt, "
            "truncated or not netCDF"
        ) from exc


def read_exodus(path: Path, step=None) -> RawMesh:
    """Read one time step of an Exodus II file.

    Parameters
    ----------
    path : Path
        An Exodus II file (netCDF classic, 64-bit offset or netCDF-4).
    step : int or None
        0-based time-step index; negative counts from the end; None is the last step.
        A file without time steps accepts only None, 0 and -1.

    Returns
    -------
    RawMesh
        ``points`` (n, 2 or 3); one block per element block (Exodus node order turned
        into VTK's), then one triangle and one quad block per side set that has such
        facets; ``point_data`` the nodal variables of the step, component triples joined
        (:func:`assemble_components`); ``cell_data`` :data:`BLOCK_ID`, :data:`SIDE_SET_ID`
        (with side sets) and the element variables of the step (NaN where a block has
        none); ``cell_sets`` each element block and side set by name (``eb_names`` /
        ``ss_names``, else ``block_<id>`` / ``sideset_<id>``); ``time`` from
        ``time_whole``.

    Raises
    ------
    MeshReadError
        Not a netCDF/Exodus II file, truncated, inconsistent, or netCDF4 missing.
    InputError
        ``step`` out of range.
    """
    return _with_dataset(path, lambda nc: _read(nc, path, step))


def _read(nc, path: Path, step) -> RawMesh:
    points, num_dim = _coordinates(nc, path)
    n_steps = _dim(nc, "time_step")
    k = resolve_step(step, max(n_steps, 1), path)
    has_step = n_steps > 0
    time = None
    if has_step and "time_whole" in nc.variables:
        t = _floats(nc.variables["time_whole"], k)
        time = float(t) if np.isfinite(t) else None
    blocks, counts, cell_sets, blk_ids = _element_blocks(nc, path)
    n_elem_blocks = len(blocks)
    block_id = [np.full(c, blk_ids[i], dtype=np.int64) for i, c in enumerate(counts)]
    side_id = [np.full(c, -1, dtype=np.int64) for c in counts]
    _side_sets(nc, path, blocks, counts, cell_sets, block_id, side_id)
    cell_data = {BLOCK_ID: block_id}
    if len(blocks) > n_elem_blocks:
        cell_data[SIDE_SET_ID] = side_id
    point_data = {}
    if has_step:
        cell_data.update(_element_variables(nc, k, blocks, counts, n_elem_blocks))
        point_data = _nodal_variables(nc, path, k, num_dim)
    return RawMesh(points=points, blocks=blocks, point_data=point_data, cell_data=cell_data,
                   cell_sets=cell_sets, time=time)


def _coordinates(nc, path):
    """The nodal coordinates (n, num_dim) and num_dim."""
    if "num_nodes" not in nc.dimensions and "coord" not in nc.variables \
            and "coordx" not in nc.variables:
        raise MeshReadError(f"{path}: a netCDF file but not Exodus II (no num_nodes "
                            "dimension or nodal coordinates)")
    n_nodes = _dim(nc, "num_nodes")
    num_dim = _dim(nc, "num_dim") or 3
    if "coord" in nc.variables:
        points = _floats(nc.variables["coord"]).T
    else:
        axes = [a for a in ("coordx", "coordy", "coordz")[:num_dim] if a in nc.variables]
        if len(axes) != num_dim:
            raise MeshReadError(f"{path}: num_dim is {num_dim} but only {axes} are stored")
        points = np.column_stack([_floats(nc.variables[a]) for a in axes])
    if points.shape[0] != n_nodes:
        raise MeshReadError(f"{path}: {points.shape[0]} coordinates for {n_nodes} nodes")
    return points, num_dim


def _element_blocks(nc, path):
    """The element blocks in file order (connect1..connectN), Exodus node order turned
    into VTK's: (blocks, element counts, a cell set per block, block ids)."""
    # meshio's writer stores its own (VTK) node order unpermuted: its files keep theirs.
    vtk_order = str(getattr(nc, "title", "")).startswith("Created by meshio")
    n_blk = _dim(nc, "num_el_blk")
    blk_ids = _ids(nc, "eb_prop1", n_blk)
    blk_names = _strings(nc, "eb_names")
    blocks, counts = [], []
    for i in range(1, n_blk + 1):
        var = nc.variables.get(f"connect{i}")
        n_el = _dim(nc, f"num_el_in_blk{i}")
        if var is None:
            if n_el:
                raise MeshReadError(f"{path}: element block {i} has {n_el} elements but no "
                                    f"connect{i}")
            blocks.append(Block("vertex", np.zeros((0, 1), dtype=np.int64), 0))
            counts.append(0)
            continue
        etype = str(getattr(var, "elem_type", ""))
        conn = _ints(var, path, f"connect{i}")
        if conn.ndim != 2:
            # NSIDED/NFACED polygons and polyhedra: one flat node list per block.
            blocks.append(Block(f"exodus:{etype.upper() or '?'}", conn, 2))
            counts.append(n_el)
            continue
        meshio_type, perm, dim = cell_type(etype, conn.shape[1])
        conn = conn - 1  # Exodus is 1-based
        if perm is not None and not vtk_order:
            conn = conn[:, perm]
        blocks.append(Block(meshio_type, conn, dim))
        counts.append(len(conn))
    cell_sets = {}
    for i in range(len(blocks)):
        name = blk_names[i] if i < len(blk_names) and blk_names[i] else f"block_{blk_ids[i]}"
        if name in cell_sets:  # names are not unique in every file; IDs should be
            name = f"{name}_block_{blk_ids[i]}"
        per_block = [None] * len(blocks)
        per_block[i] = np.arange(counts[i], dtype=np.int64)
        cell_sets[name] = per_block
    return blocks, counts, cell_sets, blk_ids


def _side_sets(nc, path, blocks, counts, cell_sets, block_id, side_id):
    """Side sets as linear facets of the volume elements (face tags, as gmsh surfaces):
    appended to ``blocks``, with their cell sets and ids."""
    n_ss = _dim(nc, "num_side_sets")
    ss_ids = _ids(nc, "ss_prop1", n_ss)
    ss_names = _strings(nc, "ss_names")
    ends = np.cumsum(counts)
    for j in range(1, n_ss + 1):
        if f"elem_ss{j}" not in nc.variables or f"side_ss{j}" not in nc.variables:
            continue
        elem = _ints(nc.variables[f"elem_ss{j}"], path, f"elem_ss{j}").ravel() - 1
        side = _ints(nc.variables[f"side_ss{j}"], path, f"side_ss{j}").ravel()
        if len(elem) != len(side):
            raise MeshReadError(f"{path}: side set {j} lists {len(elem)} elements and "
                                f"{len(side)} sides")
        if len(elem) == 0:
            continue
        if elem.min() < 0 or elem.max() >= (ends[-1] if len(ends) else 0):
            raise MeshReadError(f"{path}: side set {j} refers to elements outside "
                                f"1..{int(ends[-1]) if len(ends) else 0}")
        blk = np.searchsorted(ends, elem, side="right")
        by_block = {}
        for b in np.unique(blk):  # loop over element blocks
            sel = blk == b
            by_block[int(b)] = (elem[sel] - (ends[b] - counts[b]), side[sel])
        facets = _side_facets(by_block, blocks, path)
        name = ss_names[j - 1] if j - 1 < len(ss_names) and ss_names[j - 1] else \
            f"sideset_{ss_ids[j - 1]}"
        if name in cell_sets:
            name = f"{name}_sideset_{ss_ids[j - 1]}"
        members = []
        for n_corner, conn in facets.items():
            if len(conn):
                members.append(len(blocks))
                blocks.append(Block("triangle" if n_corner == 3 else "quad", conn, 2))
                block_id.append(np.full(len(conn), -1, dtype=np.int64))
                side_id.append(np.full(len(conn), ss_ids[j - 1], dtype=np.int64))
        if members:
            cell_sets[name] = [np.arange(len(blocks[b].data), dtype=np.int64)
                               if b in members else None for b in range(len(blocks))]


def _element_variables(nc, k, blocks, counts, n_elem_blocks):
    """The element variables of step k, per block (NaN where a block has none)."""
    cell_data = {}
    for j, name in enumerate(_strings(nc, "name_elem_var"), start=1):
        per_block = []
        for i, b in enumerate(blocks):
            var = nc.variables.get(f"vals_elem_var{j}eb{i + 1}") if i < n_elem_blocks else None
            n = len(b.data) if np.ndim(b.data) == 2 else counts[i]
            per_block.append(_floats(var, k) if var is not None else np.full(n, np.nan))
        cell_data[name] = per_block
    return cell_data


def _nodal_variables(nc, path, k, num_dim):
    """The nodal variables of step k, component triples joined."""
    names = _strings(nc, "name_nod_var")
    if not names:
        return {}
    values = []
    for j, name in enumerate(names, start=1):
        if f"vals_nod_var{j}" in nc.variables:
            values.append(_floats(nc.variables[f"vals_nod_var{j}"], k))
        elif "vals_nod_var" in nc.variables:  # older layout: (time, var, node)
            values.append(_floats(nc.variables["vals_nod_var"], (k, j - 1)))
        else:
            raise MeshReadError(f"{path}: nodal variable {name!r} has no values "
                                f"(no vals_nod_var{j})")
    return assemble_components(names, values, num_dim)


def exodus_times(path: Path) -> list:
    """The ``time_whole`` value of each time step of an Exodus II file (None where it is
    missing or not finite); an empty list for a file without time steps. Reads the
    header and the time variable only.

    Raises
    ------
    MeshReadError
        Not a netCDF/Exodus II file, or netCDF4 missing.
    """
    return _with_dataset(path, _times)


def _times(nc) -> list:
    n_steps = _dim(nc, "time_step")
    if n_steps == 0 or "time_whole" not in nc.variables:
        return [None] * n_steps
    t = _floats(nc.variables["time_whole"])[:n_steps]
    return [float(x) if np.isfinite(x) else None for x in t]


def exodus_fields(path: Path) -> dict:
    """The nodal variables of an Exodus II file as :func:`read_exodus` gives them
    (component triples joined), with their component counts, from the header only: no
    values are read.

    Raises
    ------
    MeshReadError
        Not a netCDF/Exodus II file, or netCDF4 missing.
    """
    def fields(nc):
        if not _dim(nc, "time_step"):
            return {}
        names = _strings(nc, "name_nod_var")
        one = [np.zeros(1)] * len(names)
        joined = assemble_components(names, one, _dim(nc, "num_dim") or 3)
        return {name: _components(v) for name, v in joined.items()}

    return _with_dataset(path, fields)


def _components(values):
    return int(np.shape(values)[1]) if np.ndim(values) == 2 else 1
