"""The outer surface of an FE mesh as oriented triangles (method.md, pipeline step 2).

Boundary facets of the volume cells are the facets that occur exactly once, found in one
vectorised pass over sorted corner ids (as ``trimesh.grouping.group_rows(require_count=1)``).
Quads are split along the shorter diagonal. Quadratic facets are split into linear
sub-triangles through their mid-side (and centre) nodes, so those nodes stay on the surface.

Node orderings are meshio's, which are VTK's. Each cell's facets are listed outward for a
positively oriented cell; a cell whose signed volume is negative (for example a gmsh-ordered
wedge, whose base triangle turns the other way) has its facets reversed, so the surface is
outward whatever the convention of the file.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .mesh import SURFACE_CELLS, VOLUME_CELLS, FEMesh
from ...errors import MeshcadWarning, MeshTopologyError

__all__ = ["Boundary", "boundary_surface", "unique_rows", "MeshEdges", "border_cycles",
           "components"]


# --------------------------------------------------------------------------------------
# Cell templates (meshio / VTK node ordering)
# --------------------------------------------------------------------------------------
# Corner cycles of each facet, outward for a cell of positive volume.
_TET_FACES = ((0, 2, 1), (0, 1, 3), (1, 2, 3), (2, 0, 3))
_HEX_FACES = ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))
_WEDGE_FACES = ((0, 1, 2), (3, 5, 4), (0, 3, 4, 1), (1, 4, 5, 2), (2, 5, 3, 0))
_PYRAMID_FACES = ((0, 3, 2, 1), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4))

# Mid-edge nodes in node order, from node index n_corners on (VTK).
_TET_EDGES = ((0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3))
_HEX_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
              (0, 4), (1, 5), (2, 6), (3, 7))
_WEDGE_EDGES = ((0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3), (0, 3), (1, 4), (2, 5))
_PYRAMID_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (1, 4), (2, 4), (3, 4))

# hexahedron27 face-centre nodes 20..25: -x, +x, -y, +y, -z, +z (VTK, as meshio permutes gmsh).
_HEX27_CENTRES = {frozenset((0, 3, 4, 7)): 20, frozenset((1, 2, 5, 6)): 21,
                  frozenset((0, 1, 4, 5)): 22, frozenset((2, 3, 6, 7)): 23,
                  frozenset((0, 1, 2, 3)): 24, frozenset((4, 5, 6, 7)): 25}

# type -> (number of nodes, corner faces, mid-edge table or None, face-centre table or None)
_VOLUME_TEMPLATES = {
    "tetra": (4, _TET_FACES, None, None),
    "tetra10": (10, _TET_FACES, _TET_EDGES, None),
    "hexahedron": (8, _HEX_FACES, None, None),
    "hexahedron20": (20, _HEX_FACES, _HEX_EDGES, None),
    "hexahedron27": (27, _HEX_FACES, _HEX_EDGES, _HEX27_CENTRES),
    "wedge": (6, _WEDGE_FACES, None, None),
    "wedge15": (15, _WEDGE_FACES, _WEDGE_EDGES, None),
    "pyramid": (5, _PYRAMID_FACES, None, None),
    "pyramid13": (13, _PYRAMID_FACES, _PYRAMID_EDGES, None),
    # meshio passes gmsh's order through for these two, which is not VTK's for the
    # mid-side nodes; only their corners are used (a warning says so).
    "wedge18": (18, _WEDGE_FACES, None, None),
    "pyramid14": (14, _PYRAMID_FACES, None, None),
}
_CORNERS_ONLY = ("wedge18", "pyramid14")

# surface type -> (number of nodes, number of corners, facet kind)
_SURFACE_TEMPLATES = {
    "triangle": (3, 3, "tri3"), "triangle6": (6, 3, "tri6"), "triangle7": (7, 3, "tri7"),
    "quad": (4, 4, "quad4"), "quad8": (8, 4, "quad8"), "quad9": (9, 4, "quad9"),
}

# Linear sub-triangles of each facet kind, as local node indices of the facet's own
# ordering (tri6: a b c ab bc ca; quad8: a b c d ab bc cd da; quad9: ... centre).
# Quads in these lists are split along their shorter diagonal at run time.
_SUB_TRIANGLES = {
    "tri3": ((0, 1, 2),),
    "tri6": ((0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)),
    "tri7": ((0, 3, 6), (3, 1, 6), (1, 4, 6), (4, 2, 6), (2, 5, 6), (5, 0, 6)),
    "quad4": (),
    "quad8": ((0, 4, 7), (1, 5, 4), (2, 6, 5), (3, 7, 6)),
    "quad9": (),
}
_SUB_QUADS = {
    "tri3": (), "tri6": (), "tri7": (),
    "quad4": ((0, 1, 2, 3),),
    "quad8": ((4, 5, 6, 7),),
    "quad9": ((0, 4, 8, 7), (4, 1, 5, 8), (8, 5, 2, 6), (7, 8, 6, 3)),
}


def _facet_templates(cell_type: str) -> list[tuple[str, tuple[int, ...]]]:
    """Facets of one volume type as (kind, local node indices in facet order)."""
    _, faces, edges, centres = _VOLUME_TEMPLATES[cell_type]
    n_corners = 1 + max(max(f) for f in faces)
    mid = {}
    if edges is not None:
        mid = {frozenset(e): n_corners + i for i, e in enumerate(edges)}
    out = []
    for face in faces:
        k = len(face)
        nodes = list(face)
        if edges is not None:
            nodes += [mid[frozenset((face[i], face[(i + 1) % k]))] for i in range(k)]
        if centres is not None and k == 4:
            nodes.append(centres[frozenset(face)])
        kind = {3: "tri3", 6: "tri6", 4: "quad4", 8: "quad8", 9: "quad9"}[len(nodes)]
        out.append((kind, tuple(nodes)))
    return out


# --------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------
@dataclass
class Boundary:
    """The boundary surface of a mesh as outward triangles.

    Attributes
    ----------
    points : (n, 3) float64
        Coordinates of the boundary nodes only (corner and mid-side nodes).
    node_index : (n,) int64
        Index of each boundary node in ``mesh.points``.
    triangles : (m, 3) int64
        Linear triangles, indices into ``points``, counter-clockwise seen from outside
        (outward normals) for a volume mesh; as given for a shell.
    facet : (m,) int64
        The source facet of each triangle, index into ``facet_nodes``.
    facet_nodes : (f, 4) int64
        Sorted corner node ids (indices into ``mesh.points``) of each facet, padded with
        -1 for triangles. Used to match tagged surface cells.
    cell_type : (f,) str
        meshio type of the cell each facet belongs to: the owning volume cell, or the
        surface cell itself for a shell.
    cell_index : (f,) int64
        Index of that cell in ``mesh.cells[cell_type]``.
    solid : bool
        True when the surface comes from volume cells, False for a shell mesh.
    """

    points: np.ndarray
    node_index: np.ndarray
    triangles: np.ndarray
    facet: np.ndarray
    facet_nodes: np.ndarray
    cell_type: np.ndarray
    cell_index: np.ndarray
    solid: bool

    def __repr__(self) -> str:
        kind = "solid" if self.solid else "shell"
        return (f"Boundary({kind}, {len(self.points)} points, {len(self.triangles)} "
                f"triangles, {len(self.facet_nodes)} facets)")


# --------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------
def unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group identical integer rows.

    One packed sort key (:func:`_row_key`) replaces ``np.unique(axis=0)``, whose
    ``return_inverse`` shape changed between numpy 1.x and 2.x, and is several times
    faster than a lexsort over the columns on millions of facets.

    Parameters
    ----------
    rows : (r, c) int
        Rows to group.

    Returns
    -------
    inverse : (r,) int64
        Group id of each row; groups are numbered in sorted row order.
    counts : (g,) int64
        Number of rows in each group.
    first : (g,) int64
        The lowest index of each group's rows.
    """
    rows = np.asarray(rows)
    if len(rows) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    key = _row_key(rows.reshape(len(rows), -1))
    # Unstable: about twice as fast as a stable sort; ``first`` is then made each group's
    # lowest index, which is what a stable sort gives.
    order = np.argsort(key)
    sk = key[order]
    new = np.ones(len(rows), dtype=bool)
    new[1:] = sk[1:] != sk[:-1]
    first = np.minimum.reduceat(order, np.flatnonzero(new))
    group_sorted = np.cumsum(new) - 1
    inverse = np.empty(len(rows), dtype=np.int64)
    inverse[order] = group_sorted
    counts = np.bincount(group_sorted).astype(np.int64)
    return inverse, counts, first.astype(np.int64)


