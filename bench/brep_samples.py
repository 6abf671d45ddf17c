"""B-rep figures of every sample: faces, validity, solids, largest edge tolerance measured
on the STEP file as OCCT reads it back, volume against the deformed mesh's.

    .venv/bin/python bench/brep_samples.py [sample files in sample_data/]

Prints a Markdown table.
"""
import tempfile
import os
import sys
from meshcad_vtk.pipeline import reconstruct
DEFAULT = ["pipe_bend_tet4.msh", "pipe_bend_tet10.msh", "l_bracket_tet4.msh", "l_bracket_tet10.msh", "block_hole_ccx.frd", "exact_block_tet4.msh", "exact_block_tet10.msh", "pipe_bend_tet4_tagged.vtu", "l_bracket_tet10_tagged.vtu", "pipe_bend_tet4.vtu", "pipe_bend_tet10.vtu", "l_bracket_tet4.vtu", "l_bracket_tet10.vtu"]
files = sys.argv[1:] or DEFAULT
print("| sample | FE faces | B-rep faces | valid | solids | max edge tol (STEP, rel. diag) | volume / mesh volume | faces over tolerance | max_dist (mm) |")
print("|---|---|---|---|---|---|---|---|---|")
for f in files:
    kw = {}
    if f.endswith("_tagged.vtu"):
        kw["face_array"] = "face_id"
    rec = reconstruct(os.path.join(os.path.dirname(__file__), "..", "sample_data", f), **kw)
    rec.write_step(os.path.join(tempfile.gettempdir(), f"brep_{os.path.basename(f)}.step"))
    m = rec.report()["model"]
    print(f"| {f} | {m['fe_faces']} | {m['faces']} | {m['valid']} | {m['solids']} | {m['max_edge_tolerance_rel']:.2e} | {m['volume']/m['mesh_volume']:.4f} | {m['tolerance_missed']} | {m['max_dist']:.3g} |")
