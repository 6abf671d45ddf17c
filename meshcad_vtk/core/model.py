"""Fitting every face of a model: insertion, the fit to the shared edge curves and the
figures, in one process or several (method.md steps 5-7). numpy and scipy only: the B-rep
is :mod:`meshcad_vtk.cad.model`'s, the files :mod:`meshcad_vtk.pipeline`'s.

A face that fails is reported with its status and reason, and the others carry on.
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import MeshcadError, MeshcadWarning
from .fitting.fit import fit_surface
from .fitting.select import HoldOut
from .fitting.metrics import deviation, lattice_deviation, view_split
from .insertion.walton import insert_points
from .options import OPTIONS, FitOptions
from .topology.boundary import MeshEdges
from .topology.normals import quadric_normals, ring_neighbours


@dataclass
class FaceResult:
    """One face's fit and figures.

    Attributes
    ----------
    id : int
    name : str or None
    face : Face
    surface : BSplineSurface or None
        None when the face failed.
    points : int
        Mesh nodes of the face.
    inserted : int
        Points added by insertion.
    status : str
        "ok", "tolerance_missed", "plane_fallback" or "failed".
    reason : str
    seconds : float
    deviation : Deviation or None
        Two-sided figures against the face's mesh.
    """

    id: int
    name: str | None
    face: object
    surface: object = None
    points: int = 0
    inserted: int = 0
    status: str = "failed"
    reason: str = ""
    seconds: float = 0.0
    deviation: object = None
    insert_seconds: float = 0.0
    max_edge_tolerance: float | None = None
    #: Why the face was refitted on another base (the B-rep could not trim it), or "".
    note: str = ""

    @property
    def ok(self):
        return self.surface is not None

    @property
    def tolerance_met(self):
        """The fit's error at the FE nodes within the tolerance (False when failed)."""
        rep = getattr(self.surface, "fit_report", None)
        if rep is None or self.deviation is None:
            return False
        return bool(self.deviation.fit_max_dist <= rep.tolerance)

    def as_dict(self):
        rep = getattr(self.surface, "fit_report", None)
        d = self.deviation
        out = {
            "id": int(self.id),
            "name": self.name,
            "points": int(self.points),
            "inserted": int(self.inserted),
            "control_net": list(rep.control_net) if rep else None,
            "degree": list(self.surface.degree) if self.surface is not None else None,
            "periodic": list(self.surface.periodic) if self.surface is not None else None,
            "base": rep.base if rep else None,
        }
        figures = ("fit_mean_dist", "fit_mrms", "fit_max_dist", "chordal_mean_dist",
                   "chordal_mrms", "chordal_max_dist")
        dd = d.as_dict() if d else {}
        out.update({k: dd.get(k) for k in figures})
        out["fit_max_dist_rel"] = dd.get("fit_max_dist_rel")
        out["chordal_max_dist_rel"] = dd.get("max_dist_rel")
        # The names before the fit/chordal split, kept one release (chordal figures).
        out.update({"mean_dist": dd.get("chordal_mean_dist"), "mrms": dd.get("chordal_mrms"),
                    "max_dist": dd.get("chordal_max_dist"), "max_dist_rel": dd.get("max_dist_rel")})
        out.update({
            "tolerance": rep.tolerance if rep else None,
            "tolerance_met": self.tolerance_met,
            "max_edge_tolerance": self.max_edge_tolerance,
            "seconds": round(self.seconds, 4),
            "status": self.status,
            "reason": self.reason,
            "note": self.note,
        })
        return out