def _row_key(rows: np.ndarray) -> np.ndarray:
    """One int64 per row whose order is the rows' lexicographic order.

    Columns are packed into the key's bits; when the next column does not fit, the key so
    far is replaced by its dense rank (fewer bits, same order). A lexsort over four columns
    of 2.6 million facets took 2.1 s, this 0.5 s.
    """
    cols = rows.astype(np.int64) - rows.min(axis=0).astype(np.int64)
    key = cols[:, 0].copy()
    used = _bits(key)
    for j in range(1, cols.shape[1]):
        bits = _bits(cols[:, j])
        if used + bits > 63:
            key = _dense_rank(key)
            used = _bits(key)
        if used + bits > 63:
            raise MeshTopologyError(f"unique_rows: a column spans 2^{bits} values; "
                                    "node and cell indices must fit in 62 bits.")
        key = (key << bits) | cols[:, j]
        used += bits
    return key


def _bits(values: np.ndarray) -> int:
    """Bits that hold the largest of some non-negative integers (at least 1)."""
    return max(int(values.max()), 1).bit_length()


def _dense_rank(key: np.ndarray) -> np.ndarray:
    """0, 1, ... in the order of ``key``, equal keys equal ranks."""
    order = np.argsort(key)
    sk = key[order]
    new = np.ones(len(key), dtype=bool)
    new[1:] = sk[1:] != sk[:-1]
    rank = np.empty(len(key), dtype=np.int64)
    rank[order] = np.cumsum(new) - 1
    return rank


