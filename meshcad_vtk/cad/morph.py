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

import json
import os
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..core.morph import fit_grid_surface, fit_param_curve, rigid_motion
from ..errors import InputError, KernelError, MeshcadError, MeshcadWarning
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


def morph_shape(shape, displacement, *, tolerance, names=None, bodies=None, frozen=()):
    """The shape with every face, edge and vertex moved by ``displacement``.

    Parameters
    ----------
    shape : TopoDS_Shape
    displacement : callable
        (m, 3) undeformed points -> (m, 3) displacements; with ``bodies``, (points,
        body of each point) -> displacements.
    tolerance : float
        Fit tolerance of the surfaces and curves against the displaced samples.
    names : list of str, optional
        Face names in the order of the shape's face map.
    bodies : (faces,) int, optional
        Each face's body (:func:`face_bodies`); an edge or vertex takes its first face's.
    frozen : collection of int
        Bodies left as they are (no mesh covers them): kind ``unchanged``.

    Returns
    -------
    Morphed
    """
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Copy
    from OCP.BRepLib import BRepLib
    from OCP.gp import gp_Pnt
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD, TopAbs_REVERSED, TopAbs_VERTEX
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
    if bodies is None:
        face_body = np.zeros(len(faces), np.int64)
    else:
        face_body = np.asarray(bodies, np.int64)
    edge_body = face_body[_first_face(new, faces, edges, TopAbs_EDGE)]
    vert_body = face_body[_first_face(new, faces, verts, TopAbs_VERTEX)]
    frozen = set(frozen)
    still = {"face": np.isin(face_body, list(frozen)), "edge": np.isin(edge_body, list(frozen)),
             "vertex": np.isin(vert_body, list(frozen))}

    # 1. Every sample from the undeformed copy, every displacement in one call.
    grids = [face_grid(f) for f in faces]
    curves = [None if BRep_Tool.Degenerated_s(e) else _edge_samples(e) for e in edges]
    vpts = np.array([[p.X(), p.Y(), p.Z()] for p in (BRep_Tool.Pnt_s(v) for v in verts)])
    # Only the samples on the trimmed faces: the fit ignores the rest of each (u, v) box.
    chunks = ([g[2].reshape(-1, 3)[g[5].ravel()] for g in grids] + [c[1] for c in curves if c]
              + [vpts])
    sizes = np.cumsum([0] + [len(c) for c in chunks])
    allp = np.concatenate(chunks)
    if bodies is None:
        moved = allp + displacement(allp)
    else:
        # One body per chunk (faces, then the edges sampled), then one per vertex.
        chunk_body = np.concatenate([face_body, edge_body[[c is not None for c in curves]]])
        label = np.concatenate([np.repeat(chunk_body, np.diff(sizes)[:-1]), vert_body])
        moved = allp + displacement(allp, label)
    parts = [moved[a:b] for a, b in zip(sizes[:-1], sizes[1:])]

    # 2. The fits; a face (edge) whose samples move rigidly, within the tolerance, keeps
    # its own surface (curve) moved by that motion: a plane stays a plane.
    surfaces = []
    for i, (u, v, pts, domain, periodic, inside) in enumerate(grids):
        rec = MorphedFace(index=i, name=names[i] if i < len(names) else f"face_{i + 1}")
        out.faces.append(rec)
        if still["face"][i]:
            rec.kind, rec.reason = "unchanged", "no mesh covers its body: copied unchanged"
            surfaces.append(None)
            continue
        on = inside.ravel()
        rot, shift, residual = rigid_motion(pts.reshape(-1, 3)[on], parts[i])
        if residual <= tolerance:
            surf0 = BRep_Tool.Surface_s(faces[i])  # with the face's location applied
            surfaces.append(surf0.Transformed(_trsf(rot, shift)))
            rec.kind, rec.sample_deviation = "analytic_moved", residual
            continue
        grid = pts.reshape(-1, 3).copy()  # off the face: unused by the fit
        grid[on] = parts[i]
        try:
            surf, dev = fit_grid_surface(u, v, grid.reshape(pts.shape), domain=domain,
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
    for j, (e, c) in enumerate(zip(edges, curves)):
        if c is None:
            new_curves.append(None)
            continue
        if still["edge"][j]:
            new_curves.append(None)
            k += 1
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
    for vtx, p, keep in zip(verts, new_vpts, still["vertex"]):
        if not keep:
            b.UpdateVertex(vtx, gp_Pnt(*map(float, p)), tol)
    BRepLib.SameParameter_s(new, tol, True)
    BRepLib.UpdateTolerances_s(new, False)
    out.occ_faces = faces
    return out


def _first_face(shape, faces, items, kind):
    """Index in ``faces`` of the first face each edge or vertex of ``items`` bounds (0
    for a free one)."""
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape, TopTools_IndexedMapOfShape

    fmap = TopTools_IndexedMapOfShape()
    for f in faces:
        fmap.Add(f)
    anc = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, kind, TopAbs_FACE, anc)
    out = np.zeros(len(items), np.int64)
    for j, it in enumerate(items):
        k = anc.FindIndex(it)
        if k:
            lst = anc.FindFromIndex(k)
            if lst.Size():
                out[j] = max(fmap.FindIndex(lst.First()) - 1, 0)
    return out