@dataclass
class Model:
    """The fitted faces of one model, before any B-rep: what :func:`fit_faces` returns.

    Attributes
    ----------
    mesh : FEMesh
        The model (its ``diagonal``, ``source``, ``displacement`` and ``scale`` are used).
    faces : list of FaceResult
    options : FitOptions
        The options the faces were fitted with.
    timings : dict
        Seconds per stage.
    chains : dict or None
        The shared edge curves the faces were fitted to
        (:func:`~meshcad_vtk.core.edges.edge_chains`).
    """

    mesh: object
    faces: list
    options: FitOptions
    timings: dict = field(default_factory=dict)
    chains: dict = None

    @property
    def failed(self):
        """The faces whose status is failed: no surface, or a B-rep that failed or that
        the model check blames."""
        return [f for f in self.faces if f.status == "failed"]

    def face_blocks(self, *, samples=None):
        """Per fitted face: (name, points, triangles, point arrays, face record), the
        sampled surface over its trimmed domain (point arrays as :meth:`sampled`)."""
        pts, tris, data = self.sampled(samples=samples)
        blocks = []
        for fr in self.faces:
            if not fr.ok:
                continue
            idx = np.flatnonzero(data["face_id"] == fr.id)
            if len(idx) == 0:
                continue
            remap = np.full(len(pts), -1, dtype=np.int64)
            remap[idx] = np.arange(len(idx))
            t = remap[tris]
            t = t[(t >= 0).all(axis=1)]
            blocks.append((f"face_{fr.id}", pts[idx], t,
                           {k: v[idx] for k, v in data.items()}, fr))
        return blocks

    def sampled(self, *, samples=None, distances=True):
        """The fitted faces sampled over their trimmed domains, for viewing.

        Each face's mesh triangles are mapped to (u, v), split ``samples x samples``, and
        the surface is evaluated at the lattice points (:func:`lattice_deviation`).
        Default: the fit's ``samples`` option, else 4 on faces of up to 2500 triangles and
        fewer on denser faces (:func:`view_split`), the lattice the faces' max deviation
        was taken over, so a view's ranges are the report's figures.
        ``distances=False`` leaves the deviations zero (the searches are the cost).

        Returns
        -------
        points : (p, 3) float
        triangles : (t, 3) int
        point_data : dict
            "fit_deviation" (the FE nodes' distances to the surface, interpolated over
            the facets: the fit's error; its max is the face's ``fit_max_dist``),
            "chordal_deviation" (the surface's distance to the facets both ways, the
            mesh's chordal error included: its max is ``chordal_max_dist``),
            "deviation" (the chordal one under its old name, kept one release) and
            "face_id".
        """
        samples = OPTIONS["samples"].check(samples if samples is not None else self.options.samples)
        pts, tris, fit, chord, fid = [], [], [], [], []
        base = 0
        for fr in self.faces:
            if not fr.ok:
                continue
            f, s = fr.face, fr.surface
            n = samples if samples is not None else view_split(len(f.triangles))
            dev = fr.deviation
            cached = getattr(dev, "lattice", None)
            if cached is not None and cached.order == n:
                grid = cached  # the fit's own figures were taken over these samples
            else:
                uv = s.fit_report.uv[: len(f.points)]
                node = dev.point_deviation if distances and dev is not None else \
                    np.zeros(len(f.points))
                grid = lattice_deviation(s, f.points, f.triangles, uv, node, n, closed=f.closed,
                                         distances=distances)
            if not distances:
                grid = replace(grid, chordal=np.zeros_like(grid.chordal),
                               fit=np.zeros_like(grid.fit))
            sub = _lattice_triangles(n)
            m = len(f.triangles)
            per = len(grid.points) // max(m, 1)
            t = (sub[None, :, :] + (np.arange(m) * per)[:, None, None]).reshape(-1, 3)
            pts.append(grid.points)
            tris.append(t + base)
            fit.append(grid.fit)
            chord.append(grid.chordal)
            fid.append(np.full(len(grid.points), fr.id, dtype=np.int64))
            base += len(grid.points)
        if not pts:
            empty = np.zeros(0)
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), {
                "fit_deviation": empty, "chordal_deviation": empty, "deviation": empty,
                "face_id": np.zeros(0, dtype=np.int64)}
        chord = np.concatenate(chord)
        return (np.concatenate(pts), np.concatenate(tris),
                {"fit_deviation": np.concatenate(fit), "chordal_deviation": chord,
                 "deviation": chord.copy(), "face_id": np.concatenate(fid)})


