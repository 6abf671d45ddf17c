"""Edge curves: centripetal interpolation with averaged knots, approximation, closed curves."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial import cKDTree

from meshcad_vtk.core.spline.curves import (
    DENSE_CHAIN,
    BSplineCurve,
    approximate_curve,
    averaged_knots,
    chord_parameters,
    fit_edge_curve,
    interpolate_curve,
)
from meshcad_vtk.errors import InputError, MeshcadWarning


def arc(n, angle=np.pi / 2, z=0.0):
    th = np.linspace(0.0, angle, n)
    return np.stack([np.cos(th), np.sin(th), z * th], 1)


def closed_chain(n, wobble=0.2):
    th = np.linspace(0.0, 2 * np.pi, n + 1)
    pts = np.stack([np.cos(th), 1.5 * np.sin(th), wobble * np.sin(3 * th)], 1)
    pts[-1] = pts[0]
    return pts


def test_chord_parameters_are_centripetal_and_end_at_one():
    rng = np.random.default_rng(11)
    pts = np.cumsum(rng.normal(size=(12, 3)), axis=0)
    u = chord_parameters(pts)
    assert u[0] == 0.0 and u[-1] == 1.0  # eq. 2 misprints u_n = 0
    steps = np.sqrt(np.linalg.norm(np.diff(pts, axis=0), axis=1))
    np.testing.assert_allclose(np.diff(u), steps / steps.sum(), rtol=1e-12)
    np.testing.assert_allclose(chord_parameters(pts, alpha=0.0), np.linspace(0, 1, 12), atol=1e-15)
    with pytest.raises(InputError, match="coincide"):
        chord_parameters(np.zeros((4, 3)))


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_averaged_knots_property(k):
    rng = np.random.default_rng(k)
    u = np.concatenate([[0.0], np.sort(rng.uniform(size=10)), [1.0]])
    t = averaged_knots(u, k)
    n = len(u) - 1
    assert len(t) == n + k + 2
    np.testing.assert_array_equal(t[: k + 1], 0.0)
    np.testing.assert_array_equal(t[-k - 1:], 1.0)
    for j in range(1, n - k + 1):  # eq. 4: t_{j+k} = mean(u_j .. u_{j+k-1})
        assert t[j + k] == pytest.approx(u[j:j + k].mean(), rel=1e-14, abs=1e-15)
    assert np.all(np.diff(t) >= 0)


def test_interpolation_passes_through_points():
    rng = np.random.default_rng(12)
    pts = np.cumsum(rng.normal(size=(15, 3)), axis=0)
    for k in (1, 2, 3, 5):
        c = interpolate_curve(pts, degree=k)
        assert c.degree == k and not c.periodic
        assert c.domain == (0.0, 1.0)
        np.testing.assert_allclose(c.evaluate(chord_parameters(pts)), pts, atol=1e-11)
        np.testing.assert_allclose(c.knots, averaged_knots(chord_parameters(pts), k), atol=0)


def test_short_chains_lower_the_degree():
    line = interpolate_curve([[0, 0, 0], [2, 1, 0]], degree=3)
    assert line.degree == 1
    np.testing.assert_allclose(line.evaluate([0.25]), [[0.5, 0.25, 0]], atol=1e-15)
    three = interpolate_curve(arc(3), degree=3)
    assert three.degree == 2
    np.testing.assert_allclose(three.evaluate(chord_parameters(arc(3))), arc(3), atol=1e-14)


def test_interpolation_converges_on_a_circle_at_fourth_order():
    hs, errs = [], []
    t = np.linspace(0, 1, 2001)
    for n in (5, 9, 17, 33, 65):
        c = interpolate_curve(arc(n, angle=np.pi))
        errs.append(np.abs(np.linalg.norm(c.evaluate(t), axis=1) - 1).max())
        hs.append(np.pi / (n - 1))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert slope > 3.5, slope  # cubic interpolation: h^4
    assert errs[-1] < 1e-6


def test_derivative_matches_finite_differences():
    c = interpolate_curve(arc(9, z=0.3))
    u = np.linspace(0.1, 0.9, 7)
    h = 1e-6
    fd = (c.evaluate(u + h) - c.evaluate(u - h)) / (2 * h)
    np.testing.assert_allclose(c.derivative(u), fd, atol=1e-6)
    np.testing.assert_array_equal(c.derivative(u, order=4), 0.0)
    with pytest.raises(InputError, match="domain"):
        c.evaluate([1.5])


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_closed_chain_gives_a_periodic_curve_smooth_at_the_seam(k):
    pts = closed_chain(14)
    c = interpolate_curve(pts, degree=k)
    assert c.periodic and c.degree == k
    u = chord_parameters(pts)
    np.testing.assert_allclose(c.evaluate(u), pts, atol=1e-12)
    lo, hi = c.domain
    assert hi - lo == pytest.approx(1.0, abs=1e-14)
    # C^(k-1) across the seam: derivatives at both ends of the period agree.
    for order in range(k):
        a, b = c.derivative([lo], order), c.derivative([hi], order)
        np.testing.assert_allclose(a, b, atol=1e-9 * max(1.0, np.abs(a).max()))
    # The last k control points repeat the first k (scipy's periodic layout).
    np.testing.assert_array_equal(c.control_points[-k:], c.control_points[:k])
    # Close to the underlying smooth closed curve between the nodes (measured 7e-3..1.2e-2
    # for 14 nodes, chord 0.4..0.7).
    dense = closed_chain(100000)
    mid = c.evaluate(0.5 * (u[1:] + u[:-1]))
    assert cKDTree(dense).query(mid)[0].max() < 0.02


def test_approximation_meets_tolerance_with_few_control_points():
    rng = np.random.default_rng(13)
    pts = arc(500, angle=np.pi, z=0.1) + 1e-4 * rng.normal(size=(500, 3))
    for tol in (2e-3, 5e-4):
        c = approximate_curve(pts, tolerance=tol)
        dev = np.linalg.norm(c.evaluate(chord_parameters(pts)) - pts, axis=1).max()
        assert dev <= tol
        assert len(c.control_points) < 30
        np.testing.assert_allclose(c.evaluate([0.0, 1.0]), pts[[0, -1]], atol=1e-14)  # ends kept
    # Closed chain approximation is periodic and meets the tolerance.
    closed = closed_chain(400)
    c = approximate_curve(closed, tolerance=1e-5)
    assert c.periodic
    dev = np.linalg.norm(c.evaluate(chord_parameters(closed)) - closed, axis=1).max()
    assert dev <= 1e-5 and len(c.control_points) < 100


def test_approximation_warns_when_max_ctrl_is_too_small():
    pts = arc(200, angle=2.0)
    with pytest.warns(MeshcadWarning, match="tolerance"):
        c = approximate_curve(pts, tolerance=1e-12, max_ctrl=6)
    assert len(c.control_points) == 6


def test_fit_edge_curve_switches_on_density():
    short = arc(DENSE_CHAIN)
    c = fit_edge_curve(short)
    np.testing.assert_allclose(c.evaluate(chord_parameters(short)), short, atol=1e-12)
    assert len(c.control_points) == DENSE_CHAIN  # interpolation
    dense = arc(1000, angle=np.pi)
    c = fit_edge_curve(dense)
    assert len(c.control_points) < 50  # approximation
    length = np.pi
    dev = np.linalg.norm(c.evaluate(chord_parameters(dense)) - dense, axis=1).max()
    assert dev <= 1e-4 * length
    c = fit_edge_curve(closed_chain(300), tolerance=1e-4)
    assert c.periodic


def test_repeated_points_are_dropped_with_a_warning():
    pts = arc(6)
    pts = np.insert(pts, 3, pts[3], axis=0)
    with pytest.warns(MeshcadWarning, match="repeated"):
        c = interpolate_curve(pts)
    assert len(c.control_points) == 6


def test_validation():
    with pytest.raises(InputError, match="at least 2"):
        interpolate_curve([[0, 0, 0]])
    with pytest.raises(InputError, match="degree"):
        interpolate_curve(arc(5), degree=0)
    with pytest.raises(InputError, match="closed"):
        interpolate_curve(arc(5), closed=True)
    with pytest.raises(InputError, match="tolerance"):
        approximate_curve(arc(50), tolerance=0)
    with pytest.raises(InputError, match="knots"):
        BSplineCurve(3, np.zeros(5), np.zeros((4, 3)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        interpolate_curve(arc(5))  # no warning on a clean chain
