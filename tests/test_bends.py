"""Pipe bends: a torus section between straight tubes splits into leg, bend and leg.

Synthetic tubes built in code: a spine of straight line, circular arc and straight line,
swept by a circle of ``n`` segments, with exact junctions to measure the cut against.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshcad_vtk.core.topology.bends import split_bends, turn_rate


def pipe_shell(r=5.0, bend=16.0, angle=np.pi / 2, legs=(15.0, 12.0), n=16, h=None):
    """A tube of radius ``r`` along leg, bend (radius ``bend``, turning ``angle``) and
    leg, ``n`` segments round, rows about one segment apart; outward triangles.

    Returns points, triangles and each triangle's part (0 first leg, 1 bend, 2 second leg)
    from the arc length of its centroid's row."""
    h = 2 * np.pi * r / n if h is None else h
    arc = bend * angle
    total = legs[0] + arc + legs[1]
    s = np.unique(np.concatenate([np.linspace(0, legs[0], max(2, round(legs[0] / h)) + 1),
                                  legs[0] + np.linspace(0, arc, max(2, round(arc / h)) + 1),
                                  legs[0] + arc + np.linspace(0, legs[1],
                                                              max(2, round(legs[1] / h)) + 1)]))
    v = 2 * np.pi * np.arange(n) / n
    # Spine in the x-y plane: along +x, then an arc about (legs[0], bend), then straight.
    th = np.clip((s - legs[0]) / bend, 0.0, angle)
    cx = np.where(s < legs[0], s, legs[0] + bend * np.sin(th))
    cy = np.where(s < legs[0], 0.0, bend - bend * np.cos(th))
    tail = np.maximum(s - legs[0] - arc, 0.0)
    cx = cx + tail * np.cos(angle)
    cy = cy + tail * np.sin(angle)
    normal = np.column_stack([-np.sin(th), np.cos(th), np.zeros_like(th)])  # towards the centre
    centre = np.column_stack([cx, cy, np.zeros_like(cx)])
    up = np.array([0.0, 0.0, 1.0])
    pts = (centre[:, None, :] + r * (np.cos(v)[None, :, None] * normal[:, None, :]
                                     + np.sin(v)[None, :, None] * up)).reshape(-1, 3)
    ns = len(s)
    i, j = np.meshgrid(np.arange(ns - 1), np.arange(n), indexing="ij")
    a = (i * n + j).ravel()
    b = (i * n + (j + 1) % n).ravel()
    c, d = a + n, b + n
    tri = np.vstack([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
    # Orient outwards: the normal of the first triangle must point away from the spine.
    p = pts[tri]
    nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    row = np.concatenate([i.ravel(), i.ravel()])
    spine = centre[row] + 0.5 * (centre[np.minimum(row + 1, ns - 1)] - centre[row])
    if np.einsum("ij,ij->i", nrm, p.mean(1) - spine).mean() < 0:
        tri = tri[:, [0, 2, 1]]
    mid = 0.5 * (s[row] + s[row + 1])
    part = np.where(mid < legs[0], 0, np.where(mid < legs[0] + arc, 1, 2))
    return pts, tri, part


def _purity(found, truth):
    """Share of triangles whose found piece's majority part is their own."""
    ok = 0
    for q in np.unique(found):  # loop over pieces (three)
        ok += np.bincount(truth[found == q]).max()
    return ok / len(found)


@pytest.mark.parametrize("n", [10, 12, 16, 24, 32])
@pytest.mark.parametrize("bend", [10.0, 16.0, 40.0])
def test_pipe_bend_splits_into_leg_bend_leg(n, bend):
    pts, tri, part = pipe_shell(n=n, bend=bend)
    found = split_bends(pts, tri, np.zeros(len(tri), dtype=np.int64))
    assert len(np.unique(found)) == 3
    # Each cut lies within one row (2 n triangles) of its true junction.
    assert _purity(found, part) >= 1 - 2 * (2 * n) / len(tri)


def test_split_is_scale_free():
    pts, tri, part = pipe_shell(n=16)
    a = split_bends(pts, tri, np.zeros(len(tri), dtype=np.int64))
    b = split_bends(pts * 1e-3, tri, np.zeros(len(tri), dtype=np.int64))
    assert np.array_equal(a, b)


@pytest.mark.parametrize("kind", ["straight", "torus"])
def test_one_surface_stays_whole(kind):
    if kind == "straight":
        pts, tri, _ = pipe_shell(angle=1e-9, legs=(20.0, 20.0))
    else:
        pts, tri, _ = pipe_shell(legs=(0.0, 0.0), angle=np.pi)
    found = split_bends(pts, tri, np.zeros(len(tri), dtype=np.int64))
    assert len(np.unique(found)) == 1


def test_inactive_and_other_regions_untouched():
    pts, tri, _ = pipe_shell(n=16)
    regions = np.zeros(len(tri), dtype=np.int64)
    found = split_bends(pts, tri, regions, active=np.zeros(len(tri), dtype=bool))
    assert np.array_equal(found, regions)


def test_turn_rate_of_torus_parallels_and_cylinder_lines():
    # Direction fields given exactly: the cylinder's axis direction; the torus' parallels.
    pts, tri, part = pipe_shell(n=24, legs=(20.0, 20.0), bend=16.0, r=5.0)
    gentle = np.zeros_like(pts)
    ang = np.arctan2(pts[:, 1] - 16.0, pts[:, 0] - 20.0)
    on_bend = (pts[:, 0] > 20.0) & (pts[:, 1] < 16.0 + 1e-9)
    gentle[:] = [1.0, 0.0, 0.0]
    gentle[on_bend] = np.column_stack([-np.sin(ang), np.cos(ang), 0 * ang])[on_bend]
    rate = turn_rate(pts, tri, gentle)
    leg = part == 0
    assert np.median(rate[leg]) < 1e-9
    # On the parallels of radius rho the rate is 1 / rho, rho in [R - r, R + r].
    inner = part == 1
    inner &= np.all(on_bend[tri], axis=1)
    rho = np.linalg.norm(pts[tri].mean(1)[inner, :2] - [20.0, 16.0], axis=1)
    assert np.allclose(rate[inner] * rho, 1.0, atol=0.05)


# --------------------------------------------------------------------------------------
# The bend base: a torus section's own angles
# --------------------------------------------------------------------------------------
def test_bend_base_maps_a_torus_section_by_its_angles():
    from meshcad_vtk.core.fitting.param import bend_parametrization, parametrize

    pts, tri, _ = pipe_shell(n=16, legs=(0.0, 0.0), angle=2.0, bend=16.0, r=5.0)
    base = bend_parametrization(pts, tri)
    assert base.periodic_u and not base.periodic_v
    # The core circle is the spine: radius 16 about z through (0, 16, 0); u goes round
    # the tube, v across the bend in proportion to its angle.
    assert np.isclose(base.info["radius"], 16.0, rtol=3e-3)
    assert abs(abs(base.info["axis"][2]) - 1.0) < 1e-6
    assert np.allclose(base.info["centre"][:2], [0.0, 16.0], atol=0.01)
    assert np.isclose(base.info["angle"], 2.0, rtol=1e-3)
    ang = np.arctan2(pts[:, 1] - 16.0, pts[:, 0]) + np.pi / 2
    v = base.uv[:, 1]
    assert np.allclose(v, (ang - ang.min()) / np.ptp(ang), atol=1e-3) or \
        np.allclose(1 - v, (ang - ang.min()) / np.ptp(ang), atol=1e-3)
    chosen = parametrize(pts, tri)
    assert chosen.kind == "bend"


def test_bend_base_refuses_a_straight_tube_and_a_plate():
    from meshcad_vtk.core.fitting.param import bend_parametrization
    from meshcad_vtk.errors import ParametrizationError

    pts, tri, _ = pipe_shell(n=16, angle=1e-9, legs=(20.0, 20.0))
    with pytest.raises(ParametrizationError):
        bend_parametrization(pts, tri)
    # A flat ring (two loops, no tube).
    r = np.linspace(2.0, 6.0, 5)
    a = 2 * np.pi * np.arange(24) / 24
    flat = np.column_stack([np.outer(r, np.cos(a)).ravel(), np.outer(r, np.sin(a)).ravel(),
                            np.zeros(r.size * a.size)])
    i, j = np.meshgrid(np.arange(4), np.arange(24), indexing="ij")
    p, q = (i * 24 + j).ravel(), (i * 24 + (j + 1) % 24).ravel()
    ring = np.vstack([np.column_stack([p, q, q + 24]), np.column_stack([p, q + 24, p + 24])])
    with pytest.raises(ParametrizationError):
        bend_parametrization(flat, ring)


def test_bend_base_fits_a_bend_closer_than_its_mesh():
    from meshcad_vtk.core.fitting.fit import fit_surface

    pts, tri, _ = pipe_shell(n=12, legs=(0.0, 0.0), angle=2.0, bend=16.0, r=5.0)
    surf = fit_surface(pts, triangles=tri, bases=("bend",))
    assert surf.fit_report.base == "bend"
    # Samples of the fitted surface against the exact torus.
    uu, vv = np.meshgrid(np.linspace(0, 1, 40), np.linspace(0.05, 0.95, 40))
    xyz = surf.evaluate(uu.ravel(), vv.ravel())
    rho = np.hypot(xyz[:, 0], xyz[:, 1] - 16.0)
    err = np.abs(np.hypot(rho - 16.0, xyz[:, 2]) - 5.0)
    chord = 5.0 * (1 - np.cos(np.pi / 12))  # the mesh's sagitta round the tube
    assert err.max() < 0.1 * chord
