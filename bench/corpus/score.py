"""Scores of a reconstruction (a STEP file) and of the FE mesh against a case's truth.

The STEP file is read back as a user's CAD system would (``read_step_faces``), checked
with OCCT (``BRepCheck_Analyzer``, closed shells, edge tolerances, GProp volumes) and
sampled (``triangulate_face``, BRepMesh). Distances are two-sided and area-weighted
(method.md "Metrics", the paper's eq. 41-43): output samples to the truth triangulation
and truth nodes to the output triangulation, RMS each way, MRMS = the larger, max = the
two-sided Hausdorff; every figure also relative to the deformed part's diagonal.

The FE mesh gets the same figures from its deformed boundary facets (quadratic facets
split into four through their mid-side nodes), so a table can say whether the output is
closer to the real part than the mesh it came from.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from meshcad_vtk.core.fitting.metrics import subtriangle_rule
from meshcad_vtk.core.topology.boundary import boundary_surface
from meshcad_vtk.core.topology.geometry import TriangleMesh, closest_point_on_triangles
from .truth import divergence_volume, read_truth

__all__ = ["Truth", "sample_triangles", "two_sided", "fe_boundary", "fe_volume",
           "mesh_figures", "step_figures", "score_step", "cad_surfaces"]


def _areas(points, triangles):
    c = points[triangles]
    return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)


def vertex_areas(points, triangles):
    """Lumped area of each vertex: a third of each adjacent triangle's area. (n,)."""
    return np.bincount(triangles.ravel(), weights=np.repeat(_areas(points, triangles) / 3, 3),
                       minlength=len(points))


def sample_triangles(points, triangles, *, n=2):
    """Area-weighted samples of a triangulation: the centroids of an n x n split of
    every triangle (equal weights within a triangle).

    Returns
    -------
    samples : (m * n^2, 3) float
    weights : (m * n^2,) float
        Areas; they sum to the triangulation's area.
    owner : (m * n^2,) int
        The triangle each sample lies on.
    """
    rule = subtriangle_rule(n)  # (q, 3) barycentric
    c = points[triangles]  # (m, 3, 3)
    samples = np.einsum("qj,mjk->mqk", rule, c).reshape(-1, 3)
    weights = np.repeat(_areas(points, triangles) / len(rule), len(rule))
    owner = np.repeat(np.arange(len(triangles)), len(rule))
    return samples, weights, owner


def _split_template(n):
    """Barycentric corners of the n^2 sub-triangles of a uniform split: (n^2, 3, 3)."""
    out = []
    for i in range(n):
        for j in range(n - i):
            a, b, c = (i, j), (i + 1, j), (i, j + 1)
            out.append([a, b, c])
            if i + j < n - 1:
                out.append([b, (i + 1, j + 1), c])
    ij = np.array(out, dtype=float) / n  # (n^2, 3, 2)
    return np.concatenate([1 - ij.sum(-1, keepdims=True), ij], axis=-1)


def even_out(points, triangles, cap, params=None):
    """Split every triangle larger than ``cap`` (centroid-to-corner radius) uniformly,
    so that closest-point queries need few candidates. The union of the flat pieces is
    the same surface, so distances do not change.

    Parameters
    ----------
    params : (n, k) float, optional
        Per-point values (a face's (u, v)) interpolated to the new points as they are.

    Returns
    -------
    points : (p, 3) float
    triangles : (t, 3) int
    parent : (t,) int
        The input triangle each output triangle lies in.
    params : (p, k) float
        Only with ``params``.
    """
    c = points[triangles]
    radius = np.linalg.norm(c - c.mean(1, keepdims=True), axis=2).max(1)
    n = np.maximum(1, np.ceil(radius / cap)).astype(int)
    keep = n == 1
    pts, tris, parent = [points], [triangles[keep]], [np.flatnonzero(keep)]
    extra = [] if params is None else [params]
    off = len(points)
    for k in np.unique(n[~keep]):
        sel = np.flatnonzero(n == k)
        bary = _split_template(int(k))  # (q, 3, 3)
        sub = np.einsum("qvj,mjk->mqvk", bary, c[sel]).reshape(-1, 3)
        pts.append(sub)
        tris.append(off + np.arange(len(sub)).reshape(-1, 3))
        parent.append(np.repeat(sel, len(bary)))
        if params is not None:
            pc = params[triangles[sel]]
            extra.append(np.einsum("qvj,mjk->mqvk", bary, pc).reshape(-1, pc.shape[-1]))
        off += len(sub)
    out = np.concatenate(pts), np.concatenate(tris), np.concatenate(parent)
    return out if params is None else out + (np.concatenate(extra),)


