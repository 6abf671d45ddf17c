"""The files of a case other than ``tagged.msh``: the ways users get FE results.

* ``untagged.vtu``  deformed coordinates, volume cells only (surface cells for a shell),
  no tags, no displacement: meshcad segments the faces itself.
* ``deformed.inp``  an Abaqus deck of the deformed coordinates (*NODE, *ELEMENT by type).
* ``exodus.exo``    (a subset of cases) undeformed nodes with the point field U.
* ``ccx.inp``, ``ccx.frd``  (a subset of solid cases) a real CalculiX solve: linear
  elastic steel, the nodes at one end of the longest axis clamped, a distributed nodal
  load on the other end, scaled so that the largest displacement is 1 % of the diagonal.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import meshio
import numpy as np

__all__ = ["read_msh", "write_vtu", "abaqus_mesh_lines", "write_inp", "write_exodus",
           "run_calculix", "VOLUME_TYPES", "SURFACE_TYPES"]

VOLUME_TYPES = ("tetra", "tetra10", "hexahedron", "hexahedron20")
SURFACE_TYPES = ("triangle", "triangle6", "quad", "quad8")
#: meshio cell type -> Abaqus element type (meshio's own table picks odd variants).
ABAQUS = {"tetra": "C3D4", "tetra10": "C3D10", "hexahedron": "C3D8",
          "hexahedron20": "C3D20", "triangle": "S3", "triangle6": "STRI65"}
#: Steel-ish, MPa with lengths in mm.
YOUNG, POISSON = 200e3, 0.3


def read_msh(path):
    """``tagged.msh`` through meshio (VTK node order): points, the U field, the cells the
    other files carry (volume cells, or the surface cells of a shell)."""
    with contextlib.redirect_stdout(io.StringIO()):  # meshio prints a blank line here
        m = meshio.read(path)
    cells = [(c.type, c.data) for c in m.cells if c.type in VOLUME_TYPES]
    if not cells:
        cells = [(c.type, c.data) for c in m.cells if c.type in SURFACE_TYPES]
    return m.points.astype(np.float64), np.asarray(m.point_data["U"], dtype=np.float64), cells


def _used(points, cells):
    """Drop nodes no kept cell uses (gmsh keeps the nodes of curves and points too)."""
    used = np.unique(np.concatenate([c.ravel() for _, c in cells]))
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return used, [(t, remap[c]) for t, c in cells]


def write_vtu(path, points, cells):
    """Deformed points and cells only (zlib-compressed)."""
    used, cells = _used(points, cells)
    meshio.write(path, meshio.Mesh(points[used], cells), compression="zlib")


def abaqus_mesh_lines(points, cells):
    """*NODE and *ELEMENT lines of a deck (1-based labels), vectorised formatting."""
    lines = ["*NODE"]
    ids = np.arange(1, len(points) + 1)
    lines += [f"{i}, {x:.10g}, {y:.10g}, {z:.10g}" for i, (x, y, z) in zip(ids, points.tolist())]
    label = 0
    for cell_type, conn in cells:
        lines.append(f"*ELEMENT, TYPE={ABAQUS[cell_type]}, ELSET=EALL")
        rows = np.column_stack([np.arange(label + 1, label + len(conn) + 1), conn + 1])
        # Abaqus allows 16 entries on a data line; C3D20 rows continue on the next line.
        for row in rows.tolist():
            text = ", ".join(map(str, row))
            if len(row) > 16:
                text = ", ".join(map(str, row[:16])) + ",\n" + ", ".join(map(str, row[16:]))
            lines.append(text)
        label += len(conn)
    return lines


def write_inp(path, points, cells, *, heading):
    """An Abaqus deck of the mesh only."""
    used, cells = _used(points, cells)
    lines = ["*HEADING", heading] + abaqus_mesh_lines(points[used], cells)
    Path(path).write_text("\n".join(lines) + "\n")


def write_exodus(path, points, u, cells):
    """Exodus II through meshio: undeformed nodes with the point field U."""
    used, cells = _used(points, cells)
    meshio.write(path, meshio.Mesh(points[used], cells, point_data={"U": u[used]}),
                 file_format="exodus")


def _frd_max_displacement(path):
    """Largest |DISP| of a .frd, read by meshcad's own reader (the way a run reads it)."""
    from meshcad_vtk.io import read_fe

    mesh = read_fe(path)
    return float(np.linalg.norm(mesh.points - mesh.reference_points, axis=1).max())


