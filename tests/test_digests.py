"""The command line's results on every sample, against stored digests.

A guard for changes that must not change behaviour (a refactor): for each file in
``sample_data/`` the STEP file must be byte-identical after its header, and the report
identical apart from timings. A change that is *meant* to change the geometry regenerates
the digests, and its commit says why:

    .venv/bin/python tests/test_digests.py --update

The digests are of this machine's build (numpy, scipy, OpenBLAS, OCCT from the venv); the
STEP data section depends on every floating-point operation before it.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("OCP")

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "sample_data"
DIGESTS = Path(__file__).resolve().parent / "data" / "sample_digests.json"

#: (sample file, extra command-line options)
CASES = [
    ("pipe_bend_tet4.msh", []),
    ("pipe_bend_tet10.msh", []),
    ("l_bracket_tet4.msh", []),
    ("l_bracket_tet10.msh", []),
    ("block_hole_ccx.frd", []),
    ("exact_block_tet4.msh", []),
    ("exact_block_tet10.msh", []),
    ("pipe_bend_tet4_tagged.vtu", ["--face-array", "face_id"]),
    ("l_bracket_tet10_tagged.vtu", ["--face-array", "face_id"]),
    ("pipe_bend_tet4.vtu", []),
    ("pipe_bend_tet10.vtu", []),
    ("l_bracket_tet4.vtu", []),
    ("l_bracket_tet10.vtu", []),
]

#: Report keys that are measurements of time, not results.
_VOLATILE = ("timings", "seconds")
#: Option keys renamed since the digests were taken: old -> new.
RENAMED_OPTIONS: dict = {}
#: Option keys the report gained since the digests were taken (the report now lists every
#: option of FitOptions), with the value each of these runs has.
ADDED_OPTIONS = {"curvature_split": True, "smoothing": 1e-4, "samples": None, "jobs": 1}
#: Top-level report keys added since the digests were taken (not results of the fit).
ADDED_KEYS = ("units_from",)


def step_data_digest(path):
    """sha256 of a STEP file after its HEADER section (which holds the date and paths)."""
    text = Path(path).read_bytes()
    start = text.index(b"DATA;")
    return hashlib.sha256(text[start:]).hexdigest()


def normalised_report(report):
    """The report without timings, with option keys under today's names."""
    def strip(obj):
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if k not in _VOLATILE}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        return obj

    rep = {k: v for k, v in strip(report).items() if k not in ADDED_KEYS}
    options = {RENAMED_OPTIONS.get(k, k): v for k, v in rep.get("options", {}).items()}
    rep["options"] = {k: v for k, v in options.items() if k not in ADDED_OPTIONS}
    rep["added_options"] = {k: options[k] for k in ADDED_OPTIONS if k in options}
    return rep


def run_case(name, extra, workdir):
    """Run ``meshcad reconstruct`` in this process; (exit code, STEP digest, report)."""
    from meshcad_vtk.cli import main

    step = Path(workdir) / (Path(name).stem + ".step")
    report = Path(workdir) / (Path(name).stem + ".json")
    # One process, as the digests were taken: workers run BLAS on one thread, which
    # changes the last bits of a sum (the geometry agrees to round-off, not bit for bit).
    code = main(["reconstruct", str(SAMPLES / name), "-o", str(step), "--report", str(report),
                 "--jobs", "1", *extra])
    rep = json.loads(report.read_text())
    return code, step_data_digest(step), normalised_report(rep)


def _stored():
    return json.loads(DIGESTS.read_text())


@pytest.mark.parametrize("name,extra", CASES, ids=[c[0] for c in CASES])
def test_sample_matches_its_digest(name, extra, tmp_path, capsys):
    stored = _stored()[name]
    code, digest, rep = run_case(name, extra, tmp_path)
    capsys.readouterr()
    assert code == stored["exit"]
    # The report first: where it differs, it says what changed.
    added = rep.pop("added_options")
    assert added == ADDED_OPTIONS
    stored["report"].pop("added_options", None)
    assert rep == stored["report"]
    assert digest == stored["step_data_sha256"]


def _update():
    import tempfile
    import warnings

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in CASES:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                code, digest, rep = run_case(name, extra, tmp)
            rep.pop("added_options")
            out[name] = {"exit": code, "step_data_sha256": digest, "report": rep}
            print(f"{name}: exit {code}, {digest[:12]}", file=sys.stderr)
    DIGESTS.parent.mkdir(exist_ok=True)
    DIGESTS.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        sys.exit("usage: test_digests.py --update")
    _update()
