"""B-rep and STEP on the shipped samples: valid closed solids, the CAD face count, the
volume, face names and edge tolerances as OCCT reads the file back."""

import json
import os
import re

import numpy as np
import pytest

pytest.importorskip("OCP")

from meshcad_vtk.cad.brep import count  # noqa: E402
from meshcad_vtk.cad.step import read_step  # noqa: E402
from meshcad_vtk.cli import main  # noqa: E402
from meshcad_vtk.pipeline import reconstruct  # noqa: E402

HERE = os.path.dirname(__file__)
DATA = os.path.join(HERE, "..", "sample_data")

# (file, CAD faces of the part the mesh came from).
SAMPLES = [
    ("l_bracket_tet4.msh", 14),
    ("l_bracket_tet10.msh", 14),
    ("pipe_bend_tet4.msh", 13),
    ("pipe_bend_tet10.msh", 13),
    ("block_hole_ccx.frd", 7),
    ("exact_block_tet4.msh", 8),
]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = {}
    folder = tmp_path_factory.mktemp("step")
    for name, _ in SAMPLES:
        rec = reconstruct(os.path.join(DATA, name))
        rec.build_brep()
        path = folder / (os.path.splitext(name)[0] + ".step")
        rec.write_step(path)
        out[name] = (rec, path)
    return out


@pytest.mark.parametrize("name,n_faces", SAMPLES)
def test_sample_is_one_valid_closed_solid(built, name, n_faces):
    rec, path = built[name]
    m = rec.report()["model"]
    assert m["valid"] is True, m["problems"]
    assert (m["solids"], m["shells"], m["faces"]) == (1, 0, n_faces)
    assert all(f.status != "failed" for f in rec.faces)
    # Volume of the solid against the deformed mesh's (divergence theorem).
    assert abs(m["volume"] / m["mesh_volume"] - 1.0) < 0.01
    # The file as OCCT reads it back.
    shape = read_step(path)
    assert count(shape, "SOLID") == 1 and count(shape, "FACE") == n_faces
    # A tight B-rep: measured on the file as read back (import healing included).
    assert 0 < m["max_edge_tolerance"] <= 1e-4 * rec.mesh.diagonal


def test_step_faces_carry_fe_names_and_header(built):
    rec, path = built["l_bracket_tet4.msh"]
    text = open(path, encoding="ascii", errors="replace").read()
    names = re.findall(r"ADVANCED_FACE\('([^']*)'", text)
    expected = sorted(f.name or f"face_{f.id}" for f in rec.faces)
    assert sorted(names) == expected
    assert "meshcad" in text.split("ENDSEC;")[0]
    assert "l_bracket_tet4.msh" in text.split("ENDSEC;")[0]
    assert "AUTOMOTIVE_DESIGN" in text


def test_schema_and_units(tmp_path):
    rec = reconstruct(os.path.join(DATA, "block_hole_ccx.frd"))
    rec.write_step(tmp_path / "a.step", schema="ap242", units="m")
    text = (tmp_path / "a.step").read_text(errors="replace")
    assert "AP242" in text.upper() or "MANAGED_MODEL_BASED_3D_ENGINEERING" in text.upper()
    assert re.search(r"SI_UNIT\(\$,\.METRE\.\)", text)
    assert not re.search(r"SI_UNIT\(\.MILLI\.,\.METRE\.\)", text)


