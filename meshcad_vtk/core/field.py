"""A nodal FE field at any point of the undeformed mesh, through the elements' own shape
functions: the displacement ``u(X)`` that morphing a CAD model needs (issue 11).

Shape functions are built, per element type, from its nodes' natural coordinates (VTK's
order, which meshio's cells follow) and the monomials of its polynomial space: with
``V[i, b] = m_b(xi_i)``, ``N(xi) = m(xi) V^-1`` is the unique interpolant of the space, so
``N_j(xi_i) = delta_ij`` and every polynomial of the space (linear on a tet4, quadratic
on a tet10, triquadratic on a hex27, serendipity on a hex20) is reproduced exactly.

A point is located by Newton's method on ``X(xi) = sum_j N_j(xi) X_j`` in each candidate
element (the nearest by centroid, from a KD-tree), all candidates at once. A point inside
no element (a curved CAD face lies off the mesh's faceted boundary by its chordal error)
takes the element it is least outside of, with the field extrapolated a little way:
the element's polynomial continued, which is what the FE solution says there. A point
farther out takes the value at its closest point on the boundary.

On linear elements (tet4, hex8, wedge6) the field is by default the recovered one,
``u*(X) = sum_i N_i(X) (U_i + G_i (X - X_i) / 2)``, with ``G_i`` each node's gradient from
a quadratic least-squares fit of the nodal values over its two rings of neighbours. It
still passes through every nodal value, and it is exact for a quadratic field: with
``E(X) = sum_i N_i(X) d_i^T H d_i / 2`` (``d_i = X_i - X``), linear interpolation gives
``u + E`` and the nodes' Taylor planes give ``u - E``, so their mean is ``u``. It takes the
piecewise-linear field's O(h^2) kinks between nodes (what a morph of a tet4 result would
otherwise follow) down to the gradient fit's error.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

from ..errors import InputError, MeshTopologyError


def _hex_exponents(cap):
    return [e for e in product(range(3), repeat=3) if cap(e)]


#: Element type -> (natural coordinates of the nodes in VTK order, monomial exponents,
#: reference domain "simplex", "cube" or "wedge").
ELEMENTS = {
    "tetra": ([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)],
              [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], "simplex"),
    "tetra10": ([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (.5, 0, 0), (.5, .5, 0),
                 (0, .5, 0), (0, 0, .5), (.5, 0, .5), (0, .5, .5)],
                [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (2, 0, 0), (0, 2, 0),
                 (0, 0, 2), (1, 1, 0), (1, 0, 1), (0, 1, 1)], "simplex"),
    "hexahedron": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1),
                    (1, 1, 1), (0, 1, 1)],
                   _hex_exponents(lambda e: max(e) <= 1), "cube"),
    # Serendipity: exponents up to 2, at most one of them 2.
    "hexahedron20": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1),
                      (1, 1, 1), (0, 1, 1), (.5, 0, 0), (1, .5, 0), (.5, 1, 0), (0, .5, 0),
                      (.5, 0, 1), (1, .5, 1), (.5, 1, 1), (0, .5, 1), (0, 0, .5), (1, 0, .5),
                      (1, 1, .5), (0, 1, .5)],
                     _hex_exponents(lambda e: sum(x == 2 for x in e) <= 1), "cube"),
    "hexahedron27": ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1),
                      (1, 1, 1), (0, 1, 1), (.5, 0, 0), (1, .5, 0), (.5, 1, 0), (0, .5, 0),
                      (.5, 0, 1), (1, .5, 1), (.5, 1, 1), (0, .5, 1), (0, 0, .5), (1, 0, .5),
                      (1, 1, .5), (0, 1, .5), (0, .5, .5), (1, .5, .5), (.5, 0, .5),
                      (.5, 1, .5), (.5, .5, 0), (.5, .5, 1), (.5, .5, .5)],
                     _hex_exponents(lambda e: True), "cube"),
    "wedge": ([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1)],
              [(a, b, c) for c in (0, 1) for a, b in ((0, 0), (1, 0), (0, 1))], "wedge"),
    # P2 on the triangle times P1 across, plus P1 on the triangle times t^2.
    "wedge15": ([(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (0, 1, 1),
                 (.5, 0, 0), (.5, .5, 0), (0, .5, 0), (.5, 0, 1), (.5, .5, 1), (0, .5, 1),
                 (0, 0, .5), (1, 0, .5), (0, 1, .5)],
                [(a, b, c) for c in (0, 1)
                 for a, b in ((0, 0), (1, 0), (0, 1), (2, 0), (0, 2), (1, 1))]
                + [(0, 0, 2), (1, 0, 2), (0, 1, 2)], "wedge"),
}


@dataclass(frozen=True)
class Element:
    """One element type's shape functions ``N(xi)`` and their gradients."""

    name: str
    nodes: np.ndarray      # (k, 3) natural coordinates
    exponents: np.ndarray  # (k, 3)
    domain: str
    inverse: np.ndarray    # (k, k): V^-1

    @classmethod
    def of(cls, name):
        if name not in ELEMENTS:
            raise InputError(f"no shape functions for {name!r} cells; the types are "
                             f"{', '.join(ELEMENTS)}.")
        nodes, exps, domain = ELEMENTS[name]
        nodes, exps = np.asarray(nodes, float), np.asarray(exps, np.int64)
        vander = np.prod(nodes[:, None, :] ** exps[None, :, :], axis=2)
        return cls(name, nodes, exps, domain, np.linalg.inv(vander))

    @property
    def centre(self):
        return self.nodes.mean(axis=0)

    def _monomials(self, xi, exps):
        """(m, b): the monomials ``exps`` at ``xi``, from a table of powers 0..2."""
        powers = np.stack([np.ones_like(xi), xi, xi * xi], axis=1)  # (m, 3 powers, 3 axes)
        return (powers[:, exps[:, 0], 0] * powers[:, exps[:, 1], 1]
                * powers[:, exps[:, 2], 2])

    def shape(self, xi):
        """(m, k) shape function values at (m, 3) natural coordinates."""
        return self._monomials(np.asarray(xi, float), self.exponents) @ self.inverse

    def gradient(self, xi):
        """(m, k, 3): dN_j / dxi_d (each monomial differentiated: d x^e = e x^(e-1))."""
        xi = np.asarray(xi, float)
        out = np.empty((len(xi), len(self.exponents), 3))
        for d in range(3):
            lowered = self.exponents.copy()
            lowered[:, d] = np.maximum(lowered[:, d] - 1, 0)
            mono = self._monomials(xi, lowered) * self.exponents[:, d]
            out[:, :, d] = mono @ self.inverse
        return out

    def outside(self, xi):
        """How far natural coordinates lie outside the reference element (0 inside)."""
        r, s, t = xi[..., 0], xi[..., 1], xi[..., 2]
        if self.domain == "cube":
            return np.max(np.maximum(-xi, xi - 1.0), axis=-1).clip(min=0.0)
        if self.domain == "simplex":
            return np.max(np.stack([-r, -s, -t, r + s + t - 1.0]), axis=0).clip(min=0.0)
        return np.max(np.stack([-r, -s, r + s - 1.0, -t, t - 1.0]), axis=0).clip(min=0.0)


