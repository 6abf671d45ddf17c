"""The project's targets as booleans per run, with the reason for every failure.

A run is one meshcad reconstruction of one input file of one case. Each target says
whether it applies to the run (None when not), whether it passed, why not, and a
severity (how far off; larger is worse) so that the worst cases can be listed first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

__all__ = ["TARGETS", "Target", "evaluate", "ANALYTIC", "TAGGED"]

#: Inputs whose truth is the analytic deformation (the .frd is a real CalculiX solve).
ANALYTIC = ("msh", "vtu", "inp", "exo")
#: Inputs that carry the CAD face tags.
TAGGED = ("msh",)
PLATES = ("plate_holes", "plate_blind")
BRACKETS = ("l_bracket", "t_bracket")
FREEFORM_FACES = ("freeform_face", "paper_face")


@dataclass(frozen=True)
class Target:
    """One target.

    Attributes
    ----------
    name : str
        Short column name.
    goal : float
        The pass rate asked for (share of runs).
    text : str
        What it checks.
    applies : callable
        ``(case, kind) -> bool``.
    check : callable
        ``(case, kind, run) -> (passed, reason, severity)``; only called when it applies
        and the run produced a score.
    """

    name: str
    goal: float
    text: str
    applies: Callable
    check: Callable


def _tagged(case, kind, run):
    s, rep = run["score"], run.get("report") or {}
    bad = []
    if run["exit"] != 0:
        bad.append(f"exit {run['exit']}")
    if not s["valid"]:
        bad.append("invalid B-rep")
    if (rep.get("faces_failed") or 0) > 0:
        bad.append(f"{rep['faces_failed']} failed faces")
    if case["shell"]:
        if s["faces"] != case["cad_faces"]:
            bad.append(f"{s['faces']} faces, CAD {case['cad_faces']}")
    else:
        if s["solids"] != len(case["body_faces"]):
            bad.append(f"{s['solids']} solids for {len(case['body_faces'])} bodies")
        if not s["closed"]:
            bad.append("open shell")
        if s["body_faces"] != case["body_faces"]:
            bad.append(f"faces per body {s['body_faces']}, CAD {case['body_faces']}")
    return not bad, "; ".join(bad), float(len(bad))


def _volume_reference(case, kind, run):
    """The exact deformed volume (analytic inputs) or the FE mesh's (the .frd)."""
    if kind in ANALYTIC:
        return sum(v for v in case["truth"]["body_volume"] if v is not None), "exact"
    return run.get("mesh_volume"), "mesh"


def _volume(case, kind, run):
    ref, what = _volume_reference(case, kind, run)
    vol = run["score"]["volume"]
    if vol is None or not ref:
        return False, "no solid in the output", 1.0
    err = vol / ref - 1.0
    return abs(err) <= 0.01, f"volume {vol:.6g} vs {what} {ref:.6g} ({100 * err:+.3g} %)", abs(err)


def _tolerance(limit):
    def check(case, kind, run):
        tol = run["score"]["max_edge_tolerance_rel"]
        return tol <= limit, f"edge tolerance {tol:.3g} of the diagonal > {limit:g}", tol / limit
    return check


def _tolerance_when_valid(case, kind, run):
    tol = run["score"]["max_edge_tolerance_rel"]
    valid = (run.get("report") or {}).get("valid")
    ok = not (valid and tol > 1e-3)
    return ok, f"report says valid but edge tolerance is {tol:.3g} of the diagonal", tol / 1e-3


def _accuracy(case, kind, run):
    s, m = run["score"], case["mesh"]
    if s.get("mrms") is None:
        return False, "no samples in the output", float("inf")
    k = 0.5 if case["order"] == 1 else 1.0
    r1 = s["mrms"] / (k * m["mrms"]) if m["mrms"] > 0 else float("inf")
    r2 = s["hausdorff"] / (1.5 * m["hausdorff"]) if m["hausdorff"] > 0 else float("inf")
    why = []
    if r1 > 1:
        why.append(f"MRMS {s['mrms_rel']:.3g} > {k:g} x mesh {m['mrms_rel']:.3g}")
    if r2 > 1:
        why.append(f"max {s['hausdorff_rel']:.3g} > 1.5 x mesh {m['hausdorff_rel']:.3g}")
    return not why, "; ".join(why), max(r1, r2)


def _absolute(mrms, hmax, tol=None):
    def check(case, kind, run):
        s = run["score"]
        if s.get("mrms") is None:
            return False, "no samples in the output", float("inf")
        ratios = [s["mrms_rel"] / mrms, s["hausdorff_rel"] / hmax]
        why = [f"MRMS {s['mrms_rel']:.3g} > {mrms:g}"] if ratios[0] > 1 else []
        if ratios[1] > 1:
            why.append(f"max {s['hausdorff_rel']:.3g} > {hmax:g}")
        if tol is not None:
            ratios.append(s["max_edge_tolerance_rel"] / tol)
            if ratios[-1] > 1:
                why.append(f"edge tolerance {s['max_edge_tolerance_rel']:.3g} > {tol:g}")
        return not why, "; ".join(why), max(ratios)
    return check


