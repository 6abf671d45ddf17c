"""Fitted faces against an exactly known deformation (issue 3, "Must show").

``sample_data/make_exact.py`` meshes a CAD part (block with a through hole and a round
edge), moves every node by a smooth analytic map phi (bend + twist + bulge, about 3 % of
the diagonal) and samples each deformed CAD face phi(face) densely. The FE nodes lie on
their CAD faces, so the deformed boundary nodes lie on the exact deformed faces, and the
dense samples are the truth to within their own sampling error (``chord_max``, below
1e-5 of the diagonal).

The issue asks: two-sided MRMS at most 2e-4 and max at most 2e-3 of the model's
bounding-box diagonal. :func:`exact_error` takes any surface through a projector callable,
so the STEP round trip can reuse it.

Run ``python tests/test_exact.py`` for the per-face table.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from meshcad_vtk.core.topology.geometry import TriangleMesh
from meshcad_vtk.core.spline.bspline import BSplineSurface
from meshcad_vtk.core.topology.faces import faces_from_mesh
from meshcad_vtk.io import read_fe
from meshcad_vtk.pipeline import reconstruct

SAMPLES = Path(__file__).resolve().parent.parent / "sample_data"
MANIFEST = SAMPLES / "manifest.json"
#: The issue's thresholds, relative to the model's bounding-box diagonal.
MRMS_REL, MAX_REL = 2e-4, 2e-3
#: Lattice order of Reconstruction.sampled on each mesh triangle's image in (u, v).
FIT_SAMPLES = 4


def _cases():
    if not MANIFEST.exists():
        return []
    parts = json.loads(MANIFEST.read_text()).get("exact", {}).get("parts", [])
    return [(p, m) for p in parts for m in p["meshes"]]


CASES = _cases()
IDS = [m["file"] for _, m in CASES]


# --------------------------------------------------------------------------- the helper

def vertex_areas(points, triangles):
    """Lumped area of each vertex: a third of each adjacent triangle's area. (n,) float."""
    c = points[triangles]
    area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    return np.bincount(triangles.ravel(), weights=np.repeat(area / 3.0, 3),
                       minlength=len(points))


@dataclass
class ExactError:
    """Two-sided distance sums between a fitted face and the exact one (absolute units).

    Sums, not means, so faces add up to the model (``a + b``). ``*_fit`` are over the
    fitted face's samples (distance to the exact face), ``*_exact`` over the exact samples
    (distance to the fitted surface).
    """

    area_fit: float
    sq_fit: float
    max_fit: float
    area_exact: float
    sq_exact: float
    max_exact: float

    def __add__(self, other):
        return ExactError(self.area_fit + other.area_fit, self.sq_fit + other.sq_fit,
                          max(self.max_fit, other.max_fit),
                          self.area_exact + other.area_exact, self.sq_exact + other.sq_exact,
                          max(self.max_exact, other.max_exact))

    @property
    def rms_to_exact(self):
        return math.sqrt(self.sq_fit / self.area_fit) if self.area_fit > 0 else math.inf

    @property
    def rms_to_fit(self):
        return math.sqrt(self.sq_exact / self.area_exact) if self.area_exact > 0 else math.inf

    @property
    def mrms(self):
        """max of the two area-weighted RMS distances (method.md, eq. 43)."""
        return max(self.rms_to_exact, self.rms_to_fit)

    @property
    def max_dist(self):
        """Two-sided Hausdorff distance over the samples."""
        return max(self.max_fit, self.max_exact)


FAILED = ExactError(0.0, 0.0, math.inf, 0.0, 0.0, math.inf)


def exact_error(fit_points, fit_triangles, fit_projector, exact_points, exact_triangles):
    """Two-sided distances between a fitted face and the exact face.

    Parameters
    ----------
    fit_points : (p, 3) float
        The fitted surface sampled over its trimmed domain.
    fit_triangles : (q, 3) int
        Triangles over ``fit_points``; only their areas are used, as quadrature weights.
    fit_projector : callable
        ``(k, 3) points -> (k, 3)`` closest points on the fitted surface.
    exact_points : (n, 3) float
        Dense samples of the exact face.
    exact_triangles : (m, 3) int
        Their triangulation: fitted samples are projected onto it.

    Returns
    -------
    ExactError
    """
    fit_points = np.asarray(fit_points, dtype=float)
    exact_points = np.asarray(exact_points, dtype=float)
    exact_triangles = np.asarray(exact_triangles, dtype=np.int64)
    w_fit = vertex_areas(fit_points, np.asarray(fit_triangles, dtype=np.int64))
    d_fit, *_ = TriangleMesh(exact_points, exact_triangles).closest(fit_points)
    w_exact = vertex_areas(exact_points, exact_triangles)
    d_exact = np.linalg.norm(exact_points - np.asarray(fit_projector(exact_points)), axis=1)
    return ExactError(float(w_fit.sum()), float(np.sum(w_fit * d_fit ** 2)), float(d_fit.max()),
                      float(w_exact.sum()), float(np.sum(w_exact * d_exact ** 2)),
                      float(d_exact.max()))


