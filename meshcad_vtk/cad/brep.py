"""The B-rep: shared edges, trimmed faces, shells and solids, checked by OCCT.

Input is the numpy plan of :mod:`meshcad_vtk.core.edges`: one curve per shared chain,
vertices where chains meet (and where a periodic face's seam crosses a loop), and each
face's loops as ordered pieces. Every piece becomes one ``TopoDS_Edge`` used by both
faces, so the faces are topologically connected by construction; sewing only groups them
into shells. Pcurves come from OCCT's projection (``ShapeFix_Wire::FixEdgeCurves``),
which also records how far the surface is from each edge as the edge's tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import KernelError
from .occ import ocp_classes, to_occ_curve, to_occ_surface


@dataclass
class FaceBuild:
    """One face's outcome in the B-rep: ``status`` "ok" or "failed" and why."""

    id: int
    status: str = "ok"
    reason: str = ""
    max_edge_tolerance: float = 0.0
    shape: object = None


@dataclass
class BRep:
    """The assembled model.

    Attributes
    ----------
    shape : TopoDS_Shape
        A solid, a shell, a face, or a compound of those (one per body).
    solids, shells, faces : int
    cavities : int
        Inner shells of the solids (voids), counted apart from the solids.
    valid : bool
        ``BRepCheck_Analyzer`` on the whole shape.
    problems : list of str
        What the checker flagged, per face where it can tell.
    max_edge_tolerance : float
    volume : float or None
        Sum over the solids (:func:`shape_volume`); None without a solid.
    faces_built : dict[int, FaceBuild]
    """

    shape: object
    solids: int
    shells: int
    faces: int
    valid: bool
    max_edge_tolerance: float
    volume: float | None
    problems: list = field(default_factory=list)
    faces_built: dict = field(default_factory=dict)
    free_edges: int = 0
    cavities: int = 0


def _pnt(p):
    from OCP.gp import gp_Pnt

    return gp_Pnt(float(p[0]), float(p[1]), float(p[2]))


def hash_shape(shape):
    """A hash equal for shapes that are IsSame (same TShape and location)."""
    return hash(shape)


def edge_tolerances(shape):
    """Largest tolerance over the edges of a shape (0 for none)."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    worst = 0.0
    exp = TopExp_Explorer(shape, TopAbs_EDGE)
    while exp.More():
        worst = max(worst, BRep_Tool.Tolerance_s(TopoDS.Edge_s(exp.Current())))
        exp.Next()
    return worst


#: Relative error bound of OCCT's adaptive integration. Neither of OCCT's Gauss rules is
#: right everywhere: the fixed one was 0.7% (area) and 1.6% (volume) off on a hemisphere
#: trimmed by a loop that touches its domain's sides, the adaptive one 0.6% on a tube's
#: seamed face, each while the other agreed with the surfaces sampled over the faces'
#: meshes. So a reference (those samples) picks between them.
GPROP_EPS = 1e-9
#: Below this relative difference from the reference the fixed rule is taken as it is.
GPROP_AGREE = 1e-3


def _measure(shape, kind, reference, adaptive=False):
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    rule = BRepGProp.SurfaceProperties_s if kind == "area" else BRepGProp.VolumeProperties_s
    props = GProp_GProps()
    if adaptive:
        rule(shape, props, GPROP_EPS)
        return float(props.Mass())
    rule(shape, props)
    fixed = float(props.Mass())
    if reference is None or abs(fixed - reference) <= GPROP_AGREE * abs(reference):
        return fixed
    other = _measure(shape, kind, None, adaptive=True)
    return min((fixed, other), key=lambda x: abs(x - reference))


def face_area(shape, reference=None):
    """Area of a trimmed face or a shape (OCCT's fixed Gauss rule, or its adaptive one
    where that comes closer to ``reference``: see GPROP_EPS)."""
    return _measure(shape, "area", reference)


def shape_volume(shape, reference=None, *, adaptive=False):
    """Volume of a solid, as :func:`face_area` measures areas (``adaptive``: that rule
    only)."""
    return _measure(shape, "volume", reference, adaptive)


def count(shape, kind):
    """Number of distinct sub-shapes of a kind ("FACE", "SHELL", "SOLID", "EDGE")."""
    from OCP import TopAbs
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedMapOfShape

    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, getattr(TopAbs, f"TopAbs_{kind}"), m)
    return m.Extent()


def check_problems(shape):
    """Names of the BRepCheck statuses that are not NoError, over all sub-shapes."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID, TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer

    ana = BRepCheck_Analyzer(shape)
    found = set()
    for typ in (TopAbs_VERTEX, TopAbs_EDGE, TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID):
        exp = TopExp_Explorer(shape, typ)
        while exp.More():
            r = ana.Result(exp.Current())
            if r is not None:
                for st in r.Status():
                    if st.name != "BRepCheck_NoError":
                        found.add(f"{typ.name[7:].lower()}: {st.name[10:]}")
                r.InitContextIterator()
                while r.MoreShapeInContext():
                    for st in r.StatusOnShape():
                        if st.name != "BRepCheck_NoError":
                            found.add(f"{typ.name[7:].lower()} in context: {st.name[10:]}")
                    r.NextShapeInContext()
            exp.Next()
    return sorted(found)