def test_schema_and_units_in_a_fresh_process(tmp_path):
    # OCCT registers the STEP settings when its controller starts: set before that (the
    # first write of a process), they were dropped, and the file was mm and AP214.
    import subprocess
    import sys

    out = tmp_path / "fresh.step"
    run = subprocess.run([sys.executable, "-m", "meshcad_vtk.cli", "reconstruct",
                          os.path.join(DATA, "block_hole_ccx.frd"), "-o", str(out),
                          "--units", "m", "--schema", "ap242"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    text = out.read_text(errors="replace")
    assert "AP242" in text.upper() and re.search(r"SI_UNIT\(\$,\.METRE\.\)", text)


def test_units_in_any_order_in_one_process_and_in_the_report(tmp_path):
    # The STEP read-back check reads in the unit written: after a mm write, an m write in
    # the same process read back 1000 times larger and failed every face's area check.
    rec = reconstruct(os.path.join(DATA, "block_hole_ccx.frd"))
    for units in ("mm", "m", "in", "mm"):
        out = rec.write_step(tmp_path / f"{units}.step", units=units)
        assert not out["changed"], units
        assert rec.report()["units"] == units


def test_cli_step_vtm_report_and_jobs_give_the_same_geometry(tmp_path):
    src = os.path.join(DATA, "block_hole_ccx.frd")
    outs = {}
    for jobs in (1, 2):
        step = tmp_path / f"j{jobs}.step"
        rep = tmp_path / f"j{jobs}.json"
        vtm = tmp_path / f"j{jobs}.vtm"
        assert main(["reconstruct", src, "-o", str(step), "--report", str(rep),
                     "--vtk", str(vtm), "--jobs", str(jobs)]) == 0
        r = json.loads(rep.read_text())
        outs[jobs] = r
        assert r["model"]["valid"] and r["model"]["solids"] == 1
        for key in ("valid", "solids", "shells", "faces", "max_edge_tolerance", "volume"):
            assert key in r["model"]
        for f in r["faces"]:
            for key in ("id", "points", "inserted", "control_net", "mean_dist", "mrms",
                        "max_dist", "tolerance_met", "seconds", "status", "reason"):
                assert key in f
        assert set(r["timings"]) >= {"read", "faces", "insertion", "fit", "brep", "step"}
        blocks = re.findall(r'file="([^"]+)"', vtm.read_text())
        assert len(blocks) == 7 and all((tmp_path / b).is_file() for b in blocks)
    a, b = outs[1], outs[2]
    for fa, fb in zip(a["faces"], b["faces"]):
        assert fa["id"] == fb["id"] and fa["control_net"] == fb["control_net"]
        assert fa["max_dist"] == fb["max_dist"] and fa["mrms"] == fb["mrms"]
    assert a["model"]["volume"] == b["model"]["volume"]


def test_open_shell_is_a_result_not_a_failure(tmp_path):
    """A single patch (no closed shell) gives an open shell/face and exit code 0."""
    import meshio

    n = 12
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), 0.1 * np.sin(3 * x.ravel()) * y.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tris = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    src = tmp_path / "patch.vtu"
    meshio.write(src, meshio.Mesh(pts, [("triangle", tris)]))
    rep = tmp_path / "patch.json"
    code = main(["reconstruct", str(src), "-o", str(tmp_path / "patch.step"), "--report", str(rep)])
    assert code == 0
    m = json.loads(rep.read_text())["model"]
    assert m["solids"] == 0 and m["faces"] == 1 and m["valid"]
    assert count(read_step(tmp_path / "patch.step"), "FACE") == 1


def test_two_bodies_give_two_solids(tmp_path):
    import meshio

    from meshcad_vtk.io import read_fe

    m = read_fe(os.path.join(DATA, "block_hole_ccx.frd"))
    pts = np.concatenate([m.points, m.points + np.array([200.0, 0, 0])])
    cells = []
    for ctype, data in m.cells.items():
        cells.append((ctype, np.concatenate([data, data + len(m.points)])))
    src = tmp_path / "two.vtu"
    meshio.write(src, meshio.Mesh(pts, cells))
    rep = tmp_path / "two.json"
    assert main(["reconstruct", str(src), "-o", str(tmp_path / "two.step"), "--report", str(rep)]) == 0
    model = json.loads(rep.read_text())["model"]
    assert model["solids"] == 2 and model["valid"]
    assert count(read_step(tmp_path / "two.step"), "SOLID") == 2


@pytest.mark.parametrize("mesh_file", ["exact_block_tet4.msh", "exact_block_tet10.msh"])
def test_step_surface_is_close_to_the_exact_deformed_faces(tmp_path, mesh_file):
    """Issue 3: against an exactly known deformation, the STEP faces (read back, trimmed,
    triangulated by OCCT inside their trims) are within MRMS 2e-4 and max 2e-3 of the
    diagonal of the exact deformed CAD faces."""
    import sys

    from OCP.BRep import BRep_Tool

    from meshcad_vtk.cad.step import read_step_faces, triangulate_face

    sys.path.insert(0, HERE)
    from test_exact import ExactError, exact_error, load_exact

    manifest = json.load(open(os.path.join(DATA, "manifest.json")))
    part = next(p for p in manifest["exact"]["parts"]
                if any(r["file"] == mesh_file for r in p["meshes"]))
    exact = load_exact(part)
    rec = reconstruct(os.path.join(DATA, mesh_file))
    rec.write_step(tmp_path / "exact.step")
    _, faces = read_step_faces(tmp_path / "exact.step")
    by_name = {(fr.name or f"face_{fr.id}"): fr for fr in rec.faces}
    assert sorted(n for n, _ in faces) == sorted(by_name)
    diag = rec.mesh.diagonal
    total = ExactError(0, 0, 0, 0, 0, 0)
    for name, face in faces:
        fr = by_name[name]
        # The file's surface is ours: the projector may use our point inversion.
        g = BRep_Tool.Surface_s(face)
        u, v = np.meshgrid(np.linspace(0.05, 0.95, 5), np.linspace(0.05, 0.95, 5))
        ours = fr.surface.evaluate(u.ravel(), v.ravel())
        theirs = np.array([[g.Value(a, b).X(), g.Value(a, b).Y(), g.Value(a, b).Z()]
                           for a, b in zip(u.ravel(), v.ravel())])
        assert np.abs(ours - theirs).max() < 1e-9 * diag
        p, t = triangulate_face(face, deflection=1e-4 * diag)
        total = total + exact_error(p, t, lambda q: fr.surface.project(q)[2], *exact[fr.id])
    assert total.mrms <= 2e-4 * diag
    assert total.max_dist <= 2e-3 * diag


def test_to_cadquery_casts_the_brep(monkeypatch):
    """cadquery is optional (its OCP links VTK); the adapter hands it our OCCT shape."""
    import sys
    import types

    seen = {}
    fake = types.ModuleType("cadquery")
    fake.Shape = types.SimpleNamespace(cast=lambda s: seen.setdefault("shape", s))
    monkeypatch.setitem(sys.modules, "cadquery", fake)
    rec = reconstruct(os.path.join(DATA, "block_hole_ccx.frd"))
    shape = rec.to_cadquery()
    assert shape is rec.brep.shape and count(shape, "SOLID") == 1
    monkeypatch.setitem(sys.modules, "cadquery", None)
    from meshcad_vtk.errors import MeshcadError

    with pytest.raises(MeshcadError, match="pip install cadquery"):
        rec.to_cadquery()


def test_a_face_the_kernel_cannot_build_is_reported_and_the_rest_written(tmp_path, monkeypatch):
    import meshcad_vtk.cad.brep as brep_mod
    from meshcad_vtk.errors import KernelError

    real = brep_mod._make_face

    def flaky(b, face, *args):
        if face.id == 3:
            raise KernelError("simulated kernel failure")
        return real(b, face, *args)

    monkeypatch.setattr(brep_mod, "_make_face", flaky)
    rep = tmp_path / "r.json"
    step = tmp_path / "o.step"
    code = main(["reconstruct", os.path.join(DATA, "block_hole_ccx.frd"), "-o", str(step),
                 "--report", str(rep)])
    assert code == 3
    r = json.loads(rep.read_text())
    bad = [f for f in r["faces"] if f["status"] == "failed"]
    assert [f["id"] for f in bad] == [3] and "simulated kernel failure" in bad[0]["reason"]
    assert r["model"]["solids"] == 0 and r["model"]["shells"] == 1 and r["model"]["faces"] == 6
    assert count(read_step(step), "FACE") == 6


def test_a_face_the_kernel_cannot_build_on_one_base_is_refitted_on_the_next(tmp_path, monkeypatch):
    """The kernel refuses face 3 on the base it was first fitted on: the B-rep refits it on
    its next base, and the model is a valid solid again, the face's report saying why."""
    import meshcad_vtk.cad.brep as brep_mod
    from meshcad_vtk.errors import KernelError

    real = brep_mod._make_face
    first = {}

    def refuses_first_base(b, face, surface, *args):
        base = first.setdefault(face.id, surface.fit_report.base)
        if face.id == 3 and surface.fit_report.base == base:
            raise KernelError("simulated kernel failure")
        return real(b, face, surface, *args)

    monkeypatch.setattr(brep_mod, "_make_face", refuses_first_base)
    rep = tmp_path / "r.json"
    code = main(["reconstruct", os.path.join(DATA, "block_hole_ccx.frd"), "-o",
                 str(tmp_path / "o.step"), "--report", str(rep)])
    r = json.loads(rep.read_text())
    assert code == 0 and r["model"]["valid"] and r["model"]["solids"] == 1
    face = next(f for f in r["faces"] if f["id"] == 3)
    assert face["status"] != "failed" and face["base"] != first[3]
    assert f"the {first[3]} one failed (B-rep: simulated kernel failure)" in face["note"]
    assert all(not f["note"] for f in r["faces"] if f["id"] != 3)
    # The refit still meets the face's nodes within the mesh's own chordal error.
    assert face["fit_max_dist"] <= face["chordal_max_dist"]


def test_reconstruct_takes_its_options_once_and_checks_them_first(tmp_path):
    import meshcad_vtk
    from meshcad_vtk import FitOptions
    from meshcad_vtk.errors import InputError

    # A typo fails before the (missing) file is read: options are checked first.
    with pytest.raises(InputError, match="unknown option.*tolerence"):
        meshcad_vtk.reconstruct(tmp_path / "missing.msh", tolerence=0.1)
    with pytest.raises(InputError, match="degree \\+ 1 = 4"):
        meshcad_vtk.reconstruct(tmp_path / "missing.msh", control_points=3)
    path = os.path.join(DATA, "block_hole_ccx.frd")
    # The options reach every face: a fixed net, in the report as given.
    rec = meshcad_vtk.reconstruct(path, FitOptions(control_points=6, insertion="none"))
    assert [f.surface.fit_report.control_net for f in rec.faces if f.ok] == \
        [(6, 6)] * len([f for f in rec.faces if f.ok]) and rec.failed == []
    assert all(f.inserted == 0 for f in rec.faces)
    opts = rec.report()["options"]
    assert opts["control_points"] == 6 and opts["insertion"] == "none"
    assert opts == FitOptions(control_points=6, insertion="none").as_dict()
    # Overrides win over the options object.
    rec2 = meshcad_vtk.reconstruct(path, {"control_points": 6}, control_points=7)
    assert {f.surface.fit_report.control_net for f in rec2.faces} == {(7, 7)}
    assert rec.surfaces == [f.surface for f in rec.faces]


def test_a_gap_makes_the_model_invalid_and_blames_its_face(tmp_path, capsys, monkeypatch):
    """A surface moved off its edge curves by 1% of the diagonal: OCCT's own check may
    pass (the edges get wide tolerances), but the model check does not."""
    import meshcad_vtk.cad.model as cad_model
    import meshcad_vtk.core.model as model_mod
    from meshcad_vtk.cad.model import EDGE_TOLERANCE_LIMIT

    path = os.path.join(DATA, "block_hole_ccx.frd")
    rec = reconstruct(path)
    # No refit: it would fit the face afresh, without the gap this test makes; and the
    # edges stay on the nodes' curves (moved onto where the surfaces meet, they would
    # follow the shifted face and close the gap: test_edges_follow_where_the_surfaces_meet).
    monkeypatch.setattr(cad_model, "BREP_RETRIES", 0)
    monkeypatch.setattr(cad_model, "meet_chains", lambda chains, fits, **kw: chains)
    victim = rec.faces[2]
    shift = 0.01 * rec.mesh.diagonal
    victim.surface.control_points = victim.surface.control_points + shift * np.array([0, 0, 1.0])
    brep = rec.build_brep()
    assert not brep.valid
    assert any("edge tolerance" in p for p in brep.problems)
    assert victim.status == "failed" and "B-rep check" in victim.reason
    assert victim in rec.failed and rec.report()["model"]["faces_failed"] >= 1
    assert brep.max_edge_tolerance > EDGE_TOLERANCE_LIMIT * rec.mesh.diagonal
    # Through the command line the same gap is exit 3, with the file still written.
    real = model_mod.fit_face

    def moved(face, options, **kw):
        fr = real(face, options, **kw)
        if fr.id == victim.id and fr.surface is not None:
            fr.surface.control_points = fr.surface.control_points + shift * np.array([0, 0, 1.0])
        return fr

    monkeypatch.setattr(model_mod, "fit_face", moved)
    step = tmp_path / "gap.step"
    # One process: the patched fit_face lives in this one only.
    code = main(["reconstruct", path, "-o", str(step), "--report", str(tmp_path / "r.json"),
                 "--jobs", "1"])
    capsys.readouterr()
    report = json.loads((tmp_path / "r.json").read_text())
    assert code == 3 and step.exists() and report["model"]["valid"] is False


def test_edges_follow_where_the_surfaces_meet(monkeypatch):
    """A coarse plate (6 to 8 segments round its holes): each sparse face's net cannot
    follow the nodes' edge curve exactly, so the curves move to where the surfaces meet
    (core/edges.meet_chains), and the edge tolerances shrink (measured 5.4e-5 -> 3.9e-6
    of the diagonal)."""
    import meshcad_vtk.cad.model as cad_model

    path = os.path.join(DATA, "coarse", "plate_holes_tet4", "tagged.msh")
    met = reconstruct(path).build_brep()
    monkeypatch.setattr(cad_model, "meet_chains", lambda chains, fits, **kw: chains)
    raw = reconstruct(path).build_brep()
    assert met.valid and raw.valid
    assert met.max_edge_tolerance < 0.25 * raw.max_edge_tolerance


def test_a_gap_that_sewing_opens_makes_the_model_invalid():
    """Every face meets its own edges, but the sewn model has a wide edge (sewing merged
    two edges far apart): still a gap, so the model is invalid and a face is blamed."""
    from meshcad_vtk.cad.model import EDGE_TOLERANCE_LIMIT, check_model

    rec = reconstruct(os.path.join(DATA, "exact_block_tet4.msh"))
    brep = rec.build_brep()
    assert brep.valid, brep.problems
    limit = EDGE_TOLERANCE_LIMIT * rec.mesh.diagonal
    assert max(f.max_edge_tolerance for f in brep.faces_built.values()) < limit
    brep.max_edge_tolerance = 2.0 * limit
    problems = check_model(rec, brep)
    assert problems and "edge tolerance" in problems[0] and not brep.valid
    assert len(rec.failed) == 1 and "sewn" in rec.failed[0].reason


def test_the_volume_check_takes_the_fitted_faces_signed_volume_into_account(monkeypatch):
    """The solids' volume against the mesh's plus what the fitted faces explain."""
    import meshcad_vtk.cad.model as cad_model
    from meshcad_vtk.cad.model import VOLUME_SLACK, check_model
    from meshcad_vtk.core.model import mesh_volume

    rec = reconstruct(os.path.join(DATA, "exact_block_tet4.msh"))
    brep = rec.build_brep()
    assert brep.valid, brep.problems
    mesh_vol = mesh_volume(rec.faces)
    explained = mesh_vol + sum(f.deviation.volume_change for f in rec.faces)
    # The round and the hole: the fit adds at the round and takes at the hole, so the
    # solid's volume is the explained one far closer than the mesh's.
    assert abs(brep.volume - explained) < 0.2 * VOLUME_SLACK * mesh_vol
    assert abs(brep.volume - explained) < abs(brep.volume - mesh_vol)
    # A solid 2% too large beyond that is caught, and a face blamed.
    # (OCCT's measure of it is off: the sampled surfaces and their Richardson limit are
    # consulted, and neither explains it.)
    brep.volume = explained * (1 + 4 * VOLUME_SLACK)
    monkeypatch.setattr(cad_model, "_remeasure", lambda brep, reference: brep.volume)
    problems = check_model(rec, brep)
    assert problems and "volume" in problems[0] and not brep.valid
    assert len(rec.failed) == 1 and "area" in rec.failed[0].reason


def test_a_whole_torus_is_one_face_with_two_seams_and_a_valid_solid():
    """A torus (no tag splits it) is one B-rep face on a surface periodic both ways, its
    two seams its only edges: one valid solid near the exact torus' volume."""
    from helpers import torus_mesh
    from meshcad_vtk.core.topology.mesh import FEMesh

    major, minor = 3.0, 1.0
    pts, tri = torus_mesh(32, 16, major, minor)
    rec = reconstruct(FEMesh(points=pts, cells={"triangle": tri}))
    assert len(rec.faces) == 1 and rec.faces[0].surface.periodic == (True, True)
    brep = rec.build_brep()
    assert brep.valid and brep.solids == 1 and brep.shells == 0 and brep.faces == 1
    assert brep.max_edge_tolerance < 1e-6 * major
    exact = 2.0 * np.pi ** 2 * major * minor ** 2
    facets = pts[tri]
    mesh_volume = np.einsum("ij,ij->i", facets[:, 0], np.cross(facets[:, 1], facets[:, 2])).sum() / 6
    assert abs(brep.volume / exact - 1.0) < 0.25 * abs(mesh_volume / exact - 1.0)


def test_a_whole_sphere_is_one_face_on_natural_bounds_and_a_valid_solid():
    """A closed face with no border (a sphere: no tag splits it) becomes one B-rep face
    with its seam and two degenerate pole edges, one valid solid whose volume is the
    volume the fitted surface bounds (sampled over its mesh) and near the exact sphere's;
    the model's volume is the Gauss rule nearer that."""
    from meshcad_vtk.cad.brep import shape_volume
    from meshcad_vtk.cad.model import _sampled

    from helpers import icosphere
    from meshcad_vtk.core.topology.mesh import FEMesh

    v, f = icosphere(3)
    r = 10.0
    rec = reconstruct(FEMesh(points=r * v, cells={"triangle": f}))
    assert len(rec.faces) == 1 and rec.faces[0].face.closed
    brep = rec.build_brep()
    assert brep.valid and brep.solids == 1 and brep.shells == 0 and brep.faces == 1
    assert brep.max_edge_tolerance < 1e-6 * r
    exact = 4.0 / 3.0 * np.pi * r ** 3
    _, sampled = _sampled(rec)
    assert abs(brep.volume - sampled) <= abs(shape_volume(brep.shape) - sampled)
    assert abs(brep.volume - sampled) < 5e-3 * exact
    # Closer to the sphere than the mesh's own facets (volume 1.2% short of it).
    mesh_volume = np.einsum("ij,ij->i", r * v[f[:, 0]], np.cross(r * v[f[:, 1]], r * v[f[:, 2]])).sum() / 6
    assert abs(brep.volume / exact - 1.0) < 0.25 * abs(mesh_volume / exact - 1.0)




def test_a_face_read_back_with_another_area_is_reported():
    """The STEP check compares each named face's area as built and as read back."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.gp import gp_Pln

    from meshcad_vtk.cad.step import _changed

    small = BRepBuilderAPI_MakeFace(gp_Pln(), 0.0, 1.0, 0.0, 1.0).Face()
    large = BRepBuilderAPI_MakeFace(gp_Pln(), 0.0, 1.0, 0.0, 1.05).Face()
    assert _changed([(small, "a")], [("a", small)]) == []
    (name, built, read), = _changed([(small, "a")], [("a", large)])
    assert name == "a" and abs(built - 1.0) < 1e-9 and abs(read - 1.05) < 1e-9
    # Unnamed or ambiguous faces are not compared.
    assert _changed([(small, "a")], [("a", large), ("a", small)]) == []


def test_a_trimmed_face_reaching_beyond_its_mesh_is_blamed():
    """A face whose trimmed B-rep face covers more than its mesh (here: half its mesh
    taken away after the build) reaches beyond what its fit and edges explain."""
    from dataclasses import replace

    from helpers import box_grid, hex_to_tets
    from meshcad_vtk.cad.model import _check_reach
    from meshcad_vtk.core.topology.mesh import FEMesh

    pts, hexes = box_grid((4, 4, 4), (4.0, 4.0, 4.0))
    rec = reconstruct(FEMesh(points=pts, cells={"tetra": hex_to_tets(pts, hexes)}))
    brep = rec.build_brep()
    assert brep.valid
    built = [f for f in rec.faces if f.ok]
    assert _check_reach(rec, brep, built, rec.chains) == []
    f = built[0]
    c = f.face.points[f.face.triangles].mean(axis=1)
    axis = int(np.argmax(np.ptp(c, axis=0)))
    keep = c[:, axis] < np.median(c[:, axis])
    f.face = replace(f.face, triangles=f.face.triangles[keep])
    problems = _check_reach(rec, brep, [f], rec.chains)
    assert len(problems) == 1 and f.status == "failed" and "reaches" in f.reason


def _kuhn_block(n, lo, hi):
    """Conforming tetrahedra of an n[0] x n[1] x n[2] grid of cubes over [lo, hi]: points,
    tets, and each tet's cube index (i, j, k)."""
    g = [np.linspace(lo[d], hi[d], n[d] + 1) for d in range(3)]
    x, y, z = np.meshgrid(*g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange(len(pts)).reshape(n[0] + 1, n[1] + 1, n[2] + 1)
    c = np.stack([idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
                  idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]],
                 -1).reshape(-1, 8)
    cube = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    tets = np.concatenate([c[:, [0, 1, 2, 6]], c[:, [0, 2, 3, 6]], c[:, [0, 3, 7, 6]],
                           c[:, [0, 7, 4, 6]], c[:, [0, 4, 5, 6]], c[:, [0, 5, 1, 6]]])
    return pts, tets, np.tile(cube, (6, 1))


@pytest.mark.parametrize("with_core", [False, True])
def test_a_cavity_is_an_inner_shell_of_one_solid(tmp_path, with_core):
    # A 6 x 4 x 4 block of 5 mm cubes with the middle 2 x 2 x 2 cubes left out (a void);
    # with_core: a separately meshed block fills the void (nodes coincident, not shared),
    # as an air box around a conductor.
    import meshio

    pts, tets, cube = _kuhn_block((6, 4, 4), (0, 0, 0), (30, 20, 20))
    void = np.all((cube >= [2, 1, 1]) & (cube <= [3, 2, 2]), axis=1)
    tets = tets[~void]
    if with_core:
        p2, t2, _ = _kuhn_block((2, 2, 2), (10, 5, 5), (20, 15, 15))
        tets = np.vstack([tets, t2 + len(pts)])
        pts = np.vstack([pts, p2])
    src = tmp_path / "void.vtu"
    meshio.write(src, meshio.Mesh(pts, [("tetra", tets)]))
    rec = reconstruct(str(src), displacement="none")
    b = rec.build_brep()
    m = rec.report()["model"]
    assert b.valid and m["cavities"] == 1 and m["shells"] == 0
    assert m["solids"] == (2 if with_core else 1)
    expect = 30 * 20 * 20 - (0 if with_core else 10 * 10 * 10)
    assert abs(b.volume - expect) < 1e-4 * expect


def test_a_box_a_billion_across_is_a_valid_solid(tmp_path):
    # Vertex tolerances follow the model's size: at 1e9, OCCT's fixed 1e-7 is below the
    # rounding of a curve's end, and MakeEdge failed on every edge.
    import meshio

    pts, tets, _ = _kuhn_block((4, 2, 2), (0, 0, 0), (2e9, 1e9, 1e9))
    src = tmp_path / "huge.vtu"
    meshio.write(src, meshio.Mesh(pts, [("tetra", tets)]))
    rec = reconstruct(str(src), displacement="none")
    b = rec.build_brep()
    assert b.valid and b.solids == 1 and b.faces == 6 and not rec.failed
    assert abs(b.volume - 2e27) < 1e-5 * 2e27


def test_a_model_below_occts_precision_fails_with_a_reason_not_a_traceback(tmp_path, capsys):
    # A box 5e-7 across: OCCT's fixed precision (1e-7) is no longer small against it.
    import meshio

    pts, tets, _ = _kuhn_block((4, 2, 2), (0, 0, 0), (4e-7, 2e-7, 2e-7))
    src = tmp_path / "tiny.vtu"
    meshio.write(src, meshio.Mesh(pts, [("tetra", tets)]))
    code = main(["reconstruct", str(src), "-o", str(tmp_path / "tiny.step"),
                 "--displacement", "none"])
    out, err = capsys.readouterr()
    assert code in (2, 3) and "Traceback" not in err
    if code == 3:
        assert "FAILED" in out and "valid=False" in out
    else:
        assert err.strip().splitlines()[-1].startswith("meshcad: error:")


def test_a_thin_plate_whose_flat_faces_have_ten_loops_is_one_valid_solid(tmp_path, capsys):
    """Issue 10's thin coil: two flat faces with ten loops each (an outer border and nine
    holes), one element through the 1 mm wall, coarse tet4, untagged. Each face once,
    one valid solid, the volume of the exact part (the field keeps volumes)."""
    import gmsh
    import meshio

    gmsh.initialize(["-noenv"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        occ = gmsh.model.occ
        plate = occ.addBox(0, 0, 0, 100, 40, 1.0)
        holes = [occ.addCylinder(8 + 9.5 * i, 20, -1, 0, 0, 3, 3.0) for i in range(9)]
        occ.cut([(3, plate)], [(3, h) for h in holes])
        occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 2.5)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 2.5)
        gmsh.model.mesh.generate(3)
        gmsh.write(str(tmp_path / "coil.msh"))
    finally:
        gmsh.finalize()
    m = meshio.read(tmp_path / "coil.msh")
    x = m.points
    u = np.column_stack([0 * x[:, 0], 0 * x[:, 0], 0.002 * (x[:, 0] - 50) ** 2])
    src = tmp_path / "coil.vtu"
    meshio.write(src, meshio.Mesh(x, [(c.type, c.data) for c in m.cells if c.type == "tetra"],
                                  point_data={"U": u}))
    rep = tmp_path / "r.json"
    code = main(["reconstruct", str(src), "-o", str(tmp_path / "coil.step"), "--report", str(rep)])
    capsys.readouterr()
    assert code == 0
    model = json.loads(rep.read_text())["model"]
    assert model["valid"] and model["solids"] == 1 and model["faces"] == 15
    assert model["faces_failed"] == 0
    exact = 100 * 40 * 1.0 - 9 * np.pi * 3.0 ** 2
    assert model["volume"] == pytest.approx(exact, rel=0.005)
