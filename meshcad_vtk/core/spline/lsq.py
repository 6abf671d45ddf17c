"""Normal equations of tensor-product B-spline fits over [0, 1]^2.

The pieces :mod:`fit` solves with: 1-D bases on distinct control points (a periodic u
folds its repeated rows), per-row basis values grouped by knot cell (:class:`Rows`), the
thin-plate smoothing term with coverage-dependent weights (:class:`Smoothing`), the fixed
sparsity pattern of a net (:class:`Pattern`) and the SPD solves. Nothing here knows about
tolerances or growth.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ...errors import FitError
from .bspline import basis_functions, clamped_knots, periodic_knots


def basis_1d(n_unique, k, periodic, x):
    """Knots, and the (q, k+1) column indices and values of the 1-D basis at x in [0,1]."""
    if periodic:
        t = periodic_knots(n_unique, k)
        n_total = n_unique + k
        span, ders = basis_functions(t, k, n_total, np.mod(x, 1.0), 0)
        cols = np.mod(span[:, None] - k + np.arange(k + 1), n_unique)
    else:
        t = clamped_knots(n_unique, k)
        span, ders = basis_functions(t, k, n_unique, np.clip(x, 0.0, 1.0), 0)
        cols = span[:, None] - k + np.arange(k + 1)
    return t, cols, ders[0]


def difference(n, order, periodic):
    """(rows, n) matrix of ``order``-th forward differences along one direction."""
    d = sp.identity(n, format="csr")
    for _ in range(order):
        if periodic:
            step = sp.diags([-np.ones(n), np.ones(n - 1), np.ones(1)], [0, 1, -(n - 1)], shape=(n, n))
        else:
            m = d.shape[0]
            step = sp.diags([-np.ones(m - 1), np.ones(m - 1)], [0, 1], shape=(m - 1, m))
        d = step @ d
    return d.tocsr()


def smoothing_matrix(net, periodic_u=False, periodic_v=False):
    """Thin-plate energy on the control net: second differences uu, uv and vv.

    Returns a sparse (r, nu * nv) matrix L; the energy is |L c|^2. It acts on control
    points, so with unit-free weights it is the same for a part in mm or in m.
    """
    nu, nv = net
    iu, iv = sp.identity(nu), sp.identity(nv)
    blocks = []
    if nu >= 3:
        blocks.append(sp.kron(difference(nu, 2, periodic_u), iv))
    if nv >= 3:
        blocks.append(sp.kron(iu, difference(nv, 2, periodic_v)))
    if nu >= 2 and nv >= 2:
        blocks.append(np.sqrt(2.0) * sp.kron(difference(nu, 1, periodic_u),
                                             difference(nv, 1, periodic_v)))
    if not blocks:
        return sp.csr_matrix((0, nu * nv))
    return sp.vstack(blocks).tocsr()


#: Normal systems up to this many unknowns are solved dense (Cholesky); larger ones by
#: sparse LU without pivoting (they are positive definite). Dense LAPACK above this size
#: goes multi-threaded, which is slower than SuperLU here and far slower on a busy machine.
DENSE_UNKNOWNS = 64


class Rows:
    """The design matrix A at one set of parameters, kept in its tensor-product form.

    Row i holds the (ku+1)(kv+1) products bu_i (x) bv_i of the 1-D basis values on the
    control points ``cols[i]``. Rows are grouped in blocks that share one knot cell (so
    the same columns), at most ``size`` rows each: A^T diag(w) A is then a batch of small
    dense products, one per block, added into the normal matrix (no sparse products).

    Parameters
    ----------
    cu, cv : (q, ku + 1), (q, kv + 1) int
        Distinct control-point rows / columns of the active functions (periodic u folded).
    bu, bv : (q, ku + 1), (q, kv + 1) float
        Basis values.
    net : (nu, nv)
    """

    def __init__(self, cu, cv, bu, bv, net):
        q = cu.shape[0]
        nu, nv = net
        self.q, self.n = q, nu * nv
        self.cols = (cu[:, :, None] * nv + cv[:, None, :]).reshape(q, -1)
        self.vals = (bu[:, :, None] * bv[:, None, :]).reshape(q, -1)
        # The first active control point names the cell.
        cell = cu[:, 0] * nv + cv[:, 0]
        order = np.argsort(cell, kind="stable")
        cs = cell[order]
        starts = np.flatnonzero(np.concatenate([[True], cs[1:] != cs[:-1]]))
        counts = np.diff(np.append(starts, q))
        size = max(8, int(np.ceil(1.25 * q / len(starts))))
        per_cell = -(-counts // size)
        offset = np.concatenate([[0], np.cumsum(per_cell)[:-1]])
        rank = np.arange(q) - np.repeat(starts, counts)
        self.order = order
        self.block = np.repeat(offset, counts) + rank // size
        self.slot = rank % size
        nb = int(offset[-1] + per_cell[-1])
        m = self.cols.shape[1]
        x = np.zeros((nb, size, m))
        x[self.block, self.slot] = self.vals[order]
        self.x = x
        self.xt = x.transpose(0, 2, 1)
        self.bcols = np.repeat(self.cols[order[starts]], per_cell, axis=0)  # (nb, m)
        self._pairs = {}

    def _pad(self, w):
        """(q, ...) row data -> (blocks, size, ...) in block order, zero padded."""
        out = np.zeros(self.x.shape[:2] + w.shape[1:])
        out[self.block, self.slot] = w[self.order]
        return out

    def pairs(self, stride):
        """Flat indices (row * stride + col) of every block entry, (blocks * m * m,)."""
        if stride not in self._pairs:
            b = self.bcols
            self._pairs[stride] = (b[:, :, None] * stride + b[:, None, :]).ravel()
        return self._pairs[stride]

    def block_grams(self, w):
        """Per-block X^T diag(w) X for row weights ``w`` (q,) (None: unweighted)."""
        if w is None:
            return np.matmul(self.xt, self.x)
        return np.matmul(self.xt, self.x * self._pad(w)[:, :, None])

    def rmatvec(self, r):
        """A^T r for r (q, k): (n, k)."""
        y = np.matmul(self.xt, self._pad(r))  # (blocks, m, k)
        idx = self.bcols.ravel()
        y = y.reshape(-1, r.shape[1])
        return np.column_stack([np.bincount(idx, y[:, j], minlength=self.n)
                                for j in range(r.shape[1])])

    def coverage(self):
        """Column sums of A: how much data each control point sees, (n,)."""
        return np.bincount(self.cols.ravel(), self.vals.ravel(), minlength=self.n)

    def trace(self, w=None):
        """trace(A^T diag(w) A) (w None: unweighted)."""
        if w is None:
            return float(np.einsum("qk,qk->", self.vals, self.vals))
        return float(np.einsum("q,qk,qk->", w, self.vals, self.vals))

    def diagonal(self):
        """diag(A^T A), (n,)."""
        return np.bincount(self.cols.ravel(), (self.vals * self.vals).ravel(), minlength=self.n)


def rows_at(uv, net, degree, periodic_u, periodic_v=False):
    """:class:`Rows` of the fit's basis at parameters uv in [0, 1]^2 (as design_matrix)."""
    nu, nv = net
    ku, kv = degree
    _, cu, bu = basis_1d(nu, ku, periodic_u, uv[:, 0])
    _, cv, bv = basis_1d(nv, kv, periodic_v, uv[:, 1])
    return Rows(cu, cv, bu, bv, net)


