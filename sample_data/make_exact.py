"""Make the exact-deformation samples ``sample_data/exact_<part>_*`` from scratch.

A CAD part (gmsh's OpenCASCADE kernel, units mm) is meshed with one physical surface
group per CAD face, and every node is moved by a smooth analytic map ``phi`` (a
beam-like bend, a twist and a sine bulge; :func:`displacement`). Because each node sits
on its CAD face (tet10 midside nodes too), the deformed boundary nodes lie *exactly* on
the deformed CAD faces ``phi(face)``, and those faces are known to any accuracy: each one
is meshed again, finely, on its own and mapped by ``phi``. ``tests/test_exact.py``
compares the fitted surfaces against these dense samples.

Written, per part:

* ``exact_<part>_tet4.msh``, ``exact_<part>_tet10.msh``  gmsh 4.1 written by gmsh itself
  (tet4 ASCII, tet10 binary), triangles carrying gmsh:physical / gmsh:geometrical = the
  surface tag, the point field ``U = phi(x) - x`` appended as one ``$NodeData`` block.
* ``exact_<part>_faces.npz``  per CAD face ``face_<tag>_points`` (n, 3) float32, the
  fine samples mapped by phi, and ``face_<tag>_triangles`` (m, 3) int32; plus
  ``face_ids``, ``chord_max`` / ``chord_rms`` (how far the sample triangles' centroids
  are from the exact deformed face, mm), ``border_max`` (how far the samples' border
  edges are from the face's deformed boundary curves, mm), ``diagonal`` and ``formula``.

and the part's entry under ``"exact"`` in ``manifest.json`` (other keys are kept).

Run with the venv that has gmsh and meshio::

    .venv/bin/python sample_data/make_exact.py [--out DIR]

Deterministic: fixed geometry and sizes, one gmsh thread, fixed random seed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gmsh
import numpy as np
from scipy.integrate import trapezoid
from scipy.spatial import cKDTree

# --------------------------------------------------------------------------- the part

#: Block size (mm) and the deformation's reference axis (the block's centre line).
LENGTH, WIDTH, HEIGHT = 40.0, 20.0, 10.0
YC, ZC = WIDTH / 2, HEIGHT / 2
HOLE = (15.0, 10.0, 4.0)  # x, y, radius of the through hole along z
FILLET = 3.0  # radius of the round on the edge y = WIDTH, z = HEIGHT

#: Deformation amplitudes: tip deflection (mm), tip twist (rad), bulge height (mm).
BEND, TWIST, BULGE = 0.8, 0.05, 0.25

FORMULA = (
    "s = x/L, w = A s^2, w' = 2 A s / L, t = B s, b = C sin(pi s) sin(pi y / W); "
    "u_x = -(z - zc) w'; "
    "u_y = (cos t - 1)(y - yc) - sin t (z - zc); "
    "u_z = sin t (y - yc) + (cos t - 1)(z - zc) + w + b; "
    f"L = {LENGTH:g}, W = {WIDTH:g}, yc = {YC:g}, zc = {ZC:g}, "
    f"A = {BEND:g} mm, B = {TWIST:g} rad, C = {BULGE:g} mm"
)


def displacement(p):
    """U = phi(p) - p, the exact displacement: (n, 3) float from (n, 3) points (mm).

    Plane sections of a beam along x rotate with the bend (Euler-Bernoulli: u_x =
    -(z - zc) w'), the sections twist by t = B x/L about the centre line, and the top and
    bottom bulge by a sine. Every term vanishes at x = 0 (that face stays put, exactly:
    U is written in displacement form, so no p + U - p round-off).
    """
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    s = x / LENGTH
    w = BEND * s ** 2
    wp = 2.0 * BEND * s / LENGTH
    t = TWIST * s
    b = BULGE * np.sin(np.pi * s) * np.sin(np.pi * y / WIDTH)
    dy, dz = y - YC, z - ZC
    c1 = np.cos(t) - 1.0
    st = np.sin(t)
    return np.column_stack([-dz * wp, c1 * dy - st * dz, st * dy + c1 * dz + w + b])


def phi(p):
    """The deformation map phi(p) = p + U(p)."""
    return p + displacement(p)


def build_block():
    """40 x 20 x 10 block, a d 8 through hole along z at (15, 10), r 3 round on the edge
    y = 20, z = 10. Eight CAD faces: six (trimmed) planes, the hole, the round."""
    occ = gmsh.model.occ
    box = occ.addBox(0, 0, 0, LENGTH, WIDTH, HEIGHT)
    occ.synchronize()
    tol = 1e-6
    edge = [e for _, e in gmsh.model.getEntitiesInBoundingBox(
        -tol, WIDTH - tol, HEIGHT - tol, LENGTH + tol, WIDTH + tol, HEIGHT + tol, 1)]
    out = occ.fillet([box], edge, [FILLET])
    hx, hy, hr = HOLE
    hole = occ.addCylinder(hx, hy, -1, 0, 0, HEIGHT + 2, hr)
    occ.cut([out[0]], [(3, hole)])
    occ.synchronize()


PARTS = {"block": (build_block, "40 x 20 x 10 mm block, d 8 through hole, r 3 round edge")}

#: FE mesh sizes (min, max) mm and curvature sizing, per element order.
FE_SIZES = {1: (1.5, 3.0), 2: (2.5, 4.0)}
FE_CURVATURE = 16
#: The dense exact samples: points per 2 pi of curvature and the size bounds (mm).
FINE_CURVATURE, FINE_MIN, FINE_MAX = 100, 0.1, 1.0
#: Largest sagitta (mm) of a grid segment on the curved faces' samples.
GRID_SAGITTA = 2e-4


# --------------------------------------------------------------------------- meshing

def _options(size_min, size_max, curvature):
    gmsh.option.setNumber("Mesh.MeshSizeMin", size_min)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size_max)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", curvature)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.option.setNumber("Mesh.RandomSeed", 1)
    gmsh.option.setNumber("General.NumThreads", 1)
    gmsh.option.setNumber("Mesh.Optimize", 1)
    gmsh.option.setNumber("Mesh.MinimumCirclePoints", 7)  # gmsh's default


def _new_model(name, builder):
    gmsh.model.add(name)
    builder()
    surfaces = sorted(t for _, t in gmsh.model.getEntities(2))
    volumes = [t for _, t in gmsh.model.getEntities(3)]
    if len(volumes) != 1:
        raise RuntimeError(f"{name}: geometry gave volumes={volumes}")
    return surfaces, volumes


def _surface(s, uv):
    """phi of the CAD surface ``s`` at parameters uv (q, 2): (q, 3)."""
    return phi(np.asarray(gmsh.model.getValue(2, s, uv.ravel())).reshape(-1, 3))


def _untrimmed(s):
    """Whether face ``s`` covers its whole parameter rectangle (then a grid samples it)."""
    lo, hi = gmsh.model.getParametrizationBounds(2, s)
    gu, gv = np.linspace(lo[0], hi[0], 41), np.linspace(lo[1], hi[1], 41)
    uv = np.stack(np.meshgrid(gu, gv, indexing="ij"), -1).reshape(-1, 2)
    if gmsh.model.isInside(2, s, uv.ravel(), parametric=True) != len(uv):
        return False
    # The area of the rectangle's image against the face's own (OCC) area.
    der = np.asarray(gmsh.model.getDerivative(2, s, uv.ravel())).reshape(-1, 2, 3)
    jac = np.linalg.norm(np.cross(der[:, 0], der[:, 1]), axis=1).reshape(len(gu), len(gv))
    area = trapezoid(trapezoid(jac, gu, axis=0), gv)
    return abs(area - gmsh.model.occ.getMass(2, s)) <= 1e-4 * area


def _grid_counts(s, lo, hi):
    """Grid lines per parameter direction so that each segment's sagitta on phi(face) is
    below GRID_SAGITTA and its length below FINE_MAX."""
    n = np.array([9, 9])
    for _ in range(4):
        want = n.copy()
        for k in range(2):
            a = np.linspace(lo[k], hi[k], n[k])
            b = np.linspace(lo[1 - k], hi[1 - k], 7)
            # Segment ends and midpoints along direction k ([:, ::-1] puts u first).
            p0, p1, pm = (
                _surface(s, np.stack(np.meshgrid(x, b, indexing="ij"), -1).reshape(-1, 2)[:, ::1 - 2 * k])
                for x in (a[:-1], a[1:], 0.5 * (a[1:] + a[:-1])))
            sag = np.linalg.norm(pm - 0.5 * (p0 + p1), axis=1).max()
            seg = np.linalg.norm(p1 - p0, axis=1).max()
            # The sagitta falls as h^2: the count scales with its square root.
            want[k] = int(np.ceil((n[k] - 1) * max(np.sqrt(sag / GRID_SAGITTA),
                                                   seg / FINE_MAX, 1.0))) + 1
        if np.all(want <= n):
            return n
        n = np.maximum(n, want)
    return n


def _grid_face(s):
    """A structured (u, v) grid on phi(face ``s``), fine across its curvature and coarse
    along straight lines: (points, triangles, (u, v) of the triangles' centroids)."""
    lo, hi = np.asarray(gmsh.model.getParametrizationBounds(2, s))
    n = _grid_counts(s, lo, hi)
    uv = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], n[0]),
                              np.linspace(lo[1], hi[1], n[1]), indexing="ij"), -1).reshape(-1, 2)
    pts = _surface(s, uv)
    idx = np.arange(len(uv)).reshape(n[0], n[1])
    quads = [idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]]
    tri_uv = np.concatenate([np.stack([quads[i] for i in t], -1).reshape(-1, 3)
                             for t in ((0, 1, 2), (0, 2, 3))])
    cen_uv = uv[tri_uv].mean(1)
    # A closed u (the hole's angle): its last grid line is its first.
    tri = tri_uv.copy()
    if np.abs(pts[idx[-1]] - pts[idx[0]]).max() < 1e-9:
        tri = np.where(np.isin(tri, idx[-1]), tri - (n[0] - 1) * n[1], tri)
    used, inv = np.unique(tri, return_inverse=True)
    return pts[used], inv.reshape(-1, 3), cen_uv


