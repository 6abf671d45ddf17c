"""Abaqus decks: rewrite what meshio's reader cannot take, in memory, before it reads.

meshio's abaqus reader (5.0 to 5.3) fails on the whole deck when one ``*ELEMENT`` block
has a type outside its table (MASS, ROTARYI, SPRINGA, CONN3D2, ...), keeps only the last
``*NODE`` block, fails on an ``*NSET`` member that is not a node (``GENERATE`` over a
gappy range), fails on an ``*ELSET`` naming a set it does not know, and maps ``*ELSET``
name references wrongly (only the first name of a line; block by position). So meshio is
given a rewritten deck: ``*INCLUDE`` and ``INPUT=`` files inlined, every node in one
``*NODE`` block, then only the ``*ELEMENT`` blocks of types it maps, without their
``ELSET=``. Element sets are read here, by element label. No file is written.
"""

from __future__ import annotations

import io
from collections import Counter
from pathlib import Path

import numpy as np
from meshio._common import num_nodes_per_cell
from meshio._mesh import topological_dimension
from meshio.abaqus import _abaqus as _mio

from ..errors import MeshReadError

#: meshio maps C3D4H to "tetra4", a cell type it does not define (KeyError on read).
_TARGET_FIX = {"tetra4": "tetra"}

# meshio maps C3D15 to "wedge15" and knows its node count, but its CellBlock lacks the
# dimension (KeyError on read); C3D15 node order is VTK's, as meshio assumes for C3D6.
topological_dimension.setdefault("wedge15", 3)


def _defined(cell_type: str) -> bool:
    return cell_type in num_nodes_per_cell and cell_type in topological_dimension


def _readable_types() -> dict:
    """Upper-case Abaqus type -> the type name to hand meshio, for every type it reads."""
    table = _mio.abaqus_to_meshio_type
    canonical = {}
    for name, target in table.items():
        if _defined(target):
            canonical.setdefault(target, name)
    out = {}
    for name, target in table.items():
        if _defined(target):
            out[name.upper()] = name
        elif _TARGET_FIX.get(target) in canonical:
            out[name.upper()] = canonical[_TARGET_FIX[target]]
    return out


#: Abaqus element type (upper case) -> name meshio's table maps to a cell type it defines.
READABLE_TYPES = _readable_types()


def _unquote(text: str) -> str:
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return text[1:-1]
    return text


def _keyword(line: str):
    """``"*Element, type=C3D4, elset=A"`` -> ``("ELEMENT", {"TYPE": "C3D4", "ELSET": "A"})``.

    The name is formed as meshio forms it; parameter keys are upper-cased.
    """
    head, *rest = line.split(",")
    params = {}
    for word in rest:
        key, eq, value = word.partition("=")
        if key.strip():
            params[key.strip().upper()] = _unquote(value) if eq else None
    return head.replace("*", "").strip().upper(), params


def _resolve(target: str, deck: Path) -> Path:
    """An ``INPUT=`` file: relative to the deck that names it, else to the working dir."""
    p = Path(target)
    for candidate in ([p] if p.is_absolute() else [deck.parent / p, p]):
        if candidate.is_file():
            return candidate
    raise MeshReadError(
        f"{deck}: INPUT={target} names a file that does not exist "
        f"(looked for {p if p.is_absolute() else deck.parent / p})"
    )


#: How deep *INCLUDE files may nest: far beyond any real deck, well within Python's
#: recursion limit (each level costs a few frames).
MAX_INCLUDE_DEPTH = 100


def _lines(path: Path, stack: tuple = ()) -> list:
    """The deck's non-blank, non-comment lines, stripped, with INPUT= files inlined.

    ``*INCLUDE, INPUT=f`` is replaced by the lines of ``f``; ``*NODE, INPUT=f`` (and any
    other keyword with INPUT=) keeps its keyword line and takes its data lines from ``f``.
    Keyword lines continued over several lines (ending in a comma) are joined.
    """
    key = path.resolve()
    if key in stack:
        raise MeshReadError(f"{path}: *INCLUDE files include each other in a loop")
    if len(stack) >= MAX_INCLUDE_DEPTH:
        raise MeshReadError(f"{path}: *INCLUDE files nest more than {MAX_INCLUDE_DEPTH} deep; "
                            "flatten the deck (real decks nest a few levels)")
    # Decks are ASCII; odd bytes in comments must not stop the read.
    with open(path, encoding="utf-8", errors="replace") as fh:
        raw = fh.read().splitlines()
    out, i = [], 0
    while i < len(raw):
        line = raw[i].strip()
        i += 1
        if not line or line.startswith("**"):
            continue
        if line.startswith("*"):
            # A keyword line ending in a comma continues on the next; only a line of
            # parameters is taken as one, so that a stray comma cannot eat a data line.
            while line.endswith(",") and i < len(raw) and "=" in raw[i] \
                    and not raw[i].lstrip()[:1].isdigit() and not raw[i].lstrip().startswith("*"):
                line += raw[i].strip()
                i += 1
            name, params = _keyword(line)
            target = params.pop("INPUT", None)
            if target:
                data = _lines(_resolve(target, path), stack + (key,))
                if name != "INCLUDE":
                    out.append(",".join([f"*{name}"] + [
                        k if v is None else f"{k}={v}" for k, v in params.items()]))
                out.extend(data)
                continue
        out.append(line)
    return out


