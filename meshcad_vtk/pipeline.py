"""FE result -> faces -> fitted B-spline faces -> B-rep -> STEP, with per-face figures.

Built from the pieces in core/ (faces; the fits, :mod:`meshcad_vtk.core.model`), io/
(reading and writing) and cad/ (the B-rep and STEP, loaded lazily). A face that fails is
reported with its status and reason, and the others carry on.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass

import numpy as np

from ._version import __version__
from .core.topology.faces import DEFAULT_FEATURE_ANGLE, faces_from_mesh
# FaceResult, fit_face and face_points are re-exported: the pipeline's public names.
from .core.model import (FaceResult, Model, check_jobs, check_options, face_points,  # noqa: F401
                         fit_face, fit_faces, mesh_volume)
from .errors import MeshcadError

__all__ = ["reconstruct", "reconstruct_mesh", "reconstruct_faces", "Reconstruction",
           "FaceResult", "fit_face", "face_points"]


@dataclass
class Reconstruction(Model):
    """The result of :func:`reconstruct`: a :class:`~meshcad_vtk.core.model.Model` (faces
    with their surfaces, statuses and figures) with its B-rep, STEP file and viewers.

    Attributes
    ----------
    mesh : FEMesh
    faces : list of FaceResult
    options : dict
    timings : dict
        Seconds per stage: read, faces, edges, insertion, fit, brep, step.
    chains : dict
    brep : meshcad_vtk.cad.brep.BRep or None
        After :meth:`build_brep`.
    step : dict or None
        After :meth:`write_step`: the file as OCCT reads it back.
    """

    brep: object = None
    step: dict = None

    @classmethod
    def of(cls, model):
        """A Reconstruction of a core :class:`~meshcad_vtk.core.model.Model` (same faces)."""
        return cls(mesh=model.mesh, faces=model.faces, options=model.options,
                   timings=model.timings, chains=model.chains)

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
                **self._model(),
                "fe_faces": len(self.faces),
                "faces_ok": len(ok),
                "faces_failed": len(self.faces) - len(ok),
                "tolerance_missed": sum(1 for f in ok if not f.as_dict()["tolerance_met"]),
                "max_dist": worst,
                "diagonal": self.mesh.diagonal,
            },
            "timings": {k: round(v, 4) for k, v in self.timings.items()},
            "faces": [f.as_dict() for f in self.faces],
        }

    def _model(self):
        """B-rep figures: validity, counts, edge tolerance (from the STEP file as OCCT
        reads it back, when one was written), volume."""
        b = self.brep
        if b is None:
            return {"valid": None, "solids": None, "shells": None, "faces": len(self.faces),
                    "max_edge_tolerance": None, "max_edge_tolerance_rel": None,
                    "volume": None, "mesh_volume": mesh_volume(self.faces)}
        tol = self.step["max_edge_tolerance"] if self.step else b.max_edge_tolerance
        return {"valid": b.valid, "solids": b.solids, "shells": b.shells, "faces": b.faces,
                "max_edge_tolerance": tol,
                "max_edge_tolerance_rel": tol / self.mesh.diagonal if self.mesh.diagonal else None,
                "volume": b.volume, "mesh_volume": mesh_volume(self.faces),
                "problems": b.problems}

    def build_brep(self, *, progress=None):
        """Trim the fitted faces by shared edge curves and sew them into shells/solids
        (:func:`meshcad_vtk.cad.model.build_brep`). A face the kernel cannot build is
        marked failed (with the reason) and the rest carries on.

        Returns
        -------
        meshcad_vtk.cad.brep.BRep
        """
        from .cad.model import build_brep

        self.brep = build_brep(self)
        return self.brep

    def write_step(self, path, *, schema="ap214", units="mm"):
        """Write the B-rep as STEP (building it first if needed), atomically, with each
        face named after its FE face; the file is read back and checked
        (:func:`meshcad_vtk.cad.model.write_step`).

        Returns
        -------
        dict
            ``faces`` and ``max_edge_tolerance`` of the file as OCCT reads it back.
        """
        from .cad.model import write_step

        if self.brep is None:
            self.build_brep()
        self.step = write_step(self, self.brep, path, schema=schema, units=units)
        return self.step

    def to_vtk(self, *, samples=None):
        """The fitted faces as a ``vtkMultiBlockDataSet``: one ``vtkPolyData`` block per
        face, named ``face_<id>``, with point arrays ``deviation`` and ``face_id`` and the
        face's status, reason and figures as field data."""
        from .vtk.convert import multiblock, polydata

        out = []
        for name, p, t, arrays, fr in self.face_blocks(samples=samples):
            d = fr.as_dict()
            meta = {k: d[k] for k in ("status", "reason", "mean_dist", "mrms", "max_dist")
                    if d[k] is not None}
            out.append((name, polydata(p, t, point_data=arrays, field_data=meta)))
        return multiblock(out)

    def to_cadquery(self):
        """The B-rep as a cadquery shape (``cadquery.Shape.cast``), for users who carry on
        in cadquery; builds the B-rep first if needed. Needs cadquery installed (outside
        ParaView: its OCP build links its own VTK)."""
        try:
            import cadquery
        except ImportError as exc:
            raise MeshcadError(f"to_cadquery needs cadquery: pip install cadquery ({exc}).") from None
        if self.brep is None:
            self.build_brep()
        return cadquery.Shape.cast(self.brep.shape)

    def write_vtm(self, path, *, samples=None):
        """Write the sampled faces as a VTK multiblock (.vtm): one .vtu block per face,
        named ``face_<id>``, with point arrays ``deviation`` and ``face_id``, in a folder
        beside the .vtm named after it."""
        from .io.write import write_multiblock

        blocks = [b[:4] for b in self.face_blocks(samples=samples)]
        write_multiblock(path, blocks)

    def write_report(self, path):
        """Write :meth:`report` as JSON, atomically."""
        from .io.write import atomic_write_text

        atomic_write_text(path, json.dumps(self.report(), indent=2, default=_json_default))

    def write_vtk(self, path, *, samples=None):
        """Write the sampled faces (point arrays ``deviation``, ``face_id``) as .vtu/.vtk."""
        from .io.write import write_surface

        pts, tris, data = self.sampled(samples=samples)
        write_surface(path, pts, tris, point_data=data)




