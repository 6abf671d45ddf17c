"""A hostile-input campaign on the ``meshcad`` command: corrupt bytes per format,
truncation at many offsets, compression bombs, include cycles, odd meshes, option errors,
output collisions and signals.

Every case checks what a user relies on: the exit code; on an error exactly one line on
stderr, ``meshcad: error: ...``, naming the file when the file is at fault, and no
traceback; nothing left behind (no output, no ``.meshcad-*`` temporary); and the input's
bytes unchanged.
"""

import base64
import hashlib
import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import meshio
import numpy as np
import pytest

from tests.helpers import run_cli

ROOT = Path(__file__).resolve().parent.parent


def box(n=3):
    """A tetrahedral box 20 x 10 x 10 (mm-sized, so no units warning) with a field U."""
    g = [np.linspace(0, s, n + 1) for s in (20.0, 10.0, 10.0)]
    pts = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)
    idx = np.arange(len(pts)).reshape(n + 1, n + 1, n + 1)
    c = np.stack([idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
                  idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]],
                 -1).reshape(-1, 8)
    tets = np.concatenate([c[:, [0, 1, 2, 6]], c[:, [0, 2, 3, 6]], c[:, [0, 3, 7, 6]],
                           c[:, [0, 7, 4, 6]], c[:, [0, 4, 5, 6]], c[:, [0, 5, 1, 6]]])
    u = np.column_stack([0.001 * pts[:, 0] ** 2, np.zeros(len(pts)), 0.002 * pts[:, 0]])
    return pts, tets, u


def write_box(path, **kw):
    pts, tets, u = box()
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)], point_data={"U": u}), **kw)
    return path


def inp_text(pts, tets):
    nodes = "\n".join(f"{i + 1}, {x:.6f}, {y:.6f}, {z:.6f}" for i, (x, y, z) in enumerate(pts))
    elems = "\n".join(f"{i + 1}, " + ", ".join(str(k + 1) for k in t) for i, t in enumerate(tets))
    return f"*HEADING\nbox\n*NODE\n{nodes}\n*ELEMENT, TYPE=C3D4, ELSET=ALL\n{elems}\n"


def digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest() if Path(path).is_file() else None


def check_error(code, err, expect_code, named=None, needle=None):
    assert code == expect_code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("meshcad: error: "), err
    assert "Traceback" not in err
    if named is not None:
        assert str(named) in lines[0], lines[0]
    if needle is not None:
        assert needle.lower() in lines[0].lower(), lines[0]


def listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


def no_temporaries(folder):
    return not [p for p in Path(folder).rglob(".meshcad-*")]


# --- 1. corrupt bytes, per format --------------------------------------------------------

EXTS = [".vtu", ".vtk", ".msh", ".inp", ".med", ".rmed", ".xdmf", ".frd", ".exo", ".e"]


def corrupt(kind, seed=0):
    rng = np.random.default_rng(seed)
    return {"empty": b"",
            "random": rng.integers(0, 256, 4096, dtype=np.uint8).tobytes(),
            "text": b"this is not a mesh\n" * 40,
            "zeros": bytes(4096)}[kind]


@pytest.mark.parametrize("ext", EXTS)
@pytest.mark.parametrize("kind", ["empty", "random", "text", "zeros"])
def test_corrupt_bytes_are_refused_in_one_line(kind, ext, tmp_path, capsys):
    src = tmp_path / f"bad{ext}"
    src.write_bytes(corrupt(kind, seed=EXTS.index(ext)))
    before, h = listing(tmp_path), digest(src)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.step",
                            "--report", tmp_path / "r.json"], capsys)
    check_error(code, err, 2, named=src.name)
    assert listing(tmp_path) == before and digest(src) == h


# --- 2. truncation at many offsets -------------------------------------------------------

def _cut_mid_line(data, fraction):
    """An offset near ``fraction`` of ``data`` inside a line, just after a field separator,
    so that the cut line is visibly short (a text format cannot tell a cut at a line end
    from a shorter file)."""
    at = int(len(data) * fraction)
    for sep in (b",", b" "):
        j = data.find(sep, at)
        k = data.find(b"\n", at)
        if j > 0 and (k < 0 or j < k):
            return j + 1
    return at


