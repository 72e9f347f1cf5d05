"""The offline prior of an instance text (TextInstanceNav, issue 25).

A prior ``target`` that parses (:mod:`..goal_parse`) into more than a bare category, say
"the small blue armchair next to the bookshelf in the study", scores a candidate node from
its description d with the whole goal:

    p = max(p₀, min(cap, 1 − (1 − p₀) · (1 − b_room) · (1 − b_rel)))

- p₀: the category's score by the offline rule of today (:mod:`.offline`), for the goal's
  category with its colour and its room hint (the room's posterior mixed in with weight
  ``STATED_ROOM_WEIGHT``, so nodes of other rooms stay low);
- b_room = :data:`ROOM_BOOST` when d names the goal's room outright (one of its room
  words: "an office with a desk"), else 0;
- b_rel = 1 − Π_j (1 − :data:`RELATION_BOOST` · m_j), with m_j = 1 when d mentions an
  object of the j-th relation's category or a kind of it (a door for ``beside_door``),
  else 0;
- cap = :data:`MENTION_CAP` when d mentions the target or a kind of it, else the offline
  ``INFERRED_CAP``: inferred nodes stay below the nodes that show the target (and p₀ is
  never lowered).

A description "a room next to D" gets b_room = b_rel = 0: what D holds is not in that room.
A bare category target (no attribute, relation or room) is scored by today's rule alone,
unchanged.
"""

from __future__ import annotations

from hsgnav.contracts.messages import Goal, PriorScore
from services.vlm_gateway.knowledge import Knowledge

ROOM_BOOST = 0.5
RELATION_BOOST = 0.4
MENTION_CAP = 0.99


def related_objects(kn: Knowledge, goal: Goal) -> list[str]:
    """The knowledge objects the goal's relations name (a door for ``beside_door``)."""
    out: list[str] = []
    for rel in goal.relations:
        name = "door" if rel.kind == "beside_door" else kn.canonical_object(rel.category)
        if name is not None and name not in out:
            out.append(name)
    return out


def instance_score(kn: Knowledge, goal: Goal, head: str, description: str, base: PriorScore,
                   *, next_room: bool, inferred_cap: float) -> PriorScore:
    """``base`` (p₀) raised by the goal's room and relations (module docstring)."""
    d = kn.parse(description)
    mentions = any(m.kind == "object" and (m.name == head or kn.is_kind_of(m.name, head))
                   for m in d.mentions)
    notes = [base.reason] if base.reason else []
    b_room = b_rel = 0.0
    if not next_room:
        rooms = kn.parse(goal.room).rooms if goal.room else {}
        room = next(iter(rooms), None)
        if room is not None and room in d.rooms:
            b_room = ROOM_BOOST
            notes.append(f"names the {kn.display(room)} (+{ROOM_BOOST:g})")
        miss = 1.0
        for obj in related_objects(kn, goal):
            if any(o == obj or kn.is_kind_of(o, obj) for o in d.objects):
                miss *= 1.0 - RELATION_BOOST
                notes.append(f"{kn.display(obj)} here (+{RELATION_BOOST:g})")
        b_rel = 1.0 - miss
    cap = MENTION_CAP if mentions else inferred_cap
    p = 1.0 - (1.0 - base.score) * (1.0 - b_room) * (1.0 - b_rel)
    score = round(max(base.score, min(cap, p)), 4)      # never below p₀
    return PriorScore(id=base.id, score=score, reason="; ".join(notes))
