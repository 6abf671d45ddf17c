"""Tests of the end-to-end harness's own pieces (bench/run_e2e.py, refined.py, the peer).

    .venv/bin/python -m pytest bench/test_e2e.py -q
    /usr/bin/python3 -m pytest bench/test_e2e.py -q     (OCP and gmsh tests skip there)
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import run_e2e  # noqa: E402
from peers import faceted_step  # noqa: E402

HAVE_GMSH = importlib.util.find_spec("gmsh") is not None
HAVE_MESHIO = importlib.util.find_spec("meshio") is not None


def _refined():
    if not (HAVE_GMSH and importlib.util.find_spec("skfem")):
        pytest.skip("gmsh / scikit-fem not installed")
    import refined
    return refined


# ----------------------------------------------------------------------------- harness

def test_loglog_slope_recovers_power_and_skips_missing():
    n = np.array([1e3, 1e4, 1e5])
    assert run_e2e.loglog_slope(n, 3e-4 * n ** 1.0) == pytest.approx(1.0, abs=1e-12)
    assert run_e2e.loglog_slope(n, 2e-6 * n ** 1.5) == pytest.approx(1.5, abs=1e-12)
    assert run_e2e.loglog_slope(n, [1.0, None, 10.0]) == pytest.approx(0.5, abs=1e-12)
    assert np.isnan(run_e2e.loglog_slope(n, [1.0, None, float("nan")]))


def test_stage_keys_fixed_order_then_others():
    rows = [{"ours": {"timings": {"fit": 1, "zeta": 1, "read": 1}}},
            {"ours": {"timings": {"step": 1, "faces": 1, "alpha": 1, "brep": 1}}}]
    assert run_e2e.stage_keys(rows) == ["read", "faces", "fit", "brep", "step", "zeta", "alpha"]


def test_stage_sum_leaves_out_whole_run_keys():
    assert run_e2e.stage_sum({"read": 1.0, "fit": 2.5, "total": 9.0}) == pytest.approx(3.5)


def test_last_json_takes_the_last_object_line():
    text = "OCCT banner\n{\"a\": 1}\nmore noise\n{\"b\": 2}\n  \n"
    assert run_e2e._last_json(text) == {"b": 2}
    assert run_e2e._last_json("no json here") is None


def test_median_row_medians_and_max_rss():
    rows = [{"status": "ok", "wall": w, "maxrss_mb": m, "timings": {"read": r}}
            for w, m, r in [(3.0, 10.0, 0.3), (1.0, 30.0, 0.1), (2.0, 20.0, 0.2)]]
    out = run_e2e._median_row(rows)
    assert out["wall"] == 2.0 and out["maxrss_mb"] == 30.0 and out["timings"]["read"] == 0.2
    failed = {"status": "failed", "error": "x"}
    assert run_e2e._median_row(rows + [failed]) is failed


def test_run_child_measures_this_childs_peak_rss():
    # A child that holds ~200 MB, then one that holds little: wait4 gives each its own.
    big = run_e2e.run_child([sys.executable, "-c",
                             "import numpy as np; a = np.ones(25_000_000); print(a.sum())"])
    small = run_e2e.run_child([sys.executable, "-c", "print(1)"])
    assert big["rc"] == 0 and small["rc"] == 0
    assert big["maxrss_mb"] > 180 and small["maxrss_mb"] < 100
    assert big["stdout"].strip() == "25000000.0"


def test_run_child_timeout_kills():
    t0 = time.perf_counter()
    r = run_e2e.run_child([sys.executable, "-c", "import time; time.sleep(30)"], timeout=0.5)
    assert r["rc"] is None and time.perf_counter() - t0 < 10


# ----------------------------------------------------------------------------- generator

def test_analytic_field_scaled_and_zero_at_clamp():
    refined = _refined()
    rng = np.random.default_rng(7)
    pts = rng.uniform(-5, 5, size=(500, 3))
    clamp, load, d = np.zeros(3), np.array([10.0, 0, 0]), np.array([0, 0, -1.0])
    U = refined.analytic_displacement(pts, clamp, load, d, diagonal=50.0)
    assert np.linalg.norm(U, axis=1).max() == pytest.approx(0.02 * 50.0, rel=1e-12)
    # Points in the clamp plane (s = 0) do not move; the field is a polynomial in s.
    plane = np.array([[0, 3.0, 1.0], [0, -2.0, 4.0]])
    both = refined.analytic_displacement(np.vstack([pts, plane]), clamp, load, d,
                                         diagonal=50.0)
    np.testing.assert_allclose(both[-2:], 0.0, atol=1e-15)
    # U(s) along the axis: s^2 d + 0.3 s^3 (e x d), scaled; check the ratio of terms.
    ax = refined.analytic_displacement(np.array([[5.0, 0, 0], [10.0, 0, 0]]), clamp, load,
                                       d, diagonal=50.0)
    e_x_d = np.cross([1.0, 0, 0], d)
    for s, u in zip((0.5, 1.0), ax):
        assert (u @ e_x_d) / (u @ d) == pytest.approx(0.3 * s, rel=1e-12)


def test_refined_sample_small_target(tmp_path):
    refined = _refined()
    info = refined.refined_sample("l_bracket", 3000, cache=tmp_path, verbose=False)
    assert 3000 <= info["boundary_triangles"] <= (1 + refined.TARGET_SLACK) * 3000
    for k in ("msh", "vtu", "tagged_vtu"):
        assert os.path.getsize(info[k]) > 0
    assert info["max_displacement"] > 0
    again = refined.refined_sample("l_bracket", 3000, cache=tmp_path, verbose=False)
    assert again["seconds"] == info["seconds"]  # from the cache, not made again


# ----------------------------------------------------------------------------- peer

def _cube_vtu(path):
    import meshio

    pts = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    # The unit cube as 6 tetrahedra around the 0-7 diagonal (Kuhn split), positive volume.
    tets = np.array([[0, 1, 3, 7], [0, 3, 2, 7], [0, 2, 6, 7],
                     [0, 6, 4, 7], [0, 4, 5, 7], [0, 5, 1, 7]])
    v = np.einsum("ij,ij->i", np.cross(pts[tets[:, 1]] - pts[tets[:, 0]],
                                       pts[tets[:, 2]] - pts[tets[:, 0]]),
                  pts[tets[:, 3]] - pts[tets[:, 0]])
    tets[v < 0] = tets[v < 0][:, [0, 2, 1, 3]]
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)],
                                   point_data={"U": np.zeros_like(pts)}))


@pytest.mark.skipif(not faceted_step.available(), reason="OCP not installed")
def test_faceted_peer_sews_a_closed_cube(tmp_path):
    src, out = str(tmp_path / "cube.vtu"), str(tmp_path / "cube.step")
    _cube_vtu(src)
    res = faceted_step.run(src, out)
    assert res["status"] == "ok" and res["triangles"] == 12 and res["faces"] == 12
    assert res["result"] == "solid" and res["free_edges"] == 0
    assert set(res["timings"]) == {"read", "faces", "sew", "solid", "step"}
    with open(out) as fh:
        text = fh.read()
    assert text.startswith("ISO-10303-21;") and text.count("ADVANCED_FACE") == 12
