"""Build corpus cases: part, FE mesh, analytic deformation, files, truth, ``case.json``.

Everything random comes from ``numpy.random.default_rng([seed, index, attempt, k])``
(k = 0 geometry, 1 mesh choice, 2 deformation), families are dealt in seeded
permutations (stratified), gmsh runs one thread with a fixed seed and the STEP header
date is fixed: the same seed gives the same parts and the same files. A case whose mesh
fails (or would be too large) is drawn again with the next ``attempt`` and the reason is
logged in ``make_log.json``.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import gmsh
import numpy as np

from . import deform, files, truth as truth_mod
from .families import FAMILIES
from .fe_mesh import ELEMENTS, MeshError, generate, tag_physical, write_tagged_msh

__all__ = ["SETTINGS", "plan", "make_case", "make_corpus"]

#: ``full`` for the corpus, ``quick`` for CI: coarser meshes, a coarser truth, no extras.
SETTINGS = {
    "full": dict(factors=(0.25, 0.5, 1.0), triangle_budget=8000, cell_budget=15000,
                 truth_points=96, truth_size=1 / 80, extras=1 / 8),
    "quick": dict(factors=(0.5, 1.0), triangle_budget=2500, cell_budget=6000,
                  truth_points=48, truth_size=1 / 50, extras=0.0),
}
#: Attempts per case before it is skipped.
ATTEMPTS = 6
#: Share of quadratic cases; share of hexahedral meshes where the part allows them.
QUADRATIC, HEX = 0.25, 0.5
#: Nodes of the paper's case (one freeform face).
PAPER_NODES = 200


class BudgetError(RuntimeError):
    """The drawn part would mesh into more elements than the setting allows."""


def plan(seed, n, families=None):
    """(index, family) of each case: families dealt in seeded permutations, so every
    family gets n / len(families) cases, give or take one."""
    names = sorted(families or FAMILIES)
    out = []
    for block in range((n + len(names) - 1) // len(names)):
        perm = np.random.default_rng([seed, 10 ** 6 + block]).permutation(names)
        out += [str(f) for f in perm]
    return list(enumerate(out[:n]))


@contextlib.contextmanager
def _quiet_stdout():
    """OCCT's STEP writer prints to the process's stdout (file descriptor 1), past gmsh's
    own terminal switch: send it to /dev/null meanwhile."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def _write_step(path):
    """gmsh's STEP of the current model with a fixed header date (reproducible bytes)."""
    with _quiet_stdout():
        gmsh.write(str(path))
    text = re.sub(r"(FILE_NAME\('[^']*',')[^']*'", r"\g<1>2000-01-01T00:00:00'",
                  Path(path).read_text(), count=1)
    # OCCT numbers the products of every STEP file a process writes: 1, 2, ...
    text = re.sub(r"(Open CASCADE STEP translator [\d.]+ )\d+", r"\g<1>1", text)
    Path(path).write_text(text)


def _bodies(shell):
    """Volumes with their faces (one body per volume), or the surfaces of a shell."""
    if shell:
        return [dict(volume=None, faces=sorted(t for _, t in gmsh.model.getEntities(2)))]
    return [dict(volume=int(v), faces=sorted(int(s) for s in gmsh.model.getAdjacencies(3, v)[1]))
            for _, v in sorted(gmsh.model.getEntities(3))]


def _face_boxes(bodies):
    return {s: gmsh.model.getBoundingBox(2, s) for b in bodies for s in b["faces"]}


def _estimate(bodies, h, hexa):
    """Boundary triangles and volume cells a uniform mesh of size h will have, roughly."""
    occ = gmsh.model.occ
    area = sum(occ.getMass(2, s) for b in bodies for s in b["faces"])
    vol = sum(occ.getMass(3, b["volume"]) for b in bodies if b["volume"] is not None)
    return 2.3 * area / h ** 2, (1.2 if hexa else 8.0) * vol / h ** 3


def _draw_choice(rng, family, setting):
    """Element kind and size factor of a case."""
    fam = FAMILIES[family]
    quadratic = bool(rng.random() < QUADRATIC)
    if fam.shell:
        element = "tri3" if family == "paper_face" else ("tri6" if quadratic else "tri3")
    else:
        hexa = fam.hex is not None and bool(rng.random() < HEX)
        element = {(False, False): "tet4", (True, False): "tet10",
                   (False, True): "hex8", (True, True): "hex20"}[(quadratic, hexa)]
    factors = setting["factors"]
    if family == "thin_box":  # a wall of 1 to 2 elements
        factors = [f for f in factors if f >= 0.5]
    extras = bool(rng.random() < setting["extras"])
    return element, float(rng.choice(factors)), extras


