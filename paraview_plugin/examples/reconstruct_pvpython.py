"""FE result -> STEP through the meshcad ParaView plugin's proxies.

    source DIR/env.sh            # from `meshcad paraview-setup --prefix DIR`
    pvpython reconstruct_pvpython.py INPUT OUT.step [--displacement NAME]
    pvbatch  reconstruct_pvpython.py INPUT OUT.step
    mpirun -np 2 pvbatch reconstruct_pvpython.py INPUT OUT.step

The pipeline is built from the plugin's proxies (MeshcadFEReader, then MeshcadReconstruct,
the whole job in one filter; ``--stages`` chains MeshcadBoundaryFaces and MeshcadFitFaces
instead) and written by File > Save Data's route, ``SaveData`` with the ``B-rep STEP (meshcad)``
writer. Under MPI the script runs on rank 0 (pvbatch's client) and the proxies run on
every rank. Last line printed: a JSON summary (faces, per-face fit and chordal
deviation, ranks) that tests read.
"""

import argparse
import json
import os
import sys

from paraview import servermanager, simple
from paraview.simple import LoadPlugin, SaveData

#: The plugin's proxies, by their paraview.simple names.
PROXIES = ("MeshcadFEReader", "MeshcadReconstruct", "MeshcadBoundaryFaces", "MeshcadFitFaces")


def _plugin_path(given):
    """The plugin file: --plugin, else on PV_PLUGIN_PATH, else beside this script's folder
    (paraview_plugin/ in the source tree, PREFIX/plugins/ after paraview-setup)."""
    if given:
        return given
    up = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    folders = os.environ.get("PV_PLUGIN_PATH", "").split(os.pathsep)
    for folder in [f for f in folders if f] + [up, os.path.join(up, "plugins")]:
        path = os.path.join(folder, "meshcad_plugin.py")
        if os.path.isfile(path):
            return path
    raise SystemExit("reconstruct_pvpython: meshcad_plugin.py not found; give --plugin PATH "
                     "or source the env.sh of `meshcad paraview-setup`.")


def _proxies(plugin):
    """The plugin's proxy constructors. ParaView loads the plugins on PV_PLUGIN_PATH at
    start-up (env.sh sets it); otherwise LoadPlugin loads it here. (Loading it twice is
    harmless in pvpython but logs an error under MPI.)"""
    if not all(hasattr(simple, name) for name in PROXIES):
        LoadPlugin(_plugin_path(plugin))  # adds the proxies to paraview.simple
    return [getattr(simple, name) for name in PROXIES]


def _blocks(data):
    """(name, block) of the leaves of a fetched multiblock."""
    out = []
    for i in range(data.GetNumberOfBlocks()):
        block = data.GetBlock(i)
        name = data.GetMetaData(i).Get(data.NAME()) if data.HasMetaData(i) else f"block_{i}"
        if block is None:
            continue
        if block.IsA("vtkMultiBlockDataSet"):
            out.extend(_blocks(block))
        else:
            out.append((name, block))
    return out


def _field(block, name):
    a = block.GetFieldData().GetAbstractArray(name)
    if a is None or a.GetNumberOfTuples() == 0:
        return None
    return a.GetValue(0) if a.IsA("vtkStringArray") else a.GetTuple1(0)


def _summary(fit, out):
    """Faces and deviations of the fitted blocks (gathered to the client by Fetch)."""
    data = servermanager.Fetch(fit)
    faces = []
    for name, block in _blocks(data):
        top = {}
        for array in ("fit_deviation", "chordal_deviation"):
            dev = block.GetPointData().GetArray(array)
            top[array] = dev.GetRange()[1] if dev is not None and dev.GetNumberOfTuples() else None
        rank = _field(block, "rank")
        tri = block.GetFieldData().GetArray("face_triangles")
        faces.append({"name": name, "points": block.GetNumberOfPoints(),
                      "triangles": 0 if tri is None else tri.GetNumberOfTuples(),
                      "max_fit_deviation": top["fit_deviation"],
                      "max_deviation": top["chordal_deviation"], "status": _field(block, "status"),
                      "rank": None if rank is None else int(rank)})
    pm = servermanager.vtkProcessModule.GetProcessModule()
    return {"output": out, "faces": len(faces), "blocks": faces,
            "processes": pm.GetNumberOfLocalPartitions()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("input", help="FE result (.inp .med .msh .frd .exo .xdmf, or .vtu/.vtk)")
    p.add_argument("output", help="OUT.step or OUT.stp")
    p.add_argument("--displacement", help="point field to apply (default: detected)")
    p.add_argument("--scale", type=float, default=1.0, help="displacement scale (default 1)")
    p.add_argument("--plugin", help="meshcad_plugin.py (default: found on PV_PLUGIN_PATH)")
    p.add_argument("--stages", action="store_true",
                   help="Boundary Faces then Fit Faces instead of Reconstruct (the same result)")
    args = p.parse_args(argv)

    fe_reader, reconstruct, boundary_faces, fit_faces = _proxies(args.plugin)
    reader = fe_reader(FileName=os.path.abspath(args.input))
    if args.displacement:
        reader.Displacement = args.displacement
    reader.Scale = args.scale
    if args.stages:
        fit = fit_faces(Input=boundary_faces(Input=reader))
    else:
        fit = reconstruct(Input=reader)
    fit.UpdatePipeline()
    SaveData(os.path.abspath(args.output), proxy=fit)
    if not os.path.isfile(args.output):
        print(f"reconstruct_pvpython: no STEP file was written to {args.output}", file=sys.stderr)
        return 1
    print(json.dumps(_summary(fit, args.output)))
    return 0


if __name__ == "__main__":
    # No SystemExit on success: under mpirun, pvbatch's rank 0 leaving through sys.exit
    # skips MPI_Finalize, and mpirun then aborts the other ranks.
    status = main()
    if status:
        sys.exit(status)