#: A vertex's tolerance (at least OCCT's Precision::Confusion) relative to the B-rep
#: precision (1e-7 of the diagonal): 1e-10 of the diagonal, float64 rounding (2e-16) with a
#: margin of some 1e5 operations.
VERTEX_ROUNDING = 1e-3


class _Builder:
    def __init__(self, plan, precision):
        from OCP.BRep import BRep_Builder

        self.plan = plan
        self.precision = precision
        self.bb = BRep_Builder()
        self.vertices = {}
        self.curves = {}
        self.edges = {}
        self.shift = {}

    def vertex(self, key, point):
        v = self.vertices.get(key)
        if v is None:
            from OCP.Precision import Precision
            from OCP.TopoDS import TopoDS_Vertex

            # OCCT's fixed 1e-7 is below float64's rounding on a part 1e9 across: the
            # curve's end would miss its vertex (MakeEdge: DifferentsPointAndParameter).
            v = TopoDS_Vertex()
            self.bb.MakeVertex(v, _pnt(point), max(Precision.Confusion_s(),
                                                   VERTEX_ROUNDING * self.precision))
            self.vertices[key] = v
        return v

    def chain_vertex(self, chain, t):
        key = self.plan.vertex_key(chain.key, t)
        return self.vertex(key, chain.curve.evaluate([t % 1.0 if chain.closed else t])[0])

    def edge(self, piece):
        """The shared edge of a piece, in its chain's direction."""
        from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge

        k = (piece.chain, piece.index)
        e = self.edges.get(k)
        if e is not None:
            return e
        ch = self.plan.chains[piece.chain]
        g = self.curves.get(piece.chain)
        if g is None:
            g = self.curves[piece.chain] = to_occ_curve(ch.curve)
        t0, t1 = self.plan.piece_range(piece)
        v0, v1 = self.chain_vertex(ch, t0), self.chain_vertex(ch, t1)
        mk = BRepBuilderAPI_MakeEdge(g, v0, v1, float(t0), float(t1))
        if not mk.IsDone():
            raise KernelError(f"edge of chain {piece.chain[0]}..{piece.chain[-1]} piece "
                              f"{piece.index}: BRepBuilderAPI_MakeEdge failed (error {mk.Error()}).")
        e = self.edges[k] = mk.Edge()
        # OCCT moves a periodic curve's range into the curve's first period: the pcurve
        # must use the same parameters, so keep the whole-period shift.
        from OCP.BRep import BRep_Tool

        first, _ = BRep_Tool.Range_s(e)
        self.shift[k] = float(np.round(first - t0))
        return e

    def oriented(self, piece):
        from OCP.TopoDS import TopoDS

        e = self.edge(piece)
        return TopoDS.Edge_s(e.Reversed()) if piece.reversed else e

    def wire(self, edges):
        from OCP.TopoDS import TopoDS_Wire

        w = TopoDS_Wire()
        self.bb.MakeWire(w)
        for e in edges:
            self.bb.Add(w, e)
        w.Closed(True)
        return w


