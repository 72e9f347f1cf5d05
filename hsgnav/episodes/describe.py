"""Descriptions that pick out one object of a house: TextNav's ``instance_text``.

A description of object o is its category and a set of clauses
(:mod:`hsgnav.episodes.relations`: colour, material, size, shape, one relation to an
object of another category, the room type, "by the door"). It is **unique** when o
satisfies every clause strictly and no other object of the house, of o's category,
satisfies every clause loosely (objects of other categories never match: the category is
named). Candidates are tried shortest first, at most :data:`MAX_CLAUSES` clauses; among
equally short ones in the order colour, size, material, shape, relation (on, next to,
above, under, left of, right of; nearest reference first), room, door. The first unique
one that says both what the object looks like (colour, size, material, shape) and where
it is (a relation, the room or the door), as a person sending someone to an object would,
is kept; failing that the first that says where it is; failing that the first unique one
(:func:`_preference`). An object without any unique one gets no description (and is never
a TextNav goal).
Sizes are said only when small or large; left/right never goes with "by the door" (the
door is already the viewpoint).

Phrasing, deterministic: "the {size} {shape} {colour} {material} {noun}", then the
relation ("on / next to / above / under the bookshelf", "to the left of the bed as seen
from the door"), the room ("in the bedroom"; "in one of the bedrooms" when the house has
several), "by the door"; left/right comes after the room. A reference object is "the"
when its category occurs once in o's room, else "a"/"an".
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import combinations

from hsgnav.episodes.relations import LOOSE, RELATIONS, STRICT, Facts, scene_facts
from hsgnav.scene.model import Scene

MAX_CLAUSES = 4
PLACE_KINDS = frozenset({*RELATIONS, "room", "door"})   # clauses that say where it is
LOOK_KINDS = frozenset({"color", "size", "material", "shape"})   # ... and what it looks like
SAID_SIZES = ("small", "large")

NOUNS = {"tv_monitor": "tv", "counter": "kitchen counter"}
ROOM_NAMES = {"laundry": "laundry room"}
ROOM_PLURALS = {"laundry": "laundry rooms", "pantry": "pantries"}
MATERIAL_WORDS = {"wood": "wooden"}
_ATTRIBUTE_ORDER = ("color", "size", "material", "shape")


@dataclass(frozen=True)
class Clause:
    """One thing said: ``kind`` is color|size|material|shape|room|door or a relation of
    :data:`~hsgnav.episodes.relations.RELATIONS` (``value``: the other object's
    category); ``value`` the colour name, attribute value or room type ('' for door)."""

    kind: str
    value: str


@dataclass(frozen=True)
class Description:
    object_id: str
    category: str
    clauses: tuple[Clause, ...]
    text: str


def noun(category: str) -> str:
    return NOUNS.get(category, category.replace("_", " "))


def satisfies(facts: Facts, category: str, clauses: tuple[Clause, ...]) -> bool:
    """Whether an object with ``facts`` (one reading) matches the category and every
    clause."""
    if facts.category != category:
        return False
    for c in clauses:
        if c.kind == "color":
            ok = c.value in facts.colors
        elif c.kind in ("size", "material", "shape"):
            ok = facts.attributes.get(c.kind) == c.value
        elif c.kind == "room":
            ok = c.value in facts.room_types
        elif c.kind == "door":
            ok = facts.by_door
        else:
            ok = (c.kind, c.value) in facts.relations
        if not ok:
            return False
    return True


def _options(strict: Facts) -> list[tuple[int, Clause]]:
    """(rank, clause) for every clause the object satisfies strictly, in preference
    order."""
    out: list[tuple[int, Clause]] = []
    for color in sorted(strict.colors):
        out.append((0, Clause("color", color)))
    size = strict.attributes.get("size")
    if size in SAID_SIZES:
        out.append((1, Clause("size", size)))
    for k, kind in ((2, "material"), (3, "shape")):
        if kind in strict.attributes:
            out.append((k, Clause(kind, strict.attributes[kind])))
    rels = sorted(strict.relations, key=lambda r: (RELATIONS.index(r[0]),
                                                   strict.ref_gaps.get(r, 0.0), r[1]))
    out += [(4 + i, Clause(rel, ref)) for i, (rel, ref) in enumerate(rels)]
    base = 4 + len(rels)
    out += [(base, Clause("room", t)) for t in sorted(strict.room_types)]
    if strict.by_door:
        out.append((base + 1, Clause("door", "")))
    return out


def _candidates(options: list[tuple[int, Clause]]) -> Iterator[tuple[Clause, ...]]:
    """Clause sets of 0..MAX_CLAUSES clauses, shortest first, then by ranks; at most one
    colour, one relation, one room; no left/right with the door."""
    for n in range(MAX_CLAUSES + 1):
        for combo in combinations(options, n):  # options are in rank order
            kinds = [c.kind for _, c in combo]
            rel = [k for k in kinds if k in RELATIONS]
            if kinds.count("color") > 1 or len(rel) > 1 or kinds.count("room") > 1:
                continue
            if "door" in kinds and rel and rel[0] in ("left_of", "right_of"):
                continue
            yield tuple(c for _, c in combo)


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def phrase(scene: Scene, obj_id: str, clauses: tuple[Clause, ...]) -> str:
    """The English text of a description (module docstring)."""
    obj = scene.object_by_id(obj_id)
    by_kind = {c.kind: c.value for c in clauses}
    words = ["the"]
    for kind in ("size", "shape", "color", "material"):
        if kind in by_kind:
            value = by_kind[kind]
            words.append(MATERIAL_WORDS.get(value, value) if kind == "material" else value)
    words.append(noun(obj.category))
    rel = next((c for c in clauses if c.kind in RELATIONS), None)
    rel_text = ""
    if rel is not None:
        in_room = sum(o.category == rel.value and o.room == obj.room for o in scene.objects)
        ref = noun(rel.value)
        ref = f"the {ref}" if in_room == 1 else f"{_article(ref)} {ref}"
        rel_text = {"on": f"on {ref}", "next_to": f"next to {ref}", "above": f"above {ref}",
                    "under": f"under {ref}",
                    "left_of": f"to the left of {ref} as seen from the door",
                    "right_of": f"to the right of {ref} as seen from the door"}[rel.kind]
    room_text = ""
    if "room" in by_kind:
        t = by_kind["room"]
        count = sum(r.type == t for r in scene.rooms)
        room_text = (f"in the {ROOM_NAMES.get(t, t.replace('_', ' '))}" if count <= 1 else
                     f"in one of the {ROOM_PLURALS.get(t, t.replace('_', ' ') + 's')}")
    if rel is not None and rel.kind in ("left_of", "right_of"):
        tail = [room_text, rel_text]
    else:
        tail = [rel_text, room_text]
    if "door" in by_kind:
        tail.append("by the door")
    return " ".join(words + [t for t in tail if t])


def describe_scene(scene: Scene) -> dict[str, Description]:
    """The shortest unique description (module docstring) of every object that has one,
    by object id."""
    strict, loose = scene_facts(scene, STRICT), scene_facts(scene, LOOSE)
    same: dict[str, list[str]] = defaultdict(list)
    for obj in scene.objects:
        same[obj.category].append(obj.id)
    out = {}
    for obj in scene.objects:
        others = [loose[i] for i in same[obj.category] if i != obj.id]
        best: tuple[int, tuple[Clause, ...]] | None = None   # (preference, clauses)
        for clauses in _candidates(_options(strict[obj.id])):
            rank = _preference(clauses)
            if (best is None or rank < best[0]) and \
                    not any(satisfies(f, obj.category, clauses) for f in others):
                best = (rank, clauses)
                if rank == 0:
                    break
        if best is not None:
            out[obj.id] = Description(obj.id, obj.category, best[1],
                                      phrase(scene, obj.id, best[1]))
    return out


def _preference(clauses: tuple[Clause, ...]) -> int:
    """0: says what the object looks like and where it is; 1: where only; 2: neither."""
    place = any(c.kind in PLACE_KINDS for c in clauses)
    looks = any(c.kind in LOOK_KINDS for c in clauses)
    return 0 if place and looks else 1 if place else 2


def matches(loose: dict[str, Facts], description: Description) -> list[str]:
    """Ids of every object whose loose facts (``scene_facts(scene, LOOSE)``) match
    ``description``, the described one included: for a unique description, exactly
    [its object], since strict facts imply loose ones."""
    return [i for i, f in loose.items()
            if satisfies(f, description.category, description.clauses)]