def face_bodies(shape, faces):
    """Each face's solid (index in the shape's solid map), and the number of solids; one
    body (0) for a shape with no solid."""
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SOLID
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape, TopTools_IndexedMapOfShape

    smap = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_SOLID, smap)
    if smap.Extent() < 2:
        return np.zeros(len(faces), np.int64), 1
    anc = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_FACE, TopAbs_SOLID, anc)
    out = np.zeros(len(faces), np.int64)
    for j, f in enumerate(faces):
        k = anc.FindIndex(f)
        if k and anc.FindFromIndex(k).Size():
            out[j] = smap.FindIndex(anc.FindFromIndex(k).First()) - 1
    return out, smap.Extent()


def _trsf(rot, shift):
    """A gp_Trsf of the rigid motion x -> rot x + shift."""
    from OCP.gp import gp_Trsf

    t = gp_Trsf()
    r = np.asarray(rot, float)
    d = np.asarray(shift, float)
    t.SetValues(*r[0], d[0], *r[1], d[1], *r[2], d[2])
    return t


def split_long(points, triangles, owner, limit, uv=None):
    """Triangles halved at their longest edge until no corner is farther than ``limit``
    from its centroid: the same surface (each half lies in its parent's plane), in
    pieces a nearest-centroid search can rank. Halving the longest edge keeps a long
    thin strip (a cylinder's length) to about length / limit pieces."""
    pts = [np.asarray(points, float)]
    params = [np.zeros((len(pts[0]), 2)) if uv is None else np.asarray(uv, float)]
    tris = np.asarray(triangles, np.int64)
    own = np.asarray(owner)
    n = len(pts[0])
    for _ in range(60):  # each round halves the long ones; 2^60 covers any ratio
        corners = np.concatenate(pts)[tris]
        radius = np.linalg.norm(corners - corners.mean(1, keepdims=True), axis=2).max(1)
        big = radius > limit
        if not big.any():
            break
        t, c = tris[big], corners[big]
        # Roll each big triangle so that its longest edge is (0, 1).
        lengths = np.linalg.norm(c - np.roll(c, -1, axis=1), axis=2)  # edges 01, 12, 20
        k = lengths.argmax(1)
        order = (np.arange(3)[None, :] + k[:, None]) % 3
        t = np.take_along_axis(t, order, 1)
        c = np.take_along_axis(c, order[..., None], 1)
        mid = n + np.arange(len(t))
        n += len(t)
        pts.append((c[:, 0] + c[:, 1]) / 2)
        q = np.concatenate(params)[t[:, :2]]  # a face's triangles do not cross its seam
        params.append(q.mean(axis=1))
        kids = np.concatenate([np.column_stack([t[:, 0], mid, t[:, 2]]),
                               np.column_stack([mid, t[:, 1], t[:, 2]])])
        tris = np.concatenate([tris[~big], kids])
        own = np.concatenate([own[~big], np.tile(own[big], 2)])
    out = (np.concatenate(pts), tris, own)
    return out + (np.concatenate(params),) if uv is not None else out