class Closest(TriangleMesh):
    """Exact closest points on a triangulation of uneven triangle sizes, fast.

    The k nearest triangle centroids give candidates; a query is settled when no other
    triangle can be closer, i.e. when every triangle T outside the candidates has
    |q - c_T| - r_T >= the best distance (c_T its centroid, r_T its centroid-to-corner
    radius). The queries that are not settled get every triangle whose centroid lies
    within best + r (a ball query, per class of radius r), filtered by that bound.
    (``TriangleMesh.closest`` widens its search by the largest radius for every query
    instead, which on a BRepMesh triangulation with a few huge planar triangles asks for
    almost all triangles.)

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    """

    def __init__(self, points, triangles):
        super().__init__(points, triangles)
        self.centroids, self.radius, self.tree = self._centroids, self._radius, self._tree
        # Radius classes (factors of 2 below the largest): the exhaustive search of a
        # class needs a ball of only best + that class's largest radius, so the many
        # tiny triangles of a curved region are not all searched for the sake of one big
        # planar triangle elsewhere.
        rmax = max(float(self.radius.max()), 1e-300)
        cls = np.clip(np.floor(np.log2(rmax / np.maximum(self.radius, 1e-300))), 0, 12)
        self.classes = []
        for j in np.unique(cls):
            ids = np.flatnonzero(cls == j)
            self.classes.append((ids, cKDTree(self.centroids[ids]), float(self.radius[ids].max())))

    def _distance(self, q, t):
        """Distances from points q (p, 3) to triangles t (p,)."""
        tri = self.triangles[t]
        cl, _ = closest_point_on_triangles(q, self.points[tri[:, 0]], self.points[tri[:, 1]],
                                           self.points[tri[:, 2]])
        return np.linalg.norm(cl - q, axis=1)

    def nearest(self, query, *, k=8, chunk=20000):
        """Distance (q,) and nearest triangle (q,) of each query point (exact, but for
        points farther than 50 triangle radii from the surface: within 4 %)."""
        query = np.asarray(query, dtype=float)
        k = min(k, len(self.triangles))
        best = np.empty(len(query))
        tri = np.empty(len(query), dtype=np.int64)
        for i in range(0, len(query), chunk):
            q = query[i:i + chunk]
            dc, idx = self.tree.query(q, k=k)
            dc, idx = dc.reshape(len(q), k), idx.reshape(len(q), k)
            d = self._distance(np.repeat(q, k, axis=0), idx.ravel()).reshape(len(q), k)
            j = np.argmin(d, axis=1)
            rows = np.arange(len(q))
            b, t = d[rows, j], idx[rows, j]
            if k < len(self.triangles):
                rmax = self.radius.max()
                # Far from the surface (over 50 radii) the best candidate is within
                # 2 radii of the truth, < 4 %: exact search is not worth its cost there.
                unsure = (b > dc[:, -1] - rmax) & (dc[:, 0] - rmax < 50 * rmax)
                self._settle(q, b, t, np.flatnonzero(unsure))
            best[i:i + chunk], tri[i:i + chunk] = b, t
        return best, tri

    def _settle(self, q, best, tri, todo, *, group=2000):
        """Search the unsettled queries ``todo`` exhaustively, class by class (in
        place)."""
        for g in range(0, len(todo), group):
            sel = todo[g:g + group]
            for ids, tree, rmax in self.classes:
                balls = tree.query_ball_point(q[sel], best[sel] + rmax)
                sizes = np.fromiter((len(x) for x in balls), dtype=np.int64, count=len(balls))
                if sizes.sum() == 0:
                    continue
                qi = np.repeat(sel, sizes)
                ti = ids[np.fromiter((t for x in balls for t in x), dtype=np.int64,
                                     count=sizes.sum())]
                # Only triangles that can beat the best so far.
                near = (np.linalg.norm(q[qi] - self.centroids[ti], axis=1) - self.radius[ti]
                        < best[qi])
                qi, ti = qi[near], ti[near]
                if not len(qi):
                    continue
                d = self._distance(q[qi], ti)
                order = np.lexsort((d, qi))  # per query, smallest distance first
                qi, ti, d = qi[order], ti[order], d[order]
                first = np.r_[True, qi[1:] != qi[:-1]]
                better = d[first] < best[qi[first]]
                upd = qi[first][better]
                best[upd], tri[upd] = d[first][better], ti[first][better]


