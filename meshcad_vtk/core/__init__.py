"""The numerical core (numpy and scipy only), in pipeline order:

- ``topology``: the FE mesh, its boundary, the CAD faces, curvature and normals;
- ``insertion``: Walton's points (and Loop subdivision);
- ``spline``: B-spline surfaces and curves, the least-squares machinery;
- ``fitting``: base parametrizations, the surface fit, the deviation figures;
- ``edges`` (the B-rep's shared edge curves) and ``model`` (every face of a model
  fitted), on top; ``options`` (:class:`FitOptions`) is read by all of them.
"""

from .fitting.fit import FitReport, fit_surface
from .insertion.walton import insert_points
from .model import Model, fit_faces
from .options import OPTIONS, FitOptions
from .spline.bspline import BSplineSurface
from .topology.faces import Face, faces_from_mesh
from .topology.mesh import FEMesh

__all__ = ["FEMesh", "Face", "faces_from_mesh", "insert_points", "fit_surface", "FitReport",
           "BSplineSurface", "fit_faces", "Model", "FitOptions", "OPTIONS"]
