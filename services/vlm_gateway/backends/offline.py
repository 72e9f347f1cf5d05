"""The offline backend: every procedure answered from the commonsense knowledge file.

No network, no GPU, no model server. The same input gives the same output in every
process (no randomness; hashing, where needed, is ``hashlib.blake2b``). Images are ignored:
with no vision model offline, a caption or verdict rests on the objects and texts only.

- ``caption``: the room is guessed from the zone's objects (:meth:`Knowledge.room_posterior`)
  and named when its posterior reaches :data:`ROOM_NAMED_MIN`: "a bathroom area with a white
  toilet next to a sink and a towel rack". Objects group by label and colour and are listed
  most room-typical first; one pair closer than :data:`NEAR_DISTANCE_M` that the knowledge
  says usually stand together reads "X next to Y". Labels the knowledge lacks are still
  listed. With no objects the context is parsed instead; with nothing usable the caption is
  :data:`NO_OBJECTS`. Items are dropped from the end to respect ``max_words``. Captions use
  only the knowledge's own words, so they parse back to their objects and room.
- ``summarize``: the objects of all texts, counts summed over texts, and the room from their
  posterior, where a room a text names counts as evidence: "a kitchen with a refrigerator,
  an oven, a sink and 2 chairs". A second room is named when its posterior reaches
  :data:`SECOND_ROOM_MIN`. ``context`` is not used.
- ``prior``: the target's head object (and a room it names). A description mentioning the
  target (or a kind of it) scores :data:`MENTION_SCORE` (±0.04 for a matching or clashing
  colour). Otherwise the score is the target's typicality expected under the description's
  room posterior, raised by "usually near" strengths with the mentioned objects (weighted
  by how plausible the target is in those rooms), mixed with the posterior of a room the
  target names, and capped at :data:`INFERRED_CAP`. A description with no recognised object
  or room scores the target's mean typicality over room types (the same expectation under
  a uniform posterior; 1/number of room types for a room-only target). A target naming no
  known object or room scores :data:`NEUTRAL` everywhere. "A room next to D" (:data:`NEXT_ROOM`,
  what the planner asks for the unexplored space past a region's frontiers) scores the
  target's typicality expected under :meth:`Knowledge.next_room_posterior` of D's room
  posterior: what D holds is not in that room, so D's mentions do not count. A target that
  is an instance text (more than a bare category) is raised further by its room hint and
  its relations' objects named in the description (:mod:`.instance_prior`).
- ``verify``: the head categories must agree (a kind of the target counts, at lower
  confidence); a colour stated on both that differs means no match; related objects and the
  room the target states raise confidence when the description has them and lower it a
  little when it does not (absence is no contradiction). With the parsed ``goal`` and the
  ``candidate`` in the request (TextInstanceNav), the verdict rests on what the agent
  observed instead: :mod:`.observed`.
- ``parse_goal``: the instance text read by the grammar of :mod:`..goal_parse`.
- ``embed``: a concept space [rooms, objects, colours] plus :data:`HASH_DIMS` hashed
  dimensions for words the knowledge lacks. An object spreads into the rooms it is typical
  of and the objects it stands near, a room into its typical objects, so "toilet" lies
  nearer "bathroom" than "kitchen". Rows are L2-normalised (text with no content → zeros).
- ``frame_score``: the frame's detections through the knowledge; the rule (an equation with
  its constants) is in :mod:`.frame`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import time
from dataclasses import dataclass

import numpy as np

from hsgnav.contracts.messages import (
    CaptionRequest,
    ErrorCode,
    FrameScoreRequest,
    Goal,
    ObjectBrief,
    ParseGoalRequest,
    PriorCandidate,
    PriorRequest,
    PriorScore,
    SummarizeRequest,
    VerifyRequest,
)
from services.vlm_gateway.backends.base import PROCEDURES, FrameScore, Verdict, unit_rows
from services.vlm_gateway.backends.frame import score_frame
from services.vlm_gateway.backends.instance_prior import instance_score
from services.vlm_gateway.backends.observed import verify_observed
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.goal_parse import is_bare, parse_goal
from services.vlm_gateway.goal_words import GoalWords
from services.vlm_gateway.knowledge import Knowledge, ObjectRef, Parsed, tokens

NO_OBJECTS = "an area with no recognised objects"
ROOM_NAMED_MIN = 0.5        # a caption or summary names its top room from this posterior on
SECOND_ROOM_MIN = 0.25      # a summary names a second room from this posterior on
NEAR_DISTANCE_M = 1.5       # a caption relates two objects closer than this ...
NEAR_STRENGTH_MIN = 0.5     # ... that usually stand together at least this strongly
MENTION_SCORE = 0.94        # prior of a node whose description mentions the target
GENERIC_MENTION_SCORE = 0.8  # ... that mentions a more generic object ("table" for a desk)
INFERRED_CAP = 0.85         # priors inferred from the room stay below mentions
NEAR_WEIGHT = 0.5           # how much "usually near" evidence can raise an inferred prior
STATED_ROOM_WEIGHT = 0.6    # weight of a room the target names ("... in the kitchen")
NEUTRAL = 0.5               # prior for a target the knowledge cannot read
NEXT_ROOM = re.compile(r"^\s*(?:an?|the)\s+(?:room|space)\s+(?:next to|beside|adjacent to|off)"
                       r"\s+(.+)$", re.IGNORECASE | re.DOTALL)
HASH_DIMS = 64
_ROOM_SPREAD = 0.7          # embedding: weight of an object's rooms / a room's objects
_NEAR_SPREAD = 0.4          # embedding: weight of an object's usual neighbours
_PARENT_SPREAD = 0.5        # embedding: weight of the generic object ("chair" for armchair)
_COLOR_WEIGHT = 0.5
_WORD_WEIGHT = 0.5


# Raise when a rule of this backend changes its answers for the same knowledge file (the
# cache key holds it): 2 = parse_goal leaves out "as seen from the door", 3 = verify's
# "absent" relation, 4 = colour shades (all session 19).
RULES_VERSION = 4


def _check_deadline(deadline: float, procedure: str) -> None:
    if time.monotonic() >= deadline:
        raise GatewayError(ErrorCode.TIMEOUT, f"{procedure}: deadline passed before answering")


def _article(word: str) -> str:
    """"a" or "an" by spelling ("an oven", "a ukulele"); parsing reads both as one."""
    if word[:1] in ("a", "e", "i", "o"):
        return "an"
    if word[:1] == "u" and not word.startswith(("uni", "use", "usu", "uku", "ur", "ut")):
        return "an"
    return "a"


def _a(words: str) -> str:
    return f"{_article(words)} {words}"


def _plural(phrase: str) -> str:
    head, _, last = phrase.rpartition(" ")
    if last.endswith(("ss", "x", "z", "ch", "sh")):
        last += "es"
    elif last.endswith("s"):
        pass
    elif len(last) > 1 and last.endswith("y") and last[-2] not in "aeiou":
        last = last[:-1] + "ies"
    elif last.endswith("lf"):
        last = last[:-1] + "ves"
    else:
        last += "s"
    return f"{head} {last}" if head else last


def _join(phrases: list[str]) -> str:
    if len(phrases) <= 1:
        return "".join(phrases)
    return ", ".join(phrases[:-1]) + " and " + phrases[-1]


def listing(names: list[str]) -> str:
    """``"a bed, a lamp and an oven"``: each name with its article, joined as in captions."""
    return _join([_a(name) for name in names])


def _fit(prefix: str, phrases: list[str], max_words: int) -> str:
    """``prefix with a, b and c``, dropping items from the end to fit ``max_words``."""
    kept = list(phrases)
    while True:
        text = f"{prefix} with {_join(kept)}" if kept else prefix
        if len(text.split()) <= max_words or not kept:
            return " ".join(text.split()[:max_words])
        kept.pop()


@dataclass(frozen=True)
class _Group:
    """Instances of one object (by label and colour) to list in a caption or summary."""

    words: str                # how the object reads ("towel rack")
    name: str | None          # canonical object, None for labels the knowledge lacks
    color: str | None
    count: int

    def phrase(self) -> str:
        words = f"{self.color} {self.words}" if self.color else self.words
        if self.count == 1:
            return _a(words)
        plural = _plural(self.words)
        return f"{self.count} {self.color} {plural}" if self.color else f"{self.count} {plural}"


class OfflineBackend:
    """Answers every procedure from :class:`Knowledge`; see the module docstring."""

    name = "offline"
    procedures = frozenset(PROCEDURES)

    def __init__(self, knowledge: Knowledge | None = None) -> None:
        self.knowledge = knowledge or Knowledge.load()
        self.model = f"commonsense-v{self.knowledge.version}"
        self.words = GoalWords(self.knowledge)
        self._concepts = self._concept_vectors()

    def fingerprint(self) -> str:
        """The knowledge file's content digest and the rules' version: answers change with
        either, and a cache must not give an answer of other rules."""
        return f"{self.knowledge.digest}:rules-{RULES_VERSION}"

    def state(self) -> str:
        return "closed"

    async def aclose(self) -> None:
        return None

    # --- caption and summarize -----------------------------------------------------------

    async def caption(self, request: CaptionRequest, deadline: float) -> str:
        _check_deadline(deadline, "caption")
        kn = self.knowledge
        briefs = [b for b in request.objects if kn.display(b.label)]
        if briefs:
            return self._caption_objects(briefs, request.max_words)
        parsed = kn.parse(request.context)
        if not parsed.empty:
            return self._describe([parsed], "area", 1, request.max_words)
        return " ".join(NO_OBJECTS.split()[: request.max_words])

    async def summarize(self, request: SummarizeRequest, deadline: float) -> str:
        _check_deadline(deadline, "summarize")
        parsed = [self.knowledge.parse(text) for text in request.texts]
        if all(p.empty for p in parsed):
            return " ".join(NO_OBJECTS.split()[: request.max_words])
        return self._describe(parsed, "", 2, request.max_words)

    def _caption_objects(self, briefs: list[ObjectBrief], max_words: int) -> str:
        kn = self.knowledge
        names = [kn.canonical_object(b.label) for b in briefs]
        colors = [kn.canonical_color(b.color_name) if b.color_name else None for b in briefs]
        posterior = kn.room_posterior(n for n in names if n)
        room, p = max(posterior.items(), key=lambda item: item[1])
        rooms = [room] if p >= ROOM_NAMED_MIN else []

        lead: list[str] = []
        used: set[int] = set()
        pair = self._nearest_pair(briefs, names)
        if pair is not None:
            first, second = sorted(pair, key=lambda i: -self._salience(names[i], posterior))
            lead.append(
                " next to ".join(
                    _Group(kn.display(names[i] or ""), names[i], colors[i], 1).phrase()
                    for i in (first, second)
                )
            )
            used.update(pair)
        counts: dict[tuple[str, str | None, str | None], int] = {}
        for i, brief in enumerate(briefs):
            if i not in used:
                key = (kn.display(names[i] or brief.label), names[i], colors[i])
                counts[key] = counts.get(key, 0) + 1
        groups = [_Group(words, name, color, n) for (words, name, color), n in counts.items()]
        phrases = lead + [g.phrase() for g in self._ordered(groups, posterior)]
        return _fit(self._prefix(rooms, "area"), phrases, max_words)

    def _nearest_pair(
        self, briefs: list[ObjectBrief], names: list[str | None]
    ) -> tuple[int, int] | None:
        """The two objects most strongly "usually near" each other within reach, if any."""
        best: tuple[float, float, str, str, int, int] | None = None
        for i, a in enumerate(briefs):
            for j in range(i + 1, len(briefs)):
                b = briefs[j]
                na, nb = names[i], names[j]
                if not na or not nb or na == nb or a.centroid_xy_m is None:
                    continue
                if b.centroid_xy_m is None:
                    continue
                strength = self.knowledge.near(na, nb)
                distance = math.dist(a.centroid_xy_m, b.centroid_xy_m)
                if strength < NEAR_STRENGTH_MIN or distance > NEAR_DISTANCE_M:
                    continue
                key = (-strength, distance, min(na, nb), max(na, nb), i, j)
                if best is None or key < best:
                    best = key
        return None if best is None else (best[4], best[5])

    def _describe(self, parsed: list[Parsed], noun: str, max_rooms: int, max_words: int) -> str:
        """A caption or summary of what the parsed texts mention."""
        counts: dict[tuple[str, str | None], int] = {}
        named: dict[str, int] = {}
        for p in parsed:
            for m in p.mentions:
                if m.kind == "object":
                    counts[(m.name, m.color)] = counts.get((m.name, m.color), 0) + m.count
            for room in p.rooms:
                named[room] = named.get(room, 0) + 1
        objects = list(dict.fromkeys(name for name, _ in counts))
        posterior = self.knowledge.room_posterior(objects, named)
        ranked = sorted(posterior.items(), key=lambda item: -item[1])
        rooms = [ranked[0][0]] if ranked[0][1] >= ROOM_NAMED_MIN else []
        if rooms and max_rooms > 1 and ranked[1][1] >= SECOND_ROOM_MIN:
            rooms.append(ranked[1][0])
        groups = [
            _Group(self.knowledge.display(name), name, color, n)
            for (name, color), n in counts.items()
        ]
        phrases = [g.phrase() for g in self._ordered(groups, posterior)]
        return _fit(self._prefix(rooms, noun), phrases, max_words)

    def _prefix(self, rooms: list[str], noun: str) -> str:
        if not rooms:
            return "an area"
        words = " and ".join(self.knowledge.display(r) for r in rooms)
        return f"{_article(words)} {words} {noun}".strip()

    def _salience(self, name: str | None, posterior: dict[str, float]) -> float:
        """Expected typicality of an object under a room posterior (-1 when unknown)."""
        if name is None:
            return -1.0
        return sum(p * self.knowledge.typicality(name, room) for room, p in posterior.items())

    def _ordered(self, groups: list[_Group], posterior: dict[str, float]) -> list[_Group]:
        return sorted(
            groups,
            key=lambda g: (-self._salience(g.name, posterior), -g.count, g.words, g.color or ""),
        )

    # --- prior ---------------------------------------------------------------------------

    async def prior(self, request: PriorRequest, deadline: float) -> list[PriorScore]:
        _check_deadline(deadline, "prior")
        target = self.knowledge.parse(request.target)
        if target.head is None and target.room is None:
            reason = "the target names no known object or room; neutral"
            return [PriorScore(id=c.id, score=NEUTRAL, reason=reason) for c in request.candidates]
        goal = self._instance_goal(request.target)
        if goal is None:
            return [self._prior_one(target, c) for c in request.candidates]
        kn = self.knowledge
        color = kn.canonical_color(goal.attributes.get("color", ""))
        room = next(iter(kn.parse(goal.room).rooms), None) if goal.room else None
        base = dataclasses.replace(target, head=ObjectRef(goal.category, color), room=room)
        return [instance_score(kn, goal, goal.category, c.description, self._prior_one(base, c),
                               next_room=NEXT_ROOM.match(c.description) is not None,
                               inferred_cap=INFERRED_CAP)
                for c in request.candidates]

    def _instance_goal(self, text: str) -> Goal | None:
        """The goal of an instance text; None for a bare category or an unreadable text."""
        try:
            goal = parse_goal(self.words, text)
        except GatewayError:
            return None
        return None if is_bare(goal) else goal

    def _prior_one(self, target: Parsed, candidate: PriorCandidate) -> PriorScore:
        kn = self.knowledge
        head, room = target.head, target.room
        next_to = NEXT_ROOM.match(candidate.description)
        if next_to is not None:
            return self._next_room(target, candidate.id, next_to.group(1))
        d = kn.parse(candidate.description)
        if d.empty:
            if head is None:
                score = 1.0 / len(kn.rooms)
                reason = f"nothing recognised in the description; uniform room prior {score:.2f}"
            else:
                score = kn.mean_typicality(head.name)
                reason = (
                    f"nothing recognised in the description; mean typicality of "
                    f"{kn.display(head.name)} {score:.2f}"
                )
            return PriorScore(id=candidate.id, score=round(score, 4), reason=reason)
        if head is not None:
            mentioned = self._mention_score(head, d)
            if mentioned is not None:
                score, reason = mentioned
                return PriorScore(id=candidate.id, score=round(score, 4), reason=reason)
        elif room is not None and room in d.rooms:
            reason = f"mentions {kn.display(room)}"
            return PriorScore(id=candidate.id, score=MENTION_SCORE, reason=reason)

        posterior = kn.room_posterior(d.objects, d.rooms)
        best_room, best_p = max(posterior.items(), key=lambda item: item[1])
        evidence = [kn.display(n) for n in [*d.rooms, *d.objects]]
        shown = ", ".join(evidence[:3]) + (", ..." if len(evidence) > 3 else "")
        notes = [f"mentions {shown} → {kn.display(best_room)} {best_p:.2f}"]
        score = 0.0
        if head is not None:
            score = self._inferred(head.name, d, posterior, notes, best_room)
        if room is not None:
            weight = STATED_ROOM_WEIGHT if head is not None else 1.0
            score = weight * posterior[room] + (1 - weight) * score
            notes.append(f"target in {kn.display(room)}, {posterior[room]:.2f} here")
        score = max(0.0, min(INFERRED_CAP, score))
        return PriorScore(id=candidate.id, score=round(score, 4), reason="; ".join(notes))

    def _next_room(self, target: Parsed, candidate_id: str, described: str) -> PriorScore:
        """The prior of a room next to the room ``described`` (module docstring)."""
        kn = self.knowledge
        d = kn.parse(described)
        here = kn.room_posterior(d.objects, d.rooms)
        there = kn.next_room_posterior(here)
        best_here = max(here, key=here.__getitem__)
        best_there = max(there, key=there.__getitem__)
        notes = [f"next to {kn.display(best_here)} {here[best_here]:.2f}: most likely "
                 f"{kn.display(best_there)} {there[best_there]:.2f}"]
        p = np.fromiter(there.values(), dtype=np.float64, count=len(there))
        score = 0.0
        if target.head is not None:
            score = float(p @ kn.typicality_row(target.head.name))
            notes.append(f"{kn.display(target.head.name)} expected {score:.2f}")
        if target.room is not None:
            weight = STATED_ROOM_WEIGHT if target.head is not None else 1.0
            score = weight * there[target.room] + (1 - weight) * score
            notes.append(f"target in {kn.display(target.room)}, {there[target.room]:.2f} there")
        score = max(0.0, min(INFERRED_CAP, score))
        return PriorScore(id=candidate_id, score=round(score, 4), reason="; ".join(notes))

    def _mention_score(self, head: ObjectRef, d: Parsed) -> tuple[float, str] | None:
        """Score and reason when the description mentions the target or a generic of it."""
        kn = self.knowledge
        hits = [m for m in d.mentions if m.kind == "object" and (
            m.name == head.name or kn.is_kind_of(m.name, head.name)
        )]
        if hits:
            score, reason = MENTION_SCORE, f"mentions {kn.display(hits[0].name)}"
            seen = {m.color for m in hits if m.color}
            if head.color and head.color in seen:
                score, reason = score + 0.04, f"{reason} ({head.color})"
            elif head.color and seen:
                score, reason = score - 0.04, f"{reason}, but {'/'.join(sorted(seen))}"
            return score, reason
        generic = [o for o in d.objects if kn.is_kind_of(head.name, o)]
        if generic:
            return GENERIC_MENTION_SCORE, (
                f"mentions {kn.display(generic[0])}, which may be the {kn.display(head.name)}"
            )
        return None

    def _inferred(
        self, head: str, d: Parsed, posterior: dict[str, float], notes: list[str], best: str
    ) -> float:
        kn = self.knowledge
        p = np.fromiter(posterior.values(), dtype=np.float64, count=len(posterior))
        row = kn.typicality_row(head)
        expected = float(p @ row)
        compat = float(p @ np.sqrt(row))
        notes.append(f"{kn.display(head)} in {kn.display(best)} {kn.typicality(head, best):.2f}")
        miss = 1.0
        neighbour, strongest = "", 0.0
        for obj in d.objects:
            strength = kn.near(head, obj)
            miss *= 1.0 - strength
            if strength > strongest:
                neighbour, strongest = obj, strength
        near = 1.0 - miss
        if near > 0:
            notes.append(f"usually near {kn.display(neighbour)} {strongest:.2f}")
        return expected + (1.0 - expected) * NEAR_WEIGHT * near * compat

    # --- verify --------------------------------------------------------------------------

    async def verify(self, request: VerifyRequest, deadline: float) -> Verdict:
        _check_deadline(deadline, "verify")
        if request.goal is not None and request.candidate is not None:
            return verify_observed(self.words, request)
        kn = self.knowledge
        target, d = kn.parse(request.target), kn.parse(request.description)
        if target.head is None:
            return self._verify_words(target, request.description)
        if d.head is None:
            return Verdict(
                False, 0.6, "the description names no known object (images are not used offline)"
            )
        want, seen = target.head, d.head
        want_words, seen_words = kn.display(want.name), kn.display(seen.name)
        if seen.name == want.name:
            confidence, note = 0.75, f"both name {_a(want_words)}"
        elif kn.is_kind_of(seen.name, want.name):
            confidence, note = 0.65, f"{_a(seen_words)} is a kind of {want_words}"
        elif kn.is_kind_of(want.name, seen.name):
            confidence, note = 0.55, f"{_a(seen_words)} may be {_a(want_words)}"
        else:
            return Verdict(
                False, 0.9, f"the description is {_a(seen_words)}, not {_a(want_words)}"
            )
        notes = [note]
        if want.color:
            if seen.color is None:
                confidence -= 0.05
                notes.append(f"colour {want.color} not stated")
            elif seen.color == want.color:
                confidence += 0.15
                notes.append(f"both {want.color}")
            else:
                similar = kn.colors_near(want.color, seen.color)
                return Verdict(
                    False,
                    0.6 if similar else 0.85,
                    f"{note}, but it is {seen.color}, not {want.color}"
                    + (" (similar colours)" if similar else ""),
                )
        for rel in target.related:
            words = kn.display(rel.obj.name)
            if rel.obj.name in d.objects:
                confidence += 0.1
                notes.append(f"{words} present")
            else:
                confidence -= 0.05
                notes.append(f"{words} not mentioned")
        if target.room is not None:
            room_words = kn.display(target.room)
            if target.room in d.rooms:
                confidence += 0.1
                notes.append(f"in the {room_words}")
            elif d.rooms:
                confidence -= 0.1
                notes.append(f"described in {', '.join(kn.display(r) for r in d.rooms)}")
            elif kn.room_posterior(d.objects)[target.room] >= ROOM_NAMED_MIN:
                confidence += 0.05
                notes.append(f"surroundings suggest the {room_words}")
            else:
                confidence -= 0.03
                notes.append(f"{room_words} not evident")
        return Verdict(True, round(max(0.5, min(0.98, confidence)), 3), "; ".join(notes))

    @staticmethod
    def _verify_words(target: Parsed, description: str) -> Verdict:
        """Fallback for a target the knowledge cannot read: all its words in the description."""
        words = set(target.unknown_words)
        if not words:
            return Verdict(False, 0.5, "the target names no known object")
        missing = sorted(words - set(tokens(description)))
        if missing:
            return Verdict(False, 0.55, f"target unknown to the knowledge; missing {missing[0]}")
        return Verdict(True, 0.55, "target unknown to the knowledge; all its words are described")

    # --- parse_goal ----------------------------------------------------------------------

    async def parse_goal(self, request: ParseGoalRequest, deadline: float) -> Goal:
        _check_deadline(deadline, "parse_goal")
        return parse_goal(self.words, request.text, request.category)

    # --- frame_score ---------------------------------------------------------------------

    async def frame_score(self, request: FrameScoreRequest, deadline: float) -> FrameScore:
        _check_deadline(deadline, "frame_score")
        return score_frame(self.knowledge, request)

    # --- embed ---------------------------------------------------------------------------

    async def embed(self, texts: list[str], deadline: float) -> np.ndarray:
        _check_deadline(deadline, "embed")
        return unit_rows(np.stack([self._embed_one(text) for text in texts]))

    @property
    def dim(self) -> int:
        """Embedding dimension: rooms + objects + colours + hashed words."""
        kn = self.knowledge
        return len(kn.rooms) + len(kn.objects) + len(kn.colors) + HASH_DIMS

    def _embed_one(self, text: str) -> np.ndarray:
        p = self.knowledge.parse(text)
        vector = np.zeros(self.dim, dtype=np.float64)
        for name in [*p.rooms, *p.objects, *p.colors]:
            vector += self._concepts[name]
        offset = self.dim - HASH_DIMS
        for word in dict.fromkeys(p.unknown_words):
            digest = hashlib.blake2b(word.encode("utf-8"), digest_size=8).digest()
            value = int.from_bytes(digest, "big")
            sign = 1.0 if value >> 63 else -1.0
            vector[offset + value % HASH_DIMS] += sign * _WORD_WEIGHT
        return vector

    def _concept_vectors(self) -> dict[str, np.ndarray]:
        """Each room, object and colour as its own axis spread through the knowledge."""
        kn = self.knowledge
        axis = {name: i for i, name in enumerate([*kn.rooms, *kn.objects, *kn.colors])}
        dim = len(axis) + HASH_DIMS
        rooms = np.array([axis[r] for r in kn.rooms])
        objects = np.array([axis[o] for o in kn.objects])

        def unit(values: list[float]) -> np.ndarray:
            array = np.asarray(values, dtype=np.float64)
            norm = np.linalg.norm(array)
            return array / norm if norm > 0 else array

        out: dict[str, np.ndarray] = {}
        for obj in kn.objects:
            v = np.zeros(dim)
            v[axis[obj]] = 1.0
            v[rooms] += _ROOM_SPREAD * unit([kn.typicalities(obj).get(r, 0.0) for r in kn.rooms])
            v[objects] += _NEAR_SPREAD * unit([kn.near(obj, o) for o in kn.objects])
            if obj in kn.kind_of:
                v[axis[kn.kind_of[obj]]] += _PARENT_SPREAD
            out[obj] = v
        for room in kn.rooms:
            v = np.zeros(dim)
            v[axis[room]] = 1.0
            column = [kn.typicalities(o).get(room, 0.0) for o in kn.objects]
            v[objects] += _ROOM_SPREAD * unit(column)
            out[room] = v
        for color in kn.colors:
            v = np.zeros(dim)
            v[axis[color]] = _COLOR_WEIGHT
            out[color] = v
        return out
