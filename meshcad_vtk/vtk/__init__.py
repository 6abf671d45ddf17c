"""VTK side (the only subpackage that imports vtkmodules, never the ``vtk`` meta-module,
never paraview): numpy <-> VTK conversion (:mod:`.convert`), the pipeline's filters
(:mod:`.filters`), and :func:`reconstruct` for notebooks. Importing this package loads no
VTK; importing :mod:`.filters` loads VTK but not OCCT (the STEP writer loads it when it
writes)."""

from __future__ import annotations


def reconstruct(mesh, *, displacement=None, scale=1.0, step=None, face_array=None,
                feature_angle=30.0, insertion="walton", level="centroid", normals="jet",
                degree=3, tolerance=None, control_points=None, samples=None, jobs=1,
                progress=None):
    """Fit B-spline faces to a mesh and return them as a ``pyvista.MultiBlock``.

    For notebooks: one block per face (``face_<id>``), the surface sampled with point
    arrays ``deviation`` and ``face_id``, and in field data the B-spline and the face's
    mesh (the layout of :class:`~meshcad_vtk.vtk.filters.FitFaces`;
    :func:`~meshcad_vtk.vtk.convert.reconstruction_from_blocks` turns it back into a
    :class:`~meshcad_vtk.core.model.Model`, for :func:`meshcad_vtk.cad.model.write_step`).

    Parameters
    ----------
    mesh : str, path-like, FEMesh, or a pyvista / VTK dataset
        A file is read by :func:`meshcad_vtk.read_fe` (``displacement``, ``scale``,
        ``step`` as there: the displacement is detected when not named). A dataset's
        points are taken as they are unless ``displacement`` names a point array to add
        (times ``scale``); its cell arrays and ``cell_set:NAME`` arrays carry the tags.
    face_array, feature_angle, insertion, level, normals, degree, tolerance,
    control_points, jobs, progress
        As :func:`meshcad_vtk.reconstruct`.
    samples : int, optional
        Samples per triangle edge of the sampled surfaces (default: by face density).

    Returns
    -------
    pyvista.MultiBlock
    """
    import os

    import pyvista

    from ..core.topology.faces import faces_from_mesh
    from ..core.topology.mesh import FEMesh
    from ..core.model import check_jobs, check_options, fit_faces
    from ..errors import InputError
    from ..io import read_fe
    from . import convert

    # Options first, so a typo fails before a long read.
    check_jobs(jobs)
    check_options(insertion, normals, degree, tolerance, control_points)
    if isinstance(mesh, (str, os.PathLike)):
        mesh = read_fe(mesh, displacement=displacement, scale=scale, step=step)
    else:
        if step is not None:
            raise InputError("step applies to a file; a mesh in memory is one state.")
        if not isinstance(mesh, FEMesh):
            from vtkmodules.vtkCommonDataModel import vtkDataSet

            if not isinstance(mesh, vtkDataSet):
                raise InputError(
                    f"mesh must be a file name, an FEMesh or a pyvista/VTK dataset, got "
                    f"{type(mesh).__name__}.")
            mesh = convert.fe_mesh(mesh, displacement=displacement, scale=scale)
        elif displacement is not None:
            raise InputError("displacement applies to a file or a dataset; an FEMesh is "
                             "already deformed.")
    faces = faces_from_mesh(mesh, face_array=face_array, feature_angle=feature_angle)
    rec = fit_faces(faces, mesh, insertion=insertion, level=level, normals=normals,
                    degree=degree, tolerance=tolerance, control_points=control_points,
                    jobs=jobs, progress=progress,
                    options={"face_array": face_array, "feature_angle": feature_angle})
    return pyvista.wrap(convert.fit_blocks(rec, samples=samples))


__all__ = ["reconstruct"]
