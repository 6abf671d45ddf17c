"""CalculiX .frd results: the real ccx sample, steps, and broken files."""

import json
from pathlib import Path

import numpy as np
import pytest

from meshcad_vtk import read_fe
from meshcad_vtk.core.topology.faces import faces_from_mesh
from meshcad_vtk.errors import InputError, MeshcadWarning, MeshReadError

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"


def _row(name):
    rows = json.loads((SAMPLES / "manifest.json").read_text())["files"]
    return next(r for r in rows if r["file"] == name)


def test_reads_the_ccx_sample():
    row = _row("block_hole_ccx.frd")
    m = read_fe(SAMPLES / "block_hole_ccx.frd")
    assert m.displacement == "DISP"
    assert len(m.points) == row["nodes"]
    assert {t: len(c) for t, c in m.cells.items()} == {"tetra10": 1026}
    u = m.points - m.reference_points
    assert np.linalg.norm(u, axis=1).max() == pytest.approx(row["max_displacement"], rel=1e-5)
    # Clamped at x = 0; the same nodes as the input deck, in the same places.
    assert np.abs(u[np.isclose(m.reference_points[:, 0], 0.0)]).max() == 0.0
    with pytest.warns(MeshcadWarning, match="no displacement"):
        deck = read_fe(SAMPLES / row["source_deck"])
    np.testing.assert_allclose(np.sort(m.reference_points, axis=0), np.sort(deck.points, axis=0),
                               atol=1e-4)
    # Six planes and the hole's wall.
    assert len(faces_from_mesh(m)) == row["expected_faces"]


HEX = """    1C
    1UTEST
    2C                             8                                     1
 -1         1 0.00000E+00 0.00000E+00 0.00000E+00
 -1         2 1.00000E+00 0.00000E+00 0.00000E+00
 -1         3 1.00000E+00 1.00000E+00 0.00000E+00
 -1         4 0.00000E+00 1.00000E+00 0.00000E+00
 -1         5 0.00000E+00 0.00000E+00 1.00000E+00
 -1         6 1.00000E+00 0.00000E+00 1.00000E+00
 -1         7 1.00000E+00 1.00000E+00 1.00000E+00
 -1        17 0.00000E+00 1.00000E+00 1.00000E+00
 -3
    3C                             1                                     1
 -1         1    1    0    1
 -2         1         2         3         4         5         6         7        17
 -3
"""


def _step(n, time, ux):
    out = [f"    1PSTEP                         {n}           1           1          ",
           f"  100CL  101{time:12.5E}           8                     0    1           1",
           " -4  DISP        4    1",
           " -5  D1          1    2    1    0",
           " -5  D2          1    2    2    0",
           " -5  D3          1    2    3    0"]
    for label in (1, 2, 3, 4, 5, 6, 7, 17):
        out.append(f" -1{label:10d}{ux:12.5E}{0.0:12.5E}{0.0:12.5E}")
    out.append(" -3")
    return "\n".join(out) + "\n"


@pytest.fixture
def two_steps(tmp_path):
    p = tmp_path / "hex.frd"
    p.write_text(HEX + _step(1, 0.5, 0.1) + _step(2, 1.0, 0.2) + "9999\n")
    return p


def test_steps_select_the_disp_block(two_steps):
    last = read_fe(two_steps)
    assert last.time == pytest.approx(1.0)
    np.testing.assert_allclose(last.points[:, 0] - last.reference_points[:, 0], 0.2)
    first = read_fe(two_steps, step=0)
    assert first.time == pytest.approx(0.5)
    np.testing.assert_allclose(first.points[:, 0] - first.reference_points[:, 0], 0.1)
    assert read_fe(two_steps, step=-2).time == pytest.approx(0.5)
    with pytest.raises(InputError, match="2"):
        read_fe(two_steps, step=2)


def test_non_contiguous_labels_map_to_the_right_nodes(two_steps):
    m = read_fe(two_steps)
    hexa = m.cells["hexahedron"][0]
    # Label 17 is the eighth node: (0, 1, 1).
    np.testing.assert_allclose(m.reference_points[hexa[7]], [0, 1, 1])


@pytest.mark.parametrize("mangle,match", [
    (lambda t: t[: t.index(" -3", 200)], "truncated"),
    (lambda t: t.replace("    2C", "    XX").replace("    3C", "    YY"), "not a CalculiX"),
    (lambda t: t.replace(" -1         1    1    0    1", " -1         1   99    0    1"), "unknown"),
    (lambda t: t.replace("        17\n -3", "        18\n -3"), "labels"),
])
def test_broken_files_raise_typed_errors(tmp_path, mangle, match):
    p = tmp_path / "bad.frd"
    p.write_text(mangle(HEX + _step(1, 1.0, 0.1)))
    with pytest.raises(MeshReadError, match=match):
        read_fe(p)


def test_a_disp_block_without_its_closing_line_is_an_error(tmp_path):
    # The DISP block's -3 removed: its records would run on into the STRESS block's.
    lines = (Path(__file__).resolve().parent.parent / "sample_data" /
             "block_hole_ccx.frd").read_text().splitlines()
    disp = next(i for i, ln in enumerate(lines) if ln.startswith(" -4  DISP"))
    close = next(i for i in range(disp, len(lines)) if lines[i].startswith(" -3"))
    p = tmp_path / "unclosed.frd"
    p.write_text("\n".join(lines[:close] + lines[close + 1:]) + "\n")
    with pytest.raises(MeshReadError, match=r"DISP block at line \d+ has no closing -3"):
        read_fe(p)