def _bracket_volume(case, kind, run):
    ref = case["mesh"]["volume"] if kind in ANALYTIC else run.get("mesh_volume")
    vol = run["score"]["volume"]
    if vol is None or not ref:
        return False, "no solid in the output", 1.0
    err = vol / ref - 1.0
    return abs(err) <= 0.01, f"volume {vol:.6g} vs mesh {ref:.6g} ({100 * err:+.3g} %)", abs(err)


def _face_count(case, kind, run):
    # Untagged: against the CAD's distinct surfaces (score.cad_surfaces), since a face
    # the kernel split off the same surface leaves no trace in the mesh.
    n, want = run["score"]["faces"], run["score"].get("cad_surfaces") or case["cad_faces"]
    extra = "" if want == case["cad_faces"] else f" ({case['cad_faces']} faces)"
    return (n == want, f"{n} faces, CAD {want} surfaces{extra}", abs(n - want) / want)


def _segmentation(case, kind, run):
    m = run["score"].get("segmentation")
    if m is None:
        return False, "no samples in the output", 1.0
    return m >= 0.95, f"segmentation match {m:.3f} < 0.95", 1.0 - m


def _unsplit(case, kind, run):
    n = run["score"]["faces"]
    return n == 1, f"the freeform face came out as {n} faces", float(n - 1)


TARGETS = [
    Target("tagged", 1.0, "tagged: exit 0, one valid closed solid per body with the CAD's "
           "face count, no failed faces", lambda c, k: k in TAGGED, _tagged),
    Target("vol1%", 1.0, "volume within 1 % of the exact deformed volume (the .frd: of the "
           "mesh's)", lambda c, k: not c["shell"], _volume),
    Target("tol1e-4", 0.95, "largest edge tolerance <= 1e-4 of the diagonal",
           lambda c, k: True, _tolerance(1e-4)),
    Target("tol<1e-3|valid", 1.0, "never an edge tolerance above 1e-3 of the diagonal while "
           "the report says valid", lambda c, k: True, _tolerance_when_valid),
    Target("accuracy", 0.95, "MRMS <= 0.5x the mesh's (quadratic: 1x), max <= 1.5x the "
           "mesh's", lambda c, k: k in ANALYTIC, _accuracy),
    Target("plates", 1.0, "plates with holes: MRMS <= 2e-4, max <= 2e-3, edge tolerance <= "
           "1e-4 of the diagonal", lambda c, k: c["family"] in PLATES and k in ANALYTIC,
           _absolute(2e-4, 2e-3, 1e-4)),
    Target("brackets", 1.0, "brackets: volume within 1 % of the mesh's",
           lambda c, k: c["family"] in BRACKETS, _bracket_volume),
    Target("faces", 0.9, "untagged: the CAD's face count (faces of one surface count once)",
           lambda c, k: k not in TAGGED, _face_count),
    Target("seg", 0.9, "untagged: segmentation match >= 0.95",
           lambda c, k: k not in TAGGED and k in ANALYTIC, _segmentation),
    Target("unsplit", 1.0, "untagged: a single smooth freeform face is never split",
           lambda c, k: c["family"] in FREEFORM_FACES and k not in TAGGED, _unsplit),
    Target("paper", 1.0, "the paper's case: MRMS <= 1e-4, max <= 5e-4 of the diagonal",
           lambda c, k: c["family"] == "paper_face" and k in ANALYTIC, _absolute(1e-4, 5e-4)),
]


def evaluate(case, kind, run):
    """Every target of one run.

    Parameters
    ----------
    case : dict
        case.json.
    kind : str
        The input kind (msh, vtu, inp, exo, frd).
    run : dict
        ``exit``, ``report`` (model block or None), ``score`` (or None with
        ``failure``), ``mesh_volume`` (the .frd).

    Returns
    -------
    dict
        name -> {"ok": bool, "reason": str, "severity": float}, for the targets that
        apply.
    """
    out = {}
    for t in TARGETS:
        if not t.applies(case, kind):
            continue
        if not run.get("score"):
            why = run.get("failure") or f"no output (exit {run['exit']})"
            if t.name == "tol<1e-3|valid":  # no output claims nothing
                out[t.name] = dict(ok=True, reason="", severity=0.0)
                continue
            out[t.name] = dict(ok=False, reason=why, severity=float("inf"))
            continue
        try:
            ok, reason, severity = t.check(case, kind, run)
        except (KeyError, TypeError, ZeroDivisionError) as exc:
            ok, reason, severity = False, f"cannot evaluate: {exc!r}", float("inf")
        out[t.name] = dict(ok=bool(ok), reason="" if ok else reason, severity=float(severity))
    return out
