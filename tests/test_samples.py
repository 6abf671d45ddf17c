"""The committed FE samples in sample_data/: present, small, readable, tagged as promised.

``sample_data/manifest.json`` (written by ``sample_data/make_samples.py``) lists each file
with its element counts, CAD face count and largest displacement; these tests check the
files against it. Regenerating the samples needs gmsh and scikit-fem and is not for CI:
that test runs only with MESHCAD_REGEN=1.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from meshcad_vtk.core.topology.boundary import boundary_surface
from meshcad_vtk.core.topology.faces import faces_from_mesh
from meshcad_vtk.errors import MeshcadWarning
from meshcad_vtk.io import read_fe

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
MANIFEST = SAMPLES / "manifest.json"
MAX_BYTES = 1_000_000


def _manifest() -> dict:
    return json.loads(MANIFEST.read_text())


def _rows(pred=lambda r: True) -> list:
    if not MANIFEST.exists():
        return []
    return [r for r in _manifest()["files"] if pred(r)]


def _ids(rows):
    return [r["file"] for r in rows]


ALL = _rows()
READABLE = _rows(lambda r: r["readable_by_read_fe"])
TAGGED = _rows(lambda r: r["readable_by_read_fe"] and r["tagged"])
MSH = _rows(lambda r: r["file"].endswith(".msh"))
FRD = _rows(lambda r: r["file"].endswith(".frd"))


def _read(row):
    return read_fe(SAMPLES / row["file"])


def _frd_block(path: Path, header: str) -> np.ndarray:
    """(n, 3) values of the first ASCII .frd block whose header line starts with
    ``header`` (' -1' record lines: I10 id then 3 x E12.5 in fixed columns)."""
    rows, inside = [], False
    for line in path.read_text().splitlines():
        if line.startswith(header):
            inside = True
        elif inside and line.startswith(" -1"):
            rows.append([float(line[13 + 12 * i:25 + 12 * i]) for i in range(3)])
        elif inside and line.startswith(" -3"):
            break
    return np.array(rows)


def test_manifest_lists_the_two_parts_in_both_orders():
    assert MANIFEST.exists(), "run sample_data/make_samples.py to create the samples"
    rows = _manifest()["files"]
    for part in ("pipe_bend", "l_bracket"):
        orders = {r["order"] for r in rows if r["part"] == part and r["readable_by_read_fe"]}
        assert orders == {1, 2}, part
    for r in rows:
        assert r["units"] == "mm"
        assert r["expected_faces"] >= 7


@pytest.mark.parametrize("row", ALL, ids=_ids(ALL))
def test_file_exists_and_is_small(row):
    path = SAMPLES / row["file"]
    assert path.is_file()
    size = path.stat().st_size
    assert 0 < size < MAX_BYTES
    assert size == row["bytes"]


@pytest.mark.parametrize("row", READABLE, ids=_ids(READABLE))
def test_reads_with_displacement_detected(row):
    mesh = _read(row)
    assert mesh.displacement == "U"
    assert mesh.reference_points is not None
    assert mesh.points.shape == (row["nodes"], 3)
    counts = {t: len(c) for t, c in mesh.volume_cells.items()}
    assert counts == row["volume_cells"]
    surface = {t: len(c) for t, c in mesh.surface_cells.items()}
    assert surface == row["surface_cells"]
    u = np.linalg.norm(mesh.points - mesh.reference_points, axis=1)
    assert u.max() == pytest.approx(row["max_displacement"], abs=2e-6)
    # Small deformation: 1-3 % of the part's size, as make_samples.py promises.
    diag = np.linalg.norm(np.ptp(mesh.reference_points, axis=0))
    assert 0.01 <= u.max() / diag <= 0.03


@pytest.mark.parametrize("row", TAGGED, ids=_ids(TAGGED))
def test_tagged_files_give_the_cad_face_count(row):
    mesh = _read(row)
    face_array = row["face_array"] if row["face_array"] == "face_id" else None
    faces = faces_from_mesh(mesh, face_array=face_array)
    assert len(faces) == row["expected_faces"]
    # Ids are the gmsh surface tags 1..n, and every boundary triangle is in one face.
    assert sorted(f.id for f in faces) == list(range(1, row["expected_faces"] + 1))
    n_boundary = len(boundary_surface(mesh).triangles)
    assert sum(len(f.triangles) for f in faces) == n_boundary


@pytest.mark.parametrize("row", MSH, ids=_ids(MSH))
def test_boundary_conditions_hold_in_msh(row):
    mesh = _read(row)
    (tri_type,) = row["surface_cells"]
    tris = mesh.cells[tri_type]
    geo = mesh.cell_data["gmsh:geometrical"][tri_type]
    u = mesh.points - mesh.reference_points
    clamped = np.unique(tris[np.isin(geo, row["clamped_faces"])])
    loaded = np.unique(tris[np.isin(geo, row["loaded_faces"])])
    assert len(clamped) > 10 and len(loaded) > 10
    assert np.abs(u[clamped]).max() == 0.0
    # The loaded face moves along the traction, by a good share of the largest motion.
    along = u[loaded] @ np.asarray(row["traction_direction"])
    assert along.mean() > 0.5 * row["max_displacement"]


@pytest.mark.parametrize("row", FRD, ids=_ids(FRD))
def test_calculix_result_has_a_displacement_block(row):
    path = SAMPLES / row["file"]
    nodes = _frd_block(path, "    2C")
    disp = _frd_block(path, " -4  DISP")
    assert nodes.shape == disp.shape == (row["nodes"], 3)
    assert np.isfinite(disp).all()
    umax = float(np.linalg.norm(disp, axis=1).max())
    assert math.isclose(umax, row["max_displacement"], rel_tol=1e-6)
    # Clamped at x = 0; the pull on x = 40 stretches the block in +x.
    lo, hi = nodes[:, 0].min(), nodes[:, 0].max()
    assert np.abs(disp[np.isclose(nodes[:, 0], lo)]).max() == 0.0
    assert (disp[np.isclose(nodes[:, 0], hi), 0] > 0).all()
    # The deck is an Abaqus-style input: read_fe reads its (undeformed) mesh.
    assert (SAMPLES / row["source_deck"]).stat().st_size < MAX_BYTES
    with pytest.warns(MeshcadWarning, match="no displacement field"):
        deck = read_fe(SAMPLES / row["source_deck"])
    assert len(deck.points) == row["nodes"]
    assert {t: len(c) for t, c in deck.volume_cells.items()} == row["volume_cells"]
    assert np.allclose(deck.points, nodes, atol=1e-4 * hi)


@pytest.mark.regen  # collected only with MESHCAD_REGEN=1 (tests/conftest.py)
def test_regenerate_matches_committed(tmp_path):
    script = SAMPLES / "make_samples.py"
    subprocess.run([sys.executable, str(script), "--out", str(tmp_path)], check=True,
                   capture_output=True, text=True, timeout=600)
    new = json.loads((tmp_path / "manifest.json").read_text())
    old = _manifest()
    by_name = {r["file"]: r for r in new["files"]}
    assert set(by_name) >= {r["file"] for r in old["files"] if r["readable_by_read_fe"]}
    for r in old["files"]:
        if r["file"] not in by_name:
            continue  # the CalculiX sample is skipped where ccx is missing
        n = by_name[r["file"]]
        # The CAD face count depends on the geometry only, not on the gmsh version.
        assert n["expected_faces"] == r["expected_faces"]
        assert n["bytes"] < MAX_BYTES
        if all(new[k] == old[k] for k in ("gmsh", "meshio", "scikit_fem")):
            assert n["volume_cells"] == r["volume_cells"]
            assert (tmp_path / r["file"]).read_bytes() == (SAMPLES / r["file"]).read_bytes()
