"""How far a set of houses is from the offline prior's picture of a home.

Three figures say whether a benchmark can reward belief over priors (issues 21, 23):

- the **prior hit rate** of a category: the share of its instances that stand in the room
  type the offline knowledge ranks first for it (1.0: the prior is an oracle of rooms);
- the **typicality correlation**: Pearson's r between the set's presence frequencies
  f(room type, category) = share of rooms of that type holding at least one instance, and
  the knowledge's typicality t(category, room type), over every room type the knowledge
  names that the set has, and every category both know;
- the **door correlation**: Pearson's r between the set's door-neighbour frequencies
  g(t, t') = share of the doors of rooms of type t that open onto a room of type t' (two
  rooms share a wall line and at least :data:`DOOR_M` of it has no wall: a doorway or an
  open side), and the knowledge's P(t' next to t) (``Knowledge.next_room_posterior``, what
  hsg's "a room next to" prior reads), over the room types of both.

This module reads scene files and the gateway's knowledge; the generator never reads it
(its styles are written blind to the knowledge), so these are measurements, not targets
met by construction.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from hsgnav.scene.model import Scene

DOOR_M = 0.5            # an opening this wide in a shared wall line joins two rooms
_EPS = 1e-6


@dataclass(frozen=True)
class SetStats:
    houses: int
    rooms_by_type: dict[str, int]
    presence: dict[str, dict[str, float]]       # room type -> category -> share of rooms
    hit_rate: dict[str, tuple[int, int, int, int]]  # category -> prior_hit_rates' counts
    first_room: dict[str, str]                  # category -> the prior's room
    correlation: float
    correlation_cells: int
    door_correlation: float
    door_cells: int
    doors: int
    families: dict[str, int]
    styles: dict[str, int]

    def overall_hits(self) -> tuple[int, int, int, int]:
        """The counts of :func:`prior_hit_rates` summed over the categories."""
        return tuple(sum(c[k] for c in self.hit_rate.values()) for k in range(4))  # type: ignore[return-value]

    def prior_hit_rate(self) -> float:
        """Share of (house, category) pairs whose prior room holds an instance."""
        _, _, hits, houses = self.overall_hits()
        return hits / houses if houses else float("nan")


def presence_frequencies(scenes: Iterable[Scene]) -> tuple[dict[str, int],
                                                            dict[str, dict[str, float]]]:
    """Rooms per type, and per type the share of its rooms holding each category."""
    rooms: Counter[str] = Counter()
    holding: dict[str, Counter[str]] = defaultdict(Counter)
    for scene in scenes:
        in_room: dict[str, set[str]] = defaultdict(set)
        for obj in scene.objects:
            in_room[obj.room].add(obj.category)
        for room in scene.rooms:
            rooms[room.type] += 1
            holding[room.type].update(in_room[room.id])
    return dict(rooms), {t: {c: n / rooms[t] for c, n in holding[t].items()} for t in rooms}


def prior_hit_rates(scenes: Iterable[Scene], first_room: dict[str, str],
                    categories: Sequence[str]) -> dict[str, tuple[int, int, int, int]]:
    """Per category: (instances in the room type ``first_room`` names, instances, houses
    with one there, houses with one at all). The house count is what an episode feels: the
    agent needs one instance, so a house whose prior room holds one rewards the prior."""
    hits = {c: [0, 0, 0, 0] for c in categories}
    for scene in scenes:
        room_type = {r.id: r.type for r in scene.rooms}
        here: dict[str, list[bool]] = defaultdict(list)
        for obj in scene.objects:
            if obj.category in hits:
                here[obj.category].append(room_type[obj.room] == first_room[obj.category])
        for category, found in here.items():
            h = hits[category]
            h[0], h[1] = h[0] + sum(found), h[1] + len(found)
            h[2], h[3] = h[2] + any(found), h[3] + 1
    return {c: tuple(h) for c, h in hits.items()}  # type: ignore[misc]


def typicality_correlation(presence: dict[str, dict[str, float]], room_types: Sequence[str],
                           categories: Sequence[str], typicality) -> tuple[float, int]:
    """Pearson r over the (room type, category) cells, and the number of cells."""
    f, t = [], []
    for room in room_types:
        for category in categories:
            f.append(presence.get(room, {}).get(category, 0.0))
            t.append(typicality(category, room))
    if len(f) < 2 or np.std(f) == 0 or np.std(t) == 0:
        return float("nan"), len(f)
    return float(np.corrcoef(f, t)[0, 1]), len(f)


def _box(polygon) -> tuple[float, float, float, float]:
    xs, ys = [p[0] for p in polygon], [p[1] for p in polygon]
    return min(xs), min(ys), max(xs), max(ys)


def _shared_side(a, b) -> tuple[int, float, float, float] | None:
    """The wall line two rooms' boxes share: (axis, position, lo, hi), axis 0 a vertical
    line x = position over y in [lo, hi], axis 1 a horizontal one; None if they share none."""
    (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = _box(a), _box(b)
    for axis, (p, q), (lo, hi) in (
            (0, (ax1, bx0), (max(ay0, by0), min(ay1, by1))),
            (0, (bx1, ax0), (max(ay0, by0), min(ay1, by1))),
            (1, (ay1, by0), (max(ax0, bx0), min(ax1, bx1))),
            (1, (by1, ay0), (max(ax0, bx0), min(ax1, bx1)))):
        if abs(p - q) <= 0.2 and hi - lo > DOOR_M:     # rooms either side of one wall
            return axis, (p + q) / 2, lo, hi
    return None


def _open_length(scene: Scene, axis: int, position: float, lo: float, hi: float) -> float:
    """How much of [lo, hi] on the wall line is not covered by a wall of ``scene``."""
    covered = []
    for w in scene.walls:
        if axis == 0 and abs(w.a[0] - w.b[0]) < _EPS and abs(w.a[0] - position) <= 0.15:
            covered.append(sorted((w.a[1], w.b[1])))
        elif axis == 1 and abs(w.a[1] - w.b[1]) < _EPS and abs(w.a[1] - position) <= 0.15:
            covered.append(sorted((w.a[0], w.b[0])))
    free, at = 0.0, lo
    for start, end in sorted(covered):
        if end <= at:
            continue
        free += max(0.0, min(start, hi) - at)
        at = max(at, end)
        if at >= hi:
            break
    return free + max(0.0, hi - at)


def door_frequencies(scenes: Iterable[Scene]) -> tuple[dict[str, Counter[str]], int]:
    """Per room type, the types of the rooms its doors open onto (each door counted from
    both sides), and the number of doors."""
    out: dict[str, Counter[str]] = defaultdict(Counter)
    doors = 0
    for scene in scenes:
        rooms = list(scene.rooms)
        for i, a in enumerate(rooms):
            for b in rooms[i + 1:]:
                side = _shared_side(a.polygon, b.polygon)
                if side is not None and _open_length(scene, *side) >= DOOR_M:
                    out[a.type][b.type] += 1
                    out[b.type][a.type] += 1
                    doors += 1
    return dict(out), doors


def door_correlation(doors: dict[str, Counter[str]], knowledge) -> tuple[float, int]:
    """Pearson r of the set's door-neighbour shares with the knowledge's next-room
    posterior, over the (t, t') cells of the room types both have."""
    types = [t for t in knowledge.rooms if t in doors]
    g, k = [], []
    for t in types:
        total = sum(doors[t].values())
        next_room = knowledge.next_room_posterior({t: 1.0})
        for u in types:
            g.append(doors[t][u] / total)
            k.append(next_room[u])
    if len(g) < 2 or np.std(g) == 0 or np.std(k) == 0:
        return float("nan"), len(g)
    return float(np.corrcoef(g, k)[0, 1]), len(g)


def prior_first_rooms(knowledge, categories: Sequence[str], room_types: Sequence[str]
                      ) -> dict[str, str]:
    """The room type the knowledge ranks first for each category, among ``room_types`` (those
    the set has: a balcony the houses never have would make every plant a miss)."""
    return {c: max(room_types, key=lambda r, c=c: knowledge.typicality(c, r))
            for c in categories}


def set_stats(scenes: Sequence[Scene], knowledge, categories: Sequence[str]) -> SetStats:
    """Both figures for ``scenes`` against ``knowledge`` (the gateway's :class:`Knowledge`)."""
    rooms_by_type, presence = presence_frequencies(scenes)
    known_rooms = [r for r in knowledge.rooms if r in rooms_by_type]
    seen = sorted({o.category for s in scenes for o in s.objects} & set(knowledge.objects))
    first = prior_first_rooms(knowledge, categories, known_rooms)
    r, cells = typicality_correlation(presence, known_rooms, seen, knowledge.typicality)
    doors, n_doors = door_frequencies(scenes)
    door_r, door_cells = door_correlation(doors, knowledge)
    return SetStats(
        houses=len(scenes), rooms_by_type=rooms_by_type, presence=presence,
        hit_rate=prior_hit_rates(scenes, first, categories), first_room=first, correlation=r,
        correlation_cells=cells, door_correlation=door_r, door_cells=door_cells,
        doors=n_doors, families=dict(Counter(s.family for s in scenes)),
        styles=dict(Counter(str(s.extra.get("generator", {}).get("style", "classic"))
                            for s in scenes)))


def _share(k: int, n: int) -> str:
    return f"{100 * k / n:.1f} %" if n else "-"


def format_stats(stats: SetStats) -> str:
    """The table ``hsgnav scenes stats`` prints."""
    lines = [f"{stats.houses} houses; families: " + ", ".join(
        f"{k} {v}" for k, v in sorted(stats.families.items())) + "; styles: " + ", ".join(
        f"{k} {v}" for k, v in sorted(stats.styles.items())),
        "",
        "| category | prior's room | instances | in it | houses with one | one in it "
        "(prior hit rate) |",
        "|---|---|---:|---:|---:|---:|"]
    for category, counts in [*stats.hit_rate.items(), ("all", stats.overall_hits())]:
        h, n, hh, nh = counts
        room = stats.first_room.get(category, "")
        lines.append(f"| {category} | {room} | {n} | {_share(h, n)} | {nh} | {_share(hh, nh)} |")
    lines += ["", f"Pearson r of room-object presence with the offline typicality: "
              f"{stats.correlation:.3f} over {stats.correlation_cells} cells",
              f"Pearson r of door neighbours with the offline next-room posterior: "
              f"{stats.door_correlation:.3f} over {stats.door_cells} cells ({stats.doors} "
              f"doors)"]
    return "\n".join(lines)
