"""CAD faces on a boundary surface: partition, loops, and shared edge chains.

Method.md pipeline steps 3 and 4. The boundary triangles are labelled with face ids, from a
tag carried by surface cells when the file has one, otherwise by region growing over the
dihedral angle and then split where the curvature jumps (tangent junctions such as a fillet
on a plane, :mod:`meshcad_vtk.core.topology.segment`). Each face then gets its border loops (outer
first, holes after) and, per neighbouring face, the chains of mesh edges they share, split
at corners. Both faces see a chain as the same array of
:class:`~meshcad_vtk.core.topology.boundary.Boundary` point indices, so the CAD edge built from it
is shared (method.md, "a mesh edge on a face boundary is shared
by two faces").

Everything runs on arrays; Python loops are over faces, loops and chains only.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import segment as _segment
from .bends import split_bends
from .blends import split_blends
from ..options import OPTIONS
from .boundary import (Boundary, MeshEdges, border_cycles, boundary_surface, components,
                       unique_rows)
from .mesh import SURFACE_CELLS, VOLUME_CELLS, FEMesh
from .geometry import euler_characteristic, star_centre, torus_frame
from .primitives import keep_real_junctions, merge_curved_regions
from ...errors import InputError, MeshcadWarning

__all__ = [
    "DEFAULT_FEATURE_ANGLE", "SHARP_TURN_DEG", "FREE_BORDER", "Face", "partition",
    "build_faces", "faces_from_mesh", "corner_vertices",
]

#: Default dihedral angle (degrees) above which two triangles belong to different faces.
DEFAULT_FEATURE_ANGLE = OPTIONS["feature_angle"].default
#: Default of the curvature split of untagged faces.
DEFAULT_CURVATURE_SPLIT = OPTIONS["curvature_split"].default
#: A vertex where a chain turns by more than this (degrees), and by CORNER_CONTRAST times
#: more than the nodes beside it, is a corner.
SHARP_TURN_DEG = 60.0
CORNER_CONTRAST = 2.0
#: Neighbour id of an unshared (free) border of a shell.
FREE_BORDER = -1

# Surface cells: number of corner nodes (the facet key).
_SURFACE_CORNERS = {"triangle": 3, "triangle6": 3, "triangle7": 3,
                    "quad": 4, "quad8": 4, "quad9": 4}


@dataclass(repr=False)
class Face:
    """One CAD face: a connected set of boundary triangles with its border.

    Attributes
    ----------
    id : int
        Face id (the tag value when the face comes from a tag).
    name : str or None
        Name from the file (gmsh physical name, cell-set name), if any.
    points : (n, 3) float64
        The face's own points.
    triangles : (m, 3) int64
        Triangles, indices into ``points``, oriented as the boundary (outward).
    vertex_index : (n,) int64
        Index of each point in ``Boundary.points``.
    triangle_index : (m,) int64
        Index of each triangle in ``Boundary.triangles``.
    loops : list of (j,) int64
        Border loops as local point indices; each closes implicitly (first != last).
        The outer loop (longest in 3-D) comes first, holes after, longest first. They run
        with the face on their left seen from the triangles' normal side: the outer loop
        counter-clockwise, holes clockwise.
    neighbours : dict[int, list of (k,) int64]
        Neighbour face id (``FREE_BORDER`` = -1 for an unshared shell border) -> the edge
        chains shared with it, as ``Boundary.points`` indices. Chains run corner to corner;
        an open chain starts at its lower end index. A loop without any corner (a round
        hole's rim) is one closed chain whose first and last entries are equal: it starts
        at its lowest index and goes towards the lower of that vertex's two neighbours.
        Both faces of a chain hold identical arrays.
    body : int
        Connected component (of the boundary surface) the face belongs to.
    closed : bool
        True when the face has no border at all (for example a full sphere).
    """

    id: int
    name: str | None
    points: np.ndarray
    triangles: np.ndarray
    vertex_index: np.ndarray
    triangle_index: np.ndarray
    loops: list = field(default_factory=list)
    neighbours: dict = field(default_factory=dict)
    body: int = 0
    closed: bool = False

    def __repr__(self) -> str:
        name = f" {self.name!r}" if self.name else ""
        return (f"Face(id={self.id}{name}, {len(self.triangles)} triangles, "
                f"{len(self.loops)} loops, neighbours={sorted(self.neighbours)}, "
                f"body={self.body}, closed={self.closed})")


# --------------------------------------------------------------------------------------
# Geometry and option helpers
# --------------------------------------------------------------------------------------
def _unit_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p = points[triangles]
    nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(nrm, axis=1)
    # Degenerate triangles get a zero normal: they join a face only through their facet.
    return np.divide(nrm, length[:, None], out=np.zeros_like(nrm), where=length[:, None] > 0)


def _check_feature_angle(feature_angle) -> float:
    """The cosine of a valid feature angle (the option's own check)."""
    return math.cos(math.radians(OPTIONS["feature_angle"].check(feature_angle)))


# --------------------------------------------------------------------------------------
# Tags
# --------------------------------------------------------------------------------------
def _as_tag_values(values, name: str, cell_type: str, n: int) -> np.ndarray:
    v = np.asarray(values)
    if v.ndim == 2 and v.shape[1] == 1:
        v = v[:, 0]
    if v.shape != (n,):
        raise InputError(
            f"cell array {name!r} on {cell_type} has shape {v.shape}; a face tag needs one "
            f"integer per cell ({n},).")
    if np.issubdtype(v.dtype, np.integer):
        return v.astype(np.int64)
    if np.issubdtype(v.dtype, np.floating) and np.all(np.isfinite(v)) and np.all(v == np.round(v)):
        return v.astype(np.int64)
    raise InputError(
        f"cell array {name!r} on {cell_type} is not integer-valued (dtype {v.dtype}); "
        "name an integer face-id array.")


def _surface_arrays(mesh: FEMesh, surf_types: list[str]) -> list[str]:
    return sorted(n for n, by in mesh.cell_data.items() if any(t in by for t in surf_types))


def _surface_tags(mesh: FEMesh, face_array):
    """Find the face tag on the surface cells.

    Returns ``None`` or (keys (s, 4) int64, values (s,) int64, names dict, source str).
    """
    surf_types = [t for t in mesh.cells if t in SURFACE_CELLS and len(mesh.cells[t])]
    per_type = None
    names: dict = {}
    source = ""
    if face_array is not None:
        if not isinstance(face_array, str):
            raise InputError(f"face_array={face_array!r}: give the name of a cell array (str).")
        by_type = mesh.cell_data.get(face_array)
        surf_arrays = _surface_arrays(mesh, surf_types)
        if by_type is None:
            raise InputError(
                f"face_array={face_array!r}: the mesh has no such cell array. Cell arrays on "
                f"surface cells: {surf_arrays}; all cell arrays: {sorted(mesh.cell_data)}.")
        on_surface = [t for t in surf_types if t in by_type]
        if not on_surface:
            on_volume = [t for t in by_type if t in VOLUME_CELLS]
            where = (f"only on volume cells ({', '.join(on_volume)}): that is a body tag, "
                     "not a face tag" if on_volume else "on no surface cell")
            raise InputError(
                f"face_array={face_array!r} is {where}. Name an integer array carried by "
                f"surface cells; arrays on surface cells: {surf_arrays}.")
        per_type = {t: by_type[t] for t in on_surface}
        source = face_array
    else:
        for name in ("gmsh:geometrical", "gmsh:physical"):
            by_type = mesh.cell_data.get(name, {})
            on_surface = [t for t in surf_types if t in by_type]
            if on_surface:
                per_type = {t: by_type[t] for t in on_surface}
                source = name
                phys_names = {}
                for pname, val in mesh.field_data.items():
                    val = np.ravel(val)
                    if len(val) >= 2 and int(val[1]) == 2:
                        phys_names[int(val[0])] = str(pname)
                if name == "gmsh:physical":
                    names.update(phys_names)
                else:
                    names.update(_names_through_physical(mesh, per_type, phys_names))
                break
        if per_type is None:
            per_type = _cell_set_tags(mesh, surf_types, names)
            source = "cell_sets"
    if not per_type:
        return None
    keys, values = [], []
    for t, vals in per_type.items():
        conn = np.asarray(mesh.cells[t])
        key = np.full((len(conn), 4), -1, dtype=np.int64)
        nc = _SURFACE_CORNERS[t]
        key[:, :nc] = np.sort(conn[:, :nc], axis=1)
        keys.append(key)
        values.append(_as_tag_values(vals, source, t, len(conn)))
    return np.concatenate(keys), np.concatenate(values), names, source


def _names_through_physical(mesh: FEMesh, geometrical: dict, phys_names: dict) -> dict:
    """Names of gmsh entities: the physical group's name where an entity (CAD face) lies
    in exactly one named physical surface group."""
    phys = mesh.cell_data.get("gmsh:physical", {})
    pairs = [np.column_stack([np.ravel(g), np.ravel(phys[t])]).astype(np.int64)
             for t, g in geometrical.items() if t in phys and len(np.ravel(phys[t])) == len(np.ravel(g))]
    if not pairs or not phys_names:
        return {}
    uniq = np.unique(np.concatenate(pairs), axis=0)
    ent, count = np.unique(uniq[:, 0], return_counts=True)
    single = set(ent[count == 1].tolist())
    return {int(g): phys_names[int(p)] for g, p in uniq if int(g) in single and int(p) in phys_names}


def _cell_set_tags(mesh: FEMesh, surf_types: list[str], names: dict) -> dict:
    """Abaqus-style sets of surface cells -> per-type face ids (set order, first set wins)."""
    per_type: dict = {}
    k = 0
    for set_name, by_type in mesh.cell_sets.items():
        members = {t: np.asarray(idx, dtype=np.int64) for t, idx in by_type.items()
                   if t in surf_types and len(idx)}
        if not members:
            continue
        for t, idx in members.items():
            vals = per_type.setdefault(t, np.full(len(mesh.cells[t]), -1, dtype=np.int64))
            free = vals[idx] < 0
            vals[idx[free]] = k
        names[k] = str(set_name)
        k += 1
    return per_type


def _match_tags(facet_nodes: np.ndarray, keys: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Tag of each boundary facet (-1 when none) by equal sorted corner sets."""
    valid = values >= 0  # negative values mean "untagged"
    keys, values = keys[valid], values[valid]
    f = len(facet_nodes)
    inverse, counts, _ = unique_rows(np.concatenate([facet_nodes, keys]))
    tag = np.full(len(counts), -1, dtype=np.int64)
    groups, first = np.unique(inverse[f:], return_index=True)  # first surface cell wins
    tag[groups] = values[first]
    return tag[inverse[:f]]


# --------------------------------------------------------------------------------------
# Partition
# --------------------------------------------------------------------------------------
def _grow(boundary: Boundary, edges: MeshEdges, mask: np.ndarray, cos_feature: float) -> np.ndarray:
    """Region growing by dihedral angle over manifold edges, within ``mask``."""
    h1, h2 = edges.manifold_pairs()
    t1, t2 = edges.tri[h1], edges.tri[h2]
    normals = _unit_normals(boundary.points, boundary.triangles)
    dot = np.einsum("ij,ij->i", normals[t1], normals[t2])
    # Two triangles running along their edge the same way are oppositely oriented
    # (possible in a shell as given): compare their normals with one of them flipped.
    dot = np.where(edges.a[h1] == edges.a[h2], -dot, dot)
    link = (dot > cos_feature) | (boundary.facet[t1] == boundary.facet[t2])
    link &= mask[t1] & mask[t2]
    return components(len(boundary.triangles), t1[link], t2[link])


def _split_disconnected(labels: np.ndarray, edges: MeshEdges, names: dict) -> np.ndarray:
    """Give every edge-connected piece of a label its own id (largest piece keeps it)."""
    h1, h2 = edges.manifold_pairs()
    t1, t2 = edges.tri[h1], edges.tri[h2]
    link = labels[t1] == labels[t2]
    comp = components(len(labels), t1[link], t2[link])
    n_comp = int(comp.max()) + 1
    comp_label = np.empty(n_comp, dtype=np.int64)
    comp_label[comp] = labels
    size = np.bincount(comp, minlength=n_comp)
    ids, n_pieces = np.unique(comp_label, return_counts=True)
    split = ids[n_pieces > 1]
    if split.size == 0:
        return labels
    new_label = comp_label.copy()
    next_id = int(labels.max()) + 1
    for lab in split:  # loop over split faces only
        pieces = np.flatnonzero(comp_label == lab)
        pieces = pieces[np.argsort(-size[pieces], kind="stable")]
        base = names.get(int(lab))
        for k, c in enumerate(pieces[1:], start=2):
            new_label[c] = next_id
            if base is not None:
                names[next_id] = f"{base}.{k}"
            next_id += 1
    warnings.warn(
        f"face id(s) {split.tolist()} cover disconnected regions; each extra region became "
        f"a face of its own (new ids {int(labels.max()) + 1}..{next_id - 1}).",
        MeshcadWarning, stacklevel=3)
    return new_label[comp]



def _one_face(triangles, points):
    """Whether a closed face can stay one B-rep face: a topological sphere that is
    star-shaped about its centroid (:func:`star_centre`), or a torus met once by the rays
    from its core circle (:func:`torus_frame`); its angles then parametrize it
    one-to-one (the fit's "sphere" and "torus" bases)."""
    euler = euler_characteristic(triangles)
    if euler == 2:
        return star_centre(points, triangles)[1] > 0.0
    if euler == 0:
        return torus_frame(points, triangles)[1] > 0.0
    return False


def _split_closed(labels: np.ndarray, boundary: Boundary, edges: MeshEdges,
                  names: dict) -> np.ndarray:
    """Cut in two every face without a border that cannot stay one face (a closed
    freeform that is neither star-shaped nor a torus about a core circle) by the plane
    through its centroid across its longest axis: a B-rep face is trimmed by its loops,
    and such a surface has none to trim by. A face that can stay one face
    (:func:`_one_face`) goes to the B-rep on natural bounds."""
    lo, hi = edges.label_range(labels)
    bordered = np.concatenate([lo[lo != hi], hi[lo != hi], lo[edges.count == 1]])
    closed = np.setdiff1d(np.unique(labels), bordered)
    closed = np.array([lab for lab in closed  # loop over closed faces (a few)
                       if not _one_face(boundary.triangles[labels == lab],
                                        boundary.points)], dtype=np.int64)
    if len(closed) == 0:
        return labels
    corners = boundary.points[boundary.triangles]
    centre = corners.mean(axis=1)
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1)
    labels = labels.copy()
    next_id = int(labels.max()) + 1
    for lab in closed:  # loop over closed faces (a few)
        sel = np.flatnonzero(labels == lab)
        w = area[sel] / max(area[sel].sum(), 1e-300)
        c = w @ centre[sel]
        d = (centre[sel] - c) * np.sqrt(w)[:, None]
        axis = np.linalg.svd(d, full_matrices=False)[2][0]
        side = (centre[sel] - c) @ axis > 0
        labels[sel[side]] = next_id
        base = names.get(int(lab))
        if base is not None:
            names[next_id] = f"{base}.2"
        next_id += 1
    warnings.warn(
        f"face id(s) {closed.tolist()} have no border (closed surfaces); each was cut in two "
        f"across its longest axis so that the B-rep can trim it (new ids "
        f"{int(labels.max()) - len(closed) + 1}..{int(labels.max())}).",
        MeshcadWarning, stacklevel=3)
    # A half can fall apart on an odd shape: each piece a face of its own.
    return _split_disconnected(labels, edges, names)


def partition(boundary: Boundary, mesh: FEMesh, *, face_array: str | None = None,
              feature_angle: float = DEFAULT_FEATURE_ANGLE,
              curvature_split: bool = DEFAULT_CURVATURE_SPLIT) -> tuple[np.ndarray, dict]:
    """Label each boundary triangle with a face id.

    Tags, in order of preference: the integer cell array ``face_array`` on surface cells;
    else ``gmsh:geometrical`` (the CAD entity tag) on surface cells; else
    ``gmsh:physical`` (names from ``field_data``); else cell sets that contain surface
    cells (face ids 0, 1, ... in set order, set names kept; a cell in two sets takes the
    first). Tagged surface cells are matched to boundary facets by their corner-node sets.
    Boundary triangles that no tagged cell covers (or whose tag is negative) are segmented
    by feature angle into new ids above the largest tag, with a warning. Without any tag
    the whole surface is segmented that way: triangles across a manifold edge join when
    their normals differ by less than ``feature_angle``. With ``curvature_split`` each of
    those regions is then split where the principal curvatures jump, which separates
    faces that meet tangentially (a fillet and the planes it blends); faces whose
    curvature is continuous across the junction as well stay merged (see
    :func:`meshcad_vtk.core.topology.segment.curvature_split`). Tagged faces are never split by
    curvature. A face id that covers disconnected regions is split (largest region keeps
    the id; warning).

    Parameters
    ----------
    boundary : Boundary
        From :func:`~meshcad_vtk.core.topology.boundary.boundary_surface` of ``mesh``.
    mesh : FEMesh
        The mesh, for its surface cells, cell data, cell sets and field data.
    face_array : str, optional
        Name of an integer cell array on surface cells holding face ids. default: None.
    feature_angle : float, optional
        Dihedral angle in degrees, in (0, 180). default: 30.
    curvature_split : bool, optional
        Split feature-angle regions where the curvature jumps. default: True.

    Returns
    -------
    labels : (m,) int64
        Face id of each boundary triangle (all >= 0).
    names : dict[int, str or None]
        Every face id present -> its name, or None.

    Raises
    ------
    InputError
        Bad ``feature_angle`` or ``curvature_split``; ``face_array`` missing, not integer,
        or only on volume cells (a body tag, not a face tag).
    """
    cos_feature = _check_feature_angle(feature_angle)
    split = OPTIONS["curvature_split"].check(curvature_split)
    m = len(boundary.triangles)
    edges = MeshEdges(boundary.triangles, len(boundary.points))
    labels = np.full(m, -1, dtype=np.int64)
    names: dict = {}
    tags = _surface_tags(mesh, face_array)
    if tags is not None:
        keys, values, names, source = tags
        labels = _match_tags(boundary.facet_nodes, keys, values)[boundary.facet]
    untagged = labels < 0
    if np.any(untagged):
        comp = _grow(boundary, edges, untagged, cos_feature)
        # A coarse hole or boss cut into strips by the feature angle is one face again
        # when the strips' nodes lie on one cone, cylinder or sphere.
        h1, h2 = edges.manifold_pairs()
        comp = merge_curved_regions(boundary.points, boundary.triangles, comp,
                                    active=untagged, t1=edges.tri[h1], t2=edges.tri[h2])
        if split:
            # Tagged triangles are regions of their own that the split leaves alone.
            regions = np.where(untagged, comp, m + labels)
            cut = _segment.curvature_split(boundary.points, boundary.triangles, regions,
                                           active=untagged)
            comp = keep_real_junctions(boundary.points, boundary.triangles, regions, cut,
                                       t1=edges.tri[h1], t2=edges.tri[h2])
            # A fillet one element wide, cut along its middle by the feature angle, has
            # no triangle of its own curvature: its middle nodes lie on neither half.
            comp = split_blends(boundary.points, boundary.triangles, comp, active=untagged)
            # A pipe's bend and its straight legs meet with no jump in curvature all round
            # (after the blends: the new borders are tangent lines, no blend's middle).
            comp = split_bends(boundary.points, boundary.triangles, comp, active=untagged)
        _, fresh = np.unique(comp[untagged], return_inverse=True)
        base = int(labels.max()) + 1 if not np.all(untagged) else 0
        labels[untagged] = base + fresh.ravel()
        if tags is not None:
            how = "feature angle and curvature" if split else "feature angle"
            warnings.warn(
                f"{int(untagged.sum())} of {m} boundary triangles carry no '{source}' face "
                f"tag; segmented by {how} into {int(fresh.max()) + 1} new face(s) "
                f"(ids from {base}).", MeshcadWarning, stacklevel=2)
    labels = _split_disconnected(labels, edges, names)
    labels = _split_closed(labels, boundary, edges, names)
    names = {int(i): names.get(int(i)) for i in np.unique(labels)}
    return labels, names


# --------------------------------------------------------------------------------------
# Corners, loops, chains
# --------------------------------------------------------------------------------------
def _corner_mask(boundary: Boundary, edges: MeshEdges, labels: np.ndarray) -> np.ndarray:
    """Corners: 3+ faces meet, a free border meets a face border, or a sharp turn."""
    n = len(boundary.points)
    lo_lab, hi_lab = edges.label_range(labels)
    free = edges.count == 1
    feature = free | (lo_lab != hi_lab)
    lo_lab = np.where(free, FREE_BORDER, lo_lab)  # a free edge pairs its face with -1
    fe = np.flatnonzero(feature)
    vert = np.concatenate([edges.lo[fe], edges.hi[fe]])
    other = np.concatenate([edges.hi[fe], edges.lo[fe]])
    eid = np.concatenate([fe, fe])
    degree = np.bincount(vert, minlength=n)
    corner = (degree >= 3) | (degree == 1)

    # Vertices on exactly two feature edges: a corner if the face pair changes there or
    # the chain turns by more than SHARP_TURN_DEG.
    o = np.argsort(vert, kind="stable")
    vert, other, eid = vert[o], other[o], eid[o]
    first = np.flatnonzero(np.r_[True, vert[1:] != vert[:-1]]) if len(vert) else vert
    first = first[degree[vert[first]] == 2]
    v, e1, e2 = vert[first], eid[first], eid[first + 1]
    pair_change = (lo_lab[e1] != lo_lab[e2]) | (hi_lab[e1] != hi_lab[e2])
    d1 = boundary.points[other[first]] - boundary.points[v]
    d2 = boundary.points[other[first + 1]] - boundary.points[v]
    denom = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    cos_interior = np.einsum("ij,ij->i", d1, d2) / np.maximum(denom, np.finfo(float).tiny)
    # Turn angle = 180 deg - interior angle.
    turn = np.pi - np.arccos(np.clip(cos_interior, -1.0, 1.0))
    # A corner turns sharply where its neighbours along the chain do not: a coarse circle
    # (a hole of six segments turns 60 degrees at every node) is a smooth curve, a
    # polygon's corner stands out of straight sides. The neighbours' turns are 0 where
    # they are chain ends themselves.
    turn_at = np.zeros(n)
    turn_at[v] = turn
    beside = np.maximum(turn_at[other[first]], turn_at[other[first + 1]])
    sharp = (turn > math.radians(SHARP_TURN_DEG)) & (turn > CORNER_CONTRAST * beside)
    corner[v[pair_change | sharp]] = True

    # Vertices touched by three or more faces.
    vl = np.column_stack([boundary.triangles.ravel(), np.repeat(labels, 3)])
    _, _, firsts = unique_rows(vl)
    corner |= np.bincount(vl[firsts, 0], minlength=n) >= 3
    return corner


def corner_vertices(boundary: Boundary, labels: np.ndarray) -> np.ndarray:
    """Corner vertices of a partition, where chains start and end.

    Parameters
    ----------
    boundary : Boundary
    labels : (m,) int
        Face id per boundary triangle (from :func:`partition`).

    Returns
    -------
    (k,) int64
        Sorted indices into ``boundary.points``.
    """
    labels = _check_labels(boundary, labels)
    edges = MeshEdges(boundary.triangles, len(boundary.points))
    return np.flatnonzero(_corner_mask(boundary, edges, labels)).astype(np.int64)


def _canonical_open(chain: np.ndarray) -> np.ndarray:
    if chain[0] > chain[-1] or (chain[0] == chain[-1] and len(chain) > 2 and chain[1] > chain[-2]):
        return chain[::-1].copy()
    return chain


def _canonical_closed(loop: np.ndarray) -> np.ndarray:
    r = np.roll(loop, -int(np.argmin(loop)))
    if len(r) > 2 and r[1] > r[-1]:
        r = np.r_[r[:1], r[1:][::-1]]
    return np.r_[r, r[:1]]


def _loop_chains(loop: np.ndarray, nbr: np.ndarray, corner: np.ndarray):
    """Split one border loop (global vertices, neighbour per edge) into chains."""
    brk = corner[loop] | (nbr != np.roll(nbr, 1))
    if not np.any(brk):
        return [(int(nbr[0]), _canonical_closed(loop))]
    s0 = int(np.flatnonzero(brk)[0])
    loop, nbr, brk = np.roll(loop, -s0), np.roll(nbr, -s0), np.roll(brk, -s0)
    closed = np.r_[loop, loop[:1]]
    bounds = np.r_[np.flatnonzero(brk), len(loop)]
    return [(int(nbr[s]), _canonical_open(closed[s:e + 1]))
            for s, e in zip(bounds[:-1], bounds[1:])]


def _check_labels(boundary: Boundary, labels) -> np.ndarray:
    labels = np.asarray(labels)
    m = len(boundary.triangles)
    if labels.shape != (m,) or not np.issubdtype(labels.dtype, np.integer):
        raise InputError(
            f"labels has shape {labels.shape} and dtype {labels.dtype}; expected ({m},) "
            "integers, one face id per boundary triangle (see partition()).")
    if m and labels.min() < 0:
        raise InputError(f"labels contains {int(labels.min())}; face ids must be >= 0.")
    return labels.astype(np.int64)


def build_faces(boundary: Boundary, labels: np.ndarray, names: dict | None = None) -> list[Face]:
    """Build the faces of a partition with their loops and shared chains.

    Parameters
    ----------
    boundary : Boundary
    labels : (m,) int
        Face id per boundary triangle, >= 0.
    names : dict[int, str or None], optional
        Face names by id. default: None.

    Returns
    -------
    list of Face
        One per face id, by increasing id.

    Raises
    ------
    MeshTopologyError
        A face's border edges do not close into loops (inconsistent orientation).
    """
    labels = _check_labels(boundary, labels)
    names = names or {}
    pts = boundary.points
    edges = MeshEdges(boundary.triangles, len(pts))
    corner = _corner_mask(boundary, edges, labels)
    body = components(len(labels), edges.tri, edges.tri[edges.order[edges.start[edges.edge]]])

    # A half-edge is on its face's border when no other triangle of the face shares it.
    lab_h = labels[edges.tri]
    inverse, counts, _ = unique_rows(np.column_stack([edges.edge, lab_h]))
    border = counts[inverse] == 1
    lo_lab, hi_lab = edges.label_range(labels)
    mn, mx = lo_lab[edges.edge], hi_lab[edges.edge]
    nbr = np.where(mn == mx, FREE_BORDER, np.where(lab_h == mn, mx, mn))

    ids, tri_counts = np.unique(labels, return_counts=True)
    tri_groups = np.split(np.argsort(labels, kind="stable"), np.cumsum(tri_counts)[:-1])
    bh = np.flatnonzero(border)
    bh = bh[np.argsort(lab_h[bh], kind="stable")]
    bh_groups = np.split(bh, np.searchsorted(lab_h[bh], ids[1:]))

    faces = []
    for fid, tri_index, hes in zip(ids, tri_groups, bh_groups):  # loop over faces
        fid = int(fid)
        tri = boundary.triangles[tri_index]
        vertex_index = np.unique(tri)
        loops, neighbours = [], {}
        if len(hes):
            cycles = border_cycles(edges.a[hes], edges.b[hes], fid)
            glob = [edges.a[hes[c]] for c in cycles]
            length = [np.linalg.norm(pts[np.roll(g, -1)] - pts[g], axis=1).sum() for g in glob]
            for k in np.argsort(-np.asarray(length), kind="stable"):
                loops.append(np.searchsorted(vertex_index, glob[k]).astype(np.int64))
                for n_id, chain in _loop_chains(glob[k], nbr[hes[cycles[k]]], corner):
                    neighbours.setdefault(n_id, []).append(chain.astype(np.int64))
        faces.append(Face(
            id=fid, name=names.get(fid), points=pts[vertex_index],
            triangles=np.searchsorted(vertex_index, tri).astype(np.int64),
            vertex_index=vertex_index.astype(np.int64), triangle_index=tri_index.astype(np.int64),
            loops=loops, neighbours=neighbours, body=int(body[tri_index[0]]),
            closed=not len(hes)))
    return faces


def faces_from_mesh(mesh: FEMesh, *, face_array: str | None = None,
                    feature_angle: float = DEFAULT_FEATURE_ANGLE,
                    curvature_split: bool = DEFAULT_CURVATURE_SPLIT) -> list[Face]:
    """Boundary, partition and faces of a mesh in one call.

    Parameters
    ----------
    mesh : FEMesh
    face_array : str, optional
        Integer cell array on surface cells holding face ids (see :func:`partition`).
        default: None.
    feature_angle : float, optional
        Dihedral angle in degrees for segmentation without tags. default: 30.
    curvature_split : bool, optional
        Also split where the curvature jumps (tangent junctions), without tags.
        default: True.

    Returns
    -------
    list of Face
        Every face, however small, by increasing id. Point indices in ``neighbours``
        refer to ``boundary_surface(mesh).points``.
    """
    if not isinstance(mesh, FEMesh):
        raise InputError(f"faces_from_mesh needs an FEMesh (from read_fe), got {type(mesh).__name__}.")
    boundary = boundary_surface(mesh)
    labels, names = partition(boundary, mesh, face_array=face_array, feature_angle=feature_angle,
                              curvature_split=curvature_split)
    return build_faces(boundary, labels, names)