def _sections(lines: list):
    """Yield ``(name, params, data_lines)`` per keyword; lines before the first are skipped."""
    start = None
    for i, line in enumerate(lines + ["*"]):
        if line.startswith("*"):
            if start is not None:
                name, params = _keyword(lines[start])
                yield name, params, lines[start + 1:i]
            start = i


def _node_xyz(data: list, path: Path) -> list:
    """``*NODE`` data lines as ``label, x, y, z``: Abaqus (and ccx) read a missing y or z
    as 0, so a 2-D model's ``label, x, y`` lines are a plane at z = 0; blank fields are 0
    and a trailing comma ends the line; a shell node's normal after z is dropped. meshio's
    reader needs exactly the three coordinates.
    Lines of the common shapes are mended as arrays; only odd ones one by one."""
    if not data:
        return data
    lines = np.array(data, dtype=str)
    squeezed = np.char.replace(lines, " ", "")
    commas = np.char.count(squeezed, ",")
    odd = (np.char.find(squeezed, ",,") >= 0) | np.char.endswith(squeezed, ",") \
        | np.char.startswith(squeezed, ",")
    lines = np.where(~odd & (commas == 2), np.char.add(lines, ", 0"), lines)
    lines = np.where(~odd & (commas == 1), np.char.add(lines, ", 0, 0"), lines)
    out = lines.tolist()
    # Odd: blank fields, no coordinate, or a shell node's normal after its z (dropped).
    for k in np.flatnonzero(odd | (commas < 1) | (commas > 3)).tolist():  # (few)
        fields = [f.strip() for f in data[k].split(",")]
        while len(fields) > 1 and not fields[-1]:
            fields.pop()
        if not fields[0] or len(fields) < 2:
            raise MeshReadError(f"{path}: a *NODE line has no node label and coordinates: "
                                f"{data[k]!r}")
        coords = [f or "0" for f in fields[1:4]] + ["0"] * (4 - len(fields))
        out[k] = ", ".join([fields[0]] + coords)
    return out