#: Each mesh triangle is split DEVIATION_SPLIT x DEVIATION_SPLIT for the deviation
#: figures; faces of more than DENSE_FACE triangles (small triangles, and the cost grows
#: with the square of the split) one less.
DEVIATION_SPLIT = 3
DENSE_FACE = 4000
#: Weight of the edge-curve samples in a face's fit, against 1 for mesh and inserted points.
EDGE_WEIGHT = 100.0
#: Largest RMS distance of a face's nodes to its surface, as a share of the facets' RMS
#: distance to it (the mesh's chordal error), before the automatic tolerance is tightened:
#: half of the corpus target (MRMS at most 0.5x the mesh's), because the surface strays
#: farther between the nodes than at them.
CHORD_SHARE = 0.25
#: The tightest tolerance that rule asks for, as a share of the automatic one (1e-6 of the
#: face's diagonal): below it mesh and surface are both exact for any CAD use.
TIGHTEST = 0.01
#: OCCT precision, relative to the model's bounding-box diagonal.
PRECISION = 1e-7


def _six_volumes(face):
    p, t = face.points, face.triangles
    return float(np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum())


def face_volume(face):
    """A face's signed share of the volume its body's outward triangles enclose
    (divergence theorem): summed over a closed surface, the volume inside."""
    return _six_volumes(face) / 6.0


def mesh_volume(faces):
    """Volume enclosed by the faces' triangles (divergence theorem; outward triangles)."""
    return sum(_six_volumes(fr.face) for fr in faces) / 6.0


def _lattice_triangles(n):
    """Triangles of the order-n barycentric lattice, indices into :func:`lattice` (n)."""
    index = {}
    k = 0
    for i in range(n + 1):
        for j in range(n + 1 - i):
            index[(i, j)] = k
            k += 1
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j < n - 1:
                tris.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    return np.array(tris, dtype=np.int64)


def face_points(face, options=None, *, tangents=None, border_normals=None):
    """A face's nodes and the points inserted on it, as :func:`fit_face` fits them.

    Parameters
    ----------
    face : Face
    options : FitOptions or dict, optional
        Its ``insertion``, ``level`` and ``normals``.
    tangents : (edges, tangents), optional
        The border's tangents (:func:`~meshcad_vtk.core.edges.border_tangents`); default
        estimated from the border's nodes.
    border_normals : (local node indices (k,), normals (k, 3)), optional
        Normals that replace the jets' at those nodes (:func:`_tangent_normals`).

    Returns
    -------
    points : (n + q, 3) float
        Nodes first (moved by Loop for ``insertion="loop"``), then the inserted points.
    inserted : (n + q,) bool
    """
    opts = FitOptions.of(options)
    nrm = None
    if opts.insertion == "walton" and opts.normals == "jet":
        nrm = quadric_normals(face.points, face.triangles)
        if border_normals is not None:
            nrm[border_normals[0]] = border_normals[1]
    return insert_points(face.points, face.triangles, method=opts.insertion, level=opts.level,
                         normals=nrm, boundary_tangents=tangents)


