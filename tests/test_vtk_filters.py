"""The VTK filters in a plain VTK pipeline (pip vtk): FEReader -> BoundaryFaces ->
FitFaces -> STEPWriter against the command line and the library, time steps, setters,
errors that name the face, progress, the blocks -> B-rep round trip, and the notebook
function. VTK errors fail a test unless it is marked ``vtk_errors`` (tests/conftest.py).
"""

import os
import subprocess
import sys

import meshio
import numpy as np
import pytest

pytest.importorskip("vtkmodules")
pytest.importorskip("OCP")

from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
from vtkmodules.vtkCommonCore import vtkCommand  # noqa: E402
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkMultiBlockDataSet  # noqa: E402
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as SDDP  # noqa: E402

from meshcad_vtk.cad.brep import count  # noqa: E402
from meshcad_vtk.cad.step import read_step  # noqa: E402
from meshcad_vtk.cli import main  # noqa: E402
from meshcad_vtk.errors import FitError, InputError  # noqa: E402
from meshcad_vtk.pipeline import reconstruct  # noqa: E402
from meshcad_vtk.vtk import convert  # noqa: E402
from meshcad_vtk.vtk.filters import (BoundaryFaces, FEReader, FitFaces, Reconstruct,  # noqa: E402
                                     STEPWriter, WaltonRefine)

DATA = os.path.join(os.path.dirname(__file__), "..", "sample_data")
FRD = os.path.join(DATA, "block_hole_ccx.frd")
MSH = os.path.join(DATA, "l_bracket_tet4.msh")  # gmsh physical + geometrical tags


def build(path, *, resolution=3, **fit):
    reader = FEReader()
    reader.SetFileName(path)
    faces = BoundaryFaces()
    faces.SetInputConnection(reader.GetOutputPort())
    fitter = FitFaces()
    fitter.SetSamples(resolution)
    for k, v in fit.items():
        getattr(fitter, f"Set{k}")(v)
    fitter.SetInputConnection(faces.GetOutputPort())
    return reader, faces, fitter


def blocks(mb):
    out = []
    for i in range(mb.GetNumberOfBlocks()):
        out.append((mb.GetMetaData(i).Get(vtkMultiBlockDataSet.NAME()), mb.GetBlock(i),
                    convert.field_dict(mb.GetBlock(i))))
    return out


def cli_step(path, out):
    assert main(["reconstruct", str(path), "-o", str(out), "--samples", "3"]) == 0
    return read_step(out)


@pytest.fixture(scope="module", params=[FRD, MSH], ids=["frd", "msh"])
def run(request, tmp_path_factory):
    """The VTK pipeline and the library on one sample, with the STEP of each."""
    from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkStringOutputWindow

    # Module scope runs outside the per-test recorder: watch VTK errors here too.
    window = vtkStringOutputWindow()
    errors = []
    window.AddObserver(vtkCommand.ErrorEvent, lambda o, e: errors.append(window.GetOutput()))
    original = vtkOutputWindow.GetInstance()
    vtkOutputWindow.SetInstance(window)
    try:
        tmp = tmp_path_factory.mktemp("vtk")
        reader, faces, fitter = build(request.param)
        writer = STEPWriter()
        writer.SetInputConnection(fitter.GetOutputPort())
        writer.SetFileName(str(tmp / "vtk.step"))
        assert writer.Write() == 1
    finally:
        vtkOutputWindow.SetInstance(original)
    assert not errors, window.GetOutput()
    rec = reconstruct(request.param)
    return {"path": request.param, "tmp": tmp, "faces": faces, "fitter": fitter,
            "writer": writer, "mb": fitter.GetOutputDataObject(0), "rec": rec,
            "cli": cli_step(request.param, tmp / "cli.step")}


def test_face_count_and_step_match_the_command_line(run):
    rec, mb = run["rec"], run["mb"]
    assert mb.GetNumberOfBlocks() == len(rec.faces)
    names = [b[0] for b in blocks(mb)]
    assert names == [f"face_{fr.id}" for fr in rec.faces]
    # The STEP: a valid single solid, face for face the command line's.
    shape = read_step(run["tmp"] / "vtk.step")
    assert count(shape, "SOLID") == count(run["cli"], "SOLID") == 1
    assert count(shape, "FACE") == count(run["cli"], "FACE") == len(rec.faces)
    assert run["writer"].GetFaceCount() == len(rec.faces)
    result = run["writer"].GetResult()
    assert result["valid"] and result["solids"] == 1
    assert result["volume"] == pytest.approx(rec.build_brep().volume, rel=1e-9)
    # The writer keeps only the verdict, not the model or its OCCT shape.
    assert not hasattr(run["writer"], "brep") and not hasattr(run["writer"], "model")


