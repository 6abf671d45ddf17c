"""Our B-splines as OpenCASCADE geometry (the only place, with step.py, that imports OCP).

Only the ``OCP`` API is used, so this also runs with ``cadquery-ocp-novtk`` inside
ParaView. Knot vectors go to OCCT as distinct knots with multiplicities (1-based arrays);
a periodic direction passes its distinct control rows and its domain knots, which OCCT's
periodic convention matches without a shift (checked by evaluation in tests/test_cad.py).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, KernelError

#: Knots closer than this (relative to the domain) are one knot with a multiplicity.
KNOT_MERGE = 1e-12


def ocp_classes():
    """The OCP classes the conversions use, by short name; a clear KernelError when OCP
    is missing."""
    try:
        from OCP.Geom import Geom_BSplineCurve, Geom_BSplineSurface
        from OCP.gp import gp_Pnt
        from OCP.TColgp import TColgp_Array1OfPnt, TColgp_Array2OfPnt
        from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise KernelError(
            "OpenCASCADE (OCP) is not installed: pip install 'meshcad-vtk[cad]' "
            f"(cadquery-ocp-novtk) ({exc}).") from exc
    return {"Geom_BSplineSurface": Geom_BSplineSurface, "Geom_BSplineCurve": Geom_BSplineCurve,
            "gp_Pnt": gp_Pnt, "Array1OfPnt": TColgp_Array1OfPnt, "Array2OfPnt": TColgp_Array2OfPnt,
            "Array1OfReal": TColStd_Array1OfReal, "Array1OfInteger": TColStd_Array1OfInteger}


def knots_and_multiplicities(t, k, n, periodic):
    """Distinct knots and multiplicities of a full knot vector, as OCCT wants them.

    Parameters
    ----------
    t : (n + k + 1,) float
    k, n : int
        Degree and control points (repeated periodic rows included).
    periodic : bool

    Returns
    -------
    knots : (r,) float
    mults : (r,) int
    """
    t = np.asarray(t, dtype=float)
    if periodic:
        # The domain's knots, each once: the periodic net has n - k distinct rows.
        t = t[k:n + 1]
    span = max(t[-1] - t[0], 1e-300)
    new = np.concatenate([[True], np.diff(t) > KNOT_MERGE * span])
    starts = np.flatnonzero(new)
    mults = np.diff(np.append(starts, len(t)))
    return t[starts], mults


def array1(values, cls):
    """A 1-based OCCT array of class ``cls`` holding ``values``."""
    a = cls(1, len(values))
    for i, v in enumerate(values):
        a.SetValue(i + 1, v)
    return a


def to_occ_surface(surface):
    """A ``Geom_BSplineSurface`` equal to a :class:`~meshcad_vtk.core.spline.bspline.BSplineSurface`.

    Raises
    ------
    KernelError
        When OCCT rejects the definition.
    """
    o = ocp_classes()
    (tu, tv), (ku, kv) = surface.knots, surface.degree
    pu, pv = surface.periodic
    c = surface.control_points
    if pu:
        c = c[: c.shape[0] - ku]
    if pv:
        c = c[:, : c.shape[1] - kv]
    nu, nv = surface.shape
    ku_knots, ku_mults = knots_and_multiplicities(tu, ku, nu, pu)
    kv_knots, kv_mults = knots_and_multiplicities(tv, kv, nv, pv)
    poles = o["Array2OfPnt"](1, c.shape[0], 1, c.shape[1])
    for i in range(c.shape[0]):  # the net is small (at most 64 x 64): a plain loop is fine
        for j in range(c.shape[1]):
            poles.SetValue(i + 1, j + 1, o["gp_Pnt"](*map(float, c[i, j])))
    try:
        g = o["Geom_BSplineSurface"](
            poles,
            array1(ku_knots.tolist(), o["Array1OfReal"]), array1(kv_knots.tolist(), o["Array1OfReal"]),
            array1([int(m) for m in ku_mults], o["Array1OfInteger"]),
            array1([int(m) for m in kv_mults], o["Array1OfInteger"]),
            ku, kv, bool(pu), bool(pv))
    except Exception as exc:  # OCCT raises Standard_ConstructionError
        raise KernelError(f"OCCT rejected the B-spline surface {surface!r}: {exc}") from exc
    return g


def to_occ_curve(curve):
    """A ``Geom_BSplineCurve`` equal to a :class:`~meshcad_vtk.core.spline.curves.BSplineCurve`."""
    o = ocp_classes()
    t, k = np.asarray(curve.knots, dtype=float), int(curve.degree)
    c = np.asarray(curve.control_points, dtype=float)
    periodic = bool(getattr(curve, "periodic", False))
    n = len(c)
    if c.ndim != 2 or c.shape[1] != 3:
        raise InputError(f"curve control points must have shape (n, 3), got {c.shape}.")
    knots, mults = knots_and_multiplicities(t, k, n, periodic)
    if periodic:
        c = c[: n - k]
    poles = o["Array1OfPnt"](1, len(c))
    for i, p in enumerate(c):
        poles.SetValue(i + 1, o["gp_Pnt"](*map(float, p)))
    try:
        return o["Geom_BSplineCurve"](poles, array1(knots.tolist(), o["Array1OfReal"]),
                                      array1([int(m) for m in mults], o["Array1OfInteger"]),
                                      k, periodic)
    except Exception as exc:
        raise KernelError(f"OCCT rejected the B-spline curve: {exc}") from exc


def evaluate_occ_surface(g, u, v):
    """Points of an OCCT surface at parameters: (q, 3). For tests and checks."""
    out = np.empty((len(u), 3))
    for i, (a, b) in enumerate(zip(u, v)):
        p = g.Value(float(a), float(b))
        out[i] = (p.X(), p.Y(), p.Z())
    return out