#: Newton steps in the inversion X(xi) = x: a linear map converges in one, a curved
#: quadratic element in 3-4 from its centre; beyond that a point is far outside anyway.
NEWTON_STEPS = 8
#: Newton has reached x when X(xi) is this close to it, relative to the element's size
#: (round-off is ~1e-15; an unconverged point is off by a fraction of the element).
CONVERGED = 1e-8
#: Natural-coordinate slack for "inside" (round-off on a shared face must not leave a
#: point in no element).
INSIDE = 1e-9
#: Candidate elements tried per point (nearest centroids), then more for points found in
#: none of them.
CANDIDATES = (1, 4, 16, 64)
#: Candidates after which a point near an element (within EXTRAPOLATE) is settled.
SETTLED = 16
#: How far outside its element (natural coordinates) a point takes the element's
#: polynomial continued; farther, the value at its closest boundary point.
EXTRAPOLATE = 0.5
#: Element types whose field is recovered (module docstring): the linear ones.
LINEAR = ("tetra", "hexahedron", "wedge")
#: Nodes per gradient fit: a quadratic in 3 variables has 10 coefficients; with fewer
#: neighbours the fit is linear (4), with fewer still the node keeps no gradient.
QUADRATIC, LINEAR_FIT = 10, 4
#: Nodes per batch of gradient fits (bounds the (batch, neighbours, 10) arrays).
BATCH = 20000


