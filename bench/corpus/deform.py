"""The analytic deformation phi of a corpus case, exactly reproducible from ``case.json``.

phi(x) = c + R (x + u_nr(x) - c) + t: a smooth non-rigid displacement u_nr (a sum of
components, each in its own orthonormal frame), then a rigid motion (rotation R about the
centre c, translation t). The components:

``bend``    Euler-Bernoulli beam along the frame's first axis: s = xi_1 / L, w = A s^2,
            u = (-xi_3 w', 0, w) (plane sections rotate with the deflection).
``twist``   sections rotate about the first axis by B s.
``bulge``   a sine bump C sin(pi s_1) sin(pi s_2) along the third axis over the part's
            extent in the frame (s_k = xi_k / L_k from the low corner).
``fourier`` a few smooth random modes sum_m a_m sin(k_m . x + p_m), wavelengths of the
            part's size.

Every coefficient is stored in the case's ``deformation`` block, so :func:`displacement`
rebuilds phi from case.json alone. :func:`draw` scales the non-rigid part so that its
gradient stays below :data:`MAX_GRADIENT` at the part's points (phi is then invertible:
the singular values of I + grad u_nr are at least 1 - MAX_GRADIENT) and the whole
displacement reaches the drawn largest value.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_GRADIENT", "displacement", "phi", "inverse", "gradient_norm", "draw"]

#: Bound on the spectral norm of grad u_nr at the part's points.
MAX_GRADIENT = 0.3
#: Largest displacement, as a fraction of the bounding-box diagonal: log-uniform range.
FRACTION_RANGE = (1e-3, 1e-1)


def _rotation(rotvec):
    """Rotation matrix of a rotation vector (Rodrigues). (3, 3)."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(rotvec))
    if angle == 0.0:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def _local(points, comp):
    """Points in a component's frame: xi = F (x - origin), (n, 3)."""
    return (points - np.asarray(comp["origin"])) @ np.asarray(comp["frame"]).T


def _component(points, comp):
    """Displacement of one non-rigid component at (n, 3) points, global axes."""
    kind = comp["kind"]
    if kind == "fourier":
        k = np.asarray(comp["wavevectors"])  # (m, 3)
        arg = points @ k.T + np.asarray(comp["phases"])  # (n, m)
        return np.sin(arg) @ np.asarray(comp["amplitudes"])  # (n, 3)
    xi = _local(points, comp)
    if kind == "bend":
        s = xi[:, 0] / comp["length"]
        w = comp["amp"] * s ** 2
        wp = 2.0 * comp["amp"] * s / comp["length"]
        loc = np.column_stack([-xi[:, 2] * wp, np.zeros(len(xi)), w])
    elif kind == "twist":
        t = comp["angle"] * xi[:, 0] / comp["length"]
        c1, st = np.cos(t) - 1.0, np.sin(t)
        loc = np.column_stack([np.zeros(len(xi)), c1 * xi[:, 1] - st * xi[:, 2],
                               st * xi[:, 1] + c1 * xi[:, 2]])
    elif kind == "bulge":
        s1 = xi[:, 0] / comp["extent"][0]
        s2 = xi[:, 1] / comp["extent"][1]
        b = comp["amp"] * np.sin(np.pi * s1) * np.sin(np.pi * s2)
        loc = np.column_stack([np.zeros(len(xi)), np.zeros(len(xi)), b])
    else:
        raise ValueError(f"unknown deformation component {kind!r}")
    return loc @ np.asarray(comp["frame"])  # back to global axes (F is orthonormal)


def nonrigid(points, deformation):
    """u_nr at (n, 3) points: the sum of the non-rigid components. (n, 3) float."""
    points = np.asarray(points, dtype=float)
    u = np.zeros_like(points)
    for comp in deformation.get("components", []):
        u += _component(points, comp)
    return u


def displacement(points, deformation):
    """The exact displacement U = phi(x) - x of a case.

    Parameters
    ----------
    points : (n, 3) float
        Undeformed points (mm).
    deformation : dict
        The case's ``deformation`` block (``case.json["deformation"]``), or the whole
        case dict (its ``deformation`` key is used).

    Returns
    -------
    (n, 3) float
        Written in displacement form, so a zero deformation gives exact zeros.
    """
    deformation = deformation.get("deformation", deformation)
    points = np.asarray(points, dtype=float)
    u = nonrigid(points, deformation)
    rigid = deformation.get("rigid")
    if not rigid:
        return u
    rot = _rotation(rigid["rotvec"])
    c = np.asarray(rigid["center"])
    # R (x + u - c) + c + t - x = (R - I)(x - c) + R u + t
    return (points - c) @ (rot - np.eye(3)).T + u @ rot.T + np.asarray(rigid["translation"])


