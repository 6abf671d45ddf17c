"""A B-rep to STEP through OpenCASCADE (XCAF, with face names), checked at every status
and read back; reading STEP files and sampling their faces."""

from __future__ import annotations

import os

from .._version import __version__
from ..errors import InputError, KernelError

SCHEMAS = {"ap214": "AP214IS", "ap242": "AP242DIS"}
UNITS = {"mm": "MM", "m": "M", "in": "INCH"}


def quiet_occt():
    """Keep OCCT's STEP translator from printing progress to stdout (failures still
    reach us through the statuses we check)."""
    from OCP.Message import Message, Message_Gravity

    for printer in Message.DefaultMessenger_s().Printers():
        printer.SetTraceLevel(Message_Gravity.Message_Fail)


def read_step(path):
    """Read a STEP file with OCCT: its shape. KernelError names any failed status."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    quiet_occt()
    reader = STEPControl_Reader()
    status = reader.ReadFile(os.fspath(path))
    if status != IFSelect_RetDone:
        raise KernelError(f"{path}: OCCT could not read the STEP file (status {status}).")
    if reader.TransferRoots() == 0:
        raise KernelError(f"{path}: the STEP file holds no shape OCCT can transfer.")
    return reader.OneShape()


def write_step(shape, path, *, names=None, schema="ap214", units="mm", source="",
               product="meshcad part"):
    """Write a B-rep to STEP, atomically, with face names; read it back and check it.

    Parameters
    ----------
    shape : TopoDS_Shape
    path : str
    names : sequence of (TopoDS_Face, str), optional
        Names for faces of ``shape`` (FE face id or set name), written as the STEP
        faces' names so that CAD faces map back to FE sets.
    schema : {"ap214", "ap242"}
    units : {"mm", "m", "in"}
        The unit the coordinates are in; declared in the file, coordinates unchanged.
    source : str
        Input file name, for the header.

    Returns
    -------
    dict
        ``faces`` and ``max_edge_tolerance`` of the file as OCCT reads it back.
    """
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Controller
    from OCP.TCollection import TCollection_ExtendedString, TCollection_HAsciiString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    from .._files import atomic_path
    from .brep import count, edge_tolerances

    if schema not in SCHEMAS:
        raise InputError(f"schema={schema!r} is unknown; choose one of {', '.join(SCHEMAS)}.")
    if units not in UNITS:
        raise InputError(f"units={units!r} is unknown; choose one of {', '.join(UNITS)}.")
    quiet_occt()
    n_faces = count(shape, "FACE")
    if n_faces == 0:
        raise InputError(f"{path}: no faces to write.")
    doc = TDocStd_Document(TCollection_ExtendedString("MDTV-XCAF"))
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    label = tool.AddShape(shape, False)
    TDataStd_Name.Set_s(label, TCollection_ExtendedString(product))
    for face, name in names or ():
        if face.IsSame(shape):  # a lone face: it is the product
            TDataStd_Name.Set_s(label, TCollection_ExtendedString(str(name)))
            continue
        sub = tool.AddSubShape(label, face)
        if sub is None or sub.IsNull():
            raise KernelError(f"{path}: face {name!r} is not part of the shape to write.")
        TDataStd_Name.Set_s(sub, TCollection_ExtendedString(str(name)))
    # The STEP controller registers these settings: before it is initialised (in a fresh
    # process) they do not exist and are dropped, so the file came out mm and AP214
    # whatever was asked. The writer takes the schema when it is created: set them first.
    if not STEPControl_Controller.Init_s():
        raise KernelError("OCCT's STEP controller did not initialise.")
    for key, value in (("write.step.schema", SCHEMAS[schema]), ("write.step.unit", UNITS[units])):
        if not Interface_Static.SetCVal_s(key, value) or Interface_Static.CVal_s(key) != value:
            raise KernelError(f"this OCCT does not take {key} = {value}.")
    writer = STEPCAFControl_Writer()
    if not Interface_Static.SetIVal_s("write.stepcaf.subshapes.name", 1):
        raise KernelError("this OCCT cannot write face names (write.stepcaf.subshapes.name).")
    writer.SetNameMode(True)
    if not writer.Transfer(doc, STEPControl_AsIs):
        raise KernelError(f"{path}: STEP transfer failed.")
    header = APIHeaderSection_MakeHeader(writer.ChangeWriter().Model())
    header.SetOriginatingSystem(TCollection_HAsciiString(f"meshcad {__version__}"))
    # OCCT's placeholders ('Author', 'Open CASCADE') would claim an author and owner.
    header.SetAuthorValue(1, TCollection_HAsciiString(""))
    header.SetOrganizationValue(1, TCollection_HAsciiString(""))
    header.SetName(TCollection_HAsciiString(os.path.basename(source) or os.path.basename(os.fspath(path))))
    header.SetDescriptionValue(1, TCollection_HAsciiString(
        f"B-rep fitted by meshcad {__version__} from {os.path.basename(source) or 'an FE mesh'}"))
    with atomic_path(path) as tmp:
        status = writer.Write(tmp)
        if status != IFSelect_RetDone:
            raise KernelError(f"{path}: writing STEP failed (status {status}).")
        back, named = read_step_faces(tmp, unit=units)
        got = count(back, "FACE")
        if got != n_faces:
            raise KernelError(f"{path}: wrote {n_faces} faces but OCCT reads back {got}.")
        tol = edge_tolerances(back)
    return {"faces": got, "max_edge_tolerance": tol, "changed": _changed(names, named)}


def _changed(names, named):
    """The faces the file does not hold as built: (name, built area, read-back area) for
    each named face whose area as read back differs from the built one by more than the
    Gauss rules' agreement. A reader rebuilds a face's trim from its edges when it does
    not take the written one; where the surface folds over near its border, it finds
    another branch and trims a flap that was never built."""
    from .brep import GPROP_AGREE, face_area

    by_name = {}
    for name, face in named:
        by_name.setdefault(name, []).append(face)
    out = []
    for face, name in names or ():
        back = by_name.get(str(name), [])
        if len(back) != 1 or not name:
            continue  # unnamed or ambiguous: nothing to compare with
        built, read = face_area(face), face_area(back[0])
        if abs(read - built) > GPROP_AGREE * max(abs(built), 1e-300):
            out.append((str(name), float(built), float(read)))
    return out


def read_step_faces(path, *, unit=None):
    """The faces of a STEP file with their names, as OCCT's XCAF reader gives them.

    ``unit`` (a key of :data:`UNITS`): the length unit to read the coordinates in. OCCT
    converts the file's unit to its session's (millimetres unless set), so a file written
    in metres reads back 1000 times larger unless it is read in metres.

    Returns
    -------
    shape : TopoDS_Shape
        The file's one shape, or a compound of its shapes when it holds several.
    faces : list of (str, TopoDS_Face)
        Name ("" when the file gives none) and face, in the file's order.
    """
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPCAFControl import STEPCAFControl_Reader

    quiet_occt()
    reader = STEPCAFControl_Reader()
    Interface_Static.SetIVal_s("read.stepcaf.subshapes.name", 1)
    reader.SetNameMode(True)
    session = Interface_Static.CVal_s("xstep.cascade.unit")
    if unit is not None:
        Interface_Static.SetCVal_s("xstep.cascade.unit", UNITS[unit])
    try:
        if reader.ReadFile(os.fspath(path)) != IFSelect_RetDone:
            raise KernelError(f"{path}: OCCT could not read the STEP file.")
        doc = _xcaf_document()
        if not reader.Transfer(doc):
            raise KernelError(f"{path}: the STEP file holds no shape OCCT can transfer.")
    finally:
        if unit is not None and session:
            Interface_Static.SetCVal_s("xstep.cascade.unit", session)
    return _named_faces(doc, path, "STEP")


#: CAD files :func:`read_cad_faces` takes, by extension.
CAD_EXTENSIONS = (".step", ".stp", ".igs", ".iges", ".brep", ".brp")


def read_cad_faces(path):
    """The faces of a CAD file with their names: STEP and IGES through XCAF (names where
    the file has them), OCCT's own BREP (no names).

    Returns
    -------
    shape : TopoDS_Shape
    faces : list of (str, TopoDS_Face)
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext in (".step", ".stp"):
        return read_step_faces(path)
    if ext in (".igs", ".iges"):
        from OCP.IFSelect import IFSelect_RetDone
        from OCP.IGESCAFControl import IGESCAFControl_Reader

        quiet_occt()
        reader = IGESCAFControl_Reader()
        reader.SetNameMode(True)
        if reader.ReadFile(os.fspath(path)) != IFSelect_RetDone:
            raise KernelError(f"{path}: OCCT could not read the IGES file.")
        doc = _xcaf_document()
        if not reader.Transfer(doc):
            raise KernelError(f"{path}: the IGES file holds no shape OCCT can transfer.")
        return _named_faces(doc, path, "IGES")
    if ext in (".brep", ".brp"):
        from OCP.BRep import BRep_Builder
        from OCP.BRepTools import BRepTools
        from OCP.TopoDS import TopoDS_Shape

        shape = TopoDS_Shape()
        if not BRepTools.Read_s(shape, os.fspath(path), BRep_Builder()) or shape.IsNull():
            raise KernelError(f"{path}: OCCT could not read the BREP file.")
        return shape, [("", f) for f in _faces_in_order(shape)]
    raise InputError(f"{path}: unknown CAD extension {ext or '(none)'!r}; give STEP (.step, "
                     ".stp), IGES (.igs, .iges) or BREP (.brep).")


