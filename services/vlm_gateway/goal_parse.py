"""``parse_goal`` offline: an instance text read into a :class:`Goal` by a fixed grammar.

The text is read with the gateway's own vocabulary only: the knowledge's objects, rooms,
colours and relation phrases (:meth:`Knowledge.parse`: longest phrase first, synonyms and
plurals folded, so "couch" is ``sofa``, "tv" is ``tv_monitor`` and "coffee table" never a
``table``) and the size, material and shape words of :mod:`.goal_words`. The rules:

- **Category.** The request's ``category``, verbatim, when given; else the *head*: the first
  object phrase not governed by a relation phrase ("the lamp on the desk": the lamp). With
  a category given, the head is the first object phrase naming it, a kind of it or a more
  generic object ("chair" for an armchair), else the first ungoverned one (none: the text
  only has related objects, "next to the desk"). With no category given and every object
  governed, the first object is the head; no category and no object phrase:
  ``bad_request``.
- **Attributes.** Words right before the head, back to the previous object, room or
  relation phrase ("the small blue armchair"), and after it up to the next such phrase or
  a conjunction ("the armchair that is blue"); the words before win. ``color`` is a
  knowledge colour (canonical: "grey" → "gray"), with its shade when one is said right
  before it ("light green", "dark blue"; "pale" is light, "deep" dark), ``size`` /
  ``material`` / ``shape`` the canonical values of :mod:`.goal_words`. The first word of
  each attribute counts. A one-word attribute never hides a longer object phrase ("high
  chair" is an object), a longer attribute phrase does ("wrought iron" is metal, not a
  clothes iron).
- **Relations.** A relation phrase governs the object phrases after it up to the next
  relation or room phrase ("next to the sofa and the lamp": near both). Knowledge relations
  map onto the goal's (:data:`RELATION_KINDS`): near, next to, beside, by, close to,
  against, in front of, behind, above, between, with and in (an object: "the cup in the
  sink") → ``near``; on, on top of → ``on``; under, below, beneath → ``under``; (to the)
  left / right of → ``left_of`` / ``right_of``. "Opposite" / "across from" (the width of
  a room away) is no goal relation and is dropped. A ``near`` of a door or doorway, or of
  the room word "entrance" or "entry" alone ("beside the entrance"), is ``beside_door``.
  A relation phrase followed by no known object ("under the skylight") is dropped.
- **Viewpoint.** "as seen from the door" (or "viewed / looking from the doorway /
  entrance") says where left and right are judged from, not a relation to a door: it is
  left out before anything is read.
- **Room.** The first room phrase after "in" / "inside" / "within" or not governed by a
  relation at all ("the bedroom lamp"), as the knowledge's room type ("study" →
  ``office``); a room after another relation ("near the kitchen") is no room hint.

Unknown words are skipped, so a text with words the knowledge lacks degrades to the clauses
it can read; a garbled text with the request's category is that category with no clauses.
Duplicate relations are kept once. Pure functions; no randomness.
"""

from __future__ import annotations

import re

from hsgnav.contracts.messages import ErrorCode, Goal, GoalRelation
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.goal_words import AttributeWord, GoalWords
from services.vlm_gateway.knowledge import Knowledge, Mention, tokens

# the knowledge's relation phrases -> the goal's relation kinds ("opposite": none)
RELATION_KINDS = {
    "near": "near", "against": "near", "in_front_of": "near", "behind": "near",
    "above": "near", "between": "near", "with": "near", "inside": "near",
    "on": "on", "under": "under", "left_of": "left_of", "right_of": "right_of",
}
ROOM_RELATION = "inside"                # "in the study"
DOOR_OBJECTS = frozenset({"door"})      # "by the door", "near the doorway"
DOOR_ROOM_WORDS = frozenset({("entrance",), ("entry",)})   # "beside the entrance"
CONJUNCTIONS = frozenset({"and", "or", "but", "while", "whereas"})
SHADES = {"light": "light", "pale": "light", "dark": "dark", "deep": "dark"}
VIEWPOINT = re.compile(r"\b(?:as\s+)?(?:seen|viewed|looking)\s+from\s+(?:the\s+)?"
                       r"(?:door(?:way)?|entrance|entry)\b", re.IGNORECASE)


