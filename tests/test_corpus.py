"""The randomized corpus (``bench/corpus``): its generator and scorer, tested for real.

Nothing here depends on how well meshcad reconstructs: the scorer is fed the exact CAD
(or a deliberately scaled copy) and the FE mesh, whose figures are known in advance.
Cases are built in quick mode (coarse meshes, coarser truth) to keep the file under a
minute.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # bench/ is not installed: import it from the checkout
    sys.path.insert(0, str(ROOT))

import gmsh  # noqa: E402

from bench.corpus import deform  # noqa: E402
from bench.corpus.families import FAMILIES  # noqa: E402
from bench.corpus.make import make_case, plan  # noqa: E402
from bench.corpus.run import subset  # noqa: E402
from bench.corpus.score import Closest, Truth, score_step  # noqa: E402
from bench.corpus.targets import evaluate  # noqa: E402


def _make(root, family, index=0, seed=7, **overrides):
    r = make_case(root, seed, index, family, quick=True, overrides=overrides)
    assert r["status"] == "ok", r["attempts"]
    return Path(root) / r["id"]


@pytest.fixture(scope="module")
def tube(tmp_path_factory):
    """A deformed tube (curved faces), hexahedra or tetrahedra as drawn."""
    return _make(tmp_path_factory.mktemp("tube"), "tube", fraction=0.05)


@pytest.fixture(scope="module")
def still_cone(tmp_path_factory):
    """A cone frustum with no deformation: its cad.step is the exact answer."""
    return _make(tmp_path_factory.mktemp("cone"), "cone", fraction=0.0)


def test_same_seed_same_files(tmp_path):
    a = _make(tmp_path / "a", "pipe_bend", index=3, seed=11)
    b = _make(tmp_path / "b", "pipe_bend", index=3, seed=11)
    for name in ("case.json", "tagged.msh", "cad.step", "deformed.inp"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    c = _make(tmp_path / "c", "pipe_bend", index=3, seed=12)
    assert json.loads((c / "case.json").read_text())["params"] != \
        json.loads((a / "case.json").read_text())["params"]


def test_plan_is_stratified_and_subset_deterministic():
    fams = [f for _, f in plan(0, 3 * len(FAMILIES))]
    assert all(fams.count(f) == 3 for f in FAMILIES)
    cases = [dict(id=f"{i:03d}_{f}", family=f) for i, f in plan(0, 100)]
    pick = subset(cases, 20)
    assert pick == subset(cases, 20)
    counts = {f: sum(c["family"] == f for c in pick) for f in FAMILIES}
    assert max(counts.values()) - min(counts.values()) <= 1


def test_displacement_from_case_json_equals_msh_field(tube):
    case = json.loads((tube / "case.json").read_text())
    m = meshio.read(tube / "tagged.msh")
    u = deform.displacement(m.points, case)
    diag = case["truth"]["diagonal"]
    assert np.abs(u - m.point_data["U"]).max() <= 1e-12 * diag
    assert np.linalg.norm(u, axis=1).max() == pytest.approx(
        case["deformation"]["max_displacement"], rel=1e-6)
    # phi is invertible and the bound on grad u held where it was drawn.
    assert case["deformation"]["max_gradient"] < deform.MAX_GRADIENT
    back = deform.inverse(m.points + u, case)
    assert np.abs(back - m.points).max() <= 1e-9 * diag


def test_untagged_and_inp_carry_the_deformed_nodes(tube):
    m = meshio.read(tube / "tagged.msh")
    deformed = m.points + m.point_data["U"]
    v = meshio.read(tube / "untagged.vtu")
    assert not v.point_data and not v.cell_data
    assert {c.type for c in v.cells} <= {"tetra", "tetra10", "hexahedron", "hexahedron20"}
    from scipy.spatial import cKDTree

    d, _ = cKDTree(deformed).query(v.points)
    assert d.max() <= 1e-9 * np.ptp(deformed, axis=0).max()
    from meshcad_vtk.io import read_fe

    with pytest.warns(Warning, match="no displacement"):  # it is already deformed
        inp = read_fe(tube / "deformed.inp")
    d, _ = cKDTree(deformed).query(inp.points)
    assert d.max() <= 1e-8 * np.ptp(deformed, axis=0).max()


def test_truth_lies_on_the_deformed_cad(tube):
    """Truth nodes mapped back by phi^-1 sit on their undeformed CAD faces; so do the
    triangle centroids, to the recorded chord error."""
    t = Truth(tube)
    case = t.case
    back = deform.inverse(t.points, case)
    gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        gmsh.model.add("check")
        FAMILIES[case["family"]].build(case["params"])
        for k, tag in enumerate(t.face_tags):
            tris = t.triangles[t.triangle_face == tag]
            nodes = np.unique(tris)
            foot = np.asarray(gmsh.model.getClosestPoint(2, int(tag), back[nodes].ravel())[0])
            d = np.linalg.norm(foot.reshape(-1, 3) - back[nodes], axis=1)
            assert d.max() <= 1e-6 * t.diagonal, f"face {tag}: nodes {d.max():.3g} off"
            cen = deform.inverse(t.points[tris].mean(1), case)
            foot = np.asarray(gmsh.model.getClosestPoint(2, int(tag), cen.ravel())[0])
            d = np.linalg.norm(foot.reshape(-1, 3) - cen, axis=1)
            chord = t.arrays["chord_max"][k]
            assert d.max() <= 1.5 * chord + 1e-6 * t.diagonal, (tag, d.max(), chord)
    finally:
        gmsh.finalize()
    # Its own error floor is small against what is being measured.
    assert case["truth"]["chord_max_rel"] < 0.2 * case["mesh"]["hausdorff_rel"]


def test_exact_volume_of_undeformed_blocks(tmp_path):
    folder = _make(tmp_path, "two_blocks", fraction=0.0, element="hex8")
    case = json.loads((folder / "case.json").read_text())
    want = [float(np.prod(case["params"][k])) for k in ("first", "second")]
    assert case["truth"]["body_volume"] == pytest.approx(want, rel=1e-12)
    assert case["body_faces"] == [6, 6]
    # The hexahedral mesh of a box is exact too.
    assert case["mesh"]["volume"] == pytest.approx(sum(want), rel=1e-12)
    assert case["mesh"]["mrms_rel"] < 1e-6


def test_scoring_the_exact_cad_gives_the_truth_floor(still_cone):
    t = Truth(still_cone)
    s = score_step(still_cone, still_cone / "cad.step", truth=t)
    assert s["valid"] and s["closed"] and s["solids"] == 1
    assert s["faces"] == t.case["cad_faces"] and s["body_faces"] == t.case["body_faces"]
    assert abs(s["volume_error"]) < 1e-6
    floor = t.case["truth"]["chord_max_rel"]
    # Both sides sample the same exact faces: the distances are the two samplings' chords.
    assert s["mrms_rel"] <= floor
    assert s["hausdorff_rel"] <= 2 * floor + 1e-5
    assert s["segmentation"] > 0.999
    assert s["max_edge_tolerance_rel"] < 1e-6
    # The mesh is farther from the part than the exact CAD.
    assert t.case["mesh"]["mrms_rel"] > 5 * s["mrms_rel"]
    # A run with this output would pass the accuracy and volume targets.
    run = dict(exit=0, report=dict(valid=True, faces_failed=0), score=s)
    got = evaluate(t.case, "msh", run)
    assert all(v["ok"] for v in got.values()), got


def test_scoring_a_scaled_solid_reports_its_volume_error(still_cone, tmp_path):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Pnt, gp_Trsf

    from meshcad_vtk.cad.step import read_step, write_step

    shape = read_step(still_cone / "cad.step")
    trsf = gp_Trsf()
    trsf.SetScale(gp_Pnt(0, 0, 0), 1.01)
    scaled = BRepBuilderAPI_Transform(shape, trsf, True).Shape()
    path = tmp_path / "scaled.step"
    write_step(scaled, str(path))
    s = score_step(still_cone, path)
    assert s["volume_error"] == pytest.approx(1.01 ** 3 - 1, abs=1e-5)
    run = dict(exit=0, report=dict(valid=True, faces_failed=0), score=s)
    assert not evaluate(s and Truth(still_cone).case, "msh", run)["vol1%"]["ok"]


def test_mesh_error_falls_as_h_squared(tmp_path):
    """Linear facets on a curved face: the mesh's MRMS against the exact sphere ~ h^2."""
    hs, errs = [], []
    for k, f in enumerate((0.6, 0.42, 0.3)):
        # The same sphere (seed, index) at three element sizes.
        folder = _make(tmp_path / str(k), "sphere", fraction=0.0, element="tet4",
                       mesh_factor=f)
        case = json.loads((folder / "case.json").read_text())
        hs.append(case["h"])
        errs.append(case["mesh"]["mrms"])
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.6 < slope < 2.4, (hs, errs, slope)


