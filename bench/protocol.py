"""The paper's protocol (sec. IV, Table 1): a known smooth freeform surface triangulated at
the paper's density (210 nodes, 364 triangles), fitted with no insertion, Loop and Walton
insertion, each scored two-sided against the exact surface.

    python bench/protocol.py [--seeds 0 1 2 3] [--sizes 8 10 12 14 16 18] [--json OUT]

The exact surface is z = 0.3 sin(2x) cos(3y) over [0, 1]^2. The mesh is a 15 x 14 grid with
its interior nodes jittered by up to a quarter of a spacing (seeded), Delaunay-triangulated.
Scoring (:func:`score`) is two-sided against the analytic surface, by true projection both
ways (method.md "Metrics"), relative to the mesh's bounding-box diagonal.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.spatial import Delaunay

from datasets import wave_surface
from meshcad_vtk import fit_surface
from meshcad_vtk.core.topology.normals import quadric_normals
from meshcad_vtk.core.insertion.walton import insert_points
from meshcad_vtk.core.topology.normals import vertex_normals

#: The methods compared: insertion, and the node normals Walton uses.
METHODS = {
    "none": ("none", None),
    "loop": ("loop", None),
    "walton-angle": ("walton", "angle"),  # the paper's normals (eq. 5-6)
    "walton-jet": ("walton", "jet"),      # our default: cubic-jet normals
}


# The protocol's surface is the benchmark's wave (bench/datasets.py).
surface = wave_surface


def protocol_mesh(seed=0):
    """(points (210, 3), triangles (364, 3)) of the protocol mesh."""
    rng = np.random.default_rng(seed)
    s, t = np.meshgrid(np.linspace(0, 1, 15), np.linspace(0, 1, 14))
    st = np.column_stack([s.ravel(), t.ravel()])
    inner = (st > 0).all(1) & (st < 1).all(1)
    st[inner] += rng.uniform(-0.25, 0.25, (inner.sum(), 2)) * [1 / 14, 1 / 13]
    tri = Delaunay(st).simplices
    return surface(st[:, 0], st[:, 1]), tri


def fit_method(points, triangles, method, *, size=None, paper=False):
    """Insert points by ``method`` (a key of METHODS) and fit; returns (surface, n_points).

    ``paper=True`` fits as the paper does: projection on the average plane and linear least
    squares only (no parameter correction beyond ours, no LM).
    """
    insertion, normals = METHODS[method]
    nrm = None
    if normals == "jet":
        nrm = quadric_normals(points, triangles)
    elif normals == "angle":
        nrm = vertex_normals(points, triangles)
    pts, _ = insert_points(points, triangles, method=insertion, normals=nrm)
    # Loop moves the nodes off the triangles' corners: it is fitted as a point cloud.
    tri = None if insertion == "loop" else triangles
    if paper:
        from meshcad_vtk.core.fitting.param import plane_parametrization

        return fit_surface(pts, control_points=size, lm_iterations=0,
                           parametrization=plane_parametrization(pts)), len(pts)
    return fit_surface(pts, control_points=size, triangles=tri), len(pts)


def exact_distance(p, iterations=30):
    """Distance from points (q, 3) to the exact surface, by Newton's method on (x, y)."""
    x, y = p[:, 0].copy(), p[:, 1].copy()
    for _ in range(iterations):
        z = 0.3 * np.sin(2 * x) * np.cos(3 * y)
        fx, fy = 0.6 * np.cos(2 * x) * np.cos(3 * y), -0.9 * np.sin(2 * x) * np.sin(3 * y)
        fxx, fyy = -1.2 * np.sin(2 * x) * np.cos(3 * y), -2.7 * np.sin(2 * x) * np.cos(3 * y)
        fxy = -1.8 * np.cos(2 * x) * np.sin(3 * y)
        rx, ry, rz = x - p[:, 0], y - p[:, 1], z - p[:, 2]
        gx, gy = rx + rz * fx, ry + rz * fy
        hxx, hyy, hxy = 1 + fx * fx + rz * fxx, 1 + fy * fy + rz * fyy, fx * fy + rz * fxy
        det = hxx * hyy - hxy ** 2
        dx, dy = -(hyy * gx - hxy * gy) / det, -(hxx * gy - hxy * gx) / det
        x, y = np.clip(x + dx, 0, 1), np.clip(y + dy, 0, 1)
        if max(np.abs(dx).max(), np.abs(dy).max()) < 1e-14:
            break
    return np.linalg.norm(surface(x, y) - p, axis=1)