#: Pcurve samples per chain segment (between two nodes) of a piece.
PCURVE_SAMPLES = 4


def _to_occ_curve2d(spline):
    """A ``Geom2d_BSplineCurve`` from a clamped scipy BSpline with 2-D coefficients."""
    from OCP.Geom2d import Geom2d_BSplineCurve
    from OCP.gp import gp_Pnt2d
    from OCP.TColgp import TColgp_Array1OfPnt2d
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    from .occ import array1, knots_and_multiplicities

    c = np.asarray(spline.c, dtype=float)
    k = int(spline.k)
    knots, mults = knots_and_multiplicities(spline.t, k, len(c), False)
    poles = TColgp_Array1OfPnt2d(1, len(c))
    for i, q in enumerate(c):
        poles.SetValue(i + 1, gp_Pnt2d(float(q[0]), float(q[1])))
    return Geom2d_BSplineCurve(poles, array1(knots.tolist(), TColStd_Array1OfReal),
                               array1([int(m) for m in mults], TColStd_Array1OfInteger), k, False)


def _piece_uv(b, piece, surface, node_uv, periodic):
    """The pcurve of a piece on one face: parameters along its chain's curve, projected.

    Starting values interpolate the face's node parameters along the chain (unwrapped in
    a periodic u); Newton projection of the curve's samples then gives the foot points,
    kept on the branch of their start. Returns (t (q,), uv (q, 2)) in the chain's
    direction.
    """
    ch = b.plan.chains[piece.chain]
    t0, t1 = b.plan.piece_range(piece)
    p = ch.params
    nuv = node_uv[np.asarray(ch.key, dtype=np.int64)]
    if periodic:
        nuv[:, 0] = np.unwrap(nuv[:, 0] * 2 * np.pi) / (2 * np.pi)
    if ch.closed:
        # One more period, for pieces that run past the chain's start (t in [s, s + 1]).
        shift = nuv[-1] - nuv[0]
        p = np.concatenate([p[:-1], p + 1.0])
        nuv = np.concatenate([nuv[:-1], nuv + shift])
    inside = np.count_nonzero((p > t0) & (p < t1))
    q = max(8, PCURVE_SAMPLES * (inside + 1) + 1)
    t = np.linspace(t0, t1, q)
    guess = np.column_stack([np.interp(t, p, nuv[:, 0]), np.interp(t, p, nuv[:, 1])])
    pts = ch.curve.evaluate(np.mod(t, 1.0) if ch.closed else t)
    u, v, _ = surface.project(pts, u0=np.mod(guess[:, 0], 1.0) if periodic else guess[:, 0],
                              v0=guess[:, 1])
    if periodic:
        u = guess[:, 0] + ((u - guess[:, 0] + 0.5) % 1.0 - 0.5)
    return t, np.column_stack([u, v])


def _signed_area(q):
    return 0.5 * float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]))


def _orientation_in_uv(face, uv, periodic):
    """+1 if the face's triangles keep their orientation in (u, v), else -1."""
    from ..core.topology.geometry import unwrap_periodic

    tuv = unwrap_periodic(uv[face.triangles], periodic)
    e1 = tuv[:, 1] - tuv[:, 0]
    e2 = tuv[:, 2] - tuv[:, 0]
    return 1 if np.sum(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) >= 0 else -1


