"""Procedural houses in the ``hsgnav-scene/1`` format, deterministic from a seed.

A house is a rectangle cut into axis-aligned rooms: from six rooms (and in half of the
five-room houses) a hallway runs across it and each band beside it is split recursively
(a BSP); smaller houses are split directly. Doorways sit on a spanning tree of the room
adjacency graph (plus a few extra edges), so every room is reachable from every other,
and the outer walls stay closed. That is the ``hallway`` family; :mod:`hsgnav.scene.families`
lays out the others (``wings``, ``suites``, ``open-plan``), furnished the same way, and
:mod:`hsgnav.scene.layout` holds the pieces they share.

Rooms are then furnished from :mod:`hsgnav.scene.catalogue`. Every placement is checked
against the rules a robot of radius 0.18 m needs: inside the room, clear of other
objects, never in the 0.9 m in front of a doorway, and after each object the room's free
floor, inflated by the style's ``walkway_half_m`` (0.30 m: 0.6 m walkways; the classic
houses' 0.22 m), must stay one connected piece that reaches every doorway and comes within
``VIEW_REACH_M`` of every object, so that each object can be seen from somewhere a robot
can stand.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy import ndimage

from hsgnav.scene import catalogue as cat
from hsgnav.scene import families, styles
from hsgnav.scene.layout import (
    DEFAULT_SIZE,
    DOOR_KEEPOUT_DEPTH_M,
    GRID_M,
    SIZE_RANK,
    WALL_THICKNESS_M,
    Doorway,
    HouseSize,
    Layout,
    Rect,
    bsp,
    door_edges,
    layout_walls,
    place_doorway,
    reorient,
    snap,
)
from hsgnav.scene.model import Room, Scene, SceneObject, Vec3
from hsgnav.scene.object_attributes import object_attributes

WALL_HEIGHT_M = 2.5
ROOM_AREA_M2 = (10.0, 18.0)  # per room, before the house area is clipped
HALLWAY_WIDTH_M = (1.4, 1.8)
MIN_BAND_DEPTH_M = 2.6
DOOR_KEEPOUT_SIDE_M = 0.15
DOOR_PROBE_M = 0.35  # where "at the doorway" is tested for reachability
VIEW_REACH_M = 1.0  # the architecture's view-point radius
FURNITURE_GAP_M = 0.02
MAX_FILL = 0.4  # share of a room's floor that furniture may cover
MAX_FILL_HALLWAY = 0.15
MIN_FREE_SHARE = 0.25  # share of a room's floor that must stay navigable
_STYLE_STREAM = 21  # the style's own random stream: seed [house seed, this]
_ATTRIBUTE_STREAM = 25  # object k's attributes: seed [house seed, this, k]

_SIDE_YAW_RAD = {"N": 0.0, "W": math.pi / 2, "S": math.pi, "E": -math.pi / 2}


# --- layout ----------------------------------------------------------------------------

def _house_rects(rng: np.random.Generator, n_rooms: int,
                 area_m2: tuple[float, float]) -> tuple[list[Rect], int | None]:
    """Room rectangles of one house and the index of its hallway (None without one)."""
    area = float(np.clip(n_rooms * rng.uniform(*ROOM_AREA_M2), *area_m2))
    aspect = float(rng.uniform(1.0, 1.7))
    width = snap(math.sqrt(area * aspect))
    depth = snap(area / width)
    if n_rooms < 5 or (n_rooms == 5 and rng.random() < 0.5):
        return bsp(rng, Rect(0.0, 0.0, width, depth), n_rooms), None
    hall_w = snap(float(rng.uniform(*HALLWAY_WIDTH_M)))
    rest = depth - hall_w
    others = n_rooms - 1
    if rest < 2 * MIN_BAND_DEPTH_M:  # too shallow for rooms on both sides: hall along one
        hall = Rect(0.0, 0.0, width, hall_w)
        return [hall] + bsp(rng, Rect(0.0, hall_w, width, depth), others), 0
    low = snap(float(rng.uniform(0.4, 0.6)) * rest)
    low = min(max(low, MIN_BAND_DEPTH_M), rest - MIN_BAND_DEPTH_M)
    n_low = int(np.clip(round(others * low / rest), 1, others - 1))
    hall = Rect(0.0, low, width, low + hall_w)
    below = bsp(rng, Rect(0.0, 0.0, width, low), n_low)
    above = bsp(rng, Rect(0.0, low + hall_w, width, depth), others - n_low)
    return below + [hall] + above, len(below)


_EXTRA_TYPES = {"bedroom": 3.0, "bathroom": 1.2, "dining_room": 1.2, "office": 1.0,
                "laundry": 0.7}


def _room_types(rng: np.random.Generator, n_rooms: int) -> list[str]:
    """A living room, a kitchen, a bedroom and a bathroom, then a plausible mix."""
    types = ["living_room", "kitchen", "bedroom", "bathroom"][:n_rooms]
    caps = {"bedroom": 5, "bathroom": 1 + n_rooms // 5, "dining_room": 1, "office": 2,
            "laundry": 1}
    while len(types) < n_rooms:
        options = [t for t in _EXTRA_TYPES if types.count(t) < caps[t]]
        if not options:  # only houses above the default size get here: one more of each
            caps = {t: c + 1 for t, c in caps.items()}
            continue
        weights = np.array([_EXTRA_TYPES[t] for t in options])
        types.append(options[int(rng.choice(len(options), p=weights / weights.sum()))])
    return types


def _assign_types(rng: np.random.Generator, rects: list[Rect], hall: int | None) -> list[str]:
    """Large rooms become living rooms and bedrooms, small ones bathrooms and laundries."""
    rooms = [i for i in range(len(rects)) if i != hall]
    types = _room_types(rng, len(rooms))
    by_area = sorted(rooms, key=lambda i: -rects[i].area_m2 * float(rng.uniform(0.85, 1.15)))
    by_rank = sorted(types, key=lambda t: SIZE_RANK[t] + float(rng.uniform(-0.6, 0.6)))
    out = ["hallway"] * len(rects)
    for i, room_type in zip(by_area, by_rank, strict=True):
        out[i] = room_type
    return out


def plan_layout(rng: np.random.Generator, size: HouseSize = DEFAULT_SIZE) -> Layout:
    """Rooms, their types and doorways; retried until every room can be reached."""
    n_rooms = int(rng.integers(size.rooms[0], size.rooms[1] + 1))
    for _ in range(200):
        rects, hall = _house_rects(rng, n_rooms, size.area_m2)
        if len(rects) != n_rooms:  # the cuts ran out of space: draw another house shape
            continue
        rects = reorient(rng, rects)
        types = _assign_types(rng, rects, hall)
        edges = door_edges(rng, rects, types)
        if edges is not None:
            doorways = tuple(place_doorway(rng, e) for e in edges)
            return Layout(tuple(rects), tuple(types), doorways)
    raise RuntimeError("could not lay out a connected house")  # pragma: no cover


# --- walls -----------------------------------------------------------------------------

# --- furnishing geometry ---------------------------------------------------------------

def _corners(x: float, y: float, yaw_rad: float, sx: float, sy: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    local = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def _separated(a: np.ndarray, b: np.ndarray, gap_m: float) -> bool:
    """Separating-axis test for convex polygons: True if some axis splits them by gap_m."""
    for poly in (a, b):
        for k in range(len(poly)):
            edge = poly[(k + 1) % len(poly)] - poly[k]
            axis = np.array([-edge[1], edge[0]]) / np.hypot(*edge)
            pa, pb = a @ axis, b @ axis
            if pa.min() >= pb.max() + gap_m - 1e-9 or pb.min() >= pa.max() + gap_m - 1e-9:
                return True
    return False


def _inside(poly: np.ndarray, rect: Rect) -> bool:
    return bool(poly[:, 0].min() >= rect.x0 - 1e-9 and poly[:, 0].max() <= rect.x1 + 1e-9
                and poly[:, 1].min() >= rect.y0 - 1e-9 and poly[:, 1].max() <= rect.y1 + 1e-9)


def _wrap(yaw_rad: float) -> float:
    wrapped = math.atan2(math.sin(yaw_rad), math.cos(yaw_rad))
    for exact in (0.0, math.pi / 2, math.pi, -math.pi / 2):  # keep right angles exact
        if abs(wrapped - exact) < 1e-9:
            return exact
    return math.pi if abs(wrapped + math.pi) < 1e-9 else wrapped


@dataclass(frozen=True)
class _Item:
    """A placed (or proposed) object and the geometry the checks need."""

    category: str
    size_m: Vec3
    color: cat.NamedColor
    x: float
    y: float
    z_lo_m: float
    yaw_rad: float
    side: str | None = None  # the wall it backs onto, if any

    @property
    def z_hi_m(self) -> float:
        return self.z_lo_m + self.size_m[2]

    def corners(self) -> np.ndarray:
        return _corners(self.x, self.y, self.yaw_rad, self.size_m[0], self.size_m[1])

    def to_world(self, local_x: float, local_y: float) -> tuple[float, float]:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return self.x + c * local_x - s * local_y, self.y + s * local_x + c * local_y


@dataclass(frozen=True)
class _Look:
    """What is being placed: category, full extents and colour."""

    category: str
    size_m: Vec3
    color: cat.NamedColor


def _door_zones(rect: Rect, doorways: list[Doorway]
                ) -> tuple[list[np.ndarray], list[tuple[float, float]]]:
    """Keep-out polygons in front of this room's doorways and a probe point inside each."""
    keepouts, probes = [], []
    depth, side = DOOR_KEEPOUT_DEPTH_M, DOOR_KEEPOUT_SIDE_M
    for d in doorways:
        mid = (d.lo_m + d.hi_m) / 2
        if d.axis == "x":
            inward = -1.0 if abs(rect.y1 - d.coord_m) < 1e-6 else 1.0
            y_far = d.coord_m + inward * depth
            keepouts.append(Rect(d.lo_m - side, min(d.coord_m, y_far), d.hi_m + side,
                                 max(d.coord_m, y_far)))
            probes.append((mid, d.coord_m + inward * DOOR_PROBE_M))
        else:
            inward = -1.0 if abs(rect.x1 - d.coord_m) < 1e-6 else 1.0
            x_far = d.coord_m + inward * depth
            keepouts.append(Rect(min(d.coord_m, x_far), d.lo_m - side, max(d.coord_m, x_far),
                                 d.hi_m + side))
            probes.append((d.coord_m + inward * DOOR_PROBE_M, mid))
    return [np.array(k.polygon()) for k in keepouts], probes