def _extrusion_height(params):
    return params["thickness"] if "thickness" in params else params["length"]


def _mesh_paper_face(bodies):
    """The paper's case: size the uniform mesh so the face has about PAPER_NODES nodes."""
    area = sum(gmsh.model.occ.getMass(2, s) for s in bodies[0]["faces"])
    h = np.sqrt(area / (0.9 * PAPER_NODES))
    for _ in range(6):
        gmsh.model.mesh.clear()
        generate("tri3", h)
        n = len(gmsh.model.mesh.getNodes()[0])
        if abs(n - PAPER_NODES) <= 0.1 * PAPER_NODES:
            break
        h *= np.sqrt(n / PAPER_NODES)
    return float(h)


def _build_truth(family, params, bodies_fe, deformation, setting):
    """The truth in a fresh model: dense faces, outward orientation, volumes."""
    fam = FAMILIES[family]
    gmsh.model.add("truth")
    fam.build(params)
    bodies = _bodies(fam.shell)
    boxes = _face_boxes(bodies)
    ref = {s: box for s, box in bodies_fe["boxes"].items()}
    if set(boxes) != set(ref) or any(not np.allclose(boxes[s], ref[s], atol=1e-6) for s in ref):
        raise MeshError("the rebuilt part's faces differ from the meshed part's")
    lo = np.min([b[:3] for b in boxes.values()], axis=0)
    hi = np.max([b[3:] for b in boxes.values()], axis=0)
    size = float(np.linalg.norm(hi - lo))
    t = truth_mod.fine_faces(bodies, lambda p: deform.phi(p, deformation),
                             size_max=setting["truth_size"] * size,
                             curvature_points=setting["truth_points"])
    face_body = np.array([k for k, b in enumerate(bodies) for _ in b["faces"]])
    tris = t["triangles"]
    vol, vol_cad, check = [], [], []
    feature = FAMILIES[family].feature(params)
    for k, b in enumerate(bodies):
        if b["volume"] is None:
            vol.append(np.nan), vol_cad.append(np.nan), check.append(np.nan)
            continue
        tris = truth_mod.orient_outward(t["reference"], tris, t["triangle_face"], b["faces"],
                                        offset=0.01 * feature)
        sel = np.isin(t["triangle_face"], b["faces"])
        exact = gmsh.model.occ.getMass(3, b["volume"])
        ref_v = truth_mod.divergence_volume(t["reference"], tris[sel])
        # The facets cut inside curved faces by the same share before and after the
        # smooth map phi, to first order: correct the deformed sum by the undeformed
        # ratio (what is left is about |volume_check| x |grad u|).
        vol.append(truth_mod.divergence_volume(t["points"], tris[sel]) * exact / ref_v)
        vol_cad.append(exact)
        check.append((ref_v - exact) / exact)
    t["triangles"] = tris
    gmsh.model.remove()
    pts = t["points"]
    t.update(face_body=face_body, body_volume=np.array(vol), body_volume_cad=np.array(vol_cad),
             volume_check=np.array(check), body_faces=np.array([len(b["faces"]) for b in bodies]),
             diagonal=np.array(float(np.linalg.norm(pts.max(0) - pts.min(0)))))
    return t


def _mesh_fe(folder, family, params, element, h, setting):
    """Build the part in model "fe", write cad.step, tag and mesh it (left current).

    Returns
    -------
    h, layers, bodies, boxes
        The element size used (the paper's case sizes its own), the extrusion layers
        (hex extrusions), the bodies and each face's bounding box.

    Raises
    ------
    BudgetError
        The mesh has more facets or cells than the setting allows.
    """
    fam = FAMILIES[family]
    is_hex = ELEMENTS[element][3]
    layers = (max(1, int(round(_extrusion_height(params) / h)))
              if is_hex and fam.hex == "extrude" else None)
    gmsh.model.add("fe")
    fam.build(params, layers=layers)
    bodies = _bodies(fam.shell)
    boxes = _face_boxes(bodies)
    # Quadratic files are larger: fewer cells.
    cell_budget = setting["cell_budget"] * (0.25 if ELEMENTS[element][2] == 2 else 1.0)
    if not fam.shell:
        # A cheap early out before meshing (the estimates are rough: 3x slack); the
        # mesh itself is checked below.
        tri_est, cell_est = _estimate(bodies, h, is_hex)
        if tri_est > 3 * setting["triangle_budget"] or cell_est > 3 * cell_budget:
            raise BudgetError(f"{element} h={h:.3g}: about {tri_est:.0f} boundary triangles "
                              f"and {cell_est:.0f} cells, over the budget")
    folder.mkdir(parents=True, exist_ok=True)
    _write_step(folder / "cad.step")
    tag_physical(bodies)
    if family == "paper_face":
        return _mesh_paper_face(bodies), layers, bodies, boxes
    generate(element, h, hex_kind=fam.hex if is_hex else None)
    n_cells = sum(len(t_) for t_ in gmsh.model.mesh.getElements(2 if fam.shell else 3)[1])
    n_tri = sum(len(t_) for t_ in gmsh.model.mesh.getElements(2)[1])
    if n_cells > cell_budget or n_tri > setting["triangle_budget"]:
        raise BudgetError(f"{element} h={h:.3g}: {n_tri} boundary facets and {n_cells} "
                          "cells, over the budget")
    return h, layers, bodies, boxes