TRUNCATED = {
    "vtu-binary": (".vtu", dict(binary=True), False),
    "vtu-ascii": (".vtu", dict(binary=False), True),
    "msh41-binary": (".msh", dict(file_format="gmsh", binary=True), False),
    "msh22-ascii": (".msh", dict(file_format="gmsh22", binary=False), True),
    "vtk-binary": (".vtk", dict(binary=True), False),
    "inp": (".inp", None, True),
}


@pytest.mark.parametrize("fraction", [0.2, 0.45, 0.7, 0.9])
@pytest.mark.parametrize("name", list(TRUNCATED))
def test_truncated_files_are_refused_in_one_line(name, fraction, tmp_path, capsys):
    ext, kw, text = TRUNCATED[name]
    whole = tmp_path / f"whole{ext}"
    if kw is None:
        pts, tets, _ = box()
        whole.write_text(inp_text(pts, tets))
    else:
        write_box(whole, **kw)
    data = whole.read_bytes()
    cut = _cut_mid_line(data, fraction) if text else int(len(data) * fraction)
    src = tmp_path / f"cut{ext}"
    src.write_bytes(data[:cut])
    whole.unlink()
    before, h = listing(tmp_path), digest(src)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu"], capsys)
    check_error(code, err, 2, named=src.name)
    assert listing(tmp_path) == before and digest(src) == h


def _deck_with_step(pts, tets):
    return (inp_text(pts, tets) + "*BOUNDARY\n1, 1, 3\n*STEP\n*STATIC\n*CLOAD\n2, 3, 1.0\n"
            "*NODE PRINT\nU\n*END STEP\n")


@pytest.mark.parametrize("where", ["after-elements", "inside-step", "in-a-continued-line"])
def test_a_deck_cut_at_a_line_end_is_refused(where, tmp_path, capsys):
    """A cut at a line end leaves whole lines, so the deck would read as a smaller part;
    an open *STEP or a trailing continuation comma gives it away."""
    pts, tets, _ = box()
    text = _deck_with_step(pts, tets)
    if where == "after-elements":
        cut = text[:text.index("*BOUNDARY")]
        cut = cut[:cut.rindex("\n", 0, len(cut) - 1) + 1] + "*STEP\n"  # elements lost too
    elif where == "inside-step":
        cut = text[:text.index("*NODE PRINT")]
    else:
        lines = inp_text(pts, tets).splitlines()
        cut = "\n".join(lines[:-1] + [lines[-1].rsplit(",", 2)[0] + ","]) + "\n"
    src = tmp_path / "cut.inp"
    src.write_text(cut)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu"], capsys)
    check_error(code, err, 2, named=src.name, needle="truncated")
    assert listing(tmp_path) == ["cut.inp"]


def test_a_whole_deck_with_a_step_reads(tmp_path, capsys):
    pts, tets, _ = box()
    src = tmp_path / "whole.inp"
    src.write_text(_deck_with_step(pts, tets))
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu"], capsys)
    assert code == 0, err


# --- 3. bombs and cycles -----------------------------------------------------------------

def _b64_block(payload, width=8):
    """A VTK inline binary array, zlib-compressed in one block, header encoded apart."""
    comp = zlib.compress(payload, 9)
    fmt = "<QQQQ" if width == 8 else "<IIII"
    return base64.b64encode(struct.pack(fmt, 1, len(payload), len(payload), len(comp))) + \
        base64.b64encode(comp)


