"""A randomized corpus of coarse FE parts with exact truth, and a scorer.

The test bed that decides whether the reconstruction engine is general: parts of many
families (gmsh OCC, mm), meshed the way most analysts mesh (one uniform element size, no
curvature refinement), moved by an exactly known smooth map phi, written in the formats
users get (tagged gmsh .msh with U, untagged .vtu, Abaqus .inp, Exodus, a real CalculiX
.frd), with the exact deformed faces sampled densely as the truth. ``python -m
bench.corpus`` makes, runs and scores it (see README.md beside this file).

Modules: :mod:`.families` (parameters and geometry), :mod:`.fe_mesh` (uniform meshes),
:mod:`.deform` (phi), :mod:`.truth` (dense exact faces, volumes), :mod:`.files` (the
other formats, CalculiX), :mod:`.make` (cases), :mod:`.score` (a STEP file and the FE
mesh against the truth), :mod:`.targets` (the project's targets per run), :mod:`.run`
(meshcad over a corpus, the table).
"""

from .deform import displacement, phi

__all__ = ["displacement", "phi"]
