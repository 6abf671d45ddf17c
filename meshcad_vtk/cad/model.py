"""A fitted model (:class:`meshcad_vtk.core.model.Model`) to its B-rep and STEP file.

The two steps every caller shares: the command line's :class:`~meshcad_vtk.pipeline.Reconstruction`
and the VTK STEP writer, which rebuilds a Model from FitFaces' blocks without refitting.
"""

from __future__ import annotations

import time

from ..core.edges import plan_edges
from ..core.model import PRECISION
from ..errors import MeshcadError


def build_brep(model):
    """Trim the fitted faces by their shared edge curves and sew them into shells/solids.

    A face the kernel cannot build is marked failed in ``model.faces`` (status, reason,
    no surface) and the rest carries on; its neighbours then end on free edges (an open
    shell). Each built face gets its ``max_edge_tolerance``; ``model.timings["brep"]``
    the seconds.

    Returns
    -------
    meshcad_vtk.cad.brep.BRep
    """
    from .brep import build_brep as build

    t0 = time.perf_counter()
    ok = [f for f in model.faces if f.ok]
    if not ok:
        raise MeshcadError("no face was fitted, so there is no B-rep to build.")
    uv = {f.id: f.surface.fit_report.uv[: len(f.face.points)] for f in ok}
    periodic = {f.id: bool(f.surface.periodic[0]) for f in ok}
    plan = plan_edges([f.face for f in ok], uv, periodic, chains=model.chains,
                      surfaces={f.id: f.surface for f in ok})
    brep = build([(f.face, f.surface, uv[f.id]) for f in ok], plan,
                 precision=PRECISION * model.mesh.diagonal)
    for f in ok:
        fb = brep.faces_built.get(f.id)
        if fb is None:
            continue
        if fb.status != "ok":
            f.status, f.reason = "failed", fb.reason
            f.surface = None
        else:
            f.max_edge_tolerance = fb.max_edge_tolerance
    model.timings["brep"] = time.perf_counter() - t0
    return brep


def write_step(model, brep, path, *, schema="ap214", units="mm"):
    """Write a model's B-rep as STEP, atomically, each face named after its FE face (set
    name, else ``face_<id>``), the input file in the header; the file is read back and its
    face count checked (:func:`meshcad_vtk.cad.step.write_step`).

    Returns
    -------
    dict
        ``faces`` and ``max_edge_tolerance`` of the file as OCCT reads it back.
    """
    from .step import write_step as write

    t0 = time.perf_counter()
    names = []
    for f in model.faces:
        fb = brep.faces_built.get(f.id)
        if fb is not None and fb.shape is not None:
            names.append((fb.shape, f.name or f"face_{f.id}"))
    out = write(brep.shape, path, names=names, schema=schema, units=units,
                source=model.mesh.source or "")
    model.timings["step"] = time.perf_counter() - t0
    return out
