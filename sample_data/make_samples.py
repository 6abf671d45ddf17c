"""Make the FE sample results in ``sample_data/`` from scratch.

Two parts are modelled with gmsh's OpenCASCADE kernel (units: mm), meshed with one
physical surface group per CAD face, solved for linear elasticity with scikit-fem and
written the way solvers write them:

* ``<part>_<order>.vtu``         tetra / tetra10 cells only, point field ``U`` (no tags)
* ``<part>_<order>_tagged.vtu``  the same plus the boundary triangles with a ``face_id``
                                 integer cell array (the CAD face tag)
* ``<part>_<order>.msh``         gmsh 4.1 written by gmsh itself, triangles carrying
                                 gmsh:physical / gmsh:geometrical, ``U`` as $NodeData
* ``block_hole_ccx.inp/.frd``    a CalculiX deck and result (only when ``ccx`` exists)
* ``<part>.step``                the part's CAD as gmsh writes it (OpenCASCADE's STEP
                                 writer), the geometry every mesh of that part was made
                                 from: ``meshcad morph <part>.step <result>``

and a ``manifest.json`` describing each file (tests read it).

Run with the venv that has gmsh, scikit-fem and meshio::

    .venv/bin/python sample_data/make_samples.py [--out DIR] [--no-ccx] [--cad-only]

The output is deterministic: fixed geometry, fixed mesh sizes, one gmsh thread, and the
load scaled so that the largest displacement is a fixed fraction of the part's size.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gmsh
import meshio
import numpy as np
import skfem
from scipy.spatial import cKDTree
from skfem.models.elasticity import lame_parameters, linear_elasticity

#: Steel-ish material, MPa (N/mm^2) with lengths in mm.
YOUNG = 200e3
POISSON = 0.3
#: Largest displacement of each sample as a fraction of its bounding-box diagonal.
TARGET_FRACTION = 0.02


# --------------------------------------------------------------------------- geometry

def _faces_in_box(lo, hi, tol=1e-6):
    """Surfaces whose bounding box lies inside [lo, hi] (with tolerance)."""
    ents = gmsh.model.getEntitiesInBoundingBox(*(np.asarray(lo) - tol),
                                               *(np.asarray(hi) + tol), 2)
    return sorted(t for _, t in ents)


def build_pipe_bend():
    """Flanged pipe bend: a tube bent 90 degrees, a bolted flange at one end.

    Tube outer/inner radius 10/7 mm, bend radius 40 mm about the z axis, a 12 mm straight
    leg, a 6 mm thick flange of radius 26 mm with four 6 mm bolt holes on a 34 mm pitch
    circle, and a 3 mm fillet between tube and flange. Returns (clamp faces, load faces,
    traction direction): the flange's back face is clamped, the free tube end (the
    annulus in the plane x = 0) is loaded sideways (-z).
    """
    occ = gmsh.model.occ
    rb, ro, ri, leg, thick, rf = 40.0, 10.0, 7.0, 12.0, 6.0, 26.0
    outer = occ.addTorus(0, 0, 0, rb, ro, angle=math.pi / 2)
    inner = occ.addTorus(0, 0, 0, rb, ri, angle=math.pi / 2)
    leg_o = occ.addCylinder(rb, 0, 0, 0, -leg, 0, ro)
    flange = occ.addCylinder(rb, -leg, 0, 0, -thick, 0, rf)
    bore = occ.addCylinder(rb, 0, 0, 0, -leg - thick - 2, 0, ri)
    holes = [occ.addCylinder(rb + 17 * math.cos(a), -leg + 1, 17 * math.sin(a),
                             0, -thick - 2, 0, 3.0)
             for a in (math.pi / 4 + k * math.pi / 2 for k in range(4))]
    body, _ = occ.fuse([(3, outer)], [(3, leg_o), (3, flange)])
    void, _ = occ.fuse([(3, inner)], [(3, bore)])
    body, _ = occ.cut(body, void + [(3, h) for h in holes])
    occ.synchronize()
    # The tube/flange junction: the circle of radius ro in the flange's front plane.
    junction = [e for _, e in gmsh.model.getEntitiesInBoundingBox(
        rb - ro - 1e-3, -leg - 1e-3, -ro - 1e-3, rb + ro + 1e-3, -leg + 1e-3, ro + 1e-3, 1)]
    occ.fillet([body[0][1]], junction, [3.0])
    occ.synchronize()
    y_back = -leg - thick
    clamp = _faces_in_box((rb - rf, y_back, -rf), (rb + rf, y_back, rf))
    load = _faces_in_box((0, rb - ro, -ro), (0, rb + ro, ro))
    return clamp, load, (0.0, 0.0, -1.0)


def build_l_bracket():
    """Filleted L-bracket with through holes.

    Base 60 x 40 x 8 mm, upright 8 mm thick and 50 mm tall, 6 mm inner fillet and a
    concentric 14 mm outer (heel) fillet, 8 mm rounds on the base's free corners, a 12 mm
    through hole in the upright and a 10 mm hole in the base. Returns (clamp faces, load
    faces, traction direction): the base's underside is clamped, the top of the upright
    is pushed in +x.
    """
    occ = gmsh.model.occ
    base = occ.addBox(0, 0, 0, 60, 40, 8)
    upright = occ.addBox(0, 0, 0, 8, 40, 50)
    body, _ = occ.fuse([(3, base)], [(3, upright)])
    occ.synchronize()
    vol = body[0][1]

    def edges_in(lo, hi, tol=1e-6):
        return [e for _, e in gmsh.model.getEntitiesInBoundingBox(
            *(np.asarray(lo) - tol), *(np.asarray(hi) + tol), 1)]

    inner = edges_in((8, 0, 8), (8, 40, 8))
    heel = edges_in((0, 0, 0), (0, 40, 0))
    corners = edges_in((60, 0, 0), (60, 0, 8)) + edges_in((60, 40, 0), (60, 40, 8))
    out = occ.fillet([vol], inner + heel + corners, [6.0, 14.0, 8.0, 8.0])
    vol = out[0][1]
    hole_up = occ.addCylinder(-1, 20, 32, 10, 0, 0, 6.0)
    hole_base = occ.addCylinder(40, 20, -1, 0, 0, 10, 5.0)
    occ.cut([(3, vol)], [(3, hole_up), (3, hole_base)])
    occ.synchronize()
    clamp = _faces_in_box((0, 0, 0), (60, 40, 0))
    load = _faces_in_box((0, 0, 50), (8, 40, 50))
    return clamp, load, (1.0, 0.0, 0.0)


def build_block_hole():
    """A 40 x 20 x 10 mm block with a 8 mm through hole (the small CalculiX sample).

    Clamped at x = 0, pulled in +x at x = 40.
    """
    occ = gmsh.model.occ
    box = occ.addBox(0, 0, 0, 40, 20, 10)
    hole = occ.addCylinder(20, 10, -1, 0, 0, 12, 4.0)
    occ.cut([(3, box)], [(3, hole)])
    occ.synchronize()
    clamp = _faces_in_box((0, 0, 0), (0, 20, 10))
    load = _faces_in_box((40, 0, 0), (40, 20, 10))
    return clamp, load, (1.0, 0.0, 0.0)


PARTS = {
    # name: (builder, description, {element order: mesh size (min, max) in mm}). The
    # quadratic meshes are coarser: P2 needs fewer elements, and the files stay < 1 MB.
    "pipe_bend": (build_pipe_bend, "flanged 90-degree pipe bend, 4 bolt holes, filleted "
                  "tube/flange junction", {1: (2.0, 4.0), 2: (3.0, 5.5)}),
    "l_bracket": (build_l_bracket, "filleted L-bracket with two through holes",
                  {1: (2.5, 5.0), 2: (3.0, 6.0)}),
}


# --------------------------------------------------------------------------- CAD

#: The STEP header's time stamp, pinned so that the bytes do not depend on the day.
_STAMP = "2026-01-01T00:00:00"


def write_cad(builder, path: Path, name: str):
    """The part's OpenCASCADE model as gmsh writes it to STEP (the geometry its meshes
    lie on), with the header's time stamp pinned."""
    import re

    gmsh.model.add(f"{name}_cad")
    builder()
    gmsh.write(str(path))
    text = path.read_text()
    text = re.sub(r"(FILE_NAME\('[^']*',)'[^']*'", rf"\1'{_STAMP}'", text, count=1)
    path.write_text(text)
    gmsh.model.remove()