def parse_goal(words: GoalWords, text: str, category: str = "") -> Goal:
    """The :class:`Goal` an instance text states (module docstring); ``category`` (the
    episode's, when the caller knows it) is kept as the goal's category."""
    kn = words.knowledge
    said = VIEWPOINT.sub(" ", text)
    raw = tokens(said)
    found = _attribute_words(words, raw)
    mentions = _without_hidden(kn.parse(said).mentions, found)
    found = [a for a in found if not any(_overlap(a.start, a.end, m) for m in mentions)]
    structural = [m for m in mentions if m.kind != "color"]
    head = _head(kn, structural, category.strip())
    if category.strip():
        name = category.strip()
    elif head is not None:
        name = head.name
    else:
        raise GatewayError(ErrorCode.BAD_REQUEST, "parse_goal: the text names no object "
                           "category the gateway knows, and the request gives none",
                           field="category")
    attributes = _attributes(raw, mentions, found, head) if head is not None else {}
    relations, room = _relations_and_room(raw, structural, head)
    return Goal(category=name, attributes=attributes, relations=relations, room=room or "",
                text=text)


def is_bare(goal: Goal) -> bool:
    """True when the goal is a category alone (ObjectNav's target)."""
    return not goal.attributes and not goal.relations and not goal.room


def _attribute_words(words: GoalWords, raw: list[str]) -> list[AttributeWord]:
    out: list[AttributeWord] = []
    i = 0
    while i < len(raw):
        found = words.find(raw, i)
        if found is None:
            i += 1
        else:
            out.append(found)
            i = found.end
    return out


def _overlap(start: int, end: int, m: Mention) -> bool:
    return start < m.end and m.start < end


def _without_hidden(mentions: tuple[Mention, ...], found: list[AttributeWord]
                    ) -> list[Mention]:
    """The mentions less those inside a longer attribute phrase ("wrought iron")."""
    return [m for m in mentions
            if not any(a.start <= m.start and m.end <= a.end and a.end - a.start > m.end - m.start
                       for a in found)]


def _head(kn: Knowledge, structural: list[Mention], category: str) -> Mention | None:
    objects = [m for m in structural if m.kind == "object"]
    if category:
        want = kn.canonical_object(category) or "_".join(tokens(category))
        for m in objects:
            if m.name == want or kn.is_kind_of(m.name, want) or kn.is_kind_of(want, m.name):
                return m
    governed = False
    for m in structural:
        if m.kind == "relation":
            governed = True
        elif m.kind == "room":
            governed = False
        elif not governed:
            return m
    # no category and every object governed ("next to the sofa"): the first one is the head
    return objects[0] if objects and not category else None


def _attributes(raw: list[str], mentions: list[Mention], found: list[AttributeWord],
                head: Mention) -> dict[str, str]:
    """The head's attributes: words before it (back to the last structural phrase), then
    words after it (up to the next one or a conjunction)."""
    structural = [m for m in mentions if m.kind != "color" and m is not head]
    lo = max((m.end for m in structural if m.end <= head.start), default=0)
    hi = min((m.start for m in structural if m.start >= head.end), default=len(raw))
    for i in range(head.end, hi):
        if raw[i] in CONJUNCTIONS:
            hi = i
            break
    out: dict[str, str] = {}
    for start, end in ((lo, head.start), (head.end, hi)):
        for m in mentions:
            if m.kind == "color" and start <= m.start and m.end <= end:
                shade = SHADES.get(raw[m.start - 1]) if m.start > 0 else None
                out.setdefault("color", f"{shade} {m.name}" if shade else m.name)
        for a in found:
            if start <= a.start and a.end <= end:
                out.setdefault(a.attribute, a.value)
    return {key: out[key] for key in ("color", "size", "material", "shape") if key in out}


def _relations_and_room(raw: list[str], structural: list[Mention], head: Mention | None
                        ) -> tuple[list[GoalRelation], str | None]:
    relations: list[GoalRelation] = []
    room: str | None = None
    current: str | None = None
    for m in structural:
        if m is head:
            current = None
        elif m.kind == "relation":
            current = m.name
        elif m.kind == "room":
            if current in (None, ROOM_RELATION):
                room = room or m.name
            elif (RELATION_KINDS.get(current) == "near"
                  and tuple(raw[m.start:m.end]) in DOOR_ROOM_WORDS):
                relations.append(GoalRelation(kind="beside_door"))
            current = None
        elif current is not None and RELATION_KINDS.get(current) is not None:
            kind = RELATION_KINDS[current]
            if kind == "near" and m.name in DOOR_OBJECTS:
                relations.append(GoalRelation(kind="beside_door"))
            else:
                relations.append(GoalRelation(kind=kind, category=m.name))
    unique = list({(r.kind, r.category): r for r in relations}.values())
    return unique, room
