"""The faceted STEP users have today, as the end-to-end peer (run in a child process).

    .venv/bin/python bench/peers/faceted_step.py IN OUT.step [--tolerance REL]

The same boundary triangles meshcad sees (``meshcad_vtk.read_fe`` then
``core.boundary.boundary_surface``: the deformed, outward, linear boundary triangles),
each written as one planar face: ``BRepBuilderAPI_MakePolygon`` (closed) ->
``BRepBuilderAPI_MakeFace`` (planar), all added to one ``BRepBuilderAPI_Sewing`` (tolerance
``REL`` x the bounding-box diagonal, default 1e-6), the sewn shell closed into a solid with
``BRepBuilderAPI_MakeSolid`` when sewing gives one closed shell, and written by
``STEPControl_Writer`` (``STEPControl_AsIs``). That is what "mesh to shape" does in
FreeCAD (Part ``makeShapeFromMesh``) or a hand-written OCCT script.

Prints one JSON object on stdout: the seconds of each stage (``read``, ``faces``, ``sew``,
``solid``, ``step``), the triangle and face counts, the sewn shape's type and free edges.
The per-triangle loop builds OCCT objects one by one through OCP: that loop *is* the
peer's method (OCCT has no array call for it), not a hot path of ours.

Needs OCP (``cadquery-ocp-novtk``, ``pip install -e '.[bench]'``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
if ROOT not in sys.path:
    sys.path.append(ROOT)  # an installed meshcad_vtk wins; the checkout is the fallback

import numpy as np  # noqa: E402


def available():
    """True when OCP's modeling and STEP modules import."""
    try:
        import OCP.BRepBuilderAPI  # noqa: F401
        import OCP.STEPControl  # noqa: F401
    except ImportError:
        return False
    return True


def boundary_triangles(path):
    """The deformed boundary of an FE result: ((n, 3) points, (m, 3) triangles)."""
    from meshcad_vtk.core.topology.boundary import boundary_surface
    from meshcad_vtk.io import read_fe

    b = boundary_surface(read_fe(path))
    return b.points, b.triangles


def faceted_shape(points, triangles, *, tolerance):
    """One planar face per triangle, sewn; returns (shape, stats, seconds by stage)."""
    from OCP.BRepBuilderAPI import (BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon,
                                    BRepBuilderAPI_MakeSolid, BRepBuilderAPI_Sewing)
    from OCP.gp import gp_Pnt
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopoDS import TopoDS

    secs = {}
    t0 = time.perf_counter()
    sewing = BRepBuilderAPI_Sewing(tolerance)
    vertices = [gp_Pnt(*p) for p in points.tolist()]
    skipped = 0
    for a, b, c in triangles.tolist():  # the peer's own per-facet construction
        poly = BRepBuilderAPI_MakePolygon(vertices[a], vertices[b], vertices[c], True)
        if not poly.IsDone():
            skipped += 1
            continue
        mf = BRepBuilderAPI_MakeFace(poly.Wire(), True)
        if not mf.IsDone():
            skipped += 1
            continue
        sewing.Add(mf.Face())
    secs["faces"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sewing.Perform()
    shape = sewing.SewedShape()
    secs["sew"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    kind = "shape"
    if shape.ShapeType() == TopAbs_SHELL:
        ms = BRepBuilderAPI_MakeSolid(TopoDS.Shell_s(shape))
        if ms.IsDone():
            shape, kind = ms.Solid(), "solid"
        else:
            kind = "shell"
    secs["solid"] = time.perf_counter() - t0
    stats = {"triangles": int(len(triangles)), "faces": int(len(triangles) - skipped),
             "skipped": skipped, "free_edges": int(sewing.NbFreeEdges()),
             "multiple_edges": int(sewing.NbMultipleEdges()), "result": kind}
    return shape, stats, secs


def write_step(shape, path):
    """STEPControl_Writer, AsIs; raises RuntimeError when OCCT reports a failure."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    w = STEPControl_Writer()
    if w.Transfer(shape, STEPControl_AsIs) != IFSelect_RetDone:
        raise RuntimeError("STEPControl_Writer.Transfer failed")
    if w.Write(str(path)) != IFSelect_RetDone:
        raise RuntimeError(f"STEPControl_Writer.Write({path}) failed")


def run(path, out, *, tolerance=1e-6):
    """Read, facet, sew, write; returns the JSON-able result dict."""
    t0 = time.perf_counter()
    points, triangles = boundary_triangles(path)
    secs = {"read": time.perf_counter() - t0}
    diag = float(np.linalg.norm(points.max(0) - points.min(0)))
    shape, stats, s = faceted_shape(points, triangles, tolerance=tolerance * diag)
    secs.update(s)
    t0 = time.perf_counter()
    write_step(shape, out)
    secs["step"] = time.perf_counter() - t0
    return {"status": "ok", "timings": secs, **stats, "bytes": os.path.getsize(out)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--tolerance", type=float, default=1e-6,
                    help="sewing tolerance relative to the bbox diagonal (default 1e-6)")
    args = ap.parse_args(argv)
    try:
        res = run(args.input, args.output, tolerance=args.tolerance)
    except Exception as exc:  # reported to the harness, which goes on
        res = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    print(json.dumps(res))
    return 0 if res["status"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
