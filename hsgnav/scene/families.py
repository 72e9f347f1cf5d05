"""House families other than the hallway house: layouts that test other kinds of search.

Each ``plan_*_layout(rng, size)`` returns a :class:`~hsgnav.scene.layout.Layout` that the
generator furnishes like any other; every room is reachable and every doorway is door
wide, except the *open edges* of ``open-plan`` (a doorway spanning the whole shared edge,
so no wall stands there and the furnisher keeps a walkway clear along it).

- ``wings``: two or three wings, each a corridor with rooms on both sides and its own
  bathroom, joined end to end by long connector corridors, so the nearest room of a type
  is often not the one that holds the target.
- ``suites``: rooms reached only through another room: an en-suite bathroom behind a
  bedroom, a study (``office``) behind the living room, a pantry behind the kitchen.
- ``open-plan``: one large open area cut into zones (living room, kitchen, dining room,
  a study corner) with no walls between them, beside a corridor of private rooms.

A house is built along +x with its corridors at 0 <= y <= hall width, then mirrored or
transposed at random (:func:`~hsgnav.scene.layout.reorient`); doorways are placed after
that, on the room pairs the family chose.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hsgnav.scene.layout import (
    DOOR_KEEPOUT_DEPTH_M,
    MIN_ROOM_SIDE_M,
    SIZE_RANK,
    Doorway,
    HouseSize,
    Layout,
    Rect,
    bsp,
    door_edges,
    place_doorway,
    reorient,
    shared_edges,
    snap,
)

HALL_WIDTH_M = (1.4, 1.8)
CONNECTOR_LENGTH_M = (6.0, 10.0)  # a wings house's corridors between wings
WING_BAND_DEPTH_M = (3.0, 4.3)  # under 2 * MIN_ROOM_SIDE_M: every band room meets the hall
SUITE_BAND_DEPTH_M = (3.4, 5.4)
MIN_ZONE_SIDE_M = 3.2  # open-plan zones keep furniture room beside 0.9 m walkways
MIN_ZONE_WALL_M = 2.6  # outer wall a zone keeps clear of walkways (a sofa, a counter)
INNER_SIDE_M = (2.2, 2.9)  # en-suite, study, pantry: their side along the host's long side
MIN_HOST_SIDE_M = 2.6
_TRIES = 300

FAMILY_SIZES = {
    "wings": HouseSize(rooms=(11, 18), area_m2=(210.0, 440.0)),
    "suites": HouseSize(rooms=(8, 13), area_m2=(90.0, 240.0)),
    "open-plan": HouseSize(rooms=(7, 11), area_m2=(90.0, 240.0)),
}
MIN_ROOMS = {"wings": 9, "suites": 8, "open-plan": 6}
SUITES = {"bedroom": "bathroom", "living_room": "office", "kitchen": "pantry"}


# --- shared pieces ---------------------------------------------------------------------

def _corridor_block(rng: np.random.Generator, x0: float, width_m: float, hall_w: float,
                    band_m: tuple[float, float], n_band: tuple[int, int]
                    ) -> tuple[Rect, list[Rect]] | None:
    """A hall along x at 0 <= y <= hall_w, split bands of rooms below and above it."""
    hall = Rect(x0, 0.0, x0 + width_m, hall_w)
    rooms: list[Rect] = []
    bands = (Rect(x0, -band_m[0], x0 + width_m, 0.0),
             Rect(x0, hall_w, x0 + width_m, hall_w + band_m[1]))
    for band, n in zip(bands, n_band, strict=True):
        if n == 0:
            continue
        leaves = bsp(rng, band, n)
        if len(leaves) != n:
            return None
        rooms += leaves
    return hall, rooms


def _band_counts(rng: np.random.Generator, n_rooms: int) -> tuple[int, int]:
    """Rooms below and above a hall: both bands get some when there are two or more."""
    if n_rooms < 2:
        return n_rooms, 0
    below = int(rng.integers(n_rooms // 2, (n_rooms + 1) // 2 + 1))
    return below, n_rooms - below


def _assign_by_area(rng: np.random.Generator, rects: list[Rect], types: list[str]
                    ) -> list[str]:
    """Types ranked large-first (:data:`SIZE_RANK`, jittered) onto rooms by area."""
    by_area = sorted(range(len(rects)),
                     key=lambda i: -rects[i].area_m2 * float(rng.uniform(0.85, 1.15)))
    by_rank = sorted(types, key=lambda t: SIZE_RANK[t] + float(rng.uniform(-0.6, 0.6)))
    out = [""] * len(rects)
    for i, room_type in zip(by_area, by_rank, strict=True):
        out[i] = room_type
    return out


def _mix(rng: np.random.Generator, first: list[str], extra: dict[str, float], n: int
         ) -> list[str]:
    """``first``, then ``n - len(first)`` more drawn by weight (at most five bedrooms and
    two of any other kind, one more of each whenever all are used up)."""
    types, more = list(first), 0
    while len(types) < n:
        options = [t for t in extra if types.count(t) < 2 + (t == "bedroom") * 3 + more]
        if not options:
            more += 1
            continue
        weights = np.array([extra[t] for t in options])
        types.append(options[int(rng.choice(len(options), p=weights / weights.sum()))])
    return types[:n]


def _finish(rng: np.random.Generator, rects: list[Rect], types: list[str],
            doors: list[tuple[int, int]], open_pairs: Sequence[tuple[int, int]] = ()
            ) -> Layout | None:
    """Reorient the house, then a doorway on each pair in ``doors`` and an open edge on
    each of ``open_pairs``; None when a pair no longer shares enough wall."""
    x0, y0 = min(r.x0 for r in rects), min(r.y0 for r in rects)
    moved = [Rect(r.x0 - x0, r.y0 - y0, r.x1 - x0, r.y1 - y0) for r in rects]
    rects = reorient(rng, moved)
    edges = {(e[0], e[1]): e for e in shared_edges(rects)}
    doors = [(min(p), max(p)) for p in doors]
    open_pairs = [(min(p), max(p)) for p in open_pairs]
    doorways = []
    for pair in sorted(set(doors) | set(open_pairs)):
        edge = edges.get((min(pair), max(pair)))
        if edge is None:
            return None
        if pair in open_pairs:
            doorways.append(Doorway(edge[:2], edge[2], edge[3], edge[4], edge[5]))
        else:
            doorways.append(place_doorway(rng, edge))
    return Layout(tuple(rects), tuple(types), tuple(doorways))


def _draw_rooms(rng: np.random.Generator, size: HouseSize, family: str) -> int:
    """The house's room count, drawn from the size's range above the family's minimum."""
    least = MIN_ROOMS[family]
    if size.rooms[1] < least:
        raise ValueError(f"{family} houses need at least {least} rooms, "
                         f"the size allows {size.rooms[1]}")
    return int(rng.integers(max(size.rooms[0], least), size.rooms[1] + 1))


