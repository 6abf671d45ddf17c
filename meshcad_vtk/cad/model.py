"""A fitted model (:class:`meshcad_vtk.core.model.Model`) to its B-rep and STEP file.

The two steps every caller shares: the command line's :class:`~meshcad_vtk.pipeline.Reconstruction`
and the VTK STEP writer, which rebuilds a Model from FitFaces' blocks without refitting.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..core.edges import meet_chains, plan_edges
from ..core.model import PRECISION, mesh_volume
from ..core.topology.faces import FREE_BORDER
from ..errors import MeshcadError


#: Rounds of refitting the faces the B-rep could not build (or its check failed) on
#: another base: each round tries each such face's next base, so two reach every
#: alternative a face usually has (a tube: cylinder, annulus; a disk: plane, harmonic).
BREP_RETRIES = 2


def build_brep(model, *, progress=None):
    """Trim the fitted faces by their shared edge curves and sew them into shells/solids.

    A face the kernel cannot build, or that the model check blames, is fitted again on
    its next base (:data:`BREP_RETRIES` rounds) and the B-rep rebuilt; the best round
    (fewest failed faces, then a valid model, then the smallest gap) is kept. A face
    that still fails is marked failed in ``model.faces`` (status, reason; no surface if
    the kernel could not build it) and the rest carries on; its neighbours then end on
    free edges (an open shell). Each built face gets its ``max_edge_tolerance``;
    ``model.timings["brep"]`` the seconds. ``progress(fraction, text)`` is told of each
    face the first round builds.

    Returns
    -------
    meshcad_vtk.cad.brep.BRep
    """
    from ..core.model import refit_face

    t0 = time.perf_counter()
    if not any(f.ok for f in model.faces):
        raise MeshcadError("no face was fitted, so there is no B-rep to build.")
    original = list(model.faces)
    fits = list(original)
    tried = {}
    best = None
    for round_ in range(BREP_RETRIES + 1):
        # Each round builds on copies: a round that does worse leaves no trace.
        model.faces = [replace(f) for f in fits]
        brep = _build_once(model, progress if round_ == 0 else None)
        score = (len(model.failed), not brep.valid, brep.max_edge_tolerance)
        if best is None or score < best[0]:
            best = (score, brep, model.faces, list(fits))
        bad = [i for i, f in enumerate(model.faces)
               if f.status == "failed" and f.reason.startswith("B-rep") and fits[i].ok]
        if not bad or round_ == BREP_RETRIES:
            break
        changed = False
        for i in bad:  # loop over the failed faces (a few)
            used = tried.setdefault(fits[i].id, set())
            used.add(fits[i].surface.fit_report.base)
            new = refit_face(model, fits[i], used)
            if new is not None:
                new.note = (f"refitted on the {new.surface.fit_report.base} base: the "
                            f"{fits[i].surface.fit_report.base} one failed "
                            f"({model.faces[i].reason})")
                fits[i] = new
                changed = True
        if not changed:
            break
    _, brep, faces, used = best
    # The caller's FaceResults stay the model's where their fit was kept.
    for i, f in enumerate(faces):
        if used[i] is original[i]:
            original[i].__dict__.update(f.__dict__)
            faces[i] = original[i]
    model.faces = faces
    model.timings["brep"] = time.perf_counter() - t0
    return brep


def _build_once(model, progress=None):
    """One B-rep of the model's fitted faces, and the model check on it."""
    from .brep import build_brep as build

    ok = [f for f in model.faces if f.ok]
    if not ok:
        raise MeshcadError("no face was fitted, so there is no B-rep to build.")
    uv = {f.id: f.surface.fit_report.uv[: len(f.face.points)] for f in ok}
    periodic = {f.id: bool(f.surface.periodic[0]) for f in ok}
    chains = model.chains
    if chains:
        # The edges where the surfaces meet, not where the nodes' curve runs: the gap a
        # sparse face's net leaves to its curve would be the edge's tolerance.
        chains = meet_chains(chains, {f.id: (f.face, f.surface, uv[f.id]) for f in ok},
                                  tolerance=model.options.tolerance,
                                  feature_angle=model.options.feature_angle)
    plan = plan_edges([f.face for f in ok], uv, periodic, chains=chains,
                      surfaces={f.id: f.surface for f in ok})
    brep = build([(f.face, f.surface, uv[f.id]) for f in ok], plan,
                 precision=PRECISION * model.mesh.diagonal, progress=progress)
    for f in ok:
        fb = brep.faces_built.get(f.id)
        if fb is None:
            continue
        if fb.status != "ok":
            f.status, f.reason = "failed", fb.reason
            f.surface = None
        else:
            f.max_edge_tolerance = fb.max_edge_tolerance
    check_model(model, brep, chains=chains)
    return brep