def bspline_projector(surface):
    """The projector of a fitted :class:`BSplineSurface` (point inversion)."""
    return lambda p: surface.project(p)[2]


# --------------------------------------------------------------------------- the cases

def load_exact(part):
    """The part's dense exact faces: {face id: (points (n, 3), triangles (m, 3))}."""
    with np.load(SAMPLES / part["faces_file"]) as z:
        return {int(i): (z[f"face_{i}_points"].astype(float),
                         z[f"face_{i}_triangles"].astype(np.int64)) for i in z["face_ids"]}


def score_reconstruction(rec, exact, *, samples=FIT_SAMPLES):
    """Per-face :class:`ExactError` of every fitted face of ``rec`` (failed faces: FAILED)."""
    pts, tris, data = rec.sampled(samples=samples)
    fid = data["face_id"]
    out = {}
    for fr in rec.faces:
        if not fr.ok or fr.id not in exact:
            out[fr.id] = FAILED
            continue
        idx = np.flatnonzero(fid == fr.id)
        tri = tris[fid[tris[:, 0]] == fr.id] - idx[0]
        out[fr.id] = exact_error(pts[idx], tri, bspline_projector(fr.surface), *exact[fr.id])
    return out


def table(name, rec, scores, seconds):
    """The figures as text, relative to the model's diagonal."""
    diag = rec.mesh.diagonal
    lines = [f"{name}: reconstruct {seconds:.2f} s, diagonal {diag:.4f} mm",
             "face  base       net       rms fit->exact  rms exact->fit  MRMS      max"]
    for fr in rec.faces:
        e = scores[fr.id]
        rep = getattr(fr.surface, "fit_report", None)
        base = rep.base if rep else "failed"
        net = "x".join(map(str, rep.control_net)) if rep else "-"
        lines.append(f"{fr.id:4d}  {base:9s}  {net:8s}  {e.rms_to_exact / diag:14.2e}  "
                     f"{e.rms_to_fit / diag:14.2e}  {e.mrms / diag:8.2e}  {e.max_dist / diag:8.2e}")
    tot = sum(scores.values(), ExactError(0, 0, 0, 0, 0, 0))
    lines.append(f" all  {'':9s}  {'':8s}  {tot.rms_to_exact / diag:14.2e}  "
                 f"{tot.rms_to_fit / diag:14.2e}  {tot.mrms / diag:8.2e}  {tot.max_dist / diag:8.2e}")
    return "\n".join(lines), tot


@pytest.fixture(scope="module", params=CASES, ids=IDS)
def case(request):
    part, row = request.param
    t0 = time.perf_counter()
    rec = reconstruct(SAMPLES / row["file"])
    seconds = time.perf_counter() - t0
    exact = load_exact(part)
    scores = score_reconstruction(rec, exact)
    text, total = table(row["file"], rec, scores, seconds)
    print("\n" + text)
    return Case(row["file"], rec, scores, total, text)


@dataclass(repr=False)
class Case:
    """One scored mesh (a short repr keeps pytest's failure report readable)."""

    file: str
    rec: object
    scores: dict
    total: ExactError
    text: str

    def __repr__(self):
        return f"Case({self.file})"


# --------------------------------------------------------------------------- tests

def test_the_manifest_lists_an_exact_case_in_both_orders():
    assert CASES, "run sample_data/make_exact.py to create the exact-deformation samples"
    assert {m["order"] for _, m in CASES} == {1, 2}
    for part, m in CASES:
        for f in (m["file"], part["faces_file"]):
            size = (SAMPLES / f).stat().st_size
            assert 0 < size < 1_000_000, f
        assert (SAMPLES / m["file"]).stat().st_size == m["bytes"]