class Truth:
    """A case's truth (``truth.npz``) and ``case.json``, ready for distance queries.

    Parameters
    ----------
    case_dir : str or Path
    """

    def __init__(self, case_dir):
        self.dir = Path(case_dir)
        self.case = json.loads((self.dir / "case.json").read_text())
        t = read_truth(self.dir / "truth.npz")
        self.arrays = t
        self.points, self.triangles = t["points"], t["triangles"]
        self.triangle_face = t["triangle_face"]
        self.diagonal = t["diagonal"]
        self.weights = vertex_areas(self.points, self.triangles)
        self.mesh = Closest(self.points, self.triangles)
        self.face_tags = t["face_tags"]
        self.face_body = t["face_body"]
        self.body_volume = t["body_volume"]
        self.shell = bool(self.case["shell"])

    def body_centres(self):
        """Volume centroid of each body (area centroid for a shell), (b, 3)."""
        out = []
        for k in range(len(self.body_volume)):
            sel = np.isin(self.triangle_face, self.face_tags[self.face_body == k])
            c = self.points[self.triangles[sel]]
            if self.shell:
                a = _areas(self.points, self.triangles[sel])
                out.append((c.mean(1) * a[:, None]).sum(0) / a.sum())
                continue
            v = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])) / 6.0
            out.append((c.sum(1) / 4.0 * v[:, None]).sum(0) / v.sum())
        return np.array(out)


def _rel(d, diag):
    return {**d, **{f"{k}_rel": (v / diag if v is not None else None) for k, v in d.items()}}


def two_sided(samples, weights, points, triangles, truth):
    """Two-sided area-weighted distances between a surface and the truth.

    Parameters
    ----------
    samples : (k, 3) float
        Points on the surface, with area ``weights`` (k,).
    points, triangles
        The surface's triangulation (for the truth-to-surface side).
    truth : Truth

    Returns
    -------
    figures : dict
        ``rms_out`` (surface to truth), ``rms_truth`` (truth to surface), ``mrms``,
        ``max_out``, ``max_truth``, ``hausdorff``, each also ``*_rel`` (over the diagonal).
    nearest : (k,) int
        The truth triangle nearest to each sample.
    """
    d_out, nearest = truth.mesh.nearest(samples)
    d_truth = Closest(points, triangles).nearest(truth.points)[0]
    rms_out = float(np.sqrt(np.sum(weights * d_out ** 2) / np.sum(weights)))
    rms_truth = float(np.sqrt(np.sum(truth.weights * d_truth ** 2) / np.sum(truth.weights)))
    fig = dict(rms_out=rms_out, rms_truth=rms_truth, mrms=max(rms_out, rms_truth),
               max_out=float(d_out.max()), max_truth=float(d_truth.max()))
    fig["hausdorff"] = max(fig["max_out"], fig["max_truth"])
    return _rel(fig, truth.diagonal), nearest


def fe_boundary(path):
    """The deformed boundary of an FE file as meshcad reads it (quadratic facets split
    into four through their mid-side nodes): a ``Boundary``."""
    from meshcad_vtk.io import read_fe

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no displacement": expected for some files
        mesh = read_fe(path)
    return boundary_surface(mesh)


def fe_volume(path):
    """Volume of a deformed FE mesh (divergence theorem on its outward boundary); None
    for a shell."""
    b = fe_boundary(path)
    return divergence_volume(b.points, b.triangles) if b.solid else None


def mesh_figures(case_dir, *, truth=None, mesh_file="tagged.msh"):
    """The deformed FE mesh's boundary against the exact faces (and its volume).

    Returns
    -------
    dict
        The :func:`two_sided` figures plus ``volume`` (sum over the mesh's boundary by
        the divergence theorem; None for a shell) and ``boundary_triangles``.
    """
    truth = truth or Truth(case_dir)
    b = fe_boundary(Path(case_dir) / mesh_file)
    samples, weights, _ = sample_triangles(b.points, b.triangles, n=3)
    fig, _ = two_sided(samples, weights, b.points, b.triangles, truth)
    fig["volume"] = divergence_volume(b.points, b.triangles) if b.solid else None
    fig["boundary_triangles"] = int(len(b.triangles))
    return fig


