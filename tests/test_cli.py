"""The meshcad command: outputs, report schema, exit codes, bad inputs."""

import json
import os

import meshio
import numpy as np
import pytest

from meshcad_vtk import __version__
from meshcad_vtk.cli import main
from meshcad_vtk.errors import FitError


def box_mesh(n=4, size=(2.0, 1.0, 1.0)):
    """A structured tetrahedral box with a smooth displacement field U."""
    g = [np.linspace(0, s, n + 1) for s in size]
    x, y, z = np.meshgrid(*g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange(len(pts)).reshape(n + 1, n + 1, n + 1)
    c = np.stack([idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
                  idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]], -1).reshape(-1, 8)
    # Kuhn's six tetrahedra around the 0-6 diagonal: conforming between neighbours.
    tets = np.concatenate([c[:, [0, 1, 2, 6]], c[:, [0, 2, 3, 6]], c[:, [0, 3, 7, 6]],
                           c[:, [0, 7, 4, 6]], c[:, [0, 4, 5, 6]], c[:, [0, 5, 1, 6]]])
    u = np.column_stack([0.01 * pts[:, 0] ** 2, np.zeros(len(pts)), 0.02 * pts[:, 0] * pts[:, 1]])
    return pts, tets, u


@pytest.fixture
def box_vtu(tmp_path):
    pts, tets, u = box_mesh()
    path = tmp_path / "box.vtu"
    meshio.write(path, meshio.Mesh(pts, [("tetra", tets)], point_data={"U": u}))
    return path


def run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_reconstruct_writes_samples_and_report(box_vtu, tmp_path, capsys):
    out, rep = tmp_path / "faces.vtu", tmp_path / "report.json"
    code, stdout, _ = run(["reconstruct", box_vtu, "-o", out, "--report", rep], capsys)
    assert code == 0, stdout
    report = json.loads(rep.read_text())
    assert report["model"]["faces"] == 6 and report["model"]["faces_failed"] == 0
    assert report["displacement"] == "U"
    # The figures against what the box gives by hand: 4 x 4 cells per side, so every face
    # has 5 x 5 nodes and 32 triangles, and Walton adds one point per triangle.
    pts, tets, u = box_mesh()
    deformed = pts + u
    for face in report["faces"]:
        assert face["points"] == 25 and face["inserted"] == 32
        assert face["status"] in ("ok", "tolerance_missed")
        # Two-sided figures: the mean is below the larger RMS, which is below the max.
        assert 0 <= face["mean_dist"] <= face["mrms"] <= face["max_dist"]
        # A box face bent by a quadratic field: the fit follows the mesh closely.
        assert face["max_dist"] < 1e-3
        assert face["tolerance_met"] == (face["status"] == "ok")
    # The deformed volume, from the tetrahedra themselves.
    e = deformed[tets]
    vol = np.einsum("ij,ij->i", e[:, 1] - e[:, 0],
                    np.cross(e[:, 2] - e[:, 0], e[:, 3] - e[:, 0])).sum() / 6.0
    assert report["model"]["mesh_volume"] == pytest.approx(vol, rel=1e-12)
    assert report["model"]["diagonal"] == pytest.approx(np.linalg.norm(np.ptp(deformed, 0)))
    assert report["options"]["insertion"] == "walton" and report["options"]["degree"] == 3
    m = meshio.read(out)
    assert set(m.point_data) >= {"deviation", "face_id"}
    assert set(np.unique(m.point_data["face_id"])) == {f["id"] for f in report["faces"]}
    assert np.all(m.point_data["deviation"] >= 0)
    # Outputs are readable by others, as a plain open() would make them.
    assert os.stat(out).st_mode & 0o044


