"""meshcad for ParaView: FE result -> boundary faces -> fitted B-spline faces -> STEP.

Load with Tools > Manage Plugins > Load New (or put this file's folder on
``PV_PLUGIN_PATH``; ``meshcad paraview-setup`` writes an ``env.sh`` that does). It needs
``meshcad_vtk`` and its dependencies on ParaView's Python path (``env.sh`` again).

This module is only the ParaView face of the VTK filters in ``meshcad_vtk.vtk.filters``:
each proxy subclasses one filter, declares its panel through the decorators of
``paraview.util.vtkAlgorithm``, and forwards every setter to the filter's own. Panel
strings that stand for "let meshcad choose" (``(auto)``) are passed on as ``""``.

Proxies (the ``paraview.simple`` names): ``MeshcadFEReader`` (File > Open: .inp .med .msh
.frd .exo/.e .xdmf), and under Filters > meshcad ``MeshcadBoundaryFaces``,
``MeshcadWaltonRefine``, ``MeshcadFitFaces``, ``MeshcadMorphCAD``; File > Save Data
offers ``STEP (meshcad)`` (.step, .stp) for the fitted or morphed faces.
"""

from paraview.util.vtkAlgorithm import smdomain, smhint, smproperty, smproxy

from meshcad_vtk._version import __version__
from meshcad_vtk.vtk import filters as _filters

#: Every option's default, range and help, as the library states them.
_OPT = _filters.OPTIONS

paraview_plugin_name = "meshcad"
paraview_plugin_version = __version__

#: Panel value meaning "detect it" (the filters take "" for that).
AUTO = "(auto)"

#: FE formats for the reader. ParaView 5.11 itself reads .exo/.e (IOSS) and .xdmf (XDMF
#: readers) but applies no displacement; .inp there is AVS UCD, not Abaqus; .med, .msh
#: and .frd it does not read at all.
FE_EXTENSIONS = ["inp", "med", "msh", "frd", "exo", "e", "ex2", "exii", "xdmf"]

_CATEGORY = '<ShowInMenu category="meshcad"/>'


def _auto(value):
    """The panel's value as the filter wants it: (auto) and empty become ""."""
    return "" if value in (None, AUTO) else value


def _text(value):
    """A string property's value as the filter wants it (ParaView sends None for "")."""
    return "" if value is None else value