class DisplacementField:
    """``u(X)`` of a nodal field over the undeformed volume mesh.

    Parameters
    ----------
    points : (n, 3) float
        Undeformed node coordinates.
    cells : dict[str, (c, k) int]
        Volume cells by meshio type (the types of :data:`ELEMENTS`).
    values : (n, d) float
        The nodal field (the displacement).
    """

    def __init__(self, points, cells, values, *, recover=True):
        self.points = np.asarray(points, float)
        self.values = np.asarray(values, float)
        if self.values.ndim == 1:
            self.values = self.values[:, None]
        if len(self.values) != len(self.points):
            raise InputError(f"the field has {len(self.values)} values for "
                             f"{len(self.points)} nodes.")
        self.blocks = []  # (Element, connectivity)
        for name, conn in cells.items():
            if name not in ELEMENTS:
                continue
            conn = np.asarray(conn, np.int64)
            if len(conn):
                self.blocks.append((Element.of(name), conn))
        if not self.blocks:
            raise MeshTopologyError(
                f"no volume cells to interpolate in (cell types {', '.join(cells) or 'none'};"
                f" shape functions exist for {', '.join(ELEMENTS)}).")
        centres = [self.points[c].mean(axis=1) for _, c in self.blocks]
        self._owner = np.concatenate([np.full(len(c), b) for b, (_, c) in enumerate(self.blocks)])
        self._local = np.concatenate([np.arange(len(c)) for _, c in self.blocks])
        self._tree = cKDTree(np.concatenate(centres))
        self._boundary = None  # the boundary surface, for distances outside
        linear = [conn for el, conn in self.blocks if el.name in LINEAR]
        self._gradients = (recovered_gradients(self.points, self.values, linear)
                           if recover and linear else None)

    def _invert(self, b, idx, x):
        """Natural coordinates of points ``x`` (m, 3) in cells ``idx`` of block b, and
        whether Newton's method reached them (a curved element's map can send it to a
        point of the reference domain that is not ``x``'s image)."""
        el, conn = self.blocks[b]
        nodes = self.points[conn[idx]]  # (m, k, 3)
        if el.domain == "simplex":
            # The corner tet's barycentric coordinates: exact for straight-sided elements.
            c = nodes[:, :4]
            edges = np.transpose(c[:, 1:] - c[:, :1], (0, 2, 1))  # columns: X1-X0, ...
            ok = np.abs(np.linalg.det(edges)) > 1e-300
            xi = np.repeat(el.centre[None], len(x), axis=0)
            xi[ok] = np.linalg.solve(edges[ok], (x - c[:, 0])[ok][..., None])[..., 0]
        else:
            xi = np.repeat(el.centre[None], len(x), axis=0)
        live = np.arange(len(x))
        for _ in range(NEWTON_STEPS):
            if not len(live):
                break
            xl, nl = xi[live], nodes[live]
            r = np.einsum("mk,mkd->md", el.shape(xl), nl) - x[live]
            jac = np.einsum("mkd,mke->mde", nl, el.gradient(xl))  # dX/dxi
            ok = np.abs(np.linalg.det(jac)) > 1e-300
            step = np.zeros_like(xl)
            step[ok] = np.linalg.solve(jac[ok], r[ok][..., None])[..., 0]
            # A point far outside can send Newton away: keep it near the element.
            xi[live] = np.clip(xl - step, -2.0, 3.0)
            moving = np.abs(step).max(axis=1) > 1e-13
            live = live[moving]
        r = np.einsum("mk,mkd->md", el.shape(xi), nodes) - x
        size = np.ptp(nodes, axis=1).max(axis=1)
        return xi, np.linalg.norm(r, axis=1) <= CONVERGED * size

    def locate(self, x):
        """The element each point lies in (or is least outside of).

        Returns
        -------
        block : (m,) int
            Index into ``self.blocks``.
        cell : (m,) int
            Cell index within the block.
        xi : (m, 3) float
            Natural coordinates (slightly outside the element for a point outside the
            mesh).
        outside : (m,) float
            How far outside the element's reference domain ``xi`` lies (0: inside).
        """
        x = np.atleast_2d(np.asarray(x, float))
        m = len(x)
        best = np.full(m, np.inf)
        block = np.zeros(m, np.int64)
        cell = np.zeros(m, np.int64)
        xi_best = np.zeros((m, 3))
        todo = np.arange(m)
        total = len(self._owner)
        for k in CANDIDATES:
            if not len(todo):
                break
            k = min(k, total)
            _, cand = self._tree.query(x[todo], k=k)
            cand = cand.reshape(len(todo), k)
            for b, (el, _) in enumerate(self.blocks):
                rows, cols = np.nonzero(self._owner[cand] == b)
                if not len(rows):
                    continue
                q = todo[rows]
                idx = self._local[cand[rows, cols]]
                xi, reached = self._invert(b, idx, x[q])
                out = np.where(reached, el.outside(xi), np.inf)
                # Per point, the least-outside candidate (a stable order for ties).
                order = np.lexsort((out, q))
                q_sorted, first = np.unique(q[order], return_index=True)
                pick = order[first]
                better = out[pick] < best[q_sorted]
                sel = q_sorted[better]
                best[sel] = out[pick][better]
                block[sel] = b
                cell[sel] = idx[pick][better]
                xi_best[sel] = xi[pick][better]
            # A point a little outside its nearest elements (a curved CAD face off the
            # facets: half the samples of a coarse mesh), or one Newton reaches in none of
            # them (outside a curved element, whose map may not invert there), is outside
            # the mesh once SETTLED candidates have not taken it in: only points well
            # outside elements that do invert (a big element's centroid can be farther
            # than small neighbours') go on.
            b = best[todo]
            todo = todo[(b > INSIDE) if k < SETTLED else ((b > EXTRAPOLATE) & np.isfinite(b))]
            if k == total:
                break
        return block, cell, xi_best, best

    def __call__(self, x, *, extrapolate=None):
        """The field at points ``x`` (m, 3) -> (m, d).

        ``extrapolate``: how far outside its element (in natural coordinates) a point may
        take the element's polynomial continued; farther, it takes the value at its
        closest point on the mesh's boundary.
        """
        x = np.atleast_2d(np.asarray(x, float))
        block, cell, xi, out = self.locate(x)
        far = out > (EXTRAPOLATE if extrapolate is None else extrapolate)
        if np.any(far):
            y = self._surface().closest(x[far])[1]
            b2, c2, xi2, _ = self.locate(y)
            block[far], cell[far], xi[far] = b2, c2, xi2
        res = np.empty((len(x), self.values.shape[1]))
        for b, (el, conn) in enumerate(self.blocks):
            sel = np.flatnonzero(block == b)
            if not len(sel):
                continue
            nodes = conn[cell[sel]]
            vals = self.values[nodes]
            if self._gradients is not None and el.name in LINEAR:
                # u* = sum_i N_i (U_i + G_i (X - X_i) / 2), the nodes' half Taylor steps.
                d = x[sel][:, None, :] - self.points[nodes]
                vals = vals + 0.5 * np.einsum("mkdj,mkj->mkd", self._gradients[nodes], d)
            res[sel] = np.einsum("mk,mkd->md", el.shape(xi[sel]), vals)
        return res

    def distance_outside(self, x):
        """Distance from each point to the mesh's volume: 0 inside an element, else the
        distance to the boundary surface (its facets split into triangles, so a curved
        quadratic facet counts by its chords)."""
        x = np.atleast_2d(np.asarray(x, float))
        _, _, _, out = self.locate(x)
        dist = np.zeros(len(x))
        sel = np.flatnonzero(out > INSIDE)
        if len(sel):
            dist[sel] = self._surface().closest(x[sel])[0]
        return dist

    def _surface(self):
        if self._boundary is None:
            from .topology.boundary import boundary_surface
            from .topology.geometry import TriangleMesh
            from .topology.mesh import FEMesh

            cells = {el.name: conn for el, conn in self.blocks}
            b = boundary_surface(FEMesh(points=self.points, cells=cells))
            self._boundary = TriangleMesh(b.points, b.triangles)
        return self._boundary


