"""Tensor-product B-spline surfaces: vectorised evaluation, derivatives, point inversion.

Vocabulary follows :mod:`scipy.interpolate`: degree ``k``, full knot vector ``t``,
control net ``c``. A periodic direction uses scipy's convention too: uniform knots that
run past the domain, and the last ``k`` control rows repeat the first ``k``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...errors import InputError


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


def degree_pair(degree):
    """``(ku, kv)`` from an int or a pair of ints; InputError otherwise."""
    pair = (degree, degree) if np.ndim(degree) == 0 else tuple(np.ravel(degree))
    if len(pair) != 2 or not all(isinstance(d, (int, np.integer)) and not isinstance(d, bool)
                                 for d in pair):
        raise InputError(f"degree must be an int or a pair of ints, got {degree!r}.")
    return int(pair[0]), int(pair[1])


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

    Cox-de Boor recursion over all parameters at once (The NURBS Book, eq. 2.5 and 2.9),
    one degree at a time on the window of active functions, so each level is a handful
    of array operations whatever the number of parameters.

    Returns
    -------
    span : (q,) int
        Knot span of each parameter; the non-zero functions are ``span-k .. span``.
    ders : (nderiv + 1, q, k + 1) float
        ``ders[d, :, j]`` is the d-th derivative of ``N_{span-k+j, k}``.
    """
    span, ders = _basis_rows(t, k, n, x, nderiv)
    return span, np.ascontiguousarray(ders.transpose(0, 2, 1))