def _point_triangle_distance(p, a, b, c):
    """Distance of each point p (q, 3) to each triangle (a, b, c) (m, 3): (q, m), by the
    textbook route (the plane, else the nearest of the three edges), independent of the
    library's closest-point code."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = p[:, None, :] - a[None]
    h = np.einsum("qmi,mi->qm", d, n)
    foot = p[:, None, :] - h[..., None] * n[None]
    inside = np.ones(h.shape, dtype=bool)
    for x, y in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("qmi,mi->qm", np.cross(y - x, foot - x[None]), n) >= 0
    best = np.where(inside, np.abs(h), np.inf)
    for x, y in ((a, b), (b, c), (c, a)):
        e = y - x
        s = np.clip(np.einsum("qmi,mi->qm", p[:, None, :] - x[None], e) / np.einsum("mi,mi->m", e, e), 0, 1)
        best = np.minimum(best, np.linalg.norm(p[:, None, :] - (x[None] + s[..., None] * e[None]), axis=2))
    return best


def test_deviation_colours_are_distances_to_the_face_mesh(run):
    """Each block's point arrays: ``chordal_deviation`` at least each sample's distance to
    the face's own triangles computed here (it is the larger of that and the facet
    point's distance to the surface), ``deviation`` its old name; ``fit_deviation``, the
    colour on Show. Their maxima are the face's report figures exactly (one code path),
    and the cell data carry the verdict."""
    from meshcad_vtk.core.model import FACE_STATUSES

    rng = np.random.default_rng(0)
    for (name, block, d), fr in zip(blocks(run["mb"]), run["rec"].faces):
        assert d["status"] == fr.status and int(d["face_id"][0]) == fr.id
        assert (d["name"] or None) == fr.name
        pd = block.GetPointData()
        chord = vtk_to_numpy(pd.GetArray("chordal_deviation"))
        fit = vtk_to_numpy(pd.GetArray("fit_deviation"))
        np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("deviation")), chord)
        assert pd.GetScalars().GetName() == "fit_deviation"
        fid = vtk_to_numpy(pd.GetArray("face_id"))
        assert len(chord) == len(fit) == block.GetNumberOfPoints() > 0 and np.all(fid == fr.id)
        pts = vtk_to_numpy(block.GetPoints().GetData())
        fp = d["face_points"].reshape(-1, 3)
        ft = d["face_triangles"].reshape(-1, 3).astype(int)
        pick = rng.choice(len(pts), min(150, len(pts)), replace=False)
        want = _point_triangle_distance(pts[pick], fp[ft[:, 0]], fp[ft[:, 1]], fp[ft[:, 2]]).min(1)
        assert np.all(chord[pick] >= want * (1 - 1e-9) - 1e-12 * run["rec"].mesh.diagonal)
        # What the view's colour bar spans is what the report says.
        assert chord.max() == d["max_dist"][0]
        assert fit.max() == pytest.approx(d["fit_max_dist"][0], rel=1e-12)
        assert 0.0 <= fit.min() and fit.max() <= chord.max() * (1 + 1e-9)
        cells = block.GetCellData()
        status = vtk_to_numpy(cells.GetArray("status"))
        ratio = vtk_to_numpy(cells.GetArray("fit_to_tolerance"))
        tol = vtk_to_numpy(cells.GetArray("tolerance"))
        assert len(status) == block.GetNumberOfCells()
        assert np.all(status == FACE_STATUSES.index(fr.status))
        np.testing.assert_allclose(tol, d["tolerance"][0])
        np.testing.assert_allclose(ratio, d["fit_max_dist"][0] / d["tolerance"][0], rtol=1e-12)
        assert (ratio[0] <= 1.0) == bool(d["tolerance_met"][0])
    names = run["mb"].GetFieldData().GetAbstractArray("status_names")
    assert [names.GetValue(i) for i in range(names.GetNumberOfValues())] == list(FACE_STATUSES)


def test_boundary_faces_output(run):
    pd = run["faces"].GetOutputDataObject(0)
    rec = run["rec"]
    fid = vtk_to_numpy(pd.GetCellData().GetArray("face_id"))
    assert sorted(set(fid.tolist())) == [fr.id for fr in rec.faces]
    bi = vtk_to_numpy(pd.GetPointData().GetArray("boundary_index"))
    np.testing.assert_array_equal(bi, np.arange(pd.GetNumberOfPoints()))
    meta = convert.field_dict(pd)
    names = meta["face_names"]
    assert [int(i) for i in meta["face_ids"]] == [fr.id for fr in rec.faces]
    assert [n or None for n in names] == [fr.name for fr in rec.faces]


def test_blocks_rebuild_the_same_brep(run, tmp_path):
    """fit_blocks -> model_from_blocks: the same faces, surfaces and B-rep."""
    rec = reconstruct(run["path"])
    from meshcad_vtk.core.model import Model
    from meshcad_vtk.pipeline import Reconstruction

    model = convert.model_from_blocks(convert.fit_blocks(rec, samples=2))
    assert type(model) is Model  # the vtk layer stays below the pipeline
    back = Reconstruction.of(model)
    assert [f.id for f in back.faces] == [f.id for f in rec.faces]
    for a, b in zip(rec.faces, back.faces):
        np.testing.assert_array_equal(a.face.points, b.face.points)
        np.testing.assert_array_equal(a.face.vertex_index, b.face.vertex_index)
        assert [list(x) for x in a.face.loops] == [list(x) for x in b.face.loops]
        assert {k: [list(c) for c in v] for k, v in a.face.neighbours.items()} == \
            {k: [list(c) for c in v] for k, v in b.face.neighbours.items()}
        np.testing.assert_array_equal(a.surface.control_points, b.surface.control_points)
        np.testing.assert_array_equal(a.surface.fit_report.uv[: len(a.face.points)],
                                      b.surface.fit_report.uv)
    ref = rec.build_brep()
    got = back.build_brep()
    assert (got.faces, got.solids, got.shells, got.valid) == (ref.faces, ref.solids, ref.shells, True)
    assert got.volume == pytest.approx(ref.volume, rel=1e-12)
    assert got.max_edge_tolerance == pytest.approx(ref.max_edge_tolerance, rel=1e-9)
    step_a = rec.write_step(tmp_path / "a.step")
    step_b = back.write_step(tmp_path / "b.step")
    assert step_a["faces"] == step_b["faces"] == len(rec.faces)
    assert step_b["max_edge_tolerance"] == pytest.approx(step_a["max_edge_tolerance"], rel=1e-9)
    ra, rb = rec.report(), back.report()
    for fa, fb in zip(ra["faces"], rb["faces"]):
        fa.pop("seconds"), fb.pop("seconds")
        assert fa == fb
    assert ra["model"] == rb["model"]


def test_pieces_split_the_faces_and_merge_to_the_serial_result(run, tmp_path):
    """Under MPI each piece fits its share, dealt by size (largest first, to the least
    loaded); the merged blocks write the same STEP."""
    from meshcad_vtk.core.model import deal

    fitter = FitFaces()
    fitter.SetSamples(2)
    fitter.SetInputConnection(run["faces"].GetOutputPort())
    parts = []
    for piece in range(2):
        fitter.UpdatePiece(piece, 2, 0)
        mb = vtkMultiBlockDataSet()
        mb.ShallowCopy(fitter.GetOutputDataObject(0))
        parts.append(mb)
    n = len(run["rec"].faces)
    filled = [[parts[p].GetBlock(i) is not None for i in range(n)] for p in range(2)]
    dealt = deal([len(fr.face.triangles) for fr in run["rec"].faces], 2)
    for p in range(2):
        assert [i for i in range(n) if filled[p][i]] == dealt[p]
    assert all(a != b for a, b in zip(*filled))  # each face on one piece
    for i in range(n):
        if parts[0].GetBlock(i) is None:
            parts[0].SetBlock(i, parts[1].GetBlock(i))
    from meshcad_vtk.cad.model import build_brep, write_step

    merged = convert.model_from_blocks(parts[0])
    for a, b in zip(merged.faces, run["rec"].faces):
        # (The chordal max is over the view's lattice, Samples 2 here: not compared.)
        assert a.deviation.fit_max_dist == pytest.approx(b.deviation.fit_max_dist, rel=1e-12)
        np.testing.assert_allclose(a.surface.control_points, b.surface.control_points,
                                   rtol=0, atol=1e-12 * run["rec"].mesh.diagonal)
    assert write_step(merged, build_brep(merged), tmp_path / "m.step")["faces"] == n


def test_walton_refine_flags_the_inserted_points(run):
    from meshcad_vtk.core.model import face_points

    refine = WaltonRefine()
    refine.SetInputConnection(run["faces"].GetOutputPort())
    refine.Update()
    out = refine.GetOutputDataObject(0)
    ins = vtk_to_numpy(out.GetPointData().GetArray("inserted"))
    fid = vtk_to_numpy(out.GetPointData().GetArray("face_id"))
    assert ins.dtype == np.uint8 and out.GetNumberOfVerts() == out.GetNumberOfPoints()
    for fr in run["rec"].faces:
        pts, flag = face_points(fr.face)
        sel = fid == fr.id
        assert sel.sum() == len(pts) and ins[sel].sum() == fr.inserted == flag.sum()
    refine.SetInsertion("none")
    refine.Update()
    out = refine.GetOutputDataObject(0)
    assert vtk_to_numpy(out.GetPointData().GetArray("inserted")).sum() == 0


def test_polydata_input_is_a_shell_with_its_face_ids(run):
    again = BoundaryFaces()
    again.SetFaceArray("face_id")
    again.SetInputConnection(run["faces"].GetOutputPort())
    again.Update()
    fid = vtk_to_numpy(again.GetOutputDataObject(0).GetCellData().GetArray("face_id"))
    assert sorted(set(fid.tolist())) == [fr.id for fr in run["rec"].faces]


# ---------------------------------------------------------------- time steps

P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
TETS = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
U = 0.01 * P[:, [1, 2, 0]]


def write_series(tmp_path, times):
    path = tmp_path / "series.xdmf"
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp_path)  # meshio puts the .h5 file in the working directory
        with meshio.xdmf.TimeSeriesWriter(str(path)) as w:
            w.write_points_cells(P, [("tetra", TETS)])
            for k, t in enumerate(times):
                w.write_data(t, point_data={"U": (k + 1) * U})
    return path


def test_reader_reports_time_steps_and_reads_the_requested_one(tmp_path):
    reader = FEReader()
    reader.SetFileName(str(write_series(tmp_path, [0.0, 0.5])))
    reader.UpdateInformation()
    info = reader.GetOutputInformation(0)
    assert list(info.Get(SDDP.TIME_STEPS())) == [0.0, 0.5]
    assert list(info.Get(SDDP.TIME_RANGE())) == [0.0, 0.5]
    assert reader.GetTimeSteps() == [0.0, 0.5]
    for t, k in ((0.5, 1), (0.0, 0), (0.3, 0), (9.0, 1)):
        reader.UpdateTimeStep(t)
        out = reader.GetOutputDataObject(0)
        pts = vtk_to_numpy(out.GetPoints().GetData())
        np.testing.assert_allclose(pts, P + (k + 1) * U, rtol=0, atol=1e-15)
        assert out.GetInformation().Get(vtkDataObject.DATA_TIME_STEP()) == [0.0, 0.5][k]
        np.testing.assert_array_equal(vtk_to_numpy(out.GetPointData().GetArray("U")), (k + 1) * U)
    assert out.GetNumberOfCells() == 2 and out.GetCellType(0) == 10  # VTK_TETRA


def test_single_state_file_reports_no_time_steps():
    reader = FEReader()
    reader.SetFileName(MSH)
    reader.UpdateInformation()
    assert not reader.GetOutputInformation(0).Has(SDDP.TIME_STEPS())


def test_reader_scale_and_displacement(tmp_path):
    path = tmp_path / "m.vtu"
    meshio.write(path, meshio.Mesh(P, [("tetra", TETS)], point_data={"U": U, "V": 2 * U}))
    reader = FEReader()
    reader.SetFileName(str(path))
    reader.SetScale(3.0)
    reader.Update()
    pts = vtk_to_numpy(reader.GetOutputDataObject(0).GetPoints().GetData())
    np.testing.assert_allclose(pts, P + 3 * U, rtol=0, atol=1e-15)
    reader.SetDisplacement("V")
    reader.Update()
    pts = vtk_to_numpy(reader.GetOutputDataObject(0).GetPoints().GetData())
    np.testing.assert_allclose(pts, P + 6 * U, rtol=0, atol=1e-15)
    assert reader.GetPointFieldNames() == ["U", "V"]


# ---------------------------------------------------------------- setters and errors

SETTERS = [
    (FEReader, "FileName", FRD, MSH, [3, "part.txt"]),
    (FEReader, "Displacement", "", "U", [None, 1.0]),
    (FEReader, "Scale", 1.0, 2.5, [0.0, -1.0, float("nan"), "2", True]),
    (BoundaryFaces, "FaceArray", "", "face_id", [None, 3]),
    (BoundaryFaces, "FeatureAngle", 30.0, 45.0, [0.0, 180.0, -5.0, float("inf"), "30"]),
    (BoundaryFaces, "CurvatureSplit", True, False, ["yes", 2, None]),
    (WaltonRefine, "Insertion", "walton", "loop", ["Walton", "", None]),
    (WaltonRefine, "Level", 0, 3, [1, -1, 2.5, "centroid"]),
    (FitFaces, "Insertion", "walton", "none", ["cubic", 1]),
    (FitFaces, "Degree", 3, 2, [0, 6, 2.0, True]),
    (FitFaces, "Tolerance", 0.0, 0.01, [-1e-3, float("nan"), "0.1"]),
    (FitFaces, "ControlPoints", 0, 8, [1, 257, -3, 4.5]),
    (FitFaces, "Samples", 0, 4, [-1, 1.5, 65]),
    (FitFaces, "Jobs", 0, 2, [-2, 1.0, "auto"]),
    (STEPWriter, "FileName", "", "out.stp", ["out.vtu", 5]),
    (STEPWriter, "Schema", "ap214", "ap242", ["AP214", "ap203"]),
    (STEPWriter, "Units", "mm", "in", ["cm", ""]),
]


@pytest.mark.parametrize("cls, prop, default, other, bad", SETTERS,
                         ids=[f"{s[0].__name__}.{s[1]}" for s in SETTERS])
def test_setters_call_modified_only_on_a_change(cls, prop, default, other, bad):
    alg = cls()
    setter, getter = getattr(alg, f"Set{prop}"), getattr(alg, f"Get{prop}")
    setter(default)
    assert getter() == default
    t0 = alg.GetMTime()
    setter(default)
    assert alg.GetMTime() == t0  # same value: no Modified()
    setter(other)
    t1 = alg.GetMTime()
    assert t1 > t0 and getter() == other
    for value in bad:
        with pytest.raises(InputError):
            setter(value)
        assert getter() == other and alg.GetMTime() == t1  # a bad value changes nothing


@pytest.mark.vtk_errors
def test_a_failing_face_is_a_vtk_error_naming_it(monkeypatch, vtk_messages, tmp_path):
    import meshcad_vtk.core.model as pl

    real = pl.fit_surface
    calls = {"n": 0}

    def flaky(points, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise FitError("synthetic failure for the test")
        return real(points, **kw)

    monkeypatch.setattr(pl, "fit_surface", flaky)
    _, faces, fitter = build(FRD)
    writer = STEPWriter()
    writer.SetInputConnection(fitter.GetOutputPort())
    writer.SetFileName(str(tmp_path / "part.step"))
    assert writer.Write() == 1  # the other faces are written
    failed = [fr for fr in fitter.model.faces if fr.status == "failed"]
    assert len(failed) == 1
    errors = [e for e in vtk_messages.errors if "fit failed" in e]
    assert len(errors) == 1
    assert f"face {failed[0].id}" in errors[0] and "synthetic failure for the test" in errors[0]
    assert "FitFaces" in errors[0]
    # The failed face keeps its block, empty, with its status and reason.
    d = {int(b[2]["face_id"][0]): b for b in blocks(fitter.GetOutputDataObject(0))}
    name, block, meta = d[failed[0].id]
    assert block.GetNumberOfPoints() == 0 and meta["status"] == "failed"
    assert "synthetic failure" in meta["reason"] and "control_points" not in meta
    assert count(read_step(tmp_path / "part.step"), "FACE") == len(fitter.model.faces) - 1


@pytest.mark.vtk_errors
def test_an_unexpected_error_keeps_its_traceback(monkeypatch, vtk_messages):
    # A bug (not a MeshcadError) reaches the user with where it happened, not only
    # "returned failure".
    import meshcad_vtk.core.topology.faces as faces_mod

    def broken(*a, **k):
        raise ZeroDivisionError("synthetic bug")

    monkeypatch.setattr(faces_mod, "partition", broken)
    reader = FEReader()
    reader.SetFileName(FRD)
    bf = BoundaryFaces()
    bf.SetInputConnection(reader.GetOutputPort())
    bf.Update()
    errors = [e for e in vtk_messages.errors if "synthetic bug" in e]
    assert len(errors) == 1
    assert "unexpected ZeroDivisionError" in errors[0] and "Traceback" in errors[0]
    assert "in broken" in errors[0]  # the frame that raised


@pytest.mark.vtk_errors
def test_a_bad_file_is_a_vtk_error_naming_it(tmp_path, vtk_messages):
    reader = FEReader()
    missing = str(tmp_path / "nothere.msh")
    reader.SetFileName(missing)
    reader.Update()
    assert any("FEReader" in e and missing in e and "no such file" in e
               for e in vtk_messages.errors)


@pytest.mark.vtk_errors
def test_fit_faces_without_face_ids_says_what_to_do(vtk_messages):
    from vtkmodules.vtkFiltersSources import vtkSphereSource

    sphere = vtkSphereSource()  # held: a connection does not keep its producer alive
    fitter = FitFaces()
    fitter.SetInputConnection(sphere.GetOutputPort())
    fitter.Update()
    assert any("face_id" in e and "BoundaryFaces" in e for e in vtk_messages.errors)


@pytest.mark.vtk_errors
def test_writer_without_a_file_name(vtk_messages, run):
    writer = STEPWriter()
    writer.SetInputConnection(run["fitter"].GetOutputPort())
    assert writer.Write() == 0
    assert any("STEPWriter" in e and "FileName" in e for e in vtk_messages.errors)


def test_progress_events(run):
    fitter = FitFaces()
    fitter.SetSamples(1)
    fitter.SetInputConnection(run["faces"].GetOutputPort())
    seen = []
    fitter.AddObserver(vtkCommand.ProgressEvent, lambda obj, event: seen.append(obj.GetProgress()))
    fitter.Update()
    assert len(seen) >= len(run["rec"].faces) + 2
    assert seen[-1] == 1.0 and all(0.0 <= p <= 1.0 for p in seen)
    assert np.all(np.diff(seen) >= 0)


def test_the_writer_shows_progress_face_by_face(run, tmp_path):
    """Building the B-rep is most of a write: the writer reports each face of it."""
    writer = STEPWriter()
    writer.SetInputConnection(run["fitter"].GetOutputPort())
    writer.SetFileName(str(tmp_path / "p.step"))
    seen = []
    writer.AddObserver(vtkCommand.ProgressEvent, lambda obj, event: seen.append(
        (obj.GetProgress(), obj.GetProgressText())))
    assert writer.Write() == 1
    faces = [t for _, t in seen if t and t.startswith("B-rep face")]
    assert len(faces) >= len(run["rec"].faces)
    fractions = [f for f, _ in seen]
    assert fractions[-1] == 1.0 and np.all(np.diff(fractions) >= 0)


def test_filters_load_no_occt_and_the_package_no_vtk():
    code = (
        "import sys\n"
        "import meshcad_vtk.vtk\n"
        "assert 'vtkmodules' not in sys.modules\n"
        "from meshcad_vtk.vtk.filters import FEReader, BoundaryFaces, FitFaces, STEPWriter\n"
        f"r = FEReader(); r.SetFileName({FRD!r})\n"
        "b = BoundaryFaces(); b.SetInputConnection(r.GetOutputPort())\n"
        "f = FitFaces(); f.SetSamples(1); f.SetInputConnection(b.GetOutputPort()); f.Update()\n"
        "w = STEPWriter(); w.SetFileName('x.step')\n"
        "assert f.GetOutputDataObject(0).GetNumberOfBlocks() == 7\n"
        "assert not any(m == 'OCP' or m.startswith('OCP.') for m in sys.modules), 'OCP loaded'\n"
        "assert 'vtk' not in sys.modules and 'paraview' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=os.path.dirname(__file__))


# ---------------------------------------------------------------- notebooks

def test_reconstruct_from_a_file_a_mesh_and_a_dataset_to_pyvista(run):
    pyvista = pytest.importorskip("pyvista")
    from meshcad_vtk import reconstruct
    from meshcad_vtk.io import read_fe

    rec = run["rec"]
    want = [fr.deviation.mrms for fr in rec.faces]
    from_file = reconstruct(run["path"], samples=1).to_pyvista()
    assert isinstance(from_file, pyvista.MultiBlock) and len(from_file) == len(rec.faces)
    assert from_file.keys() == [f"face_{fr.id}" for fr in rec.faces]
    mesh = read_fe(run["path"])
    # A grid of meshcad's own (deformed, and marked so): taken as shown, not deformed again.
    grid = pyvista.wrap(convert.unstructured_grid(mesh))
    for mb in (reconstruct(mesh, samples=1).to_pyvista(),
               reconstruct(grid, samples=1).to_pyvista(), from_file):
        got = [convert.field_dict(mb[i])["mrms"][0] for i in range(len(mb))]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
        assert "deviation" in mb[0].point_data
    with pytest.raises(InputError, match="file name, an FEMesh or a pyvista"):
        reconstruct(42)


def test_boundary_faces_applies_a_displacement_array(tmp_path):
    """Input from ParaView's own readers is undeformed, with the displacement as a point
    array: BoundaryFaces adds it (times Scale); the faces equal the deformed reader's."""
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    from meshcad_vtk.errors import InputError
    from meshcad_vtk.vtk.filters import BoundaryFaces, FEReader

    src = os.path.join(DATA, "l_bracket_tet4.vtu")
    plain = vtkXMLUnstructuredGridReader()  # VTK's reader: coordinates as in the file
    plain.SetFileName(src)
    bf = BoundaryFaces()
    bf.SetInputConnection(plain.GetOutputPort())
    bf.SetDisplacement("U")
    bf.SetScale(2.0)
    bf.Update()
    ours = FEReader()
    ours.SetFileName(src)
    ours.SetScale(2.0)
    ref = BoundaryFaces()
    ref.SetInputConnection(ours.GetOutputPort())
    ref.Update()
    a = vtk_to_numpy(bf.GetOutputDataObject(0).GetPoints().GetData())
    b = vtk_to_numpy(ref.GetOutputDataObject(0).GetPoints().GetData())
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    fa = vtk_to_numpy(bf.GetOutputDataObject(0).GetCellData().GetArray("face_id"))
    fb = vtk_to_numpy(ref.GetOutputDataObject(0).GetCellData().GetArray("face_id"))
    np.testing.assert_array_equal(fa, fb)
    with pytest.raises(InputError, match="Scale"):
        bf.SetScale(0.0)
    # Not set: detected on ParaView's undeformed input (U), never again on the reader's.
    auto = BoundaryFaces()
    auto.SetInputConnection(plain.GetOutputPort())
    auto.SetScale(2.0)
    auto.Update()
    c = vtk_to_numpy(auto.GetOutputDataObject(0).GetPoints().GetData())
    np.testing.assert_allclose(c, b, rtol=0, atol=1e-9)
    assert ref.GetDisplacement() == ""  # the reader's output was taken as shown
    # "none": the points as they are.
    bf.SetDisplacement("none")
    bf.Update()
    d = vtk_to_numpy(bf.GetOutputDataObject(0).GetPoints().GetData())
    assert np.abs(d - b).max() > 1e-3


