"""The edge graph of a B-rep, planned on arrays before any CAD kernel sees it.

Method.md step 5: one curve per shared chain of mesh edges, so that both faces of a CAD
edge hold the same geometry. This module fits those curves, places the vertices, and
lists each face's loops as ordered, oriented edge pieces. On a surface that is periodic
in u (a tube) the kernel needs a seam edge from loop to loop; the seam runs along the
isoline ``u = u_seam``, and every loop it meets is split there, so the seam ends on
vertices of the loop edges (not a hair beside them).

Everything here is numpy; :mod:`meshcad_vtk.cad.brep` turns the plan into OCCT shapes.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .spline.curves import chord_parameters, fit_edge_curve

__all__ = ["Chain", "Piece", "FaceLoops", "EdgePlan", "edge_chains", "curve_samples",
           "blend_soft_chains", "plan_edges"]

#: Candidate seam positions tried per periodic face (the one crossing fewest loop
#: segments, farthest from a node, wins).
SEAM_CANDIDATES = 32


@dataclass
class Chain:
    """One shared chain of boundary nodes and its curve.

    Attributes
    ----------
    key : tuple of int
        Boundary point indices, as both faces hold them.
    points : (n, 3) float
    closed : bool
        First node == last node (a loop without corners).
    curve : BSplineCurve
        Through (or, for dense chains, near) the nodes; domain [0, 1].
    params : (n,) float
        Curve parameter of each node.
    splits : list of float
        Extra vertices (seam crossings), as curve parameters.
    soft : bool
        Its two faces meet tangentially along it (:func:`edge_chains`): its curve is
        where their surfaces meet (:func:`blend_soft_chains`), not the path of its nodes.
    """

    key: tuple
    points: np.ndarray
    closed: bool
    curve: object
    params: np.ndarray
    splits: list = field(default_factory=list)
    soft: bool = False

    def breaks(self):
        """Sorted vertex parameters of the chain's pieces, last = first + 1 if closed."""
        s = sorted(set(float(x) for x in self.splits))
        if self.closed:
            if not s:
                return [0.0, 1.0]
            return s + [s[0] + 1.0]
        return [0.0] + [x for x in s if 0.0 < x < 1.0] + [1.0]


@dataclass
class Piece:
    """An oriented piece of a chain between two consecutive vertices.

    ``index`` counts the chain's pieces from its start; ``reversed`` means the loop runs
    against the chain's direction.
    """

    chain: tuple
    index: int
    reversed: bool


@dataclass
class FaceLoops:
    """A face's loops as pieces, and its seam if it is periodic in u.

    Attributes
    ----------
    loops : list of list of Piece
        In the loop's own order (face on the left, seen from the outward side), outer
        loop first. For a periodic face each wrapping loop starts at its seam vertex.
    wraps : list of int
        Per loop, its winding in u (0 for a loop that does not go around).
    seam : float or None
        ``u_seam`` for a periodic face with wrapping loops.
    """

    loops: list
    wraps: list
    seam: float | None = None


@dataclass
class EdgePlan:
    chains: dict
    faces: dict  # face id -> FaceLoops

    def vertex_key(self, chain_key, t):
        """A hashable key of the vertex at parameter t of a chain.

        Chain ends are boundary nodes (shared by the chains meeting there); split points
        belong to their chain.
        """
        ch = self.chains[chain_key]
        tt = float(t) % 1.0 if ch.closed else float(t)
        if not ch.closed and tt in (0.0, 1.0):
            return ("node", chain_key[0] if tt == 0.0 else chain_key[-1])
        if ch.closed and not ch.splits:
            return ("node", chain_key[0])
        return plan_key(ch, t)

    def piece_range(self, piece):
        """(t_start, t_end) of a piece along its chain's curve, in the chain's direction."""
        b = self.chains[piece.chain].breaks()
        return b[piece.index], b[piece.index + 1]


def _loop_chain_order(loop_b, chains):
    """Chains of one loop in loop order: list of (position, key, reversed)."""
    pos = {int(v): i for i, v in enumerate(loop_b.tolist())}
    n = len(loop_b)
    items = []
    for key in chains:
        i = pos.get(key[0])
        if i is None:
            continue
        if int(loop_b[(i + 1) % n]) == key[1]:
            items.append((i, key, False))
        elif int(loop_b[(i - 1) % n]) == key[1]:
            items.append((pos[key[-1]], key, True))
    items.sort(key=lambda x: x[0])
    return items


