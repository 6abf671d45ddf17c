"""meshcad: deformed finite-element meshes back into CAD.

The public API::

    reconstruct(source, options=None, **overrides) -> Reconstruction
    morph(cad, source, *, displacement=None, scale=1.0, step=None, tolerance=None) -> Morph
        # the original CAD (STEP) moved by the FE displacement; .write_step(path)
        # source: a file, an FEMesh or a VTK/pyvista dataset; options: FitOptions
        # .faces .surfaces .report() .build_brep() .write_step(path) .write_vtm(path)
        # .to_pyvista()
    FitOptions(**options)                       # every option, its default and range
    read_fe(path, *, displacement=None, scale=1.0, step=None) -> FEMesh
    faces_from_mesh(mesh, *, face_array=None, feature_angle=30.0, curvature_split=True)
    fit_surface(points, *, degree=3, control_points=None, tolerance=None, triangles=None)

``read_fe`` needs meshio and is imported on first use, so the numerical core
(``meshcad_vtk.core``) loads with numpy and scipy alone.
"""

from ._version import __version__
from .core.fitting.fit import FitReport, fit_surface
from .core.options import OPTIONS, FitOptions
from .core.spline.bspline import BSplineSurface
from .core.topology.mesh import FEMesh
from .errors import (
    FieldError,
    FitError,
    InputError,
    KernelError,
    MeshcadError,
    MeshcadWarning,
    MeshReadError,
    MeshTopologyError,
    ParametrizationError,
)

__all__ = [
    "__version__", "reconstruct", "Reconstruction", "morph", "FitOptions", "OPTIONS", "read_fe",
    "faces_from_mesh", "Face", "fit_surface", "FitReport", "BSplineSurface", "FEMesh",
    "FieldError", "FitError", "InputError", "KernelError", "MeshcadError", "MeshcadWarning",
    "MeshReadError", "MeshTopologyError", "ParametrizationError",
]


def __getattr__(name):
    if name == "read_fe":
        from .io import read_fe

        return read_fe
    if name in ("reconstruct", "Reconstruction", "morph"):
        from . import pipeline

        return getattr(pipeline, name)
    if name in ("faces_from_mesh", "Face"):
        from .core.topology import faces

        return getattr(faces, name)
    raise AttributeError(f"module 'meshcad_vtk' has no attribute {name!r}")
