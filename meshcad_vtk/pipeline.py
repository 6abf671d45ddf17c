"""FE result -> faces -> fitted B-spline faces -> B-rep -> STEP, with per-face figures.

:func:`reconstruct` is the one entry point: a file, an :class:`FEMesh` or a VTK/pyvista
dataset in, a :class:`Reconstruction` out. It is built from the pieces in core/ (faces;
the fits, :mod:`meshcad_vtk.core.model`), io/ (reading and writing), cad/ (the B-rep and
STEP, loaded lazily) and vtk/ (datasets, loaded lazily). A face that fails is reported
with its status and reason, and the others carry on.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass


from ._files import json_default
from ._version import __version__
from .core.model import Model, fit_faces, mesh_volume
from .core.options import FitOptions
from .core.topology.faces import faces_from_mesh
from .core.topology.mesh import FEMesh
from .errors import InputError, MeshcadError

__all__ = ["reconstruct", "Reconstruction", "morph", "Morph"]


@dataclass
class Reconstruction(Model):
    """The result of :func:`reconstruct`: a :class:`~meshcad_vtk.core.model.Model` (faces
    with their surfaces, statuses and figures) with its B-rep, STEP file and viewers.

    Attributes
    ----------
    mesh : FEMesh
    faces : list of FaceResult
        Per FE face: its surface (``.surface``), status, reason and figures.
    options : FitOptions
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

    @property
    def surfaces(self):
        """The fitted surface of every face (:class:`BSplineSurface`, None where the face
        failed), in face order."""
        return [f.surface for f in self.faces]

    def report(self):
        """The JSON-ready report (schema in the README)."""
        ok = [f for f in self.faces if f.ok]
        worst = max((f.deviation.max_dist for f in ok if f.deviation), default=None)
        worst_fit = max((f.deviation.fit_max_dist for f in ok if f.deviation), default=None)
        return {
            "tool": "meshcad",
            "version": __version__,
            "input": os.path.basename(self.mesh.source) if self.mesh.source else "",
            "displacement": self.mesh.displacement,
            "scale": self.mesh.scale,
            "units": getattr(self, "units", None),
            "units_from": getattr(self, "units_from", None),
            "options": self.options.as_dict(),
            "model": {
                **self._model(),
                "fe_faces": len(self.faces),
                "faces_ok": len(self.faces) - len(self.failed),
                "faces_failed": len(self.failed),
                "tolerance_missed": sum(1 for f in ok if not f.tolerance_met),
                "fit_max_dist": worst_fit,
                "chordal_max_dist": worst,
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
            return {"valid": None, "solids": None, "shells": None, "cavities": None,
                    "faces": len(self.faces),
                    "max_edge_tolerance": None, "max_edge_tolerance_rel": None,
                    "volume": None, "mesh_volume": mesh_volume(self.faces)}
        tol = self.step["max_edge_tolerance"] if self.step else b.max_edge_tolerance
        return {"valid": b.valid, "solids": b.solids, "shells": b.shells,
                "cavities": b.cavities, "faces": b.faces,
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
        self.units = units
        return self.step

    def to_vtk(self, *, samples=None):
        """The fitted faces as a ``vtkMultiBlockDataSet``: one ``vtkPolyData`` block per
        face, named ``face_<id>``, with point arrays ``deviation`` and ``face_id`` and the
        face's status, reason and figures as field data."""
        from .vtk.convert import multiblock, polydata

        out = []
        for name, p, t, arrays, fr in self.face_blocks(samples=samples):
            d = fr.as_dict()
            meta = {k: d[k] for k in ("status", "reason", "fit_mean_dist", "fit_mrms",
                                      "fit_max_dist", "chordal_mean_dist", "chordal_mrms",
                                      "chordal_max_dist") if d[k] is not None}
            out.append((name, polydata(p, t, point_data=arrays, field_data=meta)))
        return multiblock(out)

    def to_pyvista(self, *, samples=None):
        """The fitted faces as a ``pyvista.MultiBlock``, one block per face (``face_<id>``):
        the surface sampled with point arrays ``deviation`` and ``face_id``, and in field
        data the B-spline and the face's mesh (the layout of the VTK ``FitFaces`` filter,
        which :func:`meshcad_vtk.vtk.convert.model_from_blocks` reads back)."""
        import pyvista

        from .vtk.convert import fit_blocks

        return pyvista.wrap(fit_blocks(self, samples=samples))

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

        atomic_write_text(path, json.dumps(self.report(), indent=2, default=json_default))

    def write_vtk(self, path, *, samples=None):
        """Write the sampled faces (point arrays ``deviation``, ``face_id``) as .vtu/.vtk."""
        from .io.write import write_surface

        pts, tris, data = self.sampled(samples=samples)
        write_surface(path, pts, tris, point_data=data)




def _mesh_of(source, displacement, scale, step):
    """The FEMesh of a path, an FEMesh, or a VTK/pyvista dataset."""
    if isinstance(source, (str, os.PathLike)):
        from .io import read_fe

        return read_fe(source, displacement=displacement, scale=scale, step=step)
    if step is not None:
        raise InputError("step applies to a file; a mesh in memory is one state.")
    if isinstance(source, FEMesh):
        if displacement is not None or scale != 1.0:
            raise InputError("displacement and scale apply to a file or a dataset; an FEMesh "
                             "is already deformed.")
        return source
    from .vtk import convert

    if convert.is_dataset(source):
        return convert.fe_mesh(source, displacement=displacement, scale=scale)
    raise InputError(f"source must be a file name, an FEMesh or a pyvista/VTK dataset, got "
                     f"{type(source).__name__}.")


def reconstruct(source, options=None, *, displacement=None, scale=1.0, step=None,
                progress=None, **overrides):
    """Find the CAD faces of an FE result and fit a B-spline surface to every one.

    Parameters
    ----------
    source : str, path-like, FEMesh, or a VTK / pyvista dataset
        An FE result file (.vtu, .vtk, .msh, .inp, .med, .xdmf, .frd, Exodus), read by
        :func:`meshcad_vtk.read_fe`; a mesh already read; or a dataset, whose cell
        arrays and ``cell_set:NAME`` arrays carry the tags.
    options : FitOptions or dict, optional
        The job's options (:data:`meshcad_vtk.core.options.OPTIONS` lists them, with
        their defaults and ranges).
    displacement : str, optional
        The point field to add to the coordinates; default None detects one
        (:func:`meshcad_vtk.read_fe`); ``"none"``: the coordinates as they are.
    scale : float
        Factor on the displacement.
    step : int, optional
        Time step of a file, 0-based; default the last.
    progress : callable(fraction, message), optional
    **overrides
        Options by name, over ``options``: ``reconstruct(path, tolerance=0.01)``.

    Returns
    -------
    Reconstruction
        ``.faces``, ``.surfaces``, ``.report()``, ``.build_brep()``, ``.write_step()``,
        ``.write_vtm()``, ``.to_pyvista()``.

    Raises
    ------
    InputError
        A bad option (before anything is read), or a bad source.
    MeshReadError, FieldError, MeshTopologyError
        From reading the file.
    """
    t0 = time.perf_counter()
    # Options first, so a typo fails before a long read.
    opts = FitOptions.of(options, **overrides)
    mesh = _mesh_of(source, displacement, scale, step)
    timings = {"read": time.perf_counter() - t0}
    t1 = time.perf_counter()
    faces = faces_from_mesh(mesh, face_array=opts.face_array, feature_angle=opts.feature_angle,
                            curvature_split=opts.curvature_split)
    timings["faces"] = time.perf_counter() - t1
    return Reconstruction.of(fit_faces(faces, mesh, opts, progress=progress, timings=timings))


# --------------------------------------------------------------------------------------
# morph: the original CAD moved by the FE displacement (issue 11; the work is cad.morph)
# --------------------------------------------------------------------------------------
def __getattr__(name):
    # Morph lives with OCCT (cad.morph), which loading the pipeline must not load.
    if name == "Morph":
        from .cad.morph import Morph

        return Morph
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def morph(cad, source, *, displacement=None, scale=1.0, step=None, tolerance=None,
          progress=None):
    """Move a CAD model's own faces by an FE result's displacement.

    Parameters
    ----------
    cad : str or path-like
        The CAD the mesh was made from (STEP).
    source : str, path-like, FEMesh, or a VTK / pyvista dataset
        An FE result with its undeformed coordinates and a displacement field.
    displacement, scale, step
        As for :func:`reconstruct`.
    tolerance : float, optional
        Fit tolerance of the morphed surfaces against the displaced CAD samples; default
        1e-5 of the CAD's diagonal.
    progress : callable(fraction, message), optional

    Returns
    -------
    meshcad_vtk.cad.morph.Morph
        ``.morphed.shape`` (the OCCT shape), ``.faces``, ``.report()``,
        ``.write_step(path)``, ``.write_report(path)``.

    Raises
    ------
    InputError
        No displacement in the file (a deformed mesh alone is for :func:`reconstruct`),
        or a mesh that does not lie on the CAD (another part, offset, or another unit:
        the message says which factor fits).
    """
    from .cad.morph import morph_mesh

    t0 = time.perf_counter()
    mesh = _mesh_of(source, displacement, scale, step)
    return morph_mesh(cad, mesh, tolerance=tolerance, progress=progress,
                      read_time=time.perf_counter() - t0)