def _curve_count(c):
    """Nodes on curve ``c`` so that each segment's sagitta on phi(curve) is below
    GRID_SAGITTA and its length below FINE_MAX."""
    lo, hi = gmsh.model.getParametrizationBounds(1, c)
    t = np.linspace(lo[0], hi[0], 17)
    p0, p1, pm = (phi(np.asarray(gmsh.model.getValue(1, c, x)).reshape(-1, 3))
                  for x in (t[:-1], t[1:], 0.5 * (t[1:] + t[:-1])))
    sag = np.linalg.norm(pm - 0.5 * (p0 + p1), axis=1).max()
    seg = np.linalg.norm(p1 - p0, axis=1).max()
    return int(np.ceil(16 * max(np.sqrt(sag / GRID_SAGITTA), seg / FINE_MAX, 1.0))) + 1


def _border_error(s, pts, tri):
    """Largest distance from the midpoint of a border edge of the samples to phi of the
    face's boundary curves (the border polygon's sagitta), mm."""
    e = np.sort(tri[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    e, count = np.unique(e, axis=0, return_counts=True)
    mid = 0.5 * (pts[e[count == 1, 0]] + pts[e[count == 1, 1]])
    # Dense samples of phi(boundary curves), then the nearest of them.
    curves = [c for _, c in gmsh.model.getBoundary([(2, s)], oriented=False)]
    ref = []
    for c in curves:
        lo, hi = gmsh.model.getParametrizationBounds(1, c)
        t = np.linspace(lo[0], hi[0], 200001)
        ref.append(phi(np.asarray(gmsh.model.getValue(1, c, t)).reshape(-1, 3)))
    d, _ = cKDTree(np.concatenate(ref)).query(mid)
    return float(d.max())


def dense_faces(name, builder):
    """The exact deformed faces, sampled densely: per tag a dict of points, triangles,
    chord_max / chord_rms (distances from the sample triangles' centroids to the exact
    deformed face), border_max (the border polygon's sagitta), how, bbox. The chord and
    border figures are the sampling error of the reference (mm).

    A curved face that covers its whole parameter rectangle (the hole, the round) is
    sampled on a (u, v) grid, fine across the curvature and coarse along the straight
    lines; the others (the trimmed planes) by a fine gmsh mesh of the face.
    """
    surfaces, _ = _new_model(f"{name}_fine", builder)
    _options(FINE_MIN, FINE_MAX, FINE_CURVATURE)
    # Fine borders too: the planes' rims on the hole and the round are chords of arcs.
    for _, c in gmsh.model.getEntities(1):
        if gmsh.model.getType(1, c) != "Line":
            gmsh.model.mesh.setTransfiniteCurve(c, _curve_count(c))
    gmsh.model.mesh.generate(2)
    faces = {}
    for s in surfaces:
        if gmsh.model.getType(2, s) != "Plane" and _untrimmed(s):
            pts, tri, cen_uv = _grid_face(s)
            chord = np.linalg.norm(pts[tri].mean(1) - _surface(s, cen_uv), axis=1)
            how = "uv grid"
        else:
            tags, coords, _ = gmsh.model.mesh.getNodes(2, s, includeBoundary=True)
            types, _, conn = gmsh.model.mesh.getElements(2, s)
            if list(types) != [2]:
                raise RuntimeError(f"{name}: face {s} has element types {list(types)}")
            tags, idx = np.unique(tags, return_index=True)
            ref = coords.reshape(-1, 3)[idx]
            tri = np.searchsorted(tags, conn[0]).reshape(-1, 3)
            pts = phi(ref)
            # Centroid of each deformed triangle against phi of the foot point of the
            # undeformed centroid on the CAD face.
            foot = np.asarray(gmsh.model.getClosestPoint(2, s, ref[tri].mean(1).ravel())[0])
            chord = np.linalg.norm(pts[tri].mean(1) - phi(foot.reshape(-1, 3)), axis=1)
            how = "gmsh mesh"
        border = _border_error(s, pts, tri)
        bbox = gmsh.model.getBoundingBox(2, s)
        faces[s] = dict(points=pts, triangles=tri, chord_max=float(chord.max()),
                        chord_rms=float(np.sqrt(np.mean(chord ** 2))), border_max=border,
                        how=how, bbox=bbox)
    gmsh.model.remove()
    return faces


def fe_mesh(name, builder, order, out: Path, bboxes):
    """Mesh the part (tet4 or tet10), write the .msh with U = phi(x) - x; manifest row.

    ``bboxes``: each face's bounding box in the model of the dense samples, to check that
    the surface tags are the same faces here.
    """
    stem = f"exact_{name}_{'tet4' if order == 1 else 'tet10'}"
    surfaces, volumes = _new_model(stem, builder)
    for s in surfaces:
        if s not in bboxes or not np.allclose(gmsh.model.getBoundingBox(2, s), bboxes[s]):
            raise RuntimeError(f"{stem}: surface {s} is not the face of the dense samples")
    for s in surfaces:
        gmsh.model.addPhysicalGroup(2, [s], s, name=f"face_{s}")
    gmsh.model.addPhysicalGroup(3, volumes, 1, name="solid")
    _options(*FE_SIZES[order], FE_CURVATURE)
    gmsh.model.mesh.generate(3)
    if order == 2:
        # Midside nodes on the CAD geometry, so they too lie on the exact faces.
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)
        gmsh.model.mesh.setOrder(2)
        gmsh.model.mesh.optimize("HighOrder")
    gmsh.model.mesh.renumberNodes()
    gmsh.model.mesh.renumberElements()
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    U = displacement(coords.reshape(-1, 3))

    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", int(order == 2))
    path = out / f"{stem}.msh"
    gmsh.write(str(path))
    gmsh.option.setNumber("PostProcessing.SaveMesh", 0)
    gmsh.option.setNumber("PostProcessing.SaveInterpolationMatrices", 0)
    view = gmsh.view.add("U")
    gmsh.view.addHomogeneousModelData(view, 0, stem, "NodeData", node_tags, U.ravel(),
                                      numComponents=3)
    gmsh.view.write(view, str(path), append=True)
    gmsh.view.remove(view)

    vol_type, tri_type = ("tetra", "triangle") if order == 1 else ("tetra10", "triangle6")
    el_vol, el_tri = (4, 2) if order == 1 else (11, 9)
    n_vol = sum(len(t) for t in gmsh.model.mesh.getElementsByType(el_vol)[:1])
    n_tri = len(gmsh.model.mesh.getElementsByType(el_tri)[0])
    umax = float(np.linalg.norm(U, axis=1).max())
    gmsh.model.remove()
    return dict(file=path.name, order=order, units="mm", displacement="U", tagged=True,
                face_array="gmsh:geometrical",
                msh_format="4.1 binary" if order == 2 else "4.1 ASCII",
                nodes=int(len(node_tags)), volume_cells={vol_type: int(n_vol)},
                surface_cells={tri_type: int(n_tri)}, expected_faces=len(surfaces),
                max_displacement=round(umax, 6), mesh_size=list(FE_SIZES[order]))


def write_faces(path: Path, faces):
    """The dense exact faces as one compressed .npz. Points are float32 (steps of 4e-6 mm
    at 40 mm, 1e-7 of the diagonal): the file stays small."""
    allp = np.concatenate([f["points"] for f in faces.values()])
    ids = np.array(sorted(faces), dtype=np.int64)
    data = {"face_ids": ids,
            "chord_max": np.array([faces[i]["chord_max"] for i in ids]),
            "chord_rms": np.array([faces[i]["chord_rms"] for i in ids]),
            "border_max": np.array([faces[i]["border_max"] for i in ids]),
            "diagonal": np.array(float(np.linalg.norm(allp.max(0) - allp.min(0)))),
            "formula": np.array(FORMULA)}
    for i in ids:
        data[f"face_{i}_points"] = faces[i]["points"].astype(np.float32)
        data[f"face_{i}_triangles"] = faces[i]["triangles"].astype(np.int32)
    np.savez_compressed(path, **data)


# --------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                    help="output directory (default: the folder of this script)")
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    entries = []
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        for name, (builder, desc) in PARTS.items():
            faces = dense_faces(name, builder)
            npz = out / f"exact_{name}_faces.npz"
            write_faces(npz, faces)
            bboxes = {k: f["bbox"] for k, f in faces.items()}
            meshes = [fe_mesh(name, builder, order, out, bboxes) for order in (1, 2)]
            for m in meshes:
                m["bytes"] = (out / m["file"]).stat().st_size
            entries.append(dict(
                part=name, description=desc, units="mm", formula=FORMULA,
                amplitudes=dict(bend_mm=BEND, twist_rad=TWIST, bulge_mm=BULGE),
                expected_faces=len(faces), meshes=meshes,
                faces_file=npz.name, faces_bytes=npz.stat().st_size,
                faces={str(k): dict(points=int(len(f["points"])),
                                    triangles=int(len(f["triangles"])), sampled_by=f["how"],
                                    chord_max=float(f"{f['chord_max']:.3g}"),
                                    border_max=float(f"{f['border_max']:.3g}"))
                       for k, f in faces.items()},
                fine_mesh=dict(curvature=FINE_CURVATURE, size_min=FINE_MIN,
                               size_max=FINE_MAX)))
            print(f"{name}: {len(faces)} faces, "
                  + ", ".join(f"{m['file']} {m['bytes']} B" for m in meshes)
                  + f", {npz.name} {npz.stat().st_size} B", flush=True)
    finally:
        gmsh.finalize()
    # Only our key: make_samples.py owns the rest of the manifest.
    manifest_path = out / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    manifest["exact"] = dict(generator="sample_data/make_exact.py", gmsh=gmsh.__version__,
                             parts=entries)
    manifest_path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