def _first_layout(family: str, attempt, rng: np.random.Generator, size: HouseSize) -> Layout:
    """Draw the room count, then ``attempt(rng, n_rooms, size)`` until one gives a layout
    (at most :data:`_TRIES` times)."""
    n_rooms = _draw_rooms(rng, size, family)
    for _ in range(_TRIES):
        layout = attempt(rng, n_rooms, size)
        if layout is not None:
            return layout
    raise _no_layout(family, size)


def _no_layout(family: str, size: HouseSize) -> ValueError:
    article = "an" if family[0] in "aeiou" else "a"
    return ValueError(f"could not lay out {article} {family} house of "
                      f"{size.rooms[0]}-{size.rooms[1]} "
                      f"rooms in {size.area_m2[0]:g}-{size.area_m2[1]:g} m2; give it more area "
                      "or fewer rooms")


def _band_depths(rng: np.random.Generator, depth_m: tuple[float, float]) -> tuple[float, float]:
    return snap(float(rng.uniform(*depth_m))), snap(float(rng.uniform(*depth_m)))


# --- wings -----------------------------------------------------------------------------

def plan_wings_layout(rng: np.random.Generator, size: HouseSize = FAMILY_SIZES["wings"]
                      ) -> Layout:
    """Two or three wings in a row, joined end to end by connector corridors of
    :data:`CONNECTOR_LENGTH_M`. The day wing holds the living room, kitchen, dining room
    and a bathroom; each sleeping wing holds bedrooms and its own bathroom."""
    return _first_layout("wings", _try_wings, rng, size)