def _xcaf_document():
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document

    return TDocStd_Document(TCollection_ExtendedString("MDTV-XCAF"))


def _faces_in_order(shape):
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        out.append(TopoDS.Face_s(exp.Current()))
        exp.Next()
    return out


def _named_faces(doc, path, what):
    """The shape of an XCAF document (a compound of its free shapes when it has several:
    no body is dropped) and its faces with the names the document gives them."""
    from OCP.BRep import BRep_Builder
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_LabelSequence
    from OCP.TopoDS import TopoDS_Compound
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    roots = TDF_LabelSequence()
    tool.GetFreeShapes(roots)
    if roots.Length() == 0:
        raise KernelError(f"{path}: no shape in the {what} file.")
    labels = [roots.Value(i) for i in range(1, roots.Length() + 1)]
    if len(labels) == 1:
        shape = tool.GetShape_s(labels[0])
    else:
        shape = TopoDS_Compound()
        b = BRep_Builder()
        b.MakeCompound(shape)
        for lab in labels:
            b.Add(shape, tool.GetShape_s(lab))
    names = {}
    for root in labels:
        subs = TDF_LabelSequence()
        tool.GetSubShapes_s(root, subs)
        for i in range(1, subs.Length() + 1):
            lab = subs.Value(i)
            attr = TDataStd_Name()
            if lab.FindAttribute(TDataStd_Name.GetID_s(), attr):
                names[tool.GetShape_s(lab)] = attr.Get().ToExtString()
    faces = []
    for f in _faces_in_order(shape):
        faces.append((next((n for s, n in names.items() if s.IsSame(f)), ""), f))
    return shape, faces


