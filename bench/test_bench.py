"""Tests of the benchmark harness itself: data sets, scoring, and each peer that is installed.

    .venv/bin/python -m pytest bench/test_bench.py -q
    /usr/bin/python3 -m pytest bench/test_bench.py -q     (OCP tests skip there)
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import datasets  # noqa: E402
import score  # noqa: E402
from peers import freecad_peer, ocp_peer, scipy_peer  # noqa: E402

HAVE_FREECAD = os.path.exists(freecad_peer.DEBIAN_PYTHON) and os.path.isdir(freecad_peer.FREECAD_LIB)


# ----------------------------------------------------------------------------- data sets

def test_wave_points_on_surface_and_seeded():
    a, b = datasets.make("wave"), datasets.make("wave")
    assert a.points.shape == (2000, 3)
    np.testing.assert_array_equal(a.points, b.points)
    x, y, z = a.points.T
    np.testing.assert_allclose(z, 0.3 * np.sin(2 * x) * np.cos(3 * y), atol=1e-15)
    assert x.min() >= 0 and x.max() <= 1 and y.min() >= 0 and y.max() <= 1


def test_cylinder_patch_geometry():
    ds = datasets.make("cylinder-grid")
    assert ds.grid_shape == (45, 45) and ds.points.shape == (2025, 3)
    x, y, z = ds.points.T
    np.testing.assert_allclose(np.hypot(x, y), 1.0, atol=1e-14)
    half = np.radians(75.0)
    # 150 degrees, symmetric about the y axis, unit height
    np.testing.assert_allclose([x.min(), x.max()], [-np.sin(half), np.sin(half)], atol=1e-14)
    np.testing.assert_allclose(y.min(), np.cos(half), atol=1e-14)
    np.testing.assert_allclose([z.min(), z.max()], [0.0, 1.0], atol=1e-15)
    grid = ds.points.reshape(45, 45, 3)
    np.testing.assert_allclose(grid[:, 0, 2], 0.0)  # s-major: second index is t


def test_exact_samples_inside_patch():
    ds = datasets.make("wave")
    e = ds.exact_samples(50)
    assert e.shape == (2500, 3)
    assert e[:, 0].min() == pytest.approx(0.03) and e[:, 0].max() == pytest.approx(0.97)
    assert ds.diagonal == pytest.approx(np.linalg.norm(np.ptp(ds.points, axis=0)))


def test_scaling_sets_sizes():
    sets = datasets.scaling_datasets((1000, 3000))
    assert [len(s.points) for s in sets] == [1000, 3000]
    with pytest.raises(ValueError, match="unknown data set"):
        datasets.make("sphere")


# ----------------------------------------------------------------------------- scoring

def _plane_bspline(n=5, k=3):
    """z = 0 over [0, 1]^2 as a clamped cubic B-spline (control points at Greville)."""
    t = np.r_[[0.0] * k, np.linspace(0, 1, n - k + 1), [1.0] * k]
    g = np.array([t[i + 1:i + k + 1].mean() for i in range(n)])
    ctrl = np.zeros((n, n, 3))
    ctrl[..., 0], ctrl[..., 1] = np.meshgrid(g, g, indexing="ij")
    return (k, k), (t, t), ctrl


def test_distance_to_plane_inside_and_beyond_boundary():
    deg, kn, ctrl = _plane_bspline()
    rng = np.random.default_rng(3)
    inside = np.column_stack([rng.random((200, 2)), rng.normal(0, 0.1, 200)])
    np.testing.assert_allclose(score.distance_to_bspline(inside, deg, kn, ctrl),
                               np.abs(inside[:, 2]), atol=1e-12)
    beyond = np.array([[1.5, 0.5, 0.0], [-0.2, -0.2, 0.1], [0.5, 2.0, 0.3]])
    expect = [0.5, np.sqrt(0.04 + 0.04 + 0.01), np.hypot(1.0, 0.3)]
    np.testing.assert_allclose(score.distance_to_bspline(beyond, deg, kn, ctrl), expect, atol=1e-12)


def test_distance_to_curved_bspline_matches_brute_force():
    rng = np.random.default_rng(7)
    deg, kn, ctrl = _plane_bspline(n=7)
    ctrl[..., 2] = 0.2 * rng.standard_normal((7, 7))
    g = np.linspace(0, 1, 700)
    U, V = np.meshgrid(g, g, indexing="ij")
    dense = score.evaluate_bspline(deg, kn, ctrl, U.ravel(), V.ravel())
    samples = dense[rng.choice(len(dense), 300)] + rng.normal(0, 0.02, (300, 3))
    d = score.distance_to_bspline(samples, deg, kn, ctrl)
    from scipy.spatial import cKDTree
    brute = cKDTree(dense).query(samples)[0]
    # Newton is exact; the dense table is within its spacing of the truth.
    assert np.all(d <= brute + 1e-12)
    assert np.all(brute - d < 2e-3)


def test_summarize_relative_and_nonfinite():
    s = score.summarize([3.0, 4.0], 2.0)
    assert s["max"] == 4.0 and s["max_rel"] == 2.0
    assert s["rms"] == pytest.approx(np.sqrt(12.5)) and s["mean_rel"] == pytest.approx(1.75)
    assert score.summarize([1.0, np.nan], 1.0)["max"] == float("inf")


def test_distance_to_ours_uses_project():
    class Flat:
        def project(self, pts):
            pts = np.asarray(pts)
            return pts[:, 0], pts[:, 1], np.column_stack([pts[:, :2], np.zeros(len(pts))])

    d = score.distance_to_ours(Flat(), np.array([[0.1, 0.2, 0.5], [0.0, 0.0, -2.0]]))
    np.testing.assert_allclose(d, [0.5, 2.0])


# ----------------------------------------------------------------------------- scipy peer

def test_scipy_height_field_distance_is_orthogonal():
    ds = datasets.make("cylinder")
    frame = scipy_peer.pca_frame(ds.points)
    spl = scipy_peer.fit_lsq(scipy_peer.to_frame(ds.points, frame))()
    samples = ds.exact_samples(40)
    d = scipy_peer.height_field_distances(spl, scipy_peer.to_frame(samples, frame))
    deg, kn, ctrl = scipy_peer.to_bspline(spl, frame)
    d3 = score.distance_to_bspline(samples, deg, kn, ctrl)
    np.testing.assert_allclose(d, d3, rtol=1e-6, atol=1e-12)
    # vertical (along the plane normal) distance overstates it on this steep height field
    q = scipy_peer.to_frame(samples, frame)
    vertical = np.abs(spl.ev(q[:, 0], q[:, 1]) - q[:, 2])
    assert vertical.max() > 1.5 * d.max()


def test_scipy_peer_records():
    recs = scipy_peer.run(datasets.make("wave"), samples=datasets.make("wave").exact_samples(30),
                          repeats=1, sigmas=(1e-4, 1e-5))
    assert [r["status"] for r in recs] == ["ok"] * 3
    lsq = recs[0]
    assert lsq["net"] == [10, 10] and lsq["score"]["max_rel"] < 1e-4


# ----------------------------------------------------------------------------- FreeCAD peer

def test_min_rect_axes_recovers_rotated_rectangle():
    rng = np.random.default_rng(5)
    ang = np.radians(33.0)
    u = np.array([np.cos(ang), np.sin(ang), 0.0])
    v = np.array([-np.sin(ang), np.cos(ang), 0.0])
    ab = rng.random((3000, 2)) * [2.0, 1.0]
    pts = ab[:, :1] * u + ab[:, 1:] * v
    pts = np.vstack([pts, [[0, 0, 0], 2 * u, v, 2 * u + v]])  # the corners
    eu, ev = freecad_peer.min_rect_axes(pts)
    assert abs(abs(eu @ u) - 1) < 1e-9 and abs(abs(ev @ v) - 1) < 1e-9


@pytest.mark.skipif(not HAVE_FREECAD, reason="needs /usr/bin/python3 and freecad-python3")
def test_freecad_subprocess_scores_agree_with_numpy():
    ds = datasets.make("wave-grid")
    samples = ds.exact_samples(12)
    out = freecad_peer.run_subprocess(ds.points, samples=samples, diagonal=ds.diagonal,
                                      variants=freecad_peer.VARIANTS[1:], repeats=1)
    assert "error" not in out, out.get("error")
    rec = out["results"][0]
    assert rec["status"] == "ok" and rec["net"] == [10, 10]
    d = score.distance_to_bspline(samples, rec["degree"], rec["knots"], np.array(rec["poles"]))
    assert rec["score"]["max"] == pytest.approx(d.max(), rel=1e-3)
    assert rec["score"]["max_rel"] < 1e-4  # approxSurface does fit the wave at 10x10


# ----------------------------------------------------------------------------- OCP peer

@pytest.mark.skipif(not ocp_peer.available(), reason="needs OCP (pip install -e '.[bench]')")
def test_ocp_peer_grid_fit_and_projection_agree():
    ds = datasets.make("cylinder-grid")
    recs = ocp_peer.run(ds, samples=ds.exact_samples(20), tolerances=(1e-4, 1e-5),
                        par_types=("ChordLength",), repeats=1)
    assert all(r["status"] == "ok" for r in recs)
    best = [r for r in recs if r.get("best")]
    assert len(best) == 1 and best[0]["tol3d_rel"] == 1e-5
    assert best[0]["score"]["max"] == pytest.approx(best[0]["score_numpy"]["max"], rel=1e-4)
    assert best[0]["score"]["max_rel"] < 1e-4
    assert ocp_peer.run(datasets.make("wave")) == []  # scattered: no grid, no OCP


# ----------------------------------------------------------------------------- harness

def test_run_ours_records_failure_and_success():
    import run_fit

    ds = datasets.make("wave-grid")
    samples = ds.exact_samples(10)

    def broken(points, **kw):
        raise RuntimeError("not yet")

    rec = run_fit.run_ours(broken, ds, samples, size=10, repeats=1)
    assert rec["status"] == "failed" and "not yet" in rec["error"]

    class Exact:  # a stand-in "fit" that is the plane z = 0 (control net from _plane_bspline)
        degree, knots, control_points = _plane_bspline()
        periodic = (False, False)

        def project(self, pts):
            pts = np.asarray(pts)
            c = np.column_stack([np.clip(pts[:, :2], 0, 1), np.zeros(len(pts))])
            return c[:, 0], c[:, 1], c

    rec = run_fit.run_ours(lambda p, **kw: Exact(), ds, samples, size=None, repeats=1)
    assert rec["status"] == "ok" and rec["net"] == [5, 5]
    assert rec["score"]["max"] == pytest.approx(rec["score_numpy"]["max"], rel=1e-9)
    assert rec["score"]["max"] == pytest.approx(np.abs(samples[:, 2]).max(), rel=1e-9)


def test_loglog_slope_recovers_power():
    import run_scaling

    n = np.array([1e3, 1e4, 1e5])
    assert run_scaling.loglog_slope(n, 2e-6 * n ** 1.3) == pytest.approx(1.3)
    assert np.isnan(run_scaling.loglog_slope(n, [None, None, 1.0]))
