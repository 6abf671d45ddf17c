"""The part families: random parameters (``draw``) and gmsh OCC geometry (``build``).

Units mm. Every family has a ``draw(rng) -> params`` that returns plain JSON-able numbers
(the part is rebuilt from them alone), a ``build(params, layers=None)`` that makes the
geometry in the current gmsh model, and a ``feature(params)``: the smallest radius or wall
thickness, which sets the FE element size. ``layers`` (extruded families only) gives the
element layers of a structured extrusion for hexahedral meshes; the CAD is the same with
or without it. ``hex`` says how a family can get hexahedra: ``"extrude"`` (a 2-D profile
swept through the thickness), ``"transfinite"`` (every face four-sided), or None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import gmsh
import numpy as np

__all__ = ["Family", "FAMILIES"]


@dataclass(frozen=True)
class Family:
    """One family of parts.

    Attributes
    ----------
    name : str
    draw : callable
        ``draw(rng) -> dict`` of parameters.
    build : callable
        ``build(params, layers=None)``: the geometry in the current gmsh model.
    feature : callable
        ``feature(params) -> float``, mm.
    shell : bool
        An open surface (surface mesh only, no volume).
    hex : str or None
        ``"extrude"``, ``"transfinite"`` or None.
    description : str
    """

    name: str
    draw: Callable
    build: Callable
    feature: Callable
    shell: bool = False
    hex: str | None = None
    description: str = ""


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _box_entities(dim, lo, hi, tol=1e-6):
    """Entities of dimension ``dim`` whose bounding box lies inside [lo, hi]."""
    lo = np.asarray(lo, dtype=float) - tol
    hi = np.asarray(hi, dtype=float) + tol
    return [t for _, t in gmsh.model.getEntitiesInBoundingBox(*lo, *hi, dim)]


def _drop_free_points():
    """Remove construction points (B-spline control points) that bound no curve: they
    would otherwise stay in the model as stray geometric points."""
    occ = gmsh.model.occ
    occ.synchronize()
    used = {t for _, t in gmsh.model.getBoundary(gmsh.model.getEntities(1), combined=False,
                                                  oriented=False)}
    free = [(0, t) for _, t in gmsh.model.getEntities(0) if t not in used]
    if free:
        occ.remove(free)
        occ.synchronize()


def _place_circles(rng, radii, length, width, margin):
    """Centres for non-overlapping circles inside a length x width rectangle (rejection);
    None when they do not fit."""
    centres = []
    for r in radii:
        for _ in range(200):
            c = np.array([_u(rng, r + margin, length - r - margin),
                          _u(rng, r + margin, width - r - margin)])
            if all(np.linalg.norm(c - q) > r + rq + margin for q, rq in zip(centres, radii)):
                centres.append(c)
                break
        else:
            return None
    return [c.tolist() for c in centres]


def _extrude(faces, height, layers):
    """Sweep 2-D faces along z; with ``layers``, a structured, recombined (hex) mesh."""
    occ = gmsh.model.occ
    if layers:
        occ.extrude(faces, 0, 0, height, numElements=[int(layers)], recombine=True)
    else:
        occ.extrude(faces, 0, 0, height)
    occ.synchronize()


# --------------------------------------------------------------------------- plates

def _draw_plate_holes(rng):
    for _ in range(100):
        n = int(rng.integers(1, 4))
        length = _u(rng, 40, 90)
        width = length * _u(rng, 0.45, 0.8)
        radii = [width * _u(rng, 0.07, 0.16) for _ in range(n)]
        thick = min(radii) * _u(rng, 0.8, 2.5)
        centres = _place_circles(rng, radii, length, width, 0.6 * max(radii))
        if centres is not None:
            return dict(length=length, width=width, thickness=thick, radii=radii,
                        centres=centres)
    raise RuntimeError("no hole layout found")


def _build_plate_holes(p, layers=None):
    occ = gmsh.model.occ
    plate = occ.addRectangle(0, 0, 0, p["length"], p["width"])
    disks = [(2, occ.addDisk(c[0], c[1], 0, r, r)) for c, r in zip(p["centres"], p["radii"])]
    out, _ = occ.cut([(2, plate)], disks)
    _extrude(out, p["thickness"], layers)


def _draw_plate_blind(rng):
    p = _draw_plate_holes(rng)
    p["thickness"] = min(p["radii"]) * _u(rng, 2.0, 4.0)
    p["depths"] = [p["thickness"] * _u(rng, 0.3, 0.7) for _ in p["radii"]]
    return p


def _build_plate_blind(p, layers=None):
    occ = gmsh.model.occ
    box = occ.addBox(0, 0, 0, p["length"], p["width"], p["thickness"])
    tools = [(3, occ.addCylinder(c[0], c[1], p["thickness"] - d, 0, 0, d + 1.0, r))
             for c, r, d in zip(p["centres"], p["radii"], p["depths"])]
    occ.cut([(3, box)], tools)
    occ.synchronize()


def _feature_plate(p):
    floor = [p["thickness"] - d for d in p.get("depths", [])]
    return float(min(p["radii"] + [p["thickness"]] + floor))


def _draw_slot(rng):
    length = _u(rng, 40, 80)
    width = length * _u(rng, 0.4, 0.7)
    r = width * _u(rng, 0.08, 0.15)
    run = length * _u(rng, 0.15, 0.4)
    x0 = _u(rng, 1.2 * r + 2, length - run - 1.2 * r - 2)
    y0 = _u(rng, 2 * r, width - 2 * r)
    return dict(length=length, width=width, thickness=r * _u(rng, 0.8, 2.0), radius=r,
                run=run, start=[x0, y0])


def _build_slot(p, layers=None):
    occ = gmsh.model.occ
    (x0, y0), r, run = p["start"], p["radius"], p["run"]
    plate = occ.addRectangle(0, 0, 0, p["length"], p["width"])
    # The stadium: a rectangle and two end disks, subtracted together.
    tools = [(2, occ.addRectangle(x0, y0 - r, 0, run, 2 * r)),
             (2, occ.addDisk(x0, y0, 0, r, r)), (2, occ.addDisk(x0 + run, y0, 0, r, r))]
    out, _ = occ.cut([(2, plate)], tools)
    _extrude(out, p["thickness"], layers)


# --------------------------------------------------------------------------- brackets

def _draw_bracket(rng, tee):
    t = _u(rng, 4, 8)
    return dict(tee=tee, base=_u(rng, 6, 10) * t, width=_u(rng, 4, 7) * t, thickness=t,
                height=_u(rng, 4, 8) * t, web=t * _u(rng, 0.8, 1.3),
                fillet=t * _u(rng, 0.8, 1.5), chamfer=t * _u(rng, 0.3, 0.6),
                hole=t * _u(rng, 0.6, 1.0))


def _build_bracket(p, layers=None):
    """L: base along x with an upright at x = 0. T: a central web on the base. Inner
    fillets, a chamfer on the web's top outer edge(s), a bolt hole through the base."""
    occ = gmsh.model.occ
    a, w, t, hgt, tw = p["base"], p["width"], p["thickness"], p["height"], p["web"]
    x0 = 0.5 * (a - tw) if p["tee"] else 0.0
    base = occ.addBox(0, 0, 0, a, w, t)
    web = occ.addBox(x0, 0, 0, tw, w, hgt)
    body, _ = occ.fuse([(3, base)], [(3, web)])
    occ.synchronize()
    inner = _box_entities(1, (x0 + tw, 0, t), (x0 + tw, w, t))
    if p["tee"]:
        inner += _box_entities(1, (x0, 0, t), (x0, w, t))
    body = occ.fillet([body[0][1]], inner, [p["fillet"]])
    occ.synchronize()
    top = _box_entities(1, (x0, 0, hgt), (x0, w, hgt))
    side = _box_entities(2, (x0, 0, 0 if not p["tee"] else t), (x0, w, hgt))
    body = occ.chamfer([body[0][1]], top, side[:1], [p["chamfer"]])
    occ.synchronize()
    # The hole in the free flange (the one at larger x), centred in what the fillet leaves.
    free = x0 + tw + p["fillet"]
    hx = 0.5 * (free + a)
    hole = occ.addCylinder(hx, 0.5 * w, -1.0, 0, 0, t + 2.0, p["hole"])
    occ.cut(body, [(3, hole)])
    occ.synchronize()