class MeshEdges:
    """The edge table of a triangle set: its half-edges grouped into undirected edges.

    Half-edge ``h = 3 t + k`` runs ``a[h] -> b[h]``, from corner k of triangle t to
    corner k + 1. Edges are numbered in sorted (lo, hi) order.

    Attributes
    ----------
    a, b, tri : (3m,) int64
        Half-edge ends and triangle.
    edge : (3m,) int64
        The undirected edge of each half-edge.
    lo, hi : (E,) int64
        Edge ends, lo < hi.
    count : (E,) int64
        Half-edges (triangles) on each edge: 1 on a border, 2 inside a manifold.
    order, start : (3m,), (E,) int64
        Half-edges sorted by edge (stable), and where each edge's group starts.
    """

    def __init__(self, triangles, n_points):
        triangles = np.asarray(triangles, dtype=np.int64)
        m = len(triangles)
        self.a = triangles.ravel()
        self.b = triangles[:, [1, 2, 0]].ravel()
        self.tri = np.repeat(np.arange(m, dtype=np.int64), 3)
        lo = np.minimum(self.a, self.b)
        hi = np.maximum(self.a, self.b)
        key = lo * np.int64(max(int(n_points), 1)) + hi
        self.order = np.argsort(key, kind="stable")
        sk = key[self.order]
        new = np.ones(len(sk), dtype=bool)
        new[1:] = sk[1:] != sk[:-1]
        self.start = np.flatnonzero(new)
        self.edge = np.empty(len(sk), dtype=np.int64)
        self.edge[self.order] = np.cumsum(new) - 1
        self.count = np.diff(np.append(self.start, len(sk)))
        self.lo = lo[self.order[self.start]]
        self.hi = hi[self.order[self.start]]

    @cached_property
    def edges(self):
        """(E, 2) int64: lo, hi per edge."""
        return np.column_stack([self.lo, self.hi])

    @property
    def tri_edge(self):
        """(m, 3) int64: the edge of each triangle side (corner k to k + 1)."""
        return self.edge.reshape(-1, 3)

    @property
    def tri_flip(self):
        """(m, 3) bool: the triangle side runs hi -> lo."""
        return (self.a > self.b).reshape(-1, 3)

    def manifold_pairs(self):
        """The two half-edges of every edge used by exactly two triangles."""
        s = self.start[self.count == 2]
        return self.order[s], self.order[s + 1]

    def label_range(self, labels):
        """Smallest and largest triangle label around each edge."""
        lab = labels[self.tri][self.order]
        return np.minimum.reduceat(lab, self.start), np.maximum.reduceat(lab, self.start)

    def border_half_edges(self):
        """Half-edges on an edge of one triangle only, in half-edge order."""
        return np.flatnonzero(self.count[self.edge] == 1)

    def border_nodes(self, n):
        """(n,) bool: nodes on a border edge."""
        out = np.zeros(n, dtype=bool)
        h = self.border_half_edges()
        out[self.a[h]] = True
        out[self.b[h]] = True
        return out