def vtu_bomb(path, inflated, points=50):
    """A valid-looking .vtu of 50 points whose Piece declares ``points`` and whose field U
    inflates to ``inflated`` bytes of zeros."""
    pts, tets = np.random.default_rng(0).random((50, 3)), np.array([[0, 1, 2, 3]])
    arr = lambda name, data, ncomp, typ: (  # noqa: E731
        f'<DataArray type="{typ}" Name="{name}" NumberOfComponents="{ncomp}" '
        f'format="binary">'.encode() + _b64_block(data) + b"</DataArray>")
    xml = (b'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" '
           b'byte_order="LittleEndian" header_type="UInt64" '
           b'compressor="vtkZLibDataCompressor"><UnstructuredGrid>'
           + f'<Piece NumberOfPoints="{points}" NumberOfCells="1">'.encode()
           + b"<Points>" + arr("Points", pts.tobytes(), 3, "Float64") + b"</Points>"
           + b"<Cells>" + arr("connectivity", tets.astype("<i8").tobytes(), 1, "Int64")
           + arr("offsets", np.array([4], "<i8").tobytes(), 1, "Int64")
           + arr("types", np.array([10], "u1").tobytes(), 1, "UInt8") + b"</Cells>"
           + b"<PointData>" + arr("U", bytes(inflated), 3, "Float64") + b"</PointData>"
           + b"</Piece></UnstructuredGrid></VTKFile>\n")
    path.write_bytes(xml)
    return path


def vtu_appended(path, points_declared=None):
    """A .vtu in VTK's default layout (appended raw, zlib): the box, or with a Piece
    declaring fewer points than its arrays inflate to."""
    pts, tets, u = box()
    blocks, offsets = [], []
    pos = 0
    datas = [pts.astype("<f8"), tets.astype("<i8"),
             (4 * np.arange(1, len(tets) + 1)).astype("<i8"),
             np.full(len(tets), 10, "u1"), u.astype("<f8")]
    for d in datas:
        raw = d.tobytes()
        comp = zlib.compress(raw)
        blk = struct.pack("<QQQQ", 1, len(raw), len(raw), len(comp)) + comp
        offsets.append(pos)
        blocks.append(blk)
        pos += len(blk)
    n = len(pts) if points_declared is None else points_declared
    da = lambda name, i, nc, typ: (  # noqa: E731
        f'<DataArray type="{typ}" Name="{name}" NumberOfComponents="{nc}" '
        f'format="appended" offset="{offsets[i]}"/>')
    xml = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" '
           'byte_order="LittleEndian" header_type="UInt64" '
           'compressor="vtkZLibDataCompressor"><UnstructuredGrid>'
           f'<Piece NumberOfPoints="{n}" NumberOfCells="{len(tets)}">'
           f'<PointData>{da("U", 4, 3, "Float64")}</PointData>'
           f'<Points>{da("Points", 0, 3, "Float64")}</Points>'
           f'<Cells>{da("connectivity", 1, 1, "Int64")}{da("offsets", 2, 1, "Int64")}'
           f'{da("types", 3, 1, "UInt8")}</Cells>'
           '</Piece></UnstructuredGrid><AppendedData encoding="raw">_')
    path.write_bytes(xml.encode() + b"".join(blocks) + b"</AppendedData></VTKFile>\n")
    return path


def test_vtk_appended_layout_reads(tmp_path):
    """The hand-made appended layout the bomb cases below use is a real .vtu."""
    from meshcad_vtk.io import read_fe

    mesh = read_fe(vtu_appended(tmp_path / "ok.vtu"))
    assert len(mesh.points) == len(box()[0])


def _deep_includes(folder, depth):
    pts, tets, _ = box(1)
    (folder / "i0.inp").write_text(inp_text(pts, tets))
    for k in range(1, depth + 1):
        (folder / f"i{k}.inp").write_text(f"*INCLUDE, INPUT=i{k - 1}.inp\n")
    return folder / f"i{depth}.inp"