def _loop_positions(items, chains, n):
    """For each loop position: (chain key, chain node index, reversed)."""
    out = [None] * n
    for start, key, rev in items:
        m = len(key) - 1  # segments
        for j in range(m):
            out[(start + j) % n] = (key, (m - j) if rev else j, rev)
    return out


def _winding(u):
    """Turns in u (period 1) of a closed loop of parameters."""
    d = np.diff(np.append(u, u[0]))
    return int(np.round(np.sum((d + 0.5) % 1.0 - 0.5)))


def _choose_seam(us_loops, wraps):
    """u_seam crossing the fewest loop segments, as far from the nodes as possible."""
    nodes = np.concatenate([np.mod(u, 1.0) for u in us_loops])
    cand = (np.arange(SEAM_CANDIDATES) + 0.5) / SEAM_CANDIDATES
    best = None
    for c in cand:
        crossings = 0
        for u, w in zip(us_loops, wraps):
            uu = np.append(u, u[0] + w)
            cross = np.floor(uu[1:] - c) != np.floor(uu[:-1] - c)
            crossings += int(cross.sum())
        gap = float(np.min(np.abs((nodes - c + 0.5) % 1.0 - 0.5)))
        score = (crossings, -gap)
        if best is None or score < best[0]:
            best = (score, c)
    return float(best[1])


#: An edge curve's approximation tolerance, as a share of the fit tolerance of the faces
#: it bounds: the faces are fitted to it with a large weight, so its own error must stay
#: well inside theirs.
CURVE_SHARE = 0.1


def _chain_tolerances(faces, tolerance):
    """Per chain key: the smallest fit tolerance of its faces (absolute)."""
    from .fitting.fit import DEFAULT_RELATIVE_TOLERANCE

    chain_tol = {}
    for f in faces:
        if tolerance is not None:
            tol = tolerance
        else:
            tol = DEFAULT_RELATIVE_TOLERANCE * float(np.linalg.norm(f.points.max(0) - f.points.min(0)))
        for cl in f.neighbours.values():
            for c in cl:
                key = tuple(int(x) for x in c)
                chain_tol[key] = min(chain_tol.get(key, np.inf), tol)
    return chain_tol


def _owners(faces):
    """Per chain key: the ids of the faces that hold it."""
    out = {}
    for f in faces:
        for cl in f.neighbours.values():
            for c in cl:
                out.setdefault(tuple(int(x) for x in c), []).append(f.id)
    return out


def _tangent_chains(faces, keys, n, feature_angle):
    """The chains (of ``keys``) along which their two faces' facets meet at a mean
    dihedral angle under ``feature_angle`` (degrees)."""
    edge_normals = {}
    for f in faces:  # loop over faces (a few hundred at most)
        g = f.vertex_index[f.triangles]
        c = f.points[f.triangles]
        nrm = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        e = np.concatenate([g[:, [0, 1]], g[:, [1, 2]], g[:, [2, 0]]])
        code = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
        order = np.argsort(code, kind="stable")
        edge_normals[f.id] = (code[order], np.tile(nrm, (3, 1))[order])
    owners = _owners(faces)
    cos_limit = np.cos(np.radians(feature_angle))
    soft = set()
    for key in keys:  # loop over chains (a few per face)
        ids = owners.get(key, [])
        if len(ids) != 2 or any(i not in edge_normals for i in ids):
            continue  # a free border, or a face not given
        k = np.asarray(key, dtype=np.int64)
        code = np.minimum(k[:-1], k[1:]) * n + np.maximum(k[:-1], k[1:])
        normals = []
        for i in ids:
            codes, nrm = edge_normals[i]
            j = np.clip(np.searchsorted(codes, code), 0, len(codes) - 1)
            if not np.array_equal(codes[j], code):
                break
            normals.append(nrm[j])
        else:
            if np.mean(np.einsum("ij,ij->i", normals[0], normals[1])) > cos_limit:
                soft.add(key)
    return soft