def components(n, i, j):
    """Connected component (n,) int64 of n nodes joined by the pairs (i, j)."""
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n, n))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def _cycles(succ: np.ndarray) -> list[np.ndarray]:
    """Cycles of a permutation, each in successor order starting at its smallest element.

    Pointer jumping (log2 of the length rounds of array ops): first the smallest index of
    each cycle, then, with each cycle cut before it, the distance to the cut.
    """
    n = len(succ)
    rep = np.arange(n)
    p = succ.copy()
    span = 1
    while span < n:
        rep = np.minimum(rep, rep[p])
        p = p[p]
        span *= 2
    nxt = succ.copy()
    last = succ == rep  # the element before the cycle's start
    nxt[last] = np.flatnonzero(last)
    dist = (~last).astype(np.int64)
    span = 1
    while span < n:
        dist = dist + dist[nxt]
        nxt = nxt[nxt]
        span *= 2
    order = np.lexsort((-dist, rep))
    cut = np.flatnonzero(np.diff(rep[order])) + 1
    return np.split(order, cut)


def border_cycles(a: np.ndarray, b: np.ndarray, face_id: int) -> list[np.ndarray]:
    """Directed border edges a -> b -> closed cycles (edge positions in walking order).

    Raises
    ------
    MeshTopologyError
        The edges do not close into loops (inconsistent orientation, a non-manifold
        border).
    """
    out_order = np.argsort(a, kind="stable")
    in_order = np.argsort(b, kind="stable")
    if not np.array_equal(a[out_order], b[in_order]):
        raise MeshTopologyError(
            f"face {face_id}: its border does not close into loops (triangles not "
            "consistently oriented, or a non-manifold border). Fix the orientation of the "
            "shell's cells.")
    succ = np.empty(len(a), dtype=np.int64)
    # At a vertex with several in- and out-edges (two loops touching) the pairing is by
    # edge order, which may join the loops into one.
    succ[in_order] = out_order
    return _cycles(succ)


def _corner_key(corners: np.ndarray) -> np.ndarray:
    """(k, 3 or 4) corner ids -> (k, 4) sorted ids padded with -1 at the end."""
    key = np.full((len(corners), 4), -1, dtype=np.int64)
    key[:, : corners.shape[1]] = np.sort(corners, axis=1)
    return key