BOMBS = {
    # (build(tmp) -> input path, needle in the one line)
    "vtu-zlib-bomb-1GiB": (lambda t: vtu_bomb(t / "bomb.vtu", 2**30), "inflates"),
    "vtu-bomb-with-matching-counts": (
        lambda t: vtu_bomb(t / "bomb.vtu", 3 * 8 * 12_000_000, points=12_000_000),
        "bomb"),
    "vtu-appended-over-its-piece": (
        lambda t: vtu_appended(t / "lie.vtu", points_declared=4), "inflates"),
    "inp-include-self": (
        lambda t: (t / "self.inp").write_text("*NODE\n1, 0, 0, 0\n*INCLUDE, INPUT=self.inp\n")
        and t / "self.inp", "include"),
    "inp-include-cycle": (
        lambda t: ((t / "b.inp").write_text("*INCLUDE, INPUT=a.inp\n"),
                   (t / "a.inp").write_text("*INCLUDE, INPUT=b.inp\n")) and t / "a.inp",
        "include"),
    "inp-includes-1500-deep": (lambda t: _deep_includes(t, 1500), "include"),
    "xdmf-missing-h5": (
        lambda t: (t / "m.xdmf").write_text(
            '<?xml version="1.0"?><Xdmf Version="3.0"><Domain><Grid Name="g">'
            '<Topology TopologyType="Tetrahedron" NumberOfElements="1">'
            '<DataItem Dimensions="1 4" Format="HDF" NumberType="Int" Precision="8">'
            'gone.h5:/cells</DataItem></Topology><Geometry GeometryType="XYZ">'
            '<DataItem Dimensions="4 3" Format="HDF" NumberType="Float" Precision="8">'
            'gone.h5:/points</DataItem></Geometry></Grid></Domain></Xdmf>')
        and t / "m.xdmf", None),
}


@pytest.mark.parametrize("name", list(BOMBS))
def test_bombs_and_cycles_are_refused_in_one_line(name, tmp_path, capsys):
    build, needle = BOMBS[name]
    src = build(tmp_path)
    before, h = listing(tmp_path), digest(src)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu"], capsys)
    check_error(code, err, 2, named=src.name, needle=needle)
    assert listing(tmp_path) == before and digest(src) == h


# --- 4. odd meshes -----------------------------------------------------------------------

def _odd(kind):
    """(points, cells) of an odd mesh; cells as meshio's list."""
    pts, tets, _ = box(2)
    t = np.array([[0, 1, 2, 3]])
    if kind == "zero-volume-tet":
        return np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0.0]]), [("tetra", t)]
    if kind == "nan-coordinate":
        p = pts.copy()
        p[5, 1] = np.nan
        return p, [("tetra", tets)]
    if kind == "inf-coordinate":
        p = pts.copy()
        p[3, 2] = np.inf
        return p, [("tetra", tets)]
    if kind == "node-out-of-range":
        c = tets.copy()
        c[0, 0] = len(pts) + 10
        return pts, [("tetra", c)]
    if kind == "points-only":
        return pts, [("vertex", np.arange(len(pts))[:, None])]
    if kind == "lines-only":
        return pts, [("line", np.column_stack([np.arange(len(pts) - 1), np.arange(1, len(pts))]))]
    if kind == "all-degenerate-tets":
        return pts, [("tetra", np.repeat(tets[:, :1], 4, axis=1))]
    raise KeyError(kind)


@pytest.mark.parametrize("kind", ["zero-volume-tet", "nan-coordinate", "inf-coordinate",
                                  "node-out-of-range", "points-only", "lines-only",
                                  "all-degenerate-tets"])
def test_odd_meshes_are_refused_in_one_line(kind, tmp_path, capsys):
    src = tmp_path / "odd.vtu"
    pts, cells = _odd(kind)
    meshio.write(src, meshio.Mesh(pts, cells))
    before, h = listing(tmp_path), digest(src)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu"], capsys)
    check_error(code, err, 2, named=src.name)
    assert listing(tmp_path) == before and digest(src) == h


def test_a_duplicated_cell_is_refused_and_says_what_to_do(tmp_path, capsys):
    pts, tets, _ = box(2)
    src = tmp_path / "dup.vtu"
    meshio.write(src, meshio.Mesh(pts, [("tetra", np.concatenate([tets, tets[:1]]))]))
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu"], capsys)
    check_error(code, err, 2, named=src.name, needle="duplicate")
    assert listing(tmp_path) == ["dup.vtu"]


