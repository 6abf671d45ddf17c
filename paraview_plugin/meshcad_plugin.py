"""meshcad for ParaView: FE result -> boundary faces -> fitted B-spline faces -> STEP.

Load with Tools > Manage Plugins > Load New (or put this file's folder on
``PV_PLUGIN_PATH``; ``meshcad paraview-setup`` writes an ``env.sh`` that does). It needs
``meshcad_vtk`` and its dependencies on ParaView's Python path (``env.sh`` again).

This module is only the ParaView face of the VTK filters in ``meshcad_vtk.vtk.filters``:
each proxy subclasses one filter, declares its panel through the decorators of
``paraview.util.vtkAlgorithm``, and forwards every setter to the filter's own. Panel
strings that stand for "let meshcad choose" (``(auto)``) are passed on as ``""``.

Proxies (the ``paraview.simple`` names): ``MeshcadFEReader`` (File > Open: .inp .med .msh
.frd .exo/.e .xdmf), and under Filters > meshcad ``MeshcadReconstruct`` (the whole job),
the stages one by one (``MeshcadBoundaryFaces``, ``MeshcadWaltonRefine``,
``MeshcadFitFaces``) and ``MeshcadMorphCAD``; File > Save Data offers ``B-rep STEP (meshcad)``
(.step, .stp) for the fitted or morphed faces.
"""

import re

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


def _undecorated(obj):
    """The class under the decorators of paraview.util.vtkAlgorithm (each wraps it)."""
    while hasattr(obj, "_pv_original_func"):
        obj = obj._pv_original_func
    return obj


def _panel(*groups):
    """Lays a proxy's panel out in workflow order, in ``groups`` of (label or None,
    property names), every decorated property named once.

    ParaView (5.11, and its master today) sorts a Python proxy's properties by method
    name (paraview/detail/pythonalgorithm.py), which put Control Points before Degree
    and Tolerance. Each property's method is filed under a key that sorts by its place,
    its setter kept under its own name for the property's command; a labelled group
    becomes a PropertyGroup (a titled section). Put it directly under ``smproxy``."""
    def wrap(obj):
        cls = _undecorated(obj)
        props = {}  # property name -> (method name, method)
        for method, fn in list(cls.__dict__.items()):
            xmls = getattr(_undecorated(fn), "_pvsm_property_xmls", None)
            if xmls:
                props[re.search(r'name="([^"]+)"', xmls[0]).group(1)] = (method, fn)
        order = [name for _, names in groups for name in names]
        # Information-only properties have no widget: after the rest, in name order.
        order += sorted(n for n, (_, fn) in props.items() if n not in order
                        and 'information_only="1"' in _undecorated(fn)._pvsm_property_xmls[0])
        if sorted(order) != sorted(props):
            raise RuntimeError(f"{cls.__name__}: the panel must place each of "
                               f"{sorted(props)} once, got {order}.")
        for i, name in enumerate(order):
            method, fn = props[name]
            setattr(cls, f"_{i:02d}_{method}", fn)
            # The command's name, undecorated (no second property).
            setattr(cls, method, lambda self, *args, _fn=fn: _fn(self, *args))
        # The groups after the properties (ParaView skips a member not yet defined): a
        # callable that sorts last, carrying their XML.
        xml = "".join(f'<PropertyGroup label="{_escape(label)}">'
                      + "".join(f'<Property name="{n}"/>' for n in names) + "</PropertyGroup>"
                      for label, names in groups if label)
        if xml:
            def groups_xml():
                """The panel's sections (no property)."""

            groups_xml._pvsm_property_xmls = [xml]
            setattr(cls, f"_{len(order):02d}_groups", groups_xml)
        return obj
    return wrap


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


#: Boundary Faces' and Reconstruct's Displacement help.
_BOUNDARY_DISPLACEMENT = (
    "Displacement field of the input (a 3-component point array) to add to the points, "
    "times Scale, for results opened with ParaView's own readers. (auto): a field named "
    "U, DISP, displacement, ... when the input has one, unless the input is already "
    "deformed (the meshcad reader's output is).")


def _deforms(doc):
    """Class decorator: the Displacement and Scale properties of a proxy that takes an FE
    dataset (``doc``: Displacement's help), forwarding to the filter's setters. Put it
    under :func:`_panel`."""
    def wrap(obj):
        cls = _undecorated(obj)

        def SetDisplacement(self, name):
            return super(cls, self).SetDisplacement(_auto(_text(name)))

        def SetScale(self, scale):
            return super(cls, self).SetScale(scale)

        cls.SetDisplacement = _input_displacement(doc)(SetDisplacement)
        cls.SetScale = _scale_property(SetScale)
        return obj
    return wrap


