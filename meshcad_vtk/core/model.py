"""Fitting every face of a model: insertion, the fit to the shared edge curves and the
figures, in one process or several (method.md steps 5-7). numpy and scipy only: the B-rep
is :mod:`meshcad_vtk.cad.model`'s, the files :mod:`meshcad_vtk.pipeline`'s.

A face that fails is reported with its status and reason, and the others carry on.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, MeshcadError
from .fitting.fit import fit_surface
from .topology.geometry import unwrap_periodic
from .fitting.metrics import deviation, lattice
from .topology.normals import quadric_normals
from .insertion.walton import INSERT_METHODS, insert_points

#: Normal estimates for Walton insertion.
NORMALS = ("jet", "angle")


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

    @property
    def ok(self):
        return self.surface is not None

    def as_dict(self):
        rep = getattr(self.surface, "fit_report", None)
        d = self.deviation
        return {
            "id": int(self.id),
            "name": self.name,
            "points": int(self.points),
            "inserted": int(self.inserted),
            "control_net": list(rep.control_net) if rep else None,
            "degree": list(self.surface.degree) if self.surface is not None else None,
            "periodic": list(self.surface.periodic) if self.surface is not None else None,
            "base": rep.base if rep else None,
            "mean_dist": d.mean_dist if d else None,
            "mrms": d.mrms if d else None,
            "max_dist": d.max_dist if d else None,
            "max_dist_rel": d.relative["max_dist"] if d else None,
            "tolerance": rep.tolerance if rep else None,
            "tolerance_met": bool(rep.tolerance_met) if rep else False,
            "max_edge_tolerance": self.max_edge_tolerance,
            "seconds": round(self.seconds, 4),
            "status": self.status,
            "reason": self.reason,
        }


@dataclass
class Model:
    """The fitted faces of one model, before any B-rep: what :func:`fit_faces` returns.

    Attributes
    ----------
    mesh : FEMesh
        The model (its ``diagonal``, ``source``, ``displacement`` and ``scale`` are used).
    faces : list of FaceResult
    options : dict
    timings : dict
        Seconds per stage.
    chains : dict or None
        The shared edge curves the faces were fitted to
        (:func:`~meshcad_vtk.core.edges.edge_chains`).
    """

    mesh: object
    faces: list
    options: dict
    timings: dict = field(default_factory=dict)
    chains: dict = None

    @property
    def failed(self):
        return [f for f in self.faces if not f.ok]

    def face_blocks(self, *, samples=None):
        """Per fitted face: (name, points, triangles, point arrays, face record), the
        sampled surface over its trimmed domain."""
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
                           {"deviation": data["deviation"][idx], "face_id": data["face_id"][idx]},
                           fr))
        return blocks

    def sampled(self, *, samples=None):
        """The fitted faces sampled over their trimmed domains, for viewing.

        Each face's mesh triangles are mapped to (u, v), split ``samples x samples``, and
        the surface is evaluated at the lattice points. Default: 4 on faces of up to 2500
        triangles, fewer on denser faces (about 40,000 sub-triangles per face, at least 1).

        Returns
        -------
        points : (p, 3) float
        triangles : (t, 3) int
        point_data : dict with "deviation" (distance to the face's mesh) and "face_id"
        """
        from .topology.geometry import TriangleMesh

        if samples is not None and (not isinstance(samples, (int, np.integer)) or samples < 1):
            raise InputError(f"samples must be a positive integer, got {samples!r}.")
        pts, tris, dev, fid = [], [], [], []
        base = 0
        for fr in self.faces:
            if not fr.ok:
                continue
            f, s = fr.face, fr.surface
            n = samples if samples is not None else _view_split(len(f.triangles))
            lat, sub = lattice(n), _lattice_triangles(n)
            uv = s.fit_report.uv[: len(f.points)]
            tuv = unwrap_periodic(uv[f.triangles], s.periodic[0])
            q = np.einsum("rk,mkc->mrc", lat, tuv).reshape(-1, 2)
            p = s.evaluate(q[:, 0], q[:, 1])
            d, *_ = TriangleMesh(f.points, f.triangles).closest(p)
            m = len(f.triangles)
            t = (sub[None, :, :] + (np.arange(m) * len(lat))[:, None, None]).reshape(-1, 3)
            pts.append(p)
            tris.append(t + base)
            dev.append(d)
            fid.append(np.full(len(p), fr.id, dtype=np.int64))
            base += len(p)
        if not pts:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), {
                "deviation": np.zeros(0), "face_id": np.zeros(0, dtype=np.int64)}
        return (np.concatenate(pts), np.concatenate(tris),
                {"deviation": np.concatenate(dev), "face_id": np.concatenate(fid)})



#: Each mesh triangle is split DEVIATION_SPLIT x DEVIATION_SPLIT for the deviation
#: figures; faces of more than DENSE_FACE triangles (small triangles, and the cost grows
#: with the square of the split) one less.
DEVIATION_SPLIT = 3
DENSE_FACE = 4000
#: Weight of the edge-curve samples in a face's fit, against 1 for mesh and inserted points.
EDGE_WEIGHT = 100.0
#: OCCT precision, relative to the model's bounding-box diagonal.
PRECISION = 1e-7


def mesh_volume(faces):
    """Volume enclosed by the faces' triangles (divergence theorem; outward triangles)."""
    vol = 0.0
    for fr in faces:
        p, t = fr.face.points, fr.face.triangles
        vol += float(np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum())
    return vol / 6.0


def _view_split(m):
    """Default split of a face's m triangles for viewing (see :meth:`Reconstruction.sampled`)."""
    return int(np.clip(np.floor(np.sqrt(40000.0 / max(m, 1))), 1, 4))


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


def check_options(insertion, normals, degree, tolerance, control_points):
    if insertion not in INSERT_METHODS:
        raise InputError(f"insertion={insertion!r} is unknown; choose one of {', '.join(INSERT_METHODS)}.")
    if normals not in NORMALS:
        raise InputError(f"normals={normals!r} is unknown; choose one of {', '.join(NORMALS)}.")
    if not isinstance(degree, (int, np.integer)) or not 1 <= int(degree) <= 5:
        raise InputError(f"degree must be an integer from 1 to 5, got {degree!r}.")
    if tolerance is not None and control_points is not None:
        raise InputError("Give either a tolerance or a fixed number of control points, not both.")
    if tolerance is not None:
        t = float(tolerance)
        if not np.isfinite(t) or t <= 0:
            raise InputError(f"tolerance must be a positive length, got {tolerance!r}.")
    if control_points is not None:
        if int(control_points) != control_points or not int(degree) + 1 <= int(control_points) <= 256:
            raise InputError(
                f"control_points must be an integer from degree + 1 = {int(degree) + 1} to 256, "
                f"got {control_points!r}.")


def face_points(face, *, insertion="walton", level="centroid", normals="jet"):
    """A face's nodes and the points inserted on it, as :func:`fit_face` fits them.

    Returns
    -------
    points : (n + q, 3) float
        Nodes first (moved by Loop for ``insertion="loop"``), then the inserted points.
    inserted : (n + q,) bool
    """
    nrm = None
    if insertion == "walton" and normals == "jet":
        nrm = quadric_normals(face.points, face.triangles)
    return insert_points(face.points, face.triangles, method=insertion, level=level,
                         normals=nrm)


def fit_face(face, *, insertion="walton", level="centroid", normals="jet", degree=3,
             tolerance=None, control_points=None, constraints=None):
    """Insert points on one face and fit its surface; never raises for a bad face.

    ``constraints`` (s, 3): points on the face's edge curves, fitted with weight
    :data:`EDGE_WEIGHT` so that the surface meets its B-rep edges.

    Returns
    -------
    FaceResult
    """
    t0 = time.perf_counter()
    fr = FaceResult(id=face.id, name=face.name, face=face, points=len(face.points))
    try:
        pts, ins = face_points(face, insertion=insertion, level=level, normals=normals)
        fr.inserted = int(ins.sum())
        fr.insert_seconds = time.perf_counter() - t0
        # Loop moves the nodes, so its points no longer sit on the triangles' corners.
        tri = None if insertion == "loop" else face.triangles
        weights = None
        if constraints is not None and len(constraints):
            weights = np.concatenate([np.ones(len(pts)), np.full(len(constraints), EDGE_WEIGHT)])
            pts = np.concatenate([pts, constraints])
        surf = fit_surface(pts, degree=degree, size=control_points, tolerance=tolerance,
                           triangles=tri, weights=weights)
        rep = surf.fit_report
        uv = None if insertion == "loop" else rep.uv[: len(face.points)]
        split = DEVIATION_SPLIT if len(face.triangles) <= DENSE_FACE else DEVIATION_SPLIT - 1
        fr.deviation = deviation(surf, face.points, face.triangles, uv=uv, samples=split)
        fr.surface = surf
        fr.status, fr.reason = rep.status, rep.reason
    except (MeshcadError, ValueError, RuntimeError, IndexError, np.linalg.LinAlgError) as exc:
        # A face that fails must not sink the model: report it and carry on.
        fr.status, fr.reason = "failed", f"{type(exc).__name__}: {exc}"
    fr.seconds = time.perf_counter() - t0
    return fr


_BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def fit_all(faces, kw, jobs, progress, constraints):
    """fit_face over all faces, in ``jobs`` processes. Results are in face order and do
    not depend on ``jobs``: each face's fit is deterministic and independent."""
    n = max(len(faces), 1)
    if jobs <= 1 or len(faces) < 2:
        out = []
        for i, face in enumerate(faces):
            if progress is not None:
                progress(i / n, f"face {face.id}")
            out.append(fit_face(face, constraints=constraints[i], **kw))
        return out
    import concurrent.futures as cf
    import functools
    import multiprocessing as mp

    # spawn, not fork: a forked child of a process with OCCT (or VTK) loaded can hang.
    ctx = mp.get_context("spawn")
    out = [None] * len(faces)
    # Largest faces first, so the last one to finish is small.
    order = sorted(range(len(faces)), key=lambda i: -len(faces[i].triangles))
    # One BLAS thread per worker: N workers x N BLAS threads would oversubscribe the cores.
    # The children read these at start-up (spawn copies the environment).
    saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
    os.environ.update({k: "1" for k in _BLAS_THREADS})
    try:
        pool = cf.ProcessPoolExecutor(max_workers=min(jobs, len(faces)), mp_context=ctx)
        # Workers start on the first submissions: keep the environment until then.
        futs = {pool.submit(functools.partial(fit_face, constraints=constraints[i], **kw), faces[i]): i
                for i in order}
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    with pool:
        for done, fut in enumerate(cf.as_completed(futs), 1):
            i = futs[fut]
            out[i] = fut.result()
            out[i].face = faces[i]
            if progress is not None:
                progress(done / n, f"face {faces[i].id}")
    return out


def check_jobs(jobs):
    if not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise InputError(f"jobs must be a positive integer, got {jobs!r}.")


def fit_faces(faces, mesh, *, insertion="walton", level="centroid", normals="jet",
                      degree=3, tolerance=None, control_points=None, progress=None,
                      timings=None, jobs=1, constrain_edges=True, options=None, chains=None):
    """Fit every face of a partition: edge curves, then each face fitted to its own.

    What :func:`meshcad_vtk.pipeline.reconstruct_mesh` does after finding the faces; for
    callers that hold the faces already (the VTK filters rebuild them from a ``face_id``
    polydata).

    Parameters
    ----------
    faces : list of Face
        From :func:`~meshcad_vtk.core.topology.faces.build_faces`, all faces of the model (edge
        curves are shared between neighbours).
    mesh : FEMesh
        The model the faces come from: its ``diagonal`` sets the B-rep precision, its
        ``source``, ``displacement`` and ``scale`` go into the report and STEP header.
    insertion, level, normals, degree, tolerance, control_points, progress, jobs
        As in :func:`meshcad_vtk.pipeline.reconstruct`.
    timings : dict, optional
        Filled with the seconds per stage (edges, insertion, fit).
    constrain_edges : bool
        Fit faces to their shared edge curves (the B-rep needs it). Default True.
    options : dict, optional
        Extra entries put first in ``Model.options`` (face_array, feature_angle).
    chains : dict, optional
        Edge curves from :func:`~meshcad_vtk.core.edges.edge_chains` of the whole model,
        when ``faces`` is only a share of its faces (one process's share): each face is
        then fitted exactly as in the whole model. Default: computed from ``faces``.

    Returns
    -------
    Model
    """
    check_jobs(jobs)
    check_options(insertion, normals, degree, tolerance, control_points)
    timings = {} if timings is None else timings
    kw = dict(insertion=insertion, level=level, normals=normals, degree=int(degree),
              tolerance=tolerance, control_points=control_points)
    constraints = [None] * len(faces)
    if not constrain_edges:
        chains = None
    else:
        from .edges import curve_samples, edge_chains

        t1 = time.perf_counter()
        if chains is None:
            chains = edge_chains(faces, tolerance=tolerance)
        constraints = [curve_samples(f, chains) for f in faces]
        timings["edges"] = time.perf_counter() - t1
    results = fit_all(faces, kw, jobs, progress, constraints)
    timings["insertion"] = sum(r.insert_seconds for r in results)
    timings["fit"] = sum(r.seconds - r.insert_seconds for r in results)
    options = {**(options or {}), "insertion": insertion, "level": level, "normals": normals,
               "degree": int(degree), "tolerance": tolerance, "control_points": control_points}
    return Model(mesh=mesh, faces=results, options=options, timings=timings, chains=chains)