def _split_quads(quads: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(k, 4) quads -> (k, 2, 3) triangles, split along the shorter diagonal."""
    d02 = np.linalg.norm(points[quads[:, 0]] - points[quads[:, 2]], axis=1)
    d13 = np.linalg.norm(points[quads[:, 1]] - points[quads[:, 3]], axis=1)
    use02 = (d02 <= d13)[:, None]
    t1 = np.where(use02, quads[:, [0, 1, 2]], quads[:, [0, 1, 3]])
    t2 = np.where(use02, quads[:, [0, 2, 3]], quads[:, [1, 2, 3]])
    return np.stack([t1, t2], axis=1)


def _split_facets(nodes: np.ndarray, kind: str, points: np.ndarray) -> np.ndarray:
    """(k, q) facet nodes of one kind -> (k, t, 3) linear triangles, orientation kept."""
    parts = [nodes[:, list(tri)][:, None, :] for tri in _SUB_TRIANGLES[kind]]
    parts += [_split_quads(nodes[:, list(quad)], points) for quad in _SUB_QUADS[kind]]
    return np.concatenate(parts, axis=1)


def _signed_volume(points: np.ndarray, cells: np.ndarray, faces) -> np.ndarray:
    """Signed volume of each cell from its fan-triangulated corner facets (divergence
    theorem, about the cell centroid to limit cancellation)."""
    n_corners = 1 + max(max(f) for f in faces)
    corners = points[cells[:, :n_corners]]  # (c, n, 3)
    centre = corners.mean(axis=1)
    vol = np.zeros(len(cells))
    for face in faces:
        p0 = corners[:, face[0]] - centre
        for i in range(1, len(face) - 1):
            p1 = corners[:, face[i]] - centre
            p2 = corners[:, face[i + 1]] - centre
            vol += np.einsum("ij,ij->i", p0, np.cross(p1, p2))
    return vol / 6.0


def _check_block(cell_type: str, conn: np.ndarray, n_nodes: int, n_points: int) -> np.ndarray:
    conn = np.asarray(conn)
    if conn.ndim != 2 or conn.shape[1] != n_nodes:
        raise MeshTopologyError(
            f"cells[{cell_type!r}] has shape {conn.shape}; a {cell_type} needs {n_nodes} "
            "nodes per row. Check the cell type of this block.")
    if not np.issubdtype(conn.dtype, np.integer):
        raise MeshTopologyError(
            f"cells[{cell_type!r}] has dtype {conn.dtype}; connectivity must be integer.")
    if len(conn) and (conn.min() < 0 or conn.max() >= n_points):
        bad = int(conn.min()) if conn.min() < 0 else int(conn.max())
        raise MeshTopologyError(
            f"cells[{cell_type!r}] refers to node {bad} but the mesh has {n_points} "
            f"points (valid: 0..{n_points - 1}).")
    return conn.astype(np.int64, copy=False)


# --------------------------------------------------------------------------------------
# Public entry point
# --------------------------------------------------------------------------------------
def boundary_surface(mesh: FEMesh) -> Boundary:
    """Extract the outward boundary surface of a mesh as linear triangles.

    Parameters
    ----------
    mesh : FEMesh
        The mesh. If it has volume cells (tetra, tetra10, hexahedron, hexahedron20,
        hexahedron27, wedge, wedge15, pyramid, pyramid13; wedge18 and pyramid14 by their
        corners), the boundary is made of their facets that belong to exactly one cell;
        surface cells then only carry tags (see :func:`meshcad_vtk.core.topology.faces.partition`).
        Without volume cells the surface cells themselves are the boundary (a shell),
        with their orientation as given.

    Returns
    -------
    Boundary
        Triangles oriented outward (volume meshes), mid-side nodes kept on the surface.

    Raises
    ------
    MeshTopologyError
        No 2-D or 3-D cells, malformed connectivity, or a facet shared by more than two
        volume cells (non-manifold mesh or duplicated cells).
    """
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MeshTopologyError(
            f"mesh.points has shape {points.shape}; expected (n, 3). Pad 2-D meshes with z=0.")
    if not np.all(np.isfinite(points)):
        raise MeshTopologyError("mesh.points contains NaN or inf; check the displacement field.")
    volume = {k: v for k, v in mesh.cells.items() if k in VOLUME_CELLS and len(v)}
    surface = {k: v for k, v in mesh.cells.items() if k in SURFACE_CELLS and len(v)}
    if volume:
        return _volume_boundary(points, volume)
    if surface:
        return _shell_boundary(points, surface)
    raise MeshTopologyError(
        f"the mesh has no volume or surface cells (types present: {sorted(mesh.cells)}); "
        f"expected one of {VOLUME_CELLS + SURFACE_CELLS}.")


#: Relative size (volume over extent cubed) below which a mesh has no volume at all.
DEGENERATE = 1e-12


def _volume_boundary(points: np.ndarray, volume: dict) -> Boundary:
    keys, kinds, nodes, types, owners, flips = [], [], [], [], [], []
    n_points = len(points)
    enclosed = 0.0
    for cell_type, conn in volume.items():
        n_nodes, faces, _, _ = _VOLUME_TEMPLATES[cell_type]
        conn = _check_block(cell_type, conn, n_nodes, n_points)
        if cell_type in _CORNERS_ONLY:
            warnings.warn(
                f"{cell_type} cells: only their corner nodes are used for the boundary "
                "(meshio does not give their mid-side nodes in VTK order).",
                MeshcadWarning, stacklevel=3)
        signed = _signed_volume(points, conn, faces)
        enclosed += float(np.abs(signed).sum())
        flip = signed < 0.0
        for j, (kind, tmpl) in enumerate(_facet_templates(cell_type)):
            fn = conn[:, list(tmpl)]
            ncorner = 3 if kind.startswith("tri") else 4
            keys.append(_corner_key(fn[:, :ncorner]))
            kinds.append(kind)
            nodes.append(fn)
            types.append(cell_type)
            owners.append(np.arange(len(conn), dtype=np.int64))
            flips.append(flip)

    # Scale-free: the cells' volume against the cube of the nodes' extent. Round-off on
    # a real mesh's volume is ~1e-16 of it; 1e-12 tells "none" from "small".
    used = np.unique(np.concatenate([np.asarray(c).ravel() for c in volume.values()]))
    extent = float(np.ptp(points[used], axis=0).max()) if len(used) else 0.0
    if not enclosed > DEGENERATE * extent ** 3:
        raise MeshTopologyError(
            f"the volume cells enclose no volume (their nodes span {extent:.3g} but every "
            "cell is flat or collapsed); the mesh is degenerate. Check the element "
            "connectivity and the coordinates.")
    sizes = np.array([len(k) for k in keys])
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    inverse, counts, _ = unique_rows(np.concatenate(keys))
    occ = counts[inverse]
    if np.any(occ > 2):
        bad = int(np.count_nonzero(counts > 2))
        raise MeshTopologyError(
            f"{bad} facet(s) are shared by more than two volume cells (up to "
            f"{int(counts.max())}); the mesh is non-manifold or has duplicated cells. "
            "Remove duplicate cells or split the bodies.")
    on_boundary = occ == 1

    # Boundary facets block by block; triangles split per facet kind.
    tri_list, fac_list, key_list, type_list, own_list = [], [], [], [], []
    n_facets = 0
    for b in range(len(keys)):
        sel = on_boundary[offsets[b]:offsets[b + 1]]
        if not np.any(sel):
            continue
        fn = nodes[b][sel]
        tris = _split_facets(fn, kinds[b], points)  # (k, t, 3)
        flip = flips[b][sel]
        tris[flip] = tris[flip][:, :, [0, 2, 1]]
        k, t = tris.shape[:2]
        tri_list.append(tris.reshape(-1, 3))
        fac_list.append(np.repeat(np.arange(n_facets, n_facets + k), t))
        key_list.append(keys[b][sel])
        type_list.append(np.full(k, types[b]))
        own_list.append(owners[b][sel])
        n_facets += k
    return _assemble(points, tri_list, fac_list, key_list, type_list, own_list, solid=True)


def _shell_boundary(points: np.ndarray, surface: dict) -> Boundary:
    tri_list, fac_list, key_list, type_list, own_list = [], [], [], [], []
    n_facets = 0
    for cell_type, conn in surface.items():
        n_nodes, n_corners, kind = _SURFACE_TEMPLATES[cell_type]
        conn = _check_block(cell_type, conn, n_nodes, len(points))
        tris = _split_facets(conn, kind, points)
        k, t = tris.shape[:2]
        tri_list.append(tris.reshape(-1, 3))
        fac_list.append(np.repeat(np.arange(n_facets, n_facets + k), t))
        key_list.append(_corner_key(conn[:, :n_corners]))
        type_list.append(np.full(k, cell_type))
        own_list.append(np.arange(k, dtype=np.int64))
        n_facets += k
    return _assemble(points, tri_list, fac_list, key_list, type_list, own_list, solid=False)


def _assemble(points, tri_list, fac_list, key_list, type_list, own_list, *, solid) -> Boundary:
    tri_mesh = np.concatenate(tri_list).astype(np.int64)
    node_index = np.unique(tri_mesh)
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[node_index] = np.arange(len(node_index))
    return Boundary(
        points=points[node_index],
        node_index=node_index.astype(np.int64),
        triangles=remap[tri_mesh],
        facet=np.concatenate(fac_list).astype(np.int64),
        facet_nodes=np.concatenate(key_list),
        cell_type=np.concatenate(type_list),
        cell_index=np.concatenate(own_list).astype(np.int64),
        solid=solid,
    )
