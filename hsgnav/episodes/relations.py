"""What can be said of each object of a scene, from its file alone: colour, attributes,
room, and relations to other objects, each as a *strict* and a *loose* fact.

A description names an object by clauses (:mod:`hsgnav.episodes.describe`). The object
it describes must satisfy each clause **strictly**; any other object counts as matching
it as soon as it satisfies every clause **loosely**. Loose thresholds are wider than
strict ones, so an object just past a threshold is never the reason a description is
called unique. Geometry: an object's footprint F is the rectangle of its ``size`` x, y
turned by ``yaw_rad`` about its position; its height range [z_lo, z_hi] is position z ∓
size z / 2; gap(A, B) is the least distance between footprints (0 when they overlap);
d(p, F) the distance of a point to a footprint (0 inside); c(A) the footprint centre.

Clauses (x the object, y any *other* object of another category, strict | loose). Every
relation holds strictly only between objects of one room (a mirror is not above the bench
behind its wall), loosely between any two:

- **colour** c: :func:`~hsgnav.scene.colors.color_name` of ``color_rgb`` is c | c is
  among its :func:`~hsgnav.scene.colors.plausible_names` or their hues (:func:`hues`: a
  reader takes a dark blue bed for "the blue bed").
- **material, size, shape** v: the attribute equals v (both; a file's discrete value).
- **on** y: |z_lo(x) − z_hi(y)| <= 0.05 m and d(c(x), F(y)) <= 0.02 m | 0.15, 0.15.
- **next to** y: gap <= 0.5 m, height ranges overlap by >= 0.01 m | gap <= 0.8,
  height ranges at most 0.3 m apart.
- **above** y: 0.05 < z_lo(x) − z_hi(y) <= 1.2 m and d(c(x), F(y)) <= 0.25 m |
  −0.1 < z_lo(x) − z_hi(y) <= 1.6 and d <= 0.5. **under** y: y is above x (same numbers).
- **left of / right of** y as seen from the door: the viewer v stands at the midpoint of
  the room's doorway; with f the unit vector from v to c(y) and n = f turned +90°, lateral
  = (c(x) − c(y))·n and depth = (c(x) − c(y))·f; left: lateral >= 0.25 m and lateral >=
  |depth|, right: −lateral >= 0.25 and −lateral >= |depth|; the room's only opening is
  that doorway, gap <= 1.0, height ranges overlap by >= 0.01 | any opening of x's room
  as the viewer, 0.1 m and 0.5 |depth|, gap <= 1.5, heights at most 0.3 apart.
- **in a room of type** t: x's room has type t | or x's centre is within 1.0 m of an
  open side (:mod:`hsgnav.scene.openings`) of its room onto a room of type t.
- **by the door**: gap between F(x) and a doorway of x's room <= 0.6 m | any doorway of
  the house, 1.0 m.

Our scenes have no windows, so nothing is "by the window".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from hsgnav.scene.colors import color_name, plausible_names
from hsgnav.scene.model import Scene, SceneObject
from hsgnav.scene.openings import Opening, room_openings

SHADE_WORDS = ("light ", "dark ")        # the palette's shades of a hue

RELATIONS = ("on", "next_to", "above", "under", "left_of", "right_of")


@dataclass(frozen=True)
class Limits:
    """The thresholds of one reading (strict or loose), in metres."""

    on_dz: float
    on_inside: float
    next_gap: float
    same_room: bool   # x and y in one room (every relation)
    min_overlap: float   # least overlap of the height ranges (negative: a gap allowed)
    above_dz: tuple[float, float]
    above_inside: float
    side_lateral: float
    side_ratio: float
    side_gap: float
    side_single_door: bool
    room_open_side: float | None
    door_gap: float
    door_any_room: bool
    plausible_colors: bool   # every plausible colour name (loose) or the nearest only


STRICT = Limits(on_dz=0.05, on_inside=0.02, next_gap=0.5, same_room=True,
                min_overlap=0.01, above_dz=(0.05, 1.2), above_inside=0.25,
                side_lateral=0.25, side_ratio=1.0, side_gap=1.0, side_single_door=True,
                room_open_side=None, door_gap=0.6, door_any_room=False,
                plausible_colors=False)
LOOSE = Limits(on_dz=0.15, on_inside=0.15, next_gap=0.8, same_room=False,
               min_overlap=-0.3, above_dz=(-0.1, 1.6), above_inside=0.5, side_lateral=0.1,
               side_ratio=0.5, side_gap=1.5, side_single_door=False, room_open_side=1.0,
               door_gap=1.0, door_any_room=True, plausible_colors=True)


@dataclass(frozen=True)
class Facts:
    """What holds of one object under one reading. ``relations``: (relation, category of
    the other object) pairs; ``ref_gaps``: the least gap to an object of that category
    for each pair (to prefer the nearest reference)."""

    object_id: str
    category: str
    colors: frozenset[str]
    attributes: dict[str, str]
    room_types: frozenset[str]
    relations: frozenset[tuple[str, str]]
    by_door: bool
    ref_gaps: dict[tuple[str, str], float] = field(default_factory=dict, compare=False)


# --- footprints (plain floats: these run for every pair of nearby objects) -------------

Point = tuple[float, float]
Polygon = tuple[Point, ...]


def hues(names: frozenset[str]) -> frozenset[str]:
    """Colour names with the hue of each shade added ("dark blue" → also "blue")."""
    return names | {n.split(" ", 1)[1] for n in names if n.startswith(SHADE_WORDS)}


def footprint(obj: SceneObject) -> Polygon:
    """The 4 corners (counter-clockwise) of the object's footprint."""
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    hx, hy = obj.size[0] / 2, obj.size[1] / 2
    x, y = obj.position[0], obj.position[1]
    return tuple((x + c * u - s * v, y + s * u + c * v)
                 for u, v in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)))