def _seam_edge(b, gsurf, surface, u_seam, va_vertex, vb_vertex, pa, pb, va, vb):
    """The seam: isoline u = u_seam from vertex A (at v = va) to B (v = vb), with pcurves
    at u_seam + 1 (forward use) and u_seam (reversed use). ``va``, ``vb`` are where the
    two loops' pcurves meet the seam, so that the wire closes in (u, v)."""
    from OCP.BRep import BRep_Tool
    from OCP.Geom2d import Geom2d_Line
    from OCP.TopAbs import TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopoDS import TopoDS_Edge
    from OCP.gp import gp_Dir2d, gp_Pnt2d
    from OCP.TopLoc import TopLoc_Location

    va, vb = float(va), float(vb)
    iso = gsurf.UIso(float(u_seam))
    # The loop vertices sit on the shared curves, off the surface by the fit error: the
    # seam is built from parts (MakeEdge would refuse the gap) and its vertex tolerances
    # grow to cover that gap.
    e = TopoDS_Edge()
    b.bb.MakeEdge(e, iso, b.precision)
    b.bb.Add(e, va_vertex.Oriented(TopAbs_FORWARD))
    b.bb.Add(e, vb_vertex.Oriented(TopAbs_REVERSED))
    b.bb.Range(e, va, vb)
    for vert, v, p in ((va_vertex, va, pa), (vb_vertex, vb, pb)):
        q = iso.Value(v)
        gap = float(np.linalg.norm(np.array([q.X(), q.Y(), q.Z()]) - p))
        b.bb.UpdateVertex(vert, max(BRep_Tool.Tolerance_s(vert), 1.001 * gap))
    up = Geom2d_Line(gp_Pnt2d(float(u_seam) + 1.0, 0.0), gp_Dir2d(0.0, 1.0))
    lo = Geom2d_Line(gp_Pnt2d(float(u_seam), 0.0), gp_Dir2d(0.0, 1.0))
    b.bb.UpdateEdge(e, up, lo, gsurf, TopLoc_Location(), b.precision)
    return e


def _flipped(pcs):
    """A loop's pieces walked the other way."""
    return [type(p)(p.chain, p.index, not p.reversed) for p in reversed(pcs)]


def _place(b, pcs, surface, node_uv, periodic, u_start=None, centre=None):
    """Pcurves of a loop's pieces, shifted by whole periods so the loop is continuous in
    (u, v) from u_start (or centred in the seam's period): [(piece, t, uv), ...]."""
    out = []
    cur = u_start
    for pc in pcs:
        t, q = _piece_uv(b, pc, surface, node_uv, periodic)
        if periodic:
            first = q[-1, 0] if pc.reversed else q[0, 0]
            ref = cur if cur is not None else first
            q[:, 0] += np.round(ref - first)
            cur = q[0, 0] if pc.reversed else q[-1, 0]
        out.append((pc, t, q))
    if periodic and u_start is not None and out:
        # Both ends of a loop around the tube lie on the seam: snap them onto it in
        # (u, v) (the 3-D gap is within the vertex tolerance), else the wire has a 2-D gap
        # there and OCCT cannot orient the face.
        pc, _, q = out[0]
        q[-1 if pc.reversed else 0, 0] = u_start
        pc, _, q = out[-1]
        end = q[0, 0] if pc.reversed else q[-1, 0]
        q[0 if pc.reversed else -1, 0] = u_start + np.round(end - u_start)
    if periodic and centre is not None:
        mean = np.mean(np.concatenate([q[:, 0] for _, _, q in out]))
        k = np.floor(mean - centre)
        for _, _, q in out:
            q[:, 0] -= k
    return out


