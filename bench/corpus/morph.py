"""``meshcad morph`` on the cases of a corpus: each case's cad.step moved by its FE
result, scored against the exact deformed part, beside ``reconstruct`` on the same file.

    python -m bench.corpus morph OUT [--jobs N] [--subset K] [--json R.json]

Per case (input ``tagged.msh``: undeformed nodes and the nodal field U = phi(X) - X):

- the morph's STEP against the truth (:func:`.score.step_figures`): MRMS and Hausdorff
  over the diagonal, volume error, validity; its face, edge and vertex counts against
  cad.step's;
- the FE field's own error at the CAD surface: every truth point X (on the undeformed CAD
  faces) moved by the interpolated field, ``X + u_h(X)``, against the exact deformed
  faces. It is the surface the morph fits, so the morph cannot beat it by much;
- ``reconstruct`` on the same file (its run of :mod:`.run`): accuracy and seconds.

Targets (issue 11): the CAD's topology in every run; tet4 MRMS <= 1.5x and max <= 2x the
field's own error (or a max within the morph's fit tolerance) and at least 3x below
reconstruct's MRMS (where reconstruct's is over 3x that tolerance); tet10 MRMS <= 1e-5 and max
<= 5e-5 of the diagonal; exit 0 and the volume within 0.5 % of the exact part's (solids);
morph seconds <= reconstruct's. Shell cases (open faces) are morphed on their surface
elements (core.field.ShellField).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .run import STDERR_TAIL, load_cases, subset

__all__ = ["run_morph_corpus", "field_figures", "gap_to_exact", "exact_points", "morph_table"]


#: Exact points per case (CAD triangulation nodes, every k-th): each costs one OCCT
#: projection per STEP scored.
POINTS = 6000


def exact_points(case_dir, deformation):
    """Points X on the undeformed CAD faces (its triangulation's nodes, at most
    :data:`POINTS`), their area weights, and phi(X): the exact deformed part's points."""
    from meshcad_vtk.cad.morph import face_triangles, faces_of
    from meshcad_vtk.cad.step import read_step

    from .deform import phi
    from .score import vertex_areas

    shape = read_step(Path(case_dir) / "cad.step")
    faces = faces_of(shape)
    p0, t0, _ = face_triangles(shape, faces, deflection=1.0)  # for the diagonal only
    diag = float(np.linalg.norm(np.ptp(p0, axis=0)))
    p, t, _ = face_triangles(shape, faces, deflection=2e-4 * diag)
    w = vertex_areas(p, t)
    step = max(1, int(np.ceil(len(p) / POINTS)))
    x, w = p[::step], w[::step]
    return x, w, phi(x, deformation), diag


def gap_to_exact(exact, step_path, diag):
    """Distance from each exact point to a STEP file's faces: the nearest face by a
    triangulation, then OCCT's projection onto that face's surface."""
    from meshcad_vtk.cad.morph import face_triangles, faces_of, surface_distances
    from meshcad_vtk.cad.step import read_step
    from meshcad_vtk.core.topology.geometry import TriangleMesh

    shape = read_step(step_path)
    faces = faces_of(shape)
    p, t, owner = face_triangles(shape, faces, deflection=1e-3 * diag)
    coarse, _, tri, _ = TriangleMesh(p, t).closest(exact)
    d = coarse.copy()
    face = owner[tri]
    for i, f in enumerate(faces):  # loop over faces
        sel = np.flatnonzero(face == i)
        if len(sel):
            d[sel] = np.minimum(d[sel], surface_distances(f, exact[sel]))
    return d


def _figures(d, w, diag):
    rms = float(np.sqrt(np.sum(w * d * d) / np.sum(w)))
    return dict(rms=rms, max=float(d.max()), rms_rel=rms / diag, max_rel=float(d.max()) / diag)


def field_figures(case_dir, x, w, exact, diag):
    """The FE field's own interpolation error at the CAD's points, |X + u_h(X) - phi(X)|
    with the elements' shape functions, and beside it (``recovered``) that of the field
    the morph uses (on linear elements the recovered one, :mod:`meshcad_vtk.core.field`)."""
    from meshcad_vtk.cad.morph import SURFACE_TYPES
    from meshcad_vtk.core.field import DisplacementField, ShellField

    from .files import read_msh

    points, u, cells = read_msh(Path(case_dir) / "tagged.msh")
    kind = ShellField if all(t in SURFACE_TYPES for t, _ in cells) else DisplacementField
    raw = kind(points, dict(cells), u, recover=False)
    rec = kind(points, dict(cells), u)
    out = _figures(np.linalg.norm(x + raw(x) - exact, axis=1), w, diag)
    out["recovered"] = _figures(np.linalg.norm(x + rec(x) - exact, axis=1), w, diag)
    return out