def phi(points, deformation):
    """phi(x) = x + U(x), (n, 3)."""
    points = np.asarray(points, dtype=float)
    return points + displacement(points, deformation)


def inverse(points, deformation, *, iterations=200, tol=1e-12):
    """phi^-1 of deformed points, by fixed-point iteration on x = z - u_nr(x).

    With y = c + R (x + u_nr(x) - c) + t, z = R^T (y - c - t) + c = x + u_nr(x); the map
    x -> z - u_nr(x) contracts (|grad u_nr| < 1), so the iteration converges.

    Returns
    -------
    (n, 3) float
    """
    deformation = deformation.get("deformation", deformation)
    y = np.asarray(points, dtype=float)
    rigid = deformation.get("rigid")
    if rigid:
        rot = _rotation(rigid["rotvec"])
        c = np.asarray(rigid["center"])
        z = (y - c - np.asarray(rigid["translation"])) @ rot + c
    else:
        z = y.copy()
    x = z.copy()
    scale = 1.0 + np.abs(z).max()
    for _ in range(iterations):
        nxt = z - nonrigid(x, deformation)
        step = np.abs(nxt - x).max()
        x = nxt
        if step <= tol * scale:
            break
    return x


def gradient_norm(points, deformation, *, step):
    """Spectral norm of grad u_nr at each point, by central differences. (n,) float."""
    points = np.asarray(points, dtype=float)
    jac = np.empty((len(points), 3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        jac[:, :, j] = (nonrigid(points + e, deformation)
                        - nonrigid(points - e, deformation)) / (2 * step)
    return np.linalg.norm(jac, ord=2, axis=(1, 2))


def _frame(rng, axis=None):
    """A random orthonormal frame (rows), with its first row ``axis`` when given."""
    a = rng.normal(size=3) if axis is None else np.asarray(axis, dtype=float)
    a /= np.linalg.norm(a)
    b = np.cross(a, rng.normal(size=3))
    b /= np.linalg.norm(b)
    return np.array([a, b, np.cross(a, b)])


def _draw_components(rng, points, kinds):
    """Non-rigid components of unit-ish amplitude (rescaled later by :func:`draw`)."""
    lo, hi = points.min(0), points.max(0)
    centre = 0.5 * (lo + hi)
    diag = float(np.linalg.norm(hi - lo))
    # Beams along the part's longest axis mostly: that is how parts bend.
    longest = np.eye(3)[int(np.argmax(hi - lo))]
    comps = []
    for kind in kinds:
        axis = longest if rng.random() < 0.6 else None
        frame = _frame(rng, axis)
        xi = (points - centre) @ frame.T
        xlo, xhi = xi.min(0), xi.max(0)
        origin = centre + frame.T @ np.array([xlo[0], 0.0, 0.0])
        length = max(float(xhi[0] - xlo[0]), 1e-3 * diag)
        if kind == "bend":
            comps.append(dict(kind="bend", frame=frame.tolist(), origin=origin.tolist(),
                              length=length, amp=diag * float(rng.choice([-1, 1]))))
        elif kind == "twist":
            comps.append(dict(kind="twist", frame=frame.tolist(), origin=origin.tolist(),
                              length=length, angle=float(rng.choice([-1, 1]))))
        elif kind == "bulge":
            corner = centre + frame.T @ np.array([xlo[0], xlo[1], 0.0])
            ext = np.maximum(xhi[:2] - xlo[:2], 1e-3 * diag)
            comps.append(dict(kind="bulge", frame=frame.tolist(), origin=corner.tolist(),
                              extent=ext.tolist(), amp=diag * float(rng.choice([-1, 1]))))
        elif kind == "fourier":
            m = int(rng.integers(2, 5))
            dirs = rng.normal(size=(m, 3))
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            wavelength = diag * rng.uniform(0.7, 2.0, size=m)
            comps.append(dict(kind="fourier",
                              wavevectors=(dirs * (2 * np.pi / wavelength)[:, None]).tolist(),
                              phases=rng.uniform(0, 2 * np.pi, size=m).tolist(),
                              amplitudes=(diag * rng.normal(size=(m, 3)) / np.sqrt(m)).tolist()))
    return comps


def _scaled(comps, factor):
    """The components with every amplitude multiplied by ``factor`` (JSON lists)."""
    out = []
    for c in comps:
        c = dict(c)
        for key in ("amp", "angle"):
            if key in c:
                c[key] = c[key] * factor
        if "amplitudes" in c:
            c["amplitudes"] = (np.asarray(c["amplitudes"]) * factor).tolist()
        out.append(c)
    return out


def _fit_factor(fn, target, hi=1.0):
    """Largest factor s in [0, hi] with fn(s) <= target, fn increasing (bisection)."""
    lo = 0.0
    while fn(hi) < target and hi < 1e6:
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fn(mid) <= target else (lo, mid)
    return lo


def draw(rng, points, *, fraction=None, kinds=None, rigid=None):
    """Draw a random deformation for a part and calibrate it on its points.

    Parameters
    ----------
    rng : numpy.random.Generator
    points : (n, 3) float
        The part's points (its FE nodes): the largest displacement and the gradient bound
        hold over them.
    fraction : float, optional
        Largest |U| over ``points`` as a fraction of their bounding-box diagonal; default
        log-uniform in :data:`FRACTION_RANGE`. 0 gives the identity.
    kinds : list of str, optional
        Non-rigid components (``bend``, ``twist``, ``bulge``, ``fourier``); default a
        random non-empty mix.
    rigid : bool, optional
        Add a rigid motion; default random (half the cases).

    Returns
    -------
    dict
        The ``deformation`` block of case.json: ``components``, ``rigid`` (or None),
        ``max_displacement`` (mm, over ``points``), ``fraction``, ``max_gradient``.
    """
    points = np.asarray(points, dtype=float)
    diag = float(np.linalg.norm(points.max(0) - points.min(0)))
    if fraction is None:
        fraction = float(np.exp(rng.uniform(*np.log(FRACTION_RANGE))))
    if kinds is None:
        pool = ["bend", "twist", "bulge", "fourier"]
        kinds = [k for k in pool if rng.random() < 0.5] or [str(rng.choice(pool))]
    if rigid is None:
        rigid = bool(rng.random() < 0.5)
    if fraction == 0.0:
        return dict(components=[], rigid=None, max_displacement=0.0, fraction=0.0,
                    max_gradient=0.0)
    target = fraction * diag
    step = 1e-5 * diag
    # Gradient checks on at most 4000 of the points: enough to bound a smooth field.
    probe = points[np.linspace(0, len(points) - 1, min(len(points), 4000)).astype(int)]
    unit = _draw_components(rng, points, kinds)
    # The non-rigid share of the largest displacement (all of it without a rigid part).
    share = float(rng.uniform(0.3, 1.0)) if rigid else 1.0

    def umax(c, pts=points):
        return float(np.linalg.norm(nonrigid(pts, dict(components=c)), axis=1).max())

    s = _fit_factor(lambda f: umax(_scaled(unit, f)), share * target, hi=share * fraction)
    comps = _scaled(unit, s)
    # Bound the gradient: shrink the non-rigid part until it holds (twist is not linear in
    # its angle, hence a loop).
    for _ in range(20):
        g = float(gradient_norm(probe, dict(components=comps), step=step).max())
        if g < MAX_GRADIENT:
            break
        comps = _scaled(comps, 0.95 * MAX_GRADIENT / g)
    out = dict(components=comps, rigid=None)
    if rigid:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        move = rng.normal(size=3)
        move /= np.linalg.norm(move)
        mix = float(rng.uniform(0.2, 0.8))  # rotation against translation
        centre = 0.5 * (points.min(0) + points.max(0))

        def rigid_of(f):
            return dict(rotvec=(axis * f * mix / max(diag, 1e-12) * 2).tolist(),
                        center=centre.tolist(), translation=(move * f * (1 - mix)).tolist())

        def total(f):
            return float(np.linalg.norm(displacement(points, dict(components=comps,
                                                                  rigid=rigid_of(f))),
                                        axis=1).max())
        out["rigid"] = rigid_of(_fit_factor(total, target, hi=target))
    u = displacement(points, out)
    out["max_displacement"] = float(np.linalg.norm(u, axis=1).max())
    out["fraction"] = out["max_displacement"] / diag
    out["max_gradient"] = float(gradient_norm(probe, out, step=step).max()) if comps else 0.0
    return out
