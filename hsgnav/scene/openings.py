"""Where a room opens onto another: the gaps in the walls along its edges.

A scene file has no doorway list: a doorway is a stretch of a room's polygon edge that
no wall covers. For each edge p→q of a room, every wall whose two ends lie within
:data:`ON_EDGE_M` of the edge's line covers the interval of the edge between the
projections of its ends; the uncovered intervals at least :data:`MIN_OPENING_M` long are
the room's openings. An opening at most :data:`DOOR_MAX_M` wide is a **doorway**;
a wider one is an open side (the open-plan family's zones). Outer walls are closed, so
every opening leads to another room.

Our houses have no windows: every opening is between two rooms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hsgnav.scene.model import Scene, Vec2

ON_EDGE_M = 0.06   # a wall this close to an edge's line (both ends) lies along it
MIN_OPENING_M = 0.5  # a shorter uncovered stretch is a gap between wall pieces, no opening
DOOR_MAX_M = 1.6   # the widest opening still called a door


@dataclass(frozen=True)
class Opening:
    """An uncovered stretch a→b of the edge of ``room``."""

    room: str
    a: Vec2
    b: Vec2

    @property
    def width_m(self) -> float:
        return math.dist(self.a, self.b)

    @property
    def midpoint(self) -> Vec2:
        return ((self.a[0] + self.b[0]) / 2, (self.a[1] + self.b[1]) / 2)

    @property
    def is_door(self) -> bool:
        return self.width_m <= DOOR_MAX_M


def _covered(p: Vec2, q: Vec2, scene: Scene) -> list[tuple[float, float]]:
    """Merged intervals [t0, t1] of the edge p→q (t in metres from p) under walls."""
    length = math.dist(p, q)
    ux, uy = (q[0] - p[0]) / length, (q[1] - p[1]) / length
    spans = []
    for wall in scene.walls:
        offs = [abs((e[0] - p[0]) * uy - (e[1] - p[1]) * ux) for e in (wall.a, wall.b)]
        if max(offs) > ON_EDGE_M:
            continue
        ta, tb = sorted((e[0] - p[0]) * ux + (e[1] - p[1]) * uy for e in (wall.a, wall.b))
        lo, hi = max(ta, 0.0), min(tb, length)
        if hi > lo:
            spans.append((lo, hi))
    merged: list[tuple[float, float]] = []
    for lo, hi in sorted(spans):
        if merged and lo <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def room_openings(scene: Scene) -> dict[str, tuple[Opening, ...]]:
    """Every room's openings (module docstring), edge by edge in polygon order; a room
    without any has an empty tuple."""
    out: dict[str, tuple[Opening, ...]] = {}
    for room in scene.rooms:
        found = []
        poly = room.polygon
        for i, p in enumerate(poly):
            q = poly[(i + 1) % len(poly)]
            length = math.dist(p, q)
            if length < MIN_OPENING_M:
                continue
            t = 0.0
            for lo, hi in _covered(p, q, scene) + [(length, length)]:
                if lo - t >= MIN_OPENING_M:
                    found.append(Opening(room.id, _at(p, q, t / length),
                                         _at(p, q, lo / length)))
                t = max(t, hi)
        out[room.id] = tuple(found)
    return out


def _at(p: Vec2, q: Vec2, s: float) -> Vec2:
    return (round(p[0] + s * (q[0] - p[0]), 4), round(p[1] + s * (q[1] - p[1]), 4))
