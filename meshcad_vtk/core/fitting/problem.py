"""One control net of a surface fit: its knots, smoothing and sparsity, the linear
least-squares solve for fixed parameters (eq. 39) with parameter correction (Hoschek), and
Levenberg-Marquardt on orthogonal distances (eq. 38). :mod:`.fit` grows the net and
:mod:`.select` chooses it; both solve through here.
"""

from __future__ import annotations

import numpy as np

from ..spline.bspline import BSplineSurface, clamped_knots, periodic_knots
from ..spline.lsq import DENSE_UNKNOWNS, Rows, rows_at, spd_solve, structure

#: First Marquardt damping, relative to the mean diagonal of A^T A. Steps damped less
#: than about 1e-3 were rejected on every face tried (each rejection costs a foot-point
#: pass), so LM starts there.
LM_DAMPING = 1e-3
#: Share of the full point distance beside the orthogonal one in the LM system: keeps
#: the net from sliding along the surface where data is thin (corners, edges).
LM_POINT_SHARE = 0.05


class NetProblem:
    """One net size: knots, smoothing, sparsity, and the solves on it.

    Two thin-plate terms regularise the fit, both scale-free (relative to the data term):
    ``smoothing``, which fades where data covers the net (so that dense data is not
    biased), and ``stiffness``, uniform over the net, which :mod:`.select` sets from the
    error at held-out nodes where the data is sparse (0: none).
    """

    def __init__(self, points, net, degree, periodic_u, smoothing, weights=None,
                 stiffness=0.0, fixed=None, periodic_v=False):
        self.points = points
        self.w = weights
        # Points whose parameters are given, not found (a sphere base's pole samples).
        self.fixed = None if fixed is None or not np.any(fixed) else np.flatnonzero(fixed)
        self.net = net
        self.degree = degree
        self.periodic_u = periodic_u
        self.periodic_v = bool(periodic_v)
        self.smoothing = smoothing
        self.stiffness = float(stiffness)
        self.smooth, self.pattern = structure(tuple(net), tuple(degree), bool(periodic_u),
                                              self.periodic_v)
        self.lmat = self.smooth.lmat
        nu, nv = net
        self.knots = (periodic_knots(nu, degree[0]) if periodic_u else clamped_knots(nu, degree[0]),
                      periodic_knots(nv, degree[1]) if self.periodic_v
                      else clamped_knots(nv, degree[1]))
        self.n = nu * nv
        # Least squares has n unknowns, LM 3n.
        self.dense_lsq = self.n <= DENSE_UNKNOWNS
        self.dense_lm = 3 * self.n <= DENSE_UNKNOWNS

    def rows(self, uv):
        return rows_at(uv, self.net, self.degree, self.periodic_u, self.periodic_v)

    def _positions(self, rows):
        """Where each block entry of ``rows`` lands among the pattern's entries."""
        if getattr(rows, "_pos_of", None) is not self:
            rows._pos = np.searchsorted(self.pattern.keys, rows.pairs(self.n))
            rows._pos_of = self
        return rows._pos

    def gram(self, rows, w=None):
        """A^T diag(w) A as data on the pattern."""
        return np.bincount(self._positions(rows), rows.block_grams(w).ravel(),
                           minlength=len(self.pattern.keys))

    def regulariser(self, rows, stiffness=None):
        """The thin-plate terms as data on the pattern: lam L^T W^2 L (fading) plus
        mu L^T L (uniform), lam and mu scaling ``smoothing`` and ``stiffness`` to the data
        term (scale-free)."""
        sm, pat = self.smooth, self.pattern
        w = sm.weights(rows.coverage())
        ltl = np.bincount(pat.smooth_pos, sm.pv * (w * w)[sm.prow], minlength=len(pat.keys))
        data = rows.trace(self.w)
        tr_l = max(float(ltl[pat.diag].sum()), 1e-300)
        reg = (self.smoothing * data / tr_l) * ltl
        mu = self.stiffness if stiffness is None else float(stiffness)
        if mu > 0:
            uniform = self.uniform()
            reg = reg + (mu * data / max(float(uniform[pat.diag].sum()), 1e-300)) * uniform
        return reg

    def uniform(self):
        """L^T L as data on the pattern (the unweighted thin plate)."""
        if getattr(self, "_uniform", None) is None:
            self._uniform = np.bincount(self.pattern.smooth_pos, self.smooth.pv,
                                        minlength=len(self.pattern.keys))
        return self._uniform

    def rhs(self, rows, points=None, w=None):
        """A^T diag(w) points, (n, 3)."""
        points = self.points if points is None else points
        w = self.w if points is self.points else w
        return rows.rmatvec(points if w is None else points * w[:, None])

    def solve(self, matrix_data, rhs):
        """The control points of the normal system with pattern data ``matrix_data``."""
        return spd_solve(self.pattern.matrix(matrix_data, self.dense_lsq), rhs, "least-squares")

    def least_squares(self, rows):
        """Linear least squares for fixed parameters (eq. 39): 3 right-hand sides, one
        factorisation."""
        return self.solve(self.gram(rows, self.w) + self.regulariser(rows), self.rhs(rows)), \
            self.knots

    def surface(self, c, knots=None):
        nu, nv = self.net
        net = c.reshape(nu, nv, 3)
        if self.periodic_u:
            net = np.concatenate([net, net[: self.degree[0]]], axis=0)
        if self.periodic_v:
            net = np.concatenate([net, net[:, : self.degree[1]]], axis=1)
        return BSplineSurface(net, self.knots, self.degree,
                              periodic=(self.periodic_u, self.periodic_v))

    def lm_system(self, rows, dirs, c, foot):
        """The Levenberg-Marquardt normal system at a foot-point state (eq. 38), undamped.

        At a foot point the derivative of a point's distance with respect to the control
        points is e_i^T A_i (e_i the unit residual; the parameter derivative vanishes
        there), so Gauss-Newton is the tangent-distance system
        sum_i A_i^T (e_i e_i^T) A_i. A small point-distance share beta keeps the tangential
        directions determined. The six coordinate blocks sum_i e_ia e_ib A_i^T A_i come
        from the per-cell products of :class:`Rows`, straight into the fixed pattern.

        Returns (H data, gradient, damping scale): the step solves (H + mu scale I) d = -g
        with unknowns point-major (3 i + coordinate).
        """
        beta = LM_POINT_SHARE
        pat = self.pattern
        reg = self.regulariser(rows)
        data3 = np.empty(9 * len(pat.keys))
        for i in range(3):
            for j in range(i, 3):
                w = dirs[:, i] * dirs[:, j]
                if i == j:
                    w = w + beta
                if self.w is not None:
                    w = w * self.w
                g = self.gram(rows, w)
                if i == j:
                    g += reg
                data3[pat.idx3[i][j]] = g
                if i != j:
                    data3[pat.idx3[j][i]] = g
        scale = float(max(rows.diagonal().mean(), 1e-300))
        # Gradient of the residual energy plus smoothing, at the current c (A c = foot).
        r = foot - self.points  # (q, 3)
        rn = np.einsum("qc,qc->q", dirs, r)
        res = dirs * rn[:, None] + beta * r
        if self.w is not None:
            res = res * self.w[:, None]
        g = rows.rmatvec(res) + pat.matrix(reg, False) @ c
        return data3, g.ravel(), scale

    def lm_solve(self, system, c, mu_rel):
        """One damped step of :meth:`lm_system`: the new control points."""
        data3, grad, scale = system
        data = data3.copy()
        data[self.pattern.diag3] += mu_rel * scale
        m = self.pattern.matrix3(data, self.dense_lm)
        delta = spd_solve(m, -grad[:, None], "LM")[:, 0]
        return c + delta.reshape(self.n, 3)