def _wire_parts(b, face, surface, uv, floops, gsurf):
    """The pcurves of every wire of a face, in OCCT's order (outer counter-clockwise in
    (u, v), holes clockwise; on a tube the two loops joined by the seam, both ways).

    Returns
    -------
    wire_parts : list of list
        Per wire: (piece, t, uv) items, and "seam+" / "seam-" where the seam is used.
    seam_edge : TopoDS_Edge or None
    """
    periodic = bool(surface.periodic[0])
    sense = _orientation_in_uv(face, uv, periodic)
    # The face's fitted (u, v) by Boundary point index (chains hold Boundary indices).
    node_uv = np.full((int(face.vertex_index.max()) + 1, 2), np.nan)
    node_uv[face.vertex_index] = uv

    def place(pcs, **kw):
        return _place(b, pcs, surface, node_uv, periodic, **kw)

    wire_parts = []
    wrapping = [i for i, w in enumerate(floops.wraps) if w]
    seam_edge = None
    if not (periodic and wrapping):
        for i, (pcs, lp) in enumerate(zip(floops.loops, face.loops)):
            # OCCT: the outer wire runs counter-clockwise in (u, v), holes clockwise.
            ccw = _signed_area(uv[lp]) > 0
            wire_parts.append(place(list(pcs) if ccw == (i == 0) else _flipped(pcs)))
        return wire_parts, seam_edge
    if len(wrapping) != 2:
        raise KernelError(f"{len(wrapping)} loops go around the periodic surface; "
                          "only tubes (two) are supported.")
    # After orientation (face on the left in uv) the loop running +u is the bottom.
    signed = {i: floops.wraps[i] * sense for i in wrapping}
    if sorted(signed.values()) != [-1, 1]:
        raise KernelError("the two loops around the tube run the same way.")
    bottom = next(i for i in wrapping if signed[i] == 1)
    top = next(i for i in wrapping if signed[i] == -1)

    def seq(i):
        pcs = floops.loops[i]
        # Reversed, a loop still starts at its seam vertex (where it used to end).
        return _flipped(pcs) if sense < 0 else list(pcs)

    def start_vertex(pcs):
        p = pcs[0]
        ch = b.plan.chains[p.chain]
        t0, t1 = b.plan.piece_range(p)
        t = t1 if p.reversed else t0
        return b.chain_vertex(ch, t), ch.curve.evaluate([t % 1.0 if ch.closed else t])[0]

    bot, tp = seq(bottom), seq(top)
    va, pa = start_vertex(bot)
    vb, pb = start_vertex(tp)
    placed_bot = place(bot, u_start=floops.seam)
    placed_top = place(tp, u_start=floops.seam + 1.0)

    def v_at_start(placed):
        pc, _, q = placed[0]
        return q[-1, 1] if pc.reversed else q[0, 1]

    seam_edge = _seam_edge(b, gsurf, surface, floops.seam, va, vb, pa, pb,
                           v_at_start(placed_bot), v_at_start(placed_top))
    wire_parts.append(placed_bot + ["seam+"] + placed_top + ["seam-"])
    for i in range(len(floops.loops)):
        if i not in wrapping:
            wire_parts.append(place(seq(i), centre=floops.seam))
    return wire_parts, seam_edge


def _same_parameter(b, occ_face):
    """Each edge's tolerance becomes the true distance between its 3-D curve and its
    pcurves (what the report calls edge tolerance); KernelError where OCCT cannot."""
    from OCP.BRep import BRep_Tool
    from OCP.ShapeFix import ShapeFix_Edge
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    fix_edge = ShapeFix_Edge()
    exp = TopExp_Explorer(occ_face, TopAbs_EDGE)
    while exp.More():
        fix_edge.FixSameParameter(TopoDS.Edge_s(exp.Current()), occ_face, b.precision)
        if not BRep_Tool.SameParameter_s(TopoDS.Edge_s(exp.Current())):
            raise KernelError("ShapeFix_Edge::FixSameParameter could not make an edge "
                              "same-parameter on this face.")
        exp.Next()


def _outward(face, surface, uv, occ_face):
    """The face, reversed if its surface normal runs against the mesh's triangles."""
    from OCP.TopoDS import TopoDS

    from ..core.topology.geometry import unwrap_periodic

    p, t = face.points, face.triangles
    n_mesh = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    c = unwrap_periodic(uv[t], *surface.periodic).mean(axis=1)  # evaluation folds it
    n_surf = surface.normals(c[:, 0], c[:, 1])
    if float(np.sum(np.einsum("ij,ij->i", n_surf, n_mesh))) < 0:
        return TopoDS.Face_s(occ_face.Reversed())
    return occ_face


