"""Helpers the tests share: small meshes built in code, surfaces with exact answers,
and the convergence-rate fit (scikit-fem style)."""

import numpy as np

from meshcad_vtk.core.insertion.subdivision import loop_matrix
from meshcad_vtk.core.topology.mesh import FEMesh


HEX_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
             (0, 4), (1, 5), (2, 6), (3, 7))


TET_EDGES = ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))


def box_grid(n=(3, 2, 2), size=(1.0, 2.0, 1.5), origin=(0.0, 0.0, 0.0)):
    """Structured hexahedra of a box: (points, (c, 8) cells), positively oriented."""
    axes = [np.linspace(o, o + s, k + 1) for o, s, k in zip(origin, size, n)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    idx = np.arange(len(pts)).reshape(n[0] + 1, n[1] + 1, n[2] + 1)
    i, j, k = (a.ravel() for a in np.meshgrid(*map(np.arange, n), indexing="ij"))
    cells = np.stack([idx[i, j, k], idx[i + 1, j, k], idx[i + 1, j + 1, k], idx[i, j + 1, k],
                      idx[i, j, k + 1], idx[i + 1, j, k + 1], idx[i + 1, j + 1, k + 1],
                      idx[i, j + 1, k + 1]], axis=1)
    return pts, cells


def tet_volume(points, tets):
    p = points[tets]
    return np.einsum("ij,ij->i", p[:, 1] - p[:, 0],
                     np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])) / 6.0


def hex_to_tets(points, hexes):
    """Six tets per hex around the 0-6 diagonal (conforming between translated hexes)."""
    split = [(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)]
    tets = np.concatenate([hexes[:, list(s)] for s in split])
    neg = tet_volume(points, tets) < 0
    tets[neg] = tets[neg][:, [0, 2, 1, 3]]
    return tets


def add_nodes(points, cells, groups):
    """Append one node per node group (edge, face, body) at the group's mean, shared
    between cells by the group's sorted global ids."""
    new_cols, new_pts = [], []
    n = len(points)
    for size in sorted({len(g) for g in groups}):
        sel = [g for g in groups if len(g) == size]
        keys = np.sort(np.stack([cells[:, list(g)] for g in sel], axis=1), axis=2)  # (c, q, s)
        flat = keys.reshape(-1, size)
        uniq, inv = np.unique(flat, axis=0, return_inverse=True)
        inv = inv.reshape(len(cells), len(sel))
        new_pts.append(points[uniq].mean(axis=1))
        new_cols.append((size, [sel.index(g) for g in sel], inv + n))
        n += len(uniq)
    cols = {}
    for size, _, ids in new_cols:
        for q, g in enumerate([g for g in groups if len(g) == size]):
            cols[g] = ids[:, q]
    extra = np.stack([cols[g] for g in groups], axis=1)
    return np.concatenate([points] + new_pts), np.concatenate([cells, extra], axis=1)


def tube_mesh(nt=16, nr=2, nz=2, r=(1.0, 2.0), h=1.0):
    """Annulus x height as positively oriented hexahedra."""
    rr = np.linspace(r[0], r[1], nr + 1)
    tt = np.linspace(0, 2 * np.pi, nt, endpoint=False)
    zz = np.linspace(0, h, nz + 1)
    R, T, Z = np.meshgrid(rr, tt, zz, indexing="ij")
    pts = np.stack([R * np.cos(T), R * np.sin(T), Z], -1).reshape(-1, 3)
    idx = np.arange(len(pts)).reshape(nr + 1, nt, nz + 1)
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(nr), np.arange(nt), np.arange(nz),
                                               indexing="ij"))
    jn = (j + 1) % nt
    cells = np.stack([idx[i, j, k], idx[i + 1, j, k], idx[i + 1, jn, k], idx[i, jn, k],
                      idx[i, j, k + 1], idx[i + 1, j, k + 1], idx[i + 1, jn, k + 1],
                      idx[i, jn, k + 1]], axis=1)
    return FEMesh(points=pts, cells={"hexahedron": cells})


def triangle_normals(points, triangles):
    p = points[triangles]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def sph(theta, phi):
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    return np.stack(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1
    )


def grid(nu, nv, box, surface):
    """Structured triangulation of a parametric surface: points, triangles, exact normals."""
    uu, vv = np.meshgrid(np.linspace(box[0], box[1], nu + 1),
                         np.linspace(box[2], box[3], nv + 1), indexing="ij")
    pts, nrm = surface(uu.ravel(), vv.ravel())
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tri = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return pts, tri, nrm


def sphere_surface(theta, phi):
    p = sph(theta, phi)
    return p, p.copy()


def cylinder_surface(theta, z):
    p = np.stack([np.cos(theta), np.sin(theta), z], 1)
    return p, np.stack([np.cos(theta), np.sin(theta), 0 * z], 1)


def icosphere(level):
    t = (1 + 5**0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    v /= np.linalg.norm(v, axis=1)[:, None]
    for _ in range(level):
        _, f, edges = loop_matrix(len(v), f)  # topology only; midpoints projected
        v = np.vstack([v, 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])])
        v /= np.linalg.norm(v, axis=1)[:, None]
    return v, f


def radial_error(x):
    return np.abs(np.linalg.norm(x, axis=-1) - 1.0)


def cylinder_error(x):
    return np.abs(np.hypot(x[..., 0], x[..., 1]) - 1.0)


def slope(h, err):
    return np.polyfit(np.log(h), np.log(err), 1)[0]


def border_nodes(tri, n):
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    u, cnt = np.unique(e, axis=0, return_counts=True)
    on = np.zeros(n, dtype=bool)
    on[u[cnt == 1].ravel()] = True
    return on


def torus_mesh(n=24, m=12, major=3.0, minor=1.0):
    """A closed triangulated torus about z: n segments around the axis, m around the tube;
    (points, triangles) with outward normals."""
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = 2 * np.pi * i.ravel() / n, 2 * np.pi * j.ravel() / m
    rho = major + minor * np.cos(b)
    pts = np.stack([rho * np.cos(a), rho * np.sin(a), minor * np.sin(b)], 1)
    idx = lambda p, q: (p % n) * m + (q % m)
    i, j = i.ravel(), j.ravel()
    tri = np.concatenate([np.stack([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)], 1),
                          np.stack([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)], 1)])
    return pts, tri


def run_cli(args, capsys):
    """``meshcad`` in this process: (exit code, stdout, stderr), argparse's exits
    included. What the test's own setup printed (meshio's writers) is dropped first."""
    from meshcad_vtk.cli import main

    capsys.readouterr()
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err