def fit_face(face, options, *, constraints=None, bases=None, extension=None, tangents=None,
             border_normals=None):
    """Insert points on one face and fit its surface; never raises for a bad face.

    ``options`` is a :class:`FitOptions`. ``constraints`` (s, 3): points on the face's
    edge curves, fitted with weight :data:`EDGE_WEIGHT` so that the surface meets its
    B-rep edges. ``bases``: the bases to choose from (default all). ``extension``:
    (points, triangles, Boundary indices) of mesh beyond the face's border that the
    surface is fitted to as well (its twin's rings: :func:`twins`); the figures are the
    face's own. ``tangents``: its border's tangents, and ``border_normals``: normals at
    its tangent borders, both for :func:`face_points`.

    Returns
    -------
    FaceResult
    """
    t0 = time.perf_counter()
    fr = FaceResult(id=face.id, name=face.name, face=face, points=len(face.points))
    try:
        work = face if extension is None else _extended(face, extension)
        pts, ins = face_points(work, options, tangents=tangents, border_normals=border_normals)
        fr.inserted = int(ins.sum())
        fr.insert_seconds = time.perf_counter() - t0
        # Loop moves the nodes, so its points no longer sit on the triangles' corners.
        loop = options.insertion == "loop"
        tri = None if loop else work.triangles
        weights = None
        if constraints is not None and len(constraints):
            weights = np.concatenate([np.ones(len(pts)), np.full(len(constraints), EDGE_WEIGHT)])
            pts = np.concatenate([pts, constraints])
        holdout = None if loop else _holdout(work, options)

        def fit(tolerance):
            surf = fit_surface(pts, degree=options.degree, control_points=options.control_points,
                               tolerance=tolerance, triangles=tri, weights=weights,
                               smoothing=options.smoothing, bases=bases, holdout=holdout)
            uv = None if loop else surf.fit_report.uv[: len(face.points)]
            split = DEVIATION_SPLIT if len(face.triangles) <= DENSE_FACE else DEVIATION_SPLIT - 1
            return surf, deviation(surf, face.points, face.triangles, uv=uv, samples=split,
                                   lattice_order=options.samples, closed=face.closed)

        surf, dev = fit(options.tolerance)
        rep = surf.fit_report
        if (options.tolerance is None and options.control_points is None and rep.tolerance_met
                and dev.fit_mrms > CHORD_SHARE * dev.mrms >= TIGHTEST * rep.tolerance
                and rep.max_dist > TIGHTEST * rep.tolerance):
            # Met the automatic tolerance, but not nearer the part than the mesh by much
            # (a mesh already near exact: quadratic, or dense): grow once more, to the
            # max distance scaled by the shortfall. The held-out choice of the net still
            # guards against fitting noise; the figures and the status keep the old one.
            tight = min(rep.max_dist, rep.tolerance) * CHORD_SHARE * dev.mrms / dev.fit_mrms
            surf2, dev2 = fit(tight)
            # Taken when nearer the nodes, and the facets' farthest point moved no more than
            # the old fit's error at the nodes (a surface that swings between them would).
            if (dev2.fit_mrms < dev.fit_mrms
                    and dev2.max_dist <= dev.max_dist + dev.fit_max_dist):
                rep2 = surf2.fit_report
                rep2.history.append({"tightened": {"tolerance": tight, "from": rep.tolerance,
                                                   "fit_mrms": [dev.fit_mrms, dev2.fit_mrms]}})
                rep2.tolerance = rep.tolerance
                rep2.tolerance_met = bool(rep2.max_dist <= rep.tolerance)
                rep2.status = "ok" if rep2.tolerance_met else rep2.status
                surf, dev, rep = surf2, dev2, rep2
        fr.deviation = dev
        fr.surface = surf
        fr.status, fr.reason = _status(rep, fr.deviation)
    except (MeshcadError, ValueError, RuntimeError, IndexError, np.linalg.LinAlgError) as exc:
        # A face that fails must not sink the model: report it and carry on.
        fr.status, fr.reason = "failed", f"{type(exc).__name__}: {exc}"
    fr.seconds = time.perf_counter() - t0
    return fr


#: Every base a face may be fitted on (:func:`~meshcad_vtk.core.fitting.param.parametrize`).
BASES = ("plane", "cylinder", "harmonic", "annulus", "bend")


def _extended(face, extension):
    """The face with the extension's points and triangles appended (its own first)."""
    pts, tri, gidx = extension
    return replace(face, points=np.concatenate([face.points, pts]),
                   triangles=np.concatenate([face.triangles, tri]),
                   vertex_index=np.concatenate([face.vertex_index, gidx]), loops=[])