def _counts(path):
    from meshcad_vtk.cad.brep import count
    from meshcad_vtk.cad.step import read_step

    shape = read_step(path)
    return {k: count(shape, k) for k in ("FACE", "EDGE", "VERTEX", "SOLID")}


def _morph_one(task):
    """Morph one case, score it, and reconstruct the same file for comparison."""
    from .run import _run_one
    from .score import Truth, step_figures

    case_dir, timeout, compare = task
    case_dir = Path(case_dir)
    case = json.loads((case_dir / "case.json").read_text())
    runs = case_dir / "runs"
    runs.mkdir(exist_ok=True)
    step, report = runs / "morph.step", runs / "morph.report.json"
    for p in (step, report):
        p.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "meshcad_vtk.cli", "morph", str(case_dir / "cad.step"),
           str(case_dir / "tagged.msh"), "-o", str(step), "--report", str(report)]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
        code, stderr = proc.returncode, proc.stderr
    except subprocess.TimeoutExpired:
        code, stderr = "timeout", ""
    rec = dict(case=case["id"], family=case["family"], element=case["element"],
               order=case["order"], shell=case["shell"], exit=code,
               seconds=round(time.perf_counter() - t0, 2), stderr=stderr.strip()[-STDERR_TAIL:])
    x, w, exact, diag = exact_points(case_dir, case["deformation"])
    rec["field"] = field_figures(case_dir, x, w, exact, diag)
    rec["cad"] = _counts(case_dir / "cad.step")
    if report.exists():
        full = json.loads(report.read_text())
        rec["report"], rec["tolerance"] = full["model"], full["tolerance"]
    if step.exists():
        rec["score"] = dict(step_figures(Truth(case_dir), step),
                            exact=_figures(gap_to_exact(exact, step, diag), w, diag))
        rec["counts"] = _counts(step)
    if compare:
        other = _run_one((str(case_dir), "msh", [], timeout))
        rec["reconstruct"] = dict(exit=other["exit"], seconds=other["seconds"])
        if (runs / "msh.step").exists():
            rec["reconstruct"]["exact"] = _figures(gap_to_exact(exact, runs / "msh.step", diag),
                                                   w, diag)
    rec["targets"] = targets(case, rec)
    return rec


def targets(case, rec):
    """name -> (ok, reason) of the issue's morph targets that apply to the run. Accuracy
    is against the exact deformation (:func:`gap_to_exact`; the truth triangulation's
    own chords, 1e-4 of the diagonal, are too coarse to tell 1e-5)."""
    out = {}
    s, f = rec.get("score"), rec.get("field")
    if rec["exit"] != 0 or s is None:
        last = rec["stderr"].splitlines()[-1] if rec["stderr"] else ""
        names = ("topology", "accuracy") + (() if case["shell"] else ("volume",))
        return {n: (False, f"exit {rec['exit']}: {last}") for n in names}
    e = s["exact"]
    same = rec["counts"] == rec["cad"]
    out["topology"] = (same and s["valid"], "" if same and s["valid"] else
                       f"counts {rec['counts']} against the CAD's {rec['cad']}, valid {s['valid']}")
    # Below the morph's own fit tolerance, it did what it was asked, whatever the field.
    tol = rec.get("tolerance") or 0.0
    if rec["order"] == 1:
        ok = (e["rms"] <= 1.5 * f["rms"] and e["max"] <= 2.0 * f["max"]) or e["max"] <= tol
        why = (f"MRMS {e['rms']:.3g} / max {e['max']:.3g} against the field's "
               f"{f['rms']:.3g} / {f['max']:.3g}")
    else:
        ok = e["rms_rel"] <= 1e-5 and e["max_rel"] <= 5e-5
        why = (f"MRMS {e['rms_rel']:.2g}, max {e['max_rel']:.2g} of the diagonal (the field's "
               f"{f['rms_rel']:.2g}, {f['max_rel']:.2g})")
    out["accuracy"] = (ok, "" if ok else why)
    if not case["shell"]:
        vol = s.get("volume_error")
        out["volume"] = (vol is not None and abs(vol) <= 5e-3,
                         "" if vol is not None and abs(vol) <= 5e-3 else f"volume error {vol}")
    r = rec.get("reconstruct")
    # Where reconstruct is already within 3x the morph's tolerance, the tolerance, not the
    # method, decides: the target does not apply.
    if r and r.get("exact") and r["exact"]["rms"] > 3 * tol:
        if rec["order"] == 1:
            better = e["rms"] * 3 <= r["exact"]["rms"]
            out["3x reconstruct"] = (better, "" if better else
                                     f"MRMS {e['rms_rel']:.2g} against reconstruct's "
                                     f"{r['exact']['rms_rel']:.2g}")
    if r and r.get("seconds"):
        fast = rec["seconds"] <= r["seconds"]
        out["speed"] = (fast, "" if fast else f"{rec['seconds']} s against reconstruct's {r['seconds']} s")
    return out