def triangulate_face(face, *, deflection, uv=False):
    """A triangulation of a trimmed face (BRepMesh): points on the surface inside the trim.

    Parameters
    ----------
    face : TopoDS_Face
    deflection : float
        BRepMesh's linear deflection.
    uv : bool
        Also return each node's surface parameters.

    Returns
    -------
    points : (p, 3) float
    triangles : (t, 3) int
    params : (p, 2) float
        Only with ``uv``.
    """
    import numpy as np
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopLoc import TopLoc_Location

    try:
        BRepMesh_IncrementalMesh(face, float(deflection), False, 0.1, False)
    except Exception as exc:  # OCCT's Standard_Failure (a deflection below its precision)
        raise KernelError(f"BRepMesh could not triangulate the face at deflection "
                          f"{float(deflection):.3g} ({type(exc).__name__}: {exc}); a model "
                          "this small is below OCCT's precision: give its coordinates in a "
                          "smaller unit") from exc
    loc = TopLoc_Location()
    tri = BRep_Tool.Triangulation_s(face, loc)
    if tri is None:
        raise KernelError("BRepMesh produced no triangulation for the face.")
    trsf = loc.Transformation()
    pts = np.array([[p.X(), p.Y(), p.Z()] for p in
                    (tri.Node(i).Transformed(trsf) for i in range(1, tri.NbNodes() + 1))])
    tris = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)],
                    dtype=np.int64) - 1
    if not uv:
        return pts, tris
    if not tri.HasUVNodes():
        raise KernelError("BRepMesh's triangulation of the face has no (u, v) nodes.")
    params = np.array([[q.X(), q.Y()] for q in
                       (tri.UVNode(i) for i in range(1, tri.NbNodes() + 1))])
    return pts, tris, params