# --------------------------------------------------------------------------- STEP

def _shapes(shape, kind):
    """Distinct sub-shapes of a kind, as a list."""
    from OCP import TopAbs
    from OCP.TopExp import TopExp
    from OCP.TopTools import TopTools_IndexedMapOfShape

    m = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, getattr(TopAbs, f"TopAbs_{kind}"), m)
    return [m.FindKey(i) for i in range(1, m.Extent() + 1)]


def _face_samples(face, n=7):
    """Points of a face's surface inside its trim, on an n x n grid of its (u, v) box."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools
    from OCP.BRepTopAdaptor import BRepTopAdaptor_FClass2d
    from OCP.TopAbs import TopAbs_IN
    from OCP.gp import gp_Pnt2d

    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    surf = BRep_Tool.Surface_s(face)
    inside = BRepTopAdaptor_FClass2d(face, 1e-9)
    out = []
    for a in np.linspace(0.05, 0.95, n):
        for b in np.linspace(0.05, 0.95, n):
            uv = gp_Pnt2d(u0 + a * (u1 - u0), v0 + b * (v1 - v0))
            if inside.Perform(uv) == TopAbs_IN:
                out.append(surf.Value(uv.X(), uv.Y()))
    return out


def cad_surfaces(step_path, *, rel=1e-9):
    """How many distinct surfaces the CAD's faces make: faces count as one where two
    neighbours (sharing an edge) lie each on the other's surface, to ``rel`` of the
    part's size.

    A CAD kernel splits one surface into several faces for its own reasons: OCC cuts a
    slot's end disk at the circle's seam, so one half-cylinder is two quarter faces, the
    same surface on either side of an edge that has no geometric trace. Nothing in a
    mesh can show such an edge, so an untagged reconstruction is judged against this
    count (``ShapeUpgrade_UnifySameDomain`` does not merge them: the two quarters are
    extrusions of two different arc curves).
    """
    from OCP.BRep import BRep_Tool
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape, TopTools_IndexedMapOfShape
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    reader = STEPControl_Reader()
    reader.ReadFile(str(step_path))
    reader.TransferRoots()
    shape = reader.OneShape()
    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    size = box.SquareExtent() ** 0.5
    fmap = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, fmap)
    faces = [TopoDS.Face_s(fmap.FindKey(i)) for i in range(1, fmap.Extent() + 1)]
    emap = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, emap)
    pairs = set()
    for i in range(1, emap.Extent() + 1):
        owners = sorted({fmap.FindIndex(f) - 1 for f in emap.FindFromIndex(i)})
        if len(owners) == 2:
            pairs.add(tuple(owners))

    def on(x, y):
        surf = BRep_Tool.Surface_s(faces[y])
        for q in _face_samples(faces[x]):
            proj = GeomAPI_ProjectPointOnSurf(q, surf)
            if not proj.NbPoints() or proj.LowerDistance() > rel * size:
                return False
        return True

    same = [(a, b) for a, b in sorted(pairs) if on(a, b) and on(b, a)]
    if not same:
        return len(faces)
    a, b = np.array(same).T
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(faces), len(faces)))
    return int(connected_components(graph, directed=False)[0])


def _volume(solid, diagonal):
    """Volume and centre of mass of a solid: the median of OCCT's fixed and adaptive Gauss
    rules and its triangulation at 1e-4 of the diagonal. Each has failed alone (the fixed
    rule 1.6% off on a sphere's trimmed halves, the adaptive one on a tube's seamed face,
    the triangulation on faces with gaps); two have always agreed."""
    from OCP.BRepGProp import BRepGProp
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(solid, props)
    c = props.CentreOfMass()
    values = [float(props.Mass())]
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(solid, props, 1e-9)
    values.append(float(props.Mass()))
    BRepMesh_IncrementalMesh(solid, 1e-4 * diagonal, False, 0.5, False)
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(solid, props, False, False, True)
    values.append(float(props.Mass()))
    return float(np.median(values)), np.array([c.X(), c.Y(), c.Z()])


def _max_edge_tolerance(shape):
    from OCP.BRep import BRep_Tool
    from OCP.TopoDS import TopoDS

    return max((BRep_Tool.Tolerance_s(TopoDS.Edge_s(e)) for e in _shapes(shape, "EDGE")),
               default=0.0)


def _face_bbox_diagonal(face):
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(face, box)
    if box.IsVoid():
        return 0.0
    x0, y0, z0, x1, y1, z1 = box.Get()
    return float(np.linalg.norm([x1 - x0, y1 - y0, z1 - z0]))


def _triangulate(faces, diagonal, *, fine=1e-5, cap=60000):
    """Fine BRepMesh triangulation of every face: (points, triangles, face index per
    triangle, the largest deflection used, (u, v) per point).

    Deflection ``fine`` x the part's diagonal (finer on small faces), unless the face
    would then get more than ``cap`` triangles (a wavy failed fit can take minutes and
    millions of triangles): a coarse pass at 1e-3 tells, since the count grows as
    1 / deflection on curved surfaces. A face that already carries a finer
    triangulation keeps it (BRepMesh does not coarsen), so the deflection is an upper
    bound.
    """
    from meshcad_vtk.cad.step import triangulate_face

    pts, tris, owner, uvs, off, worst = [], [], [], [], 0, 0.0
    for k, (_, face) in enumerate(faces):
        size = max(_face_bbox_diagonal(face), 1e-9)
        coarse = min(1e-3 * diagonal, 1e-2 * size)
        defl = min(fine * diagonal, 1e-3 * size)
        try:
            p, t, uv = triangulate_face(face, deflection=coarse, uv=True)
            defl = min(max(defl, coarse * len(t) / cap), coarse)
            if defl < coarse:
                p, t, uv = triangulate_face(face, deflection=defl, uv=True)
        except Exception:  # a face BRepMesh cannot mesh contributes no samples
            continue
        worst = max(worst, defl)
        pts.append(p)
        tris.append(t + off)
        owner.append(np.full(len(t), k))
        uvs.append(uv)
        off += len(p)
    if not pts:
        return (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64),
                worst, np.zeros((0, 2)))
    return (np.concatenate(pts), np.concatenate(tris), np.concatenate(owner), worst,
            np.concatenate(uvs))


def on_surfaces(faces, points, triangles, owner, uv, cap):
    """``even_out``, with every new point put on its face's surface at its interpolated
    (u, v): the split pieces' corners then lie on the output surface as BRepMesh's own
    nodes do, so neither the samples nor the surface they span carry the
    triangulation's chordal error (on long BRepMesh strips across a curved B-spline face
    it reaches several times the deflection asked for).

    Returns
    -------
    points, triangles, parent
        As :func:`even_out`.
    """
    from OCP.BRepAdaptor import BRepAdaptor_Surface

    spts, stris, parent, suv = even_out(points, triangles, cap, params=uv)
    new = np.arange(len(points), len(spts))
    if not len(new):
        return spts, stris, parent
    # Each new point's face: that of a split triangle it is a corner of.
    face_of = np.empty(len(spts), dtype=np.int64)
    face_of[stris.ravel()] = np.repeat(owner[parent], 3)
    for k in np.unique(face_of[new]):  # loop over faces; OCCT evaluates point by point
        sel = new[face_of[new] == k]
        surf = BRepAdaptor_Surface(faces[k][1])
        vals = [surf.Value(u, v) for u, v in suv[sel].tolist()]
        spts[sel] = [(q.X(), q.Y(), q.Z()) for q in vals]
    return spts, stris, parent


def _topology(truth, shape, faces):
    """Validity, solids and shells, closedness, faces per body, edge tolerance, volumes."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepCheck import BRepCheck_Analyzer

    solids = _shapes(shape, "SOLID")
    shells = _shapes(shape, "SHELL")
    tol = _max_edge_tolerance(shape)
    out = dict(valid=bool(BRepCheck_Analyzer(shape).IsValid()), solids=len(solids),
               shells=len(shells), faces=len(faces),
               closed=bool(shells) and all(BRep_Tool.IsClosed_s(s) for s in shells),
               max_edge_tolerance=tol, max_edge_tolerance_rel=tol / truth.diagonal)
    # Solids to truth bodies by nearest centre of mass.
    n_bodies = len(truth.body_volume)
    body_faces, body_volume, total = [None] * n_bodies, [None] * n_bodies, 0.0
    if solids:
        centres = truth.body_centres()
        for s in solids:
            vol, c = _volume(s, truth.diagonal)
            total += vol
            k = int(np.argmin(np.linalg.norm(centres - c, axis=1)))
            body_faces[k] = (body_faces[k] or 0) + len(_shapes(s, "FACE"))
            body_volume[k] = (body_volume[k] or 0.0) + vol
    elif truth.shell:
        body_faces[0] = len(faces)
    exact = float(np.nansum(truth.body_volume)) if not truth.shell else None
    out.update(body_faces=body_faces, body_volume=body_volume,
               volume=total if solids else None,
               volume_error=(total - exact) / exact if solids and exact else None)
    return out