def _natural_face(b, face, surface, uv):
    """A closed face on its surface's whole domain: a seam for each periodic direction
    (both of a torus base), and a degenerate edge at each pole where the net's end row is
    one point (a sphere base). Anything else without a border has no loop to be trimmed
    by."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace

    net = surface.control_points
    ends = [float(np.linalg.norm(net[:, j] - net[0, j], axis=1).max()) for j in (0, -1)]
    closed = all(surface.periodic) or (surface.periodic[0] and max(ends) <= b.precision)
    if not closed:
        raise KernelError("the face has no border and its surface is not closed on itself "
                          "(periodic in u and v, or in u with a pole at each end of v); "
                          "give the closed surface a face tag that splits it.")
    (u0, u1), (v0, v1) = surface.domain
    mk = BRepBuilderAPI_MakeFace(to_occ_surface(surface), u0, u1, v0, v1, b.precision)
    if not mk.IsDone():
        raise KernelError(f"BRepBuilderAPI_MakeFace on the natural bounds failed "
                          f"(error {mk.Error()}).")
    return _outward(face, surface, uv, mk.Face())


def _make_face(b, face, surface, uv, floops):
    """One trimmed face with its pcurves; raises KernelError with the reason."""
    from scipy.interpolate import make_interp_spline

    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    if not floops.loops:
        return _natural_face(b, face, surface, uv)
    gsurf = to_occ_surface(surface)
    wire_parts, seam_edge = _wire_parts(b, face, surface, uv, floops, gsurf)
    loc = TopLoc_Location()
    wires = []
    for parts in wire_parts:
        edges = []
        for item in parts:
            if item == "seam+":
                edges.append(seam_edge)
            elif item == "seam-":
                edges.append(TopoDS.Edge_s(seam_edge.Reversed()))
            else:
                pc, t, q = item
                e = b.edge(pc)
                spline = make_interp_spline(t + b.shift[(pc.chain, pc.index)], q, k=3)
                b.bb.UpdateEdge(e, _to_occ_curve2d(spline), gsurf, loc, b.precision)
                edges.append(b.oriented(pc))
        wires.append(b.wire(edges))
    mk = BRepBuilderAPI_MakeFace(gsurf, wires[0], False)
    for w in wires[1:]:
        mk.Add(w)
    if not mk.IsDone():
        raise KernelError(f"BRepBuilderAPI_MakeFace failed (error {mk.Error()}).")
    occ_face = mk.Face()
    _same_parameter(b, occ_face)
    return _outward(face, surface, uv, occ_face)


def _closed_alone(occ_face):
    """Whether a face is closed on itself: each of its edges a seam (twice in its wire)
    or degenerate, so no other face can share one."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    exp = TopExp_Explorer(occ_face, TopAbs_EDGE)
    any_edge = False
    while exp.More():
        e = TopoDS.Edge_s(exp.Current())
        exp.Next()
        any_edge = True
        if not (BRep_Tool.Degenerated_s(e) or BRep_Tool.IsClosed_s(e, occ_face)):
            return False
    return any_edge


def _own_shell(b, occ_face):
    """A closed shell of one face."""
    from OCP.TopoDS import TopoDS_Shell

    shell = TopoDS_Shell()
    b.bb.MakeShell(shell)
    b.bb.Add(shell, occ_face)
    shell.Closed(True)
    return shell


def _void_faces(items, built):
    """The built faces of the mesh's void walls: the boundary components (bodies) whose
    facets, oriented out of the material, enclose a negative volume (a cavity's wall faces
    into the void). A separately meshed part filling the void has its own outward shell."""
    from ..core.model import face_volume

    signed = {}
    for face, _, _ in items:  # loop over faces
        signed[face.body] = signed.get(face.body, 0.0) + face_volume(face)
    return [built[face.id].shape for face, _, _ in items
            if signed[face.body] < 0 and built[face.id].shape is not None]