def centre(poly: Sequence[Point]) -> Point:
    return (sum(p[0] for p in poly) / len(poly), sum(p[1] for p in poly) / len(poly))


def point_segment(p: Point, a: Point, b: Point) -> float:
    """Distance from p to the segment a-b."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * abx + (p[1] - a[1]) * aby) / max(abx * abx + aby * aby, 1e-12)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(p[0] - a[0] - t * abx, p[1] - a[1] - t * aby)


def point_gap(p: Point, poly: Sequence[Point]) -> float:
    """d(p, F): 0 inside the convex counter-clockwise polygon, else the distance to its
    boundary."""
    n = len(poly)
    edges = [(poly[k], poly[(k + 1) % n]) for k in range(n)]
    if all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= -1e-9
           for a, b in edges):
        return 0.0
    return min(point_segment(p, a, b) for a, b in edges)


def _separated(a: Sequence[Point], b: Sequence[Point]) -> bool:
    """Some edge normal of either convex polygon separates them (they do not overlap)."""
    for poly in (a, b):
        for k in range(len(poly)):
            p, q = poly[k], poly[(k + 1) % len(poly)]
            ax, ay = p[1] - q[1], q[0] - p[0]
            pa = [v[0] * ax + v[1] * ay for v in a]
            pb = [v[0] * ax + v[1] * ay for v in b]
            if min(pa) > max(pb) + 1e-9 or min(pb) > max(pa) + 1e-9:
                return True
    return False


def polygon_gap(a: Sequence[Point], b: Sequence[Point]) -> float:
    """gap(A, B) of two convex polygons: 0 when they overlap (no separating axis), else
    the least distance from a vertex of one to an edge of the other."""
    if not _separated(a, b):
        return 0.0
    return min(min(point_gap(v, b) for v in a), min(point_gap(v, a) for v in b))


def _z(obj: SceneObject) -> tuple[float, float]:
    return obj.position[2] - obj.size[2] / 2, obj.position[2] + obj.size[2] / 2


def _height_overlap(x: SceneObject, y: SceneObject) -> float:
    """Length shared by the height ranges; negative: the gap between them."""
    (xl, xh), (yl, yh) = _z(x), _z(y)
    return min(xh, yh) - max(xl, yl)


# --- relations -------------------------------------------------------------------------

def _above(x: SceneObject, y: SceneObject, fx_c: Point, fy: Polygon, lim: Limits) -> bool:
    dz = _z(x)[0] - _z(y)[1]
    lo, hi = lim.above_dz
    return lo < dz <= hi and point_gap(fx_c, fy) <= lim.above_inside


def _sides(fx_c: Point, fy_c: Point, viewers: Sequence[Point], lim: Limits) -> set[str]:
    out = set()
    for v in viewers:
        fx, fy = fy_c[0] - v[0], fy_c[1] - v[1]
        norm = math.hypot(fx, fy)
        if norm < 1e-6:
            continue
        fx, fy = fx / norm, fy / norm
        dx, dy = fx_c[0] - fy_c[0], fx_c[1] - fy_c[1]
        lateral, depth = -dx * fy + dy * fx, dx * fx + dy * fy
        if lateral >= lim.side_lateral and lateral >= lim.side_ratio * abs(depth):
            out.add("left_of")
        if -lateral >= lim.side_lateral and -lateral >= lim.side_ratio * abs(depth):
            out.add("right_of")
    return out


def pair_relations(x: SceneObject, y: SceneObject, fx: Polygon, fy: Polygon, gap: float,
                   viewers: Sequence[Point], lim: Limits) -> set[str]:
    """The relations of :data:`RELATIONS` that x bears to y under ``lim`` (module
    docstring), given their footprints and gap; ``viewers``: the door midpoints x's
    left/right are seen from."""
    out: set[str] = set()
    if lim.same_room and x.room != y.room:
        return out
    fx_c, fy_c = centre(fx), centre(fy)
    if abs(_z(x)[0] - _z(y)[1]) <= lim.on_dz and point_gap(fx_c, fy) <= lim.on_inside:
        out.add("on")
    height_ok = _height_overlap(x, y) >= lim.min_overlap
    if gap <= lim.next_gap and height_ok:
        out.add("next_to")
    if _above(x, y, fx_c, fy, lim):
        out.add("above")
    if _above(y, x, fy_c, fx, lim):
        out.add("under")
    if gap <= lim.side_gap and height_ok:
        out |= _sides(fx_c, fy_c, viewers, lim)
    return out


# --- facts -----------------------------------------------------------------------------

def _viewers(openings: dict[str, tuple[Opening, ...]], room: str, lim: Limits
             ) -> list[Point]:
    ops = openings.get(room, ())
    if lim.side_single_door:
        return [ops[0].midpoint] if len(ops) == 1 and ops[0].is_door else []
    return [o.midpoint for o in ops]


def _boundary_gap(p: Point, polygon: Sequence[Point]) -> float:
    n = len(polygon)
    return min(point_segment(p, polygon[k], polygon[(k + 1) % n]) for k in range(n))


def _room_beyond(scene: Scene, opening: Opening) -> str | None:
    """The room other than the opening's own whose boundary passes within 0.06 m of the
    opening's midpoint (the room it opens onto)."""
    for room in scene.rooms:
        if room.id != opening.room and _boundary_gap(opening.midpoint, room.polygon) <= 0.06:
            return room.id
    return None


