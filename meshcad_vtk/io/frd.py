"""CalculiX ``.frd`` results (ASCII): nodes, elements and the DISP block of each step.

meshio has no reader for it. The format is fixed-width text: a node block (``2C``), an
element block (``3C``), then result blocks (``1PSTEP`` / ``100C`` / ``-4 NAME``), each
closed by ``-3``. Only what meshcad needs is read: the mesh and the displacement of one
step; other results (STRESS, ERROR, ...) are skipped.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..errors import MeshReadError
from ._meshio import Block, RawMesh

#: frd element type -> (meshio type, node count, permutation from frd to VTK order).
#: CalculiX writes the mid-side nodes of he20 and pe15 with the top and vertical edge
#: groups swapped (its frd.c write order); te10 and the rest are in VTK order already.
ELEMENT_TYPES = {
    1: ("hexahedron", 8, None),
    2: ("wedge", 6, None),
    3: ("tetra", 4, None),
    4: ("hexahedron20", 20, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 16, 17, 18, 19, 12, 13, 14, 15]),
    5: ("wedge15", 15, [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 13, 14, 9, 10, 11]),
    6: ("tetra10", 10, None),
    7: ("triangle", 3, None),
    8: ("triangle6", 6, None),
    9: ("quad", 4, None),
    10: ("quad8", 8, None),
    11: ("line", 2, None),
    12: ("line3", 3, None),
}


def _fixed(lines, widths, path, what):
    """Parse fixed-width numeric records: (r, len(widths)) float array."""
    if not lines:
        return np.zeros((0, len(widths)))
    try:
        a = np.genfromtxt(io.StringIO("\n".join(lines)), delimiter=widths, dtype=float)
    except ValueError as exc:
        raise MeshReadError(f"{path}: malformed {what} records ({exc})") from exc
    a = np.atleast_2d(a)
    if a.shape[1] != len(widths) or not np.isfinite(a[:, 1]).all():
        raise MeshReadError(f"{path}: malformed {what} records")
    return a


def _opens_block(line):
    return line[:6] in ("    2C", "    3C", "  100C") or line.startswith(" -4")


def _blocks(lines, path=None):
    """(kind, header line index, record lines) for each block, in file order, and whether
    the last one is closed. A block that another block's header interrupts before its
    ``-3`` (a step's ``100C``, a ``-4`` result header, a node or element block) is an
    error: its records would run on into the next block's (a stress block read as the
    displacement)."""
    out = []
    i, n = 0, len(lines)
    while i < n:
        line = lines[i]
        head = line[:6]
        if head in ("    2C", "    3C") or line.startswith(" -4"):
            kind = "nodes" if head == "    2C" else "elements" if head == "    3C" else "result"
            j = i + 1
            while j < n and not lines[j].startswith(" -3"):
                if _opens_block(lines[j]):
                    name = lines[i][5:11].strip() if kind == "result" else kind
                    raise MeshReadError(
                        f"{path}: the {name} block at line {i + 1} has no closing -3 line "
                        f"before the next block (line {j + 1}); the file is corrupt or "
                        "was cut and joined")
                j += 1
            if j == n:
                return out, False
            out.append((kind, i, lines[i + 1:j]))
            i = j + 1
        else:
            i += 1
    return out, True


def _step_time(lines, i):
    """The time on the ``100C`` line just above the result header at line i, or None."""
    for back in range(i - 1, max(i - 4, -1), -1):
        if lines[back].startswith("  100C"):
            try:
                return float(lines[back][12:24])
            except ValueError:
                return None
    return None


def _read_lines(path: Path):
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as exc:
        raise MeshReadError(f"{path}: cannot read ({exc})") from exc
    if "\x00" in text[:4096]:
        raise MeshReadError(f"{path}: binary .frd is not supported; write ASCII results "
                            "(CalculiX's default)")
    return text.splitlines()


def frd_times(path: Path) -> list:
    """The time of each DISP step of a .frd file, in file order (None where a step's
    ``100C`` line gives none). Reads the text only, not the mesh."""
    lines = _read_lines(path)
    blocks, complete = _blocks(lines, path)
    if not complete:
        raise MeshReadError(f"{path}: truncated .frd (a block has no closing -3 line)")
    return [_step_time(lines, i) for kind, i, _ in blocks
            if kind == "result" and lines[i][5:11].strip() == "DISP"]


def frd_fields(path: Path) -> dict:
    """The point fields :func:`read_frd` gives (``DISP``, 3 components, when the file has
    a DISP block), from the block headers: no values are parsed."""
    lines = _read_lines(path)
    blocks, complete = _blocks(lines, path)
    if not complete:
        raise MeshReadError(f"{path}: truncated .frd (a block has no closing -3 line)")
    has = any(kind == "result" and lines[i][5:11].strip() == "DISP" for kind, i, _ in blocks)
    return {"DISP": 3} if has else {}


def read_frd(path: Path, step=None) -> tuple[RawMesh, int]:
    """Read a CalculiX .frd file.

    Parameters
    ----------
    path : Path
    step : int or None
        0-based index among the file's DISP blocks; negative counts from the end; None is
        the last. Checked by the caller against the returned count.

    Returns
    -------
    RawMesh, and the number of DISP steps in the file.
    """
    lines = _read_lines(path)
    blocks, complete = _blocks(lines, path)
    if not complete:
        raise MeshReadError(f"{path}: truncated .frd (a block has no closing -3 line)")
    nodes = [b for b in blocks if b[0] == "nodes"]
    elems = [b for b in blocks if b[0] == "elements"]
    if not nodes or not elems:
        raise MeshReadError(f"{path}: not a CalculiX .frd result (no node or element block)")
    recs = [l for l in nodes[0][2] if l.startswith(" -1")]
    nd = _fixed(recs, (3, 10, 12, 12, 12), path, "node")
    labels = nd[:, 1].astype(np.int64)
    points = nd[:, 2:5]
    order = np.argsort(labels, kind="stable")
    sorted_labels = labels[order]

    # Elements: a " -1" line (id, type, group, material) then " -2" lines of node labels.
    erecs = elems[0][2]
    heads = [l for l in erecs if l.startswith(" -1")]
    etype = np.array([int(l[13:18]) for l in heads], dtype=np.int64)
    flat = np.array(" ".join(l[3:] for l in erecs if l.startswith(" -2")).split(), dtype=np.int64)
    unknown = sorted(set(etype.tolist()) - set(ELEMENT_TYPES))
    if unknown:
        raise MeshReadError(f"{path}: unknown .frd element types {unknown}")
    counts = np.array([ELEMENT_TYPES[t][1] for t in etype], dtype=np.int64)
    if counts.sum() != len(flat):
        raise MeshReadError(f"{path}: element block has {len(flat)} node labels, "
                            f"its {len(etype)} elements need {int(counts.sum())}")
    pos = np.searchsorted(sorted_labels, flat)
    pos = np.clip(pos, 0, len(sorted_labels) - 1)
    if not np.array_equal(sorted_labels[pos], flat):
        raise MeshReadError(f"{path}: elements use node labels the node block does not define")
    conn_all = order[pos]
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out_blocks = []
    for t in sorted(set(etype.tolist())):
        name, k, perm = ELEMENT_TYPES[t]
        sel = starts[etype == t]
        conn = conn_all[sel[:, None] + np.arange(k)]
        if perm is not None:
            conn = conn[:, perm]
        out_blocks.append(Block(name, conn, 1 if name.startswith("line") else
                                2 if name.startswith(("tri", "quad")) else 3))

    # DISP blocks, one per step, with the step's time from its 100C line.
    disp = []
    for kind, i, recs in blocks:
        if kind == "result" and lines[i][5:11].strip() == "DISP":
            values = _fixed([l for l in recs if l.startswith(" -1")], (3, 10, 12, 12, 12), path,
                            "DISP")
            disp.append((values, _step_time(lines, i)))
    point_data, time = {}, None
    if disp:
        s = len(disp) - 1 if step is None else step
        if -len(disp) <= s < len(disp):
            values, time = disp[s]
            u = np.zeros_like(points)
            p = np.searchsorted(sorted_labels, values[:, 1].astype(np.int64))
            p = np.clip(p, 0, len(sorted_labels) - 1)
            ok = sorted_labels[p] == values[:, 1].astype(np.int64)
            u[order[p[ok]]] = values[ok, 2:5]
            point_data["DISP"] = u
    return RawMesh(points=points, blocks=out_blocks, point_data=point_data, time=time), len(disp)
