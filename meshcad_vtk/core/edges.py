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
           "blend_soft_chains", "meet_chains", "plan_edges"]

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
    return _foot_uv(ch, t, face, surface, node_uv)[1]


def _foot_uv(ch, t, face, surface, node_uv):
    """:func:`_foot_points` and their (u, v), (q, 2)."""
    local = np.full(int(face.vertex_index.max()) + 1, -1, dtype=np.int64)
    local[face.vertex_index] = np.arange(len(face.vertex_index))
    nuv = node_uv[local[np.asarray(ch.key, dtype=np.int64)]].copy()
    periodic = bool(surface.periodic[0])
    if periodic:
        nuv[:, 0] = np.unwrap(nuv[:, 0] * 2 * np.pi) / (2 * np.pi)
    u0 = np.interp(t, ch.params, nuv[:, 0])
    v0 = np.interp(t, ch.params, nuv[:, 1])
    pts = ch.curve.evaluate(np.mod(t, 1.0) if ch.closed else t)
    u, v, feet = surface.project(pts, u0=np.mod(u0, 1.0) if periodic else u0, v0=v0)
    return np.stack([u, v], axis=1), feet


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


#: Most Newton rounds towards where a hard chain's surfaces meet (each steps to where
#: their tangent planes cross: exact for planes, quadratic near a transversal crossing).
MEET_ROUNDS = 5


def _project_from(surface, pts, uv):
    """Foot points of ``pts`` on ``surface`` from the parameters ``uv`` (q, 2)."""
    u0 = np.mod(uv[:, 0], 1.0) if surface.periodic[0] else uv[:, 0]
    # From warm starts, converged as far as a cold projection would be (the VTK route
    # rebuilds from stored uv and must meet the same points).
    u, v, feet = surface.project(pts, u0=u0, v0=uv[:, 1])
    return np.stack([u, v], axis=1), feet


def _vertex_points(chains, fits, owners, hard, ridge):
    """Per vertex node (a Boundary index at a hard chain's end, where no soft or free chain
    ends): the point nearest every surface of the faces around it (Gauss-Newton on their
    tangent planes from the node, all vertices of a face at once), or the node where
    that comes no closer."""
    around, fixed = {}, set()
    for key in chains:
        for end in (key[0], key[-1]):
            if key in hard:
                around.setdefault(int(end), set()).update(owners[key])
            else:  # a soft or free chain ends here, and keeps its node
                fixed.add(int(end))
    verts = sorted(g for g, ids in around.items() if len(ids) >= 2 and g not in fixed)
    if not verts:
        return {}
    row = {g: k for k, g in enumerate(verts)}
    # Per face: its vertices' rows and their start (u, v), the node's.
    per_face, node = {}, np.zeros((len(verts), 3))
    for i, (face, _, nuv) in fits.items():
        local = {int(g): k for k, g in enumerate(face.vertex_index)}
        rows = [row[g] for g in verts if i in around[g] and g in local]
        if rows:
            k = np.array([local[verts[r]] for r in rows])
            per_face[i] = [np.array(rows), nuv[k].copy()]
            node[rows] = face.points[k]

    def gaps(p):
        g = np.zeros(len(verts))
        for i, (rows, uv) in per_face.items():
            _, feet = _project_from(fits[i][1], p[rows], uv)
            g[rows] = np.maximum(g[rows], np.linalg.norm(feet - p[rows], axis=1))
        return g

    p = node.copy()
    for _ in range(MEET_ROUNDS):  # loop over rounds
        normal = np.zeros((len(verts), 3, 3))
        rhs = np.zeros((len(verts), 3))
        for i, entry in per_face.items():
            rows, uv = entry
            entry[1], feet = _project_from(fits[i][1], p[rows], uv)
            n = fits[i][1].normals(entry[1][:, 0], entry[1][:, 1])
            normal[rows] += n[:, :, None] * n[:, None, :]
            rhs[rows] += n * np.einsum("ij,ij->i", n, p[rows] - feet)[:, None]
        # Gauss-Newton on the tangent planes: exact where three planes cross. The ridge
        # holds still the directions the planes do not fix: their common line at a vertex
        # of two faces, and the spread of nearly tangent faces' planes (under the feature
        # angle, sin^2(angle / 2) of a unit normal's weight).
        normal += ridge * np.eye(3)
        p = p - np.linalg.solve(normal, rhs[..., None])[..., 0]
    better = gaps(p) < gaps(node)
    return {g: (p[k] if better[k] else node[k]) for g, k in row.items()}


def _tangent_planes_meet(x, feet):
    """Per point of ``x`` (q, 3): the nearest point on the line where the tangent planes
    at its two foot points ``feet`` = [(surface, uv, foot), (surface, uv, foot)] cross
    (a Newton step towards the surfaces' intersection); the midpoint of the feet where
    the planes are near parallel."""
    (sa, uva, xa), (sb, uvb, xb) = feet
    na = sa.normals(uva[:, 0], uva[:, 1])
    nb = sb.normals(uvb[:, 0], uvb[:, 1])
    c = np.einsum("ij,ij->i", na, nb)
    ra = np.einsum("ij,ij->i", na, x - xa)
    rb = np.einsum("ij,ij->i", nb, x - xb)
    det = 1.0 - c * c
    ok = det > 1e-6
    det = np.where(ok, det, 1.0)
    alpha, beta = (ra - c * rb) / det, (rb - c * ra) / det
    y = x - alpha[:, None] * na - beta[:, None] * nb
    return np.where(ok[:, None], y, 0.5 * (xa + xb))