def _wing_room_types(rng: np.random.Generator, n_wings: int, n_band: int) -> list[list[str]]:
    """Band room types per wing, day wing first; every wing has a bathroom."""
    sizes = [4] + [2] * (n_wings - 1)
    for _ in range(n_band - sum(sizes)):
        sizes[int(rng.integers(n_wings))] += 1
    day = _mix(rng, ["living_room", "kitchen", "dining_room", "bathroom"],
               {"office": 1.0, "laundry": 0.8, "bedroom": 0.6}, sizes[0])
    sleep = [_mix(rng, ["bedroom", "bathroom"],
                  {"bedroom": 3.0, "office": 1.0, "bathroom": 0.6, "laundry": 0.4}, n)
             for n in sizes[1:]]
    return [day] + sleep


def _try_wings(rng: np.random.Generator, n_rooms: int, size: HouseSize) -> Layout | None:
    n_wings = 3 if n_rooms >= 13 and rng.random() < 0.5 else 2
    n_band = n_rooms - (2 * n_wings - 1)  # one hall per wing, one connector between two
    wing_types = _wing_room_types(rng, n_wings, n_band)
    order = [1, 0, 2] if n_wings == 3 else [0, 1]  # the day wing in the middle
    hall_w = snap(float(rng.uniform(*HALL_WIDTH_M)))
    lengths = [snap(float(rng.uniform(*CONNECTOR_LENGTH_M))) for _ in range(n_wings - 1)]
    area = float(np.clip(n_rooms * rng.uniform(20.0, 30.0), *size.area_m2))
    wing_area = area - hall_w * sum(lengths)
    rects: list[Rect] = []
    types: list[str] = []
    doors: list[tuple[int, int]] = []
    x0, last_hall = 0.0, None
    for k, wing in enumerate(order):
        band_m = _band_depths(rng, WING_BAND_DEPTH_M)
        counts = _band_counts(rng, len(wing_types[wing]))
        share = wing_area * len(wing_types[wing]) / n_band
        width = snap(share / (hall_w + sum(band_m)))
        if width < max(counts) * (MIN_ROOM_SIDE_M + 0.4):
            return None
        block = _corridor_block(rng, x0, width, hall_w, band_m, counts)
        if block is None:
            return None
        hall, rooms = block
        hall_i = len(rects)
        rects += [hall] + rooms
        types += ["hallway"] + _assign_by_area(rng, rooms, wing_types[wing])
        doors += [(hall_i, hall_i + 1 + j) for j in range(len(rooms))]
        if last_hall is not None:
            doors.append((last_hall, hall_i))
        x0 += width
        if k < len(order) - 1:
            rects.append(Rect(x0, 0.0, x0 + lengths[k], hall_w))
            types.append("hallway")
            doors.append((hall_i, len(rects) - 1))
            last_hall = len(rects) - 1
            x0 += lengths[k]
    return _finish(rng, rects, types, doors)


def connectors(layout: Layout) -> list[int]:
    """Rooms that join two wings: a hallway at least ``CONNECTOR_LENGTH_M[0]`` long with
    exactly two doorways."""
    out = []
    for i, (rect, room_type) in enumerate(zip(layout.rects, layout.types, strict=True)):
        n_doors = sum(i in d.rooms for d in layout.doorways)
        long_m = max(rect.width_m, rect.depth_m)
        if room_type == "hallway" and n_doors == 2 and long_m >= CONNECTOR_LENGTH_M[0] - 1e-6:
            out.append(i)
    return out


def wings(layout: Layout) -> list[frozenset[int]]:
    """A house's wings: the groups of rooms that stay connected through doorways once the
    :func:`connectors` are taken out."""
    gone = set(connectors(layout))
    parent = {i: i for i in range(len(layout.rects)) if i not in gone}

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for d in layout.doorways:
        a, b = d.rooms
        if a in parent and b in parent:
            parent[root(a)] = root(b)
    groups: dict[int, set[int]] = {}
    for i in parent:
        groups.setdefault(root(i), set()).add(i)
    return sorted((frozenset(g) for g in groups.values()), key=min)


# --- suites ----------------------------------------------------------------------------

def plan_suites_layout(rng: np.random.Generator, size: HouseSize = FAMILY_SIZES["suites"]
                       ) -> Layout:
    """A hall with rooms on both sides, where some rooms open only onto another room
    (:data:`SUITES`: host type -> the type behind it): at least one en-suite bathroom,
    a study behind the living room and a pantry behind the kitchen."""
    return _first_layout("suites", _try_suites, rng, size)