def face_triangles(shape, faces, *, deflection, uv=False):
    """One triangle mesh of ``faces`` (of ``shape``): points (p, 3), triangles (t, 3) and
    each triangle's face index, for distances to the CAD; with ``uv`` also each point's
    surface parameters (p, 2)."""
    from .step import triangulate_face

    pts, tris, owner, params, base = [], [], [], [], 0
    for i, f in enumerate(faces):
        got = triangulate_face(f, deflection=deflection, uv=uv)
        p, t = got[0], got[1]
        pts.append(p)
        tris.append(t + base)
        owner.append(np.full(len(t), i))
        if uv:
            params.append(got[2])
        base += len(p)
    out = (np.concatenate(pts), np.concatenate(tris), np.concatenate(owner))
    return out + (np.concatenate(params),) if uv else out


# --------------------------------------------------------------------------------------
# The whole job on a read mesh: the match check, the morph, the figures
# --------------------------------------------------------------------------------------

#: Mesh nodes must lie on the CAD's faces within this fraction of the mesh's diagonal
#: (what meshers leave is round-off; the CAD's own triangulation, at a fifth of it,
#: adds its chordal error): else the mesh is not this CAD's, or is offset or scaled.
MATCH = 1e-3
#: Scale factors tried when the mesh does not match: cm, inch and m against mm, both ways.
UNIT_FACTORS = {10.0: ("cm", "mm"), 25.4: ("in", "mm"), 1000.0: ("m", "mm"),
                0.1: ("mm", "cm"), 1 / 25.4: ("mm", "in"), 0.001: ("mm", "m")}
#: Volume cells the displacement is interpolated in.
VOLUME_TYPES = ("tetra", "tetra10", "hexahedron", "hexahedron20", "hexahedron27",
                "wedge", "wedge15")
#: Shell cells, for a mesh with no volume cells (core.field.ShellField).
SURFACE_TYPES = ("triangle", "triangle6", "triangle7", "quad", "quad8", "quad9")