def bad_file(tmp_path, kind):
    p = tmp_path / f"bad_{kind}.vtu"
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "garbage":
        p.write_bytes(b"this is not a mesh\n" * 10)
    elif kind == "truncated":
        pts, tets, u = box_mesh()
        meshio.write(p, meshio.Mesh(pts, [("tetra", tets)], point_data={"U": u}))
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2])
    elif kind == "nan":
        pts, tets, u = box_mesh()
        pts[3, 1] = np.nan
        meshio.write(p, meshio.Mesh(pts, [("tetra", tets)], point_data={"U": u}))
    elif kind == "nocells":
        pts, _, u = box_mesh()
        meshio.write(p, meshio.Mesh(pts, [("vertex", np.arange(len(pts))[:, None])]))
    elif kind == "missing":
        pass
    return p


@pytest.mark.parametrize("ext", [".vtu", ".step"])
@pytest.mark.parametrize("kind", ["empty", "garbage", "truncated", "nan", "nocells", "missing"])
def test_bad_input_files_exit_2_with_one_line(kind, ext, tmp_path, capsys):
    src = bad_file(tmp_path, kind)
    out = tmp_path / f"out{ext}"
    code, _, err = run(["reconstruct", src, "-o", out], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshcad: error:")
    assert src.name in lines[0]
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("opts,needle", [
    (["--displacement", "NOPE"], "NOPE"),
    (["--scale", "0"], "scale"),
    (["--scale", "nan"], "scale"),
    (["--tolerance", "-1"], "tolerance"),
])
@pytest.mark.parametrize("ext", [".vtu", ".step"])
def test_bad_options_exit_2(opts, needle, ext, box_vtu, tmp_path, capsys):
    out = tmp_path / f"out{ext}"
    report = tmp_path / "r.json"
    code, _, err = run(["reconstruct", box_vtu, "-o", out, "--report", report, *opts], capsys)
    assert code == 2 and needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() and not report.exists()


def test_unwritable_outputs_exit_2(box_vtu, tmp_path, capsys):
    code, _, err = run(["reconstruct", box_vtu, "-o", tmp_path / "nowhere" / "out.vtu"], capsys)
    assert code == 2 and "nowhere" in err
    folder = tmp_path / "adir"
    folder.mkdir()
    out = tmp_path / "out.vtu"
    code, _, err = run(["reconstruct", box_vtu, "-o", out, "--report", folder], capsys)
    assert code == 2 and "folder" in err and not out.exists()
    code, _, err = run(["reconstruct", box_vtu, "-o", tmp_path / "out.iges"], capsys)
    assert code == 2 and ".step" in err and "out.iges" in err
    code, _, err = run(["reconstruct", box_vtu, "-o", tmp_path / "o.step", "--vtk",
                        tmp_path / "o.png"], capsys)
    assert code == 2 and ".vtm" in err and not (tmp_path / "o.step").exists()
    # A "folder" that is a file (CI runs as root, which may write to read-only folders).
    blocker = tmp_path / "plain_file"
    blocker.write_text("x")
    code, _, err = run(["reconstruct", box_vtu, "-o", blocker / "o.step"], capsys)
    assert code == 2 and "cannot write" in err and "plain_file" in err


def test_an_option_out_of_range_is_one_line_and_exit_2(box_vtu, tmp_path, capsys):
    # The range is the options object's (one text for the API and the command line).
    code, _, err = run(["reconstruct", box_vtu, "-o", tmp_path / "o.vtu", "--samples", "0"],
                       capsys)
    assert code == 2 and err.strip() == ("meshcad: error: samples must be an integer from 1 "
                                         "to 64, got 0.")
    assert not (tmp_path / "o.vtu").exists()
    # Text that is not a number at all is argparse's.
    with pytest.raises(SystemExit) as exc:
        main(["reconstruct", str(box_vtu), "-o", str(tmp_path / "o.vtu"), "--samples", "x"])
    assert exc.value.code == 2


def test_a_failing_face_gives_exit_3_and_the_rest(box_vtu, tmp_path, capsys, monkeypatch):
    import meshcad_vtk.core.model as pl

    real = pl.fit_surface
    calls = {"n": 0}

    def flaky(points, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise FitError("synthetic failure for the test")
        return real(points, **kw)

    monkeypatch.setattr(pl, "fit_surface", flaky)
    out, rep = tmp_path / "faces.vtu", tmp_path / "report.json"
    code, stdout, _ = run(["reconstruct", box_vtu, "-o", out, "--report", rep], capsys)
    assert code == 3
    report = json.loads(rep.read_text())
    failed = [f for f in report["faces"] if f["status"] == "failed"]
    assert len(failed) == 1 and "synthetic failure" in failed[0]["reason"]
    assert report["model"]["faces_ok"] == 5 and out.exists()
    assert "FAILED" in stdout


@pytest.mark.parametrize("case", ["output-is-input", "report-is-input", "report-is-output",
                                  "vtk-is-output", "vtm-folder-is-report"])
def test_outputs_that_collide_are_refused_before_any_work(case, box_vtu, tmp_path, capsys):
    step, report, vtm = tmp_path / "out.step", tmp_path / "r.json", tmp_path / "faces.vtm"
    args = {"output-is-input": ["-o", box_vtu.with_suffix(".vtu")],
            "report-is-input": ["-o", step, "--report", box_vtu],
            "report-is-output": ["-o", step, "--report", step],
            "vtk-is-output": ["-o", tmp_path / "o.vtu", "--vtk", tmp_path / "o.vtu"],
            "vtm-folder-is-report": ["-o", step, "--vtk", vtm, "--report", tmp_path / "faces"],
            }[case]
    before = box_vtu.read_bytes()
    code, out, err = run(["reconstruct", box_vtu, *args], capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshcad: error:") and "too" in lines[0]
    assert box_vtu.read_bytes() == before
    assert not step.exists() and not report.exists() and not vtm.exists()


def test_warnings_are_one_line_each_after_the_run(tmp_path, capsys):
    # No displacement field: a warning naming the file, no source line, no install path.
    pts, tets, _ = box_mesh()
    src = tmp_path / "plain.vtu"
    meshio.write(src, meshio.Mesh(pts, [("tetra", tets)]))
    code, out, err = run(["reconstruct", src, "-o", tmp_path / "o.vtu"], capsys)
    assert code == 0
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and all(ln.startswith("meshcad: warning: ") for ln in lines)
    assert any(str(src) in ln and "no displacement field" in ln for ln in lines)
    assert "MeshcadWarning" not in err and "site-packages" not in err and ".py:" not in err


def test_an_error_is_the_only_line_even_after_warnings(tmp_path, capsys, monkeypatch):
    # The read warns (no displacement field), then the B-rep fails: one line, naming the
    # file, and nothing written.
    from meshcad_vtk.errors import KernelError
    from meshcad_vtk.pipeline import Reconstruction

    def fail(self):
        raise KernelError("no face could be built (6 failed; the commonest reason: x).")

    monkeypatch.setattr(Reconstruction, "build_brep", fail)
    pts, tets, _ = box_mesh()
    src = tmp_path / "plain.vtu"
    meshio.write(src, meshio.Mesh(pts, [("tetra", tets)]))
    out = tmp_path / "o.step"
    code, _, err = run(["reconstruct", src, "-o", out], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert lines == [f"meshcad: error: {src}: no face could be built (6 failed; the commonest "
                     "reason: x)."]
    assert not out.exists()


def test_a_model_small_for_millimetres_is_warned(box_vtu, tmp_path, capsys):
    # The box (deformed) is 2.5 across: a part in metres written as mm would be that small.
    code, _, err = run(["reconstruct", box_vtu, "-o", tmp_path / "o.vtu"], capsys)
    assert code == 0
    warned = [ln for ln in err.splitlines() if "--units m" in ln]
    assert len(warned) == 1 and str(box_vtu) in warned[0] and "2.5 across" in warned[0]
    code, _, err = run(["reconstruct", box_vtu, "-o", tmp_path / "o.vtu", "--units", "m"],
                       capsys)
    assert code == 0 and "--units" not in err


def test_ctrl_c_is_one_line_exit_130_and_nothing_left(box_vtu, tmp_path, capsys, monkeypatch):
    from meshcad_vtk.pipeline import Reconstruction

    def interrupt(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(Reconstruction, "write_report", interrupt)
    out, report = tmp_path / "o.vtu", tmp_path / "r.json"
    code, _, err = run(["reconstruct", box_vtu, "-o", out, "--report", report], capsys)
    assert code == 130
    assert err.strip().splitlines() == [f"meshcad: error: {box_vtu}: interrupted"]
    assert not out.exists() and not report.exists()


def _med_with_unit(path, unit):
    """A MED box (the CLI's box, mm-sized) whose mesh declares ``unit`` per axis."""
    import h5py

    pts, tets, u = box_mesh()
    meshio.med.write(str(path), meshio.Mesh(pts * 20, [("tetra", tets)], point_data={"U": u}))
    with h5py.File(path, "r+") as f:
        mesh = f["ENS_MAA"][sorted(f["ENS_MAA"])[0]]
        mesh.attrs.modify("UNI", np.bytes_("".join(f"{unit:<16}" for _ in range(3))))
    return path


@pytest.mark.parametrize("declared,given,units,source,warned", [
    ("m", None, "m", "file", False),
    ("", None, "mm", "default", False),
    ("m", "mm", "mm", "option", True),
    ("furlong", None, "mm", "default", False),
])
def test_a_unit_the_file_declares_is_used_unless_told_otherwise(
        declared, given, units, source, warned, tmp_path, capsys):
    src = _med_with_unit(tmp_path / "box.med", declared)
    rep = tmp_path / "r.json"
    args = ["reconstruct", src, "-o", tmp_path / "o.vtu", "--report", rep]
    code, _, err = run(args + (["--units", given] if given else []), capsys)
    assert code == 0, err
    report = json.loads(rep.read_text())
    assert (report["units"], report["units_from"]) == (units, source)
    assert ("declares its coordinates in m" in err) == warned


def test_the_console_names_every_written_file(box_vtu, tmp_path, capsys):
    """-o, --report and --vtk each on a 'wrote' line; the per-face line leads with the
    figure the status is judged on (the nodes'), the chordal one beside it."""
    # -o .vtu: this test also runs under Debian's Python, which has no OCP.
    out, rep, vtm = tmp_path / "sampled.vtu", tmp_path / "r.json", tmp_path / "faces.vtm"
    code, stdout, _ = run(["reconstruct", box_vtu, "-o", out, "--report", rep, "--vtk", vtm],
                          capsys)
    assert code == 0, stdout
    wrote = [ln[len("wrote "):] for ln in stdout.splitlines() if ln.startswith("wrote ")]
    assert wrote == [str(out), str(rep), str(vtm)]
    assert all(os.path.exists(p) for p in wrote)
    report = json.loads(rep.read_text())
    lines = [ln for ln in stdout.splitlines() if ln.strip().startswith("face ")]
    assert len(lines) == len(report["faces"])
    for ln, f in zip(lines, report["faces"]):
        assert f"fit max {f['fit_max_dist']:.3g}" in ln and ln.index("fit max") < ln.index("chordal")
        assert ln.split(": ")[-2].endswith(f["status"]) or f"{f['status']};" in ln


def test_help_is_plain_and_complete(capsys):
    """Every argument of every command has help; no reST markup; the input's help names
    every format the reader takes."""
    from meshcad_vtk.cli import INPUT_HELP, build_parser
    from meshcad_vtk.io.reader import SUPPORTED_EXTENSIONS

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in [("meshcad", parser), *sub.choices.items()]:
        text = p.format_help()
        assert "``" not in text and ":func:" not in text, name
        for action in p._actions:
            assert action.help, (name, action.dest)
    missing = [e for e in SUPPORTED_EXTENSIONS if e not in INPUT_HELP.replace("/", " .")]
    assert not missing, missing