def _make(folder, seed, index, family, attempt, quick, overrides):
    """One attempt at one case; raises MeshError / BudgetError / RuntimeError."""
    setting = SETTINGS["quick" if quick else "full"]
    fam = FAMILIES[family]
    ss = [np.random.default_rng([seed, index, attempt, k]) for k in range(3)]
    params = fam.draw(ss[0])
    element, factor, extras = _draw_choice(ss[1], family, setting)
    element = overrides.get("element", element)
    factor = float(overrides.get("mesh_factor", factor))
    extras = bool(overrides.get("extras", extras))
    feature = fam.feature(params)
    drawn = factor
    # Over the budget: the next coarser size of the same part before a new part.
    sizes = ([factor] if "mesh_factor" in overrides
             else [f for f in setting["factors"] if f >= factor] or [factor])
    for k, factor in enumerate(sizes):
        try:
            h, layers, bodies, boxes = _mesh_fe(folder, family, params, element,
                                                factor * feature, setting)
            break
        except BudgetError:
            for name in gmsh.model.list():
                gmsh.model.setCurrent(name)
                gmsh.model.remove()
            if k == len(sizes) - 1:
                raise
    _, coords, _ = gmsh.model.mesh.getNodes()
    coords = coords.reshape(-1, 3)
    deformation = deform.draw(ss[2], coords, fraction=overrides.get("fraction"))
    write_tagged_msh(folder / "tagged.msh", "fe",
                     lambda p: deform.displacement(p, deformation))
    gmsh.model.remove()

    t = _build_truth(family, params, dict(boxes=boxes), deformation, setting)
    truth_mod.write_truth(folder / "truth.npz", t)

    points, u, cells = files.read_msh(folder / "tagged.msh")
    files.write_vtu(folder / "untagged.vtu", points + u, cells)
    files.write_inp(folder / "deformed.inp", points + u, cells,
                    heading=f"meshcad corpus case {folder.name}: deformed nodes, mm")
    ccx = None
    if extras:
        files.write_exodus(folder / "exodus.exo", points, u, cells)
        ccx = files.run_calculix(folder, points, cells)
    counts = {t_: int(len(c)) for t_, c in cells}
    case = dict(
        id=folder.name, index=index, seed=seed, attempt=attempt, quick=quick,
        family=family, description=fam.description, shell=fam.shell, params=params,
        element=element, order=ELEMENTS[element][2], mesh_factor=factor,
        mesh_factor_drawn=drawn, feature_size=feature,
        h=h, layers=layers, cells=counts, nodes=int(len(points)),
        bodies=[dict(faces=b["faces"], volume_tag=b["volume"]) for b in bodies],
        body_faces=[len(b["faces"]) for b in bodies],
        cad_faces=int(sum(len(b["faces"]) for b in bodies)),
        deformation=deformation,
        truth=dict(method="each CAD face meshed finely (curvature refinement, "
                          f"{setting['truth_points']} points per 2 pi, size <= "
                          f"{setting['truth_size']:.3g} of the diagonal) and mapped by phi; "
                          "volume by the divergence theorem on the closed deformed "
                          "triangulation, times the exact/triangulated ratio of the "
                          "undeformed volume (volume_check: that ratio - 1)",
                   points=int(len(t["points"])), triangles=int(len(t["triangles"])),
                   chord_max=float(t["chord_max"].max()),
                   chord_rms=float(np.sqrt(np.mean(t["chord_rms"] ** 2))),
                   chord_max_rel=float(t["chord_max"].max() / t["diagonal"]),
                   body_volume=[None if np.isnan(v) else float(v) for v in t["body_volume"]],
                   volume_check=[None if np.isnan(v) else float(v) for v in t["volume_check"]],
                   volume_error_estimate=[
                       None if np.isnan(v) else
                       float(abs(v) * (2 * deformation["max_gradient"] + abs(v)))
                       for v in t["volume_check"]],
                   diagonal=float(t["diagonal"])),
        files=dict(tagged="tagged.msh", untagged="untagged.vtu", deformed="deformed.inp",
                   cad="cad.step", truth="truth.npz",
                   exodus="exodus.exo" if extras else None,
                   ccx="ccx.frd" if ccx else None),
        ccx=ccx, generator=dict(gmsh=gmsh.__version__, numpy=np.__version__))
    (folder / "case.json").write_text(json.dumps(case, indent=1) + "\n")
    # The FE mesh against the truth: the bar a reconstruction has to clear.
    from .score import mesh_figures

    case["mesh"] = mesh_figures(folder)
    (folder / "case.json").write_text(json.dumps(case, indent=1) + "\n")
    return case