def _split_off(rng: np.random.Generator, host: Rect, hall: Rect) -> tuple[Rect, Rect] | None:
    """(host, inner): a room cut off one end of the host's long side, never the end that
    meets the hall when only one does."""
    along_x = host.width_m >= host.depth_m
    inner_m = snap(float(rng.uniform(*INNER_SIDE_M)))
    if (host.width_m if along_x else host.depth_m) - inner_m < MIN_HOST_SIDE_M:
        return None
    at_low = bool(rng.random() < 0.5)
    for low in (at_low, not at_low):
        if along_x:
            cut = host.x0 + inner_m if low else host.x1 - inner_m
            pieces = Rect(host.x0, host.y0, cut, host.y1), Rect(cut, host.y0, host.x1, host.y1)
        else:
            cut = host.y0 + inner_m if low else host.y1 - inner_m
            pieces = Rect(host.x0, host.y0, host.x1, cut), Rect(host.x0, cut, host.x1, host.y1)
        inner, rest = pieces if low else pieces[::-1]
        if _contact_m(inner, hall) <= _contact_m(rest, hall):
            return rest, inner
    return None  # pragma: no cover (one of the two ends always qualifies)


def _contact_m(a: Rect, b: Rect) -> float:
    """Length of wall two rectangles share (0 when they do not touch)."""
    if abs(a.y1 - b.y0) < 1e-6 or abs(b.y1 - a.y0) < 1e-6:
        return max(0.0, min(a.x1, b.x1) - max(a.x0, b.x0))
    if abs(a.x1 - b.x0) < 1e-6 or abs(b.x1 - a.x0) < 1e-6:
        return max(0.0, min(a.y1, b.y1) - max(a.y0, b.y0))
    return 0.0


def _try_suites(rng: np.random.Generator, n_rooms: int, size: HouseSize) -> Layout | None:
    n_ensuite = 1 + int(n_rooms >= 11 and rng.random() < 0.5)
    n_inner = 2 + n_ensuite
    n_outer = n_rooms - 1 - n_inner
    outer_types = _mix(rng, ["living_room", "kitchen", "bathroom"] + ["bedroom"] * n_ensuite,
                       {"bedroom": 2.5, "dining_room": 1.0, "laundry": 0.6, "bathroom": 0.4},
                       n_outer)
    hall_w = snap(float(rng.uniform(*HALL_WIDTH_M)))
    band_m = _band_depths(rng, SUITE_BAND_DEPTH_M)
    area = float(np.clip(n_rooms * rng.uniform(13.0, 19.0), *size.area_m2))
    width = snap(area / (hall_w + sum(band_m)))
    block = _corridor_block(rng, 0.0, width, hall_w, band_m, _band_counts(rng, n_outer))
    if block is None:
        return None
    hall, rooms = block
    types = _assign_by_area(rng, rooms, outer_types)
    hosts = [i for i, t in enumerate(types) if t in ("living_room", "kitchen")]
    hosts += sorted((i for i, t in enumerate(types) if t == "bedroom"),
                    key=lambda i: -rooms[i].area_m2)[:n_ensuite]
    inner: list[tuple[int, Rect, str]] = []
    for i in hosts:
        cut = _split_off(rng, rooms[i], hall)
        if cut is None:
            return None
        rooms[i] = cut[0]
        inner.append((i, cut[1], SUITES[types[i]]))
    outer = [hall] + rooms
    edges = door_edges(rng, outer, ["hallway"] + types)
    if edges is None:
        return None
    doors = [(e[0], e[1]) for e in edges]
    doors += [(1 + i, len(outer) + k) for k, (i, _, _) in enumerate(inner)]
    return _finish(rng, outer + [r for _, r, _ in inner],
                   ["hallway"] + types + [t for _, _, t in inner], doors)


# --- open plan -------------------------------------------------------------------------

def plan_open_plan_layout(rng: np.random.Generator,
                          size: HouseSize = FAMILY_SIZES["open-plan"]) -> Layout:
    """One open area of three or four zones (living room, kitchen, dining room, a study
    corner) with open edges between neighbouring zones, and a hall of private rooms
    (bedrooms, a bathroom) off it."""
    return _first_layout("open-plan", _try_open_plan, rng, size)


