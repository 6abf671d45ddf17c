"""Faces to STEP through OpenCASCADE, checked at every status and read back.

This is the first piece of the B-rep work (issue 3): untrimmed faces on our fitted
surfaces, in one compound. Trimming, shared edges, sewing and solids come next.
"""

from __future__ import annotations

import os

from .._version import __version__
from ..errors import InputError, KernelError
from .occ import to_occ_surface

SCHEMAS = {"ap214": "AP214IS", "ap242": "AP242DIS"}
UNITS = {"mm": "MM", "m": "M", "in": "INCH"}


def make_face(surface, *, tolerance=1e-7):
    """An untrimmed ``TopoDS_Face`` on a fitted surface (its whole parameter domain)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace

    g = to_occ_surface(surface)
    mk = BRepBuilderAPI_MakeFace(g, float(tolerance))
    if not mk.IsDone():
        raise KernelError(f"BRepBuilderAPI_MakeFace failed (error {mk.Error()}) on {surface!r}.")
    return mk.Face()


def count_faces(shape):
    """Number of faces of a shape."""
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    n = 0
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        n += 1
        exp.Next()
    return n


def read_step(path):
    """Read a STEP file with OCCT: its shape. KernelError names any failed status."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    status = reader.ReadFile(os.fspath(path))
    if status != IFSelect_RetDone:
        raise KernelError(f"{path}: OCCT could not read the STEP file (status {status}).")
    if reader.TransferRoots() == 0:
        raise KernelError(f"{path}: the STEP file holds no shape OCCT can transfer.")
    return reader.OneShape()


def write_step_faces(surfaces, path, *, schema="ap214", units="mm", source=""):
    """Write untrimmed faces on ``surfaces`` to a STEP file, atomically, and read it back.

    Parameters
    ----------
    surfaces : sequence of BSplineSurface
    path : str
    schema : {"ap214", "ap242"}
    units : {"mm", "m", "in"}
        The unit the coordinates are in; written into the file as they are.
    source : str
        Input file name for the header.

    Returns
    -------
    int
        Faces in the file as OCCT reads it back.
    """
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.BRep import BRep_Builder
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
    from OCP.TCollection import TCollection_HAsciiString
    from OCP.TopoDS import TopoDS_Compound

    from ..io.write import atomic_path

    if schema not in SCHEMAS:
        raise InputError(f"schema={schema!r} is unknown; choose one of {', '.join(SCHEMAS)}.")
    if units not in UNITS:
        raise InputError(f"units={units!r} is unknown; choose one of {', '.join(UNITS)}.")
    surfaces = list(surfaces)
    if not surfaces:
        raise InputError("No surfaces to write.")
    builder = BRep_Builder()
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    for s in surfaces:
        builder.Add(compound, make_face(s))
    Interface_Static.SetCVal_s("write.step.schema", SCHEMAS[schema])
    Interface_Static.SetCVal_s("write.step.unit", UNITS[units])
    writer = STEPControl_Writer()
    status = writer.Transfer(compound, STEPControl_AsIs)
    if status != IFSelect_RetDone:
        raise KernelError(f"{path}: STEP transfer failed (status {status}).")
    header = APIHeaderSection_MakeHeader(writer.Model())
    header.SetOriginatingSystem(TCollection_HAsciiString(f"meshcad {__version__}"))
    header.SetName(TCollection_HAsciiString(os.path.basename(source) or os.path.basename(os.fspath(path))))
    with atomic_path(path) as tmp:
        status = writer.Write(tmp)
        if status != IFSelect_RetDone:
            raise KernelError(f"{path}: writing STEP failed (status {status}).")
        back = count_faces(read_step(tmp))
        if back != len(surfaces):
            raise KernelError(f"{path}: wrote {len(surfaces)} faces but OCCT reads back {back}.")
    return back