def _nest_cavities(b, solids, void_faces):
    """Each solid bounded by a void wall becomes an inner shell of the smallest other solid
    that holds it: one solid with a cavity, not a solid of air beside a full one.

    Returns
    -------
    solids : list of TopoDS_Solid
    cavities : int
    """
    if not void_faces or len(solids) < 2:
        return solids, 0
    from OCP.BRepClass3d import BRepClass3d_SolidClassifier
    from OCP.BRepLib import BRepLib
    from OCP.TopAbs import TopAbs_FACE, TopAbs_IN, TopAbs_SHELL, TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS, TopoDS_Solid
    from OCP.BRep import BRep_Tool

    def holds_void(solid):
        exp = TopExp_Explorer(solid, TopAbs_FACE)
        while exp.More():
            if any(exp.Current().IsSame(f) for f in void_faces):
                return True
            exp.Next()
        return False

    def a_point(solid):
        exp = TopExp_Explorer(solid, TopAbs_VERTEX)
        return BRep_Tool.Pnt_s(TopoDS.Vertex_s(exp.Current()))

    voids = [i for i, s in enumerate(solids) if holds_void(s)]
    inner = {}
    for i in voids:  # loop over cavities (a few)
        p = a_point(solids[i])
        hosts = []
        for j, s in enumerate(solids):
            if j == i or j in voids:
                continue
            cls = BRepClass3d_SolidClassifier(s, p, b.precision)
            if cls.State() == TopAbs_IN:
                hosts.append(j)
        if hosts:
            # The smallest holder (a cavity inside a part inside a larger cavity).
            host = hosts[0] if len(hosts) == 1 else min(
                hosts, key=lambda j: shape_volume(solids[j]))
            inner.setdefault(host, []).append(i)
    out = []
    for j, s in enumerate(solids):
        if any(j in v for v in inner.values()):
            continue
        if j not in inner:
            out.append(s)
            continue
        solid = TopoDS_Solid()
        b.bb.MakeSolid(solid)
        for k in [j] + inner[j]:
            exp = TopExp_Explorer(solids[k], TopAbs_SHELL)
            shell = TopoDS.Shell_s(exp.Current())
            b.bb.Add(solid, shell if k == j else shell.Reversed())
        if not BRepLib.OrientClosedSolid_s(solid):
            raise KernelError("a solid with a cavity does not bound a volume (OrientClosedSolid).")
        out.append(solid)
    return out, sum(len(v) for v in inner.values())


