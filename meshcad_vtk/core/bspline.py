"""Tensor-product B-spline surfaces: vectorised evaluation, derivatives, point inversion.

Vocabulary follows :mod:`scipy.interpolate`: degree ``k``, full knot vector ``t``,
control net ``c``. A periodic direction uses scipy's convention too: uniform knots that
run past the domain, and the last ``k`` control rows repeat the first ``k``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError


# -- 1-D basis ----------------------------------------------------------------------------

def check_knots(t, k, n, name="t"):
    """Validate a full knot vector ``t`` for ``n`` control points of degree ``k``."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise InputError(f"Knot vector {name} must be 1-D, got shape {t.shape}.")
    if k < 1:
        raise InputError(f"Degree must be >= 1, got {k}.")
    if len(t) != n + k + 1:
        raise InputError(
            f"Knot vector {name} needs n + k + 1 = {n + k + 1} entries for {n} control "
            f"points of degree {k}, got {len(t)}."
        )
    if np.any(np.diff(t) < 0):
        raise InputError(f"Knots {name} must be in a non-decreasing order.")
    if not np.all(np.isfinite(t)):
        raise InputError(f"Knots {name} must be finite.")
    if t[k] >= t[n]:
        raise InputError(f"Knot vector {name} has an empty domain [t[k], t[n]].")
    return t


def find_span(t, k, n, x):
    """Index ``i`` with ``t[i] <= x < t[i+1]``, clipped to ``[k, n-1]``.

    Parameters
    ----------
    t : (n + k + 1,) float
    x : (q,) float
        Parameters, already inside ``[t[k], t[n]]``.
    """
    i = np.searchsorted(t, x, side="right") - 1
    return np.clip(i, k, n - 1)


def basis_functions(t, k, n, x, nderiv=0):
    """Non-zero basis functions of degree ``k`` and their derivatives at ``x``.

    Cox-de Boor recursion over all parameters at once (The NURBS Book, A2.3).

    Returns
    -------
    span : (q,) int
        Knot span of each parameter; the non-zero functions are ``span-k .. span``.
    ders : (nderiv + 1, q, k + 1) float
        ``ders[d, :, j]`` is the d-th derivative of ``N_{span-k+j, k}``.
    """
    x = np.asarray(x, dtype=float)
    q = x.shape[0]
    span = find_span(t, k, n, x)
    ndu = np.zeros((k + 1, k + 1, q))
    ndu[0, 0] = 1.0
    left = np.zeros((k + 1, q))
    right = np.zeros((k + 1, q))
    for j in range(1, k + 1):
        left[j] = x - t[span + 1 - j]
        right[j] = t[span + j] - x
        saved = np.zeros(q)
        for r in range(j):
            # Lower triangle holds knot differences, upper holds basis values.
            ndu[j, r] = right[r + 1] + left[j - r]
            denom = ndu[j, r]
            temp = np.divide(ndu[r, j - 1], denom, out=np.zeros(q), where=denom != 0)
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    nd = min(nderiv, k)
    ders = np.zeros((nderiv + 1, q, k + 1))
    ders[0] = ndu[:, k].T
    if nd == 0:
        return span, ders
    a = np.zeros((2, k + 1, q))
    for r in range(k + 1):
        s1, s2 = 0, 1
        a[0, 0] = 1.0
        for d in range(1, nd + 1):
            dval = np.zeros(q)
            rk, pk = r - d, k - d
            if r >= d:
                den = ndu[pk + 1, rk]
                a[s2, 0] = np.divide(a[s1, 0], den, out=np.zeros(q), where=den != 0)
                dval = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = d - 1 if r - 1 <= pk else k - r
            for j in range(j1, j2 + 1):
                den = ndu[pk + 1, rk + j]
                a[s2, j] = np.divide(a[s1, j] - a[s1, j - 1], den, out=np.zeros(q),
                                     where=den != 0)
                dval = dval + a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                den = ndu[pk + 1, r]
                a[s2, d] = np.divide(-a[s1, d - 1], den, out=np.zeros(q), where=den != 0)
                dval = dval + a[s2, d] * ndu[r, pk]
            ders[d, :, r] = dval
            s1, s2 = s2, s1
    fac = k
    for d in range(1, nd + 1):
        ders[d] *= fac
        fac *= k - d
    return span, ders


