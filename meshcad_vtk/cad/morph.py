"""Morphing a CAD model by an FE displacement (issue 11): the OCCT half.

The shape is copied; every face gets ``S'(u, v) = S(u, v) + u(S(u, v))`` fitted on its
own (u, v) domain (:func:`~meshcad_vtk.core.morph.fit_grid_surface`), every edge
``C'(t) = C(t) + u(C(t))`` on its own range, every vertex ``P + u(P)``. The copy keeps
the CAD's topology and its pcurves: each pcurve is re-attached to the new surface
(``BRep_Builder.UpdateEdge``), then the surface, the curves and the points are replaced
(``UpdateFace``, ``UpdateEdge``, ``UpdateVertex``). Every sample is taken before the
first update, so nothing is read from a half-morphed shape.

Sampling calls OCCT per point (it has no vectorised evaluation): a grid per face and a
row per edge, a few thousand calls per face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.morph import fit_grid_surface, fit_param_curve, rigid_motion
from ..errors import KernelError, MeshcadError
from .occ import to_occ_curve, to_occ_surface

#: Samples per direction on a face's (u, v) box, and along an edge. A fit with at most
#: half as many controls as samples (core.morph) resolves what a cubic net of 20 can.
FACE_SAMPLES = 41
EDGE_SAMPLES = 41


@dataclass
class MorphedFace:
    """What the morph did to one face."""

    index: int
    name: str
    kind: str = "bspline"
    control_net: tuple = ()
    sample_deviation: float = 0.0  # fitted surface vs displaced samples
    status: str = "ok"
    reason: str = ""


@dataclass
class Morphed:
    shape: object
    faces: list = field(default_factory=list)  # MorphedFace, in the CAD's face order
    occ_faces: list = field(default_factory=list)  # TopoDS_Face of the morphed shape
    max_edge_deviation: float = 0.0


def _map(shape, kind):
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_VERTEX
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedMapOfShape

    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, {"face": TopAbs_FACE, "edge": TopAbs_EDGE,
                               "vertex": TopAbs_VERTEX}[kind], m)
    return [m.FindKey(i) for i in range(1, m.Extent() + 1)]


def faces_of(shape):
    """The shape's faces, each once, in the order :func:`morph_shape` keeps."""
    from OCP.TopoDS import TopoDS

    return [TopoDS.Face_s(f) for f in _map(shape, "face")]