@dataclass
class Morph:
    """The result of :func:`morph_mesh`: the CAD's shape moved by the FE displacement,
    with per-face figures (``morphed.faces``: :class:`MorphedFace`; ``deviations``: each
    face's deformed FE nodes against the morphed face) and the morphed faces as
    triangles (``tessellation``: points, triangles, each triangle's face index, and each
    point's distance to the deformed FE boundary)."""

    cad: str
    mesh: object  # core FEMesh
    morphed: Morphed
    tolerance: float
    match_distance: float
    deviations: dict  # face index -> {"max_dist", "mrms", "nodes"}
    valid: bool = False
    problems: tuple = ()
    volume: float | None = None
    mesh_volume: float | None = None
    step: dict | None = None
    units: str = "mm"
    timings: dict | None = None
    tessellation: tuple | None = None
    bodies: int = 1
    unchanged: tuple = ()  # bodies (1-based) no mesh covers, copied as they are

    @property
    def failed(self):
        return [f for f in self.morphed.faces if f.status == "failed"]

    @property
    def names(self):
        """(TopoDS_Face, name) of every named face, for the STEP file."""
        return [(f, r.name) for f, r in zip(self.morphed.occ_faces, self.morphed.faces)
                if r.name]

    def report(self):
        from .._version import __version__

        faces = []
        for f in self.morphed.faces:
            d = self.deviations.get(f.index, {})
            faces.append({"id": f.index + 1, "name": f.name, "kind": f.kind,
                          "control_net": list(f.control_net),
                          "sample_deviation": f.sample_deviation,
                          "max_dist": d.get("max_dist"), "mrms": d.get("mrms"),
                          "nodes": d.get("nodes", 0), "status": f.status, "reason": f.reason})
        src = getattr(self.mesh, "source", "") or ""
        return {"tool": "meshcad", "version": __version__, "command": "morph",
                "cad": os.path.basename(self.cad),
                "input": os.path.basename(src),
                "displacement": self.mesh.displacement, "scale": self.mesh.scale,
                "units": self.units, "tolerance": self.tolerance,
                "model": {"valid": self.valid, "faces": len(self.morphed.faces),
                          "problems": list(self.problems), "volume": self.volume,
                          "mesh_volume": self.mesh_volume,
                          "match_distance": self.match_distance,
                          "bodies": self.bodies, "bodies_unchanged": list(self.unchanged),
                          "max_edge_deviation": self.morphed.max_edge_deviation,
                          "max_edge_tolerance": self.step["max_edge_tolerance"] if self.step else None},
                "timings": {k: round(v, 4) for k, v in (self.timings or {}).items()},
                "faces": faces}

    def write_step(self, path, *, schema="ap214", units="mm"):
        """Write the morphed shape as STEP with the CAD's face names (atomically)."""
        from .step import write_step

        self.step = write_step(self.morphed.shape, path, names=self.names, schema=schema,
                               units=units, source=self.cad)
        self.units = units
        return self.step

    def face_blocks(self):
        """Per CAD face: (name ``face_<id>``, points, triangles, point arrays
        ``deviation`` (to the deformed FE boundary) and ``face_id``, MorphedFace), the
        morphed face's triangles."""
        mp, mt, mo, dev = self.tessellation
        out = []
        for rec in self.morphed.faces:
            tris = mt[mo == rec.index]
            used = np.unique(tris)
            remap = np.full(len(mp), -1, dtype=np.int64)
            remap[used] = np.arange(len(used))
            out.append((f"face_{rec.index + 1}", mp[used], remap[tris],
                        {"deviation": dev[used],
                         "face_id": np.full(len(used), rec.index + 1, dtype=np.int64)}, rec))
        return out

    def write_report(self, path):
        from .._files import atomic_write_text, json_default

        atomic_write_text(path, json.dumps(self.report(), indent=2, default=json_default))


def _closed_volume(points, triangles):
    p = points[triangles]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


_CAD_CACHE = {}


def _read_cad(cad):
    """The CAD's shape, its faces in morph order and their names, read once per file
    version (a time series morphs the same CAD at every step)."""
    from .step import read_cad_faces

    path = os.fspath(cad)
    try:
        key = (os.path.realpath(path), os.path.getmtime(path), os.path.getsize(path))
    except OSError:
        raise InputError(f"{path}: the CAD file cannot be read (no such file?).") from None
    if key not in _CAD_CACHE:
        shape, named = read_cad_faces(path)
        cad_faces = faces_of(shape)
        names = [next((n for n, g in named if g.IsSame(f)), "") for f in cad_faces]
        _CAD_CACHE.clear()
        _CAD_CACHE[key] = (shape, cad_faces, names)
    return _CAD_CACHE[key]


