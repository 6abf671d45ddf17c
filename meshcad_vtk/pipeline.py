"""FE result -> faces -> inserted points -> fitted B-spline faces, with per-face figures.

Built from the pieces in core/ and io/. A face that fails is reported with its status and
reason, and the others carry on.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ._version import __version__
from .core.faces import DEFAULT_FEATURE_ANGLE, faces_from_mesh
from .core.fit import fit_surface
from .core.geometry import unwrap_periodic
from .core.metrics import deviation, lattice
from .core.normals import quadric_normals
from .core.walton import INSERT_METHODS, insert_points
from .errors import InputError, MeshcadError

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
            "seconds": round(self.seconds, 4),
            "status": self.status,
            "reason": self.reason,
        }


@dataclass
class Reconstruction:
    """The result of :func:`reconstruct`.

    Attributes
    ----------
    mesh : FEMesh
    faces : list of FaceResult
    options : dict
    timings : dict
        Seconds per stage: read, faces, insertion, fit, metrics.
    """

    mesh: object
    faces: list
    options: dict
    timings: dict = field(default_factory=dict)

    @property
    def failed(self):
        return [f for f in self.faces if not f.ok]

    def report(self):
        """The JSON-ready report (schema in the README)."""
        ok = [f for f in self.faces if f.ok]
        worst = max((f.deviation.max_dist for f in ok if f.deviation), default=None)
        return {
            "tool": "meshcad",
            "version": __version__,
            "input": os.path.basename(self.mesh.source) if self.mesh.source else "",
            "displacement": self.mesh.displacement,
            "scale": self.mesh.scale,
            "options": self.options,
            "model": {
                "faces": len(self.faces),
                "faces_ok": len(ok),
                "faces_failed": len(self.faces) - len(ok),
                "tolerance_missed": sum(1 for f in ok if not f.as_dict()["tolerance_met"]),
                "max_dist": worst,
                "diagonal": self.mesh.diagonal,
            },
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
            "faces": [f.as_dict() for f in self.faces],
        }

    def write_report(self, path):
        """Write :meth:`report` as JSON, atomically."""
        from .io.write import atomic_write_text

        atomic_write_text(path, json.dumps(self.report(), indent=2, default=_json_default))

    def sampled(self, *, samples=4):
        """The fitted faces sampled over their trimmed domains, for viewing.

        Each face's mesh triangles are mapped to (u, v), split ``samples x samples``, and
        the surface is evaluated at the lattice points.

        Returns
        -------
        points : (p, 3) float
        triangles : (t, 3) int
        point_data : dict with "deviation" (distance to the face's mesh) and "face_id"
        """
        from .core.geometry import TriangleMesh

        if not isinstance(samples, (int, np.integer)) or samples < 1:
            raise InputError(f"samples must be a positive integer, got {samples!r}.")
        pts, tris, dev, fid = [], [], [], []
        base = 0
        lat = lattice(samples)
        sub = _lattice_triangles(samples)
        for fr in self.faces:
            if not fr.ok:
                continue
            f, s = fr.face, fr.surface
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

    def write_vtk(self, path, *, samples=4):
        """Write the sampled faces (point arrays ``deviation``, ``face_id``) as .vtu/.vtk."""
        from .io.write import write_surface

        pts, tris, data = self.sampled(samples=samples)
        write_surface(path, pts, tris, point_data=data)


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


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _check_options(insertion, normals, degree, tolerance, control_points):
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


def fit_face(face, *, insertion="walton", level="centroid", normals="jet", degree=3,
             tolerance=None, control_points=None):
    """Insert points on one face and fit its surface; never raises for a bad face.

    Returns
    -------
    FaceResult
    """
    t0 = time.perf_counter()
    fr = FaceResult(id=face.id, name=face.name, face=face, points=len(face.points))
    try:
        nrm = None
        if insertion == "walton" and normals == "jet":
            nrm = quadric_normals(face.points, face.triangles)
        pts, ins = insert_points(face.points, face.triangles, method=insertion, level=level,
                                 normals=nrm)
        fr.inserted = int(ins.sum())
        # Loop moves the nodes, so its points no longer sit on the triangles' corners.
        tri = None if insertion == "loop" else face.triangles
        surf = fit_surface(pts, degree=degree, size=control_points, tolerance=tolerance,
                           triangles=tri)
        rep = surf.fit_report
        uv = None if insertion == "loop" else rep.uv[: len(face.points)]
        fr.deviation = deviation(surf, face.points, face.triangles, uv=uv)
        fr.surface = surf
        fr.status, fr.reason = rep.status, rep.reason
    except (MeshcadError, ValueError, RuntimeError, IndexError, np.linalg.LinAlgError) as exc:
        # A face that fails must not sink the model: report it and carry on.
        fr.status, fr.reason = "failed", f"{type(exc).__name__}: {exc}"
    fr.seconds = time.perf_counter() - t0
    return fr


def reconstruct_mesh(mesh, *, face_array=None, feature_angle=DEFAULT_FEATURE_ANGLE,
                     insertion="walton", level="centroid", normals="jet", degree=3,
                     tolerance=None, control_points=None, progress=None, timings=None):
    """Faces and fitted surfaces of an :class:`FEMesh` (see :func:`reconstruct`)."""
    _check_options(insertion, normals, degree, tolerance, control_points)
    timings = {} if timings is None else timings
    t0 = time.perf_counter()
    faces = faces_from_mesh(mesh, face_array=face_array, feature_angle=feature_angle)
    timings["faces"] = time.perf_counter() - t0
    results = []
    for i, face in enumerate(faces):
        if progress is not None:
            progress(i / max(len(faces), 1), f"face {face.id}")
        results.append(fit_face(face, insertion=insertion, level=level, normals=normals,
                                degree=int(degree), tolerance=tolerance,
                                control_points=control_points))
    if progress is not None:
        progress(1.0, "done")
    timings["fit"] = sum(r.seconds for r in results)
    options = {"face_array": face_array, "feature_angle": feature_angle, "insertion": insertion,
               "level": level, "normals": normals, "degree": int(degree),
               "tolerance": tolerance, "control_points": control_points}
    return Reconstruction(mesh=mesh, faces=results, options=options, timings=timings)


def reconstruct(path, *, displacement=None, scale=1.0, step=None, face_array=None,
                feature_angle=DEFAULT_FEATURE_ANGLE, insertion="walton", level="centroid",
                normals="jet", degree=3, tolerance=None, control_points=None, progress=None):
    """Read an FE result and fit a B-spline surface to every CAD face of its boundary.

    Parameters
    ----------
    path : str or path-like
        FE result (.vtu, .vtk, .msh, .inp, .med, .xdmf).
    displacement, scale, step
        Passed to :func:`meshcad_vtk.read_fe`.
    face_array : str, optional
        Integer cell array carrying face ids on the surface cells; default: detected gmsh
        tags or cell sets, else feature angle.
    feature_angle : float
        Dihedral angle (degrees) that separates faces without tags. Default 30.
    insertion : {"walton", "loop", "none"}
    level : "centroid" or int
        Walton insertion level.
    normals : {"jet", "angle"}
        Node normals for Walton: a local cubic-jet fit (default) or the paper's
        angle-weighted mean (eq. 5-6).
    degree : int
    tolerance : float, optional
        Absolute fit tolerance; default 1e-4 of each face's bounding-box diagonal.
    control_points : int, optional
        A fixed net instead of growth to the tolerance.
    progress : callable(fraction, message), optional

    Returns
    -------
    Reconstruction
    """
    from .io import read_fe

    t0 = time.perf_counter()
    # Options first, so a typo fails before a long read.
    _check_options(insertion, normals, degree, tolerance, control_points)
    mesh = read_fe(path, displacement=displacement, scale=scale, step=step)
    timings = {"read": time.perf_counter() - t0}
    return reconstruct_mesh(mesh, face_array=face_array, feature_angle=feature_angle,
                            insertion=insertion, level=level, normals=normals, degree=degree,
                            tolerance=tolerance, control_points=control_points,
                            progress=progress, timings=timings)