#: Largest edge tolerance of a valid model, relative to its diagonal: a gap a user sees
#: (in an assembly, in a CAM tool) is no valid model, whatever the kernel's own check says.
EDGE_TOLERANCE_LIMIT = 1e-3
#: What the solids' volume may differ from the mesh's beyond the volume the fitted faces
#: explain (their signed volume against the facets), relative to the mesh's.
VOLUME_SLACK = 0.005


def check_model(model, brep, chains=None):
    """The checks a valid model must pass beyond OCCT's: no gap (edge tolerance above
    :data:`EDGE_TOLERANCE_LIMIT` of the diagonal), every body of a closed mesh a solid,
    and a volume the fitted faces explain (within :data:`VOLUME_SLACK`).

    A face the checks blame is marked failed (status, reason: so it counts, and the
    exit code says so); ``brep.valid`` becomes False and ``brep.problems`` says why.

    Returns
    -------
    list of str
        The problems found (empty when the model passes).
    """
    diag = model.mesh.diagonal
    limit = EDGE_TOLERANCE_LIMIT * diag
    problems = []
    built = [f for f in model.faces if f.ok and f.id in brep.faces_built
             and brep.faces_built[f.id].shape is not None]
    for f in built:
        tol = brep.faces_built[f.id].max_edge_tolerance
        if tol > limit:
            _blame(f, f"B-rep check: an edge of this face is {tol:.3g} from it, above "
                      f"{EDGE_TOLERANCE_LIMIT:g} of the model's diagonal ({limit:.3g})")
    blamed = any(f.status == "failed" and f.reason.startswith("B-rep check")
                 for f in model.faces)
    if not blamed and brep.max_edge_tolerance > limit and built:
        # Sewing widened an edge beyond every face's own: blame the face whose edges were
        # already the worst (the best guess at which surface leaves the curve).
        f = max(built, key=lambda f: brep.faces_built[f.id].max_edge_tolerance)
        _blame(f, f"B-rep check: sewn, an edge of the model is {brep.max_edge_tolerance:.3g} "
                  f"from its faces, above {EDGE_TOLERANCE_LIMIT:g} of the model's diagonal "
                  f"({limit:.3g}); this face's edges were the farthest before sewing")
        blamed = True
    if blamed:
        problems.append(f"edge tolerance {brep.max_edge_tolerance:.3g} above {limit:.3g} "
                        f"({EDGE_TOLERANCE_LIMIT:g} of the diagonal)")
    problems += _check_reach(model, brep, built, model.chains if chains is None else chains)
    closed_mesh = not any(FREE_BORDER in f.face.neighbours for f in model.faces)
    if closed_mesh and brep.shells:
        problems.append(f"{brep.shells} bod{'y is' if brep.shells == 1 else 'ies are'} an "
                        "open shell, though the mesh is closed")
    if closed_mesh and brep.solids and not brep.shells:
        mesh_vol = mesh_volume(model.faces)
        # What the fitted faces explain, two ways: facet by facet to first order (it
        # misses the curvature term: 2% on a sphere of 27 nodes), and the volume their
        # surfaces bound sampled over the mesh's (u, v) triangles (off where a base is
        # singular, as a cylinder's axis through a cap); the nearer one counts. The
        # sampling (and the Gauss rule it picks: _remeasure) only where OCCT's volume
        # and the first-order one disagree: on a large part it costs seconds.
        from .brep import GPROP_AGREE

        first = mesh_vol + sum(f.deviation.volume_change for f in built if f.deviation)
        explained = first
        areas = None
        if abs(brep.volume - first) > GPROP_AGREE * abs(first):
            areas, sampled_volume = _sampled(model)
            brep.volume = _remeasure(brep, sampled_volume)
            explained = min((first, sampled_volume), key=lambda v: abs(brep.volume - v))
            if abs(brep.volume - explained) > VOLUME_SLACK * abs(mesh_vol):
                # The sampled volume is off by its own chords, second order in the
                # lattice step (a coarse sphere's facets are large): before blaming,
                # extrapolate it from a lattice twice as fine (Richardson, error h^2).
                finer = _sampled(model, samples=8)[1]
                rich = finer + (finer - sampled_volume) / 3.0
                explained = min((first, rich), key=lambda v: abs(brep.volume - v))
        if abs(brep.volume - explained) > VOLUME_SLACK * abs(mesh_vol):
            problems.append(
                f"the solids' volume {brep.volume:.6g} differs from the mesh's {mesh_vol:.6g} "
                f"by {100 * (brep.volume - mesh_vol) / mesh_vol:+.2f}%, beyond what the "
                f"fitted faces explain ({100 * (explained - mesh_vol) / mesh_vol:+.2f}%) and "
                f"{100 * VOLUME_SLACK:g}%")
            worst = _worst_area(built, brep, areas if areas is not None else _sampled(model)[0])
            if worst is not None:
                f, a_brep, a_mesh = worst
                _blame(f, f"B-rep check: the trimmed face's area {a_brep:.6g} is not its "
                          f"mesh's {a_mesh:.6g} (the solid's volume is off)")
    if problems:
        brep.valid = False
        brep.problems = list(brep.problems) + problems
    return problems


