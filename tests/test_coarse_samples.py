"""The two coarse samples (``sample_data/coarse/``): parts meshed as most analysts mesh
them (one uniform size, h = the smallest hole's radius: 6 to 8 segments around a hole, one
or two elements through a wall), with the exact deformed CAD faces beside them.

End to end, as a user runs it (read, reconstruct, STEP, read the STEP back), and judged
against the exact part, not against the mesh: the output must be closer to the real part
than the FE mesh it came from (bench/corpus/score.py; the README quotes these figures).
"""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # bench/ is not installed: import it from the checkout
    sys.path.insert(0, str(ROOT))

import meshcad_vtk as mc  # noqa: E402
from bench.corpus.score import score_step  # noqa: E402

COARSE = ROOT / "sample_data" / "coarse"
# (sample, input file): the plate without tags (segmentation too), the bracket tagged.
CASES = [("plate_holes_tet4", "untagged.vtu"), ("l_bracket_tet4", "tagged.msh")]


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def scored(request, tmp_path_factory):
    name, file = request.param
    case = COARSE / name
    out = tmp_path_factory.mktemp(name)
    rec = mc.reconstruct(case / file)
    rec.write_step(out / "out.step")
    (out / "report.json").write_text(json.dumps(rec.report()))
    return json.loads((case / "case.json").read_text()), rec.report(), score_step(
        case, out / "out.step", report=out / "report.json")


def test_one_valid_closed_solid_with_the_cad_faces(scored):
    case, report, s = scored
    assert report["model"]["valid"] and s["valid"] and s["closed"]
    assert s["solids"] == 1 and s["faces"] == case["cad_faces"]
    assert report["model"]["faces_failed"] == 0


def test_volume_within_one_percent_of_the_exact_part(scored):
    _, _, s = scored
    assert abs(s["volume_error"]) <= 0.01


def test_closer_to_the_real_part_than_the_mesh(scored):
    case, _, s = scored
    mesh = case["mesh"]
    # Two-sided, area-weighted, against the exact deformed faces; the mesh's own figure
    # is its boundary facets against the same faces. The targets for linear elements
    # (issue 9): MRMS at most half the mesh's, max at most 1.5x (measured 0.03x-0.07x and
    # 0.06x-0.07x).
    assert s["mrms"] <= 0.5 * mesh["mrms"]
    assert s["hausdorff"] <= 1.5 * mesh["hausdorff"]


def test_edges_within_1e4_of_the_diagonal(scored):
    _, _, s = scored
    assert s["max_edge_tolerance_rel"] <= 1e-4