@pytest.mark.vtk_errors
def test_messages_reach_output_messages_as_one_line(monkeypatch, vtk_messages):
    # A library warning or error written over several lines is one row in ParaView's
    # Output Messages, prefixed by the filter.
    import warnings

    import meshcad_vtk.core.topology.faces as faces_mod
    from meshcad_vtk.errors import MeshcadWarning, MeshTopologyError

    def noisy(*a, **k):
        warnings.warn("first line\n   second line", MeshcadWarning)
        raise MeshTopologyError("bad\nmesh:\n  fix it")

    monkeypatch.setattr(faces_mod, "partition", noisy)
    reader = FEReader()
    reader.SetFileName(FRD)
    bf = BoundaryFaces()
    bf.SetInputConnection(reader.GetOutputPort())
    bf.Update()
    errors = [e for e in vtk_messages.errors if "fix it" in e]
    warns = [w for w in vtk_messages.warnings if "second line" in w]
    assert len(errors) == 1 and "BoundaryFaces: bad mesh: fix it" in errors[0]
    assert "\n" not in errors[0].strip()
    assert len(warns) == 1 and "first line second line" in warns[0]
    assert "\n" not in warns[0].strip()


def test_reconstruct_filter_is_the_chain_in_one(run):
    """Reconstruct on the reader's output gives BoundaryFaces -> FitFaces' blocks: the
    same names, samples, nets and figures."""
    reader = FEReader()
    reader.SetFileName(run["path"])
    one = Reconstruct()
    one.SetSamples(3)
    one.SetInputConnection(reader.GetOutputPort())
    one.Update()
    got, want = blocks(one.GetOutputDataObject(0)), blocks(run["mb"])
    assert [g[0] for g in got] == [w[0] for w in want]
    for (_, gb, gd), (_, wb, wd) in zip(got, want):
        np.testing.assert_array_equal(vtk_to_numpy(gb.GetPoints().GetData()),
                                      vtk_to_numpy(wb.GetPoints().GetData()))
        for key in ("control_points", "knots_u", "knots_v", "fit_max_dist", "max_dist"):
            np.testing.assert_array_equal(gd[key], wd[key])
        assert gd["status"] == wd["status"]
    assert one.GetFaceArray() == "" and one.GetFeatureAngle() == run["faces"].GetFeatureAngle()