#: A trimmed face may reach this many times beyond its mesh what its fit's own figures
#: allow (the largest of its chordal max distance, its edges' arcs over their chords, its
#: edge tolerance and its fit tolerance): they are sampled maxima, and a fold or a trim
#: outside the mesh reaches far beyond.
REACH_MARGIN = 2.0


def _check_reach(model, brep, built, chains):
    """Blame a face whose trimmed B-rep face reaches farther from its mesh than its fit
    and its edges explain: the surface folds over between the nodes and its edges (a net
    larger than the data holds), or the trim runs outside the fitted region. Neither
    shows in the fit's figures, which sample the surface over the mesh's (u, v)
    triangles; the kernel's triangulation of the trimmed face does."""
    from ..core.edges import chain_sag
    from ..core.topology.geometry import TriangleMesh
    from .step import triangulate_face
    from ..errors import KernelError

    diag = model.mesh.diagonal
    out = []
    for f in built:
        fb = brep.faces_built[f.id]
        size = float(np.linalg.norm(np.ptp(f.face.points, axis=0)))
        try:
            nodes, _ = triangulate_face(fb.shape, deflection=min(1e-3 * diag, 1e-2 * size))
        except (KernelError, RuntimeError):
            continue
        reach = float(TriangleMesh(f.face.points, f.face.triangles).closest(nodes)[0].max())
        sag = max([chain_sag(chains[tuple(int(x) for x in c)])
                   for cs in f.face.neighbours.values() for c in cs
                   if chains and tuple(int(x) for x in c) in chains] or [0.0])
        # Within the fit's tolerance is no fold, whatever the figures' own sizes.
        allowed = REACH_MARGIN * max(f.deviation.max_dist if f.deviation else 0.0, sag,
                                     fb.max_edge_tolerance, f.surface.fit_report.tolerance)
        if reach > allowed:
            _blame(f, f"B-rep check: the trimmed face reaches {reach:.3g} from its mesh, "
                      f"beyond what its fit ({f.deviation.max_dist:.3g}) and its edges' arcs "
                      f"({sag:.3g}) explain: the surface folds between its nodes and edges, "
                      f"or is trimmed outside them")
            out.append(f"face {f.id} reaches {reach:.3g} from its mesh (fold or trim)")
    return out