def score(surf, mesh, diagonal, n=120, samples=4):
    """Two-sided figures against the exact surface, relative to ``diagonal``.

    Exact -> fit: the exact patch sampled on an n x n grid (area-weighted), projected on
    the fit. Fit -> exact: the fit sampled over the face (the mesh triangles mapped to the
    fit's (u, v)), area-weighted, each sample's exact distance by Newton.
    """
    from meshcad_vtk.core.fitting.metrics import subtriangle_rule

    pts, tri = mesh
    g = (np.arange(n) + 0.5) / n
    s, t = np.meshgrid(g, g)
    e = surface(s.ravel(), t.ravel())
    fx = 0.6 * np.cos(2 * e[:, 0]) * np.cos(3 * e[:, 1])
    fy = -0.9 * np.sin(2 * e[:, 0]) * np.sin(3 * e[:, 1])
    w_e = np.sqrt(1 + fx ** 2 + fy ** 2)
    _, _, c = surf.project(e)
    d_e = np.linalg.norm(c - e, axis=1)
    u, v, _ = surf.project(pts)
    tuv = np.column_stack([u, v])[tri]
    rule = subtriangle_rule(samples)
    q = np.einsum("rk,mkc->mrc", rule, tuv).reshape(-1, 2)
    sp, su, sv = surf.derivatives(q[:, 0], q[:, 1], order=1)
    a_uv = 0.5 * np.abs((tuv[:, 1, 0] - tuv[:, 0, 0]) * (tuv[:, 2, 1] - tuv[:, 0, 1])
                        - (tuv[:, 2, 0] - tuv[:, 0, 0]) * (tuv[:, 1, 1] - tuv[:, 0, 1]))
    w_s = np.repeat(a_uv, len(rule)) * np.linalg.norm(np.cross(su, sv), axis=1)
    d_s = exact_distance(sp)
    rms_e = np.sqrt(np.sum(w_e * d_e ** 2) / w_e.sum())
    rms_s = np.sqrt(np.sum(w_s * d_s ** 2) / w_s.sum())
    mean = max(np.sum(w_e * d_e) / w_e.sum(), np.sum(w_s * d_s) / w_s.sum())
    return {"mrms": max(rms_e, rms_s) / diagonal, "max": max(d_e.max(), d_s.max()) / diagonal,
            "mean": mean / diagonal}


def run(seeds=(0,), sizes=(None, 8, 10, 12, 14, 16, 18), methods=tuple(METHODS), paper=False):
    rows = []
    for seed in seeds:
        pts, tri = protocol_mesh(seed)
        diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
        for m in methods:
            for size in sizes:
                t0 = time.perf_counter()
                surf, n = fit_method(pts, tri, m, size=size, paper=paper)
                dt = time.perf_counter() - t0
                row = {"seed": seed, "method": m, "size": "default" if size is None else size,
                       "net": list(surf.fit_report.control_net), "points": n,
                       "seconds": dt, **score(surf, (pts, tri), diag)}
                rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--sizes", type=int, nargs="*", default=[8, 10, 12, 14, 16, 18])
    ap.add_argument("--paper-fitter", action="store_true",
                    help="plane projection and linear least squares, no LM: close to the "
                         "paper's own fitter, for comparison")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    rows = run(seeds=a.seeds, sizes=[None] + a.sizes, paper=a.paper_fitter)
    print(f"{'seed':>4} {'method':<13} {'size':>7} {'net':>7} {'points':>6} "
          f"{'MRMS/diag':>10} {'max/diag':>10} {'s':>6}")
    for r in rows:
        print(f"{r['seed']:>4} {r['method']:<13} {str(r['size']):>7} "
              f"{r['net'][0]:>3}x{r['net'][1]:<3} {r['points']:>6} {r['mrms']:>10.2e} "
              f"{r['max']:>10.2e} {r['seconds']:>6.2f}")
    # Summary: default settings, and each method's best fixed net, averaged over seeds.
    print("\nper method (mean over seeds): default MRMS, best fixed-net MRMS (net)")
    for m in METHODS:
        d = [r["mrms"] for r in rows if r["method"] == m and r["size"] == "default"]
        best = {}
        for r in rows:
            if r["method"] == m and r["size"] != "default":
                best.setdefault(r["size"], []).append(r["mrms"])
        bs = min(best, key=lambda k: np.mean(best[k])) if best else None
        print(f"  {m:<13} default {np.mean(d):.2e}   best {np.mean(best[bs]) if bs else float('nan'):.2e} ({bs}x{bs})")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