def test_a_displacement_on_the_readers_deformed_output_is_refused():
    """The reader's output is deformed already: naming its field again would move the
    part twice, so it is an error naming both; (auto) takes it as shown."""
    ours = FEReader()
    ours.SetFileName(MSH.replace(".msh", ".vtu"))
    ours.Update()
    with pytest.raises(InputError, match="already deformed by 'U'.*adding 'U' would move"):
        convert.fe_mesh(ours.GetOutputDataObject(0), displacement="U")
    shown = convert.fe_mesh(ours.GetOutputDataObject(0))
    np.testing.assert_array_equal(shown.points, convert.fe_mesh(
        ours.GetOutputDataObject(0), displacement="none").points)


def test_the_writers_step_header_names_meshcad_and_the_input(run):
    """FILE_NAME and FILE_DESCRIPTION: the input file and meshcad's version, as the
    command line writes them, no OCCT placeholders for author and organisation."""
    from meshcad_vtk import __version__

    for path in (run["tmp"] / "vtk.step", run["tmp"] / "cli.step"):
        text = path.read_text()
        header = text[: text.index("ENDSEC;")]
        source = os.path.basename(run["path"])
        assert f"'B-rep fitted by meshcad {__version__} from {source}'" in header
        assert f"FILE_NAME('{source}'" in header and f"'meshcad {__version__}'" in header
        assert "'Author'" not in header and "('Open CASCADE')" not in header


def test_face_array_choices_put_tags_first_in_natural_order():
    """What the panel's Face Array list offers: gmsh's tags, other integer arrays, then
    the cell sets, face_2 before face_10; float arrays are no face ids."""
    reader = FEReader()
    reader.SetFileName(MSH)
    reader.Update()
    bf = BoundaryFaces()
    bf.SetInputConnection(reader.GetOutputPort())
    bf.UpdateInformation()
    sets = [f"cell_set:face_{i}" for i in range(1, 15)] + ["cell_set:solid"]
    assert bf.GetFaceArrayChoices() == ["gmsh:physical", "gmsh:geometrical"] + sets
    from vtkmodules.vtkCommonDataModel import vtkPolyData

    pd = vtkPolyData()
    for name, values in (("face_10", np.arange(3)), ("face_2", np.arange(3)),
                         ("T", np.zeros(3)), ("gmsh:geometrical", np.arange(3))):
        arr = convert._vtk_array(values, name)
        pd.GetCellData().AddArray(arr)
    assert convert.face_array_choices(pd) == ["gmsh:geometrical", "face_2", "face_10"]
    assert convert.face_array_choices(None) == []