def run_calculix(folder, points, cells, *, target_fraction=0.01, timeout=300):
    """Write ``ccx.inp``, solve it with ``ccx``, keep ``ccx.frd`` (date lines dropped).

    Returns
    -------
    dict or None
        What was solved (load, clamp, largest displacement); None when ``ccx`` is not on
        PATH or the part is a shell.
    """
    ccx = shutil.which("ccx")
    if ccx is None or cells[0][0] not in VOLUME_TYPES:
        return None
    used, cells = _used(points, cells)
    pts = points[used]
    lo, hi = pts.min(0), pts.max(0)
    axis = int(np.argmax(hi - lo))
    span = float(hi[axis] - lo[axis])
    diag = float(np.linalg.norm(hi - lo))
    clamp = np.flatnonzero(pts[:, axis] <= lo[axis] + 0.05 * span) + 1
    load = np.flatnonzero(pts[:, axis] >= hi[axis] - 0.05 * span) + 1
    direction = (axis + 2) % 3  # bend it: push the free end across the long axis
    mesh_lines = abaqus_mesh_lines(pts, cells)

    def deck(force):
        per_node = force / len(load)
        return "\n".join(
            ["*HEADING", "meshcad corpus: linear elastic, mm N MPa"] + mesh_lines
            + ["*NSET, NSET=CLAMP"] + [", ".join(map(str, clamp[i:i + 16]))
                                       for i in range(0, len(clamp), 16)]
            + ["*MATERIAL, NAME=STEEL", "*ELASTIC", f"{YOUNG:g}, {POISSON:g}",
               "*SOLID SECTION, ELSET=EALL, MATERIAL=STEEL", "*STEP", "*STATIC",
               "*BOUNDARY", "CLAMP, 1, 3, 0.0", "*CLOAD"]
            + [f"{n}, {direction + 1}, {per_node:.6g}" for n in load]
            + ["*NODE FILE", "U", "*END STEP", ""])

    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, OMP_NUM_THREADS="1", CCX_NPROC_EQUATION_SOLVER="1")

        def solve(force):
            Path(tmp, "job.inp").write_text(deck(force))
            proc = subprocess.run([ccx, "-i", "job"], cwd=tmp, capture_output=True,
                                  text=True, env=env, timeout=timeout)
            frd = Path(tmp, "job.frd")
            if proc.returncode != 0 or not frd.exists():
                raise RuntimeError(f"ccx failed ({proc.returncode}): {proc.stdout[-500:]}")
            return frd

        # Linear: a unit load fixes the load that gives the target displacement.
        unit = _frd_max_displacement(solve(1.0))
        if not unit > 0:
            raise RuntimeError("ccx: zero displacement under the unit load")
        force = float(f"{target_fraction * diag / unit:.4g}")
        frd = solve(force)
        umax = _frd_max_displacement(frd)
        text = frd.read_text()
    Path(folder, "ccx.inp").write_text(deck(force))
    # Drop the run-date/time lines so that reruns give the same bytes.
    keep = [ln for ln in text.splitlines(keepends=True)
            if not ln.lstrip().startswith(("1UDATE", "1UTIME"))]
    Path(folder, "ccx.frd").write_text("".join(keep))
    return dict(solver="CalculiX ccx", force=force, direction=direction, axis=axis,
                clamped_nodes=int(len(clamp)), loaded_nodes=int(len(load)),
                max_displacement=umax)