def write_all_cad(out: Path):
    """``<part>.step`` of every part, the CalculiX block's among them."""
    parts = {name: builder for name, (builder, _, _) in PARTS.items()}
    parts["block_hole"] = build_block_hole
    for name, builder in parts.items():
        write_cad(builder, out / f"{name}.step", name)
    return sorted(f"{name}.step" for name in parts)


# --------------------------------------------------------------------------- meshing

def mesh_part(builder, size, order, workdir: Path, name: str):
    """Build, tag and mesh one part in a fresh gmsh model.

    Returns a dict with the meshio mesh read back from gmsh's own .msh, the path of that
    file, the expected CAD face count, clamp/load face tags and the traction direction.
    """
    gmsh.model.add(f"{name}_{order}")
    clamp, load, direction = builder()
    surfaces = sorted(t for _, t in gmsh.model.getEntities(2))
    volumes = [t for _, t in gmsh.model.getEntities(3)]
    if len(volumes) != 1 or not clamp or not load:
        raise RuntimeError(f"{name}: geometry gave volumes={volumes}, clamp={clamp}, "
                           f"load={load}")
    # One physical group per CAD face, physical tag = surface tag, and one for the body.
    for s in surfaces:
        gmsh.model.addPhysicalGroup(2, [s], s, name=f"face_{s}")
    gmsh.model.addPhysicalGroup(3, volumes, 1, name="solid")

    gmsh.option.setNumber("Mesh.MeshSizeMin", size[0])
    gmsh.option.setNumber("Mesh.MeshSizeMax", size[1])
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 12)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.option.setNumber("Mesh.RandomSeed", 1)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.option.setNumber("Mesh.Optimize", 1)
    gmsh.model.mesh.generate(3)
    if order == 2:
        # Midside nodes on the CAD geometry; fix any inverted curved tets.
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
        gmsh.model.mesh.setOrder(2)
        gmsh.model.mesh.optimize("HighOrder")
    gmsh.model.mesh.renumberNodes()
    gmsh.model.mesh.renumberElements()
    tags, _, _ = gmsh.model.mesh.getNodes()
    if not np.array_equal(np.sort(tags), np.arange(1, len(tags) + 1)):
        raise RuntimeError(f"{name}: gmsh node tags are not 1..N after renumbering")

    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 0)
    raw = workdir / f"{name}_{order}_raw.msh"
    gmsh.write(str(raw))
    with contextlib.redirect_stdout(io.StringIO()):  # meshio prints a blank line here
        m = meshio.read(raw)
    if len(m.points) != len(tags):
        raise RuntimeError(f"{name}: meshio read {len(m.points)} nodes, gmsh has {len(tags)}")
    return dict(mesh=m, raw=raw, faces=len(surfaces), clamp=clamp, load=load,
                direction=np.asarray(direction), model=f"{name}_{order}")