# --- furnishing ------------------------------------------------------------------------

class _RoomFurnisher:
    """Places one room's objects, keeping doorways clear and the floor navigable."""

    def __init__(self, rect: Rect, room_type: str, doorways: list[Doorway],
                 rng: np.random.Generator, clearance_m: float) -> None:
        self.rect, self.room_type, self.rng = rect, room_type, rng
        self.clearance_m = clearance_m  # half the narrowest passage left (HouseStyle)
        self.inner = rect.inset(WALL_THICKNESS_M / 2 + 0.005)
        self.keepouts, self.probes_xy = _door_zones(rect, doorways)
        self.items: list[_Item] = []
        self.max_fill = MAX_FILL_HALLWAY if room_type == "hallway" else MAX_FILL
        self.base = self._wall_raster(doorways)

    # raster checks ------------------------------------------------------------------

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        rows, cols = self.base.shape
        i = min(max(int((y - self.rect.y0) / GRID_M), 0), rows - 1)
        j = min(max(int((x - self.rect.x0) / GRID_M), 0), cols - 1)
        return i, j

    def _wall_raster(self, doorways: list[Doorway]) -> np.ndarray:
        """The room at GRID_M with its half-walls (one cell) as obstacles, open at doors."""
        r = self.rect
        grid = np.zeros((round(r.depth_m / GRID_M), round(r.width_m / GRID_M)), np.uint8)
        grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
        for d in doorways:
            if d.axis == "x":
                row = 0 if abs(d.coord_m - r.y0) < 1e-6 else -1
                grid[row, round((d.lo_m - r.x0) / GRID_M):round((d.hi_m - r.x0) / GRID_M)] = 0
            else:
                col = 0 if abs(d.coord_m - r.x0) < 1e-6 else -1
                grid[round((d.lo_m - r.y0) / GRID_M):round((d.hi_m - r.y0) / GRID_M), col] = 0
        return grid

    def _obstacles(self, items: list[_Item]) -> np.ndarray:
        grid = self.base.copy()
        origin = np.array([self.rect.x0, self.rect.y0])
        polys = [np.round(((it.corners() - origin) / GRID_M - 0.5) * 8).astype(np.int32)
                 for it in items]
        if polys:
            cv2.fillPoly(grid, polys, 1, lineType=cv2.LINE_8, shift=3)
        return grid

    def _navigable(self, items: list[_Item]) -> bool:
        """Free floor stays one piece that touches every doorway and sees every object."""
        free = (ndimage.distance_transform_edt(self._obstacles(items) == 0) * GRID_M
                > self.clearance_m)
        labels, _ = ndimage.label(free)
        probe_labels = {int(labels[self._cell(*p)]) for p in self.probes_xy}
        if len(probe_labels) != 1 or 0 in probe_labels:
            return False
        main = labels == probe_labels.pop()
        if main.sum() * GRID_M ** 2 < max(1.0, MIN_FREE_SHARE * self.rect.area_m2):
            return False
        reach_m = ndimage.distance_transform_edt(~main) * GRID_M
        return all(self._reach_m(reach_m, it) <= VIEW_REACH_M for it in items)

    def _reach_m(self, reach_m: np.ndarray, item: _Item) -> float:
        """Distance from the main free area to the object's outline (sampled, so an upper
        bound: a conservative check)."""
        corners = item.corners()
        best = math.inf
        for k in range(4):
            a, b = corners[k], corners[(k + 1) % 4]
            n = max(2, int(np.hypot(*(b - a)) / 0.1) + 1)
            for t in np.linspace(0.0, 1.0, n):
                best = min(best, float(reach_m[self._cell(*(a + t * (b - a)))]))
        return best

    # geometric checks ---------------------------------------------------------------

    def _fits(self, cand: _Item, support: _Item | None) -> bool:
        poly = cand.corners()
        if not _inside(poly, self.inner):
            return False
        if support is not None and not _inside(poly, _bounds(support.corners())):
            return False
        if cand.z_hi_m > WALL_HEIGHT_M - 0.05:
            return False
        if not all(_separated(poly, k, 0.0) for k in self.keepouts):
            return False
        for it in self.items:
            z_overlap = cand.z_lo_m < it.z_hi_m - 1e-6 and it.z_lo_m < cand.z_hi_m - 1e-6
            if z_overlap and not _separated(poly, it.corners(), FURNITURE_GAP_M):
                return False
        if cand.z_lo_m == 0.0:
            floor = sum(it.size_m[0] * it.size_m[1] for it in self.items if it.z_lo_m == 0.0)
            if floor + cand.size_m[0] * cand.size_m[1] > self.max_fill * self.rect.area_m2:
                return False
        return self._navigable(self.items + [cand])

    # poses --------------------------------------------------------------------------

    def _wall_pose(self, size: Vec3, side: str, t: float, gap_m: float):
        """Centre of an object whose back (+y) is ``gap_m`` off wall ``side``."""
        sx, sy = size[0], size[1]
        r = self.inner
        if side in "NS":
            lo, hi = r.x0 + sx / 2, r.x1 - sx / 2
            y = r.y1 - gap_m - sy / 2 if side == "N" else r.y0 + gap_m + sy / 2
            return None if lo > hi else (lo + t * (hi - lo), y)
        lo, hi = r.y0 + sx / 2, r.y1 - sx / 2
        x = r.x1 - gap_m - sy / 2 if side == "E" else r.x0 + gap_m + sy / 2
        return None if lo > hi else (x, lo + t * (hi - lo))

    def _wall_poses(self, look: _Look, mode: str, n: int) -> Iterator[_Item]:
        sides = ("N", "S", "E", "W")
        lengths = np.array([self.inner.width_m if s in "NS" else self.inner.depth_m
                            for s in sides])
        for _ in range(n):
            side = sides[int(self.rng.choice(4, p=lengths / lengths.sum()))]
            t = float(self.rng.integers(2)) if mode == "corner" else float(self.rng.random())
            z_lo = 0.0
            if mode == "hung":
                lo, hi = cat.CATEGORIES[look.category].mount_m or (1.2, 1.5)
                z_lo = float(self.rng.uniform(lo, hi))
            gap = 0.003 if mode == "hung" else 0.02
            xy = self._wall_pose(look.size_m, side, t, gap)
            if xy is not None:
                yield _item(look, xy, z_lo, _SIDE_YAW_RAD[side], side)

    def _center_poses(self, look: _Look, n: int) -> Iterator[_Item]:
        size = look.size_m
        for _ in range(n):
            yaw = float(self.rng.choice([0.0, math.pi / 2]))
            ex, ey = (size[0], size[1]) if yaw == 0.0 else (size[1], size[0])
            r = self.inner
            room_x = r.width_m - ex - 1.2
            room_y = r.depth_m - ey - 1.2
            x = (r.x0 + r.x1) / 2 + float(self.rng.uniform(-0.3, 0.3)) * max(room_x, 0.0)
            y = (r.y0 + r.y1) / 2 + float(self.rng.uniform(-0.3, 0.3)) * max(room_y, 0.0)
            yield _item(look, (x, y), 0.0, yaw, None)

    def _relative_poses(self, look: _Look, mode: str, anchor: _Item) -> Iterator[_Item]:
        """Poses in the anchor's frame (its back is +y, its front -y)."""
        ax, ay, _ = anchor.size_m
        sx, sy, _ = look.size_m
        rng = self.rng
        if mode == "front":
            for _ in range(4):
                local = (0.0, -(ay / 2 + float(rng.uniform(0.35, 0.5)) + sy / 2))
                yield _rel(look, anchor, local, 0.0, 0.0)
        elif mode == "facing":
            for _ in range(4):
                local = (float(rng.uniform(-0.15, 0.15)) * ax,
                         -(ay / 2 + float(rng.uniform(0.05, 0.2)) + sy / 2))
                yield _rel(look, anchor, local, math.pi, 0.0)
        elif mode == "beside":
            first = float(rng.choice([-1.0, 1.0]))
            for sign in (first, -first):
                local = (sign * (ax / 2 + float(rng.uniform(0.03, 0.08)) + sx / 2),
                         ay / 2 - sy / 2)
                yield _rel(look, anchor, local, 0.0, 0.0, anchor.side)
        elif mode == "around":
            yield from self._around_poses(look, anchor)
        elif mode == "on":
            for _ in range(4):
                free_x = max(ax - sx - 0.04, 0.0)
                local = (float(rng.uniform(-0.5, 0.5)) * free_x, max(ay - sy - 0.04, 0) / 2)
                yield _rel(look, anchor, local, 0.0, anchor.z_hi_m)
        elif mode == "above" and anchor.side is not None:
            lo, hi = cat.CATEGORIES[look.category].mount_m or (1.2, 1.5)
            z_lo = max(float(rng.uniform(lo, hi)), anchor.z_hi_m + 0.1)
            yield _rel(look, anchor, (0.0, ay / 2 - sy / 2), 0.0, z_lo, anchor.side)

    def _around_poses(self, look: _Look, table: _Item) -> Iterator[_Item]:
        """Seats round a table, long sides first and alternating; islands get one side."""
        tx, ty, _ = table.size_m
        sy = look.size_m[1]
        gap = float(self.rng.uniform(0.06, 0.12))
        per_side = max(1, int(tx / 0.62))
        slots = []
        for k in range(per_side):
            x = -tx / 2 + (k + 0.5) * tx / per_side
            slots.append(((x, -(ty / 2 + gap + sy / 2)), math.pi))
            if table.category != "kitchen_island":
                slots.append(((x, ty / 2 + gap + sy / 2), 0.0))
        if table.category != "kitchen_island":
            slots.append(((tx / 2 + gap + sy / 2, 0.0), -math.pi / 2))
            slots.append(((-(tx / 2 + gap + sy / 2), 0.0), math.pi / 2))
        for local, yaw in slots:
            yield _rel(look, table, local, yaw, 0.0)

    # placing ------------------------------------------------------------------------

    def _poses(self, look: _Look, mode: str, anchors: list[_Item]) -> Iterator[tuple]:
        """(candidate, support) pairs to try, in order."""
        if mode in ("wall", "corner", "hung"):
            for c in self._wall_poses(look, mode, 16):
                yield c, None
            if mode == "corner":
                for c in self._wall_poses(look, "wall", 8):
                    yield c, None
        elif mode == "center":
            for c in self._center_poses(look, 10):
                yield c, None
            for c in self._wall_poses(look, "wall", 10):
                yield c, None
        else:
            for k in self.rng.permutation(len(anchors)):
                anchor = anchors[int(k)]
                for c in self._relative_poses(look, mode, anchor):
                    yield c, (anchor if mode == "on" else None)

    def place(self, category: str, mode: str, anchors: list[_Item],
              look: tuple[Vec3, cat.NamedColor] | None, required: bool) -> bool:
        """Try sizes (shrinking when required) and poses; keep the first that fits."""
        entry = cat.CATEGORIES[category]
        on_top = mode == "on"
        lo = (entry.on_top_size_m or entry.size_m)[0] if on_top else entry.size_m[0]
        n_sizes = 6 if required else 2
        for attempt in range(n_sizes):
            size, color = look or cat.sample_object(category, self.rng, on_top)
            shrink = attempt / max(n_sizes - 1, 1) if required else 0.0
            size = tuple(round(a + (s - a) * (1.0 - shrink), 3) for a, s in zip(lo, size,
                                                                                strict=True))
            for cand, support in self._poses(_Look(category, size, color), mode, anchors):
                if self._fits(cand, support):
                    self.items.append(cand)
                    return True
            if look is not None:
                break
        return False

    def furnish(self, rules: tuple[cat.Rule, ...]) -> list[cat.Rule]:
        """Apply the rules in order; returns the rules drawn whose object did not fit."""
        return [rule for rule in rules if not self.apply(rule)]

    def apply(self, rule: cat.Rule) -> bool:
        """Draw the rule (probability, count, one look if shared) and place its objects;
        False when it was drawn but not one object fitted."""
        if self.rng.random() >= rule.probability:
            return True
        anchors = [it for it in self.items if it.category == rule.anchor]
        if rule.anchor is not None and not anchors:
            return True
        n = int(self.rng.integers(rule.count[0], rule.count[1] + 1))
        look = None
        if rule.same_look:
            look = cat.sample_object(rule.category, self.rng, rule.mode == "on")
        placed = 0
        for _ in range(n):
            placed += self.place(rule.category, rule.mode, anchors, look, rule.required)
        return placed > 0 or n == 0

    def add_unexpected(self, expected: frozenset[str], modes: Mapping[str, str],
                       rate: float) -> None:
        """Now and then something that does not belong (a plant in a bathroom): about
        ``rate`` per object placed, a category of ``modes`` outside ``expected`` (the room's
        own rules), standing as ``modes`` says."""
        pool = [c for c in modes if c not in expected]
        n_extra = int(self.rng.binomial(max(len(self.items), 1), rate))
        for _ in range(n_extra):
            category = pool[int(self.rng.integers(len(pool)))]
            mode = modes[category]
            supports = [it for it in self.items if it.category in cat.SUPPORTS]
            if mode == "on" and not supports:
                continue
            self.place(category, mode, supports, None, False)