def edge_chains(faces, *, degree=3, tolerance=None, feature_angle=None):
    """One curve per distinct shared chain of the faces (method.md step 5).

    Parameters
    ----------
    faces : sequence of Face
    degree : int
    tolerance : float, optional
        The faces' absolute fit tolerance; default 1e-4 of each face's bounding-box
        diagonal (as :func:`~meshcad_vtk.core.fitting.fit.fit_surface`). Dense chains are
        approximated to :data:`CURVE_SHARE` of the smallest tolerance of their faces.
    feature_angle : float, optional
        Degrees. Given, a chain along which its faces' facets meet at a mean dihedral
        angle under it is ``soft``: the feature angle would not have parted the faces
        there (a tangent junction, or the cut through a closed face), so the chain is no
        crease whose nodes trace the edge, only a path of mesh edges (zigzag on a coarse
        mesh, off both surfaces between its nodes).

    Returns
    -------
    dict[tuple, Chain]
        Keyed by the chain's boundary point indices, as both faces hold them.
    """
    # Boundary points by their Boundary index (faces share their border nodes).
    n = 1 + max((int(f.vertex_index.max()) for f in faces if len(f.vertex_index)), default=-1)
    gpts = np.zeros((n, 3))
    for f in faces:
        gpts[f.vertex_index] = f.points
    chain_tol = _chain_tolerances(faces, tolerance)
    soft = set() if feature_angle is None else _tangent_chains(faces, chain_tol, n, feature_angle)
    chains = {}
    for key, tol in chain_tol.items():
        pts = gpts[np.asarray(key, dtype=np.int64)]
        curve = fit_edge_curve(pts, degree=degree, tolerance=CURVE_SHARE * tol if tol > 0 else None)
        chains[key] = Chain(key=key, points=pts, closed=key[0] == key[-1], curve=curve,
                            params=chord_parameters(pts), soft=key in soft)
    return chains


def _sample_params(ch, per_segment):
    """Curve parameters at every node of a chain and ``per_segment`` between (a closed
    chain's last node, its first, left out)."""
    frac = np.arange(per_segment + 1) / (per_segment + 1)
    p = ch.params
    t = (p[:-1, None] + np.diff(p)[:, None] * frac[None, :]).ravel()
    return t if ch.closed else np.append(t, p[-1])


def _foot_points(ch, t, face, surface, node_uv):
    """The chain's curve at t projected on a face's surface, from the uv of its nodes
    interpolated along the chain (the branch of the face, not the nearest sheet)."""
    local = np.full(int(face.vertex_index.max()) + 1, -1, dtype=np.int64)
    local[face.vertex_index] = np.arange(len(face.vertex_index))
    nuv = node_uv[local[np.asarray(ch.key, dtype=np.int64)]].copy()
    periodic = bool(surface.periodic[0])
    if periodic:
        nuv[:, 0] = np.unwrap(nuv[:, 0] * 2 * np.pi) / (2 * np.pi)
    u0 = np.interp(t, ch.params, nuv[:, 0])
    v0 = np.interp(t, ch.params, nuv[:, 1])
    pts = ch.curve.evaluate(np.mod(t, 1.0) if ch.closed else t)
    _, _, feet = surface.project(pts, u0=np.mod(u0, 1.0) if periodic else u0, v0=v0)
    return feet


def blend_soft_chains(chains, fits, *, tolerance=None, degree=3, per_segment=3):
    """Each soft chain's curve moved to where its two faces' surfaces meet.

    A soft chain's nodes lie on both faces, but the path between them is a path of mesh
    edges: its interpolating curve leaves the surfaces between the nodes (on a coarse
    sphere cut in two by a sixth of its radius), and two surfaces fitted to it with a
    large weight bend away from their own nodes. So the faces are first fitted without it,
    and its curve becomes the midpoints of its samples' foot points on the two surfaces
    (its ends stay on their vertices' nodes), fitted as :func:`edge_chains` fits a chain.

    Parameters
    ----------
    chains : dict[tuple, Chain]
    fits : dict[int, (Face, BSplineSurface, (n, 2) float)]
        Face id -> the face, its surface fitted without its soft chains, the uv of its
        nodes.
    tolerance : float, optional
        As in :func:`edge_chains`.

    Returns
    -------
    dict[tuple, Chain]
        ``chains`` with the soft chains both of whose faces are in ``fits`` replaced.
    """
    faces = [f for f, _, _ in fits.values()]
    chain_tol = _chain_tolerances(faces, tolerance)
    owners = _owners(faces)
    out = dict(chains)
    for key, ch in chains.items():  # loop over chains (a few per face)
        ids = owners.get(key, [])
        if not ch.soft or len(ids) != 2:
            continue
        t = _sample_params(ch, per_segment)
        feet = [_foot_points(ch, t, *fits[i]) for i in ids]
        mid = 0.5 * (feet[0] + feet[1])
        if ch.closed:
            mid = np.vstack([mid, mid[:1]])
        else:
            mid[0], mid[-1] = ch.points[0], ch.points[-1]
        tol = chain_tol.get(key, 0.0)
        curve = fit_edge_curve(mid, degree=degree, tolerance=CURVE_SHARE * tol if tol > 0 else None)
        out[key] = replace(ch, curve=curve, params=chord_parameters(mid)[:: per_segment + 1])
    return out


