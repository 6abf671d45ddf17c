"""OpenCASCADE side (the only subpackage that imports OCP): our B-splines as OCCT
geometry, faces, STEP. Import its modules explicitly; loading meshcad never loads OCCT."""