# --------------------------------------------------------------------------- solving

def solve_elasticity(m: meshio.Mesh, clamp, load, direction, order: int):
    """Linear elasticity with scikit-fem on the gmsh mesh (P1 on tetra, P2 on tetra10).

    Clamps every dof on the ``clamp`` faces and applies a uniform traction along
    ``direction`` on the ``load`` faces, then scales the solution so that the largest
    displacement is ``TARGET_FRACTION`` of the bounding-box diagonal.

    Returns (U (n, 3) at meshio's nodes, traction in MPa, dof count).
    """
    vol_type, tri_type = ("tetra", "triangle") if order == 1 else ("tetra10", "triangle6")
    tets = m.cells_dict[vol_type]
    if order == 1:
        mesh = skfem.MeshTet1(m.points.T.copy(), tets[:, :4].T.copy())
        vertex_of_point = np.arange(len(m.points))
    else:
        # MeshTet2 takes the tetra10 rows (VTK edge order, which meshio gives) and
        # renumbers the vertices to np.unique of the corner nodes.
        mesh = skfem.MeshTet2(m.points.T.copy(), tets.T.copy())
        uniq = np.unique(tets[:, :4])
        vertex_of_point = np.full(len(m.points), -1)
        vertex_of_point[uniq] = np.arange(len(uniq))
    element = skfem.ElementVector(skfem.ElementTetP1() if order == 1 else skfem.ElementTetP2())
    basis = skfem.Basis(mesh, element, intorder=2 * order)

    # Boundary facets of each face set, matched by their sorted corner vertices.
    tris = m.cells_dict[tri_type][:, :3]
    geo = m.cell_data_dict["gmsh:geometrical"][tri_type]
    bfac = mesh.boundary_facets()
    fkeys = np.sort(mesh.facets[:, bfac].T, axis=1)
    lookup = {tuple(k): f for k, f in zip(fkeys.tolist(), bfac.tolist())}

    def facets_of(face_tags):
        sel = np.isin(geo, face_tags)
        keys = np.sort(vertex_of_point[tris[sel]], axis=1)
        return np.array([lookup[tuple(k)] for k in keys.tolist()], dtype=np.int64)

    clamp_f, load_f = facets_of(clamp), facets_of(load)
    lam, mu = lame_parameters(YOUNG, POISSON)
    K = skfem.asm(linear_elasticity(lam, mu), basis)
    fbasis = skfem.FacetBasis(mesh, element, facets=load_f, intorder=2 * order)
    t_dir = direction / np.linalg.norm(direction)

    @skfem.LinearForm
    def traction(v, w):
        return t_dir[0] * v[0] + t_dir[1] * v[1] + t_dir[2] * v[2]

    f = skfem.asm(traction, fbasis)
    fixed = basis.get_dofs(facets=clamp_f).all()
    u = skfem.solve(*skfem.condense(K, f, D=fixed))

    # Dof values back to meshio's nodes by location (each node has one location).
    comps = basis.split_indices()
    locs = basis.doflocs[:, comps[0]].T
    dist, node = cKDTree(locs).query(m.points)
    if dist.max() > 1e-8 * (1 + np.abs(m.points).max()):
        raise RuntimeError("a mesh node has no dof at its location")
    U1 = np.stack([u[c][node] for c in comps], axis=1)
    size = np.linalg.norm(m.points.max(0) - m.points.min(0))
    factor = TARGET_FRACTION * size / np.linalg.norm(U1, axis=1).max()
    return U1 * factor, factor, basis.N