def _rel(look: _Look, anchor: _Item, local: tuple[float, float], yaw_rad: float,
         z_lo: float, side: str | None = None) -> _Item:
    """A pose given in the anchor's frame."""
    return _item(look, anchor.to_world(*local), z_lo, anchor.yaw_rad + yaw_rad, side)


def _item(look: _Look, xy: tuple[float, float], z_lo: float, yaw_rad: float,
          side: str | None) -> _Item:
    """Rounded to millimetres here, so the checks see exactly what the file will hold."""
    return _Item(look.category, look.size_m, look.color, round(xy[0], 3), round(xy[1], 3),
                 round(z_lo, 3), _wrap(yaw_rad), side)


def _bounds(poly: np.ndarray) -> Rect:
    return Rect(float(poly[:, 0].min()), float(poly[:, 1].min()), float(poly[:, 0].max()),
                float(poly[:, 1].max()))


def _to_object(item: _Item, object_id: str, room_id: str, rng: np.random.Generator
               ) -> SceneObject:
    entry = cat.CATEGORIES[item.category]
    position = (item.x, item.y, round(item.z_lo_m + item.size_m[2] / 2, 4))
    return SceneObject(
        id=object_id, category=item.category, room=room_id, position=position,
        yaw_rad=item.yaw_rad, size=item.size_m, color_rgb=item.color.rgb,
        parts=cat.build_parts(item.category, item.size_m, item.color, rng),
        description=entry.describe(item.color),
    )


