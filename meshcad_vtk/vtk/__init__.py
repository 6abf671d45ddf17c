"""VTK side (the only subpackage that imports vtkmodules, never the ``vtk`` meta-module,
never paraview): numpy <-> VTK conversion (:mod:`.convert`) and the pipeline's filters
(:mod:`.filters`). Importing this package loads no VTK; importing :mod:`.filters` loads
VTK but not OCCT (the STEP writer loads it when it writes).

For notebooks, :meth:`meshcad_vtk.Reconstruction.to_pyvista` gives the fitted faces as
a ``pyvista.MultiBlock``.
"""