def _zones(rng: np.random.Generator, area: Rect, n_zones: int) -> list[Rect] | None:
    """The open area cut into zones, each with a stretch of outer wall to furnish."""
    leaves = bsp(rng, area, n_zones)
    if len(leaves) != n_zones:
        return None
    if min(min(r.width_m, r.depth_m) for r in leaves) < MIN_ZONE_SIDE_M - 1e-6:
        return None
    if min(_free_wall_m(z, area) for z in leaves) < MIN_ZONE_WALL_M:
        return None
    return leaves


def _free_wall_m(zone: Rect, area: Rect) -> float:
    """The longest outer wall of a zone, less the walkways the furnisher keeps clear along
    the open edges at its ends: a zone between two open edges has little wall left."""
    walk = DOOR_KEEPOUT_DEPTH_M
    open_x = walk * ((zone.x0 > area.x0 + 1e-6) + (zone.x1 < area.x1 - 1e-6))
    open_y = walk * ((zone.y0 > area.y0 + 1e-6) + (zone.y1 < area.y1 - 1e-6))
    best = 0.0
    if zone.y0 <= area.y0 + 1e-6 or zone.y1 >= area.y1 - 1e-6:
        best = max(best, zone.width_m - open_x)
    if zone.x0 <= area.x0 + 1e-6 or zone.x1 >= area.x1 - 1e-6:
        best = max(best, zone.depth_m - open_y)
    return best


def _try_open_plan(rng: np.random.Generator, n_rooms: int, size: HouseSize) -> Layout | None:
    n_zones = 4 if n_rooms >= 8 and rng.random() < 0.6 else 3
    n_private = n_rooms - n_zones - 1
    hall_w = snap(float(rng.uniform(*HALL_WIDTH_M)))
    band_m = _band_depths(rng, WING_BAND_DEPTH_M)
    area = float(np.clip(n_rooms * rng.uniform(14.0, 21.0), *size.area_m2))
    depth = hall_w + sum(band_m)
    open_w = snap(area * n_zones / (n_zones + 0.7 * n_private) / depth)
    private_w = snap((area - open_w * depth) / depth)
    counts = _band_counts(rng, n_private)
    if private_w < max(counts) * (MIN_ROOM_SIDE_M + 0.4):
        return None
    zones = _zones(rng, Rect(-open_w, -band_m[0], 0.0, hall_w + band_m[1]), n_zones)
    block = _corridor_block(rng, 0.0, private_w, hall_w, band_m, counts)
    if zones is None or block is None:
        return None
    hall, rooms = block
    zone_types = ["living_room", "kitchen", "dining_room", "office"][:n_zones]
    private = _mix(rng, ["bedroom", "bathroom"], {"bedroom": 3.0, "bathroom": 0.8,
                                                   "laundry": 0.6}, n_private)
    rects = zones + [hall] + rooms
    types = (_assign_by_area(rng, zones, zone_types) + ["hallway"]
             + _assign_by_area(rng, rooms, private))
    hall_i = n_zones
    doors = [(hall_i, hall_i + 1 + j) for j in range(len(rooms))]
    entry = [e for e in shared_edges(rects) if hall_i in e[:2] and min(e[:2]) < n_zones]
    if not entry:
        return None
    doors.append((entry[0][0], entry[0][1]))
    open_pairs = [(e[0], e[1]) for e in shared_edges(zones)]
    if not _all_joined(n_zones, open_pairs):
        return None
    return _finish(rng, rects, types, doors, open_pairs)


def _all_joined(n: int, pairs: list[tuple[int, int]]) -> bool:
    reached, frontier = {0}, [0]
    while frontier:
        i = frontier.pop()
        for a, b in pairs:
            for u, v in ((a, b), (b, a)):
                if u == i and v not in reached:
                    reached.add(v)
                    frontier.append(v)
    return len(reached) == n


def open_edges(layout: Layout) -> list[Doorway]:
    """Doorways that span the whole wall two rooms share (no wall is left there)."""
    edges = {(e[0], e[1]): e for e in shared_edges(list(layout.rects))}
    out = []
    for d in layout.doorways:
        e = edges.get(d.rooms)
        if e is not None and abs(d.lo_m - e[4]) < 1e-6 and abs(d.hi_m - e[5]) < 1e-6:
            out.append(d)
    return out


PLANNERS = {"wings": plan_wings_layout, "suites": plan_suites_layout,
            "open-plan": plan_open_plan_layout}
FAMILIES = ("hallway", *PLANNERS)  # hallway: the generator's own plan_layout
