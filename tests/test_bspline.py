"""BSplineSurface: basis invariants, agreement with scipy, derivatives, point inversion."""

import numpy as np
import pytest
from scipy.interpolate import BSpline

from meshcad_vtk.core.spline.bspline import (
    BSplineSurface, basis_functions, check_knots, clamped_knots, periodic_knots,
)
from meshcad_vtk.errors import InputError


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def wavy_surface(nu=8, nv=6, k=3, periodic_u=False, rng=None):
    rng = rng or np.random.default_rng(0)
    if periodic_u:
        tu = periodic_knots(nu, k)
        ang = np.linspace(0, 2 * np.pi, nu, endpoint=False)
        h = np.linspace(0, 1, nv)
        c = np.stack([np.cos(ang)[:, None] * np.ones(nv), np.sin(ang)[:, None] * np.ones(nv),
                      np.ones(nu)[:, None] * h], 2)
        c = c + 0.02 * rng.standard_normal(c.shape)
        c = np.concatenate([c, c[:k]], 0)
    else:
        tu = clamped_knots(nu, k)
        x, y = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
        c = np.stack([x, y, 0.2 * np.sin(3 * x) * np.cos(2 * y)], 2)
    return BSplineSurface(c, (tu, clamped_knots(nv, k)), k, periodic=(periodic_u, False))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_basis_matches_scipy_and_partition_of_unity(k, rng):
    n = 9
    t = np.sort(np.concatenate([np.zeros(k + 1), rng.random(n - k - 1), np.ones(k + 1)]))
    x = np.concatenate([rng.random(200), [0.0, 1.0]])
    span, ders = basis_functions(t, k, n, x, nderiv=2)
    np.testing.assert_allclose(ders[0].sum(1), 1.0, atol=1e-13)
    c = rng.standard_normal(n)
    cols = span[:, None] - k + np.arange(k + 1)
    for d in range(min(k, 2) + 1):
        ref = BSpline(t, c, k).derivative(d)(x) if d else BSpline(t, c, k)(x)
        np.testing.assert_allclose(np.einsum("qj,qj->q", ders[d], c[cols]), ref,
                                   atol=1e-10 * (1 + np.abs(ref).max()))


def test_surface_matches_tensor_product_of_scipy_splines(rng):
    s = wavy_surface()
    (tu, tv), (ku, kv) = s.knots, s.degree
    u, v = rng.random(50), rng.random(50)
    ref = np.zeros((50, 3))
    bu = BSpline.design_matrix(u, tu, ku).toarray()
    bv = BSpline.design_matrix(v, tv, kv).toarray()
    ref = np.einsum("qi,qj,ijc->qc", bu, bv, s.control_points)
    np.testing.assert_allclose(s.evaluate(u, v), ref, atol=1e-13)
    a = s.design_matrix(u, v)
    np.testing.assert_allclose(a @ s.control_points.reshape(-1, 3), ref, atol=1e-13)


def test_derivatives_agree_with_finite_differences(rng):
    s = wavy_surface()
    u, v = 0.1 + 0.8 * rng.random(30), 0.1 + 0.8 * rng.random(30)
    S, Su, Sv, Suu, Suv, Svv = s.derivatives(u, v, order=2)
    h = 1e-6
    np.testing.assert_allclose(Su, (s.evaluate(u + h, v) - s.evaluate(u - h, v)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(Sv, (s.evaluate(u, v + h) - s.evaluate(u, v - h)) / (2 * h), atol=1e-6)
    fd = (s.derivatives(u + h, v, order=1)[2] - s.derivatives(u - h, v, order=1)[2]) / (2 * h)
    np.testing.assert_allclose(Suv, fd, atol=1e-5)


def test_periodic_surface_is_continuous_across_the_seam():
    s = wavy_surface(periodic_u=True)
    v = np.linspace(0, 1, 7)
    for order in range(3):
        a = s.derivatives(np.full(7, 1e-12), v, order=2)
        b = s.derivatives(np.full(7, 1 - 1e-12), v, order=2)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, atol=1e-6)
    # Parameters outside the domain wrap.
    np.testing.assert_allclose(s.evaluate([1.25], [0.5]), s.evaluate([0.25], [0.5]), atol=1e-14)


def test_periodic_net_must_repeat_its_first_rows():
    s = wavy_surface(periodic_u=True)
    c = s.control_points.copy()
    c[-1] += 1.0
    with pytest.raises(InputError, match="repeat"):
        BSplineSurface(c, s.knots, s.degree, periodic=(True, False))


@pytest.mark.parametrize("periodic", [False, True])
def test_project_finds_foot_points(periodic, rng):
    s = wavy_surface(periodic_u=periodic)
    u, v = rng.random(400), 0.05 + 0.9 * rng.random(400)
    on = s.evaluate(u, v)
    off = on + 0.01 * s.normals(u, v)
    pu, pv, closest = s.project(off)
    # The foot point of an offset along the normal is the original point.
    np.testing.assert_allclose(closest, on, atol=1e-7)
    # And the residual is orthogonal to the tangent plane.
    _, su, sv = s.derivatives(pu, pv, order=1)
    r = off - closest
    assert np.abs(np.einsum("qc,qc->q", r, su)).max() < 1e-8
    assert np.abs(np.einsum("qc,qc->q", r, sv)).max() < 1e-8


def test_project_clamps_to_the_domain():
    s = wavy_surface()
    far = np.array([[-1.0, 0.5, 0.0], [2.0, 2.0, 0.0]])
    u, v, closest = s.project(far)
    (u0, u1), (v0, v1) = s.domain
    assert np.all((u >= u0) & (u <= u1) & (v >= v0) & (v <= v1))
    assert u[0] == pytest.approx(u0) and u[1] == pytest.approx(u1) and v[1] == pytest.approx(v1)


def test_knot_validation_messages():
    with pytest.raises(InputError, match="non-decreasing"):
        check_knots([0, 0, 0, 0, 1, 0.5, 1, 1, 1], 3, 5)
    with pytest.raises(InputError, match="n \\+ k \\+ 1"):
        check_knots([0, 0, 1, 1], 3, 5)
    with pytest.raises(InputError, match="shape"):
        BSplineSurface(np.zeros((4, 4)), (clamped_knots(4, 3), clamped_knots(4, 3)), 3)