def _segment_gap(a: Point, b: Point, poly: Polygon) -> float:
    """Least distance between the segment a-b and a convex polygon it does not cross."""
    return min(point_gap(a, poly), point_gap(b, poly),
               min(point_segment(v, a, b) for v in poly))


def scene_facts(scene: Scene, lim: Limits) -> dict[str, Facts]:
    """Facts of every object of ``scene`` under ``lim`` (STRICT or LOOSE), by id."""
    types = {r.id: r.type for r in scene.rooms}
    openings = room_openings(scene)
    doors = {rid: [(o.a, o.b) for o in ops if o.is_door] for rid, ops in openings.items()}
    all_doors = [d for ds in doors.values() for d in ds]
    open_sides = {rid: [(o, _room_beyond(scene, o)) for o in ops if not o.is_door]
                  for rid, ops in openings.items()}
    feet = [footprint(o) for o in scene.objects]
    reach = [math.hypot(o.size[0], o.size[1]) / 2 for o in scene.objects]
    horizon = max(lim.side_gap, lim.next_gap, lim.above_inside, lim.on_inside)
    out = {}
    for i, x in enumerate(scene.objects):
        viewers = _viewers(openings, x.room, lim)
        relations: set[tuple[str, str]] = set()
        gaps: dict[tuple[str, str], float] = {}
        for j, y in enumerate(scene.objects):
            if j == i or y.category == x.category:
                continue
            centre_d = math.dist(x.position[:2], y.position[:2])
            if centre_d - reach[i] - reach[j] > horizon:
                continue
            gap = polygon_gap(feet[i], feet[j])
            for rel in pair_relations(x, y, feet[i], feet[j], gap, viewers, lim):
                key = (rel, y.category)
                relations.add(key)
                gaps[key] = min(gaps.get(key, math.inf), gap)
        room_types = {types[x.room]}
        if lim.room_open_side is not None:
            c = centre(feet[i])
            room_types |= {types[other] for op, other in open_sides.get(x.room, ())
                           if other is not None
                           and point_segment(c, op.a, op.b) <= lim.room_open_side}
        near = all_doors if lim.door_any_room else doors.get(x.room, [])
        by_door = any(_segment_gap(a, b, feet[i]) <= lim.door_gap for a, b in near)
        colors = (hues(plausible_names(x.color_rgb)) if lim.plausible_colors
                  else frozenset({color_name(x.color_rgb)}))
        out[x.id] = Facts(x.id, x.category, colors, dict(x.attributes),
                          frozenset(room_types), frozenset(relations), by_door, gaps)
    return out