def _feature_bracket(p):
    return float(min(p["thickness"], p["web"], p["fillet"], p["hole"]))


# --------------------------------------------------------------------------- boss

def _draw_boss(rng):
    rb = _u(rng, 4, 9)
    length = rb * _u(rng, 4, 7)
    width = rb * _u(rng, 3, 5)
    return dict(length=length, width=width, thickness=rb * _u(rng, 0.6, 1.2), radius=rb,
                height=rb * _u(rng, 0.8, 2.0), fillet=rb * _u(rng, 0.25, 0.5),
                centre=[length * _u(rng, 0.4, 0.6), width * _u(rng, 0.4, 0.6)])


def _build_boss(p, layers=None):
    occ = gmsh.model.occ
    (cx, cy), t = p["centre"], p["thickness"]
    plate = occ.addBox(0, 0, 0, p["length"], p["width"], t)
    boss = occ.addCylinder(cx, cy, t, 0, 0, p["height"], p["radius"])
    body, _ = occ.fuse([(3, plate)], [(3, boss)])
    occ.synchronize()
    r = p["radius"]
    foot = _box_entities(1, (cx - r, cy - r, t), (cx + r, cy + r, t))
    occ.fillet([body[0][1]], foot, [p["fillet"]])
    occ.synchronize()


