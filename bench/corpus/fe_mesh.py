"""FE meshes of a corpus part the way most analysts mesh: one uniform element size.

No curvature refinement (``Mesh.MeshSizeFromCurvature 0``), ``MeshSizeMin = MeshSizeMax
= h`` and ``Mesh.MinimumCirclePoints`` low, so a hole of radius h gets 6 or 7 segments.
One gmsh thread and a fixed random seed make the mesh reproducible. Quadratic elements
get their mid-side nodes on the CAD geometry (``SecondOrderLinear 0``), so every boundary
node lies on its CAD face and the deformed nodes lie on the exact deformed faces.
"""

from __future__ import annotations

import gmsh
import numpy as np

__all__ = ["ELEMENTS", "MeshError", "set_uniform_options", "tag_physical", "generate",
           "write_tagged_msh"]

#: Element kind -> (volume gmsh type, surface gmsh types, order, hexahedral). Shells have
#: no volume type.
ELEMENTS = {
    "tet4": (4, (2,), 1, False),
    "tet10": (11, (9,), 2, False),
    "hex8": (5, (3,), 1, True),
    "hex20": (17, (16,), 2, True),
    "tri3": (None, (2,), 1, False),
    "tri6": (None, (9,), 2, False),
}


class MeshError(RuntimeError):
    """gmsh gave no mesh, the wrong element types, or inverted elements."""


def set_uniform_options(h, *, seed=1):
    """gmsh options for a uniform size ``h`` (mm), one thread, a fixed seed."""
    for key, value in [
        ("Mesh.MeshSizeMin", h), ("Mesh.MeshSizeMax", h),
        ("Mesh.MeshSizeFromCurvature", 0), ("Mesh.MeshSizeFromPoints", 0),
        ("Mesh.MeshSizeExtendFromBoundary", 1),
        # Low, so that gmsh does not refine small circles: the point of the corpus is that
        # a hole can have only 6 to 8 segments.
        ("Mesh.MinimumCirclePoints", 3), ("Mesh.MinimumCurvePoints", 2),
        ("Mesh.Algorithm", 6), ("Mesh.Algorithm3D", 1), ("Mesh.Optimize", 1),
        ("Mesh.RandomSeed", seed), ("General.NumThreads", 1),
        ("Mesh.RecombineAll", 0), ("Mesh.SecondOrderIncomplete", 0),
        ("Mesh.SecondOrderLinear", 0),
    ]:
        gmsh.option.setNumber(key, value)


def tag_physical(bodies):
    """One physical surface per CAD face (tag = the surface tag, name ``face_<tag>``) and
    one physical volume per body (tag k + 1, name ``body_<k+1>``).

    Parameters
    ----------
    bodies : list of dict
        ``volume`` (tag or None for a shell) and ``faces`` (surface tags) per body.
    """
    for body in bodies:
        for s in body["faces"]:
            gmsh.model.addPhysicalGroup(2, [s], s, name=f"face_{s}")
    for k, body in enumerate(bodies):
        if body["volume"] is not None:
            gmsh.model.addPhysicalGroup(3, [body["volume"]], k + 1, name=f"body_{k + 1}")


def _check(element):
    """Raise MeshError unless the mesh has only the expected types and no inverted
    volume element."""
    vol_type, surf_types, _, _ = ELEMENTS[element]
    dim = 2 if vol_type is None else 3
    types, tags, _ = gmsh.model.mesh.getElements(dim)
    want = set(surf_types if vol_type is None else (vol_type,))
    got = {int(t): len(x) for t, x in zip(types, tags)}
    if not got or set(got) != want:
        raise MeshError(f"{element}: gmsh gave element types {got}, expected {sorted(want)}")
    surf = {int(t) for t in gmsh.model.mesh.getElements(2)[0]}
    if not surf <= set(surf_types):
        raise MeshError(f"{element}: surface element types {sorted(surf)}, "
                        f"expected {list(surf_types)}")
    if vol_type is not None:
        # Scaled Jacobian at the element's own nodes: <= 0 is an inverted (or flat) cell.
        q = gmsh.model.mesh.getElementQualities(np.concatenate(tags).astype(np.uint64), "minSJ")
        if len(q) and float(np.min(q)) <= 0.0:
            raise MeshError(f"{element}: {int(np.sum(q <= 0))} inverted elements "
                            f"(min scaled Jacobian {float(np.min(q)):.3g})")


def generate(element, h, *, hex_kind=None, seed=1):
    """Mesh the current model uniformly with the given element kind.

    Parameters
    ----------
    element : {"tet4", "tet10", "hex8", "hex20", "tri3", "tri6"}
    h : float
        Element size, mm.
    hex_kind : {"extrude", "transfinite"}, optional
        How the hexahedra come: a structured extrusion set up by the builder (its 2-D
        profile is recombined here), or transfinite faces and volumes.
    seed : int

    Raises
    ------
    MeshError
        No mesh, other element types than asked, or inverted elements.
    """
    vol_type, _, order, is_hex = ELEMENTS[element]
    set_uniform_options(h, seed=seed)
    if is_hex:
        if hex_kind == "extrude":
            # The extruded volume is recombined by its layers; the profile needs quads.
            gmsh.option.setNumber("Mesh.RecombineAll", 1)
            gmsh.option.setNumber("Mesh.Algorithm", 8)
            gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)
        elif hex_kind == "transfinite":
            gmsh.model.mesh.setTransfiniteAutomatic(recombine=True)
        else:
            raise MeshError(f"{element}: this part cannot be meshed with hexahedra")
        gmsh.option.setNumber("Mesh.SecondOrderIncomplete", 1)  # hex20, quad8
    try:
        gmsh.model.mesh.generate(2 if vol_type is None else 3)
        if order == 2:
            gmsh.model.mesh.setOrder(2)
    except Exception as exc:  # gmsh raises plain Exception
        raise MeshError(f"{element}: gmsh failed: {exc}") from None
    if order == 2 and vol_type is not None:
        try:
            _check(element)
        except MeshError:
            # Curved boundary tets can invert at coarse sizes; gmsh's high-order optimiser
            # untangles them while keeping the mid-side nodes on the CAD.
            gmsh.model.mesh.optimize("HighOrder")
    _check(element)
    gmsh.model.mesh.renumberNodes()
    gmsh.model.mesh.renumberElements()


def write_tagged_msh(path, model_name, displacement):
    """The mesh as gmsh 4.1 (binary) with the point field ``U`` appended as $NodeData.

    Parameters
    ----------
    path : str
    model_name : str
        The current gmsh model's name (views refer to models by name).
    displacement : callable
        ``(n, 3) points -> (n, 3)`` displacement, evaluated at the nodes.

    Returns
    -------
    node_tags : (n,) uint64
    coords : (n, 3) float
        The undeformed nodes, in gmsh's order.
    """
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    coords = coords.reshape(-1, 3)
    u = displacement(coords)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 1)
    gmsh.write(str(path))
    # Only the $NodeData block: no second copy of the mesh, no interpolation matrices.
    gmsh.option.setNumber("PostProcessing.SaveMesh", 0)
    gmsh.option.setNumber("PostProcessing.SaveInterpolationMatrices", 0)
    view = gmsh.view.add("U")
    gmsh.view.addHomogeneousModelData(view, 0, model_name, "NodeData", node_tags, u.ravel(),
                                      numComponents=3)
    gmsh.view.write(view, str(path), append=True)
    gmsh.view.remove(view)
    return node_tags, coords