def build_brep(items, plan, *, precision, progress=None):
    """Trimmed faces on shared edges, sewn into shells and solids.

    Parameters
    ----------
    items : sequence of (Face, BSplineSurface, (n, 2) uv)
        The faces to build, with their surfaces and the fitted parameters of their points.
    plan : EdgePlan
    precision : float
        Geometric precision for OCCT (a small fraction of the model size).
    progress : callable, optional
        ``progress(fraction, text)`` before each face (the faces are 0 to 0.9, sewing
        the rest).

    Returns
    -------
    BRep
    """
    ocp_classes()  # a clear KernelError when OCP is missing
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeSolid, BRepBuilderAPI_Sewing
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepLib import BRepLib
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS, TopoDS_Compound

    b = _Builder(plan, precision)
    built = {}
    faces = []
    for k, (face, surface, uv) in enumerate(items):
        if progress is not None:
            progress(0.9 * k / len(items), f"B-rep face {face.id}")
        fb = FaceBuild(id=face.id)
        try:
            occ_face = _make_face(b, face, surface, np.asarray(uv, dtype=float), plan.faces[face.id])
            problems = check_problems(occ_face)
            if problems:
                raise KernelError("; ".join(problems))
            fb.shape = occ_face
            fb.max_edge_tolerance = edge_tolerances(occ_face)
            faces.append(occ_face)
        except KernelError as exc:
            fb.status, fb.reason = "failed", f"B-rep: {exc}"
        except Exception as exc:  # OCCT's Standard_Failure subclasses
            fb.status, fb.reason = "failed", f"B-rep: OCCT {type(exc).__name__}: {exc}"
        built[face.id] = fb
    if not faces:
        reasons = [fb.reason for fb in built.values() if fb.reason]
        common = max(set(reasons), key=reasons.count) if reasons else "no face to build"
        raise KernelError(f"no face could be built ({len(reasons)} failed; the commonest "
                          f"reason: {common}).")
    # A face on natural bounds (a whole sphere or torus) closes on itself: a shell of its
    # own, and nothing to sew it to.
    alone = [f for f in faces if _closed_alone(f)]
    shells_in = [_own_shell(b, f) for f in alone]
    rest = [f for f in faces if not any(f.IsSame(a) for a in alone)]
    sew = BRepBuilderAPI_Sewing(precision, True, True, True, False)
    for f in rest:
        sew.Add(f)
    sewn = None
    if rest:
        sew.Perform()
        sewn = sew.SewedShape()
        if sewn.IsNull():
            raise KernelError("sewing returned no shape.")
        for fb in built.values():
            if fb.shape is not None and sew.IsModifiedSubShape(fb.shape):
                fb.shape = sew.ModifiedSubShape(fb.shape)
    out = TopoDS_Compound()
    b.bb.MakeCompound(out)
    solids = shells = 0
    volume = 0.0
    found = list(shells_in)
    if sewn is not None:
        exp = TopExp_Explorer(sewn, TopAbs_SHELL)
        while exp.More():
            found.append(TopoDS.Shell_s(exp.Current()))
            exp.Next()
    parts = []
    closed_solids = []
    for shell in found:
        closed = BRepLib.IsClosed_s(shell) if hasattr(BRepLib, "IsClosed_s") else shell.Closed()
        if closed:
            ms = BRepBuilderAPI_MakeSolid(shell)
            if not ms.IsDone():
                raise KernelError("BRepBuilderAPI_MakeSolid failed on a closed shell.")
            solid = ms.Solid()
            if not BRepLib.OrientClosedSolid_s(solid):
                raise KernelError("the closed shell does not bound a volume (OrientClosedSolid).")
            closed_solids.append(solid)
        else:
            parts.append(shell)
            shells += 1
    closed_solids, cavities = _nest_cavities(b, closed_solids, _void_faces(items, built))
    for solid in closed_solids:
        volume += shape_volume(solid)
        solids += 1
    parts = closed_solids + parts
    if not parts:  # lone faces: what sewing gave (a face, or a compound of faces)
        parts = [sewn]
    if sewn is not None and shells_in and len(found) == len(shells_in):
        parts.append(sewn)  # open faces beside the closed ones, not in any shell
    for p in parts:
        b.bb.Add(out, p)
    shape = parts[0] if len(parts) == 1 else out
    # Faces as they are in the final shape (the solid fix may rebuild some), for names.
    final = {}
    from OCP.TopAbs import TopAbs_FACE

    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        final.setdefault(hash_shape(exp.Current()), []).append(TopoDS.Face_s(exp.Current()))
        exp.Next()
    for fb in built.values():
        if fb.shape is not None:
            same = [g for g in final.get(hash_shape(fb.shape), []) if g.IsSame(fb.shape)]
            if not same:  # a hash that ignores IsSame: search
                same = [g for gs in final.values() for g in gs if g.IsSame(fb.shape)]
            fb.shape = same[0] if same else None
    valid = BRepCheck_Analyzer(shape).IsValid()
    return BRep(shape=shape, solids=solids, shells=shells, faces=count(shape, "FACE"),
                valid=bool(valid), max_edge_tolerance=edge_tolerances(shape),
                volume=volume if solids else None,
                problems=[] if valid else check_problems(shape), faces_built=built,
                free_edges=int(sew.NbFreeEdges()) if rest else 0, cavities=cavities)
