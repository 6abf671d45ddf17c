"""Refined versions of a sample part, for the end-to-end benchmark, cached outside the data.

    .venv/bin/python bench/refined.py [--part pipe_bend] [--targets 10000 30000 100000 150000]

The geometry and the mesher are ``sample_data/make_samples.py``'s own (its part builders,
``mesh_part`` and ``write_outputs``: gmsh OCC, one physical surface group per CAD face,
linear tetrahedra), with the mesh size scaled down until the boundary has about the
requested number of triangles. The size factor is found on cheap surface-only meshes
(secant steps on log(triangles) vs log(size), gmsh's curvature sizing makes the power
not exactly -2), then the part is meshed in 3-D once.

The displacement is an **analytic smooth field**, not a solve: a scikit-fem direct solve of
the ~1.5 M-dof P1 system at 100 k boundary triangles takes many GB and minutes, and the
benchmark times meshcad, not the FE solver. The field is a cantilever-like bend from the
clamped faces towards the loaded faces of the sample (the same faces and direction as the
sample's load case)::

    s = ((x - c_clamp) . e) / L,        e = (c_load - c_clamp) / L,  L = |c_load - c_clamp|
    U = A (s^2 d + 0.3 s^3 (e x d))

with ``d`` the sample's traction direction and ``A`` chosen so that max |U| is 2 % of the
bounding-box diagonal, as in the samples. It is polynomial, so any refinement of the
mesh sees the same smooth deformed shape.

Files (per target, in ``bench/.cache/refined/``, which git ignores), as make_samples writes
them: ``<part>_<k>k.msh`` (gmsh 4.1 ASCII, triangles tagged gmsh:physical /
gmsh:geometrical, ``U`` as $NodeData), ``<part>_<k>k.vtu`` (tetra + ``U``, no tags) and
``<part>_<k>k_tagged.vtu`` (plus the triangles with ``face_id``), and a
``<part>_<k>k.json`` sidecar with the counts and the generator settings. A file is made
again only when its sidecar is missing or its settings differ.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CACHE = HERE / ".cache" / "refined"
MAKE_SAMPLES = ROOT / "sample_data" / "make_samples.py"
TARGETS = (10_000, 30_000, 100_000, 150_000)
#: Accept a surface mesh with target <= triangles <= (1 + TARGET_SLACK) target, so that
#: "100k" really has at least 100,000 boundary triangles.
TARGET_SLACK = 0.08
#: Bump when the generator changes in a way that changes the files.
GENERATOR_VERSION = 2


def _make_samples():
    """sample_data/make_samples.py as a module (it is a script, not a package)."""
    spec = importlib.util.spec_from_file_location("make_samples", MAKE_SAMPLES)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _surface_triangles(ms, builder, size, name):
    """Boundary triangle count of a surface-only mesh of the part at mesh size ``size``."""
    import gmsh

    gmsh.model.add(name)
    builder()
    gmsh.option.setNumber("Mesh.MeshSizeMin", size[0])
    gmsh.option.setNumber("Mesh.MeshSizeMax", size[1])
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 12)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.RandomSeed", 1)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.model.mesh.generate(2)
    _, tags, _ = gmsh.model.mesh.getElements(2)
    gmsh.model.remove()
    return sum(len(t) for t in tags)


def size_factor(ms, part, target, *, max_steps=6):
    """Scale of the sample's (min, max) tet4 mesh size giving about ``target`` triangles.

    Aims at the middle of [target, (1 + TARGET_SLACK) target].
    Returns (factor, triangles of the surface mesh at that factor).
    """
    builder, _, sizes = ms.PARTS[part]
    s0 = sizes[1]
    f, n = 1.0, _surface_triangles(ms, builder, s0, f"{part}_probe")
    power = -2.0  # triangles ~ size^-2 away from curvature-limited regions
    aim = target * (1.0 + 0.5 * TARGET_SLACK)
    for step in range(max_steps):
        if target <= n <= (1.0 + TARGET_SLACK) * target:
            break
        f_new = f * (aim / n) ** (1.0 / power)
        n_new = _surface_triangles(ms, builder, (s0[0] * f_new, s0[1] * f_new),
                                   f"{part}_probe{step}")
        if n_new != n and f_new != f:
            power = math.log(n_new / n) / math.log(f_new / f)
            power = min(-1.0, max(-3.0, power))
        f, n = f_new, n_new
    return f, n


def analytic_displacement(points, clamp_center, load_center, direction, diagonal,
                          *, fraction=0.02):
    """The smooth bend field of the module docstring.

    Parameters
    ----------
    points : (n, 3) float
    clamp_center, load_center, direction : (3,) float
    diagonal : float
        Bounding-box diagonal of the part; max |U| = ``fraction * diagonal``.

    Returns
    -------
    (n, 3) float
    """
    axis = np.asarray(load_center, float) - np.asarray(clamp_center, float)
    length = np.linalg.norm(axis)
    e = axis / length
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    s = (np.asarray(points, float) - clamp_center) @ e / length
    U = np.outer(s ** 2, d) + 0.3 * np.outer(s ** 3, np.cross(e, d))
    return U * (fraction * diagonal / np.linalg.norm(U, axis=1).max())


def _center(tags):
    import gmsh

    boxes = np.array([gmsh.model.getBoundingBox(2, t) for t in tags])
    lo, hi = boxes[:, :3].min(0), boxes[:, 3:].max(0)
    return 0.5 * (lo + hi)


def _settings(part, target):
    return {"generator": "bench/refined.py", "version": GENERATOR_VERSION, "part": part,
            "target_triangles": int(target), "field": "analytic bend (bench/refined.py)"}


def refined_sample(part="pipe_bend", target=100_000, *, cache=CACHE, verbose=True):
    """Make (or find in the cache) a refined ``part`` with about ``target`` boundary triangles.

    Parameters
    ----------
    part : str
        A key of make_samples.PARTS ("pipe_bend" or "l_bracket").
    target : int
        Wanted number of boundary triangles: the result has between ``target`` and
        ``(1 + TARGET_SLACK) target`` (unless the size search runs out of steps).
    cache : path-like
        Output folder.

    Returns
    -------
    dict
        The sidecar: ``msh``, ``vtu``, ``tagged_vtu`` (paths), ``boundary_triangles``,
        ``nodes``, ``tetra``, ``size`` (min, max mesh size, mm), ``seconds`` (generation).
    """
    cache = Path(cache)
    stem = f"{part}_{int(round(target / 1000))}k"
    sidecar = cache / f"{stem}.json"
    want = _settings(part, target)
    if sidecar.exists():
        info = json.loads(sidecar.read_text())
        if all(info.get(k) == v for k, v in want.items()) and all(
                (cache / info[k]).exists() for k in ("msh", "vtu", "tagged_vtu")):
            return {**info, **{k: str(cache / info[k]) for k in ("msh", "vtu", "tagged_vtu")}}
    cache.mkdir(parents=True, exist_ok=True)
    import gmsh

    ms = _make_samples()
    t0 = time.perf_counter()
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        f, n_surf = size_factor(ms, part, target)
        builder, _, sizes = ms.PARTS[part]
        size = (sizes[1][0] * f, sizes[1][1] * f)
        if verbose:
            print(f"... {stem}: size factor {f:.3f} ({size[0]:.3f}, {size[1]:.3f}) mm, "
                  f"~{n_surf} surface triangles; meshing in 3-D", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            info = ms.mesh_part(builder, size, 1, Path(tmp), stem)
            m = info["mesh"]
            pts = m.points
            diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
            U = analytic_displacement(pts, _center(info["clamp"]), _center(info["load"]),
                                      info["direction"], diag)
            with contextlib.redirect_stdout(io.StringIO()):
                ms.write_outputs(info, U, cache, stem, 1)
        tris = len(m.cells_dict["triangle"])
        tets = len(m.cells_dict["tetra"])
    finally:
        gmsh.finalize()
    out = {**want, "msh": f"{stem}.msh", "vtu": f"{stem}.vtu",
           "tagged_vtu": f"{stem}_tagged.vtu", "boundary_triangles": tris,
           "nodes": int(len(pts)), "tetra": tets, "cad_faces": int(info["faces"]),
           "size": [round(size[0], 5), round(size[1], 5)], "size_factor": round(f, 5),
           "max_displacement": float(np.linalg.norm(U, axis=1).max()),
           "seconds": round(time.perf_counter() - t0, 2)}
    sidecar.write_text(json.dumps(out, indent=1) + "\n")
    if verbose:
        print(f"... {stem}: {tris} boundary triangles, {tets} tetra, {len(pts)} nodes, "
              f"{out['seconds']:.0f} s", file=sys.stderr, flush=True)
    return {**out, **{k: str(cache / out[k]) for k in ("msh", "vtu", "tagged_vtu")}}


def refined_samples(part="pipe_bend", targets=TARGETS, *, cache=CACHE, verbose=True):
    """:func:`refined_sample` for each target; returns the list of sidecars."""
    return [refined_sample(part, t, cache=cache, verbose=verbose) for t in targets]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="pipe_bend", choices=["pipe_bend", "l_bracket"])
    ap.add_argument("--targets", type=int, nargs="+", default=list(TARGETS))
    ap.add_argument("--cache", type=Path, default=CACHE)
    args = ap.parse_args(argv)
    for info in refined_samples(args.part, args.targets, cache=args.cache):
        print(f"{os.path.basename(info['msh'])}: {info['boundary_triangles']} boundary "
              f"triangles, {info['tetra']} tetra, {info['nodes']} nodes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
