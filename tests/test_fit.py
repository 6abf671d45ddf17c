"""fit_surface and the base parametrizations: accuracy against exact surfaces, the
150-degree cylinder patch, closed faces, scale invariance, convergence, fallbacks."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from meshcad_vtk import fit_surface
from meshcad_vtk.core.fitting.param import distortion, parametrize
from meshcad_vtk.errors import InputError


def wave(s, t):
    return np.column_stack([s, t, 0.3 * np.sin(2 * s) * np.cos(3 * t)])


def cylinder(s, t, span_deg=150.0, radius=1.0):
    th = np.radians(-span_deg / 2 + span_deg * s)
    return np.column_stack([radius * np.sin(th), radius * np.cos(th), t])


def exact_samples(fn, n=90, **kw):
    g = np.linspace(0.03, 0.97, n)
    s, t = np.meshgrid(g, g)
    return fn(s.ravel(), t.ravel(), **kw)


def dev(surface, pts):
    _, _, c = surface.project(pts)
    return np.linalg.norm(c - pts, axis=1)


def grid_mesh(fn, n, jitter=0.0, seed=0, **kw):
    """A triangulated patch of an exact surface over [0, 1]^2 in its own parameters."""
    g = np.linspace(0, 1, n)
    s, t = np.meshgrid(g, g)
    st = np.column_stack([s.ravel(), t.ravel()])
    if jitter:
        inner = (st > 0).all(1) & (st < 1).all(1)
        st[inner] += jitter / n * np.random.default_rng(seed).uniform(-1, 1, (inner.sum(), 2))
    tri = Delaunay(st).simplices
    return fn(st[:, 0], st[:, 1], **kw), tri


@pytest.mark.parametrize("name,fn", [("wave", wave), ("cylinder", cylinder)])
def test_default_fit_meets_tolerance_between_the_points(name, fn):
    rng = np.random.default_rng(7)
    st = rng.random((2000, 2))
    pts = fn(st[:, 0], st[:, 1])
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    s = fit_surface(pts)
    rep = s.fit_report
    assert rep.tolerance == pytest.approx(1e-4 * diag)
    assert rep.tolerance_met and rep.status == "ok"
    # Dense exact samples inside the patch: between the data points, not only at them.
    assert dev(s, exact_samples(fn)).max() <= 1e-4 * diag
    assert rep.base == ("cylinder" if name == "cylinder" else "plane")


def test_150_degree_cylinder_from_a_mesh():
    pts, tri = grid_mesh(cylinder, 25, jitter=0.3)
    s = fit_surface(pts, triangles=tri)
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    rep = s.fit_report
    assert rep.base in ("cylinder", "harmonic")
    assert dev(s, exact_samples(cylinder)).max() <= 2e-4 * diag


def test_closed_tube_is_periodic_and_one_surface():
    n_a, n_h = 48, 12
    a = np.linspace(0, 2 * np.pi, n_a, endpoint=False)
    h = np.linspace(0, 2.0, n_h)
    aa, hh = np.meshgrid(a, h, indexing="ij")
    pts = np.column_stack([np.cos(aa.ravel()), np.sin(aa.ravel()), hh.ravel()])
    idx = np.arange(n_a * n_h).reshape(n_a, n_h)
    i0, i1 = idx, np.roll(idx, -1, axis=0)
    tri = np.concatenate([
        np.stack([i0[:, :-1], i1[:, :-1], i1[:, 1:]], -1).reshape(-1, 3),
        np.stack([i0[:, :-1], i1[:, 1:], i0[:, 1:]], -1).reshape(-1, 3)])
    s = fit_surface(pts, triangles=tri)
    assert s.periodic[0] and s.fit_report.base == "cylinder"
    # The exact circle between the mesh nodes (a node-only fit would cut the chords).
    th = np.linspace(0, 2 * np.pi, 500)
    z = np.linspace(0.1, 1.9, 7)
    tt, zz = np.meshgrid(th, z)
    exact = np.column_stack([np.cos(tt.ravel()), np.sin(tt.ravel()), zz.ravel()])
    d = dev(s, exact)
    # The mesh nodes lie on the circle, so the fit may hug the polygon no closer than its
    # sagitta allows; it must stay inside tolerance of the nodes and near the circle.
    assert s.fit_report.tolerance_met
    sagitta = 1 - np.cos(np.pi / n_a)
    assert d.max() <= sagitta + s.fit_report.tolerance


def test_folded_strip_rejects_the_plane_and_has_no_flips():
    # A 240-degree arc strip: plane projection folds it over itself.
    def arc(s, t):
        return cylinder(s, t, span_deg=240.0)
    pts, tri = grid_mesh(arc, 20)
    par = parametrize(pts, tri)
    assert par.kind != "plane"
    _, flipped = distortion(pts, tri, par.uv)
    assert flipped == 0
    s = fit_surface(pts, triangles=tri)
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    assert dev(s, exact_samples(arc)).max() <= 2e-4 * diag


def test_twisted_strip_uses_a_mesh_parametrization():
    # Half a turn of a helicoid: neither a height field nor a cylinder.
    def helicoid(s, t):
        ang = np.pi * s
        r = t - 0.5
        return np.column_stack([r * np.cos(ang), r * np.sin(ang), 0.6 * s])
    pts, tri = grid_mesh(helicoid, 21)
    par = parametrize(pts, tri)
    assert par.kind == "harmonic"
    s = fit_surface(pts, triangles=tri)
    assert s.fit_report.tolerance_met
    diag = np.linalg.norm(pts.max(0) - pts.min(0))
    assert dev(s, exact_samples(helicoid)).max() <= 1e-3 * diag


def test_fit_is_scale_free():
    rng = np.random.default_rng(3)
    st = rng.random((600, 2))
    pts = wave(st[:, 0], st[:, 1])
    a = fit_surface(pts, control_points=8)
    b = fit_surface(pts * 1000.0, control_points=8)
    np.testing.assert_allclose(b.control_points, 1000.0 * a.control_points, rtol=0, atol=1e-6)


def test_fixed_size_is_respected_and_reports_a_missed_tolerance():
    rng = np.random.default_rng(4)
    st = rng.random((800, 2))
    pts = wave(st[:, 0], st[:, 1])
    s = fit_surface(pts, control_points=(4, 5), degree=3)
    assert s.control_points.shape == (4, 5, 3)
    rep = s.fit_report
    assert rep.control_net == (4, 5)
    assert not rep.tolerance_met and rep.status == "tolerance_missed"
    assert "exceeds tolerance" in rep.reason and "x at net 4x5" in rep.reason


def test_growth_is_capped_by_the_data():
    rng = np.random.default_rng(5)
    st = rng.random((60, 2))
    pts = wave(st[:, 0], st[:, 1]) + 1e-3 * rng.standard_normal((60, 3))
    s = fit_surface(pts, tolerance=1e-9)
    nu, nv = s.fit_report.control_net
    assert nu * nv <= 30
    assert s.fit_report.status == "tolerance_missed"


@pytest.mark.parametrize("n", [3, 4, 7])
def test_tiny_faces_fall_back_to_a_plane_patch(n):
    rng = np.random.default_rng(n)
    pts = np.column_stack([rng.random((n, 2)), np.zeros(n)])
    s = fit_surface(pts)
    assert s.fit_report.status == "plane_fallback"
    assert s.fit_report.max_dist < 1e-12
    np.testing.assert_allclose(dev(s, pts), 0, atol=1e-12)


def test_fit_error_converges_at_the_spline_order():
    # Dense exact data: the error against net size falls like a power of h close to the
    # cubic's approximation order. Theory: h^4 for a cubic spline of a smooth function at
    # exact parameters (de Boor). Here the parameters are the plane base's, whose
    # distortion and the random sampling add an O(h^3)-ish parameter error, so the bar is
    # the measured rate with a margin (measured: RMS slope 3.3, max slope 3.0), not 4: it
    # catches a fit that loses an order (a broken basis or normal equations), which 4
    # would flag for a reason that is not a bug.
    rng = np.random.default_rng(11)
    st = rng.random((6000, 2))
    pts = wave(st[:, 0], st[:, 1])
    ex = exact_samples(wave, n=60)
    sizes = np.array([5, 6, 8, 10, 13])
    d = [dev(fit_surface(pts, control_points=int(n), lm_iterations=0), ex) for n in sizes]
    h = 1.0 / (sizes - 3)
    rms_slope = np.polyfit(np.log(h), np.log([np.sqrt(np.mean(x ** 2)) for x in d]), 1)[0]
    max_slope = np.polyfit(np.log(h), np.log([x.max() for x in d]), 1)[0]
    assert rms_slope > 3.0, rms_slope
    assert max_slope > 2.7, max_slope


def test_levenberg_marquardt_lowers_the_orthogonal_error():
    rng = np.random.default_rng(12)
    st = rng.random((2000, 2))
    pts = wave(st[:, 0], st[:, 1])
    ex = exact_samples(wave)
    lsq = fit_surface(pts, control_points=6, lm_iterations=0)
    lm = fit_surface(pts, control_points=6)
    assert lm.fit_report.rms < 0.7 * lsq.fit_report.rms
    rms = lambda s: np.sqrt(np.mean(dev(s, ex) ** 2))
    assert rms(lm) < 0.7 * rms(lsq)


@pytest.mark.parametrize("kwargs,match", [
    ({"degree": 0}, "degree"),
    ({"degree": 3.5}, "degree"),
    ({"degree": "3"}, "degree"),
    ({"control_points": (8, 8, 8)}, "control_points"),
    ({"control_points": "8"}, "control_points"),
    ({"tolerance": "a"}, "tolerance"),
    ({"tolerance": [1e-3]}, "tolerance"),
    ({"control_points": 2}, "too small"),
    ({"tolerance": -1.0}, "tolerance"),
    ({"tolerance": float("nan")}, "tolerance"),
    ({"triangles": np.array([[0, 1, 99]])}, "index points 0..49"),
])
def test_bad_options_raise_input_errors(kwargs, match):
    pts = np.random.default_rng(0).random((50, 3))
    with pytest.raises(InputError, match=match):
        fit_surface(pts, **kwargs)


def test_size_is_the_old_name_of_control_points():
    pts = np.random.default_rng(1).random((80, 3)) * [1.0, 1.0, 0.1]
    with pytest.warns(DeprecationWarning, match="control_points"):
        old = fit_surface(pts, size=5)
    new = fit_surface(pts, control_points=5)
    np.testing.assert_array_equal(old.control_points, new.control_points)
    with pytest.raises(InputError, match="not both"), pytest.warns(DeprecationWarning):
        fit_surface(pts, size=5, control_points=5)


def test_bad_points_raise_input_errors():
    with pytest.raises(InputError, match="shape"):
        fit_surface(np.zeros((10, 2)))
    bad = np.random.default_rng(0).random((10, 3))
    bad[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        fit_surface(bad)
    with pytest.raises(InputError, match="coincide"):
        fit_surface(np.ones((10, 3)))
    with pytest.raises(InputError, match="float array"):
        fit_surface("abc")
    with pytest.raises(InputError):
        fit_surface([[0, 0, 0], [1, 0], [0, 1, 0]])


def test_degenerate_point_sets_fall_back_without_crashing():
    # Collinear points span no surface: a plane patch with its reason, not a Qhull crash.
    line = np.column_stack([np.linspace(0, 1, 40), np.zeros(40), np.zeros(40)])
    s = fit_surface(line)
    assert s.fit_report.status == "plane_fallback"
    assert "no parametrization" in s.fit_report.reason


def test_project_validates_and_accepts_empty_input():
    rng = np.random.default_rng(0)
    pts = wave(*rng.random((2, 300)))
    s = fit_surface(pts, control_points=6)
    u, v, c = s.project(np.zeros((0, 3)))
    assert u.shape == (0,) and c.shape == (0, 3)
    with pytest.raises(InputError, match="NaN"):
        s.project(np.array([[0.0, np.nan, 0.0]]))