def meet_chains(chains, fits, *, tolerance=None, feature_angle=30.0, degree=3,
                per_segment=3):
    """Each hard chain's curve moved onto where its two faces' surfaces meet.

    A chain's curve runs through the mesh's nodes, and each surface is fitted to it with a
    large weight, yet a sparse face's net cannot follow it exactly: the gap is the
    B-rep's edge tolerance. Two surfaces that meet at an angle (a hard chain, not
    :func:`blend_soft_chains`' tangent ones) cross on a curve near it: Newton steps to
    where their tangent planes cross (:data:`MEET_ROUNDS`) converge to it, and the
    chain's vertices move to the point nearest all the surfaces around them. A curve is only
    replaced where its gap shrinks, and never moved farther than the two surfaces'
    intersection can lie from a point within the gap g of both, g / sin(angle / 2) at
    the feature angle (a wrong branch or a surface that ends short of the other).

    Parameters
    ----------
    chains : dict[tuple, Chain]
    fits : dict[int, (Face, BSplineSurface, (n, 2) float)]
        Face id -> the face, its fitted surface, the uv of its nodes.
    tolerance : float, optional
        As in :func:`edge_chains`.
    feature_angle : float
        Degrees: the least angle between the surfaces of a hard chain.

    Returns
    -------
    dict[tuple, Chain]
        ``chains`` with the hard chains whose gap shrank replaced.
    """
    faces = [f for f, _, _ in fits.values()]
    chain_tol = _chain_tolerances(faces, tolerance)
    owners = _owners(faces)
    hard = {k for k, ch in chains.items() if not ch.soft and len(owners.get(k, [])) == 2}
    vertices = _vertex_points(chains, fits, owners, hard,
                              ridge=np.sin(np.radians(feature_angle) / 2.0) ** 2)
    reach = 1.0 / max(np.sin(np.radians(feature_angle) / 2.0), 1e-3)
    out = dict(chains)

    def refit(key, x):
        tol = chain_tol.get(key, 0.0)
        try:
            curve = fit_edge_curve(x, degree=degree,
                                   tolerance=CURVE_SHARE * tol if tol > 0 else None)
        except (ValueError, np.linalg.LinAlgError):
            return None
        return curve, chord_parameters(x)

    def keep_with_vertices(key, ch, x0):
        # Not moved, but its ends follow their vertices (the other chains there moved).
        ends = [vertices.get(int(key[0])), vertices.get(int(key[-1]))]
        if ch.closed or all(e is None for e in ends):
            return
        x = x0[:: per_segment + 1].copy()
        x[0] = ch.points[0] if ends[0] is None else ends[0]
        x[-1] = ch.points[-1] if ends[1] is None else ends[1]
        new = refit(key, x)
        if new is not None:
            out[key] = replace(ch, curve=new[0], params=new[1], points=x)

    for key in sorted(hard):  # loop over chains (a few per face)
        ch = chains[key]
        ia, ib = owners[key]
        t = _sample_params(ch, per_segment)
        x0 = ch.curve.evaluate(np.mod(t, 1.0) if ch.closed else t)
        sa, sb = fits[ia][1], fits[ib][1]
        uva, fa = _foot_uv(ch, t, *fits[ia])
        uvb, fb = _foot_uv(ch, t, *fits[ib])
        gap0 = max(np.linalg.norm(fa - x0, axis=1).max(), np.linalg.norm(fb - x0, axis=1).max())
        if not np.isfinite(gap0) or gap0 == 0.0:
            keep_with_vertices(key, ch, x0)
            continue
        x, xa, xb = x0, fa, fb
        for _ in range(MEET_ROUNDS):  # loop over rounds, until the points stop moving
            y = _tangent_planes_meet(x, [(sa, uva, xa), (sb, uvb, xb)])
            step = np.linalg.norm(y - x, axis=1).max()
            x = y
            uva, xa = _project_from(sa, x, uva)
            uvb, xb = _project_from(sb, x, uvb)
            if step <= 1e-3 * gap0:
                break
        if ch.closed:
            x = np.vstack([x, x[:1]])
        else:
            x[0] = vertices.get(int(key[0]), ch.points[0])
            x[-1] = vertices.get(int(key[-1]), ch.points[-1])
        new = None
        if np.linalg.norm(x[: len(x0)] - x0, axis=1).max() <= reach * gap0:
            new = refit(key, x)
        if new is not None:
            curve, params = new
            cand = replace(ch, curve=curve, params=params[:: per_segment + 1],
                           points=x[:: per_segment + 1])
            # Judged halfway between the samples it was fitted to, where a curve that
            # chased their noise would swing off the surfaces.
            # (Each from its left sample's foot: an average would straddle a seam.)
            y = curve.evaluate(0.5 * (params[1:] + params[:-1]))
            _, ya = _project_from(sa, y, uva[: len(y)])
            _, yb = _project_from(sb, y, uvb[: len(y)])
            gap1 = max(np.linalg.norm(ya - y, axis=1).max(), np.linalg.norm(yb - y, axis=1).max())
            if gap1 < gap0:
                out[key] = cand
                continue
        keep_with_vertices(key, ch, x0)
    return out


def chain_sag(chain, per_segment=8):
    """How far a chain's curve runs from the straight segments between its nodes (the arc
    over each chord): the most the trimmed faces on it reach beyond their mesh there."""
    t = chain.params
    f = (np.arange(1, per_segment) / per_segment)[None, :]
    ts = (t[:-1, None] * (1 - f) + t[1:, None] * f).ravel()
    a = np.repeat(chain.points[:-1], per_segment - 1, axis=0)
    ab = np.repeat(chain.points[1:] - chain.points[:-1], per_segment - 1, axis=0)
    q = chain.curve.evaluate(ts) - a
    w = np.clip(np.einsum("ij,ij->i", q, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300),
                0.0, 1.0)
    d = np.linalg.norm(q - w[:, None] * ab, axis=1)
    return float(d.max()) if len(d) else 0.0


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