def _escape(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _doc(text):
    """A property's tooltip: a Documentation element nested in the property's XML."""
    return smdomain.xml(f"<Documentation>{_escape(text)}</Documentation>")


def _proxy_doc(short, long=""):
    """A proxy's help text (the panel's and the menu's)."""
    return smproperty.xml(f'<Documentation short_help="{_escape(short)}" '
                          f'long_help="{_escape(short)}">{_escape(long or short)}</Documentation>')


def _string_list(*values):
    strings = "".join(f'<String value="{v}"/>' for v in values)
    return smdomain.xml(f'<StringListDomain name="list">{strings}</StringListDomain>')


def _help(name):
    """An option's tooltip: its help, and what 0 (or "") means where it means "automatic"."""
    o = _OPT[name]
    text = o.help
    if o.kind == "level":
        text += " 0: centroid."
    elif o.vtk_auto is not None:
        text += f" {o.vtk_auto!r}: automatic ({o.auto})." if o.kind == "name" else \
            f" 0: automatic ({o.auto})."
    return _doc(text)


def _input_displacement(doc):
    """The Displacement property of a filter that takes an FE dataset: the input's
    3-component point arrays, (auto) first; and its Scale."""
    def wrap(cls_fn):
        fn = _doc(doc)(cls_fn)
        fn = smdomain.xml(f'<ArrayListDomain name="array_list" attribute_type="Vectors" '
                          f'input_domain_name="vector_point_arrays" none_string="{AUTO}">'
                          f'<RequiredProperties><Property name="Input" function="Input"/>'
                          f'</RequiredProperties></ArrayListDomain>')(fn)
        return smproperty.stringvector(name="Displacement", default_values=AUTO)(fn)
    return wrap


def _scale_property(fn):
    fn = _doc("Factor on the displacement field (> 0).")(fn)
    fn = smdomain.doublerange(min=0.0)(fn)
    return smproperty.doublevector(name="Scale", default_values=1.0)(fn)


def _choices(name):
    return _string_list(*_OPT[name].choices)


def _int_range(name):
    """IntRangeDomain from the option's range, with 0 allowed where it means automatic."""
    o = _OPT[name]
    lo = 0 if o.vtk_auto is not None else int(o.lo)
    return smdomain.intrange(min=lo, max=int(o.hi)) if o.hi is not None else smdomain.intrange(min=lo)


def _double_range(name):
    o = _OPT[name]
    lo = 0.0 if o.lo is None else float(o.lo)
    return smdomain.doublerange(min=lo, max=float(o.hi)) if o.hi is not None else \
        smdomain.doublerange(min=lo)


def _default(name):
    """The panel's default: the option's, in its VTK form (0 or "" for automatic)."""
    o = _OPT[name]
    if o.kind == "bool":
        return int(o.default)
    if o.kind == "level" or o.default is None:
        return o.vtk_auto
    return o.default


@smproxy.reader(name="MeshcadFEReader", label="Meshcad FE Reader",
                extensions=FE_EXTENSIONS, file_description="FE result (meshcad)")
@_proxy_doc("Reads an FE result and applies its displacement field.",
            "Abaqus .inp, Salome .med, gmsh .msh, CalculiX .frd (each DISP block a time "
            "step), Exodus II .exo/.e and .xdmf (time series): the deformed mesh as an "
            "unstructured grid, with the file's point and cell arrays.")
class MeshcadFEReader(_filters.FEReader):
    @smproperty.stringvector(name="FileName", default_values="", panel_visibility="never")
    @smdomain.filelist()
    @smhint.filechooser(extensions=FE_EXTENSIONS, file_description="FE result (meshcad)")
    @_doc("The FE result to read.")
    def SetFileName(self, name):
        return super().SetFileName(_text(name))

    @smproperty.stringvector(name="PointFieldInfo", command="GetPointFieldNames",
                             information_only="1")
    def GetPointFieldNames(self):
        return [AUTO] + list(super().GetPointFieldNames())

    @smproperty.stringvector(name="Displacement", default_values=AUTO)
    @smdomain.xml('<StringListDomain name="list"><RequiredProperties>'
                  '<Property name="PointFieldInfo" function="StringInfo"/>'
                  '</RequiredProperties></StringListDomain>')
    @_doc("Point field added to the coordinates. (auto): a 3-component field named U, u, "
          "displacement, DISP, DISPL, ...; none found: the coordinates as they are, with "
          "a warning.")
    def SetDisplacement(self, name):
        return super().SetDisplacement(_auto(name))

    @smproperty.doublevector(name="Scale", default_values=1.0)
    @smdomain.doublerange(min=0.0)
    @_doc("Factor on the displacement, greater than 0 (1: as computed).")
    def SetScale(self, scale):
        return super().SetScale(scale)

    @smproperty.doublevector(name="TimestepValues", information_only="1",
                             si_class="vtkSITimeStepsProperty")
    def GetTimestepValues(self):
        return super().GetTimeSteps()


@smproxy.filter(name="MeshcadBoundaryFaces", label="Meshcad Boundary Faces")
@smhint.xml(_CATEGORY)
@_proxy_doc("Splits the boundary of a volume or shell mesh into CAD faces.",
            "Output: the boundary triangles with the cell array face_id. Faces come from "
            "tags (gmsh, Abaqus sets, a face-id array) when the mesh has them, else from "
            "the feature angle, then a split where the curvature jumps.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smdomain.xml('<InputArrayDomain name="cell_arrays" attribute_type="cell" '
              'number_of_components="1" optional="1"/>')
@smdomain.xml('<InputArrayDomain name="vector_point_arrays" attribute_type="point" '
              'number_of_components="3" optional="1"/>')
class MeshcadBoundaryFaces(_filters.BoundaryFaces):
    @_input_displacement(
        "Displacement field of the input (a 3-component point array) to add to the "
        "points, times Scale, for results opened with ParaView's own readers. (auto): a "
        "field named U, DISP, displacement, ... when the input has one, unless the input "
        "is already deformed (the meshcad reader's output is).")
    def SetDisplacement(self, name):
        return super().SetDisplacement(_auto(_text(name)))

    @_scale_property
    def SetScale(self, scale):
        return super().SetScale(scale)

    @smproperty.stringvector(name="FaceArray", default_values=AUTO)
    @smdomain.xml(f'<ArrayListDomain name="array_list" attribute_type="Scalars" '
                  f'input_domain_name="cell_arrays" none_string="{AUTO}"><RequiredProperties>'
                  f'<Property name="Input" function="Input"/></RequiredProperties>'
                  f'</ArrayListDomain>')
    @_doc(f"{_OPT['face_array'].help} {AUTO}: {_OPT['face_array'].auto}.")
    def SetFaceArray(self, name):
        return super().SetFaceArray(_auto(name))

    @smproperty.doublevector(name="FeatureAngle", default_values=_default("feature_angle"))
    @_double_range("feature_angle")
    @_help("feature_angle")
    def SetFeatureAngle(self, angle):
        return super().SetFeatureAngle(angle)

    @smproperty.intvector(name="CurvatureSplit", default_values=_default("curvature_split"))
    @smdomain.xml('<BooleanDomain name="bool"/>')
    @_help("curvature_split")
    def SetCurvatureSplit(self, split):
        return super().SetCurvatureSplit(bool(split))


@smproxy.filter(name="MeshcadWaltonRefine", label="Meshcad Walton Refine")
@smhint.xml(_CATEGORY)
@_proxy_doc("Inserts points on the triangles, on the surface the mesh describes.",
            "Output: the refined triangles, with the point array inserted (1 on added "
            "points), to see what the fit will use.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkPolyData"], composite_data_supported=False)