def _with_attributes(objects: tuple[SceneObject, ...], seed: int
                     ) -> tuple[SceneObject, ...]:
    """The objects with their ``attributes`` (:func:`object_attributes`), object k drawing
    from ``default_rng([seed, _ATTRIBUTE_STREAM, k])``: a stream of its own, so every other
    field of the house is what it was before attributes existed."""
    out = []
    for k, obj in enumerate(objects):
        color = cat.palette_name(obj.category, obj.color_rgb) or ""
        rng = np.random.default_rng([seed, _ATTRIBUTE_STREAM, k])
        out.append(replace(obj, attributes=object_attributes(obj.category, obj.size, color,
                                                             rng)))
    return tuple(out)


def _rooms_doorways(layout: Layout, index: int) -> list[Doorway]:
    return [d for d in layout.doorways if index in d.rooms]


# --- public ----------------------------------------------------------------------------

FAMILIES = families.FAMILIES


def family_size(family: str) -> HouseSize:
    """The house size a family draws from when none is given."""
    _check_family(family)
    return families.FAMILY_SIZES.get(family, DEFAULT_SIZE)


def _check_family(family: str) -> None:
    if family not in FAMILIES:
        raise ValueError(f"unknown house family '{family}'; choose one of {', '.join(FAMILIES)}")