@pytest.mark.parametrize("part,row", CASES, ids=IDS)
def test_deformed_nodes_lie_on_the_exact_faces(part, row):
    # The truth must be true: every deformed boundary node of face k lies on the exact
    # samples of face k (to their sampling error), so tags, phi and U agree.
    mesh = read_fe(SAMPLES / row["file"])
    assert mesh.displacement == "U"
    faces = faces_from_mesh(mesh)
    exact = load_exact(part)
    assert sorted(f.id for f in faces) == sorted(exact) == list(range(1, part["expected_faces"] + 1))
    with np.load(SAMPLES / part["faces_file"]) as z:
        # Sampling error of the truth: off the surface inside, and along the border.
        err = dict(zip(z["face_ids"].tolist(),
                       np.maximum(z["chord_max"], z["border_max"]).tolist()))
        diag = float(z["diagonal"])
    assert max(err.values()) < 1e-5 * diag
    for f in faces:
        pts, tri = exact[f.id]
        # Same topology: a disk (one loop) or an annulus (two), V - E + F = 2 - loops.
        edges = np.unique(np.sort(tri[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1), axis=0)
        assert len(pts) - len(edges) + len(tri) == 2 - len(f.loops), f.id
        d, *_ = TriangleMesh(pts, tri).closest(f.points)
        # Twice the centroid figure bounds the gap anywhere on a sample triangle; float32
        # samples add steps of 4e-6 mm at this size.
        assert d.max() <= 2 * err[f.id] + 1e-5, (f.id, d.max(), err[f.id])
    u = np.linalg.norm(mesh.points - mesh.reference_points, axis=1)
    assert 0.02 <= u.max() / mesh.diagonal <= 0.05  # a plausible FE displacement


def test_fit_is_close_to_the_exact_surface(case):
    # Issue 3, "Must show": two-sided MRMS <= 2e-4 and max <= 2e-3 of the diagonal.
    diag = case.rec.mesh.diagonal
    tot = case.total
    assert tot.mrms <= MRMS_REL * diag, case.text
    assert tot.max_dist <= MAX_REL * diag, case.text


def test_exact_error_on_two_known_planes():
    # Fitted: the unit square in z = 0. Exact: the plane z = a x over it, so a point of
    # the exact face is a x from the fit, and a point of the fit a x / sqrt(1 + a^2) from
    # the exact face. Area-weighted RMS over the square: a / sqrt(3) (times the cosine).
    a = 0.01
    t = np.array([0.0, 0.0, 1.0, 1.0])
    net = np.array([[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]]], dtype=float)
    fit = BSplineSurface(net, (t, t.copy()), (1, 1))
    g = np.linspace(0, 1, 81)
    x, y = (c.ravel() for c in np.meshgrid(g, g, indexing="ij"))
    idx = np.arange(len(g) ** 2).reshape(len(g), len(g))
    tri = np.concatenate([np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:]], -1).reshape(-1, 3),
                          np.stack([idx[:-1, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3)])
    exact_pts = np.column_stack([x, y, a * x])
    fit_pts = np.column_stack([x, y, 0 * x])
    e = exact_error(fit_pts, tri, bspline_projector(fit), exact_pts, tri)
    cos = 1 / math.sqrt(1 + a * a)
    # Lumped vertex weights integrate x^2 to O(h^2): 1e-3 relative at h = 1/80.
    assert e.rms_to_fit == pytest.approx(a / math.sqrt(3), rel=1e-3)
    assert e.rms_to_exact == pytest.approx(a * cos / math.sqrt(3), rel=1e-3)
    assert e.mrms == pytest.approx(a / math.sqrt(3), rel=1e-3)
    assert e.max_dist == pytest.approx(a, rel=1e-9)
    assert e.area_fit == pytest.approx(1.0, rel=1e-12)
    assert e.area_exact == pytest.approx(1.0 / cos, rel=1e-12)
    # Sums add up: two copies have the same RMS and max.
    both = e + e
    assert both.mrms == pytest.approx(e.mrms, rel=1e-12)
    assert both.max_dist == e.max_dist


def main():
    for part, row in CASES:
        t0 = time.perf_counter()
        rec = reconstruct(SAMPLES / row["file"])
        seconds = time.perf_counter() - t0
        text, _ = table(row["file"], rec, score_reconstruction(rec, load_exact(part)), seconds)
        print(text + "\n")


if __name__ == "__main__":
    main()
