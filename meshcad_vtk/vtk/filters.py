"""The meshcad job as VTK algorithms (``VTKPythonAlgorithmBase``), for plain VTK pipelines
and for the ParaView plugin, which only decorates and forwards to them.

    FEReader -> BoundaryFaces -> [WaltonRefine] / FitFaces -> STEPWriter
    FEReader (or any reader) -> Reconstruct (the two in one) -> STEPWriter
    FEReader (or any reader) -> MorphCAD (+ the original STEP) -> STEPWriter

Each filter is thin: it unpacks its input (:mod:`meshcad_vtk.vtk.convert`), calls the
library (io, core, and cad in the writer), and packs the result. Options are setters that validate
(raising :class:`~meshcad_vtk.errors.InputError`) and call ``Modified()`` only when the
value changes. Problems reach the user as VTK errors through ``vtkOutputWindow`` (ParaView's
Output Messages) naming the file or the face and the reason; library warnings become VTK
warnings. Long work reports ``UpdateProgress``. OCCT (``cad/``) is loaded by the writer
only, when it writes.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import traceback
import warnings

import numpy as np
from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
from vtkmodules.vtkCommonCore import vtkCommand, vtkOutputWindow
from vtkmodules.vtkCommonDataModel import (vtkDataObject, vtkDataSet, vtkMultiBlockDataSet,
                                           vtkPolyData, vtkUnstructuredGrid)
from vtkmodules.vtkCommonExecutionModel import vtkAlgorithm, vtkStreamingDemandDrivenPipeline

from ..core.options import OPTIONS, FitOptions
from ..errors import InputError, MeshcadError
from . import convert

__all__ = ["FEReader", "BoundaryFaces", "WaltonRefine", "FitFaces", "Reconstruct", "MorphCAD",
           "STEPWriter", "STEP_EXTENSIONS", "CAD_EXTENSIONS", "SCHEMAS", "UNITS", "OPTIONS"]

#: File extensions the STEP writer takes.
STEP_EXTENSIONS = (".step", ".stp")
#: STEP schemas and units (as cad.step; repeated here so that the setters need no OCCT).
SCHEMAS = ("ap214", "ap242")
UNITS = ("mm", "m", "in")
_SDDP = vtkStreamingDemandDrivenPipeline
# Message tag of the multiblock sent to rank 0 by STEPWriter under MPI.
_GATHER_TAG = 48217


class _Algorithm(VTKPythonAlgorithmBase):
    """Shared machinery: change-aware setters, VTK errors and warnings, library calls."""

    def _set(self, attr, value):
        if getattr(self, attr) != value:
            setattr(self, attr, value)
            self.Modified()

    def _message(self, text):
        """One line (Output Messages shows each message as a row); a traceback, the one
        text that must keep its lines, comes after a blank line and is left alone."""
        head, sep, tail = str(text).partition("\n\n")
        return f"{type(self).__name__}: {' '.join(head.split())}{sep}{tail}"

    def _error(self, text):
        """Report a VTK error (as vtkErrorMacro: to an ErrorEvent observer if there is
        one, else to the output window, which ParaView shows in Output Messages)."""
        msg = self._message(text)
        if self.HasObserver(vtkCommand.ErrorEvent):
            try:
                self.InvokeEvent(vtkCommand.ErrorEvent, msg)
                return
            except TypeError:  # a VTK whose Python InvokeEvent takes no call data
                pass
        if vtkOutputWindow.GetGlobalWarningDisplay():
            vtkOutputWindow.GetInstance().DisplayErrorText(f"ERROR: {msg}\n")

    def _warning(self, text):
        msg = self._message(text)
        if self.HasObserver(vtkCommand.WarningEvent):
            try:
                self.InvokeEvent(vtkCommand.WarningEvent, msg)
                return
            except TypeError:
                pass
        if vtkOutputWindow.GetGlobalWarningDisplay():
            vtkOutputWindow.GetInstance().DisplayWarningText(f"Warning: {msg}\n")

    def _call(self, fn, *args, **kw):
        """Run ``fn``; library warnings become VTK warnings. Returns (ok, value); a
        MeshcadError becomes a VTK error (its message names the file/face and what to
        do)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UserWarning)
            try:
                value = fn(*args, **kw)
                ok = True
            except MeshcadError as exc:
                self._error(str(exc))
                value, ok = None, False
            except Exception as exc:  # noqa: BLE001 -- a bug must still reach the user
                # The traceback goes with it (as pyvista's algorithms do): VTK would
                # otherwise swallow the reason into "returned failure".
                self._error(f"unexpected {type(exc).__name__}: {exc}\n\n{traceback.format_exc()}")
                value, ok = None, False
        for w in caught:
            self._warning(str(w.message))
        return ok, value

    def _produce(self, out_info, cls, fn, inp, text):
        """RequestData's common course: ``fn(inp)`` through :meth:`_call`, its result
        into the output (a ``cls``), progress from 0 to 1."""
        self._progress(0.0, text)
        ok, out = self._call(fn, inp)
        if not ok:
            return 0
        _output(cls, out_info).ShallowCopy(out)
        self._progress(1.0)
        return 1

    def _progress(self, fraction, text=None):
        if text:
            self.SetProgressText(text)
        self.UpdateProgress(float(min(max(fraction, 0.0), 1.0)))