class Smoothing:
    """The thin-plate term |diag(w) L c|^2 with data-dependent row weights w.

    L^T diag(s) L is a sum over L's rows of s_r l_r l_r^T; each row has a few entries,
    so the entries' pairwise products are kept and only reweighted per parameter set.
    """

    def __init__(self, net, periodic_u, degree=(3, 3), periodic_v=False):
        self.lmat = smoothing_matrix(net, periodic_u, periodic_v)
        self.n = net[0] * net[1]
        # Each control point's share of the domain: the integral of its basis function,
        # (t[j+k+1] - t[j]) / (k + 1) per direction. Uniform data covers a control point
        # in proportion to it; corner and edge functions have smaller shares.
        shares = []
        for n_dir, k, per in ((net[0], degree[0], periodic_u), (net[1], degree[1], periodic_v)):
            if per:
                shares.append(np.full(n_dir, 1.0 / n_dir))
            else:
                t = clamped_knots(n_dir, k)
                shares.append((t[k + 1:k + 1 + n_dir] - t[:n_dir]) / (k + 1))
        self.share = np.outer(shares[0], shares[1]).ravel()
        lab = abs(self.lmat).tocsr()
        lab.sort_indices()
        self.lab = lab
        coo = self.lmat.tocoo()
        # Pairs (i, j) of entries in one row: rows r_k, products l_ri l_rj.
        r, c, v = coo.row, coo.col, coo.data
        o = np.argsort(r, kind="stable")
        r, c, v = r[o], c[o], v[o]
        starts = np.flatnonzero(np.concatenate([[True], r[1:] != r[:-1]]))
        counts = np.diff(np.append(starts, len(r)))
        pr, pc, pv, prow = [], [], [], []
        for cnt in np.unique(counts):
            sel = starts[counts == cnt]
            idx = sel[:, None] + np.arange(cnt)  # (rows, cnt)
            ci, vi = c[idx], v[idx]
            pr.append(np.repeat(ci, cnt, axis=1).ravel())
            pc.append(np.tile(ci, (1, cnt)).ravel())
            pv.append((vi[:, :, None] * vi[:, None, :]).ravel())
            prow.append(np.repeat(r[sel], cnt * cnt))
        cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0)
        self.pr = cat(pr).astype(np.int64)
        self.pc = cat(pc).astype(np.int64)
        self.pv = cat(pv)
        self.prow = cat(prow).astype(np.int64)

    def weights(self, cover):
        """Per-row weights of L that fade where data covers the control points.

        A control point's coverage is the sum of its basis values over the data; where
        that is a good share of the average, the smoothing row fades to a small fraction,
        so faces with data everywhere are not biased (method.md: "let it fade where data
        covers the spans").
        """
        # Coverage relative to what uniform data would give this control point: about 1
        # wherever data is, 0 where none is, at corners and edges too.
        rel = cover / np.maximum(cover.sum() * self.share, 1e-300)
        lab = self.lab
        # A row involves several control points; it fades only if all of them are covered.
        # row_cover is 1 / (least relative coverage in the row) up to the stencil weight.
        scaled = lab.data / np.maximum(rel, 1e-12)[lab.indices]
        row_cover = np.maximum.reduceat(scaled, lab.indptr[:-1]) if len(scaled) else np.zeros(0)
        least = 1.0 / np.maximum(row_cover, 1e-300)
        x = least / 0.1
        return 1.0 / (1.0 + x * x) + 1e-3

    def matrix(self, w, dense=True):
        """L^T diag(w^2) L: dense (n, n) array or sparse csr."""
        data = self.pv * (w * w)[self.prow]
        if dense:
            return np.bincount(self.pr * self.n + self.pc, data,
                               minlength=self.n * self.n).reshape(self.n, self.n)
        return sp.csr_matrix((data, (self.pr, self.pc)), shape=(self.n, self.n))