def _furnish_house(layout: Layout, types: tuple[str, ...], rules: list[tuple[cat.Rule, ...]],
                   kept: list[tuple[cat.Rule, ...]], moved: list[list[tuple[int, cat.Rule]]],
                   style: styles.HouseStyle, rng: np.random.Generator
                   ) -> tuple[SceneObject, ...]:
    """Every room's objects. Without surprises, room by room in rule order, clutter after
    each room (the order of the classic houses). With them: first what each room needs (a
    bedroom's bed), then the objects sent elsewhere, then the rest at home (with what did not
    fit where it was sent), then the clutter, so a surprise never costs a room its bed."""
    furnishers = [_RoomFurnisher(rect, room_type, _rooms_doorways(layout, i), rng,
                                 style.walkway_half_m)
                  for i, (rect, room_type) in enumerate(zip(layout.rects, types, strict=True))]
    objects: list[SceneObject] = []

    def clutter_and_collect(i: int) -> None:
        furnishers[i].add_unexpected(frozenset(r.category for r in rules[i]), *style.clutter())
        for item in furnishers[i].items:
            objects.append(_to_object(item, f"o{len(objects)}", f"r{i}", rng))

    if not any(moved):
        for i, furnisher in enumerate(furnishers):
            furnisher.furnish(kept[i])
            clutter_and_collect(i)
        return tuple(objects)
    for i, furnisher in enumerate(furnishers):
        furnisher.furnish(tuple(r for r in kept[i] if r.required))
    homeless: list[list[cat.Rule]] = [[] for _ in furnishers]
    for i, furnisher in enumerate(furnishers):
        failed = furnisher.furnish(tuple(rule for _, rule in moved[i]))
        for home, rule in moved[i]:
            if rule in failed:  # it did not fit where it was sent: it stays home
                homeless[home].append(replace(rule, probability=1.0))
    for i, furnisher in enumerate(furnishers):
        furnisher.furnish(tuple(homeless[i]) + tuple(r for r in kept[i] if not r.required))
    for i in range(len(furnishers)):
        clutter_and_collect(i)
    return tuple(objects)