class MeshcadWaltonRefine(_filters.WaltonRefine):
    @smproperty.stringvector(name="Insertion", default_values=_default("insertion"))
    @_choices("insertion")
    @_help("insertion")
    def SetInsertion(self, method):
        return super().SetInsertion(method)

    @smproperty.intvector(name="Level", default_values=_default("level"),
                          panel_visibility="advanced")
    @_int_range("level")
    @_help("level")
    def SetLevel(self, level):
        return super().SetLevel(level)

    @smproperty.stringvector(name="Normals", default_values=_default("normals"),
                             panel_visibility="advanced")
    @_choices("normals")
    @_help("normals")
    def SetNormals(self, normals):
        return super().SetNormals(normals)


@smproxy.filter(name="MeshcadFitFaces", label="Meshcad Fit Faces")
@smhint.xml(_CATEGORY)
@_proxy_doc("Fits a B-spline surface to every face (cell array face_id).",
            "Output: one block per face, named face_<id>, sampled at the resolution, with "
            "the point array deviation (distance to the face's mesh) and the B-spline "
            "definition and fit status as field data. Save it as STEP with File > Save "
            "Data.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkPolyData"], composite_data_supported=False)
class MeshcadFitFaces(_filters.FitFaces):
    @smproperty.stringvector(name="Insertion", default_values=_default("insertion"))
    @_choices("insertion")
    @_help("insertion")
    def SetInsertion(self, method):
        return super().SetInsertion(method)

    @smproperty.intvector(name="Level", default_values=_default("level"),
                          panel_visibility="advanced")
    @_int_range("level")
    @_help("level")
    def SetLevel(self, level):
        return super().SetLevel(level)

    @smproperty.stringvector(name="Normals", default_values=_default("normals"),
                             panel_visibility="advanced")
    @_choices("normals")
    @_help("normals")
    def SetNormals(self, normals):
        return super().SetNormals(normals)

    @smproperty.intvector(name="Degree", default_values=_default("degree"))
    @_int_range("degree")
    @_help("degree")
    def SetDegree(self, degree):
        return super().SetDegree(degree)

    @smproperty.doublevector(name="Tolerance", default_values=_default("tolerance"))
    @_double_range("tolerance")
    @_help("tolerance")
    def SetTolerance(self, tolerance):
        return super().SetTolerance(tolerance)

    @smproperty.intvector(name="ControlPoints", default_values=_default("control_points"))
    @_int_range("control_points")
    @_help("control_points")
    def SetControlPoints(self, count):
        return super().SetControlPoints(count)

    @smproperty.doublevector(name="Smoothing", default_values=_default("smoothing"),
                             panel_visibility="advanced")
    @_double_range("smoothing")
    @_help("smoothing")
    def SetSmoothing(self, weight):
        return super().SetSmoothing(weight)

    @smproperty.intvector(name="Samples", default_values=_default("samples"))
    @_int_range("samples")
    @_help("samples")
    def SetSamples(self, samples):
        return super().SetSamples(samples)

    @smproperty.intvector(name="Jobs", default_values=_default("jobs"),
                          panel_visibility="advanced")
    @_int_range("jobs")
    @_help("jobs")
    def SetJobs(self, jobs):
        return super().SetJobs(jobs)