# --------------------------------------------------------------------------- writing

def write_outputs(info, U, out: Path, stem: str, order: int):
    """The three files of one solved mesh; returns their manifest rows."""
    m = info["mesh"]
    vol_type, tri_type = ("tetra", "triangle") if order == 1 else ("tetra10", "triangle6")
    tets = m.cells_dict[vol_type]
    tris = m.cells_dict[tri_type]
    geo = m.cell_data_dict["gmsh:geometrical"][tri_type].astype(np.int32)
    pts = m.points.astype(np.float64)
    U = U.astype(np.float64)

    plain = out / f"{stem}.vtu"
    meshio.write(plain, meshio.Mesh(pts, [(vol_type, tets)], point_data={"U": U}),
                 compression="zlib")
    tagged = out / f"{stem}_tagged.vtu"
    meshio.write(tagged, meshio.Mesh(
        pts, [(vol_type, tets), (tri_type, tris)], point_data={"U": U},
        cell_data={"face_id": [np.full(len(tets), -1, np.int32), geo]}),
        compression="zlib")

    # The .msh comes from gmsh itself: the mesh, then U as a post-processing view.
    msh = out / f"{stem}.msh"
    gmsh.model.setCurrent(info["model"])
    # tetra10 files are binary to stay small (and so a binary .msh is among the samples).
    gmsh.option.setNumber("Mesh.Binary", int(order == 2))
    gmsh.write(str(msh))
    # Append only the $NodeData block: no second copy of the mesh, no interpolation
    # matrices (gmsh writes both by default).
    gmsh.option.setNumber("PostProcessing.SaveMesh", 0)
    gmsh.option.setNumber("PostProcessing.SaveInterpolationMatrices", 0)
    node_tags, _, _ = gmsh.model.mesh.getNodes()
    view = gmsh.view.add("U")
    gmsh.view.addHomogeneousModelData(view, 0, info["model"], "NodeData",
                                      node_tags, U[node_tags.astype(np.int64) - 1].ravel(),
                                      numComponents=3)
    gmsh.view.write(view, str(msh), append=True)
    gmsh.view.remove(view)

    umax = float(np.linalg.norm(U, axis=1).max())
    common = dict(order=order, units="mm", displacement="U", nodes=len(pts),
                  volume_cells={vol_type: len(tets)}, expected_faces=info["faces"],
                  max_displacement=round(umax, 6))
    rows = [
        dict(file=plain.name, tagged=False, surface_cells={}, **common),
        dict(file=tagged.name, tagged=True, face_array="face_id",
             surface_cells={tri_type: len(tris)}, **common),
        dict(file=msh.name, tagged=True, face_array="gmsh:geometrical",
             msh_format="4.1 binary" if order == 2 else "4.1 ASCII",
             surface_cells={tri_type: len(tris)}, **common),
    ]
    return rows