def _feature_boss(p):
    return float(min(p["thickness"], p["fillet"], p["radius"]))


# --------------------------------------------------------------------------- tubes

def _draw_tube(rng):
    ro = _u(rng, 6, 14)
    return dict(outer=ro, inner=ro * _u(rng, 0.55, 0.8), length=ro * _u(rng, 2, 5))


def _build_tube(p, layers=None):
    occ = gmsh.model.occ
    outer = occ.addDisk(0, 0, 0, p["outer"], p["outer"])
    inner = occ.addDisk(0, 0, 0, p["inner"], p["inner"])
    out, _ = occ.cut([(2, outer)], [(2, inner)])
    _extrude(out, p["length"], layers)


def _feature_tube(p):
    return float(p["outer"] - p["inner"])


def _draw_pipe_bend(rng):
    ro = _u(rng, 5, 10)
    return dict(outer=ro, inner=ro * _u(rng, 0.6, 0.8), bend=ro * _u(rng, 2.5, 4.0),
                angle=math.radians(_u(rng, 45, 120)), legs=[ro * _u(rng, 1, 3) for _ in "ab"])


def _build_pipe_bend(p, layers=None):
    """A torus section about z from the x axis through ``angle``, a straight tube on
    each end (tangent to it), all hollow."""
    occ = gmsh.model.occ
    rb, ro, ri, th = p["bend"], p["outer"], p["inner"], p["angle"]
    (l1, l2), c, s = p["legs"], math.cos(th), math.sin(th)

    def leg(r, extra):
        # The bores run past the free ends so the cut opens them cleanly.
        return [(3, occ.addCylinder(rb, 0, 0, 0, -(l1 + extra), 0, r)),
                (3, occ.addCylinder(rb * c, rb * s, 0, -s * (l2 + extra), c * (l2 + extra), 0, r))]

    body, _ = occ.fuse([(3, occ.addTorus(0, 0, 0, rb, ro, angle=th))], leg(ro, 0.0))
    void, _ = occ.fuse([(3, occ.addTorus(0, 0, 0, rb, ri, angle=th))], leg(ri, 1.0))
    occ.cut(body, void)
    occ.synchronize()


# --------------------------------------------------------------------------- revolved

def _draw_cone(rng):
    r1 = _u(rng, 6, 15)
    return dict(r1=r1, r2=r1 * _u(rng, 0.3, 0.8), height=r1 * _u(rng, 1, 3))


def _build_cone(p, layers=None):
    gmsh.model.occ.addCone(0, 0, 0, 0, 0, p["height"], p["r1"], p["r2"])
    gmsh.model.occ.synchronize()


def _draw_torus(rng):
    r = _u(rng, 3, 8)
    return dict(major=r * _u(rng, 2.0, 3.0), minor=r)


def _build_torus(p, layers=None):
    gmsh.model.occ.addTorus(0, 0, 0, p["major"], p["minor"])
    gmsh.model.occ.synchronize()


def _draw_sphere(rng):
    return dict(radius=_u(rng, 5, 20))


def _build_sphere(p, layers=None):
    gmsh.model.occ.addSphere(0, 0, 0, p["radius"])
    gmsh.model.occ.synchronize()


def _draw_sphere_cap(rng):
    rc = _u(rng, 5, 12)
    return dict(radius=rc, height=rc * _u(rng, 1, 2.5), sphere=rc * _u(rng, 1.05, 2.5))