def make_case(out, seed, index, family, *, quick=False, overrides=None):
    """Build one case folder ``out/<index>_<family>``, retrying failed draws.

    Parameters
    ----------
    out : str or Path
    seed, index : int
    family : str
    quick : bool
    overrides : dict, optional
        Fixed choices instead of random ones: ``element``, ``mesh_factor``, ``extras``,
        ``fraction`` (largest displacement over the diagonal; 0 for none).

    Returns
    -------
    dict
        ``id``, ``status`` ("ok" or "skipped"), ``attempts`` (the reason each failed),
        ``seconds``.
    """
    folder = Path(out) / f"{index:03d}_{family}"
    t0 = time.perf_counter()
    failures = []
    gmsh.initialize(["-noenv"], readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        for attempt in range(ATTEMPTS):
            if folder.exists():
                shutil.rmtree(folder)
            try:
                case = _make(folder, seed, index, family, attempt, quick, overrides or {})
                return dict(id=folder.name, status="ok", attempts=failures, family=family,
                            element=case["element"],
                            seconds=round(time.perf_counter() - t0, 2))
            except Exception as exc:  # gmsh raises plain Exception; log and draw again
                failures.append(f"attempt {attempt}: {type(exc).__name__}: {exc}")
                for name in gmsh.model.list():
                    gmsh.model.setCurrent(name)
                    gmsh.model.remove()
        if folder.exists():
            shutil.rmtree(folder)
        return dict(id=folder.name, status="skipped", attempts=failures, family=family,
                    seconds=round(time.perf_counter() - t0, 2))
    finally:
        gmsh.finalize()


def _make_task(args):
    out, seed, index, family, quick = args
    return make_case(out, seed, index, family, quick=quick)


def make_corpus(out, *, n, seed, jobs=1, families=None, quick=False, log=print):
    """Build n cases into ``out`` (in parallel with ``jobs`` processes).

    Writes ``index.json`` (the cases that were made, in order) and ``make_log.json``
    (every case's attempts, failures and time).

    Returns
    -------
    list of dict
        :func:`make_case` results.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    unknown = set(families or ()) - set(FAMILIES)
    if unknown:
        raise ValueError(f"unknown families {sorted(unknown)}; known: {sorted(FAMILIES)}")
    tasks = [(str(out), seed, i, f, quick) for i, f in plan(seed, n, families)]
    t0 = time.perf_counter()
    results = []
    env = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    os.environ.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        for r in (pool.map(_make_task, tasks) if pool else map(_make_task, tasks)):
            results.append(r)
            log(f"{r['id']}: {r['status']} in {r['seconds']} s"
                + (f" ({len(r['attempts'])} failed attempts)" if r["attempts"] else ""))
    finally:
        if pool:
            pool.shutdown()
        for k, v in env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    ok = [r for r in results if r["status"] == "ok"]
    (out / "index.json").write_text(json.dumps(dict(
        seed=seed, n=n, quick=quick, families=sorted(families or FAMILIES),
        cases=[dict(id=r["id"], family=r["family"], element=r["element"]) for r in ok]),
        indent=1) + "\n")
    (out / "make_log.json").write_text(json.dumps(dict(
        seconds=round(time.perf_counter() - t0, 1), cases=results), indent=1) + "\n")
    log(f"made {len(ok)} of {n} cases in {out} in {time.perf_counter() - t0:.1f} s")
    return results