def _rings(n, cells, rings=2):
    """(n, n) boolean CSR: node j within ``rings`` element steps of node i."""
    rows, cols = [], []
    for conn in cells:
        conn = np.asarray(conn, np.int64)
        k = conn.shape[1]
        rows.append(np.repeat(conn, k, axis=1).ravel())
        cols.append(np.tile(conn, (1, k)).ravel())
    r, c = np.concatenate(rows), np.concatenate(cols)
    one = coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n)).tocsr()
    one.data[:] = 1.0
    out = one
    for _ in range(rings - 1):
        out = out @ one
        out.data[:] = 1.0
    return out


def _patches(points, values, cells):
    """Per batch of nodes (:data:`BATCH`, each batch vectorised): the nodes, their
    neighbour counts, the neighbours' offsets within two element steps scaled by the
    patch size (padding: the node itself, offset 0), the scales, and the value
    differences: the data of each node's gradient fit."""
    ring = _rings(len(points), cells)
    used = np.flatnonzero(np.diff(ring.indptr) > 0)
    for start in range(0, len(used), BATCH):
        nodes = used[start:start + BATCH]
        sub = ring[nodes]
        counts = np.diff(sub.indptr)
        slot = np.arange(len(sub.indices)) - np.repeat(sub.indptr[:-1], counts)
        nb = np.repeat(nodes[:, None], int(counts.max()), axis=1)
        nb[np.repeat(np.arange(len(nodes)), counts), slot] = sub.indices
        d = points[nb] - points[nodes][:, None, :]
        scale = np.sqrt((d * d).sum(-1).max(1))
        scale[scale == 0] = 1.0
        yield nodes, counts, d / scale[:, None, None], scale, values[nb] - values[nodes][:, None, :]