def refit_face(model, fr, exclude):
    """``fr`` fitted again on a base not in ``exclude`` (the ones the B-rep could not trim),
    to the model's edge curves; None when no other base maps the face.

    Returns
    -------
    FaceResult or None
    """
    bases = tuple(b for b in BASES if b not in exclude)
    if not bases or fr.face is None:
        return None
    faces = [f.face for f in model.faces]
    i = next(k for k, f in enumerate(model.faces) if f.id == fr.id)
    pairs = twins(faces, model.chains) if model.chains else {}
    new = fit_face(fr.face, model.options, bases=bases,
                   **_fit_inputs(i, faces, model.chains, pairs))
    rep = getattr(new.surface, "fit_report", None)
    if rep is None or rep.base not in bases:
        return None  # no other base: the fit fell back to a plane patch
    return new


def _holdout(face, options):
    """The face's interior nodes, which the net's choice may hold out, each with the
    points Walton inserted on its triangles (one per triangle, after the nodes, at the
    default level; other levels leave them in)."""
    import scipy.sparse as sp

    n, m = len(face.points), len(face.triangles)
    border = np.zeros(n, dtype=bool)
    if m:
        # Nodes on an edge only one triangle uses (the face's loops, or an extension's).
        e = np.sort(np.concatenate([face.triangles[:, [0, 1]], face.triangles[:, [1, 2]],
                                    face.triangles[:, [2, 0]]]), axis=1)
        uniq, cnt = np.unique(e, axis=0, return_counts=True)
        border[uniq[cnt == 1].ravel()] = True
    nodes = np.flatnonzero(~border)
    comp = None
    if options.insertion == "walton" and options.level == "centroid" and m:
        inc = sp.csr_matrix((np.ones(3 * m), (face.triangles.ravel(), np.repeat(n + np.arange(m), 3))),
                            shape=(n, n + m))
        comp = inc[nodes]
    return HoldOut(nodes=nodes, companions=comp)


#: A face's status, in the order of its code in the views' ``status`` cell array.
FACE_STATUSES = ("ok", "tolerance_missed", "plane_fallback", "failed")


def _status(rep, dev):
    """A fitted face's status and reason, judged on the FE nodes (which lie on the true
    surface), not on the inserted points or the facets (which do not)."""
    if rep.status == "plane_fallback":
        return rep.status, rep.reason
    if dev.fit_max_dist <= rep.tolerance:
        return "ok", ""
    nu, nv = rep.control_net
    return "tolerance_missed", (
        f"the surface is up to {dev.fit_max_dist:.4g} from the face's nodes, over the "
        f"tolerance {rep.tolerance:.4g} by {dev.fit_max_dist / rep.tolerance:.3g}x at net "
        f"{nu}x{nv} (the facets, with the mesh's chordal error: {dev.max_dist:.4g})")


_BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


#: Wall time, in seconds, for spawned workers to be ready to fit: a Python start and the
#: import of numpy, scipy and the core. Measured 0.7 s for 2 workers on the 2-core bench
#: machine (bench/README.md); rounded up, as start-up also slows the parent.
WORKER_START = 1.0


def _pool_pays(seconds, workers):
    """Whether ``workers`` processes finish ``seconds`` of serial fitting sooner than one:
    ``WORKER_START + seconds / workers < seconds``."""
    return workers >= 2 and seconds > WORKER_START * workers / (workers - 1)


