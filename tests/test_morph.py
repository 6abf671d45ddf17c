"""meshcad morph: the CAD's own faces moved by the FE displacement (issue 11).

A box with a through hole, made in OCCT and meshed by gmsh from its STEP file (tet4 and
tet10), with an exact displacement field: ``u = (0, 0, a x^2)``, which keeps volumes
(its Jacobian's determinant is 1), so the exact deformed part's volume is the CAD's.
"""

import json
import os

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh")
pytest.importorskip("OCP")
pytest.importorskip("vtkmodules.vtkCommonCore")  # loaded first, so vtk_messages records

import meshio  # noqa: E402

from tests.helpers import run_cli  # noqa: E402

A = 0.002  # the field's curvature: up to 3.2 mm of lift over the 40 mm box


def exact(x):
    x = np.atleast_2d(x)
    return np.column_stack([np.zeros(len(x)), np.zeros(len(x)), A * x[:, 0] ** 2])


def _part():
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    box = BRepPrimAPI_MakeBox(40.0, 30.0, 20.0).Shape()
    hole = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(20, 15, -1), gp_Dir(0, 0, 1)), 6.0, 22.0).Shape()
    return BRepAlgoAPI_Cut(box, hole).Shape()


def _write_cad(path, shape, scale=1.0):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Pnt, gp_Trsf

    from meshcad_vtk.cad.morph import faces_of
    from meshcad_vtk.cad.step import write_step

    if scale != 1.0:
        t = gp_Trsf()
        t.SetScale(gp_Pnt(0, 0, 0), scale)
        shape = BRepBuilderAPI_Transform(shape, t, True).Shape()
    write_step(shape, path, names=[(f, f"wall_{i}") for i, f in enumerate(faces_of(shape))])
    return path