def _build_sphere_cap(p, layers=None):
    """A cylinder with the part of a sphere above its top plane as its cap (the sphere's
    circle through the cylinder's rim)."""
    occ = gmsh.model.occ
    rc, hc, rs = p["radius"], p["height"], p["sphere"]
    zc = hc - math.sqrt(rs ** 2 - rc ** 2)
    cyl = occ.addCylinder(0, 0, 0, 0, 0, hc, rc)
    sph = occ.addSphere(0, 0, zc, rs)
    above = occ.addBox(-rs - 1, -rs - 1, hc, 2 * rs + 2, 2 * rs + 2, rs + 1)
    cap, _ = occ.intersect([(3, sph)], [(3, above)])
    occ.fuse([(3, cyl)], cap)
    occ.synchronize()


def _feature_radius(key):
    return lambda p: float(p[key])


def _feature_cone(p):
    return float(min(p["r1"], p["r2"]))


# --------------------------------------------------------------------------- thin box

def _draw_thin_box(rng):
    t = _u(rng, 1.5, 3.0)
    return dict(size=[t * _u(rng, 8, 14), t * _u(rng, 6, 10), t * _u(rng, 4, 8)], wall=t)


def _build_thin_box(p, layers=None):
    occ = gmsh.model.occ
    (a, b, c), t = p["size"], p["wall"]
    outer = occ.addBox(0, 0, 0, a, b, c)
    inner = occ.addBox(t, t, t, a - 2 * t, b - 2 * t, c)  # through the top: open box
    occ.cut([(3, outer)], [(3, inner)])
    occ.synchronize()


# --------------------------------------------------------------------------- freeform

def _smooth_heights(rng, n, amp):
    """n smooth random heights: a few low-frequency sines."""
    s = np.linspace(0.0, 1.0, n)
    k = rng.uniform(0.5, 1.5, size=2)
    ph = rng.uniform(0, 2 * np.pi, size=2)
    return (amp * (np.sin(np.pi * k[0] * s + ph[0]) + 0.5 * np.sin(2 * np.pi * k[1] * s + ph[1]))
            / 1.5)


def _draw_freeform_solid(rng):
    length, width = _u(rng, 30, 60), _u(rng, 15, 35)
    base = _u(rng, 6, 12)
    nsec, npts = int(rng.integers(4, 6)), 5
    amp = base * _u(rng, 0.1, 0.35)
    tops = [(base + _smooth_heights(rng, npts, amp)).tolist() for _ in range(nsec)]
    return dict(length=length, width=width, tops=tops)


def _build_freeform_solid(p, layers=None):
    """A loft (ThruSections) of x-sections, each a flat bottom, two vertical sides and
    an interpolating spline top: a solid with a B-spline top face and six faces."""
    occ = gmsh.model.occ
    xs = np.linspace(0.0, p["length"], len(p["tops"]))
    ys = np.linspace(0.0, p["width"], len(p["tops"][0]))
    wires = []
    for x, zs in zip(xs, p["tops"]):
        top_pts = [occ.addPoint(x, y, z) for y, z in zip(ys, zs)]
        top = occ.addSpline(top_pts)
        p0, p1 = occ.addPoint(x, 0, 0), occ.addPoint(x, p["width"], 0)
        edges = [occ.addLine(p0, p1), occ.addLine(p1, top_pts[-1]), top,
                 occ.addLine(top_pts[0], p0)]
        wires.append(occ.addWire(edges))
    occ.addThruSections(wires, makeSolid=True, makeRuled=False)
    occ.synchronize()
    # The section curves stay in the model as free curves; keep only the solid.
    vol = gmsh.model.getEntities(3)
    keep = {t for _, t in gmsh.model.getBoundary(vol, combined=False, oriented=False,
                                                  recursive=False)}
    loose = [(2, t) for _, t in gmsh.model.getEntities(2) if t not in keep]
    occ.remove(loose, recursive=True)
    occ.synchronize()
    curves = {t for _, t in gmsh.model.getBoundary([(2, t) for t in keep], combined=False,
                                                    oriented=False)}
    occ.remove([(1, t) for _, t in gmsh.model.getEntities(1) if t not in curves], recursive=True)
    _drop_free_points()


def _feature_freeform_solid(p):
    return float(min(np.min(p["tops"]), p["width"], p["length"]))


def _draw_freeform_face(rng, size=None):
    lx = size or _u(rng, 30, 80)
    ly = lx * _u(rng, 0.5, 1.0)
    nu, nv = int(rng.integers(4, 7)), int(rng.integers(4, 7))
    amp = min(lx, ly) * _u(rng, 0.03, 0.15)
    z = np.outer(_smooth_heights(rng, nu, amp), np.ones(nv)) + np.outer(
        np.ones(nu), _smooth_heights(rng, nv, amp))
    return dict(length=lx, width=ly, heights=z.tolist())