def generate_house(seed: int, house_id: str, size: HouseSize | None = None,
                   family: str = "hallway", style: str = styles.CLASSIC,
                   surprise: float = 0.0) -> Scene:
    """A furnished house of ``family`` (:data:`FAMILIES`), the same for the same seed,
    size, family, style and surprise on every machine; ``size`` defaults to
    :func:`family_size`. ``style``: a :data:`styles.STYLES` name or ``mixed`` (drawn per
    house); ``surprise``: the share of movable objects put where the style does not expect
    them. The style's draws come from their own stream, so a hallway house of style
    ``classic`` without surprise is the house every benchmark before issue 21 used; the
    objects' attributes from another (:func:`_with_attributes`), which leaves every
    other field as it was before them."""
    _check_family(family)
    size = size or family_size(family)
    rng = np.random.default_rng(seed)
    if family == "hallway":
        layout = plan_layout(rng, size)
    else:
        layout = families.PLANNERS[family](rng, size)
    srng = np.random.default_rng([seed, _STYLE_STREAM])
    house_style = styles.pick_style(style, srng)
    types = styles.reuse_rooms(house_style, layout.types, srng)
    rules = styles.house_rules(house_style, types, srng)
    kept, moved = styles.plan_surprises(house_style, types, rules, surprise, srng)
    rooms = tuple(Room(f"r{i}", t, r.polygon())
                  for i, (r, t) in enumerate(zip(layout.rects, types, strict=True)))
    objects = _with_attributes(
        _furnish_house(layout, types, rules, kept, moved, house_style, rng), seed)
    meta = {"family": family, "style": house_style.name, "surprise": surprise}
    return Scene(house_id, WALL_HEIGHT_M, rooms, layout_walls(layout), objects,
                 extra={"generator": meta})


def house_seeds(count: int, seed: int) -> list[int]:
    """Independent per-house seeds; house i is the same whatever ``count`` is."""
    return [int(s.generate_state(1, np.uint64)[0])
            for s in np.random.SeedSequence(seed).spawn(count)]


def generate_houses(count: int, seed: int, prefix: str = "house",
                    size: HouseSize | None = None, family: str = "hallway",
                    style: str = styles.CLASSIC, surprise: float = 0.0) -> list[Scene]:
    """``count`` houses of ``family`` with ids ``{prefix}_0000``, ``{prefix}_0001``, ..."""
    _check_family(family)
    return [generate_house(s, f"{prefix}_{i:04d}", size, family, style, surprise)
            for i, s in enumerate(house_seeds(count, seed))]