def _every_kth(limit, *arrays):
    """At most about ``limit`` rows of each array: every k-th (reproducible)."""
    step = max(1, int(np.ceil(len(arrays[0]) / limit)))
    return [a[::step] for a in arrays]


def _surface_figures(truth, faces):
    """Distances to the truth and the segmentation match of the output faces."""
    diag = truth.diagonal
    quick = bool(truth.case.get("quick"))
    # Quick (CI) cases: fewer triangles per face and samples at the most (time). The cap
    # coarsens only strongly curved faces, where the FE mesh errs by far more.
    pts, tris, owner, defl, uv = _triangulate(faces, diag, fine=1e-5,
                                              cap=4000 if quick else 60000)
    out = dict(deflection_rel=defl / diag)
    if len(tris) == 0:
        return dict(out, samples=0, segmentation=None)
    limit = 15000 if quick else 120000
    # Samples: the nodes of the triangulation, with large triangles split first so that
    # every region gets samples, all on the output surface.
    spts, stris, parent = on_surfaces(faces, pts, tris, owner, uv, diag / 100.0)
    samples, inverse = np.unique(spts, axis=0, return_inverse=True)
    weights = np.bincount(inverse.ravel()[stris.ravel()],
                          weights=np.repeat(_areas(spts, stris) / 3, 3), minlength=len(samples))
    total = weights.sum()
    samples, weights = _every_kth(limit, samples, weights)
    fig, _ = two_sided(samples, weights * (total / weights.sum()), spts, stris, truth)
    out.update(fig, samples=int(len(samples)))
    # Segmentation: each output face F against the CAD face C(F) that covers most of it,
    # on triangle centroids (a node on a face border belongs to two faces).
    cen, area, tri = _every_kth(limit, *sample_triangles(spts, stris, n=1))
    cad = np.searchsorted(truth.face_tags, truth.triangle_face[truth.mesh.nearest(cen)[1]])
    table = np.zeros((len(faces), len(truth.face_tags)))
    np.add.at(table, (owner[parent[tri]], cad), area)
    out["segmentation"] = float(table.max(1).sum() / table.sum())
    out["face_main_cad"] = [int(truth.face_tags[j]) for j in table.argmax(1)]
    return out