@smproxy.filter(name="MeshcadMorphCAD", label="Meshcad Morph CAD")
@smhint.xml(_CATEGORY)
@_proxy_doc("Moves the original CAD's own faces by the FE displacement.",
            "Input: the FE result (the meshcad reader's output, or another reader's with "
            "its displacement array). CAD File: the STEP file the mesh was made from. "
            "Output: one block per CAD face, named face_<id>, with the point array "
            "deviation (distance to the deformed FE boundary); the CAD's topology and "
            "face names at every time step. Save it as STEP with File > Save Data.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smdomain.xml('<InputArrayDomain name="vector_point_arrays" attribute_type="point" '
              'number_of_components="3" optional="1"/>')
class MeshcadMorphCAD(_filters.MorphCAD):
    @smproperty.stringvector(name="CADFileName", default_values="")
    @smdomain.filelist()
    @smhint.filechooser(extensions=["step", "stp", "igs", "iges", "brep", "brp"],
                        file_description="CAD (STEP, IGES, BREP)")
    @_doc("The CAD file the FE mesh was made from: STEP, IGES or OCCT BREP.")
    def SetCADFileName(self, name):
        return super().SetCADFileName(_text(name))

    @_input_displacement(
        "Displacement field of the input (a 3-component point array), for results opened "
        "with ParaView's own readers. (auto): the meshcad reader's own field, else one "
        "named U, DISP, displacement, ...")
    def SetDisplacement(self, name):
        return super().SetDisplacement(_auto(_text(name)))

    @_scale_property
    def SetScale(self, scale):
        return super().SetScale(scale)

    @smproperty.doublevector(name="Tolerance", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    @_doc("Largest distance of a morphed face from its displaced CAD samples. 0: "
          "automatic (1e-5 of the CAD's diagonal).")
    def SetTolerance(self, tolerance):
        return super().SetTolerance(tolerance)


@smproxy.writer(name="MeshcadSTEPWriter", label="Meshcad STEP Writer",
                extensions=["step", "stp"], file_description="STEP (meshcad)",
                supports_parallel=True)
@_proxy_doc("Writes the fitted faces as a STEP B-rep (trimmed, sewn, solids where closed), "
            "or the morphed CAD as it is.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkMultiBlockDataSet"], composite_data_supported=True)
class MeshcadSTEPWriter(_filters.STEPWriter):
    @smproperty.stringvector(name="FileName", default_values="", panel_visibility="never")
    @smdomain.filelist()
    @_doc("The STEP file to write.")
    def SetFileName(self, name):
        return super().SetFileName(_text(name))

    @smproperty.stringvector(name="Schema", default_values="ap214")
    @_string_list("ap214", "ap242")
    @_doc("STEP application protocol: AP214 (automotive design, the widest support) or "
          "AP242 (managed model-based 3D engineering).")
    def SetSchema(self, schema):
        return super().SetSchema(schema)

    @smproperty.stringvector(name="Units", default_values="mm")
    @_string_list("mm", "m", "in")
    @_doc("Length unit declared in the file; the coordinates are written as they are.")
    def SetUnits(self, units):
        return super().SetUnits(units)

    def Write(self):
        """Called by ParaView's File > Save Data (and ``SaveData``)."""
        return super().Write()