def morph_mesh(cad, mesh, *, tolerance=None, progress=None, read_time=0.0):
    """Move a CAD model's own faces by the displacement of a read FE mesh.

    Parameters
    ----------
    cad : str or path-like
        The CAD the mesh was made from (STEP).
    mesh : FEMesh
        With ``reference_points`` (undeformed) and ``points`` (deformed).
    tolerance : float, optional
        Fit tolerance against the displaced CAD samples; default 1e-5 of the CAD's
        diagonal.
    progress : callable(fraction, message), optional

    Returns
    -------
    Morph

    Raises
    ------
    InputError
        No displacement, no volume cells, or a mesh that does not lie on the CAD.
    """
    from ..core.field import DisplacementField, ShellField
    from ..core.topology.boundary import boundary_surface
    from ..core.topology.geometry import TriangleMesh
    from ..core.topology.mesh import FEMesh
    from .brep import check_problems, shape_volume

    t0 = time.perf_counter()
    progress = progress or (lambda f, m="": None)
    where = mesh.source or "the mesh"
    if mesh.reference_points is None:
        raise InputError(
            f"{where}: holds no displacement field, only coordinates; a morph moves the CAD "
            "by the displacement from the undeformed mesh. For a deformed mesh alone use "
            "meshcad reconstruct.")
    cells = {t: c for t, c in mesh.cells.items() if t in VOLUME_TYPES}
    shell = not cells
    if shell:  # a shell mesh: the field on its surface elements
        cells = {t: c for t, c in mesh.cells.items() if t in SURFACE_TYPES}
        if not cells:
            raise InputError(f"{where}: has neither volume cells ({', '.join(VOLUME_TYPES)}) "
                             f"nor shell cells ({', '.join(SURFACE_TYPES)}) to interpolate "
                             "the displacement in.")
    shape, cad_faces, names = _read_cad(cad)
    timings = {"read": read_time + time.perf_counter() - t0}
    progress(0.1, "match")

    # The match: undeformed boundary nodes onto the CAD's faces.
    t1 = time.perf_counter()
    ref = FEMesh(points=mesh.reference_points, cells=cells)
    bnd = boundary_surface(ref)
    diag = float(np.linalg.norm(np.ptp(bnd.points, axis=0)))
    cp, ct, owner, cuv = face_triangles(shape, cad_faces, deflection=MATCH * diag / 5, uv=True)
    # BRepMesh's long strips (a plane, a cylinder's length) made no longer than the mesh's
    # edges, so the closest-point search settles each node among its nearest candidates.
    edge = np.linalg.norm(bnd.points[bnd.triangles] - bnd.points[np.roll(bnd.triangles, 1, 1)],
                          axis=2)
    # The coverage check takes BRepMesh's own nodes (points of the CAD); the split adds
    # chord midpoints, for the closest-point search only.
    cad_nodes = cp
    cp, ct, owner, cuv = split_long(cp, ct, owner, float(np.median(edge)), cuv)
    cad_diag = float(np.linalg.norm(np.ptp(cp, axis=0)))
    allowed = MATCH * diag
    fe = TriangleMesh(bnd.points, bnd.triangles)
    longest = edge.max(axis=1)  # each FE boundary triangle's longest edge
    body_of_face, n_bodies = face_bodies(shape, cad_faces)
    point_body = np.zeros(len(cp), np.int64)
    point_body[ct] = body_of_face[owner][:, None]
    point_body = point_body[:len(cad_nodes)]  # split_long appends, so the nodes come first
    per_body = np.maximum(np.bincount(point_body, minlength=n_bodies), 1)

    def coverage(f):
        """Per CAD body, the share of its points near the mesh's boundary: within half the
        longest edge of the facet nearest to it (a chord's sagitta is at most half the
        chord, for any arc up to a half circle). A coarse mesh of a body covers all of
        it; a body no mesh covers, next to none of it."""
        d, _, t, _ = fe.closest(cad_nodes * f)
        near = d <= 0.5 * longest[t] + allowed
        return np.bincount(point_body, weights=near, minlength=n_bodies) / per_body

    def matches(share):
        """Every body covered (share 1) or left out (less than half of it near the mesh:
        most of it is not meshed), and at least one covered."""
        return bool(np.all((share == 1.0) | (share < 0.5)) and np.any(share == 1.0))

    def fits_at(f):
        """The nodes lie on the CAD (scaled by f), and the CAD on the mesh."""
        return (TriangleMesh(cp * f, ct).closest(bnd.points)[0].max() <= allowed
                and matches(coverage(f)))

    dist, _, tri, bary = TriangleMesh(cp, ct).closest(bnd.points)
    # Each node's (u, v) on its CAD face: the seed of its projection onto the morphed
    # face, which keeps the CAD face's parameters.
    node_uv = np.einsum("nk,nkj->nj", bary, cuv[ct[tri]])
    far = float(dist.max())
    share = coverage(1.0)
    if far > allowed or not matches(share):
        factors = [f for f in UNIT_FACTORS if fits_at(f)]
        if factors:
            f = factors[0]
            a, b = UNIT_FACTORS[f]
            raise InputError(
                f"{cad}: the mesh fits the CAD only after scaling the CAD by {f:g}: CAD "
                f"coordinates in {a} and the mesh's in {b}? Rescale one of them.")
        if far > allowed:
            raise InputError(
                f"{cad}: mesh nodes lie up to {far:.3g} from the CAD faces (allowed "
                f"{allowed:.3g}, {MATCH:g} of the mesh's diagonal): not the mesh of this "
                "CAD, or moved from it.")
        part = [k + 1 for k in np.flatnonzero((share < 1.0) & (share >= 0.5))]
        raise InputError(
            f"{cad}: the mesh covers only part of "
            + (f"body {', '.join(map(str, part))} of the CAD" if part and n_bodies > 1
               else "the CAD")
            + " (some of its points lie farther from the mesh than its facets can explain): "
            "a mesh of part of this CAD, or of another part.")
    frozen = [k for k in range(n_bodies) if share[k] < 1.0]
    for k in frozen:
        warnings.warn(f"{cad}: no mesh covers body {k + 1} of {n_bodies}; it is copied "
                      "unchanged.", MeshcadWarning, stacklevel=2)
    node_face = owner[tri]
    timings["match"] = time.perf_counter() - t1
    t_field = time.perf_counter()
    # The field, once the mesh is known to be this CAD's: per body where there are several.
    values = mesh.points - mesh.reference_points
    if shell:
        field = ShellField(mesh.reference_points, cells, values)
    elif n_bodies > 1:
        field = _body_fields(mesh.reference_points, cells, values, bnd.node_index,
                             body_of_face[owner[tri]], n_bodies, frozen)
    else:
        field = DisplacementField(mesh.reference_points, cells, values)
    timings["field"] = time.perf_counter() - t_field
    progress(0.2, "morph")

    t2 = time.perf_counter()
    tol = tolerance if tolerance is not None else 1e-5 * cad_diag
    morphed = morph_shape(shape, field, tolerance=tol, names=names,
                          bodies=body_of_face if n_bodies > 1 else None, frozen=frozen)
    timings["morph"] = time.perf_counter() - t2
    progress(0.7, "check")

    # Figures: each face against its deformed FE nodes, projected onto its surface (one
    # side), each point of the morphed faces' triangles against the deformed FE boundary
    # (the other); validity and volume. (A triangulation would not do for the first:
    # BRepMesh leaves chords of 0.05 mm on a fitted fillet at any deflection asked.)
    t3 = time.perf_counter()
    problems = tuple(check_problems(morphed.shape))
    mp, mt, mo = face_triangles(morphed.shape, morphed.occ_faces, deflection=MATCH * diag)
    moved = mesh.points[bnd.node_index]
    deviations = {}
    for i, face in enumerate(morphed.occ_faces):  # loop over faces
        sel = np.flatnonzero(node_face == i)
        if not len(sel) or morphed.faces[i].status == "failed":
            continue
        d = surface_distances(face, moved[sel], seeds=node_uv[sel])
        deviations[i] = {"max_dist": float(d.max()), "mrms": float(np.sqrt(np.mean(d * d))),
                         "nodes": int(len(sel))}
    surface_dev = TriangleMesh(moved, bnd.triangles).closest(mp)[0]
    volume = None if shell else shape_volume(morphed.shape)
    mesh_vol = None if shell else _closed_volume(moved, bnd.triangles)
    timings["check"] = time.perf_counter() - t3
    progress(1.0, "done")
    return Morph(cad=os.fspath(cad), mesh=mesh, morphed=morphed, tolerance=tol,
                 match_distance=far, deviations=deviations, valid=not problems,
                 problems=problems, volume=volume, mesh_volume=mesh_vol, timings=timings,
                 tessellation=(mp, mt, mo, surface_dev), bodies=n_bodies,
                 unchanged=tuple(k + 1 for k in frozen))