def run_morph_corpus(out, *, jobs=1, k=None, timeout=900, compare=True, log=print):
    cases = load_cases(out)
    if k:
        cases = subset(cases, k)
    tasks = [(str(Path(out) / c["id"]), timeout, compare) for c in cases
             if (Path(out) / c["id"] / "cad.step").exists()]
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    t0 = time.perf_counter()
    runs = []
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        for rec in (pool.map(_morph_one, tasks) if pool else map(_morph_one, tasks)):
            runs.append(rec)
            bad = [n for n, (ok, _) in rec.get("targets", {}).items() if not ok]
            log(f"{rec['case']}: exit {rec['exit']} in {rec['seconds']} s"
                + (f", failed {', '.join(bad)}" if bad else ""))
    finally:
        if pool:
            pool.shutdown()
    return dict(corpus=str(out), seconds=round(time.perf_counter() - t0, 1), runs=runs)


def morph_table(runs):
    """Markdown: per (family, element) pass counts, then the accuracy and speed figures."""
    names = ["topology", "accuracy", "volume", "3x reconstruct", "speed"]
    solid = runs  # shells too: every target but the volume applies
    groups = defaultdict(list)
    for r in solid:
        groups[(r["family"], r["element"])].append(r)

    def cells(rs):
        out = [str(len(rs)), f"{sum(r['exit'] == 0 for r in rs)}/{len(rs)}"]
        for n in names:
            got = [r["targets"][n][0] for r in rs if n in r.get("targets", {})]
            out.append(f"{sum(got)}/{len(got)}" if got else "-")
        return out

    head = ["family", "element", "runs", "exit 0"] + names
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key in sorted(groups):
        lines.append("| " + " | ".join(list(key) + cells(groups[key])) + " |")
    lines.append("| **total** | | " + " | ".join(cells(solid)) + " |")
    lines.append("\n| element | runs | morph MRMS / diag (median, max) | field's own "
                 "(median, max) | reconstruct MRMS (median) | morph s / reconstruct s (median) |")
    lines.append("|---|---|---|---|---|---|")
    for el in sorted({r["element"] for r in solid}):
        rs = [r for r in solid if r["element"] == el and r.get("score")]
        if not rs:
            continue
        m = np.array([r["score"]["exact"]["rms_rel"] for r in rs])
        fld = np.array([r["field"]["rms_rel"] for r in rs])
        rec = np.array([r["reconstruct"]["exact"]["rms_rel"] for r in rs
                        if r.get("reconstruct") and r["reconstruct"].get("exact")])
        ratio = np.array([r["seconds"] / r["reconstruct"]["seconds"] for r in rs
                          if r.get("reconstruct") and r["reconstruct"].get("seconds")])
        lines.append(f"| {el} | {len(rs)} | {np.median(m):.2g}, {m.max():.2g} | "
                     f"{np.median(fld):.2g}, {fld.max():.2g} | "
                     f"{np.median(rec):.2g} | {np.median(ratio):.2f} |" if len(rec) and len(ratio)
                     else f"| {el} | {len(rs)} | {np.median(m):.2g}, {m.max():.2g} | "
                     f"{np.median(fld):.2g}, {fld.max():.2g} | - | - |")
    return "\n".join(lines)


def failures(runs, count=12):
    lines = []
    for r in runs:
        for n, (ok, why) in r.get("targets", {}).items():
            if not ok:
                lines.append(f"- `{r['case']}` ({r['element']}) {n}: {why}")
    return "\n".join(lines[:count * 5])