def _basis_rows(t, k, n, x, nderiv=0):
    """:func:`basis_functions` with the function index first: ders (nderiv + 1, k + 1, q)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    q = x.shape[0]
    span = find_span(t, k, n, x)
    nd = min(nderiv, k)
    # Knots around each parameter: tk[m] = t[span - k + m], m = 0 .. 2k + 1 (rows of q).
    tk = np.take(t, span[None, :] + np.arange(-k, k + 2)[:, None], mode="clip")
    ders = np.zeros((nderiv + 1, k + 1, q))
    # levels[j]: degree-j values of N_{span-j .. span}, (j + 1, q); the last is written
    # straight into ders[0].
    levels = [np.ones((1, q))]
    # inv[j][r] = 1 / (t_{i+j} - t_i) for i = span - j + r (0 on an empty span).
    inv = [None]
    for j in range(1, k + 1):
        lo = tk[k - j:k + 1]              # t_i,     r = 0 .. j
        hi = tk[k:k + j + 1]              # t_{i+j}, r = 0 .. j
        w = hi - lo
        np.divide(1.0, w, out=w, where=w > 0)
        inv.append(w)
        # N_{i,j} = (x - t_i) / (t_{i+j} - t_i) N_{i,j-1}
        #         + (t_{i+j+1} - x) / (t_{i+j+1} - t_{i+1}) N_{i+1,j-1}
        g = w[1:] * levels[-1]
        cur = ders[0] if j == k else np.empty((j + 1, q))
        cur[0] = 0.0
        np.multiply(x - lo[1:], g, out=cur[1:])
        cur[:-1] += (hi[1:] - x) * g
        levels.append(cur)
    for d in range(1, nd + 1):
        # d-th derivative: raise the degree-(k-d) values d times with the derivative rule
        # N'_{i,p} = p (N_{i,p-1} / (t_{i+p} - t_i) - N_{i+1,p-1} / (t_{i+p+1} - t_{i+1})).
        cur = levels[k - d]
        for p in range(k - d + 1, k + 1):
            g = p * inv[p][1:] * cur
            nxt = ders[d] if p == k else np.empty((p + 1, q))
            nxt[0] = 0.0
            nxt[1:] = g
            nxt[:-1] -= g
            cur = nxt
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

    Attributes
    ----------
    control_points, knots, degree, periodic
        As given (``degree`` and ``periodic`` as pairs).
    fit_report : FitReport or None
        What :func:`~meshcad_vtk.core.fitting.fit.fit_surface` did and how well it met
        its tolerance (:class:`~meshcad_vtk.core.fitting.fit.FitReport`); None for a
        surface made directly.
    """

    #: Set by fit_surface (see Attributes).
    fit_report = None

    def __init__(self, control_points, knots, degree, *, periodic=(False, False)):
        c = np.asarray(control_points, dtype=float)
        if c.ndim != 3 or c.shape[2] != 3:
            raise InputError(f"control_points must have shape (nu, nv, 3), got {c.shape}.")
        if not np.all(np.isfinite(c)):
            raise InputError("control_points contain NaN or inf.")
        ku, kv = degree_pair(degree)
        nu, nv = c.shape[:2]
        if not isinstance(knots, (tuple, list)) or len(knots) != 2:
            raise InputError("knots must be a pair (tu, tv) of full knot vectors.")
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
        """Active control rows / columns and 1-D basis at (u, v), function index first:
        iu (ku + 1, q), iv (kv + 1, q), du (nderiv + 1, ku + 1, q), dv likewise."""
        (tu, tv), (ku, kv) = self.knots, self.degree
        nu, nv = self.shape
        su, du = _basis_rows(tu, ku, nu, self._fold(u, 0), nderiv)
        sv, dv = _basis_rows(tv, kv, nv, self._fold(v, 1), nderiv)
        iu = su[None, :] - ku + np.arange(ku + 1)[:, None]
        iv = sv[None, :] - kv + np.arange(kv + 1)[:, None]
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
        return self._combine(iu, iv, du, dv, order)

    def _combine(self, iu, iv, du, dv, order, transposed=True):
        """Surface point and derivatives from the 1-D basis of :meth:`_basis`: a list of
        (q, 3) arrays, or (3, q) ones with ``transposed=False``."""
        nv = self.shape[1]
        ku, kv = iu.shape[0] - 1, iv.shape[0] - 1
        # Gather the (ku+1)(kv+1) active control points of each parameter from the flat
        # net, coordinate-major: (3, ku + 1, kv + 1, q).
        flat = iu[:, None, :] * nv + iv[None, :, :]
        net = np.take(self.control_points.reshape(-1, 3).T, flat, axis=1, mode="clip")
        pairs = [(0, 0)] if order == 0 else [(0, 0), (1, 0), (0, 1)]
        if order >= 2:
            pairs += [(2, 0), (1, 1), (0, 2)]
        # Tensor product: contract v first (one partial sum per v-derivative), then u.
        part = {}
        for b in sorted({b for _, b in pairs}):
            acc = net[:, :, 0] * dv[b][0]
            for j in range(1, kv + 1):
                acc += net[:, :, j] * dv[b][j]
            part[b] = acc  # (3, ku + 1, q)
        out = []
        for a, b in pairs:
            acc = part[b][:, 0] * du[a][0]
            for i in range(1, ku + 1):
                acc += part[b][:, i] * du[a][i]
            out.append(acc.T if transposed else acc)
        return out

    def foot_points(self, points, u0, v0, iterations, *, first=None, tol=1e-11):
        """Warm-started Gauss-Newton point inversion that also hands back what the fit
        reuses at the foot points: ``(u, v, basis, [S, Su, Sv])``, ``basis`` the 1-D basis
        (values and first derivatives) of :meth:`_basis` at the foot points.

        ``first``: the basis at (u0, v0) when known (same knots, other control points),
        to skip its evaluation; ``tol``: converged once a step is below ``tol`` of the
        domain.
        """
        u = self._fold(np.asarray(u0, dtype=float).ravel(), 0)
        v = self._fold(np.asarray(v0, dtype=float).ravel(), 1)
        u, v, basis, ders = self._newton(points, u, v, iterations, order=1, first=first,
                                         tol=tol, keep=True)
        return u, v, basis, [d.T for d in ders]

    def basis_at(self, u, v):
        """What :meth:`foot_points` hands back, at given parameters: ``(u, v, basis,
        [S, Su, Sv])`` with the parameters folded into the domain, the 1-D basis of
        :meth:`_basis` (values and first derivatives) and (q, 3) derivatives."""
        u = self._fold(np.asarray(u, dtype=float).ravel(), 0)
        v = self._fold(np.asarray(v, dtype=float).ravel(), 1)
        basis = self._basis(u, v, 1)
        return u, v, basis, self._combine(*basis, 1)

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
        cols = (iu.T[:, :, None] * nv + iv.T[:, None, :]).reshape(len(u), -1)
        vals = (du[0].T[:, :, None] * dv[0].T[:, None, :]).reshape(len(u), -1)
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
        try:
            p = np.asarray(points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"points must be a (q, 3) array of numbers ({exc}).") from None
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"points must have shape (q, 3), got {p.shape}.")
        if not np.all(np.isfinite(p)):
            raise InputError(f"points contain {int((~np.isfinite(p)).any(1).sum())} rows with NaN or inf.")
        if len(p) == 0:
            return np.zeros(0), np.zeros(0), np.zeros((0, 3))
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

    def _newton(self, p, u, v, iterations, order=2, first=None, tol=1e-11, keep=False):
        """Minimise |S(u,v) - p|^2 from (u, v), clamped to the domain (wrapped if periodic).

        ``order=2`` takes Newton steps (falling back to Gauss-Newton where the Hessian is
        not positive definite); ``order=1`` takes Gauss-Newton steps, cheaper for warm
        starts. The line search is lagged: a trial point is judged by the next iteration's
        evaluation, and a step that raised the distance is halved from the last accepted
        point, so each iteration costs one evaluation. ``first``: the basis of
        :meth:`_basis` at (u, v) if known; ``tol``: a step below ``tol`` of the domain
        has converged. ``keep``: end every point on its last evaluated (accepted)
        parameters, a converged step left untaken, and return ``(u, v, basis, ders)``
        there too, so no evaluation follows (ders as (3, q) arrays).
        """
        (u0, u1), (v0, v1) = self.domain
        scale = max(u1 - u0, v1 - v0)
        n = len(p)
        pt = np.ascontiguousarray(np.asarray(p, dtype=float).T)  # (3, n): rows contiguous
        ua, va = u.copy(), v.copy()  # last accepted
        fa = np.full(n, np.inf)
        su_step = np.zeros(n)
        sv_step = np.zeros(n)
        active = np.ones(n, dtype=bool)
        every = np.arange(n)
        n_active = n
        dot = lambda a, b: a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        kept = owned = None
        for _ in range(iterations + 1):
            # While every point is active, whole arrays stand in for the index (no gathers).
            ia = every if n_active == n else np.flatnonzero(active)
            if not len(ia):
                break
            sel = slice(None) if n_active == n else ia
            if first is not None:
                # The basis at the start parameters is known: only the net is new.
                basis = first
                first = None
            else:
                basis = self._basis(u[sel], v[sel], order)
            ders = self._combine(*basis, order, transposed=False)
            r = ders[0] - pt[:, sel]
            f = dot(r, r)
            ok = f <= fa[sel]
            if ok.all():
                good, gsel = ia, sel
            else:
                # Rejected trials: halve the step from the accepted point.
                bad = ia[~ok]
                su_step[bad] *= 0.5
                sv_step[bad] *= 0.5
                u[bad] = self._fold(ua[bad] + su_step[bad], 0)
                v[bad] = self._fold(va[bad] + sv_step[bad], 1)
                tiny = np.maximum(np.abs(su_step[bad]), np.abs(sv_step[bad])) < 1e-12 * scale
                active[bad[tiny]] = False
                u[bad[tiny]], v[bad[tiny]] = ua[bad[tiny]], va[bad[tiny]]
                good = gsel = ia[ok]
                f = f[ok]
                r = r[:, ok]
                ders = [dd[:, ok] for dd in ders]
                if keep:
                    basis = [b[..., ok] for b in basis]
            # Accepted: new step from the derivatives there.
            ua[gsel], va[gsel], fa[gsel] = u[gsel], v[gsel], f
            if keep:
                if kept is None:
                    kept = [list(basis), list(ders[:3])]  # the first pass accepts all
                    owned = False
                else:
                    if not owned:
                        kept = [[b.copy() for b in kept[0]], [d.copy() for d in kept[1]]]
                        owned = True
                    for dst, src_ in zip(kept[0] + kept[1], list(basis) + list(ders[:3])):
                        dst[..., gsel] = src_
            su, sv = ders[1], ders[2]
            gu = dot(r, su)
            gv = dot(r, sv)
            huu = dot(su, su)
            huv = dot(su, sv)
            hvv = dot(sv, sv)
            if order >= 2:
                nuu = huu + dot(r, ders[3])
                nuv = huv + dot(r, ders[4])
                nvv = hvv + dot(r, ders[5])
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
            su_step[gsel], sv_step[gsel] = fac * du, fac * dv
            u[gsel] = self._fold(ua[gsel] + su_step[gsel], 0)
            v[gsel] = self._fold(va[gsel] + sv_step[gsel], 1)
            # Converged: the step is negligible; take it without another evaluation.
            done = good[step * fac < tol * scale]
            active[done] = False
            n_active = int(np.count_nonzero(active))
        if keep:
            return ua, va, tuple(kept[0]), kept[1]
        # Points still active end on their last accepted parameters.
        still = np.flatnonzero(active)
        u[still], v[still] = ua[still], va[still]
        return u, v

    def copy(self):
        return BSplineSurface(self.control_points.copy(), (self.knots[0].copy(), self.knots[1].copy()),
                              self.degree, periodic=self.periodic)