def surface_distances(face, points, *, seeds=None):
    """Distance from each point to the face's surface (its orthogonal projection,
    ``ShapeAnalysis_Surface``: Newton from ``seeds`` (m, 2), the points' likely (u, v),
    else from a cached grid; OCCT has no vectorised call, so one call per point)."""
    from OCP.BRep import BRep_Tool
    from OCP.gp import gp_Pnt, gp_Pnt2d
    from OCP.ShapeAnalysis import ShapeAnalysis_Surface

    sas = ShapeAnalysis_Surface(BRep_Tool.Surface_s(face))
    out = np.empty(len(points))
    pts = np.asarray(points, float)
    for j, p in enumerate(pts):
        q = gp_Pnt(*map(float, p))
        if seeds is None:
            sas.ValueOfUV(q, 1e-9)
        else:
            sas.NextValueOfUV(gp_Pnt2d(float(seeds[j, 0]), float(seeds[j, 1])), q, 1e-9, -1.0)
        out[j] = sas.Gap()
    return out


def _body_fields(points, cells, values, boundary_nodes, node_body, n_bodies, frozen):
    """A displacement (points, body) -> (m, 3) that interpolates each body's points in the
    mesh regions (connected sets of cells) whose boundary nodes lie on that body: two
    bodies meshed apart, touching or not, each take only their own elements' field.
    Frozen bodies get zero."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from ..core.field import DisplacementField

    rows, cols = [], []
    for conn in cells.values():
        conn = np.asarray(conn, np.int64)
        rows.append(np.repeat(conn[:, 0], conn.shape[1]))
        cols.append(conn.ravel())
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r)), (r, c)), shape=(len(points), len(points)))
    _, node_comp = connected_components(graph, directed=False)
    comp_of = node_comp[boundary_nodes]
    fields = {}
    for k in range(n_bodies):
        if k in frozen:
            continue
        comps = np.unique(comp_of[node_body == k])
        sub = {t: conn[np.isin(node_comp[np.asarray(conn)[:, 0]], comps)]
               for t, conn in cells.items()}
        fields[k] = DisplacementField(points, {t: v for t, v in sub.items() if len(v)}, values)

    def displacement(x, body):
        out = np.zeros((len(x), 3))
        for k, f in fields.items():
            sel = np.flatnonzero(body == k)
            if len(sel):
                out[sel] = f(x[sel])
        return out

    return displacement


def shape_to_text(shape):
    """The shape in OCCT's BREP text format (to carry it in a VTK field array)."""
    import tempfile

    from OCP.BRepTools import BRepTools

    with tempfile.TemporaryDirectory(prefix="meshcad-") as folder:
        tmp = os.path.join(folder, "shape.brep")
        if not BRepTools.Write_s(shape, tmp):
            raise KernelError("OCCT could not write the morphed shape as BREP.")
        with open(tmp, encoding="ascii") as fh:
            return fh.read()


def shape_from_text(text):
    """The inverse of :func:`shape_to_text`."""
    import tempfile

    from OCP.BRep import BRep_Builder
    from OCP.BRepTools import BRepTools
    from OCP.TopoDS import TopoDS_Shape

    with tempfile.TemporaryDirectory(prefix="meshcad-") as folder:
        tmp = os.path.join(folder, "shape.brep")
        with open(tmp, "w", encoding="ascii") as fh:
            fh.write(text)
        shape = TopoDS_Shape()
        if not BRepTools.Read_s(shape, tmp, BRep_Builder()) or shape.IsNull():
            raise KernelError("the morphed shape carried by the input is not valid BREP "
                              "text; run Morph CAD again.")
        return shape