def face_grid(face):
    """(u, v, points (nu, nv, 3), domain, periodic, inside (nu, nv)) of a face's (u, v)
    box; ``inside``: the samples on the trimmed face (or on its border)."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools

    ad = BRepAdaptor_Surface(face, True)
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    periodic = (ad.IsUPeriodic() and abs((u1 - u0) - ad.UPeriod()) < 1e-9 * ad.UPeriod(),
                ad.IsVPeriodic() and abs((v1 - v0) - ad.VPeriod()) < 1e-9 * ad.VPeriod())
    from OCP.BRepTopAdaptor import BRepTopAdaptor_FClass2d
    from OCP.gp import gp_Pnt2d
    from OCP.TopAbs import TopAbs_OUT

    u = np.linspace(u0, u1, FACE_SAMPLES)
    v = np.linspace(v0, v1, FACE_SAMPLES)
    pts = np.empty((len(u), len(v), 3))
    inside = np.ones((len(u), len(v)), bool)
    cls = BRepTopAdaptor_FClass2d(face, 1e-9)
    for i, a in enumerate(u):
        for j, b in enumerate(v):
            p = ad.Value(float(a), float(b))
            pts[i, j] = (p.X(), p.Y(), p.Z())
            inside[i, j] = cls.Perform(gp_Pnt2d(float(a), float(b))) != TopAbs_OUT
    return u, v, pts, (u0, u1, v0, v1), periodic, inside


def _edge_samples(edge):
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    ad = BRepAdaptor_Curve(edge)
    t0, t1 = ad.FirstParameter(), ad.LastParameter()
    t = np.linspace(t0, t1, EDGE_SAMPLES)
    pts = np.empty((len(t), 3))
    for i, a in enumerate(t):
        p = ad.Value(float(a))
        pts[i] = (p.X(), p.Y(), p.Z())
    periodic = ad.IsPeriodic() and abs((t1 - t0) - ad.Period()) < 1e-9 * ad.Period()
    return t, pts, (t0, t1), periodic


def morph_shape(shape, displacement, *, tolerance, names=None):
    """The shape with every face, edge and vertex moved by ``displacement``.

    Parameters
    ----------
    shape : TopoDS_Shape
    displacement : callable
        (m, 3) undeformed points -> (m, 3) displacements.
    tolerance : float
        Fit tolerance of the surfaces and curves against the displaced samples.
    names : list of str, optional
        Face names in the order of the shape's face map.

    Returns
    -------
    Morphed
    """
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Copy
    from OCP.BRepLib import BRepLib
    from OCP.gp import gp_Pnt
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    copier = BRepBuilderAPI_Copy(shape, True, False)
    if not copier.IsDone():
        raise KernelError("OCCT could not copy the CAD shape.")
    new = copier.Shape()
    faces = [TopoDS.Face_s(f) for f in _map(new, "face")]
    edges = [TopoDS.Edge_s(e) for e in _map(new, "edge")]
    verts = [TopoDS.Vertex_s(v) for v in _map(new, "vertex")]
    names = list(names or [])
    out = Morphed(shape=new)

    # 1. Every sample from the undeformed copy, every displacement in one call.
    grids = [face_grid(f) for f in faces]
    curves = [None if BRep_Tool.Degenerated_s(e) else _edge_samples(e) for e in edges]
    vpts = np.array([[p.X(), p.Y(), p.Z()] for p in (BRep_Tool.Pnt_s(v) for v in verts)])
    chunks = [g[2].reshape(-1, 3) for g in grids] + [c[1] for c in curves if c] + [vpts]
    sizes = np.cumsum([0] + [len(c) for c in chunks])
    moved = np.concatenate(chunks) + displacement(np.concatenate(chunks))
    parts = [moved[a:b] for a, b in zip(sizes[:-1], sizes[1:])]

    # 2. The fits; a face (edge) whose samples move rigidly, within the tolerance, keeps
    # its own surface (curve) moved by that motion: a plane stays a plane.
    surfaces = []
    for i, (u, v, pts, domain, periodic, inside) in enumerate(grids):
        rec = MorphedFace(index=i, name=names[i] if i < len(names) else f"face_{i + 1}")
        out.faces.append(rec)
        on = inside.ravel()
        rot, shift, residual = rigid_motion(pts.reshape(-1, 3)[on], parts[i][on])
        if residual <= tolerance:
            surf0 = BRep_Tool.Surface_s(faces[i])  # with the face's location applied
            surfaces.append(surf0.Transformed(_trsf(rot, shift)))
            rec.kind, rec.sample_deviation = "analytic_moved", residual
            continue
        try:
            surf, dev = fit_grid_surface(u, v, parts[i].reshape(pts.shape), domain=domain,
                                         tolerance=tolerance, periodic=periodic, inside=inside)
            occ = to_occ_surface(surf)
        except MeshcadError as exc:  # the face stays where it was; the check will say so
            rec.status, rec.reason = "failed", f"morph: {exc}"
            surfaces.append(None)
            continue
        rec.control_net, rec.sample_deviation = surf.shape, dev
        if dev > tolerance:
            rec.status = "tolerance_missed"
            rec.reason = (f"the morphed surface is {dev:.3g} from its displaced samples, over "
                          f"the tolerance {tolerance:.3g} at net {surf.shape[0]}x{surf.shape[1]}")
        surfaces.append(occ)
    k = len(grids)
    new_curves = []
    for e, c in zip(edges, curves):
        if c is None:
            new_curves.append(None)
            continue
        t, pts, domain, periodic = c
        rot, shift, residual = rigid_motion(pts, parts[k])
        if residual <= tolerance:
            curve0 = BRep_Tool.Curve_s(e, 0.0, 0.0)  # the edge's location applied
            new_curves.append(curve0.Transformed(_trsf(rot, shift)))
            out.max_edge_deviation = max(out.max_edge_deviation, residual)
            k += 1
            continue
        curve, dev = fit_param_curve(t, parts[k], domain=domain, tolerance=tolerance,
                                     periodic=periodic)
        out.max_edge_deviation = max(out.max_edge_deviation, dev)
        new_curves.append(to_occ_curve(curve))
        k += 1
    new_vpts = parts[k]

    # 3. The updates: pcurves onto the new surfaces (read before the face changes), then
    # the surfaces, the curves and the points.
    b = BRep_Builder()
    ident = TopLoc_Location()
    # Each edge's tolerance: what its curve and the surfaces through its pcurves may be
    # apart, at most the two fits' deviations; SameParameter widens it where needed.
    worst = max([f.sample_deviation for f in out.faces if f.status != "failed"]
                + [out.max_edge_deviation])
    tol = float(max(2.0 * worst, 1e-7))
    for f, s in zip(faces, surfaces):
        if s is None:
            continue
        old_loc = TopLoc_Location()
        old = BRep_Tool.Surface_s(f, old_loc)
        # Pcurves as stored: on a reversed face OCCT hands out a seam's two the other way.
        ff = TopoDS.Face_s(f.Oriented(TopAbs_FORWARD))
        exp = TopExp_Explorer(f, TopAbs_EDGE)
        seen = []
        while exp.More():
            e = TopoDS.Edge_s(exp.Current())
            exp.Next()
            if any(e.IsSame(x) for x in seen):
                continue
            seen.append(e)
            if BRep_Tool.IsClosed_s(e, ff):  # a seam: both pcurves, forward first
                c1 = BRep_Tool.CurveOnSurface_s(TopoDS.Edge_s(e.Oriented(TopAbs_FORWARD)), ff, 0.0, 0.0)
                c2 = BRep_Tool.CurveOnSurface_s(TopoDS.Edge_s(e.Oriented(TopAbs_REVERSED)), ff, 0.0, 0.0)
                b.UpdateEdge(e, c1, c2, s, ident, tol)
                b.UpdateEdge(e, None, None, old, old_loc, tol)  # drop the old pair
            else:
                c = BRep_Tool.CurveOnSurface_s(e, ff, 0.0, 0.0)
                if c is None:
                    raise KernelError("an edge of the CAD has no pcurve on its face; "
                                      "the morph keeps pcurves and needs them")
                b.UpdateEdge(e, c, s, ident, tol)
                b.UpdateEdge(e, None, old, old_loc, tol)  # drop the old pcurve
        b.UpdateFace(f, s, ident, tol)
    for e, c in zip(edges, new_curves):
        if c is not None:
            b.UpdateEdge(e, c, tol)
    for vtx, p in zip(verts, new_vpts):
        b.UpdateVertex(vtx, gp_Pnt(*map(float, p)), tol)
    BRepLib.SameParameter_s(new, tol, True)
    BRepLib.UpdateTolerances_s(new, False)
    out.occ_faces = faces
    return out


def _trsf(rot, shift):
    """A gp_Trsf of the rigid motion x -> rot x + shift."""
    from OCP.gp import gp_Trsf

    t = gp_Trsf()
    r = np.asarray(rot, float)
    d = np.asarray(shift, float)
    t.SetValues(*r[0], d[0], *r[1], d[1], *r[2], d[2])
    return t


def face_triangles(shape, faces, *, deflection):
    """One triangle mesh of ``faces`` (of ``shape``): points (p, 3), triangles (t, 3) and
    each triangle's face index, for distances to the CAD."""
    from .step import triangulate_face

    pts, tris, owner, base = [], [], [], 0
    for i, f in enumerate(faces):
        p, t = triangulate_face(f, deflection=deflection)
        pts.append(p)
        tris.append(t + base)
        owner.append(np.full(len(t), i))
        base += len(p)
    return np.concatenate(pts), np.concatenate(tris), np.concatenate(owner)