def _mesh(step, out, order, size=5.0, shift=(0.0, 0.0, 0.0), field=True):
    gmsh.initialize(["-noenv"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(str(step))
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", size)
        gmsh.model.mesh.generate(3)
        if order == 2:
            gmsh.model.mesh.setOrder(2)
        msh = str(out) + ".msh"
        gmsh.write(msh)
    finally:
        gmsh.finalize()
    m = meshio.read(msh)
    os.unlink(msh)
    pts = m.points + np.asarray(shift)
    cells = [(c.type, c.data) for c in m.cells if c.type.startswith("tetra")]
    data = {"U": exact(m.points)} if field else {}
    meshio.write(out, meshio.Mesh(pts, cells, point_data=data))
    return out


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    d = tmp_path_factory.mktemp("morph")
    cad = _write_cad(d / "part.step", _part())
    return {"dir": d, "cad": cad, "tet4": _mesh(cad, d / "tet4.vtu", 1),
            "tet10": _mesh(cad, d / "tet10.vtu", 2)}


def _exact_gap(cad, step_path):
    """Largest distance from the exactly deformed CAD (its triangulation's nodes moved by
    the exact field) to the morphed STEP's faces, and the volume of the morphed solid."""
    from meshcad_vtk.cad.brep import shape_volume
    from meshcad_vtk.cad.morph import face_triangles, faces_of
    from meshcad_vtk.cad.step import read_step, read_step_faces
    from meshcad_vtk.core.topology.geometry import TriangleMesh

    original = read_step(cad)
    p0, _, _ = face_triangles(original, faces_of(original), deflection=0.01)
    morphed, _ = read_step_faces(step_path)
    p1, t1, _ = face_triangles(morphed, faces_of(morphed), deflection=0.002)
    d = TriangleMesh(p1, t1).closest(p0 + exact(p0))[0]
    return float(d.max()), float(np.sqrt(np.mean(d * d))), shape_volume(morphed)


@pytest.mark.parametrize("kind", ["tet4", "tet10"])
def test_morph_keeps_the_topology_and_names_and_meets_the_exact_part(kind, case, capsys):
    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step, read_step_faces

    out, rep = case["dir"] / f"{kind}.step", case["dir"] / f"{kind}.json"
    code, stdout, err = run_cli(["morph", case["cad"], case[kind], "-o", out, "--report", rep],
                             capsys)
    assert code == 0, err
    cad = read_step(case["cad"])
    morphed, named = read_step_faces(out)
    for kind_ in ("FACE", "EDGE", "VERTEX", "SOLID"):
        assert count(morphed, kind_) == count(cad, kind_), kind_
    assert sorted(n for n, _ in named) == sorted(f"wall_{i}" for i in range(7))
    report = json.loads(rep.read_text())
    assert report["model"]["valid"] and report["command"] == "morph"
    gap, rms, volume = _exact_gap(case["cad"], out)
    cad_volume = 40 * 30 * 20 - np.pi * 36 * 20
    # The map keeps volumes: the morphed solid's is the CAD's, to the fits' tolerance.
    assert volume == pytest.approx(cad_volume, rel=1e-5)
    # Against the exact deformed part: the tet10 field is exact in straight elements
    # (quadratic), off by its curved ones' mapping at the hole; tet4's is piecewise
    # linear, off by O(h^2 a) = 5^2 * 0.002 / 8 = 6e-3 between nodes.
    assert gap < {"tet4": 2e-2, "tet10": 2e-3}[kind], gap
    # Far closer to the part's volume than the deformed mesh's facets (their chordal
    # error at the hole: 6 (1 - cos(pi / n)) for n segments round it).
    assert report["model"]["mesh_volume"] != pytest.approx(cad_volume, rel=1e-3)
    assert abs(volume - cad_volume) < 0.05 * abs(report["model"]["mesh_volume"] - cad_volume)


def test_a_cad_in_metres_is_named_by_its_factor(case, capsys):
    cad_m = _write_cad(case["dir"] / "part_m.step", _part(), scale=0.001)
    out = case["dir"] / "m.step"
    code, _, err = run_cli(["morph", cad_m, case["tet4"], "-o", out], capsys)
    assert code == 2 and "1000" in err and " m " in err.replace("in m", " m "), err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_mesh_moved_off_its_cad_is_refused_with_the_distance(case, capsys):
    moved = _mesh(case["cad"], case["dir"] / "moved.vtu", 1, shift=(5.0, 0.0, 0.0))
    out = case["dir"] / "moved.step"
    code, _, err = run_cli(["morph", case["cad"], moved, "-o", out], capsys)
    assert code == 2 and "mesh nodes lie up to 5" in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_another_part_is_refused(case, capsys):
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox

    other = _write_cad(case["dir"] / "box.step", BRepPrimAPI_MakeBox(40.0, 30.0, 20.0).Shape())
    out = case["dir"] / "other.step"
    code, _, err = run_cli(["morph", other, case["tet4"], "-o", out], capsys)
    assert code == 2 and "not the mesh of this CAD" in err, err
    assert not out.exists()


def test_a_mesh_without_displacement_points_to_reconstruct(case, capsys):
    bare = _mesh(case["cad"], case["dir"] / "bare.vtu", 1, field=False)
    out = case["dir"] / "bare.step"
    code, _, err = run_cli(["morph", case["cad"], bare, "-o", out], capsys)
    assert code == 2 and "meshcad reconstruct" in err, err
    assert err.strip().splitlines()[-1].startswith("meshcad: error:")
    assert not out.exists()


def test_a_face_that_cannot_be_morphed_is_reported_and_the_rest_carries_on(case, capsys,
                                                                         monkeypatch):
    import meshcad_vtk.cad.morph as cm
    from meshcad_vtk.errors import FitError

    real = cm.fit_grid_surface
    calls = []

    def flaky(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise FitError("synthetic failure")
        return real(*a, **k)

    monkeypatch.setattr(cm, "fit_grid_surface", flaky)
    out, rep = case["dir"] / "flaky.step", case["dir"] / "flaky.json"
    code, _, err = run_cli(["morph", case["cad"], case["tet10"], "-o", out, "--report", rep],
                        capsys)
    assert code == 3, err
    faces = json.loads(rep.read_text())["faces"]
    assert [f["status"] for f in faces].count("failed") == 1
    assert "synthetic failure" in next(f["reason"] for f in faces if f["status"] == "failed")
    assert out.exists()  # what was morphed is written; the model check says it is not whole


def test_faces_the_field_moves_rigidly_keep_their_analytic_surfaces(case, capsys):
    """u = (0, 0, a x^2) leaves the face x = 0 where it is and lifts the face x = 40 by
    a constant: both stay planes (moved), every other face becomes a B-spline."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Plane

    from meshcad_vtk.cad.morph import faces_of
    from meshcad_vtk.cad.step import read_step

    out, rep = case["dir"] / "rigid.step", case["dir"] / "rigid.json"
    code, _, err = run_cli(["morph", case["cad"], case["tet10"], "-o", out, "--report", rep],
                           capsys)
    assert code == 0, err
    faces = json.loads(rep.read_text())["faces"]
    kept = [f["name"] for f in faces if f["kind"] == "analytic_moved"]
    assert len(kept) == 2
    planes = 0
    for face in faces_of(read_step(out)):
        ad = BRepAdaptor_Surface(face)
        if ad.GetType() == GeomAbs_Plane:
            planes += 1
            x = ad.Value(0.5 * (ad.FirstUParameter() + ad.LastUParameter()),
                         0.5 * (ad.FirstVParameter() + ad.LastVParameter()))
            assert min(abs(x.X()), abs(x.X() - 40.0)) < 1e-9  # the x = 0 or x = 40 face
    assert planes == 2


def _vtk_morph(source, cad, out, **props):
    """source -> MorphCAD -> STEPWriter in plain VTK; (the MorphCAD filter, its output,
    the writer's status)."""
    from meshcad_vtk.vtk.filters import MorphCAD, STEPWriter

    morph = MorphCAD()
    morph.SetInputConnection(source.GetOutputPort())
    morph.SetCADFileName(str(cad))
    for name, value in props.items():
        getattr(morph, f"Set{name}")(value)
    writer = STEPWriter()
    writer.SetInputConnection(morph.GetOutputPort())
    writer.SetFileName(str(out))
    status = writer.Write()
    return morph, morph.GetOutputDataObject(0), status


def test_the_vtk_filter_writes_the_cli_morph_from_either_reader(case, capsys):
    """MorphCAD after FEReader (deformed; the field recovered) and after VTK's own reader
    (undeformed, U detected) gives the CLI's morph: one block per CAD face with its name
    and deviation, and a STEP of the same faces and names, as near the exact part."""
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step, read_step_faces
    from meshcad_vtk.vtk.filters import FEReader

    cli = case["dir"] / "cli10.step"
    code, _, err = run_cli(["morph", case["cad"], case["tet10"], "-o", cli], capsys)
    assert code == 0, err
    cli_gap, _, cli_volume = _exact_gap(case["cad"], cli)
    fe = FEReader()
    fe.SetFileName(str(case["tet10"]))
    plain = vtkXMLUnstructuredGridReader()
    plain.SetFileName(str(case["tet10"]))
    for tag, source in (("fe", fe), ("plain", plain)):
        out = case["dir"] / f"vtk_{tag}.step"
        morph, mb, status = _vtk_morph(source, case["cad"], out)
        assert status == 1, tag
        assert mb.GetNumberOfBlocks() == 7
        names = []
        for i in range(7):
            block = mb.GetBlock(i)
            dev = block.GetPointData().GetArray("deviation")
            assert block.GetNumberOfPoints() > 0 and dev is not None
            # The morphed face against the deformed facets: the facets' chordal error at
            # most (6 (1 - cos(pi / n)) at the hole, n >= 7 at h = 5), never a gap.
            assert 0.0 <= dev.GetRange()[1] < 0.3, (tag, i, dev.GetRange())
            names.append(block.GetFieldData().GetAbstractArray("name").GetValue(0))
        assert sorted(names) == sorted(f"wall_{i}" for i in range(7))
        assert morph.morph.mesh.displacement == "U"
        shape, named = read_step_faces(out)
        original = read_step(case["cad"])
        for kind_ in ("FACE", "EDGE", "VERTEX", "SOLID"):
            assert count(shape, kind_) == count(original, kind_), (tag, kind_)
        assert sorted(n for n, _ in named) == sorted(names)
        gap, _, volume = _exact_gap(case["cad"], out)
        assert gap == pytest.approx(cli_gap, rel=1e-6, abs=1e-9), tag
        assert volume == pytest.approx(cli_volume, rel=1e-9), tag


@pytest.mark.vtk_errors
def test_the_vtk_filter_reports_a_bad_pair_as_a_vtk_error(case, vtk_messages):
    """A mesh that is not the CAD's: no output, one VTK error line naming the distance."""
    from meshcad_vtk.errors import InputError
    from meshcad_vtk.vtk.filters import FEReader, MorphCAD

    moved = _mesh(case["cad"], case["dir"] / "moved_vtk.vtu", 1, shift=(5.0, 0.0, 0.0))
    fe = FEReader()
    fe.SetFileName(str(moved))
    morph = MorphCAD()
    morph.SetInputConnection(fe.GetOutputPort())
    morph.SetCADFileName(str(case["cad"]))
    morph.Update()
    mine = [m for m in vtk_messages.errors if m.startswith("ERROR: MorphCAD:")]
    assert len(mine) == 1 and "mesh nodes lie up to 5" in mine[0], vtk_messages.errors
    assert mine[0].count("\n") <= 1
    assert morph.GetOutputDataObject(0).GetNumberOfBlocks() == 0
    with pytest.raises(InputError, match="STEP"):
        morph.SetCADFileName("part.sat")


SAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "sample_data")


@pytest.mark.parametrize("result", ["pipe_bend_tet4.vtu", "pipe_bend_tet10.vtu",
                                    "l_bracket_tet4.vtu", "l_bracket_tet10.msh",
                                    "block_hole_ccx.frd"])
def test_every_sample_morphs_with_its_cad(result, tmp_path, capsys):
    """Each sample's own STEP (as gmsh wrote it) morphed by the sample's real solve: the
    CAD's topology, one valid solid, every face through its deformed FE nodes (a node
    lies on its CAD face to the mesher's round-off, so the gap is the morph's own: the
    fit to the displaced samples), and the volume within the deformed mesh's chordal
    deficit of it."""
    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step

    part = result.split("_tet")[0].split("_ccx")[0]
    cad = os.path.join(SAMPLES, f"{part}.step")
    out, rep = tmp_path / "m.step", tmp_path / "m.json"
    code, _, err = run_cli(["morph", cad, os.path.join(SAMPLES, result), "-o", out,
                            "--report", rep], capsys)
    assert code == 0, err
    report = json.loads(rep.read_text())
    m = report["model"]
    assert m["valid"] and not m["problems"]
    original, morphed = read_step(cad), read_step(out)
    for kind in ("FACE", "EDGE", "VERTEX", "SOLID"):
        assert count(morphed, kind) == count(original, kind), kind
    assert count(morphed, "SOLID") == 1
    for f in report["faces"]:
        assert f["status"] in ("ok", "tolerance_missed"), f
        # The face passes through its deformed nodes as closely as it fits its displaced
        # samples, give or take the nodes' own distance from the CAD (the match) and the
        # fit tolerance between samples. (Where the FE field has kinks, near a clamp, a
        # net of 20 misses the 1e-5 tolerance: tolerance_missed says so.)
        bound = f["sample_deviation"] + m["match_distance"] + report["tolerance"]
        assert f["max_dist"] <= bound, f
    assert m["volume"] == pytest.approx(m["mesh_volume"], rel=5e-3)


def test_iges_and_brep_cad_morph_as_the_step(case, capsys):
    """The same CAD as IGES (with its face names) and as OCCT BREP gives the STEP's morph."""
    from OCP.BRepTools import BRepTools
    from OCP.IGESControl import IGESControl_Controller, IGESControl_Writer

    from meshcad_vtk.cad.brep import count, shape_volume
    from meshcad_vtk.cad.step import read_step, read_step_faces

    shape = read_step(case["cad"])
    brep = case["dir"] / "part.brep"
    assert BRepTools.Write_s(shape, str(brep))
    IGESControl_Controller.Init_s()
    writer = IGESControl_Writer("MM", 1)  # 1: B-rep faces (MSBO), not trimmed surfaces
    assert writer.AddShape(shape)
    writer.ComputeModel()
    iges = case["dir"] / "part.igs"
    assert writer.Write(str(iges))
    ref = case["dir"] / "ref.step"
    code, _, err = run_cli(["morph", case["cad"], case["tet10"], "-o", ref], capsys)
    assert code == 0, err
    for cad in (brep, iges):
        out = case["dir"] / f"from_{cad.suffix[1:]}.step"
        code, _, err = run_cli(["morph", cad, case["tet10"], "-o", out], capsys)
        assert code == 0, (cad, err)
        got, named = read_step_faces(out)
        assert count(got, "FACE") == 7 and count(got, "SOLID") == 1, cad
        assert shape_volume(got) == pytest.approx(shape_volume(read_step(ref)), rel=1e-6), cad


def test_a_body_no_mesh_covers_is_copied_unchanged_with_a_warning(case, tmp_path, capsys):
    """A CAD of two separate boxes, the mesh of one (tet10, the exact field): the meshed
    box is morphed by its own elements, the other is written as it was, with a warning
    and the report saying which; the mesh of both moves both."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt
    from OCP.TopoDS import TopoDS_Compound

    from meshcad_vtk.cad.brep import count, shape_volume
    from meshcad_vtk.cad.step import read_step

    a = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 40.0, 30.0, 20.0).Shape()
    b = BRepPrimAPI_MakeBox(gp_Pnt(60, 0, 0), 20.0, 30.0, 20.0).Shape()
    both = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(both)
    builder.Add(both, a)
    builder.Add(both, b)
    cad = _write_cad(tmp_path / "two.step", both)
    one = _mesh(_write_cad(tmp_path / "a.step", a), tmp_path / "one.vtu", 2, size=8.0)
    out, rep = tmp_path / "one.step", tmp_path / "one.json"
    code, _, err = run_cli(["morph", cad, one, "-o", out, "--report", rep], capsys)
    assert code == 0, err
    assert "no mesh covers body 2 of 2" in err
    report = json.loads(rep.read_text())
    assert report["model"]["bodies"] == 2 and report["model"]["bodies_unchanged"] == [2]
    kinds = [f["kind"] for f in report["faces"]]
    assert kinds.count("unchanged") == 6
    shape = read_step(out)
    assert count(shape, "SOLID") == 2 and count(shape, "FACE") == 12
    # The box it morphed keeps its volume (the map does), and so does the untouched one.
    assert shape_volume(shape) == pytest.approx(40 * 30 * 20 + 20 * 30 * 20, rel=1e-5)
    top = max(f["max_dist"] or 0.0 for f in report["faces"])
    assert top < 1e-3
    bothmesh = _mesh(cad, tmp_path / "both.vtu", 2, size=8.0)
    code, _, err = run_cli(["morph", cad, bothmesh, "-o", tmp_path / "both.step",
                            "--report", tmp_path / "both.json"], capsys)
    assert code == 0 and "warning" not in err, err
    report = json.loads((tmp_path / "both.json").read_text())
    assert report["model"]["bodies_unchanged"] == []
    assert "unchanged" not in [f["kind"] for f in report["faces"]]


def test_a_shell_mesh_morphs_its_open_face(tmp_path, capsys):
    """An open face (a quarter cylinder, r 20, 40 long) meshed with triangles only: the
    morph interpolates on the shell, the face stays one open face, and it lands on the
    exactly moved face far closer than the linear triangles' own field does."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.Geom import Geom_CylindricalSurface
    from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step
    from meshcad_vtk.core.field import ShellField

    surf = Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 1, 0)), 20.0)
    face = BRepBuilderAPI_MakeFace(surf, 0.0, np.pi / 2, 0.0, 40.0, 1e-7).Face()
    cad = _write_cad(tmp_path / "sheet.step", face)
    gmsh.initialize(["-noenv"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(str(cad))
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 5.0)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 5.0)
        gmsh.model.mesh.generate(2)
        gmsh.write(str(tmp_path / "sheet.msh"))
    finally:
        gmsh.finalize()
    m = meshio.read(tmp_path / "sheet.msh")
    tris = [(c.type, c.data) for c in m.cells if c.type == "triangle"]
    vtu = tmp_path / "sheet.vtu"
    meshio.write(vtu, meshio.Mesh(m.points, tris, point_data={"U": exact(m.points)}))
    out, rep = tmp_path / "sheet_m.step", tmp_path / "sheet.json"
    code, stdout, err = run_cli(["morph", cad, vtu, "-o", out, "--report", rep], capsys)
    assert code == 0, err
    report = json.loads(rep.read_text())
    assert report["model"]["valid"] and report["model"]["volume"] is None
    assert "open shell" in stdout
    shape = read_step(out)
    assert count(shape, "FACE") == 1 and count(shape, "SOLID") == 0
    from meshcad_vtk.cad.morph import face_triangles, faces_of, surface_distances

    p0, _, _ = face_triangles(face, [face], deflection=0.05)
    gap = surface_distances(faces_of(shape)[0], p0 + exact(p0))
    plain = ShellField(m.points, dict(tris), exact(m.points), recover=False)
    field_err = np.linalg.norm(plain(p0) - exact(p0), axis=1).max()
    assert gap.max() < field_err / 5, (gap.max(), field_err)


def test_the_morphed_faces_can_be_written_for_paraview(case, capsys):
    """--vtk OUT.vtm: one block per CAD face with 'deviation' (to the deformed FE
    boundary: the facets' chordal error, under the hole's sagitta) and 'face_id'; every
    written path is printed."""
    out, vtm, rep = case["dir"] / "v.step", case["dir"] / "v.vtm", case["dir"] / "v.json"
    code, stdout, err = run_cli(["morph", case["cad"], case["tet10"], "-o", out, "--vtk", vtm,
                                 "--report", rep], capsys)
    assert code == 0, err
    for p in (out, vtm, rep):
        assert f"wrote {p}" in stdout
    blocks = sorted((case["dir"] / "v").glob("face_*.vtu"))
    assert len(blocks) == 7
    for b in blocks:
        m = meshio.read(b)
        dev = m.point_data["deviation"]
        assert len(dev) == len(m.points) > 0
        assert 0.0 <= dev.max() < 6.0 * (1 - np.cos(np.pi / 7))
        assert len(np.unique(m.point_data["face_id"])) == 1