# --------------------------------------------------------------------------- CalculiX

# Abaqus/CalculiX C3D10 faces by corner nodes (1-based: F1 1-2-3, F2 1-4-2, F3 2-4-3,
# F4 3-4-1), here 0-based.
_C3D10_FACES = ((0, 1, 2), (0, 3, 1), (1, 3, 2), (2, 3, 0))


def run_calculix(out: Path, workdir: Path):
    """Mesh the block with a hole (tetra10), write a CalculiX deck, run ccx, keep the .frd.

    Returns the manifest row, or None when ``ccx`` is not on PATH.
    """
    ccx = shutil.which("ccx")
    if ccx is None:
        return None
    info = mesh_part(build_block_hole, (3.0, 5.0), 2, workdir, "block_hole")
    m = info["mesh"]
    tets = m.cells_dict["tetra10"]
    tris = m.cells_dict["triangle6"]
    geo = m.cell_data_dict["gmsh:geometrical"]["triangle6"]
    # meshio gives VTK tetra10 order; CalculiX C3D10 (Abaqus) is the same node order.
    lines = ["*HEADING", "block with hole, mm, N, MPa; made by sample_data/make_samples.py",
             "*NODE"]
    lines += [f"{i + 1}, {x:.9g}, {y:.9g}, {z:.9g}" for i, (x, y, z) in enumerate(m.points)]
    lines.append("*ELEMENT, TYPE=C3D10, ELSET=SOLID")
    lines += [f"{e + 1}, " + ", ".join(str(n + 1) for n in row) for e, row in enumerate(tets)]
    clamp_nodes = np.unique(tris[np.isin(geo, info["clamp"])]) + 1
    lines.append("*NSET, NSET=CLAMP")
    lines += [", ".join(map(str, clamp_nodes[i:i + 16])) for i in range(0, len(clamp_nodes), 16)]
    # Load face: each loaded triangle -> (element, face number) by its corner nodes.
    face_of = {}
    for k, f in enumerate(_C3D10_FACES):
        for e, key in enumerate(np.sort(tets[:, f], axis=1).tolist()):
            face_of[tuple(key)] = (e + 1, k + 1)
    load_keys = np.sort(tris[np.isin(geo, info["load"])][:, :3], axis=1).tolist()
    dload = [face_of[tuple(key)] for key in load_keys]
    run = workdir / "ccx"
    run.mkdir(exist_ok=True)

    def solve(pressure):
        deck = lines + ["*MATERIAL, NAME=STEEL", "*ELASTIC", f"{YOUNG:g}, {POISSON:g}",
                        "*SOLID SECTION, ELSET=SOLID, MATERIAL=STEEL",
                        "*STEP", "*STATIC", "*BOUNDARY", "CLAMP, 1, 3, 0.0", "*DLOAD"]
        deck += [f"{e}, P{k}, {pressure:.6g}" for e, k in dload]
        deck += ["*NODE FILE", "U", "*EL FILE", "S", "*END STEP", ""]
        (run / "job.inp").write_text("\n".join(deck))
        proc = subprocess.run([ccx, "-i", "job"], cwd=run, capture_output=True, text=True,
                              env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})
        frd = run / "job.frd"
        if proc.returncode != 0 or not frd.exists():
            raise RuntimeError(f"ccx failed ({proc.returncode}):\n{proc.stdout[-2000:]}")
        return "\n".join(deck), frd

    # Linear problem: a unit-pressure run fixes the pressure that gives the target
    # displacement (negative pressure = tension on the end face).
    size = float(np.linalg.norm(m.points.max(0) - m.points.min(0)))
    _, frd = solve(-1.0)
    pressure = -round(TARGET_FRACTION * size / _frd_max_displacement(frd), 1)
    deck, frd = solve(pressure)
    inp = out / "block_hole_ccx.inp"
    inp.write_text(deck)
    target = out / "block_hole_ccx.frd"
    # Drop the run-date/time lines so reruns give the same bytes.
    text = [ln for ln in frd.read_text().splitlines(keepends=True)
            if not ln.lstrip().startswith(("1UDATE", "1UTIME"))]
    target.write_text("".join(text))
    disp = _frd_max_displacement(target)
    return dict(file=target.name, part="block_hole", order=2, units="mm", tagged=False,
                displacement="DISP", nodes=len(m.points), volume_cells={"tetra10": len(tets)},
                surface_cells={}, expected_faces=info["faces"],
                max_displacement=round(disp, 6), solver="CalculiX ccx",
                load=f"pressure {pressure:g} MPa on the x=40 face, x=0 face clamped",
                clamped_faces=info["clamp"], loaded_faces=info["load"],
                traction_direction=info["direction"].tolist(), traction_mpa=-pressure,
                readable_by_read_fe=False, source_deck=inp.name)