def step_figures(truth, step_path):
    """Validity, topology, tolerance, volume and distances of one STEP file.

    Parameters
    ----------
    truth : Truth
    step_path : str or Path

    Returns
    -------
    dict
        ``valid``, ``solids``, ``shells``, ``closed`` (every shell closed), ``faces``,
        ``body_faces`` (output faces of the solids matched to each truth body, None when
        none), ``max_edge_tolerance`` (and ``_rel``), ``volume``, ``body_volume``,
        ``volume_error`` (relative, total), the :func:`two_sided` figures, ``samples``,
        ``deflection_rel`` (the coarsest triangulation used), ``segmentation`` (area
        share of the output faces on their main CAD face) and ``face_main_cad``.
    """
    from meshcad_vtk.cad.step import read_step_faces

    shape, faces = read_step_faces(step_path)
    out = _topology(truth, shape, faces)
    out.update(_surface_figures(truth, faces))
    return out


def score_step(case_dir, step_path, *, report=None, truth=None):
    """Score one STEP file of a case (``python -m bench.corpus score``).

    Parameters
    ----------
    case_dir, step_path : str or Path
    report : str or Path, optional
        meshcad's JSON report; its ``model`` block is copied in.
    truth : Truth, optional

    Returns
    -------
    dict
        :func:`step_figures`, plus ``report`` (the model block), ``mesh`` (the FE
        mesh's figures from case.json) and ``cad_surfaces`` (:func:`cad_surfaces` of the
        case's cad.step, when it has one).
    """
    truth = truth or Truth(case_dir)
    out = step_figures(truth, step_path)
    cad = Path(case_dir) / "cad.step"
    if cad.exists():
        out["cad_surfaces"] = cad_surfaces(cad)
    if report and Path(report).exists():
        out["report"] = json.loads(Path(report).read_text()).get("model")
    out["mesh"] = truth.case.get("mesh")
    return out
