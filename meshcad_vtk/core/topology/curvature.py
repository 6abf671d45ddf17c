"""Principal curvatures of a triangulated surface, per node and per triangle.

Node normals and curvatures come from the same local jet fit as
:func:`~meshcad_vtk.core.topology.normals.quadric_normals` (the osculating jet of Cazals & Pouget
2005): a height function over the node's tangent plane, cubic where the neighbourhood
carries it. Its second fundamental form gives the node's shape operator.

A triangle's own curvature is estimated from the change of the node normals across it
(Rusinkiewicz 2004, "Estimating curvatures and their derivatives on triangle meshes"):
the 2 x 2 shape operator ``S`` that maps each edge vector to the difference of the normals
at its ends, in the least-squares sense. Across a tangent (G1) junction the normal is
continuous, so a triangle just on the plane side of a fillet's tangent line sees no normal
change and reads flat while the first row on the fillet reads ``1 / r``: the curvature
jump stays within one row of triangles instead of being smeared over the jet's two rings.

Sign convention: with outward normals a convex surface has positive curvature (a sphere of
radius r: both curvatures ``+1/r``; the bore of a hole: ``-1/r`` and 0).
"""

from __future__ import annotations

import numpy as np

from .boundary import MeshEdges, unique_rows
from .normals import (MIN_NEIGHBOURS, cubic_terms, pad_columns, quadric_terms, ring_neighbours,
                      vertex_normals)

__all__ = ["jet_curvatures", "triangle_curvatures", "split_by_label"]