def fit_all(faces, options, progress, inputs=None):
    """fit_face over all faces, in ``options.jobs`` processes (at most one per core), with
    ``inputs[i]`` (:func:`_fit_inputs`) as face i's keywords. Results are in face order
    and do not depend on the number of processes: each face's fit is deterministic and
    independent.

    With ``jobs`` automatic (None), the largest face is fitted here first; its time per
    triangle predicts the rest's, and workers start only if they pay (:func:`_pool_pays`).
    """
    n = max(len(faces), 1)
    if inputs is None:
        inputs = [{}] * len(faces)
    workers = options.workers(len(faces))
    if options.jobs is not None and options.jobs > workers and \
            options.jobs > (os.cpu_count() or 1):
        warnings.warn(f"jobs={options.jobs}: this machine has {os.cpu_count()} cores; fitting "
                      f"in {workers} processes.", MeshcadWarning, stacklevel=3)
    # Largest faces first, so the last one to finish is small.
    order = sorted(range(len(faces)), key=lambda i: -len(faces[i].triangles))
    out = [None] * len(faces)
    done = 0

    def here(i):
        nonlocal done
        if progress is not None:
            progress(done / n, f"face {faces[i].id}")
        out[i] = fit_face(faces[i], options, **inputs[i])
        done += 1

    if options.jobs is None and workers > 1:
        t0 = time.perf_counter()
        here(order[0])
        rate = (time.perf_counter() - t0) / max(len(faces[order[0]].triangles), 1)
        order = order[1:]
        rest = rate * sum(len(faces[i].triangles) for i in order)
        workers = min(workers, len(order))
        if not _pool_pays(rest, workers):
            workers = 1
    if workers <= 1:
        for i in order:
            here(i)
        return out
    import concurrent.futures as cf
    import functools
    import multiprocessing as mp

    # spawn, not fork: a forked child of a process with OCCT (or VTK) loaded can hang.
    ctx = mp.get_context("spawn")
    # One BLAS thread per worker: N workers x N BLAS threads would oversubscribe the cores.
    # The children read these at start-up (spawn copies the environment).
    saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
    os.environ.update({k: "1" for k in _BLAS_THREADS})
    try:
        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
        # Workers start on the first submissions: keep the environment until then.
        futs = {pool.submit(functools.partial(fit_face, options=options, **inputs[i]),
                            faces[i]): i
                for i in order}
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    with pool:
        for fut in cf.as_completed(futs):
            i = futs[fut]
            out[i] = fut.result()
            out[i].face = faces[i]
            done += 1
            if progress is not None:
                progress(done / n, f"face {faces[i].id}")
    return out


#: Rings of the twin's triangles a half of a closed face is fitted with beyond its cut: a
#: cubic's support spans about two rows of nodes on a sparse face (its net is capped by
#: the rows), so two rings make the surface at the cut an interior fit on both sides.
TWIN_RINGS = 1


def twins(faces, chains):
    """Pairs of faces that are the two halves of one smooth closed surface: each the
    other's only neighbour, across soft chains only (a sphere or a torus the partition
    cut in two, so that the B-rep can trim it).

    Returns
    -------
    dict[int, int]
        Face index -> its twin's index (both ways).
    """
    index = {f.id: i for i, f in enumerate(faces)}
    out = {}
    for i, f in enumerate(faces):
        nbs = list(f.neighbours)
        if len(nbs) != 1 or nbs[0] not in index:
            continue
        j = index[nbs[0]]
        if list(faces[j].neighbours) != [f.id]:
            continue
        if all(chains[tuple(int(x) for x in c)].soft for c in f.neighbours[nbs[0]]):
            out[i] = j
    return out


def _extension(face, twin, rings=TWIN_RINGS):
    """The twin's triangles within ``rings`` rings of the face's border, as
    (points (e, 3), triangles (t, 3) indexing [face.points, points], their Boundary
    indices (e,))."""
    near = np.zeros(int(max(face.vertex_index.max(), twin.vertex_index.max())) + 1, dtype=bool)
    near[face.vertex_index[np.concatenate(face.loops)]] = True
    gt = twin.vertex_index[twin.triangles]
    keep = np.zeros(len(gt), dtype=bool)
    for _ in range(rings):  # loop over rings (two)
        keep |= near[gt].any(axis=1)
        near[gt[keep].ravel()] = True
    g = gt[keep]
    new = np.setdiff1d(np.unique(g), face.vertex_index)
    local = np.full(len(near), -1, dtype=np.int64)
    local[face.vertex_index] = np.arange(len(face.vertex_index))
    local[new] = len(face.vertex_index) + np.arange(len(new))
    tpos = np.full(len(near), -1, dtype=np.int64)
    tpos[twin.vertex_index] = np.arange(len(twin.vertex_index))
    return twin.points[tpos[new]], local[g], new