def _least_squares(basis, rhs):
    """Batched least squares (m, k, size) x (m, size, d) = (m, k, d), by the normal
    equations with a round-off ridge (batched matmul: BLAS, not einsum)."""
    at = np.transpose(basis, (0, 2, 1))
    ata = at @ basis
    ata += 1e-12 * np.trace(ata, axis1=1, axis2=2)[:, None, None] * np.eye(basis.shape[2])
    return np.linalg.solve(ata, at @ rhs)


def recovered_gradients(points, values, cells):
    """Each node's field gradient, (n, d, 3), from a least-squares quadratic (a linear
    fit where the node has fewer than :data:`QUADRATIC` neighbours, none below
    :data:`LINEAR_FIT`) over the nodes within two element steps: exact where the field
    is quadratic."""
    grads = np.zeros((len(points), values.shape[1], 3))
    for nodes, counts, e, scale, rhs in _patches(points, values, cells):
        x, y, z = e[..., 0], e[..., 1], e[..., 2]
        basis = np.stack([np.ones_like(x), x, y, z, x * x, y * y, z * z, x * y, y * z, z * x], -1)
        for size, sel in ((10, counts >= QUADRATIC), (4, (counts >= LINEAR_FIT) & (counts < QUADRATIC))):
            if sel.any():
                coef = _least_squares(basis[sel][..., :size], rhs[sel])
                grads[nodes[sel]] = np.transpose(coef[:, 1:4, :], (0, 2, 1)) / scale[sel][:, None, None]
    return grads