class Pattern:
    """Fixed sparsity of the normal matrices of one net, and where each piece lands.

    Pattern P: control points that share a knot cell, or a smoothing stencil. It is
    symmetric, so its CSR arrays are its CSC arrays too. The LM system orders unknowns
    point-major (3 i + coordinate); its entries for the coordinate block (a, b) sit at
    ``idx3[a][b]``, aligned with P's entries.
    """

    def __init__(self, net, degree, periodic_u, smooth, periodic_v=False):
        nu, nv = net
        ku, kv = degree
        n = nu * nv
        cells_u = np.arange(nu if periodic_u else nu - ku)
        cells_v = np.arange(nv if periodic_v else nv - kv)
        cu = cells_u[:, None] + np.arange(ku + 1)
        if periodic_u:
            cu = np.mod(cu, nu)
        cv = cells_v[:, None] + np.arange(kv + 1)
        if periodic_v:
            cv = np.mod(cv, nv)
        cols = (cu[:, None, :, None] * nv + cv[None, :, None, :]).reshape(-1, (ku + 1) * (kv + 1))
        keys = np.concatenate([(cols[:, :, None] * n + cols[:, None, :]).ravel(),
                               smooth.pr * n + smooth.pc, np.arange(n) * (n + 1)])
        self.keys = np.unique(keys)
        self.n = n
        self.row = self.keys // n
        self.col = self.keys % n
        counts = np.bincount(self.row, minlength=n)
        self.indptr = np.concatenate([[0], np.cumsum(counts)])
        self.diag = np.searchsorted(self.keys, np.arange(n) * (n + 1))
        self.smooth_pos = np.searchsorted(self.keys, smooth.pr * n + smooth.pc)
        # The 3n system: row 3 I + a holds, for each entry J of P's row I, columns 3 J + b.
        start = self.indptr[self.row]
        length = counts[self.row]
        within = np.arange(len(self.keys)) - start
        self.idx3 = [[9 * start + a * 3 * length + 3 * within + b for b in range(3)]
                     for a in range(3)]
        ptr3 = 9 * self.indptr[:-1, None] + np.arange(3) * 3 * counts[:, None]
        self.indptr3 = np.append(ptr3.ravel(), 9 * self.indptr[-1])
        ind3 = np.empty(9 * len(self.keys), dtype=np.int64)
        for a in range(3):
            for b in range(3):
                ind3[self.idx3[a][b]] = 3 * self.col + b
        self.indices3 = ind3
        self.diag3 = np.concatenate([self.idx3[a][a][self.diag] for a in range(3)])

    def matrix(self, data, dense):
        """The n x n matrix with P's entries ``data``."""
        if dense:
            m = np.zeros(self.n * self.n)
            m[self.keys] = data
            return m.reshape(self.n, self.n)
        return sp.csc_matrix((data, self.col, self.indptr), shape=(self.n, self.n))

    def matrix3(self, data3, dense):
        """The 3n x 3n LM matrix with entries ``data3`` (layout of ``idx3``)."""
        n3 = 3 * self.n
        m = sp.csc_matrix((data3, self.indices3, self.indptr3), shape=(n3, n3))
        return m.toarray() if dense else m