#: Rings around a tangent border that decide its normals: the support is counted over
#: two; a border node's jet reaches three (quadric_normals: its rings plus one), which
#: the patches either side must hold.
SUPPORT_RINGS = 2
_JET_RINGS = 3


def _patch(face, seeds, rings):
    """The face's triangles within ``rings`` rings of the global nodes ``seeds``: (points,
    triangles, global node ids)."""
    gt = face.vertex_index[face.triangles]
    reach = np.zeros(int(max(gt.max(), seeds.max())) + 1, dtype=bool)
    reach[seeds] = True
    take = np.zeros(len(gt), dtype=bool)
    for _ in range(rings):  # loop over rings (a few)
        take |= reach[gt].any(axis=1)
        reach[gt[take].ravel()] = True
    ids, tri = np.unique(gt[take], return_inverse=True)
    pos = np.full(len(reach), -1, dtype=np.int64)
    pos[face.vertex_index] = np.arange(len(face.vertex_index))
    return face.points[pos[ids]], tri.reshape(-1, 3), ids


def _support(triangles, n):
    """Interior (off-border) nodes within SUPPORT_RINGS rings of each node: what a jet
    there can lean on besides the border itself. (n,) int."""
    idx, mask = ring_neighbours(triangles, n, SUPPORT_RINGS)
    inner = ~MeshEdges(triangles, n).border_nodes(n)
    return (inner[idx] & mask).sum(axis=1)


def _tangent_normals(i, faces, chains):
    """Normals for face i's nodes on its tangent (soft) chains, from the neighbour across
    where the neighbour's jet has more support: (local node indices, (k, 3) normals), or
    None.

    The surface is smooth across a tangent border, so both faces share one normal there,
    but only the wider face can estimate it: a fillet one or two elements wide has few or
    no nodes off its borders, and its own jets tilt its border normals (4-22 degrees on
    one two elements wide) where the plane beside it is exact."""
    face = faces[i]
    index = {f.id: j for j, f in enumerate(faces)}
    local = np.full(1 + int(face.vertex_index.max()), -1, dtype=np.int64)
    local[face.vertex_index] = np.arange(len(face.vertex_index))
    rows, normals = [], []
    for nb_id, cs in face.neighbours.items():  # loop over neighbours (a few)
        soft = [c for c in cs if nb_id in index
                and getattr(chains.get(tuple(int(x) for x in c)), "soft", False)]
        if not soft:
            continue
        shared = np.unique(np.concatenate(soft))
        nb = faces[index[nb_id]]
        own_p, own_t, own_ids = _patch(face, shared, _JET_RINGS)
        nb_p, nb_t, nb_ids = _patch(nb, shared, _JET_RINGS)
        at_own = np.searchsorted(own_ids, shared)
        at_nb = np.searchsorted(nb_ids, shared)
        better = _support(nb_t, len(nb_p))[at_nb] > _support(own_t, len(own_p))[at_own]
        if better.any():
            rows.append(local[shared[better]])
            normals.append(quadric_normals(nb_p, nb_t)[at_nb[better]])
    if not rows:
        return None
    return np.concatenate(rows), np.concatenate(normals)


def _fit_inputs(i, faces, chains, pairs):
    """:func:`fit_face`'s keywords for face i: its edge-curve samples (not its twin cut's,
    which its surface and its twin's decide) and its border's tangents, or, for a twin,
    its twin's rings (the cut is then inside the fitted triangles)."""
    from .edges import border_tangents, curve_samples

    if chains is None:
        return {}
    if i not in pairs:
        return dict(constraints=curve_samples(faces[i], chains),
                    tangents=border_tangents(faces[i], chains),
                    border_normals=_tangent_normals(i, faces, chains))
    return dict(constraints=curve_samples(faces[i], chains, skip_soft=True),
                extension=_extension(faces[i], faces[pairs[i]]))