class ShellField:
    """``u(X)`` of a nodal field over a shell (surface) mesh: each point takes the
    closest point of the mesh's triangles and the shape functions there, linear on a
    tri3 (recovered, as on linear volume elements: nodal gradients from a quadratic fit
    in each node's tangent plane over two rings), quadratic on a tri6 (tri7: its tri6
    part), with the natural coordinates those of the corner triangle. Quads are split into two triangles and interpolated linearly
    on each half (their corners; quad8/9 mid-side nodes unused), a documented
    approximation: O(h^2) off the nodes, as the bilinear field itself.

    Parameters
    ----------
    points : (n, 3) float
    cells : dict[str, (c, k) int]
        Surface cells by meshio type.
    values : (n, d) float
    """

    def __init__(self, points, cells, values, *, recover=True):
        from .topology.geometry import TriangleMesh

        self.points = np.asarray(points, float)
        self.values = np.asarray(values, float)
        if self.values.ndim == 1:
            self.values = self.values[:, None]
        tris, six = [], []
        for name, conn in cells.items():
            conn = np.asarray(conn, np.int64)
            if not len(conn):
                continue
            if name in ("triangle6", "triangle7"):
                tris.append(conn[:, :3])
                six.append(conn[:, :6])
            elif name == "triangle":
                tris.append(conn)
                six.append(np.full((len(conn), 6), -1))
            elif name in ("quad", "quad8", "quad9"):
                q = conn[:, :4]
                halves = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
                tris.append(halves)
                six.append(np.full((len(halves), 6), -1))
        if not tris:
            raise MeshTopologyError(f"no surface cells to interpolate on (cell types "
                                    f"{', '.join(cells) or 'none'}).")
        self._tris = np.concatenate(tris)
        self._six = np.concatenate(six)
        self._mesh = TriangleMesh(self.points, self._tris)
        # Linear triangles take the recovered field, as linear volume elements do.
        lin = self._six[:, 0] < 0
        self._gradients = (surface_gradients(self.points, self.values, self._tris[lin])
                           if recover and lin.any() else None)

    def __call__(self, x):
        """The field at points ``x`` (m, 3) -> (m, d): at each point's closest point on
        the shell."""
        x = np.atleast_2d(np.asarray(x, float))
        _, y, tri, bary = self._mesh.closest(x)
        corners = self._tris[tri]
        vals = self.values[corners]
        if self._gradients is not None:
            # u* = sum_i N_i (U_i + G_i (Y - X_i) / 2) at the closest point Y.
            d = y[:, None, :] - self.points[corners]
            vals = vals + 0.5 * np.einsum("mkdj,mkj->mkd", self._gradients[corners], d)
        res = np.einsum("mk,mkd->md", bary, vals)
        quad = self._six[tri, 0] >= 0
        if quad.any():
            l0, l1, l2 = bary[quad].T
            n = np.column_stack([l0 * (2 * l0 - 1), l1 * (2 * l1 - 1), l2 * (2 * l2 - 1),
                                 4 * l0 * l1, 4 * l1 * l2, 4 * l2 * l0])
            res[quad] = np.einsum("mk,mkd->md", n, self.values[self._six[tri[quad]]])
        return res

    def distance_outside(self, x):
        """Distance from each point to the shell."""
        return self._mesh.closest(np.atleast_2d(np.asarray(x, float)))[0]


def surface_gradients(points, values, triangles):
    """Each node's tangential field gradient on a triangulated surface, (n, d, 3): a
    least-squares quadratic in the node's tangent plane (the normal: its two rings'
    direction of least spread) over the nodes within two triangle steps."""
    grads = np.zeros((len(points), values.shape[1], 3))
    for nodes, counts, e, scale, rhs in _patches(points, values, [triangles]):
        # Tangent frame: the two leading directions of the neighbours' spread.
        _, _, vt = np.linalg.svd(e, full_matrices=False)
        t1, t2 = vt[:, 0], vt[:, 1]
        a1 = np.einsum("nkj,nj->nk", e, t1)
        a2 = np.einsum("nkj,nj->nk", e, t2)
        basis = np.stack([np.ones_like(a1), a1, a2, a1 * a1, a2 * a2, a1 * a2], -1)
        for size, sel in ((6, counts >= 6), (3, (counts >= 3) & (counts < 6))):
            if sel.any():
                coef = _least_squares(basis[sel][..., :size], rhs[sel])  # (m, size, d)
                g = (coef[:, 1, :, None] * t1[sel][:, None, :]
                     + coef[:, 2, :, None] * t2[sel][:, None, :])
                grads[nodes[sel]] = g / scale[sel][:, None, None]
    return grads