def test_two_separate_blocks_give_both_bodies_faces(tmp_path, capsys):
    """Odd but meaningful: two disjoint boxes in one file. Exit 0, both bodies' faces, no
    temporary left."""
    pts, tets, u = box(2)
    far = pts + [40.0, 0, 0]
    both = np.concatenate([pts, far])
    cells = np.concatenate([tets, tets + len(pts)])
    src = tmp_path / "two.vtu"
    meshio.write(src, meshio.Mesh(both, [("tetra", cells)]))
    h = digest(src)
    rep = tmp_path / "r.json"
    code, out, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu", "--report", rep,
                              "--displacement", "none"], capsys)
    assert code == 0, err
    import json

    assert json.loads(rep.read_text())["model"]["faces"] == 12
    assert no_temporaries(tmp_path) and digest(src) == h


# --- 5. option errors --------------------------------------------------------------------

OPTION_ERRORS = [
    (["--jobs", "0"], "jobs"), (["--jobs", "x"], "jobs"), (["--jobs", "-3"], "jobs"),
    (["--degree", "0"], "degree"), (["--degree", "9"], "degree"),
    (["--tolerance", "-1"], "tolerance"), (["--tolerance", "nan"], "tolerance"),
    (["--tolerance", "0"], "tolerance"),
    (["--control-points", "1"], "control"), (["--control-points", "300"], "control"),
    (["--tolerance", "0.1", "--control-points", "8"], "tolerance"),
    (["--scale", "0"], "scale"), (["--scale", "nan"], "scale"), (["--scale", "-2"], "scale"),
    (["--step", "99"], "step"), (["--step", "x"], "step"),
    (["--displacement", "NOPE"], "NOPE"), (["--units", "km"], "units"),
    (["--schema", "ap999"], "schema"), (["--level", "1"], "level"),
    (["--feature-angle", "200"], "feature"),
    (["--face-array", "tags", "--feature-angle", "30"], "feature"),
    (["--insertion", "magic"], "insertion"), (["--bogus"], "bogus"),
]


@pytest.mark.parametrize("opts,needle", OPTION_ERRORS, ids=[" ".join(o) for o, _ in OPTION_ERRORS])
def test_option_errors_are_one_line_and_write_nothing(opts, needle, tmp_path, capsys):
    src = write_box(tmp_path / "box.vtu")
    before, h = listing(tmp_path), digest(src)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.step",
                            "--report", tmp_path / "r.json", *opts], capsys)
    check_error(code, err, 2, needle=needle)
    assert listing(tmp_path) == before and digest(src) == h


def test_a_missing_output_flag_is_one_line(tmp_path, capsys):
    src = write_box(tmp_path / "box.vtu")
    code, _, err = run_cli(["reconstruct", src], capsys)
    check_error(code, err, 2, needle="--output")


# --- 6. output collisions ----------------------------------------------------------------

def _collide(case, t, src):
    out = t / "out.step"
    return {
        "o-is-the-input": ["-o", t / "box.vtu"],
        "o-is-the-input-by-symlink": (os.symlink(src, t / "link.vtu"), ["-o", t / "link.vtu"])[1],
        "report-is-the-input": ["-o", out, "--report", src],
        "report-is-o": ["-o", out, "--report", out],
        "vtk-is-o": ["-o", t / "f.vtu", "--vtk", t / "f.vtu"],
        "vtm-folder-is-a-file": ((t / "faces").write_text("keep"),
                                 ["-o", out, "--vtk", t / "faces.vtm"])[1],
        "o-in-a-missing-folder": ["-o", t / "no" / "such" / "out.step"],
        "o-is-a-folder": ((t / "d.step").mkdir(), ["-o", t / "d.step"])[1],
        "o-has-an-unknown-type": ["-o", t / "out.txt"],
        "vtk-has-an-unknown-type": ["-o", out, "--vtk", t / "faces.png"],
    }[case]


@pytest.mark.parametrize("case", ["o-is-the-input", "o-is-the-input-by-symlink",
                                  "report-is-the-input", "report-is-o", "vtk-is-o",
                                  "vtm-folder-is-a-file", "o-in-a-missing-folder",
                                  "o-is-a-folder", "o-has-an-unknown-type",
                                  "vtk-has-an-unknown-type"])
