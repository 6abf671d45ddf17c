"""Morphing a CAD model's own geometry by an FE displacement field (issue 11): the
numerical half. A deformed face is ``S'(u, v) = S(u, v) + u(S(u, v))`` on the face's own
(u, v) domain, so its trimming pcurves stay valid; an edge is ``C'(t) = C(t) + u(C(t))``
on its own parameter range. Both are fitted here as B-splines over a grid of samples in
those parameters, by linear least squares (no parametrization search: the parameters are
the CAD's).

On a tensor grid the least-squares problem separates: with ``Bu`` (samples x controls in
u) and ``Bv``, the net is ``C = pinv(Bu) Q pinv(Bv)^T`` for the sampled points Q, exact
least squares at the cost of two small pseudo-inverses.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .spline.bspline import BSplineSurface
from .spline.curves import BSplineCurve
from .spline.lsq import basis_1d

#: Controls per direction at most (as fit_surface's cap).
MAX_CONTROLS = 64
#: Net growth factor per round while the tolerance is not met.
GROWTH = 1.5


def _design(n, k, periodic, x, lo, hi):
    """Dense (q, n) basis at parameters ``x`` in [lo, hi], and the knots on [lo, hi]."""
    t, cols, vals = basis_1d(n, k, periodic, (np.asarray(x, float) - lo) / (hi - lo))
    b = np.zeros((len(x), n))
    np.add.at(b, (np.repeat(np.arange(len(x)), k + 1), cols.ravel()), vals.ravel())
    return b, lo + (hi - lo) * t


def _sizes(k, samples):
    """Control counts to try, smallest first: from the least the degree allows to what
    the samples can determine (half of them, so that the fit stays a smoothing one)."""
    lo = k + 1
    hi = max(lo, min(MAX_CONTROLS, samples // 2))
    out, n = [], lo
    while n < hi:
        out.append(n)
        n = max(n + 1, int(np.ceil(n * GROWTH)))
    out.append(hi)
    return out


#: Thin-plate weight on the net, relative to the data term's scale: enough to make the
#: controls no sample reaches (over a hole in the face's (u, v) box) follow their
#: neighbours, too little to move the fit where there is data.
FILL = 1e-6


def fit_grid_surface(u, v, points, *, domain, tolerance, degree=3, periodic=(False, False),
                     inside=None):
    """A B-spline surface on ``domain`` = (u0, u1, v0, v1) through ``points`` (nu, nv, 3)
    sampled at the parameters ``u`` (nu,) x ``v`` (nv,), with the smallest net (grown in
    both directions by :data:`GROWTH`) whose max deviation at the samples is within
    ``tolerance``.

    ``inside`` (nu, nv) bool: the samples on the trimmed face. Only they are fitted (those
    outside, over a hole or beyond the trim, carry a displacement the mesh does not
    define); the net there follows a light thin-plate term (:data:`FILL`). Without it
    every sample counts and the fit separates (``C = pinv(Bu) Q pinv(Bv)^T``).

    Returns
    -------
    surface : BSplineSurface
    deviation : float
        Max distance from the (inside) samples to the surface.
    """
    from .spline.lsq import smoothing_matrix

    q = np.asarray(points, float)
    if q.ndim != 3 or q.shape[:2] != (len(u), len(v)) or q.shape[2] != 3:
        raise InputError(f"points must be (len(u), len(v), 3), got {q.shape}.")
    mask = None if inside is None or np.all(inside) else np.asarray(inside, bool)
    if mask is not None and not mask.any():
        raise InputError("no sample lies on the face.")
    u0, u1, v0, v1 = domain
    ku = kv = int(degree)
    su, sv = _sizes(ku, len(u)), _sizes(kv, len(v))
    best = None
    for r in range(max(len(su), len(sv))):
        nu, nv = su[min(r, len(su) - 1)], sv[min(r, len(sv) - 1)]
        bu, tu = _design(nu, ku, periodic[0], u, u0, u1)
        bv, tv = _design(nv, kv, periodic[1], v, v0, v1)
        if mask is None:
            pu, pv = np.linalg.pinv(bu), np.linalg.pinv(bv)
            c = np.einsum("ia,abd,jb->ijd", pu, q, pv)
        else:
            a = np.kron(bu, bv)[mask.ravel()]  # rows: the inside samples, (i, j) order
            lhs = a.T @ a
            lap = smoothing_matrix((nu, nv), *periodic)
            lhs = lhs + FILL * np.trace(lhs) / lhs.shape[0] * (lap.T @ lap).toarray()
            c = np.linalg.solve(lhs, a.T @ q.reshape(-1, 3)[mask.ravel()]).reshape(nu, nv, 3)
        fit = np.einsum("ai,ijd,bj->abd", bu, c, bv)
        err = np.linalg.norm(fit - q, axis=2)
        dev = float((err if mask is None else err[mask]).max())
        best = (c, tu, tv, dev)
        if dev <= tolerance:
            break
    c, tu, tv, dev = best
    if periodic[0]:
        c = np.concatenate([c, c[:ku]], axis=0)
    if periodic[1]:
        c = np.concatenate([c, c[:, :kv]], axis=1)
    return BSplineSurface(c, (tu, tv), (ku, kv), periodic=tuple(periodic)), dev


def fit_param_curve(t, points, *, domain, tolerance, degree=3, periodic=False):
    """A B-spline curve on ``domain`` = (t0, t1) through ``points`` (n, 3) at the
    parameters ``t``, with the smallest net within ``tolerance`` at the samples.

    Returns
    -------
    curve : BSplineCurve
    deviation : float
    """
    q = np.asarray(points, float)
    t0, t1 = domain
    k = int(degree)
    best = None
    for n in _sizes(k, len(t)):
        b, knots = _design(n, k, periodic, t, t0, t1)
        c = np.linalg.lstsq(b, q, rcond=None)[0]
        dev = float(np.linalg.norm(b @ c - q, axis=1).max())
        best = (c, knots, dev)
        if dev <= tolerance:
            break
    c, knots, dev = best
    if periodic:
        c = np.concatenate([c, c[:k]], axis=0)
    return BSplineCurve(k, knots, c, periodic=periodic), dev


def rigid_motion(x, y):
    """The rigid motion (R, d) that best maps points ``x`` onto ``y`` (Kabsch), and the
    largest residual: how far the displacement ``y - x`` is from a rigid one."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    cx, cy = x.mean(axis=0), y.mean(axis=0)
    h = (x - cx).T @ (y - cy)
    uu, _, vt = np.linalg.svd(h)
    sign = np.sign(np.linalg.det(vt.T @ uu.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, sign]) @ uu.T
    d = cy - r @ cx
    residual = float(np.linalg.norm(x @ r.T + d - y, axis=1).max()) if len(x) else 0.0
    return r, d, residual