def _frd_max_displacement(path: Path) -> float:
    """Largest |DISP| in an ASCII .frd (fixed columns: ' -1', node id I10, 3 x E12.5)."""
    umax, in_disp = 0.0, False
    for ln in path.read_text().splitlines():
        if ln.startswith(" -4  DISP"):
            in_disp = True
        elif in_disp and ln.startswith(" -1"):
            vals = [float(ln[13 + 12 * i:25 + 12 * i]) for i in range(3)]
            umax = max(umax, math.sqrt(sum(v * v for v in vals)))
        elif in_disp and ln.startswith(" -3"):
            in_disp = False
    return umax


# --------------------------------------------------------------------------- README

_BEGIN, _END = "<!-- files:begin -->", "<!-- files:end -->"


def files_table(rows) -> str:
    """The README's file table (Markdown) from the manifest rows."""
    out = ["| file | part | elements | nodes | tags | CAD faces | max \\|U\\| (mm) | load "
           "(MPa) | size (bytes) |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        order = "linear" if r["order"] == 1 else "quadratic"
        cells = " + ".join(f"{n} {t}" for t, n in {**r["volume_cells"],
                                                     **r["surface_cells"]}.items())
        if not r["tagged"]:
            tags = "none"
        elif r["face_array"] == "face_id":
            tags = f"`face_id` on {', '.join(r['surface_cells'])}"
        else:
            tags = f"gmsh:physical / gmsh:geometrical ({r['msh_format']})"
        out.append(f"| `{r['file']}` | {r['part']}, {order} | {cells} | {r['nodes']} | {tags} "
                   f"| {r['expected_faces']} | {r['max_displacement']:.6f} "
                   f"| {r['traction_mpa']:.4g} | {r['bytes']} |")
    return "\n".join(out)


def update_readme(readme: Path, rows) -> None:
    """Replace the table between the README's markers (nothing when they are absent)."""
    if not readme.exists():
        return
    text = readme.read_text()
    if _BEGIN not in text or _END not in text:
        return
    head, rest = text.split(_BEGIN, 1)
    _, tail = rest.split(_END, 1)
    readme.write_text(f"{head}{_BEGIN}\n{files_table(rows)}\n{_END}{tail}")


# --------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                    help="output directory (default: the folder of this script)")
    ap.add_argument("--no-ccx", action="store_true", help="skip the CalculiX sample")
    ap.add_argument("--cad-only", action="store_true",
                    help="write only the parts' STEP files (the meshes stay as they are)")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.cad_only:
        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        try:
            names = write_all_cad(out)
        finally:
            gmsh.finalize()
        print(f"wrote {', '.join(names)} to {out}")
        return 0
    rows = []
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            for name, (builder, desc, sizes) in PARTS.items():
                for order, size in sizes.items():
                    info = mesh_part(builder, size, order, work, name)
                    U, factor, ndof = solve_elasticity(info["mesh"], info["clamp"],
                                                       info["load"], info["direction"], order)
                    stem = f"{name}_{'tet4' if order == 1 else 'tet10'}"
                    load = (f"traction {factor:.4g} MPa along {info['direction'].tolist()} on "
                            f"faces {info['load']}, faces {info['clamp']} clamped")
                    for row in write_outputs(info, U, out, stem, order):
                        row.update(part=name, description=desc, load=load,
                                   clamped_faces=info["clamp"], loaded_faces=info["load"],
                                   traction_direction=info["direction"].tolist(),
                                   traction_mpa=round(float(factor), 4),
                                   solver=f"scikit-fem {skfem.__version__}, "
                                          f"{'P1' if order == 1 else 'P2 isoparametric'}, "
                                          f"{ndof} dofs",
                                   readable_by_read_fe=True)
                        rows.append(row)
                    print(f"{stem}: faces={info['faces']} cells={rows[-1]['volume_cells']} "
                          f"umax={rows[-1]['max_displacement']:.4g} mm", flush=True)
            write_all_cad(out)
            if not args.no_ccx:
                row = run_calculix(out, work)
                if row is not None:
                    rows.append(row)
                    print(f"{row['file']}: umax={row['max_displacement']:.4g} mm", flush=True)
    finally:
        gmsh.finalize()
    for row in rows:
        row["bytes"] = (out / row["file"]).stat().st_size
    manifest = dict(
        generator="sample_data/make_samples.py",
        gmsh=gmsh.__version__, meshio=meshio.__version__, scikit_fem=skfem.__version__,
        units="mm, N, MPa", material=dict(E=YOUNG, nu=POISSON),
        target_max_displacement="2% of the bounding-box diagonal",
        files=rows)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    update_readme(out / "README.md", rows)
    print(f"wrote {len(rows)} files to {out} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