def _ends_with_newline(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        if fh.tell() == 0:
            return True
        fh.seek(-1, 2)
        return fh.read(1) in (b"\n", b"\r")


def _count_records(data: list) -> int:
    """Element records in data lines; a line ending in a comma continues on the next."""
    return sum(1 for k, line in enumerate(data) if k == 0 or not data[k - 1].endswith(","))


def _ints(lines: list) -> np.ndarray:
    return np.array(" ".join(lines).replace(",", " ").split(), dtype=np.int64)


class _Sets:
    """Element sets as item lists: ("block", b), ("labels", labels) or ("ref", NAME).

    Names are case-insensitive, as in Abaqus; the first spelling is kept for the output.
    A name reference is expanded at the end, so it may precede the set's definition.
    """

    def __init__(self):
        self.items = {}  # upper-case name -> list of items
        self.names = {}  # upper-case name -> name as first written

    def add(self, name: str, items: list) -> None:
        key = name.upper()
        self.names.setdefault(key, name)
        self.items.setdefault(key, []).extend(items)  # Abaqus adds to an existing set

    def read_elset(self, params: dict, data: list) -> None:
        name = params.get("ELSET")
        if not name:
            return
        items = []
        if "GENERATE" in params:
            for line in data:
                a = _ints([line])
                if len(a) in (2, 3):
                    step = int(a[2]) if len(a) == 3 else 1
                    items.append(("labels", np.arange(a[0], a[1] + 1, max(step, 1))))
            self.add(name, items)
            return
        numeric = [line for line in data if line[0].isdigit()]
        rest = [line for line in data if not line[0].isdigit()]
        try:
            if numeric:
                items.append(("labels", _ints(numeric)))
        except ValueError:  # a name among the labels: go token by token
            rest = data
        for line in rest:
            for token in map(_unquote, line.split(",")):
                if token.isdigit():
                    items.append(("labels", np.array([int(token)], dtype=np.int64)))
                elif token:
                    items.append(("ref", token.upper()))
        self.add(name, items)

    def resolve(self, labels: list):
        """Rows per block of every set, given each kept block's element labels.

        Returns
        -------
        sets : dict[str, list of (k,) int64]
            Set name -> sorted unique rows into each block.
        undefined : list of (str, str)
            (set name, referenced name) for references to sets never defined.
        """
        n_blocks = len(labels)
        all_labels = np.concatenate(labels + [np.zeros(0, np.int64)])
        block = np.repeat(np.arange(n_blocks), [len(a) for a in labels])
        row = np.concatenate([np.arange(len(a)) for a in labels] + [np.zeros(0, np.int64)])
        order = np.argsort(all_labels, kind="stable")
        sorted_labels = all_labels[order]
        undefined = []

        def expand(key, seen):
            for kind, value in self.items.get(key, ()):
                if kind != "ref":
                    yield kind, value
                elif value not in self.items:
                    undefined.append((self.names[key], value))
                elif value not in seen:
                    yield from expand(value, seen | {value})

        out = {}
        for key in self.items:
            rows = [[] for _ in range(n_blocks)]
            for kind, value in expand(key, {key}):
                if kind == "block":
                    rows[value].append(np.arange(len(labels[value])))
                elif len(sorted_labels):
                    pos = np.minimum(np.searchsorted(sorted_labels, value),
                                     len(sorted_labels) - 1)
                    # Labels of dropped (or absent) elements find no row.
                    hit = order[pos[sorted_labels[pos] == value]]
                    for b in np.unique(block[hit]):
                        rows[b].append(row[hit[block[hit] == b]])
            out[self.names[key]] = [
                np.unique(np.concatenate(r)).astype(np.int64) if r else np.zeros(0, np.int64)
                for r in rows
            ]
        return out, sorted(set(undefined))


def read(path: Path):
    """Read an Abaqus deck through meshio after filtering it.

    Returns
    -------
    mesh : meshio.Mesh
        Nodes and the element blocks meshio maps, in file order.
    cell_sets : dict[str, list of (k,) int64]
        Element sets (``ELSET=`` on ``*ELEMENT`` and ``*ELSET``), rows per meshio block.
    notes : list of str
        What was left out, one warning each: the dropped element types with counts;
        references to element sets that are never defined.
    """
    node_lines, blocks, saw_node = [], [], False
    dropped = Counter()
    sets = _Sets()
    sections = list(_sections(_lines(path)))
    if sections and sections[-1][0] in ("NODE", "ELEMENT") and sections[-1][2] \
            and not _ends_with_newline(path):
        # A short node line is legal (missing coordinates are 0), so a deck cut inside
        # one would read as a smaller mesh: a data line the file stops in is a cut.
        raise MeshReadError(
            f"{path}: the file ends inside a line of its last *{sections[-1][0]} block; it "
            "is truncated")
    if sections and sections[-1][0] == "ELEMENT" and sections[-1][2] \
            and sections[-1][2][-1].endswith(","):
        raise MeshReadError(
            f"{path}: the file ends in an element line that continues (a trailing comma); "
            "it is truncated")
    names = [" ".join(name.split()) for name, _, _ in sections]
    if names.count("STEP") > names.count("END STEP"):
        # Every *STEP closes with *END STEP: a deck cut after its elements, at a line
        # end, would otherwise read as a smaller part.
        raise MeshReadError(
            f"{path}: a *STEP has no *END STEP; the deck is truncated (or a *STEP was "
            "left open: close it)")
    for name, params, data in sections:
        if name == "NODE":
            node_lines.extend(_node_xyz(data, path))
            saw_node = True
        elif name == "ELEMENT":
            etype = params.get("TYPE")
            if not etype:
                raise MeshReadError(f"{path}: an *ELEMENT line has no TYPE=")
            readable = READABLE_TYPES.get(etype.upper())
            items = []
            if readable is None:
                dropped[etype.upper()] += _count_records(data)
            elif data:
                items = [("block", len(blocks))]
                blocks.append((readable, data))
            if params.get("ELSET"):
                sets.add(params["ELSET"], items)
        elif name == "ELSET":
            sets.read_elset(params, data)

    parts = []
    if saw_node:
        parts += ["*NODE"] + node_lines
    for readable, data in blocks:
        parts += [f"*ELEMENT, TYPE={readable}"] + data
    mesh = _mio.read_buffer(io.StringIO("\n".join(parts) + "\n"))

    # meshio has checked the element data; its first column is the element label.
    labels = [_ints(data).reshape(len(c.data), -1)[:, 0] for (_, data), c in
              zip(blocks, mesh.cells)]
    cell_sets, undefined = sets.resolve(labels)
    notes = []
    if dropped:
        listed = ", ".join(f"{t} x{n}" for t, n in sorted(dropped.items()))
        notes.append(
            f"ignoring {sum(dropped.values())} elements of Abaqus types meshio cannot "
            f"read: {listed}. Only the types meshio maps are read (solids and shells "
            "such as C3D4, C3D10, C3D8, S3, S4R); if one of these is the part's mesh, "
            "convert the deck to .vtu first"
        )
    if undefined:
        listed = ", ".join(f"{ref!r} (in *ELSET {name!r})" for name, ref in undefined)
        notes.append(f"ignoring references to undefined element sets: {listed}")
    return mesh, cell_sets, notes