def split_by_label(triangles: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Duplicate the nodes shared by differently labelled triangles.

    Parameters
    ----------
    triangles : (m, 3) int
    labels : (m,) int
        A region id per triangle.

    Returns
    -------
    triangles : (m, 3) int64
        The same triangles on the new nodes: regions no longer share a node, so a
        neighbourhood never reaches across a region border.
    node : (k,) int64
        The original node of each new node.
    """
    triangles = np.asarray(triangles, dtype=np.int64)
    lab = np.repeat(np.asarray(labels, dtype=np.int64), 3)
    pairs = np.column_stack([triangles.ravel(), lab])
    inverse, _, first = unique_rows(pairs)
    return inverse.reshape(-1, 3), pairs[first, 0].astype(np.int64)


def _neighbourhoods(triangles: np.ndarray, n: int, rings: int):
    """``rings``-ring neighbours, one ring wider on border nodes (as quadric_normals) and
    on nodes with fewer than ``MIN_NEIGHBOURS`` (a valence-5 node's one ring)."""
    idx, mask = ring_neighbours(triangles, n, rings)
    border = MeshEdges(triangles, n).border_nodes(n) | (mask.sum(axis=1) < MIN_NEIGHBOURS)
    if border.any():
        idx_b, mask_b = ring_neighbours(triangles, n, rings + 1)
        c = max(idx.shape[1], idx_b.shape[1])
        idx, mask = pad_columns(idx, mask, c)
        idx_b, mask_b = pad_columns(idx_b, mask_b, c)
        idx = np.where(border[:, None], idx_b, idx)
        mask = np.where(border[:, None], mask_b, mask)
    return idx, mask


def jet_curvatures(points, triangles, *, rings: int = 2, directions: bool = False):
    """Node normals and shape operators from a local jet fit.

    In a frame ``(e1, e2, n0)`` on the angle-weighted normal ``n0`` the height function
    ``z = a1 x + a2 y + a3 x^2 + a4 x y + a5 y^2 (+ cubic)`` is fitted through the node to
    its ``rings``-ring neighbours (weighted towards the nearer ones; one ring more on
    border nodes and on nodes with fewer than 6 neighbours). With the first and
    second fundamental forms of that graph at the node, ``I = [[1 + a1^2, a1 a2],
    [a1 a2, 1 + a2^2]]`` and ``II = [[2 a3, a4], [a4, 2 a5]] / sqrt(1 + a1^2 + a2^2)``,
    the shape operator is ``-I^-1 II`` (minus: curvature positive where the surface bends
    away from its normal).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
        Consistently oriented triangles; a node's neighbourhood follows their edges.
    rings : int, optional
        Neighbourhood size in edge rings. default: 2.
    directions : bool, optional
        Also return the direction of the principal curvature of smaller magnitude.

    Returns
    -------
    normals : (n, 3) float
        Unit normals (the angle-weighted normal where the fit had too few neighbours).
    k1, k2 : (n,) float
        Principal curvatures, ``k1 >= k2``; NaN where the fit had too few neighbours.
    gentle : (n, 3) float
        Only with ``directions``: the unit tangent along which the surface bends least
        (the eigenvector of ``W`` for the curvature of smaller magnitude, on the graph's
        tangent vectors ``(1, 0, a1)`` and ``(0, 1, a2)``); its sign is arbitrary, and it
        means little where the two curvatures are close (a plane, a sphere).
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    n = len(points)
    n0 = vertex_normals(points, triangles)
    k1 = np.full(n, np.nan)
    k2 = np.full(n, np.nan)
    if len(triangles) == 0:
        return n0, k1, k2
    idx, mask = _neighbourhoods(triangles, n, rings)
    helper = np.where(np.abs(n0[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(n0, helper)
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    e2 = np.cross(n0, e1)
    d = points[idx] - points[:, None, :]
    x = np.einsum("ncj,nj->nc", d, e1)
    y = np.einsum("ncj,nj->nc", d, e2)
    z = np.einsum("ncj,nj->nc", d, n0)
    r2 = x * x + y * y
    scale = np.nanmedian(np.where(mask, r2, np.nan), axis=1, keepdims=True)
    scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
    w = np.where(mask, np.exp(-r2 / (2.0 * scale)), 0.0)
    s = np.sqrt(scale)
    xs, ys = x / s, y / s
    cnt = mask.sum(1)
    coef = np.zeros((n, 5))
    ok = np.zeros(n, dtype=bool)
    for cols, need in ((cubic_terms, 12), (quadric_terms, MIN_NEIGHBOURS)):
        sel = (cnt >= need) & ~ok
        if not sel.any():
            continue
        basis = cols(xs[sel], ys[sel])
        ws = w[sel]
        ata = np.einsum("nc,nci,ncj->nij", ws, basis, basis)
        atb = np.einsum("nc,nci,nc->ni", ws, basis, z[sel] / s[sel])
        ata += 1e-10 * np.eye(ata.shape[1]) * np.trace(ata, axis1=1, axis2=2)[:, None, None]
        coef[sel] = np.linalg.solve(ata, atb[..., None])[..., 0][:, :5]
        ok |= sel
    # Scaled coordinates: slopes unchanged, second-order coefficients divided by s.
    a1, a2 = coef[:, 0], coef[:, 1]
    a3, a4, a5 = (coef[:, 2:5] / s).T
    g = np.sqrt(1.0 + a1 * a1 + a2 * a2)
    # W = I^-1 II, I^-1 = [[1 + a2^2, -a1 a2], [-a1 a2, 1 + a1^2]] / g^2.
    h11, h12, h22 = 2.0 * a3 / g, a4 / g, 2.0 * a5 / g
    w11 = ((1 + a2 * a2) * h11 - a1 * a2 * h12) / g ** 2
    w12 = ((1 + a2 * a2) * h12 - a1 * a2 * h22) / g ** 2
    w21 = (-a1 * a2 * h11 + (1 + a1 * a1) * h12) / g ** 2
    w22 = (-a1 * a2 * h12 + (1 + a1 * a1) * h22) / g ** 2
    tr, det = w11 + w22, w11 * w22 - w12 * w21
    disc = np.sqrt(np.maximum(tr * tr / 4.0 - det, 0.0))
    # Curvature = eigenvalue of -W.
    k1 = np.where(ok, -(tr / 2.0 - disc), np.nan)
    k2 = np.where(ok, -(tr / 2.0 + disc), np.nan)
    nrm = -a1[:, None] * e1 - a2[:, None] * e2 + n0
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    good = ok & np.all(np.isfinite(nrm), axis=1)
    nrm = np.where(good[:, None], nrm, n0)
    if not directions:
        return nrm, k1, k2
    # W's eigenvalue of smaller magnitude (curvature -lam) and its eigenvector, from the
    # row of (W - lam) with the larger entries (the other is near zero at a double root).
    lam = np.where(np.abs(tr / 2.0 - disc) <= np.abs(tr / 2.0 + disc), tr / 2.0 - disc,
                   tr / 2.0 + disc)
    r1 = np.column_stack([w12, lam - w11])
    r2 = np.column_stack([lam - w22, w21])
    vec = np.where((np.abs(r1).sum(1) >= np.abs(r2).sum(1))[:, None], r1, r2)
    vec = np.where(np.abs(vec).sum(1, keepdims=True) > 0, vec, [[1.0, 0.0]])
    gentle = vec[:, :1] * (e1 + a1[:, None] * n0) + vec[:, 1:] * (e2 + a2[:, None] * n0)
    gentle /= np.maximum(np.linalg.norm(gentle, axis=1, keepdims=True), 1e-300)
    return nrm, k1, k2, gentle


def triangle_curvatures(points, triangles, normals):
    """Principal curvatures of each triangle from the change of its node normals.

    The shape operator ``S`` (2 x 2, symmetric, in an orthonormal frame of the triangle's
    plane) minimises ``sum_e |S e - (n_end - n_start)|^2`` over the three edges
    (Rusinkiewicz 2004, eq. 3).

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int
    normals : (n, 3) float
        Unit node normals.

    Returns
    -------
    k1, k2 : (m,) float
        Principal curvatures, ``k1 >= k2`` (0 for a degenerate triangle).
    """
    p = np.asarray(points, dtype=float)[triangles]
    nn = np.asarray(normals, dtype=float)[triangles]
    e = p[:, [2, 0, 1]] - p[:, [1, 2, 0]]  # edge k is opposite vertex k
    dn = nn[:, [2, 0, 1]] - nn[:, [1, 2, 0]]
    u = e[:, 2]
    nf = np.cross(e[:, 2], -e[:, 1])
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    nf = nf / np.maximum(np.linalg.norm(nf, axis=1, keepdims=True), 1e-300)
    v = np.cross(nf, u)
    eu = np.einsum("mkj,mj->mk", e, u)
    ev = np.einsum("mkj,mj->mk", e, v)
    du = np.einsum("mkj,mj->mk", dn, u)
    dv = np.einsum("mkj,mj->mk", dn, v)
    # Unknowns (a, b, c) of S = [[a, b], [b, c]]: rows (eu, ev, 0) -> du, (0, eu, ev) -> dv.
    zero = np.zeros_like(eu)
    A = np.concatenate([np.stack([eu, ev, zero], axis=2), np.stack([zero, eu, ev], axis=2)], axis=1)
    rhs = np.concatenate([du, dv], axis=1)
    ata = np.einsum("mki,mkj->mij", A, A)
    atb = np.einsum("mki,mk->mi", A, rhs)
    tr_ata = np.trace(ata, axis1=1, axis2=2)
    ata += (1e-12 * tr_ata + 1e-300)[:, None, None] * np.eye(3)
    a, b, c = np.linalg.solve(ata, atb[..., None])[..., 0].T
    mid, half = (a + c) / 2.0, np.sqrt(((a - c) / 2.0) ** 2 + b * b)
    degenerate = tr_ata <= 0
    return np.where(degenerate, 0.0, mid + half), np.where(degenerate, 0.0, mid - half)