@functools.lru_cache(maxsize=32)
def structure(net, degree, periodic_u, periodic_v=False):
    """Smoothing term and sparsity pattern of a net: they depend on its shape only, and
    faces of one model (and the growth loop) meet the same shapes again. Read-only."""
    smooth = Smoothing(net, periodic_u, degree, periodic_v)
    return smooth, Pattern(net, degree, periodic_u, smooth, periodic_v)


def spd_solve(m, rhs, what):
    """Solve the symmetric positive definite system m x = rhs (rhs (n, k)), dense or sparse."""
    if sp.issparse(m):
        try:
            # Positive definite: no pivoting needed, and a symmetric ordering keeps fill low.
            lu = spla.splu(m, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
        except RuntimeError:
            try:
                lu = spla.splu(m, permc_spec="MMD_AT_PLUS_A")
            except RuntimeError as exc:
                raise FitError(f"{what} system is singular ({exc})") from exc
        x = lu.solve(np.ascontiguousarray(rhs))
    else:
        try:
            x = sla.cho_solve(sla.cho_factor(m, check_finite=False), rhs, check_finite=False)
        except np.linalg.LinAlgError:
            # Not numerically positive definite (too few points for the net): LU.
            try:
                x = sla.solve(m, rhs, check_finite=False)
            except (np.linalg.LinAlgError, ValueError) as exc:
                raise FitError(f"{what} system is singular ({exc})") from exc
    if not np.all(np.isfinite(x)):
        raise FitError(f"{what} solution is not finite")
    return x