def test_closest_is_exact_on_uneven_triangulations():
    from meshcad_vtk.core.topology.geometry import TriangleMesh

    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 10, (200, 3))
    tri = rng.integers(0, 200, (300, 3))
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    q = rng.uniform(-1, 11, (2000, 3))
    d, _ = Closest(pts, tri).nearest(q)
    ref = TriangleMesh(pts, tri).closest(q, k=len(tri))[0]
    assert np.abs(d - ref).max() < 1e-12


def test_ci_floors_fail_a_target_that_passes_fewer_runs():
    from bench.corpus.__main__ import below_floors

    summary = {"tagged": {"passed": 9, "n": 10}, "vol1%": {"passed": 12, "n": 20}}
    assert below_floors(summary, {"tagged": 9, "vol1%": 12}) == []
    low = below_floors(summary, {"tagged": 10, "seg": 1})
    # A target that no run reached counts as 0 passes.
    assert low == ["seg: 0 runs pass, the floor is 1", "tagged: 9 runs pass, the floor is 10"]


def test_faces_of_one_surface_count_once(tmp_path):
    """A slot's end disk is cut at its circle's seam: 11 CAD faces, 10 surfaces (no mesh
    shows the seam); a cone frustum's faces are all distinct surfaces."""
    from bench.corpus.score import cad_surfaces

    slot = _make(tmp_path, "slot", fraction=0.0)
    case = json.loads((slot / "case.json").read_text())
    assert case["cad_faces"] == 11
    assert cad_surfaces(slot / "cad.step") == 10
    cone = _make(tmp_path, "cone", index=1, fraction=0.0)
    assert cad_surfaces(cone / "cad.step") == json.loads((cone / "case.json").read_text())["cad_faces"]
    # The untagged face-count target takes the surfaces; the tagged input keeps the faces.
    run = dict(exit=0, report=dict(valid=True, faces_failed=0),
               score=dict(faces=10, cad_surfaces=10, segmentation=1.0))
    from bench.corpus.targets import _face_count
    assert _face_count(case, "vtu", run)[0]
    assert not _face_count(case, "vtu", dict(run, score=dict(run["score"], faces=11)))[0]
