"""The original CAD moved by an FE result's displacement, through the ParaView plugin.

    source DIR/env.sh            # from `meshcad paraview-setup --prefix DIR`
    pvpython morph_pvpython.py CAD.step INPUT OUT.step [--displacement NAME] [--all-steps]
    pvbatch  morph_pvpython.py CAD.step INPUT OUT.step

The pipeline: MeshcadFEReader (INPUT) -> MeshcadMorphCAD (CAD.step), written by File >
Save Data's route, ``SaveData`` with the ``B-rep STEP (meshcad)`` writer. With --all-steps every
time step of INPUT is morphed and written (``OUT_0.step``, ``OUT_1.step``, ...), as the
animation would show them: the topology is the CAD's at every step. Last line printed: a
JSON summary (faces per step, per-face deviation and kind) that tests read.
"""

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from paraview import servermanager, simple  # noqa: E402
from paraview.simple import GetAnimationScene, LoadPlugin, SaveData  # noqa: E402

from reconstruct_pvpython import _blocks, _field, _plugin_path  # noqa: E402

PROXIES = ("MeshcadFEReader", "MeshcadMorphCAD")


def _faces(morph):
    data = servermanager.Fetch(morph)
    faces = []
    for name, block in _blocks(data):
        dev = block.GetPointData().GetArray("deviation")
        rng = dev.GetRange() if dev is not None and dev.GetNumberOfTuples() else (None, None)
        faces.append({"block": name, "name": _field(block, "name"), "kind": _field(block, "kind"),
                      "status": _field(block, "status"), "max_deviation": rng[1],
                      "bounds": list(block.GetBounds())})
    return faces


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("cad", help="the STEP file the FE mesh was made from")
    p.add_argument("input", help="FE result with a displacement (.vtu .inp .med .msh .frd .exo .xdmf)")
    p.add_argument("output", help="OUT.step or OUT.stp")
    p.add_argument("--displacement", help="point field to apply (default: detected)")
    p.add_argument("--scale", type=float, default=1.0, help="displacement scale (default 1)")
    p.add_argument("--all-steps", action="store_true", help="every time step of INPUT")
    p.add_argument("--plugin", help="meshcad_plugin.py (default: found on PV_PLUGIN_PATH)")
    args = p.parse_args(argv)

    if not all(hasattr(simple, name) for name in PROXIES):
        LoadPlugin(_plugin_path(args.plugin))
    reader = simple.MeshcadFEReader(FileName=os.path.abspath(args.input))
    if args.displacement:
        reader.Displacement = args.displacement
    reader.Scale = args.scale
    morph = simple.MeshcadMorphCAD(Input=reader, CADFileName=os.path.abspath(args.cad))
    times = list(reader.TimestepValues) if args.all_steps else []
    steps = []
    if len(times) > 1:
        scene = GetAnimationScene()
        scene.UpdateAnimationUsingDataTimeSteps()
        stem, ext = os.path.splitext(os.path.abspath(args.output))
        for k, t in enumerate(times):
            morph.UpdatePipeline(t)
            out = f"{stem}_{k}{ext}"
            scene.AnimationTime = t
            SaveData(out, proxy=morph)
            steps.append({"time": t, "output": out, "faces": _faces(morph)})
    else:
        morph.UpdatePipeline()
        SaveData(os.path.abspath(args.output), proxy=morph)
        steps.append({"time": None, "output": os.path.abspath(args.output), "faces": _faces(morph)})
    missing = [s["output"] for s in steps if not os.path.isfile(s["output"])]
    if missing:
        print(f"morph_pvpython: no STEP file was written to {', '.join(missing)}", file=sys.stderr)
        return 1
    print(json.dumps({"steps": steps}))
    return 0


if __name__ == "__main__":
    # No SystemExit on success (see reconstruct_pvpython.py: MPI_Finalize under mpirun).
    status = main()
    if status:
        sys.exit(status)