def _mesh_input(obj):
    """Class decorator: the Input of a filter that takes a (non-composite) FE dataset,
    with its cell arrays and 3-component point arrays as domains."""
    obj = smdomain.xml('<InputArrayDomain name="vector_point_arrays" attribute_type="point" '
                       'number_of_components="3" optional="1"/>')(obj)
    obj = smdomain.xml('<InputArrayDomain name="cell_arrays" attribute_type="cell" '
                       'number_of_components="1" optional="1"/>')(obj)
    obj = smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)(obj)
    return smproperty.input(name="Input", port_index=0)(obj)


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


#: The panel's sections, in workflow order: an option's ``stage`` -> its group's label.
STAGES = {"faces": "Faces", "points": "Points", "surface": "Surface (0 = automatic)",
          "output": "Output (0 = automatic)"}


def _option_property(cls, name):
    """The panel property of option ``name`` on proxy class ``cls``: its kind's widget
    and domain, the library's default, help and range, behind the gear where the option
    is ``advanced``; the setter forwards to the filter's own."""
    o = _OPT[name]
    method = f"Set{o.vtk_name}"

    def setter(self, value):
        if o.kind == "bool":
            value = bool(value)
        elif o.kind == "name":
            value = _auto(_text(value))
        return getattr(super(cls, self), method)(value)

    setter.__name__ = method
    visibility = {"panel_visibility": "advanced"} if o.advanced else {}
    if o.kind == "name":
        # A list the filter makes (tags first, natural order), not ParaView's array list:
        # that one sorts cell_set:face_10 before gmsh:physical and flags (auto) missing.
        fn = _doc(f"{o.help} {AUTO}: {o.auto}.")(setter)
        fn = smdomain.xml(f'<StringListDomain name="list"><RequiredProperties>'
                          f'<Property name="{o.vtk_name}Info" function="StringInfo"/>'
                          f'</RequiredProperties></StringListDomain>')(fn)
        return smproperty.stringvector(name=o.vtk_name, default_values=AUTO, **visibility)(fn)
    fn = _help(name)(setter)
    if o.kind == "choice":
        fn = _choices(name)(fn)
        return smproperty.stringvector(name=o.vtk_name, default_values=_default(name),
                                       **visibility)(fn)
    if o.kind == "bool":
        fn = smdomain.xml('<BooleanDomain name="bool"/>')(fn)
        return smproperty.intvector(name=o.vtk_name, default_values=_default(name),
                                    **visibility)(fn)
    if o.kind in ("int", "level"):
        fn = _int_range(name)(fn)
        return smproperty.intvector(name=o.vtk_name, default_values=_default(name),
                                    **visibility)(fn)
    fn = _double_range(name)(fn)
    return smproperty.doublevector(name=o.vtk_name, default_values=_default(name),
                                   **visibility)(fn)


def _options(*names):
    """Class decorator: a panel property for each option in ``names`` (see
    :func:`_option_property`). Put it under :func:`_panel`."""
    def wrap(obj):
        cls = _undecorated(obj)
        for name in names:
            fn = _option_property(cls, name)
            setattr(cls, fn.__name__, fn)
            if _OPT[name].kind == "name":
                info = _choices_info(cls, _OPT[name].vtk_name)
                setattr(cls, info.__name__, info)
        return obj
    return wrap


def _choices_info(cls, prop):
    """The information-only property ``<prop>Info``: (auto), then the filter's
    ``Get<prop>Choices()``, refreshed by ParaView after each pipeline pass."""
    def getter(self):
        return [AUTO] + list(getattr(super(cls, self), f"Get{prop}Choices")())

    getter.__name__ = f"Get{prop}Info"
    return smproperty.stringvector(name=f"{prop}Info", command=getter.__name__,
                                   information_only="1")(getter)


def _staged(*names, first=(), last=()):
    """:func:`_panel`'s groups for options ``names``: one section per stage, in workflow
    order, the properties ``first`` before and ``last`` after them."""
    groups = [(None, tuple(first))] if first else []
    for stage, label in STAGES.items():
        mine = tuple(_OPT[n].vtk_name for n in names if _OPT[n].stage == stage)
        if mine:
            groups.append((label, mine))
    if last:
        groups.append((None, tuple(last)))
    return groups


@smproxy.reader(name="MeshcadFEReader", label="Meshcad FE Reader",
                extensions=FE_EXTENSIONS, file_description="FE result (meshcad)",
                support_reload=False)
@_panel((None, ("FileName", "Displacement", "Scale", "PointFieldInfo", "TimestepValues")))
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


_FACES = ("face_array", "feature_angle", "curvature_split")
_POINTS = ("insertion", "level", "normals")
_FIT = _POINTS + ("degree", "tolerance", "control_points", "smoothing", "samples", "jobs")


