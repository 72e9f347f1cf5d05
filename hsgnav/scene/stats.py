"""How far a set of houses is from the offline prior's picture of a home.

Two figures say whether a benchmark can reward belief over priors (issue 21):

- the **prior hit rate** of a category: the share of its instances that stand in the room
  type the offline knowledge ranks first for it (1.0: the prior is an oracle of rooms);
- the **typicality correlation**: Pearson's r between the set's presence frequencies
  f(room type, category) = share of rooms of that type holding at least one instance, and
  the knowledge's typicality t(category, room type), over every room type the knowledge
  names that the set has, and every category both know.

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


@dataclass(frozen=True)
class SetStats:
    houses: int
    rooms_by_type: dict[str, int]
    presence: dict[str, dict[str, float]]       # room type -> category -> share of rooms
    hit_rate: dict[str, tuple[int, int, int, int]]  # category -> prior_hit_rates' counts
    first_room: dict[str, str]                  # category -> the prior's room
    correlation: float
    correlation_cells: int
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
    return SetStats(
        houses=len(scenes), rooms_by_type=rooms_by_type, presence=presence,
        hit_rate=prior_hit_rates(scenes, first, categories), first_room=first, correlation=r,
        correlation_cells=cells, families=dict(Counter(s.family for s in scenes)),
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
              f"{stats.correlation:.3f} over {stats.correlation_cells} cells"]
    return "\n".join(lines)