def _blame(fr, reason):
    fr.status, fr.reason = "failed", reason


def _mesh_area(fr):
    p, t = fr.face.points, fr.face.triangles
    return 0.5 * float(np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]),
                                      axis=1).sum())


def _sampled(model, samples=4):
    """Per face id the area of its surface sampled over its mesh's (u, v) triangles, and
    the volume they bound: the references OCCT's measures are checked against
    (:data:`~meshcad_vtk.cad.brep.GPROP_EPS`). No distances (the closest-point search
    was 10 of the 15 s the B-rep took on a part of 100k triangles)."""
    pts, tris, data = model.sampled(samples=samples, distances=False)
    a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    centre = pts.mean(axis=0) if len(pts) else np.zeros(3)
    volume = float(np.einsum("ij,ij->i", a - centre, np.cross(b - centre, c - centre)).sum()) / 6
    owner = data["face_id"][tris[:, 0]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    ids, inv = np.unique(owner, return_inverse=True)
    return dict(zip(ids.tolist(), np.bincount(inv.ravel(), area).tolist())), volume


def _remeasure(brep, reference):
    """The solids' volume, each by the Gauss rule that comes closer to the reference."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    from .brep import GPROP_AGREE, shape_volume

    if abs(brep.volume - reference) <= GPROP_AGREE * abs(reference):
        return brep.volume
    solids = []
    exp = TopExp_Explorer(brep.shape, TopAbs_SOLID)
    while exp.More():
        solids.append(exp.Current())
        exp.Next()
    adaptive = sum(shape_volume(sol, adaptive=True) for sol in solids)
    return min((brep.volume, adaptive), key=lambda v: abs(v - reference))


def _worst_area(built, brep, areas):
    """The built face whose trimmed area departs most from its mesh's: (face, B-rep area,
    mesh area), or None."""
    from .brep import face_area

    worst, out = -1.0, None
    for f in built:
        a_mesh = _mesh_area(f)
        a_brep = face_area(brep.faces_built[f.id].shape, reference=areas.get(f.id))
        rel = abs(a_brep - a_mesh) / max(a_mesh, 1e-300)
        if rel > worst:
            worst, out = rel, (f, a_brep, a_mesh)
    return out


def write_step(model, brep, path, *, schema="ap214", units="mm"):
    """Write a model's B-rep as STEP, atomically, each face named after its FE face (set
    name, else ``face_<id>``), the input file in the header; the file is read back and its
    face count checked (:func:`meshcad_vtk.cad.step.write_step`).

    Returns
    -------
    dict
        ``faces`` and ``max_edge_tolerance`` of the file as OCCT reads it back.
    """
    from .step import write_step as write

    t0 = time.perf_counter()
    names = []
    for f in model.faces:
        fb = brep.faces_built.get(f.id)
        if fb is not None and fb.shape is not None:
            names.append((fb.shape, f.name or f"face_{f.id}"))
    out = write(brep.shape, path, names=names, schema=schema, units=units,
                source=model.mesh.source or "")
    if out["changed"]:
        # The file is not the model: say so face by face (status, exit code, report).
        by_name = {f.name or f"face_{f.id}": f for f in model.faces}
        for name, built, read in out["changed"]:
            f = by_name.get(name)
            if f is not None and f.ok:
                _blame(f, f"STEP check: read back, the face's area is {read:.6g}, built "
                          f"{built:.6g}: the reader re-trims it on another branch of a "
                          f"surface that folds near its border")
        brep.valid = False
        brep.problems = list(brep.problems) + [
            f"{len(out['changed'])} face(s) read back from the STEP file differ from the "
            f"built ones ({', '.join(n for n, _, _ in out['changed'])})"]
    model.timings["step"] = time.perf_counter() - t0
    return out