def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def reconstruct_mesh(mesh, *, face_array=None, feature_angle=DEFAULT_FEATURE_ANGLE,
                     insertion="walton", level="centroid", normals="jet", degree=3,
                     tolerance=None, control_points=None, progress=None, timings=None, jobs=1,
                     constrain_edges=True):
    """Faces and fitted surfaces of an :class:`FEMesh` (see :func:`reconstruct`)."""
    check_jobs(jobs)
    check_options(insertion, normals, degree, tolerance, control_points)
    timings = {} if timings is None else timings
    t0 = time.perf_counter()
    faces = faces_from_mesh(mesh, face_array=face_array, feature_angle=feature_angle)
    timings["faces"] = time.perf_counter() - t0
    return reconstruct_faces(faces, mesh, insertion=insertion, level=level, normals=normals,
                             degree=degree, tolerance=tolerance, control_points=control_points,
                             progress=progress, timings=timings, jobs=jobs,
                             constrain_edges=constrain_edges,
                             options={"face_array": face_array, "feature_angle": feature_angle})


def reconstruct_faces(faces, mesh, **options):
    """:func:`meshcad_vtk.core.model.fit_faces`, as a :class:`Reconstruction`."""
    return Reconstruction.of(fit_faces(faces, mesh, **options))


def reconstruct(path, *, displacement=None, scale=1.0, step=None, face_array=None,
                feature_angle=DEFAULT_FEATURE_ANGLE, insertion="walton", level="centroid",
                normals="jet", degree=3, tolerance=None, control_points=None, progress=None,
                jobs=1):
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
    jobs : int
        Processes fitting faces in parallel (spawned). The geometry does not depend on it.

    Returns
    -------
    Reconstruction
    """
    from .io import read_fe

    t0 = time.perf_counter()
    # Options first, so a typo fails before a long read.
    check_options(insertion, normals, degree, tolerance, control_points)
    mesh = read_fe(path, displacement=displacement, scale=scale, step=step)
    timings = {"read": time.perf_counter() - t0}
    return reconstruct_mesh(mesh, face_array=face_array, feature_angle=feature_angle,
                            insertion=insertion, level=level, normals=normals, degree=degree,
                            tolerance=tolerance, control_points=control_points,
                            progress=progress, timings=timings, jobs=jobs)