def _build_freeform_face(p, layers=None):
    """One B-spline face (cubic, the control net on a grid with smooth random heights)."""
    occ = gmsh.model.occ
    z = np.asarray(p["heights"])
    nu, nv = z.shape
    xs, ys = np.linspace(0, p["length"], nu), np.linspace(0, p["width"], nv)
    # gmsh orders the control points with u fastest.
    tags = [occ.addPoint(xs[i], ys[j], z[i, j]) for j in range(nv) for i in range(nu)]
    occ.addBSplineSurface(tags, nu, degreeU=min(3, nu - 1), degreeV=min(3, nv - 1))
    _drop_free_points()


def _feature_freeform_face(p):
    return float(min(p["length"], p["width"]) / 4.0)


def _draw_paper_face(rng):
    p = _draw_freeform_face(rng)
    p["nodes"] = 200  # the paper's case: one freeform face meshed with about 200 nodes
    return p


# --------------------------------------------------------------------------- two blocks

def _draw_two_blocks(rng):
    a = [_u(rng, 10, 30) for _ in range(3)]
    b = [_u(rng, 10, 30) for _ in range(3)]
    return dict(first=a, second=b, gap=_u(rng, 3, 10),
                offset=[_u(rng, -5, 5), _u(rng, -5, 5)])


def _build_two_blocks(p, layers=None):
    occ = gmsh.model.occ
    a, b = p["first"], p["second"]
    occ.addBox(0, 0, 0, *a)
    occ.addBox(a[0] + p["gap"], p["offset"][0], p["offset"][1], *b)
    occ.synchronize()


def _feature_two_blocks(p):
    return float(min(p["first"] + p["second"]))


FAMILIES = {f.name: f for f in [
    Family("plate_holes", _draw_plate_holes, _build_plate_holes, _feature_plate,
           hex="extrude", description="plate with 1 to 3 through holes"),
    Family("plate_blind", _draw_plate_blind, _build_plate_blind, _feature_plate,
           description="plate with 1 to 3 blind holes"),
    Family("l_bracket", lambda rng: _draw_bracket(rng, False), _build_bracket,
           _feature_bracket, description="L bracket, inner fillet, chamfer, bolt hole"),
    Family("t_bracket", lambda rng: _draw_bracket(rng, True), _build_bracket,
           _feature_bracket, description="T bracket, inner fillets, chamfer, bolt hole"),
    Family("boss", _draw_boss, _build_boss, _feature_boss,
           description="cylinder boss on a plate, fillet at its foot"),
    Family("slot", _draw_slot, _build_slot, lambda p: float(min(p["radius"], p["thickness"])),
           hex="extrude", description="plate with a stadium-shaped through slot"),
    Family("tube", _draw_tube, _build_tube, _feature_tube, hex="extrude",
           description="straight thick-walled tube"),
    Family("pipe_bend", _draw_pipe_bend, _build_pipe_bend, _feature_tube,
           description="torus section between two straight tubes, hollow"),
    Family("cone", _draw_cone, _build_cone, _feature_cone, description="cone frustum"),
    Family("torus", _draw_torus, _build_torus, _feature_radius("minor"),
           description="full torus: one closed face with no border"),
    Family("sphere", _draw_sphere, _build_sphere, _feature_radius("radius"),
           description="full sphere: one face with no border"),
    Family("sphere_cap", _draw_sphere_cap, _build_sphere_cap, _feature_radius("radius"),
           description="sphere cap on a cylinder"),
    Family("thin_box", _draw_thin_box, _build_thin_box, lambda p: float(p["wall"]),
           description="open-top box with thin walls"),
    Family("freeform_solid", _draw_freeform_solid, _build_freeform_solid,
           _feature_freeform_solid, hex="transfinite",
           description="solid with a B-spline top face (loft)"),
    Family("freeform_face", _draw_freeform_face, _build_freeform_face,
           _feature_freeform_face, shell=True,
           description="one smooth B-spline face, open shell"),
    Family("paper_face", _draw_paper_face, _build_freeform_face, _feature_freeform_face,
           shell=True, description="the paper's case: one freeform face, about 200 nodes"),
    Family("two_blocks", _draw_two_blocks, _build_two_blocks, _feature_two_blocks,
           hex="transfinite", description="two separate blocks in one file"),
]}