def deal(sizes, pieces):
    """Indices of faces of the given sizes dealt to ``pieces`` processes, largest first,
    each to the least-loaded one (Graham's LPT rule: the slowest process ends within 4/3
    of the best split). Every n-th face instead can hand one process the largest faces
    together. Returns ``pieces`` sorted index lists."""
    sizes = np.asarray(sizes, dtype=float)
    load = np.zeros(max(int(pieces), 1))
    out = [[] for _ in load]
    for i in np.argsort(-sizes, kind="stable"):  # loop over faces, not points
        k = int(np.argmin(load))
        out[k].append(int(i))
        load[k] += sizes[i]
    return [sorted(o) for o in out]


def fit_faces(faces, mesh, options=None, *, progress=None, timings=None, constrain_edges=True,
              chains=None, share=None, **overrides):
    """Fit every face of a partition: edge curves, then each face fitted to its own.

    The two halves of a closed face (:func:`twins`) are each fitted with rings of the
    other beyond their cut, and the cut's curve is then where the two surfaces meet
    (:func:`~meshcad_vtk.core.edges.blend_soft_chains`).

    Parameters
    ----------
    faces : list of Face
        From :func:`~meshcad_vtk.core.topology.faces.build_faces`, all faces of the model
        (edge curves are shared between neighbours).
    mesh : FEMesh
        The model the faces come from: its ``diagonal`` sets the B-rep precision, its
        ``source``, ``displacement`` and ``scale`` go into the report and STEP header.
    options : FitOptions or dict, optional
        Default: :class:`FitOptions` (), with ``overrides`` applied.
    progress : callable(fraction, message), optional
    timings : dict, optional
        Filled with the seconds per stage (edges, insertion, fit).
    constrain_edges : bool
        Fit faces to their shared edge curves (the B-rep needs it). Default True.
    chains : dict, optional
        Edge curves from :func:`~meshcad_vtk.core.edges.edge_chains`; default computed
        from ``faces``.
    share : sequence of int, optional
        Indices into ``faces`` of the faces to fit (one process's share of the model);
        each is fitted exactly as in the whole model. Default all.

    Returns
    -------
    Model
        With the results of the ``share`` faces, in order.
    """
    from .edges import blend_soft_chains, edge_chains

    options = FitOptions.of(options, **overrides)
    timings = {} if timings is None else timings
    todo = list(range(len(faces))) if share is None else [int(i) for i in share]
    pairs = {}
    if not constrain_edges:
        chains = None
    else:
        t1 = time.perf_counter()
        if chains is None:
            chains = edge_chains(faces, tolerance=options.tolerance,
                                 feature_angle=options.feature_angle)
        pairs = twins(faces, chains)
        timings["edges"] = time.perf_counter() - t1
    # A twin outside this share is fitted too: the cut's curve needs both surfaces.
    extra = sorted({pairs[i] for i in todo if i in pairs} - set(todo))
    run = todo + extra
    inputs = [_fit_inputs(i, faces, chains, pairs) for i in run]
    results = fit_all([faces[i] for i in run], options, progress, inputs)
    if pairs:
        fits = {r.id: (r.face, r.surface, r.surface.fit_report.uv[: len(r.face.points)])
                for r, i in zip(results, run) if r.ok and i in pairs}
        chains = blend_soft_chains(chains, fits, tolerance=options.tolerance)
    results = results[: len(todo)]
    timings["insertion"] = sum(r.insert_seconds for r in results)
    timings["fit"] = sum(r.seconds - r.insert_seconds for r in results)
    return Model(mesh=mesh, faces=results, options=options, timings=timings, chains=chains)