def clamped_knots(n, k, lo=0.0, hi=1.0):
    """Open uniform knot vector: ``k + 1`` equal end knots, uniform interior."""
    if n < k + 1:
        raise InputError(f"{n} control points cannot carry degree {k}; need at least {k + 1}.")
    inner = np.linspace(lo, hi, n - k + 1)
    return np.concatenate([np.full(k, lo), inner, np.full(k, hi)])


def periodic_knots(n_unique, k, lo=0.0, hi=1.0):
    """Uniform periodic knots for ``n_unique`` distinct control points (scipy convention).

    The result has ``n_unique + 2k + 1`` knots; the net it serves has ``n_unique + k``
    rows, the last ``k`` repeating the first ``k``.
    """
    if n_unique < k + 1:
        raise InputError(
            f"A periodic direction needs at least {k + 1} distinct control points, got {n_unique}."
        )
    h = (hi - lo) / n_unique
    return lo + h * np.arange(-k, n_unique + k + 1)


# -- surface --------------------------------------------------------------------------------

class BSplineSurface:
    """A tensor-product B-spline surface.

    Parameters
    ----------
    control_points : (nu, nv, 3) float
        The control net. In a periodic direction the last ``k`` rows repeat the first.
    knots : tuple of (nu + ku + 1,) and (nv + kv + 1,) float
        Full knot vectors ``(tu, tv)``.
    degree : int or (int, int)
        ``(ku, kv)``.
    periodic : (bool, bool), keyword-only
        Periodic in u, in v. Default ``(False, False)``.
    """

    def __init__(self, control_points, knots, degree, *, periodic=(False, False)):
        c = np.asarray(control_points, dtype=float)
        if c.ndim != 3 or c.shape[2] != 3:
            raise InputError(f"control_points must have shape (nu, nv, 3), got {c.shape}.")
        if not np.all(np.isfinite(c)):
            raise InputError("control_points contain NaN or inf.")
        ku, kv = (degree, degree) if np.isscalar(degree) else degree
        ku, kv = int(ku), int(kv)
        nu, nv = c.shape[:2]
        tu = check_knots(knots[0], ku, nu, "tu")
        tv = check_knots(knots[1], kv, nv, "tv")
        pu, pv = bool(periodic[0]), bool(periodic[1])
        for flag, k, cc, name in ((pu, ku, c, "u"), (pv, kv, c.transpose(1, 0, 2), "v")):
            if flag and not np.allclose(cc[-k:], cc[:k], rtol=0, atol=1e-12 * (1 + np.abs(cc).max())):
                raise InputError(
                    f"Periodic in {name}: the last {k} control rows must repeat the first {k}."
                )
        self.control_points = c
        self.knots = (tu, tv)
        self.degree = (ku, kv)
        self.periodic = (pu, pv)

    # -- basic properties
    @property
    def shape(self):
        """``(nu, nv)``: control points per direction, repeated periodic rows included."""
        return self.control_points.shape[:2]

    @property
    def domain(self):
        """``((u0, u1), (v0, v1))``: the parameter domain."""
        (tu, tv), (ku, kv) = self.knots, self.degree
        nu, nv = self.shape
        return (float(tu[ku]), float(tu[nu])), (float(tv[kv]), float(tv[nv]))

    def __repr__(self):
        return (f"BSplineSurface(degree={self.degree}, shape={self.shape}, "
                f"periodic={self.periodic})")

    def _fold(self, x, axis):
        """Wrap (periodic) or clamp parameters into the domain."""
        lo, hi = self.domain[axis]
        x = np.asarray(x, dtype=float)
        if self.periodic[axis]:
            return lo + np.mod(x - lo, hi - lo)
        return np.clip(x, lo, hi)

    def _basis(self, u, v, nderiv):
        (tu, tv), (ku, kv) = self.knots, self.degree
        nu, nv = self.shape
        su, du = basis_functions(tu, ku, nu, self._fold(u, 0), nderiv)
        sv, dv = basis_functions(tv, kv, nv, self._fold(v, 1), nderiv)
        iu = su[:, None] - ku + np.arange(ku + 1)
        iv = sv[:, None] - kv + np.arange(kv + 1)
        return iu, iv, du, dv

    def derivatives(self, u, v, *, order=1):
        """Surface point and partial derivatives.

        Parameters
        ----------
        u, v : (q,) float
        order : {0, 1, 2}

        Returns
        -------
        list of (q, 3) float
            ``[S]``, ``[S, Su, Sv]`` or ``[S, Su, Sv, Suu, Suv, Svv]``.
        """
        u = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        v = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        if u.shape != v.shape:
            raise InputError(f"u and v must have the same length, got {u.shape} and {v.shape}.")
        iu, iv, du, dv = self._basis(u, v, order)
        nv = self.shape[1]
        # Gather the (ku+1)(kv+1) active control points of each parameter from the flat net.
        flat = (iu[:, :, None] * nv + iv[:, None, :]).reshape(len(u), -1)
        net = np.take(self.control_points.reshape(-1, 3), flat, axis=0)  # (q, (ku+1)(kv+1), 3)
        pairs = [(0, 0)] if order == 0 else [(0, 0), (1, 0), (0, 1)]
        if order >= 2:
            pairs += [(2, 0), (1, 1), (0, 2)]
        out = []
        for a, b in pairs:
            w = (du[a][:, :, None] * dv[b][:, None, :]).reshape(len(u), 1, -1)
            out.append(np.matmul(w, net)[:, 0])
        return out

    def evaluate(self, u, v):
        """Points ``S(u, v)``: (q, 3). Parameters outside the domain are clamped (wrapped
        where periodic)."""
        return self.derivatives(u, v, order=0)[0]

    def normals(self, u, v):
        """Unit normals ``Su x Sv`` at (u, v): (q, 3)."""
        _, su, sv = self.derivatives(u, v, order=1)
        n = np.cross(su, sv)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)

    def design_matrix(self, u, v):
        """Sparse collocation matrix ``A`` with ``S(u_i, v_i) = A[i] @ c.reshape(-1, 3)``.

        Returns
        -------
        scipy.sparse.csr_matrix of shape (q, nu * nv)
        """
        u = np.asarray(u, dtype=float).ravel()
        v = np.asarray(v, dtype=float).ravel()
        iu, iv, du, dv = self._basis(u, v, 0)
        nv = self.shape[1]
        cols = (iu[:, :, None] * nv + iv[:, None, :]).reshape(len(u), -1)
        vals = (du[0][:, :, None] * dv[0][:, None, :]).reshape(len(u), -1)
        rows = np.repeat(np.arange(len(u)), cols.shape[1])
        a = sp.csr_matrix((vals.ravel(), (rows, cols.ravel())), shape=(len(u), self.shape[0] * nv))
        a.sum_duplicates()
        return a

    def sample(self, nu=50, nv=50):
        """The surface on a regular ``nu x nv`` parameter grid: (u, v, points (nu*nv, 3))."""
        (u0, u1), (v0, v1) = self.domain
        uu, vv = np.meshgrid(np.linspace(u0, u1, nu), np.linspace(v0, v1, nv), indexing="ij")
        return uu.ravel(), vv.ravel(), self.evaluate(uu.ravel(), vv.ravel())

    # -- point inversion
    def project(self, points, *, u0=None, v0=None, iterations=30, grid=None, order=2):
        """Closest points on the surface (point inversion by Newton's method).

        Parameters
        ----------
        points : (q, 3) float
        u0, v0 : (q,) float, optional
            Starting parameters. Default: the nearest sample of a parameter grid.
        iterations : int
            Newton iterations at most.
        grid : int, optional
            Samples per direction for the start search (default from the net size).

        Returns
        -------
        u, v : (q,) float
            Foot-point parameters, clamped to the domain (wrapped where periodic).
        closest : (q, 3) float
            ``S(u, v)``.
        """
        p = np.asarray(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"points must have shape (q, 3), got {p.shape}.")
        if u0 is None or v0 is None:
            # Several starts: a curved surface can pass close to a point far away in
            # parameter space, and the nearest sample alone may lie on the wrong sheet.
            starts = self._start(p, grid, k=3)
            best_u = best_v = best_d = None
            for us, vs in starts:
                u, v = self._newton(p, us.copy(), vs.copy(), iterations)
                d = np.einsum("qc,qc->q", self.evaluate(u, v) - p, self.evaluate(u, v) - p)
                if best_d is None:
                    best_u, best_v, best_d = u, v, d
                else:
                    better = d < best_d
                    best_u = np.where(better, u, best_u)
                    best_v = np.where(better, v, best_v)
                    best_d = np.where(better, d, best_d)
            u, v = best_u, best_v
        else:
            u = self._fold(np.asarray(u0, dtype=float).ravel(), 0)
            v = self._fold(np.asarray(v0, dtype=float).ravel(), 1)
            u, v = self._newton(p, u, v, iterations, order=order)
        return u, v, self.evaluate(u, v)

    def _start(self, p, grid, k=1):
        """The ``k`` nearest samples of a parameter grid, as start parameters."""
        from scipy.spatial import cKDTree

        if grid is None:
            grid = int(np.clip(4 * max(self.shape), 20, 200))
        us, vs, pts = self.sample(grid, grid)
        _, idx = cKDTree(pts).query(p, k=k)
        idx = idx.reshape(len(p), -1)
        return [(us[idx[:, j]], vs[idx[:, j]]) for j in range(idx.shape[1])]

    def _newton(self, p, u, v, iterations, order=2):
        """Minimise |S(u,v) - p|^2 from (u, v), clamped to the domain (wrapped if periodic).

        ``order=2`` takes Newton steps (falling back to Gauss-Newton where the Hessian is
        not positive definite); ``order=1`` takes Gauss-Newton steps, cheaper for warm
        starts. The line search is lagged: a trial point is judged by the next iteration's
        evaluation, and a step that raised the distance is halved from the last accepted
        point, so each iteration costs one evaluation.
        """
        (u0, u1), (v0, v1) = self.domain
        scale = max(u1 - u0, v1 - v0)
        n = len(p)
        ua, va = u.copy(), v.copy()  # last accepted
        fa = np.full(n, np.inf)
        su_step = np.zeros(n)
        sv_step = np.zeros(n)
        active = np.ones(n, dtype=bool)
        for _ in range(iterations + 1):
            ia = np.flatnonzero(active)
            if not len(ia):
                break
            ders = self.derivatives(u[ia], v[ia], order=order)
            r = ders[0] - p[ia]
            f = np.einsum("qc,qc->q", r, r)
            ok = f <= fa[ia]
            # Rejected trials: halve the step from the accepted point.
            bad = ia[~ok]
            su_step[bad] *= 0.5
            sv_step[bad] *= 0.5
            u[bad] = self._fold(ua[bad] + su_step[bad], 0)
            v[bad] = self._fold(va[bad] + sv_step[bad], 1)
            tiny = np.maximum(np.abs(su_step[bad]), np.abs(sv_step[bad])) < 1e-12 * scale
            active[bad[tiny]] = False
            u[bad[tiny]], v[bad[tiny]] = ua[bad[tiny]], va[bad[tiny]]
            # Accepted: new step from the derivatives there.
            good = ia[ok]
            ua[good], va[good], fa[good] = u[good], v[good], f[ok]
            r = r[ok]
            su, sv = ders[1][ok], ders[2][ok]
            gu = np.einsum("qc,qc->q", r, su)
            gv = np.einsum("qc,qc->q", r, sv)
            huu = np.einsum("qc,qc->q", su, su)
            huv = np.einsum("qc,qc->q", su, sv)
            hvv = np.einsum("qc,qc->q", sv, sv)
            if order >= 2:
                nuu = huu + np.einsum("qc,qc->q", r, ders[3][ok])
                nuv = huv + np.einsum("qc,qc->q", r, ders[4][ok])
                nvv = hvv + np.einsum("qc,qc->q", r, ders[5][ok])
                pd = (nuu > 0) & (nuu * nvv - nuv ** 2 > 0)
                huu, huv, hvv = (np.where(pd, nuu, huu), np.where(pd, nuv, huv),
                                 np.where(pd, nvv, hvv))
            det = huu * hvv - huv ** 2
            det = np.where(np.abs(det) < 1e-300, 1e-300, det)
            du = -(hvv * gu - huv * gv) / det
            dv = -(huu * gv - huv * gu) / det
            # Limit the step to a fraction of the domain so a start far off cannot jump.
            step = np.maximum(np.abs(du), np.abs(dv))
            lim = 0.25 * scale
            fac = np.where(step > lim, lim / np.maximum(step, 1e-300), 1.0)
            su_step[good], sv_step[good] = fac * du, fac * dv
            u[good] = self._fold(ua[good] + su_step[good], 0)
            v[good] = self._fold(va[good] + sv_step[good], 1)
            # Converged: the step is negligible; take it without another evaluation.
            done = good[step * fac < 1e-11 * scale]
            active[done] = False
        # Points still active end on their last accepted parameters.
        still = np.flatnonzero(active)
        u[still], v[still] = ua[still], va[still]
        return u, v

    def copy(self):
        return BSplineSurface(self.control_points.copy(), (self.knots[0].copy(), self.knots[1].copy()),
                              self.degree, periodic=self.periodic)