#: Foot-point iterations stop once a parameter step is below this share of the domain: far
#: below any tolerance (the distance changes at second order in the step).
FOOT_TOL = 1e-9


def orthogonal(surf, points, uv, newton=4, prob=None, first=None):
    """Parameter correction: foot points from the current parameters (point inversion).

    Returns (uv, distances, foot points); with ``prob`` also the state the next solve
    reuses: the unit normals and the surface basis at the foot points (the design rows
    come from it), all from the Newton pass's own last evaluation. ``first``
    is the basis at ``uv`` when known (from the previous surface on the same knots).
    """
    tol = FOOT_TOL if prob is not None else 1e-11
    u, v, basis, (foot, su, sv) = surf.foot_points(points, uv[:, 0], uv[:, 1], newton,
                                                    first=first, tol=tol)
    fixed = None if prob is None else prob.fixed
    if fixed is not None:
        # Back to their given parameters, with the surface and basis there.
        u[fixed], v[fixed], fb, (s, dsu, dsv) = surf.basis_at(uv[fixed, 0], uv[fixed, 1])
        for whole, part in zip(basis, fb):
            whole[..., fixed] = part
        foot[fixed], su[fixed], sv[fixed] = s, dsu, dsv
    d = np.linalg.norm(points - foot, axis=1)
    uv = np.column_stack([u, v])
    if prob is None:
        return uv, d, foot
    n = np.cross(su, sv)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return uv, d, foot, n, basis