def curve_samples(face, chains, *, per_segment=3, skip_soft=False):
    """Points on the curves of a face's edges: at every node and ``per_segment`` between
    (without the soft chains' with ``skip_soft``).

    The surface fit weights them heavily, so that the face meets the curves its B-rep
    edges are built on (issue 3: constrain the fit to the shared boundary curves).

    Returns
    -------
    (s, 3) float
    """
    out = []
    for cl in face.neighbours.values():
        for c in cl:
            ch = chains[tuple(int(x) for x in c)]
            if skip_soft and ch.soft:
                continue
            t = _sample_params(ch, per_segment)
            out.append(ch.curve.evaluate(np.mod(t, 1.0) if ch.closed else t))
    return np.concatenate(out) if out else np.zeros((0, 3))


def border_tangents(face, chains):
    """Unit tangents of a face's edge curves at the ends of its border edges, for Walton's
    border patches (``boundary_tangents``): the curve through the chain's nodes knows the
    border's direction at a node, and a corner only where two chains meet, where a coarse
    hole's polygon (7 segments: a 51 degree turn at every node) would pass for corners.

    Returns
    -------
    edges : (b, 2) int
        Consecutive nodes of the face's chains, as local indices.
    tangents : (b, 2, 3) float
        At ``edges[:, 0]`` and ``edges[:, 1]``, directed from the first to the second.
    """
    local = {int(g): k for k, g in enumerate(face.vertex_index)}
    edges, tangents = [], []
    for cl in face.neighbours.values():  # loop over the face's chains
        for c in cl:
            ch = chains[tuple(int(x) for x in c)]
            key = [local.get(int(g), -1) for g in c]
            if len(key) < 2 or min(key) < 0:
                continue
            t = np.asarray(ch.params, dtype=float)
            d = ch.curve.derivative(np.mod(t, 1.0) if ch.closed else t)
            d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
            k = np.asarray(key)
            edges.append(np.stack([k[:-1], k[1:]], axis=1))
            tangents.append(np.stack([d[:-1], d[1:]], axis=1))
    if not edges:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 2, 3))
    return np.concatenate(edges), np.concatenate(tangents)


def _seam_crossing(chain, surface, seam, ta, tb, t_guess, levels=3, samples=9):
    """Curve parameter in [ta, tb] whose foot point on the surface has u = seam.

    Linear interpolation of the nodes' u is off by the curvature of u(t) along the
    segment; that error would become a gap between the seam and the loop vertex. Each
    level samples the bracket, projects (vectorised), and narrows to the sign change.
    """
    lo, hi = min(ta, tb), max(ta, tb)
    for _ in range(levels):
        t = np.linspace(lo, hi, samples)
        pts = chain.curve.evaluate(np.mod(t, 1.0) if chain.closed else t)
        u, _, _ = surface.project(pts)
        g = (u - seam + 0.5) % 1.0 - 0.5
        change = np.flatnonzero(np.sign(g[1:]) != np.sign(g[:-1]))
        if not len(change):
            return t_guess
        i = change[np.argmin(np.abs(t[change] - t_guess))]
        lo, hi = t[i], t[i + 1]
        ga, gb = g[i], g[i + 1]
        t_guess = lo + (hi - lo) * ga / (ga - gb) if ga != gb else 0.5 * (lo + hi)
    return float(t_guess)


