"""Soft chains: where two faces meet tangentially (the cut through a closed face, a
tangent junction) the shared chain is a path of mesh edges, not a traced CAD edge. Its
curve is moved to where the two fitted surfaces meet (core/edges.blend_soft_chains)."""

import numpy as np

from helpers import box_grid, icosphere, radial_error
from meshcad_vtk.core.edges import curve_samples, edge_chains
from meshcad_vtk.core.model import fit_faces
from meshcad_vtk.core.topology.boundary import boundary_surface
from meshcad_vtk.core.topology.faces import build_faces, partition
from meshcad_vtk.core.topology.mesh import FEMesh

R = 10.0


def _sphere_halves(level):
    v, f = icosphere(level)
    mesh = FEMesh(points=R * v, cells={"triangle": f})
    b = boundary_surface(mesh)
    # The halves given (a whole sphere stays one face), cut across the centroids' first
    # principal axis: the cut zigzags between the triangles, and it is soft.
    c = b.points[b.triangles].mean(axis=1)
    axis = np.linalg.svd(c - c.mean(axis=0), full_matrices=False)[2][0]
    labels = ((c - c.mean(axis=0)) @ axis > 0).astype(np.int64)
    return build_faces(b, labels, {}), mesh


def test_the_cut_through_a_sphere_is_soft_a_box_edge_is_not():
    faces, _ = _sphere_halves(2)
    chains = edge_chains(faces, feature_angle=30.0)
    assert len(chains) == 1 and all(ch.soft for ch in chains.values())
    # Without a feature angle no chain is judged.
    assert not any(ch.soft for ch in edge_chains(faces).values())
    pts, hexes = box_grid((3, 2, 2))
    mesh = FEMesh(points=pts, cells={"hexahedron": hexes})
    b = boundary_surface(mesh)
    labels, names = partition(b, mesh)
    box = edge_chains(build_faces(b, labels, names), feature_angle=30.0)
    assert len(box) == 12 and not any(ch.soft for ch in box.values())


def test_the_blended_cut_lies_on_the_sphere_and_on_both_halves():
    faces, mesh = _sphere_halves(3)  # 642 nodes: the cut zigzags across the equator
    key, raw = next(iter(edge_chains(faces, feature_angle=30.0).items()))
    model = fit_faces(faces, mesh)
    new = model.chains[key]
    t = np.linspace(0.0, 1.0, 500, endpoint=False)
    before = R * radial_error(raw.curve.evaluate(t) / R)
    after = R * radial_error(new.curve.evaluate(t) / R)
    # The curve through the zigzag leaves the sphere between its nodes; the blended one
    # stays close (both against the exact sphere; measured 0.032 and 0.004).
    assert after.max() < 0.5 * before.max()
    # Both halves meet the blended curve well inside the mesh's own error (its facets'
    # centroids against the sphere; measured gaps 0.006 against 0.045).
    facets = np.concatenate([f.points[f.triangles].mean(axis=1) for f in faces])
    mesh_error = R * radial_error(facets / R).max()
    for fr in model.faces:
        cs = curve_samples(fr.face, model.chains)
        _, _, feet = fr.surface.project(cs)
        assert np.linalg.norm(feet - cs, axis=1).max() < 0.25 * mesh_error


def test_a_hard_chain_moves_onto_where_its_surfaces_meet():
    """A box's edge curve pushed off the edge: meet_chains brings it back onto the line
    where the two planes cross (Newton on the tangent planes: exact for planes), and a
    soft chain is left alone."""
    from dataclasses import replace

    from meshcad_vtk.core.edges import meet_chains
    from meshcad_vtk.core.spline.curves import fit_edge_curve

    pts, hexes = box_grid((3, 2, 2))
    mesh = FEMesh(points=pts, cells={"hexahedron": hexes})
    b = boundary_surface(mesh)
    labels, names = partition(b, mesh)
    model = fit_faces(build_faces(b, labels, names), mesh)
    fits = {r.id: (r.face, r.surface, r.surface.fit_report.uv[: len(r.face.points)])
            for r in model.faces}
    key, ch = next((k, c) for k, c in model.chains.items() if len(c.points) > 2)
    # Off the edge by 1e-3 (the box is 1 x 2 x 1.5), along the edge's outward diagonal.
    centre = pts.mean(axis=0)
    mid = ch.points[len(ch.points) // 2]
    out = mid - centre
    line = ch.points[-1] - ch.points[0]
    out -= line * (out @ line) / (line @ line)
    shift = 1e-3 * out / np.linalg.norm(out)
    pushed = ch.points + shift
    pushed[0], pushed[-1] = ch.points[0], ch.points[-1]
    chains = dict(model.chains)
    chains[key] = replace(ch, curve=fit_edge_curve(pushed), points=pushed)
    met = meet_chains(chains, fits)
    t = np.linspace(0.0, 1.0, 41)
    on = met[key].curve.evaluate(t)
    # Distance to the exact edge: the line through the chain's end nodes.
    d = on - ch.points[0]
    u = line / np.linalg.norm(line)
    off = np.linalg.norm(d - np.outer(d @ u, u), axis=1)
    assert off.max() < 1e-8
    soft = replace(ch, soft=True, curve=fit_edge_curve(pushed), points=pushed)
    assert meet_chains({**chains, key: soft}, fits)[key] is soft