@smproxy.filter(name="MeshcadReconstruct", label="Meshcad Reconstruct", support_reload=False)
@_panel(*_staged(*_FACES, *_FIT, first=("Displacement", "Scale")))
@_options(*_FACES, *_FIT)
@smhint.xml(_CATEGORY)
@_proxy_doc("The whole job: an FE result in, fitted B-spline faces out.",
            "Input: the meshcad reader's output, or another reader's with its displacement "
            "array. Output: one block per CAD face, named face_<id>, coloured by "
            "fit_deviation (the FE nodes' distance to the surface: the fit's error; "
            "chordal_deviation adds the mesh's own chordal error), with cell arrays "
            "status, tolerance and fit_to_tolerance to threshold on. Save it as STEP "
            "with File > Save Data. The same as Boundary Faces then Fit Faces.")
@_mesh_input
@_deforms(_BOUNDARY_DISPLACEMENT)
class MeshcadReconstruct(_filters.Reconstruct):
    pass


@smproxy.filter(name="MeshcadBoundaryFaces", label="Meshcad Boundary Faces", support_reload=False)
@_panel(*_staged(*_FACES, first=("Displacement", "Scale")))
@_options(*_FACES)
@smhint.xml(_CATEGORY)
@_proxy_doc("Splits the boundary of a volume or shell mesh into CAD faces.",
            "Output: the boundary triangles with the cell array face_id. Faces come from "
            "tags (gmsh, Abaqus sets, a face-id array) when the mesh has them, else from "
            "the feature angle, then a split where the curvature jumps.")
@_mesh_input
@_deforms(_BOUNDARY_DISPLACEMENT)
class MeshcadBoundaryFaces(_filters.BoundaryFaces):
    pass


@smproxy.filter(name="MeshcadWaltonRefine", label="Meshcad Walton Refine", support_reload=False)
@_panel(*_staged(*_POINTS))
@_options(*_POINTS)
@smhint.xml(_CATEGORY)
@_proxy_doc("Inserts points on the triangles, on the surface the mesh describes.",
            "Output: the refined triangles, with the point array inserted (1 on added "
            "points), to see what the fit will use.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkPolyData"], composite_data_supported=False)
class MeshcadWaltonRefine(_filters.WaltonRefine):
    pass


@smproxy.filter(name="MeshcadFitFaces", label="Meshcad Fit Faces", support_reload=False)
@_panel(*_staged(*_FIT))
@_options(*_FIT)
@smhint.xml(_CATEGORY)
@_proxy_doc("Fits a B-spline surface to every face (cell array face_id).",
            "Output: one block per face, named face_<id>, sampled at the resolution, "
            "coloured by fit_deviation (the FE nodes' distance to the surface: the fit's "
            "error; chordal_deviation adds the mesh's own chordal error), with cell "
            "arrays status, tolerance and fit_to_tolerance, and the B-spline definition "
            "and fit status as field data. Save it as STEP with File > Save Data.")
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkPolyData"], composite_data_supported=False)
class MeshcadFitFaces(_filters.FitFaces):
    pass


@smproxy.filter(name="MeshcadMorphCAD", label="Meshcad Morph CAD", support_reload=False)
@_panel((None, ("CADFileName", "Displacement", "Scale", "Tolerance")))
@smhint.xml(_CATEGORY)
@_proxy_doc("Moves the original CAD's own faces by the FE displacement.",
            "Input: the FE result (the meshcad reader's output, or another reader's with "
            "its displacement array). CAD File: the STEP file the mesh was made from. "
            "Output: one block per CAD face, named face_<id>, with the point array "
            "deviation (distance to the deformed FE boundary); the CAD's topology and "
            "face names at every time step. Save it as STEP with File > Save Data.")
@_mesh_input
@_deforms("Displacement field of the input (a 3-component point array), for results "
          "opened with ParaView's own readers. (auto): the meshcad reader's own field, "
          "else one named U, DISP, displacement, ...")
class MeshcadMorphCAD(_filters.MorphCAD):
    @smproperty.stringvector(name="CADFileName", default_values="")
    @smdomain.filelist()
    @smhint.filechooser(extensions=["step", "stp", "igs", "iges", "brep", "brp"],
                        file_description="CAD (STEP, IGES, BREP)")
    @_doc("The CAD file the FE mesh was made from: STEP, IGES or OCCT BREP.")
    def SetCADFileName(self, name):
        return super().SetCADFileName(_text(name))

    @smproperty.doublevector(name="Tolerance", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    @_doc("Largest distance of a morphed face from its displaced CAD samples. 0: "
          "automatic (1e-5 of the CAD's diagonal).")
    def SetTolerance(self, tolerance):
        return super().SetTolerance(tolerance)


@smproxy.writer(name="MeshcadSTEPWriter", label="Meshcad STEP Writer",
                extensions=["step", "stp"], file_description="B-rep STEP (meshcad)",
                supports_parallel=True, support_reload=False)
@_panel((None, ("FileName", "Schema", "Units")))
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
