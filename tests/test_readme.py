"""The README true to the letter: its code blocks run as pasted from the repository root,
and its report example is a real run's report.

Every fenced block says what it is (sh, python, json or text). Python blocks and the sh
blocks that only use the repository (``mkdir``, ``.venv/bin/...``) run here; the others
install or set up (apt-get, the Quick start's scripts, ParaView's prefix) and are what CI
itself runs (``.ci/run`` is ``scripts/test.sh``). The JSON block is the report of the
Quick start's run, its first face only; after a change that moves the figures:

    .venv/bin/python tests/test_readme.py --update
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SAMPLE = "sample_data/l_bracket_tet4.msh"
#: First words of the sh blocks that install or set up, which CI runs as scripts/test.sh.
SETUP = ("bash scripts/quickstart.sh", "bash scripts/test.sh", "apt-get install",
         "PREFIX=", "source ~/meshcad-pv/env.sh")
#: What a line of a block that runs here may start with.
RUNNABLE = ("mkdir ", ".venv/bin/")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(text=None):
    """(language, code, offset) of every fenced block of the README."""
    text = README.read_text() if text is None else text
    return [(m.group(1), m.group(2), m.start()) for m in FENCE.finditer(text)]


def _sig(x):
    """A float as the README shows figures: 3 significant digits, and large ones (the
    volumes) to 0.1."""
    return round(x, 1) if abs(x) >= 100 else float(f"{x:.3g}")


def report_example(rep):
    """The README's form of a report: every key, figures to 3 digits, the options and
    timings abridged, the first face only."""
    def short(v):
        if isinstance(v, float):
            return _sig(v)
        if isinstance(v, dict):
            return {k: "..." if k == "seconds" else short(x) for k, x in v.items()}
        if isinstance(v, list):
            return [short(x) for x in v]
        return v

    out = {k: short(v) for k, v in rep.items() if k not in ("options", "timings", "faces")}
    out["options"] = {"insertion": rep["options"]["insertion"], "...": "..."}
    out["timings"] = {k: "..." for k in rep["timings"]}
    out["faces"] = [short(rep["faces"][0])]
    # As the README lays it out: the top-level keys in the report's order.
    return {k: out[k] for k in rep}


def _run_sample(tmp):
    from meshcad_vtk.cli import main

    report = Path(tmp) / "report.json"
    code = main(["reconstruct", str(ROOT / SAMPLE), "-o", str(Path(tmp) / "out.step"),
                 "--report", str(report), "--jobs", "1"])
    assert code == 0
    return json.loads(report.read_text())


def test_every_block_says_what_it_is():
    kinds = [lang for lang, _, _ in blocks()]
    assert kinds and set(kinds) <= {"sh", "python", "json", "text"}, kinds
    for lang, code, _ in blocks():
        if lang != "sh":
            continue
        lines = [ln for ln in code.splitlines() if ln.strip() and not ln.startswith("#")]
        runnable = all(ln.startswith(RUNNABLE) for ln in lines)
        assert runnable or code.lstrip().startswith(SETUP), code


@pytest.mark.parametrize("index", [i for i, b in enumerate(blocks()) if b[0] == "python"])
def test_python_blocks_run_as_pasted(index):
    code = blocks()[index][1]
    (ROOT / "out").mkdir(exist_ok=True)
    # -c, not a file: a spawned worker does not run the main module again.
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]


@pytest.mark.parametrize("index", [
    i for i, (lang, code, _) in enumerate(blocks()) if lang == "sh" and all(
        ln.startswith(RUNNABLE) for ln in code.splitlines() if ln.strip())])
def test_repository_sh_blocks_run_as_pasted(index):
    code = blocks()[index][1]
    assert (ROOT / ".venv" / "bin").is_dir(), "the README's commands use ./.venv (scripts/test.sh)"
    res = subprocess.run(["bash", "-e", "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]


def test_the_report_example_is_the_quick_starts_report(tmp_path):
    shown = [json.loads(code) for lang, code, _ in blocks() if lang == "json"]
    assert len(shown) == 1
    want = report_example(_run_sample(tmp_path))
    assert shown[0] == want, ("the README's report example is stale: "
                              ".venv/bin/python tests/test_readme.py --update")


def _update():
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        example = report_example(_run_sample(tmp))
    text = README.read_text()
    (lang, code, start), = [b for b in blocks(text) if b[0] == "json"]
    lines = [f'  "{k}": {_wrap(v, 4)},' for k, v in example.items() if k != "faces"]
    face = _wrap(example["faces"][0], 5)
    body = "{\n" + "\n".join(lines) + f'\n  "faces": [\n    {face}\n  ]\n}}\n'
    head = text.index(code, start)
    README.write_text(text[:head] + body + text[head + len(code):])


def _wrap(value, indent, width=88):
    """``value`` as JSON; a dict too long for one line is filled line by line."""
    one = json.dumps(value)
    if not isinstance(value, dict) or len(one) + indent <= width:
        return one
    items = [f"{json.dumps(k)}: {json.dumps(v)}" for k, v in value.items()]
    rows, row = [], ""
    for item in items:
        if row and indent + len(row) + len(item) + 2 > width:
            rows.append(row + ",")
            row = item
        else:
            row = f"{row}, {item}" if row else item
    rows.append(row)
    return "{" + ("\n" + " " * indent).join(rows) + "}"


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        sys.exit("usage: test_readme.py --update")
    _update()
