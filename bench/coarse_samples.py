"""The README's table of the coarse samples: ``python bench/coarse_samples.py [--jobs N]``.

Each sample of ``sample_data/coarse/`` is reconstructed from its tagged ``.msh`` and its
untagged ``.vtu`` by the ``meshcad`` command, and the STEP file it writes is scored
against the exact deformed faces (``bench/corpus/score.py``), beside the FE mesh's own
figures. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.corpus.score import score_step  # noqa: E402

COARSE = ROOT / "sample_data" / "coarse"
INPUTS = (("tagged.msh", "tagged .msh"), ("untagged.vtu", "untagged .vtu"))


def row(case_dir, file, label, out, jobs):
    case = json.loads((case_dir / "case.json").read_text())
    step, report = out / f"{case_dir.name}_{Path(file).stem}.step", out / "r.json"
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "meshcad_vtk.cli", "reconstruct",
                          str(case_dir / file), "-o", str(step), "--report", str(report),
                          "--jobs", str(jobs)], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if not step.exists():
        return f"| `{case_dir.name}` | {label} | exit {run.returncode} | | | | | | |"
    s = score_step(case_dir, step, report=report)
    m = case["mesh"]
    return (f"| `{case_dir.name}` | {label} | {run.returncode} | {s['faces']} ({case['cad_faces']}) "
            f"| {'yes' if s['valid'] and s['closed'] and s['solids'] == 1 else 'no'} "
            f"| {100 * s['volume_error']:+.3f} % "
            f"| {s['mrms_rel']:.2e} ({m['mrms_rel']:.2e}) "
            f"| {s['hausdorff_rel']:.2e} ({m['hausdorff_rel']:.2e}) "
            f"| {s['max_edge_tolerance_rel']:.1e} | {seconds:.1f} |")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=1)
    args = p.parse_args(argv)
    print("| sample | input | exit | faces (CAD) | one valid closed solid | volume vs exact "
          "| MRMS (mesh) | max (mesh) | edge tolerance | s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for case_dir in sorted(p for p in COARSE.iterdir() if (p / "case.json").exists()):
            for file, label in INPUTS:
                print(row(case_dir, file, label, Path(tmp), args.jobs), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