def rows_of(prob, basis):
    """:class:`Rows` from a surface basis of :meth:`BSplineSurface._basis` on prob's net."""
    iu, iv, du, dv = basis
    if prob.periodic_u:
        iu = np.mod(iu, prob.net[0])
    if prob.periodic_v:
        iv = np.mod(iv, prob.net[1])
    return Rows(iu.T, iv.T, du[0].T, dv[0].T, prob.net)


class FitState(dict):
    """A fit state; its design rows are built on first use (rejected LM trials never
    need them)."""

    def __missing__(self, key):
        if key != "rows":
            raise KeyError(key)
        self["rows"] = rows = rows_of(self["prob"], self["basis"])
        return rows


def fit_state(prob, c, points, uv, first=None):
    """Surface of c, its foot points from uv, and what the next solve reuses."""
    surf = prob.surface(c)
    uv, d, foot, normals, basis = orthogonal(surf, points, uv, prob=prob, first=first)
    return FitState(c=c, knots=prob.knots, surf=surf, uv=uv, d=d, foot=foot, normals=normals,
                  basis=basis, prob=prob)


def least_squares_stage(prob, points, uv, rounds=2, rows=None):
    """Linear least squares with parameter correction (Hoschek): solve, re-project, solve."""
    c, _ = prob.least_squares(rows if rows is not None else prob.rows(uv))
    st = fit_state(prob, c, points, uv)
    for _ in range(rounds):
        c, _ = prob.least_squares(st["rows"])
        st = fit_state(prob, c, points, st["uv"], st["basis"])
    return st


def lm_stage(prob, points, state, tolerance, iterations):
    """Levenberg-Marquardt on orthogonal distances (eq. 38), from a least-squares state.

    Each step re-finds the foot points (parameter correction); a step is kept only if the
    sum of squared orthogonal distances drops, else the damping grows (Marquardt). A
    rejected step keeps the foot points, so its normal system is reused.
    """
    st = state
    w = prob.w if prob.w is not None else 1.0
    cost = float(np.sum(w * st["d"] ** 2))
    mu_rel = LM_DAMPING
    its = 0
    system = None
    for its in range(1, iterations + 1):
        if system is None:
            # Gauss-Newton direction of each distance: the unit residual. It is the normal
            # at an interior foot point and stays right where the foot point is clamped to
            # the domain's edge.
            res = st["foot"] - points
            dn = np.linalg.norm(res, axis=1, keepdims=True)
            dirs = np.where(dn > 1e-9 * tolerance, res / np.maximum(dn, 1e-300), st["normals"])
            system = prob.lm_system(st["rows"], dirs, st["c"], st["foot"])
        c_new = prob.lm_solve(system, st["c"], mu_rel)
        new = fit_state(prob, c_new, points, st["uv"], st["basis"])
        cost_new = float(np.sum(w * new["d"] ** 2))
        if cost_new < cost:
            gain = (cost - cost_new) / max(cost, 1e-300)
            st, cost, system = new, cost_new, None
            mu_rel = max(mu_rel / 3.0, 1e-9)
            if gain < 2e-2:
                break
        else:
            mu_rel *= 10.0
            if mu_rel > 1e2:
                break
    return st, its
