"""Morph against the exact deformation: ``python bench/morph_exact.py [--sizes 5 2.5]``.

A box with a through hole (40 x 30 x 20, hole radius 6), made in OCCT, meshed by gmsh from
its STEP (tet4 and tet10, uniform size h: h = 5 puts 8 segments round the hole), moved by
``u = (0, 0, a x^2)`` (a = 0.002: 3.2 mm of lift; it keeps volumes). Per case, against the
exactly deformed CAD (its triangulation's nodes moved by u):

- ``field``: the FE field's own interpolation error at the CAD's points (max |u_h - u|,
  the elements' shape functions), and ``recovered``: that of the field the morph uses (on
  linear elements the recovered one, :mod:`meshcad_vtk.core.field`):
  what no morph can beat;
- ``mesh``: the exact part's distance to the deformed FE boundary (its nodes are exact;
  its facets carry the chordal error);
- ``morph`` and ``reconstruct``: their STEP faces' distance to the exact part (max and
  RMS over the exact part's points), their volume error, and wall seconds.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import test_morph as tm  # noqa: E402  (the test's part, mesh and field)


def _gap_to_exact(exact_pts, step):
    """Distances from the exact part's points to a STEP file's faces: the nearest face by
    a coarse triangulation, then the true projection onto its surface (OCCT's, per point:
    a triangulation fine enough to measure 1e-5 would take gigabytes)."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from meshcad_vtk.cad.brep import shape_volume
    from meshcad_vtk.cad.morph import face_triangles, faces_of
    from meshcad_vtk.cad.step import read_step
    from meshcad_vtk.core.topology.geometry import TriangleMesh

    shape = read_step(step)
    faces = faces_of(shape)
    p, t, owner = face_triangles(shape, faces, deflection=0.05)
    coarse, _, tri, _ = TriangleMesh(p, t).closest(exact_pts)
    surfaces = [BRep_Tool.Surface_s(f) for f in faces]
    d = coarse.copy()
    for i, (x, f) in enumerate(zip(exact_pts, owner[tri])):
        proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, x)), surfaces[f])
        if proj.NbPoints():
            d[i] = min(d[i], proj.LowerDistance())
    return float(d.max()), float(np.sqrt(np.mean(d * d))), shape_volume(shape)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[5.0, 2.5])
    args = ap.parse_args()
    from meshcad_vtk.cad.morph import face_grid, faces_of
    from meshcad_vtk.cad.step import read_step
    from meshcad_vtk.core.field import DisplacementField
    from meshcad_vtk.core.topology.boundary import boundary_surface
    from meshcad_vtk.core.topology.geometry import TriangleMesh
    from meshcad_vtk.io import read_fe

    exe = [sys.executable, "-m", "meshcad_vtk.cli"]
    vol = 40 * 30 * 20 - np.pi * 36 * 20
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        cad = tm._write_cad(d / "part.step", tm._part())
        shape = read_step(cad)
        # The exact part as dense points: each face's (u, v) grid on the trimmed face,
        # moved by the exact field (a plane's own triangulation is too coarse for that).
        x0 = np.concatenate([g[2].reshape(-1, 3)[g[5].ravel()]
                             for g in map(face_grid, faces_of(shape))])
        exact_pts = x0 + tm.exact(x0)
        for h in args.sizes:
            for order, kind in ((1, "tet4"), (2, "tet10")):
                vtu = tm._mesh(cad, d / f"{kind}_{h}.vtu", order, size=h)
                mesh = read_fe(vtu)
                cells = {k: c for k, c in mesh.cells.items() if k.startswith("tetra")}
                u = mesh.points - mesh.reference_points
                raw = DisplacementField(mesh.reference_points, cells, u, recover=False)
                rec = DisplacementField(mesh.reference_points, cells, u)
                field_err = float(np.linalg.norm(raw(x0) - tm.exact(x0), axis=1).max())
                rec_err = float(np.linalg.norm(rec(x0) - tm.exact(x0), axis=1).max())
                b = boundary_surface(mesh)
                # The facets' error: the exact part's points to the deformed facets.
                mesh_err = float(TriangleMesh(mesh.points[b.node_index], b.triangles)
                                 .closest(exact_pts)[0].max())
                row = {"case": f"{kind} h={h:g}", "nodes": len(mesh.points), "field": field_err,
                       "recovered": rec_err, "mesh": mesh_err}
                for cmd in ("morph", "reconstruct"):
                    out = d / f"{kind}_{h}_{cmd}.step"
                    argv = ([*exe, "morph", str(cad), str(vtu), "-o", str(out)] if cmd == "morph"
                            else [*exe, "reconstruct", str(vtu), "-o", str(out)])
                    t0 = time.perf_counter()
                    r = subprocess.run(argv, capture_output=True, text=True,
                                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
                    sec = time.perf_counter() - t0
                    if r.returncode not in (0, 3) or not out.exists():
                        row[cmd] = (f"exit {r.returncode}", "", "", sec)
                        continue
                    mx, rms, v = _gap_to_exact(exact_pts, out)
                    row[cmd] = (mx, rms, (v - vol) / vol, sec)
                rows.append(row)
                print(row, flush=True)
    print("\n| case | nodes | field max | recovered max | mesh max | morph max | morph RMS | "
          "morph vol | morph s | reconstruct max | reconstruct RMS | reconstruct vol | "
          "reconstruct s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        cells = [r["case"], str(r["nodes"]), f"{r['field']:.2e}", f"{r['recovered']:.2e}",
                 f"{r['mesh']:.2e}"]
        for cmd in ("morph", "reconstruct"):
            mx, rms, v, sec = r[cmd]
            cells += ([f"{mx:.2e}", f"{rms:.2e}", f"{100 * v:+.3f}%", f"{sec:.1f}"]
                      if isinstance(mx, float) else [mx, "", "", f"{sec:.1f}"])
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