def test_output_collisions_are_refused_before_any_work(case, tmp_path, capsys):
    src = write_box(tmp_path / "box.vtu")
    args = _collide(case, tmp_path, src)
    before = listing(tmp_path)
    hashes = {p: digest(p) for p in tmp_path.iterdir() if p.is_file()}
    code, _, err = run_cli(["reconstruct", src, *args], capsys)
    check_error(code, err, 2)
    assert listing(tmp_path) == before
    assert {p: digest(p) for p in hashes} == hashes


def _series(folder):
    pts, tets, u = box(2)
    cwd = os.getcwd()
    os.chdir(folder)  # meshio puts the .h5 beside the working folder
    try:
        with meshio.xdmf.TimeSeriesWriter("series.xdmf") as w:
            w.write_points_cells(pts, [("tetra", tets)])
            w.write_data(0.0, point_data={"U": u})
    finally:
        os.chdir(cwd)
    return folder / "series.xdmf", folder / "series.h5"


@pytest.mark.parametrize("kind", ["xdmf-h5", "inp-include"])
def test_an_output_over_a_file_the_input_reads_is_refused(kind, tmp_path, capsys):
    """The input's companions count as the input: the .h5 an .xdmf points to, the files
    an Abaqus deck includes."""
    if kind == "xdmf-h5":
        src, companion = _series(tmp_path)
    else:
        pts, tets, _ = box(2)
        companion = tmp_path / "nodes.inp"
        text = inp_text(pts, tets)
        head, elems = text.split("*ELEMENT")
        companion.write_text(head.replace("*HEADING\nbox\n", ""))
        src = tmp_path / "deck.inp"
        src.write_text("*HEADING\nbox\n*INCLUDE, INPUT=nodes.inp\n*ELEMENT" + elems)
    before, h = listing(tmp_path), digest(companion)
    code, _, err = run_cli(["reconstruct", src, "-o", tmp_path / "out.vtu",
                            "--report", companion], capsys)
    check_error(code, err, 2, needle="the input reads")
    assert listing(tmp_path) == before and digest(companion) == h


def test_a_failed_run_keeps_the_outputs_it_would_have_replaced(tmp_path, capsys, monkeypatch):
    """All or nothing: earlier outputs of the same names stay as they were when a later
    output fails (the renames happen only once every output is written)."""
    from meshcad_vtk.pipeline import Reconstruction

    src = write_box(tmp_path / "box.vtu")
    out, rep = tmp_path / "out.vtu", tmp_path / "r.json"
    out.write_text("old output")
    rep.write_text("old report")

    def fail(self, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Reconstruction, "write_report", fail)
    code, _, err = run_cli(["reconstruct", src, "-o", out, "--report", rep], capsys)
    check_error(code, err, 2, named=src.name, needle="space")
    assert out.read_text() == "old output" and rep.read_text() == "old report"
    assert no_temporaries(tmp_path)


# --- 7. signals --------------------------------------------------------------------------

def _start(tmp_path, src, out):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "meshcad_vtk.cli", "reconstruct", str(src),
                             "-o", str(out), "--vtk", str(tmp_path / "faces.vtm"),
                             "--report", str(tmp_path / "r.json"), "--jobs", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)


def _wait_for_temporary(proc, folder, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if list(Path(folder).rglob(".meshcad-*")):
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.002)
    return False


def _wait_clean(folder, timeout=10.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if no_temporaries(folder):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_a_signal_at_the_first_temporary_leaves_nothing(sig, tmp_path):
    """Killed (SIGKILL, SIGTERM) the moment its first temporary appears, the run leaves
    nothing: the watchdog removes what the process could not. Ctrl-C (SIGINT) is one line,
    exit 130."""
    src = write_box(tmp_path / "box.vtu")
    h = digest(src)
    proc = _start(tmp_path, src, tmp_path / "out.vtu")
    assert _wait_for_temporary(proc, tmp_path), proc.communicate()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGINT:
        assert proc.returncode == 130
        assert err.decode().strip().splitlines() == [f"meshcad: error: {src}: interrupted"]
    else:
        assert proc.returncode == -sig
    assert _wait_clean(tmp_path), listing(tmp_path)
    assert listing(tmp_path) == ["box.vtu"] and digest(src) == h