def plan_edges(faces, uv, periodic, *, degree=3, tolerance=None, chains=None, surfaces=None):
    """Curves, vertices and ordered loop pieces for a set of faces.

    Parameters
    ----------
    faces : sequence of Face
        From :func:`~meshcad_vtk.core.topology.faces.build_faces`; only the faces to build (a
        failed face's neighbours then end on free edges).
    uv : dict[int, (n, 2) float]
        Per face id, the fitted surface parameters of the face's points.
    periodic : dict[int, bool]
        Per face id, whether its surface is periodic in u (period 1).
    degree : int
        Curve degree.
    tolerance : float, optional
        Curve approximation tolerance for dense chains (default: curves module's).
    chains : dict, optional
        From :func:`edge_chains` (the curves the faces were fitted to); fitted here when
        not given.
    surfaces : dict[int, BSplineSurface], optional
        The fitted surfaces: seam crossings are then found on them, not interpolated.

    Returns
    -------
    EdgePlan
    """
    if chains is None:
        chains = edge_chains(faces, degree=degree, tolerance=tolerance)
    else:
        for ch in chains.values():
            ch.splits = []
    # Loop order of chains per face; seams and their crossings on periodic faces.
    orders, seams = {}, {}
    for f in faces:
        fchains = [tuple(int(x) for x in c) for cl in f.neighbours.values() for c in cl]
        face_uv = np.asarray(uv[f.id], dtype=float)
        loops = []
        for loop in f.loops:
            loop_b = f.vertex_index[loop]
            items = _loop_chain_order(loop_b, fchains)
            loops.append((loop_b, items, face_uv[loop]))
        orders[f.id] = loops
        if not periodic.get(f.id, False):
            continue
        wraps = [_winding(q[:, 0]) for _, _, q in loops]
        if not any(wraps):
            continue
        us = [np.unwrap(q[:, 0] * 2 * np.pi) / (2 * np.pi) for _, _, q in loops]
        seam = _choose_seam(us, wraps)
        seams[f.id] = (seam, set())
        for (loop_b, items, q), u, w in zip(loops, us, wraps):
            if w == 0:
                continue
            n = len(loop_b)
            where = _loop_positions(items, chains, n)
            uu = np.append(u, u[0] + w)
            cross = np.flatnonzero(np.floor(uu[1:] - seam) != np.floor(uu[:-1] - seam))
            for j in cross:
                a, b = uu[j], uu[j + 1]
                k = np.floor(max(a, b) - seam) + seam  # the seam value between a and b
                lam = float(np.clip((k - a) / (b - a), 0.0, 1.0))
                key, node, rev = where[j]
                ch = chains[key]
                nxt = node - 1 if rev else node + 1
                t = ch.params[node] + lam * (ch.params[nxt] - ch.params[node])
                if surfaces is not None and f.id in surfaces:
                    t = _seam_crossing(ch, surfaces[f.id], seam, ch.params[node], ch.params[nxt], t)
                ch.splits.append(float(t))
                seams[f.id][1].add(plan_key(ch, t))
    # Pieces per loop, in loop order; periodic loops start at their seam vertex.
    plan = EdgePlan(chains=chains, faces={})
    for f in faces:
        seam, own = seams.get(f.id, (None, set()))
        out, wraps = [], []
        for loop_b, items, q in orders[f.id]:
            seq = []
            for _, key, rev in items:
                npieces = len(chains[key].breaks()) - 1
                idx = range(npieces - 1, -1, -1) if rev else range(npieces)
                seq.extend(Piece(key, i, rev) for i in idx)
            w = _winding(q[:, 0]) if seam is not None else 0
            if w:
                # Rotate so the loop starts at a seam vertex.
                for s, pc in enumerate(seq):
                    t0 = plan.piece_range(pc)[1 if pc.reversed else 0]
                    if plan_key(chains[pc.chain], t0) in own:
                        seq = seq[s:] + seq[:s]
                        break
                else:
                    raise RuntimeError(f"face {f.id}: no seam vertex on a loop around the tube")
            out.append(seq)
            wraps.append(w)
        plan.faces[f.id] = FaceLoops(loops=out, wraps=wraps, seam=seam)
    return plan


def plan_key(chain, t):
    """Key of a split vertex of a chain at parameter t."""
    tt = float(t) % 1.0 if chain.closed else float(t)
    return ("split", chain.key, round(tt, 12))
