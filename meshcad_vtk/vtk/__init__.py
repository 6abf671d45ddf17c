"""VTK side (the only subpackage that imports vtkmodules, never the ``vtk`` meta-module):
numpy <-> VTK conversion. Import its modules explicitly; loading meshcad never loads VTK."""