# --------------------------------------------------------------------------------------
# Validation helpers (setters)
# --------------------------------------------------------------------------------------
def _check_str(value, what):
    if not isinstance(value, str):
        raise InputError(f"{what} must be a string, got {value!r}.")
    return value


def _check_real(value, what, *, lo=None, hi=None, lo_open=False, hi_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise InputError(f"{what} must be a finite number, got {value!r}.")
    v = float(value)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise InputError(f"{what} must be {'>' if lo_open else '>='} {lo}, got {value!r}.")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise InputError(f"{what} must be {'<' if hi_open else '<='} {hi}, got {value!r}.")
    return v


def _check_choice(value, choices, what):
    if value not in choices:
        raise InputError(f"{what}={value!r} is unknown; choose one of {', '.join(choices)}.")
    return value


def _from_vtk(opt, value):
    """A VTK property value as the option takes it: the "automatic" 0 or "" of a VTK
    property (which has no None) becomes None, and Level 0 becomes "centroid"."""
    if value is None:
        raise InputError(f"{opt.vtk_name}: give a value (VTK properties have no None; "
                         f"{opt.vtk_auto!r} stands for automatic where there is one).")
    if opt.vtk_auto is not None and not isinstance(value, bool) and value == opt.vtk_auto:
        if opt.kind == "level":
            return "centroid"
        if opt.kind == "name" or isinstance(value, numbers.Real):
            return None
    if opt.kind == "level" and isinstance(value, str):
        raise InputError(f"{opt.vtk_name} must be an integer (0 = one point per triangle, at "
                         f"its centroid), got {value!r}.")
    return value


def _to_vtk(opt, value):
    """The inverse of :func:`_from_vtk`, for the getters."""
    if value is None or (opt.kind == "level" and value == "centroid"):
        return opt.vtk_auto
    return value


class _Options:
    """The ``Set<Name>``/``Get<Name>`` pair of every option a filter carries (its
    ``CARRIES``, names of :data:`OPTIONS`), made from the option's description: each
    setter checks its value and calls ``Modified()`` only on a change; 0 (or "") stands
    for "automatic" where an option has one. :meth:`_fit_options` gives them as one
    :class:`FitOptions`, where combinations are checked."""

    CARRIES = ()

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        for name in cls.__dict__.get("CARRIES", ()):
            opt = OPTIONS[name]
            setattr(cls, f"Set{opt.vtk_name}", _option_setter(opt))
            setattr(cls, f"Get{opt.vtk_name}", _option_getter(opt))

    def _init_options(self):
        self._options = {name: OPTIONS[name].default for name in self.CARRIES}

    def _fit_options(self, **more):
        """The carried options (and ``more``) as a FitOptions; InputError on a bad pair."""
        return FitOptions.of({**more, **self._options})


def _option_setter(opt):
    def setter(self, value):
        try:
            v = opt.check(_from_vtk(opt, value))
        except InputError as exc:
            raise InputError(f"{opt.vtk_name}: {exc}") from None
        if self._options[opt.name] != v:
            self._options[opt.name] = v
            self.Modified()

    setter.__name__ = f"Set{opt.vtk_name}"
    setter.__doc__ = f"{opt.help}" + (f" 0 (or \"\"): automatic, {opt.auto}."
                                      if opt.vtk_auto is not None else "")
    return setter


def _option_getter(opt):
    def getter(self):
        return _to_vtk(opt, self._options[opt.name])

    getter.__name__ = f"Get{opt.vtk_name}"
    getter.__doc__ = f"The {opt.vtk_name} option (see Set{opt.vtk_name})."
    return getter


def _output(cls, out_info):
    return cls.GetData(out_info, 0)


class _Displacement:
    """The Displacement (point field name) and Scale (> 0) options of a filter that
    deforms: FEReader ("" = detect the file's field) and BoundaryFaces ("" = none: its
    input is taken as shown; a name adds that point array of the input, for meshes
    opened by ParaView's own readers)."""

    def SetDisplacement(self, name):
        self._set("_displacement", _check_str(name, "Displacement"))

    def GetDisplacement(self):
        return self._displacement

    def SetScale(self, scale):
        self._set("_scale", _check_real(scale, "Scale", lo=0.0, lo_open=True))

    def GetScale(self):
        return self._scale


# --------------------------------------------------------------------------------------
# FEReader
# --------------------------------------------------------------------------------------
class FEReader(_Displacement, _Algorithm):
    """FE result file -> ``vtkUnstructuredGrid`` (deformed), through
    :func:`meshcad_vtk.io.read_fe`: .vtu/.vtk, .msh, .inp, .med, .xdmf (time series),
    .frd, Exodus II.

    Output: the deformed points; every volume and surface cell (VTK cell types); point
    arrays (the fields, the displacement among them); cell arrays (gmsh:physical,
    gmsh:geometrical, face_id, exodus:block_id, ...; cell sets as ``cell_set:NAME``
    0/1 arrays), so that :class:`BoundaryFaces` finds the file's face tags
    (:func:`convert.unstructured_grid`). A file with several steps reports them as
    TIME_STEPS / TIME_RANGE; the step is picked from UPDATE_TIME_STEP (the last step
    at or before the requested time), the last step without a time request.

    Properties: FileName (str), Displacement (str, "" = auto-detect), Scale (float > 0).
    """

    def __init__(self):
        super().__init__(nInputPorts=0, nOutputPorts=1, outputType="vtkUnstructuredGrid")
        self._file_name = ""
        self._displacement = ""
        self._scale = 1.0
        self._times = [0.0]
        self._fields = None  # (path, mtime) -> point-field names

    def SetFileName(self, name):
        from ..io import SUPPORTED_EXTENSIONS

        name = os.fspath(name) if isinstance(name, os.PathLike) else name
        _check_str(name, "FileName")
        ext = os.path.splitext(name)[1].lower()
        if name and ext not in SUPPORTED_EXTENSIONS:
            raise InputError(f"FileName {name!r}: unknown extension {ext or '(none)'!r}; "
                             f"supported: {', '.join(SUPPORTED_EXTENSIONS)}.")
        self._set("_file_name", name)

    def GetFileName(self):
        return self._file_name

    def GetTimeSteps(self):
        """The step times of the file (after the pipeline's information pass)."""
        return list(self._times)

    def GetPointFieldNames(self):
        """Names of the file's 2- and 3-component point fields (displacement
        candidates), from the file's header (:func:`meshcad_vtk.io.point_fields`), once
        per file version."""
        from ..io import point_fields

        if not self._file_name or not os.path.isfile(self._file_name):
            return []
        key = (self._file_name, os.path.getmtime(self._file_name))
        if self._fields is None or self._fields[0] != key:
            ok, fields = self._call(point_fields, self._file_name)
            names = [] if not ok else sorted(n for n, c in fields.items() if c in (2, 3))
            self._fields = (key, names)
        return list(self._fields[1])

    def _check_file(self):
        if not self._file_name:
            self._error("no FileName set.")
            return False
        return True

    def RequestInformation(self, request, in_info, out_info):
        from ..io import time_steps

        if not self._check_file():
            return 0
        ok, times = self._call(time_steps, self._file_name)
        if not ok:
            return 0
        if len(times) > 1 and not np.all(np.diff(times) > 0):
            self._warning(f"{self._file_name}: the step times {times} do not increase; the "
                          "steps are numbered 0, 1, ... instead.")
            times = [float(k) for k in range(len(times))]
        self._times = times
        info = out_info.GetInformationObject(0)
        info.Remove(_SDDP.TIME_STEPS())
        info.Remove(_SDDP.TIME_RANGE())
        if len(times) > 1:
            info.Set(_SDDP.TIME_STEPS(), times, len(times))
            info.Set(_SDDP.TIME_RANGE(), [times[0], times[-1]], 2)
        # Every piece gets the whole mesh (FitFaces splits the faces across processes).
        info.Set(vtkAlgorithm.CAN_HANDLE_PIECE_REQUEST(), 1)
        return 1

    def _step(self, info):
        times = self._times
        if len(times) < 2:
            return None
        if not info.Has(_SDDP.UPDATE_TIME_STEP()):
            return len(times) - 1
        t = info.Get(_SDDP.UPDATE_TIME_STEP())
        eps = 1e-12 * max(1.0, abs(times[-1] - times[0]))
        return int(np.clip(np.searchsorted(times, t + eps, side="right") - 1, 0, len(times) - 1))

    def RequestData(self, request, in_info, out_info):
        from ..io import read_fe

        if not self._check_file():
            return 0
        info = out_info.GetInformationObject(0)
        k = self._step(info)
        self._progress(0.0, "reading")
        ok, mesh = self._call(read_fe, self._file_name, displacement=self._displacement or None,
                              scale=self._scale, step=k)
        if not ok:
            return 0
        self._progress(0.7, "converting")
        out = _output(vtkUnstructuredGrid, out_info)
        out.ShallowCopy(convert.unstructured_grid(mesh))
        if k is not None:
            out.GetInformation().Set(vtkDataObject.DATA_TIME_STEP(), self._times[k])
        self._progress(1.0)
        return 1


# --------------------------------------------------------------------------------------
# BoundaryFaces
# --------------------------------------------------------------------------------------
#: The options that decide the faces (BoundaryFaces'), carried on to the fit.
PARTITION_OPTIONS = ("face_array", "feature_angle", "curvature_split")


class _Faces:
    """The faces of :class:`BoundaryFaces` and :class:`Reconstruct`."""

    def RequestInformation(self, request, in_info, out_info):
        # The input's candidate face arrays, for a panel's list (FaceArray).
        self._face_array_choices = convert.face_array_choices(vtkDataSet.GetData(in_info[0], 0))
        return 1

    def GetFaceArrayChoices(self):
        """The input's cell arrays that can hold a face id, tags first, in natural order
        (:func:`convert.face_array_choices`), as of the last pipeline information pass."""
        return list(getattr(self, "_face_array_choices", []))

    def _faces(self, inp, *, share=1.0):
        """The input's boundary split into faces, as polydata; progress up to ``share``."""
        from ..core.topology.boundary import boundary_surface
        from ..core.topology.faces import partition

        # Again here: information ran before the input's first data existed.
        self._face_array_choices = convert.face_array_choices(inp)
        opts = self._fit_options()
        mesh = convert.fe_mesh(inp, displacement=self._displacement or None, scale=self._scale)
        boundary = boundary_surface(mesh)
        self._progress(0.3 * share, "faces")
        labels, names = partition(boundary, mesh, face_array=opts.face_array,
                                  feature_angle=opts.feature_angle,
                                  curvature_split=opts.curvature_split)
        out = convert.boundary_polydata(mesh, boundary, labels, names)
        convert.set_field(out.GetFieldData(), "partition", json.dumps(
            {name: getattr(opts, name) for name in PARTITION_OPTIONS}))
        return out


class BoundaryFaces(_Faces, _Options, _Displacement, _Algorithm):
    """Volume or shell mesh (any ``vtkDataSet``) -> its boundary triangles with CAD face
    ids (``vtkPolyData``), through :mod:`meshcad_vtk.core.topology.faces`.

    Faces from the mesh's tags (the cell array FaceArray, else gmsh:geometrical /
    gmsh:physical / cell sets on the surface cells), else region growing with the
    dihedral FeatureAngle and, with CurvatureSplit, a split where the curvature jumps.

    The displacement: Displacement "" (the default) detects one among the input's point
    arrays, as :func:`meshcad_vtk.read_fe` does, unless the input is already deformed
    (FEReader's output says so in its field data); "none" takes the points as they are;
    a name adds that point array, times Scale.

    Output: cell array ``face_id``; point array ``boundary_index`` (index in the core
    Boundary) and the input's point arrays; field data ``face_ids`` / ``face_names``
    and the partition options (see :func:`convert.boundary_polydata`).

    Properties: FaceArray, FeatureAngle, CurvatureSplit (:data:`OPTIONS`), Displacement,
    Scale.
    """

    CARRIES = PARTITION_OPTIONS

    def __init__(self):
        super().__init__(nInputPorts=1, inputType="vtkDataSet", nOutputPorts=1,
                         outputType="vtkPolyData")
        self._init_options()
        self._displacement = ""
        self._scale = 1.0

    def RequestData(self, request, in_info, out_info):
        return self._produce(out_info, vtkPolyData, self._faces,
                             vtkDataSet.GetData(in_info[0], 0), "boundary")




def _partition_options(pd):
    meta = convert.field_dict(pd)
    try:
        return json.loads(meta["partition"]) if isinstance(meta.get("partition"), str) else {}
    except ValueError:
        return {}


# --------------------------------------------------------------------------------------
# WaltonRefine
# --------------------------------------------------------------------------------------
class WaltonRefine(_Options, _Algorithm):
    """Faces (polydata with ``face_id``) -> each face's nodes and inserted points, as
    :func:`meshcad_vtk.core.model.fit_face` fits them (Walton insertion with jet normals,
    one Loop step, or the nodes only).

    Output: a point cloud (one vertex cell per point) with point arrays ``inserted``
    (uint8, 1 for an inserted point) and ``face_id``. Nodes on a face border appear once
    per face.

    Properties: Insertion, Level (0: one point per triangle, at its centroid; k >= 2: the
    order-k lattice of each triangle), Normals (:data:`OPTIONS`).
    """

    CARRIES = ("insertion", "level", "normals")

    def __init__(self):
        super().__init__(nInputPorts=1, inputType="vtkPolyData", nOutputPorts=1,
                         outputType="vtkPolyData")
        self._init_options()

    def RequestData(self, request, in_info, out_info):
        from ..core.model import face_points

        inp = vtkPolyData.GetData(in_info[0], 0)
        ok, got = self._call(convert.faces_from_polydata, inp)
        if not ok:
            return 0
        faces, _ = got
        ok, opts = self._call(self._fit_options)
        if not ok:
            return 0
        pts, ins, fid = [], [], []
        n = max(len(faces), 1)
        for i, face in enumerate(faces):  # loop over faces
            self._progress(i / n, f"face {face.id}")
            try:
                p, m = face_points(face, opts)
            except (MeshcadError, ValueError, RuntimeError, IndexError, np.linalg.LinAlgError) as exc:
                self._error(f"face {face.id}{_label(face)}: insertion failed: "
                            f"{type(exc).__name__}: {exc}")
                continue
            pts.append(p)
            ins.append(m.astype(np.uint8))
            fid.append(np.full(len(p), face.id, dtype=np.int64))
        cat = (lambda a, shape, dt: np.concatenate(a) if a else np.zeros(shape, dt))
        out = convert.point_cloud(cat(pts, (0, 3), float),
                                  point_data={"inserted": cat(ins, 0, np.uint8),
                                              "face_id": cat(fid, 0, np.int64)})
        _output(vtkPolyData, out_info).ShallowCopy(out)
        self._progress(1.0)
        return 1


def _label(face):
    return f" ({face.name})" if getattr(face, "name", None) else ""


# --------------------------------------------------------------------------------------
# FitFaces
# --------------------------------------------------------------------------------------
class _Fitting:
    """The fit of :class:`FitFaces` and :class:`Reconstruct`: faces polydata in, fitted
    blocks out, this MPI piece's share of the faces."""

    def _fit_request(self, inp, out_info, *, faces=None):
        """RequestData's course: ``faces`` (a callable making the faces polydata from
        ``inp``, for Reconstruct) then the fit, into the output multiblock."""
        info = out_info.GetInformationObject(0)
        piece = info.Get(_SDDP.UPDATE_PIECE_NUMBER()) if info.Has(_SDDP.UPDATE_PIECE_NUMBER()) else 0
        pieces = (info.Get(_SDDP.UPDATE_NUMBER_OF_PIECES())
                  if info.Has(_SDDP.UPDATE_NUMBER_OF_PIECES()) else 1)
        self._progress(0.0, "faces")
        start = 0.0
        if faces is not None:
            ok, inp = self._call(faces, inp)
            if not ok:
                return 0
            start = 0.1
        ok, mb = self._call(self._fit, inp, int(piece), max(int(pieces), 1), start)
        if not ok:
            return 0
        _output(vtkMultiBlockDataSet, out_info).ShallowCopy(mb)
        self._progress(1.0)
        return 1

    def _jobs_here(self, jobs):
        """``jobs``, or 1 where spawned workers cannot start (inside the ParaView GUI the
        interpreter is the paraview binary, which spawn would launch); automatic (None)
        stays automatic where they can."""
        if jobs is not None and jobs <= 1:
            return 1
        import multiprocessing.spawn as spawn

        exe = os.path.basename(os.fsdecode(spawn.get_executable() or ""))
        if not exe.lower().startswith("python"):
            if jobs is None:
                return 1
            self._warning(f"Jobs={jobs} needs a Python interpreter to spawn workers, "
                          f"but this process runs {exe!r}; fitting in one process "
                          "(multiprocessing.set_executable can name one).")
            return 1
        return jobs

    def _fit(self, inp, piece, pieces, start=0.0):
        from ..core.model import deal, fit_faces

        faces, mesh = convert.faces_from_polydata(inp)
        opts = self._fit_options(**_partition_options(inp))
        opts = opts.replace(jobs=self._jobs_here(opts.jobs))
        span = 0.9 - max(start, 0.05)
        kw = dict(progress=lambda f, text: self._progress(max(start, 0.05) + span * f, text))
        ids = [f.id for f in faces]
        # Under MPI each rank fits its share, with the edge curves of the whole model, so
        # that each face comes out as in one process; shares dealt by triangle count, the
        # fit's cost.
        share = deal([len(f.triangles) for f in faces], pieces)[piece] if pieces > 1 else None
        rec = fit_faces(faces, mesh, opts, share=share, **kw)
        self.model = rec
        for fr in rec.failed:
            self._error(f"face {fr.id}{_label(fr)}: fit failed: {fr.reason}")
        self._progress(0.9, "sampling")
        mb = convert.fit_blocks(rec, face_ids=ids)
        # Which piece (the MPI rank, under pvbatch) fitted each face.
        for i in range(mb.GetNumberOfBlocks()):
            block = mb.GetBlock(i)
            if block is not None:
                convert.set_field(block.GetFieldData(), "rank", np.array([piece], dtype=np.int64))
        return mb



class FitFaces(_Fitting, _Options, _Algorithm):
    """Faces (polydata with ``face_id`` from :class:`BoundaryFaces`) -> fitted B-spline
    faces, a ``vtkMultiBlockDataSet`` with one block per face named ``face_<id>``.

    The faces are rebuilt from the polydata (:func:`convert.faces_from_polydata`) and
    fitted by :func:`meshcad_vtk.core.model.fit_faces`, as the command line fits
    them (edge curves first, each face fitted to its own). Each block is the face's
    surface sampled over its trimmed domain (Samples per triangle edge) with point arrays
    ``deviation`` and ``face_id``; its field data hold the B-spline, the status and
    figures, and the face's mesh and loops (:data:`convert.BLOCK_FIELDS`), and the
    multiblock's the edge curves, so that :class:`STEPWriter` builds the B-rep without
    refitting. A face that fails is reported as a VTK error naming it and why; its block
    then has no points.

    Under MPI (UPDATE_NUMBER_OF_PIECES > 1) each piece fits its share of the faces,
    dealt by size (:func:`~meshcad_vtk.core.model.deal`); the other slots are left
    empty, and STEPWriter gathers them on rank 0.

    Properties: Insertion, Level, Normals, Degree, Tolerance (0: automatic),
    ControlPoints (0: grow to the tolerance), Smoothing, Samples (0: by face density),
    Jobs (:data:`OPTIONS`).
    """

    CARRIES = ("insertion", "level", "normals", "degree", "tolerance", "control_points",
               "smoothing", "samples", "jobs")

    def __init__(self):
        super().__init__(nInputPorts=1, inputType="vtkPolyData", nOutputPorts=1,
                         outputType="vtkMultiBlockDataSet")
        self._init_options()
        self.model = None  # the last core Model (this process's faces)

    def RequestData(self, request, in_info, out_info):
        return self._fit_request(vtkPolyData.GetData(in_info[0], 0), out_info)


# --------------------------------------------------------------------------------------
# Reconstruct: the whole job in one filter
# --------------------------------------------------------------------------------------
class Reconstruct(_Fitting, _Faces, _Options, _Displacement, _Algorithm):
    """FE result (any ``vtkDataSet``: FEReader's output, or another reader's with its
    displacement) -> fitted B-spline faces, in one filter: :class:`BoundaryFaces` then
    :class:`FitFaces` with the same code, so its output is theirs chained, block for
    block (a test holds it), and :class:`STEPWriter` writes it.

    Properties: every option of the two (:data:`OPTIONS`: FaceArray, FeatureAngle,
    CurvatureSplit, Insertion, Level, Normals, Degree, Tolerance, ControlPoints,
    Smoothing, Samples, Jobs), Displacement and Scale.
    """

    CARRIES = BoundaryFaces.CARRIES + FitFaces.CARRIES

    def __init__(self):
        super().__init__(nInputPorts=1, inputType="vtkDataSet", nOutputPorts=1,
                         outputType="vtkMultiBlockDataSet")
        self._init_options()
        self._displacement = ""
        self._scale = 1.0
        self.model = None  # the last core Model (this process's faces)

    def RequestData(self, request, in_info, out_info):
        return self._fit_request(vtkDataSet.GetData(in_info[0], 0), out_info,
                                 faces=lambda inp: self._faces(inp, share=0.1))


# --------------------------------------------------------------------------------------
# MorphCAD
# --------------------------------------------------------------------------------------
#: File extensions MorphCAD takes for the CAD (as cad.step.CAD_EXTENSIONS; repeated so
#: that the setter needs no OCCT).
CAD_EXTENSIONS = (".step", ".stp", ".igs", ".iges", ".brep", ".brp")


class MorphCAD(_Displacement, _Algorithm):
    """FE result (any ``vtkDataSet`` with a displacement) + the CAD it was meshed from ->
    the CAD's own faces moved by the displacement (:func:`meshcad_vtk.cad.morph.morph_mesh`),
    as a ``vtkMultiBlockDataSet`` with one block per CAD face (``face_<id>``, the CAD's
    face order), point arrays ``deviation`` (to the deformed FE boundary) and ``face_id``
    (:func:`convert.morph_blocks`). The multiblock carries the morphed shape, so
    :class:`STEPWriter` writes it as it is, with the CAD's face names.

    The input is FEReader's output (deformed, its displacement field recovered) or a
    dataset from another reader (undeformed, with a displacement point array: Displacement
    names it, "" detects U, DISP, displacement, ...). The topology is the CAD's at every
    time step; the CAD is read once per file version.

    Properties: CADFileName (STEP, IGES or BREP), Displacement, Scale (> 0), Tolerance (the
    morphed faces against the displaced CAD; 0: 1e-5 of the CAD's diagonal).
    """

    def __init__(self):
        super().__init__(nInputPorts=1, inputType="vtkDataSet", nOutputPorts=1,
                         outputType="vtkMultiBlockDataSet")
        self._cad = ""
        self._displacement = ""
        self._scale = 1.0
        self._tolerance = 0.0
        self.morph = None  # the last cad.morph.Morph

    def SetCADFileName(self, name):
        name = os.fspath(name) if isinstance(name, os.PathLike) else name
        _check_str(name, "CADFileName")
        ext = os.path.splitext(name)[1].lower()
        if name and ext not in CAD_EXTENSIONS:
            raise InputError(f"CADFileName {name!r}: the CAD must be STEP (.step, .stp), IGES "
                             "(.igs, .iges) or BREP (.brep).")
        self._set("_cad", name)

    def GetCADFileName(self):
        return self._cad

    def SetTolerance(self, tolerance):
        self._set("_tolerance", _check_real(tolerance, "Tolerance", lo=0.0))

    def GetTolerance(self):
        return self._tolerance

    def RequestData(self, request, in_info, out_info):
        if not self._cad:
            self._error("no CADFileName set: name the STEP file the mesh was made from.")
            return 0
        inp = vtkDataSet.GetData(in_info[0], 0)
        if inp is None:
            self._error("the input is not a vtkDataSet; connect an FE result.")
            return 0
        return self._produce(out_info, vtkMultiBlockDataSet, self._morph, inp, "morph")

    def _morph(self, inp):
        from ..cad.morph import morph_mesh, shape_to_text  # OCCT only here

        mesh = convert.fe_mesh(inp, displacement=self._displacement or None, scale=self._scale)
        res = morph_mesh(self._cad, mesh, tolerance=self._tolerance or None,
                         progress=lambda f, text="": self._progress(0.9 * f, text))
        self.morph = res
        for f in res.failed:
            self._error(f"face {f.index + 1}{_label(f)}: the morph failed: {f.reason}")
        if res.problems:
            self._error(f"the morphed model is not valid: {'; '.join(res.problems)}")
        self._progress(0.95, "blocks")
        return convert.morph_blocks(res, shape_to_text(res.morphed.shape))


# --------------------------------------------------------------------------------------
# STEPWriter
# --------------------------------------------------------------------------------------
class STEPWriter(_Algorithm):
    """FitFaces' multiblock -> a STEP file (a sink: no output), through
    :func:`meshcad_vtk.cad.model.write_step`: the faces and surfaces are
    rebuilt from the blocks' field data (no refit), trimmed by the shared edge curves,
    sewn into solids, and written atomically; the file is read back and its face count
    checked. A face the kernel cannot build is reported as a VTK error (face and reason)
    and left out; the rest is written. Under MPI rank 0 gathers the blocks and writes.

    ``Write()`` (what ParaView calls) updates the pipeline and writes; it returns 1 on
    success, 0 on failure (the reason is a VTK error).

    Properties: FileName (.step or .stp), Schema ("ap214", "ap242"), Units ("mm", "m",
    "in": the unit the coordinates are in, declared in the file).
    """

    def __init__(self):
        super().__init__(nInputPorts=1, inputType="vtkMultiBlockDataSet", nOutputPorts=0)
        self._file_name = ""
        self._schema = "ap214"
        self._units = "mm"
        self._written = None

    def SetFileName(self, name):
        name = os.fspath(name) if isinstance(name, os.PathLike) else name
        _check_str(name, "FileName")
        ext = os.path.splitext(name)[1].lower()
        if name and ext not in STEP_EXTENSIONS:
            raise InputError(f"FileName {name!r}: a STEP file name ends in .step or .stp.")
        self._set("_file_name", name)

    def GetFileName(self):
        return self._file_name

    def SetSchema(self, schema):
        self._set("_schema", _check_choice(schema, SCHEMAS, "Schema"))

    def GetSchema(self):
        return self._schema

    def SetUnits(self, units):
        self._set("_units", _check_choice(units, UNITS, "Units"))

    def GetUnits(self):
        return self._units

    def GetFaceCount(self):
        """Faces in the last file written, as OCCT reads it back (0 before a write)."""
        return int(self._written["faces"]) if self._written else 0

    def GetResult(self):
        """The last write's ``{"faces", "max_edge_tolerance", "valid", "solids",
        "shells", "volume"}`` (None before a write, and on ranks other than 0). The model
        and its B-rep are not kept: a GUI session holds the writer after it wrote."""
        return dict(self._written) if self._written else None

    def RequestUpdateExtent(self, request, in_info, out_info):
        """Under MPI ask upstream for this rank's piece: FitFaces then fits only its
        share of the faces, and the blocks are gathered on rank 0 to write. (A sink's
        own request is piece 0 of 1 on every rank, which would refit every face.)"""
        try:
            from vtkmodules.vtkParallelCore import vtkMultiProcessController
        except ImportError:
            return 1
        ctrl = vtkMultiProcessController.GetGlobalController()
        if ctrl is not None and ctrl.GetNumberOfProcesses() > 1:
            info = in_info[0].GetInformationObject(0)
            info.Set(_SDDP.UPDATE_PIECE_NUMBER(), ctrl.GetLocalProcessId())
            info.Set(_SDDP.UPDATE_NUMBER_OF_PIECES(), ctrl.GetNumberOfProcesses())
        return 1

    def Write(self):
        self._written = None
        self._status = 0
        self.Modified()
        self.Update()
        return self._status

    def RequestData(self, request, in_info, out_info):
        self._status = 0
        if not self._file_name:
            self._error("no FileName set.")
            return 0
        mb = vtkMultiBlockDataSet.GetData(in_info[0], 0)
        if mb is None:
            self._error("the input is not a vtkMultiBlockDataSet; connect FitFaces.")
            return 0
        ok, mb = self._call(_gather, mb)
        if not ok:
            return 0
        if mb is None:  # not rank 0: the blocks went to rank 0, which writes
            self._status = 1
            return 1
        if convert.MORPH_SHAPE in convert.field_dict(mb):
            return self._write_morph(mb)
        self._progress(0.0, "faces")
        ok, rec = self._call(convert.model_from_blocks, mb)
        if not ok:
            return 0
        failed_before = {fr.id for fr in rec.failed}
        if len(failed_before) == len(rec.faces):
            self._error("no face was fitted, so there is no B-rep to write.")
            return 0
        self._progress(0.1, "B-rep")
        from ..cad.model import build_brep, write_step  # OCCT only when writing

        progress = lambda f, text: self._progress(0.1 + 0.7 * f, text)  # noqa: E731
        ok, brep = self._call(build_brep, rec, progress=progress)
        if not ok:
            return 0
        for fr in rec.faces:
            if fr.status == "failed" and fr.id not in failed_before:
                what = "is left out" if not fr.ok else "is kept, but the model is not valid"
                self._error(f"face {fr.id}{_label(fr)}: the B-rep face failed and {what}: "
                            f"{fr.reason}")
        self._progress(0.8, "STEP")
        ok, step = self._call(write_step, rec, brep, self._file_name, schema=self._schema,
                              units=self._units)
        if not ok:
            return 0
        self._written = {**step, "valid": bool(brep.valid), "solids": brep.solids,
                         "shells": brep.shells, "volume": brep.volume}
        self._status = 1
        self._progress(1.0)
        return 1

    def _write_morph(self, mb):
        """MorphCAD's multiblock: its shape, written as it is, with its face names."""
        self._progress(0.1, "STEP")
        ok, step = self._call(_write_morph_step, mb, self._file_name, self._schema, self._units)
        if not ok:
            return 0
        self._written = step
        self._status = 1
        self._progress(1.0)
        return 1


def _write_morph_step(mb, path, schema, units):
    from ..cad.morph import faces_of, shape_from_text
    from ..cad.step import write_step

    meta = convert.field_dict(mb)
    shape = shape_from_text(meta[convert.MORPH_SHAPE])
    names = meta.get(convert.MORPH_NAMES, [])
    names = [names] if isinstance(names, str) else list(names)
    faces = faces_of(shape)
    if len(names) != len(faces):
        raise MeshcadError(f"the morphed shape has {len(faces)} faces but {len(names)} "
                           "names; run Morph CAD again.")
    return write_step(shape, path, names=[(f, n) for f, n in zip(faces, names) if n],
                      schema=schema, units=units)


def _gather(mb):
    """Under MPI (a global controller of more than one process) the blocks of every rank
    on rank 0: returns the merged multiblock there and None elsewhere; without MPI ``mb``.
    """
    try:
        from vtkmodules.vtkParallelCore import vtkMultiProcessController
    except ImportError:
        return mb
    ctrl = vtkMultiProcessController.GetGlobalController()
    if ctrl is None or ctrl.GetNumberOfProcesses() < 2:
        return mb
    if ctrl.GetLocalProcessId() != 0:
        ctrl.Send(mb, 0, _GATHER_TAG)
        return None
    full = vtkMultiBlockDataSet()
    full.ShallowCopy(mb)
    for rank in range(1, ctrl.GetNumberOfProcesses()):
        other = ctrl.ReceiveDataObject(rank, _GATHER_TAG)
        if other is None or other.GetNumberOfBlocks() != full.GetNumberOfBlocks():
            raise MeshcadError(f"rank {rank} sent no fitted faces, or a different set of "
                               "faces; run the same pipeline on every rank.")
        for i in range(other.GetNumberOfBlocks()):
            if full.GetBlock(i) is None and other.GetBlock(i) is not None:
                full.SetBlock(i, other.GetBlock(i))
    return full
