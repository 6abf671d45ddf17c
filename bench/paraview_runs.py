"""ParaView against the command line on the same file, in the same run: wall seconds of
``meshcad reconstruct`` (``--jobs 1`` and ``2``), the pvpython example (one process) and
``mpirun -np 2 pvbatch`` (the faces dealt to two ranks), and where pvpython's start-up goes.

    .venv/bin/python bench/paraview_runs.py [--inputs FILE ...] [--repeat 3] [--prefix DIR]

Default inputs: the L-bracket sample and the refined pipe bend at 100k boundary triangles
(``bench/refined.py``, made on first use). ParaView is set up in ``--prefix`` (default
``bench/.cache/paraview``) by ``meshcad paraview-setup`` at every run.
Each figure is the median of ``--repeat`` runs; the ratios divide by the CLI's time with
the same number of processes. The start-up rows time ``pvpython`` doing nothing, loading
the plugin, and importing what the example imports, each with ``env.sh`` sourced as a
user would.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
EXAMPLE = "examples/reconstruct_pvpython.py"


def _timed(cmd, *, env=None, cwd=None):
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd, timeout=3600)
    sec = time.perf_counter() - t0
    if res.returncode not in (0, 3):
        raise SystemExit(f"{' '.join(map(str, cmd))}: exit {res.returncode}\n{res.stderr[-3000:]}")
    return sec


def _pv_env():
    """The environment ParaView runs in: none of the venv's Python settings."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PV_PLUGIN_PATH", "VIRTUAL_ENV")}
    venv_bin = os.path.dirname(sys.executable)
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p != venv_bin)
    return env


def _in_env(prefix, argv):
    return ["bash", "-c", 'set -eu; source "$1"; shift; exec "$@"', "bash",
            str(Path(prefix) / "env.sh"), *map(str, argv)]


def setup(prefix):
    """``meshcad paraview-setup`` every run: the prefix holds a copy of the package, which
    must be this checkout's."""
    exe = Path(sys.executable).with_name("meshcad")
    subprocess.run([str(exe), "paraview-setup", "--prefix", str(prefix)], check=True,
                   stdout=subprocess.DEVNULL)


def median(fn, repeat):
    return statistics.median(fn() for _ in range(repeat))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--inputs", nargs="*", help="FE files (default: the bracket and the 100k bend)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--prefix", default=str(HERE / ".cache" / "paraview"))
    p.add_argument("--no-mpi", action="store_true")
    args = p.parse_args(argv)
    inputs = args.inputs
    if not inputs:
        sys.path.insert(0, str(HERE))
        from refined import refined_sample

        big = refined_sample("pipe_bend", 100_000, verbose=False)
        inputs = [str(ROOT / "sample_data" / "l_bracket_tet4.msh"), str(big["msh"])]
    setup(args.prefix)
    env = _pv_env()
    example = Path(args.prefix) / EXAMPLE
    plugin = Path(args.prefix) / "plugins" / "meshcad_plugin.py"
    cli = [str(Path(sys.executable).with_name("meshcad")), "reconstruct"]
    tmp = Path(tempfile.mkdtemp())

    print("| pvpython start-up | s |\n|---|---|")
    for label, code in (
            ("`pvpython -c pass`", "pass"),
            ("+ import meshcad_vtk.vtk.filters", "import meshcad_vtk.vtk.filters"),
            ("+ LoadPlugin(meshcad_plugin.py)",
             f"from paraview.simple import LoadPlugin; LoadPlugin({str(plugin)!r})")):
        sec = median(lambda: _timed(_in_env(args.prefix, ["pvpython", "-c", code]), env=env),
                     args.repeat)
        print(f"| {label} | {sec:.2f} |")
    print()
    print("| input | CLI --jobs 1 | CLI --jobs 2 | pvpython | ratio | mpirun -np 2 pvbatch | ratio |")
    print("|---|---|---|---|---|---|---|")
    for path in inputs:
        name = Path(path).name
        c1 = median(lambda: _timed(cli + [path, "-o", str(tmp / "c1.step"), "--jobs", "1"]),
                    args.repeat)
        c2 = median(lambda: _timed(cli + [path, "-o", str(tmp / "c2.step"), "--jobs", "2"]),
                    args.repeat)
        pv = median(lambda: _timed(_in_env(args.prefix, ["pvpython", example, path,
                                                          tmp / "pv.step"]), env=env),
                    args.repeat)
        row = f"| {name} | {c1:.1f} | {c2:.1f} | {pv:.1f} | {pv / c1:.2f} |"
        if args.no_mpi:
            print(row + " | |")
            continue
        mpi = median(lambda: _timed(_in_env(args.prefix, [
            "mpirun", "-np", "2", "--allow-run-as-root", "--oversubscribe", "pvbatch",
            example, path, tmp / "mpi.step"]), env=env), args.repeat)
        print(row + f" {mpi:.1f} | {mpi / c2:.2f} |", flush=True)


if __name__ == "__main__":
    main()
