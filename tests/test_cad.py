"""OCCT conversion and STEP: the same surface in OCCT, written, read back."""

import numpy as np
import pytest

from meshcad_vtk import fit_surface
from meshcad_vtk.cad.occ import (evaluate_occ_surface, knots_and_multiplicities, to_occ_curve,
                                 to_occ_surface)
from meshcad_vtk.cad.brep import count
from meshcad_vtk.cad.step import read_step, write_step
from meshcad_vtk.core.spline.bspline import BSplineSurface, clamped_knots, periodic_knots
from meshcad_vtk.core.spline.curves import interpolate_curve
from meshcad_vtk.errors import InputError


def periodic_surface(k=3, nun=7, nv=5, seed=0):
    rng = np.random.default_rng(seed)
    c = rng.random((nun, nv, 3))
    net = np.concatenate([c, c[:k]], 0)
    return BSplineSurface(net, (periodic_knots(nun, k), clamped_knots(nv, k)), k,
                          periodic=(True, False))


def test_knots_and_multiplicities():
    t = clamped_knots(8, 3)
    knots, mults = knots_and_multiplicities(t, 3, 8, False)
    np.testing.assert_allclose(knots, np.linspace(0, 1, 6))
    assert mults.tolist() == [4, 1, 1, 1, 1, 4]
    knots, mults = knots_and_multiplicities(periodic_knots(7, 3), 3, 10, True)
    assert len(knots) == 8 and set(mults.tolist()) == {1}


@pytest.mark.parametrize("periodic", [False, True])
def test_occ_surface_evaluates_like_ours(periodic):
    rng = np.random.default_rng(1)
    if periodic:
        s = periodic_surface()
    else:
        pts = rng.random((500, 3))
        pts[:, 2] = 0.3 * np.sin(2 * pts[:, 0]) * np.cos(3 * pts[:, 1])
        s = fit_surface(pts, control_points=(7, 9))
    g = to_occ_surface(s)
    assert g.IsUPeriodic() == periodic
    (u0, u1), (v0, v1) = s.domain
    u, v = u0 + (u1 - u0) * rng.random(50), v0 + (v1 - v0) * rng.random(50)
    np.testing.assert_allclose(evaluate_occ_surface(g, u, v), s.evaluate(u, v), atol=1e-12)


@pytest.mark.parametrize("closed", [False, True])
def test_occ_curve_evaluates_like_ours(closed):
    th = np.linspace(0, 2 * np.pi if closed else 2.0, 12)
    pts = np.column_stack([np.cos(th), np.sin(th), 0.1 * th])
    if closed:
        pts[-1] = pts[0]
    c = interpolate_curve(pts)
    g = to_occ_curve(c)
    lo, hi = c.domain
    u = np.linspace(lo, hi, 30)
    occ = np.array([[g.Value(x).X(), g.Value(x).Y(), g.Value(x).Z()] for x in u])
    np.testing.assert_allclose(occ, c.evaluate(u), atol=1e-12)


def untrimmed(surfaces):
    """A compound of whole-domain faces on our surfaces."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.TopoDS import TopoDS_Compound

    builder, compound = BRep_Builder(), TopoDS_Compound()
    builder.MakeCompound(compound)
    for s in surfaces:
        mk = BRepBuilderAPI_MakeFace(to_occ_surface(s), 1e-7)
        assert mk.IsDone()
        builder.Add(compound, mk.Face())
    return compound


@pytest.mark.parametrize("schema", ["ap214", "ap242"])
def test_step_round_trip_keeps_every_face(tmp_path, schema):
    rng = np.random.default_rng(2)
    pts = rng.random((300, 3))
    pts[:, 2] = 0.2 * pts[:, 0] * pts[:, 1]
    faces = untrimmed([fit_surface(pts, control_points=5), periodic_surface()])
    path = tmp_path / "faces.step"
    assert write_step(faces, path, schema=schema, source="part.vtu")["faces"] == 2
    text = path.read_text(errors="replace")
    assert "meshcad" in text and ("AUTOMOTIVE_DESIGN" in text or "AP242" in text.upper())
    assert count(read_step(path), "FACE") == 2
    assert "part.vtu" in text and ".MILLI." in text
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".meshcad-")]
    metres = tmp_path / "m.step"
    write_step(faces, metres, schema=schema, units="m")
    assert ".MILLI." not in metres.read_text(errors="replace")


def test_step_options_are_validated(tmp_path):
    one = untrimmed([periodic_surface()])
    with pytest.raises(InputError, match="schema"):
        write_step(one, tmp_path / "a.step", schema="ap203x")
    with pytest.raises(InputError, match="units"):
        write_step(one, tmp_path / "a.step", units="furlong")
    with pytest.raises(InputError, match="no faces"):
        write_step(untrimmed([]), tmp_path / "a.step")
