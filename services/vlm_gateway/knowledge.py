"""Commonsense knowledge of homes, and a small deterministic parser over it.

The knowledge lives in ``knowledge/commonsense.json`` (format ``hsgnav-commonsense/1``),
written by hand from general commonsense knowledge of homes. It holds

- ``rooms``, ``objects``, ``colors`` and ``relations``: canonical snake_case names, each with
  synonym phrases (the canonical name with spaces for underscores is always one of them);
  an object may name a more generic object it is a ``kind_of`` (``armchair`` → ``chair``);
- ``object_room``: how typical each object is of each room type, in [0, 1]; rooms left out
  get ``typicality_floor``;
- ``object_object``: symmetric "usually found near" strengths in [0, 1];
- ``room_room`` (optional): symmetric strengths in [0, 1] of how usually a door or an
  opening joins two room types (a bathroom off a bedroom, a pantry off a kitchen); pairs
  left out get :data:`ADJACENCY_FLOOR`;
- ``attributes`` and ``object_size`` (optional): the words of an instance's size, material
  and shape and the typical extent of objects, read and checked by :mod:`.goal_words`
  (:attr:`Knowledge.extra` keeps every section this class does not read).

:class:`Knowledge` validates the file (a bad value raises ``ValueError`` naming the field,
such as ``object_room.toilet.bathroom: 1.7 not in [0, 1]``) and offers

- :meth:`Knowledge.parse`: lower-case, split on anything that is not a letter or a digit
  (so the mapper's ``tv_monitor`` reads as "tv monitor"), fold simple plurals onto known
  words (-s, -es, -ies, -ves), then match synonym phrases longest first, so that "coffee
  table" is a ``coffee_table`` and never a ``table``, and "tv stand" never a ``tv_monitor``.
  Besides counts of what is mentioned it reads a target text ("the blue armchair next to
  the bookshelf in the living room") as a head object with its colour, related objects
  after a relation phrase, and a room;
- :meth:`Knowledge.room_posterior`: naive Bayes over room types from mentioned objects
  (uniform prior, typicalities as likelihoods with the floor for unlisted rooms), with
  explicitly named rooms taking most of the mass;
- :meth:`Knowledge.next_room_posterior`: the type of a room reached through a door of a
  room with a given posterior, N(t') = Σ_t P(t) · a(t, t') / Σ_u a(t, u) with a the
  ``room_room`` strengths.

Everything is deterministic: no randomness, no ``hash()``, dict order from the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

FORMAT = "hsgnav-commonsense/1"
DEFAULT_PATH = Path(__file__).with_name("knowledge") / "commonsense.json"

# Share of a room posterior given to rooms a text names outright; the rest follows objects.
NAMED_ROOM_WEIGHT = 0.85
ADJACENCY_FLOOR = 0.05       # room_room strength of a pair the file does not list

KINDS = ("room", "object", "color", "relation")
_SECTIONS = {"room": "rooms", "object": "objects", "color": "colors", "relation": "relations"}
_READ_HERE = frozenset({"format", "version", "source", "typicality_floor", "object_room",
                        "object_object", "room_room", *_SECTIONS.values()})
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_TOKEN = re.compile(r"[a-z0-9]+")
_NUMBER_WORDS = {
    "a": 1, "an": 1, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6,
    "seven": 7, "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12,
}
# Words that carry no concept: left out of ``Parsed.unknown_words``; never bridge a colour.
STOPWORDS = frozenset(
    "a an the and or of is are was were be there this that these those it its to at for "
    "from some any no not which who where what as than very also room area zone region "
    "space part".split()
)
# (suffix, replacement) tried in order to fold a plural onto a word the knowledge knows.
_PLURALS = (("ies", "y"), ("ves", "f"), ("ves", "fe"), ("es", ""), ("s", ""))


def tokens(text: str) -> list[str]:
    """Lower-case word tokens; apostrophes dropped ("kid's" → "kids"), "_" and "-" split."""
    return _TOKEN.findall(text.lower().replace("'", "").replace("\u2019", ""))


@lru_cache(maxsize=8192)
def display(name: str) -> str:
    """How a canonical name (or any label) reads in text: "tv_monitor" → "tv monitor"."""
    return " ".join(tokens(name))


def _number(token: str) -> int | None:
    if token.isdigit():
        return int(token) if 0 < int(token) < 1000 else None
    return _NUMBER_WORDS.get(token)


class Mention(NamedTuple):
    """One recognised phrase: tokens ``[start, end)`` of the text."""

    kind: str                 # "room", "object", "color" or "relation"
    name: str                 # canonical name
    start: int
    end: int
    count: int = 1            # objects: the quantity stated ("2 chairs"; bare "chairs" → 2)
    color: str | None = None  # objects: the colour word right before it ("white toilet")


class ObjectRef(NamedTuple):
    name: str
    color: str | None = None


class Related(NamedTuple):
    relation: str             # canonical relation ("near", "on", ...)
    obj: ObjectRef


@dataclass(frozen=True)
class Parsed:
    """What :meth:`Knowledge.parse` found; mappings keep the order of first mention."""

    text: str
    mentions: tuple[Mention, ...]
    objects: Mapping[str, int]       # object -> total count
    rooms: Mapping[str, int]         # room -> number of mentions
    colors: Mapping[str, int]        # colour -> number of mentions
    head: ObjectRef | None           # the first object mentioned, with its colour
    related: tuple[Related, ...]     # objects after a relation phrase that follows the head
    room: str | None                 # the room after "in (the)", else the first room named
    unknown_words: tuple[str, ...]   # content words the knowledge does not know

    @property
    def empty(self) -> bool:
        """True when neither an object nor a room was recognised."""
        return not self.objects and not self.rooms


class Knowledge:
    """The validated commonsense file; read-only once built. Use :meth:`load`."""

    __slots__ = (
        "path", "digest", "version", "source", "floor", "rooms", "objects", "colors", "relations",
        "kind_of", "_typ", "_near", "_color_near", "_lexicon", "_vocab", "_fold_vocab",
        "_lengths", "_typ_rows", "_object_index", "_log_typ", "_mean_typ", "_parse_cached",
        "_next_room", "extra",
    )

    def __init__(self, data: Mapping[str, Any], path: str = "<dict>") -> None:
        if not isinstance(data, Mapping):
            raise ValueError("knowledge: the top level must be an object")
        if data.get("format") != FORMAT:
            raise ValueError(f"format: expected {FORMAT!r}, got {data.get('format')!r}")
        # Content digest: part of the cache key, so an edited file never reuses old answers.
        self.digest = hashlib.sha256(
            json.dumps(data, sort_keys=True, ensure_ascii=False).encode()).hexdigest()[:16]
        version = data.get("version")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise ValueError(f"version: expected a positive integer, got {version!r}")
        source = data.get("source")
        if not isinstance(source, str) or not source.strip():
            raise ValueError("source: a non-empty line saying where the knowledge comes from")
        floor = data.get("typicality_floor")
        if not _is_number(floor) or not 0 < floor < 1:
            raise ValueError(f"typicality_floor: {floor!r} not in (0, 1)")
        self.path = path
        self.version = version
        self.source = source
        self.floor = float(floor)

        names: dict[str, tuple[str, ...]] = {}
        for kind in KINDS:
            section = _SECTIONS[kind]
            entries = data.get(section)
            if not isinstance(entries, Mapping) or not entries:
                raise ValueError(f"{section}: expected a non-empty object")
            for name in entries:
                if not isinstance(name, str) or not _NAME.match(name):
                    raise ValueError(f"{section}.{name}: not a snake_case name")
            names[kind] = tuple(entries)
        self.rooms = names["room"]
        self.objects = names["object"]
        self.colors = names["color"]
        self.relations = names["relation"]

        self._lexicon: dict[tuple[str, ...], tuple[str, str]] = {}
        for kind in KINDS:
            section = _SECTIONS[kind]
            for name, entry in data[section].items():
                self._add_phrases(kind, section, name, entry)
        lengths: dict[str, set[int]] = {}
        for key in self._lexicon:
            lengths.setdefault(key[0], set()).add(len(key))
        # first word -> phrase lengths starting with it, longest first
        self._lengths = {w: tuple(sorted(ns, reverse=True)) for w, ns in lengths.items()}
        self._vocab = frozenset(t for key in self._lexicon for t in key)
        self._fold_vocab = frozenset(
            t for key, (kind, _) in self._lexicon.items() if kind != "relation" for t in key
        )

        kind_of: dict[str, str] = {}
        for name, entry in data["objects"].items():
            parent = entry.get("kind_of")
            if parent is None:
                continue
            if parent not in data["objects"] or parent == name:
                raise ValueError(f"objects.{name}.kind_of: {parent!r} is not another object")
            kind_of[name] = parent
        for name in kind_of:
            seen = {name}
            node = name
            while node in kind_of:
                node = kind_of[node]
                if node in seen:
                    raise ValueError(f"objects.{name}.kind_of: cycle through {node}")
                seen.add(node)
        self.kind_of: Mapping[str, str] = MappingProxyType(kind_of)

        color_near: dict[str, frozenset[str]] = {}
        for name, entry in data["colors"].items():
            near = entry.get("near", [])
            if not isinstance(near, list) or any(c not in data["colors"] for c in near):
                raise ValueError(f"colors.{name}.near: expected a list of colour names")
            color_near[name] = frozenset(near)
        self._color_near = color_near

        self._typ = self._read_object_room(data.get("object_room"))
        self._near = self._read_object_object(data.get("object_object"))
        adjacency = self._read_room_room(data.get("room_room", {}))
        self._next_room = adjacency / adjacency.sum(axis=1, keepdims=True)
        self._next_room.setflags(write=False)
        self._typ_rows: dict[str, np.ndarray] = {}
        for obj in self.objects:
            row = np.array([self.typicality(obj, room) for room in self.rooms])
            row.setflags(write=False)
            self._typ_rows[obj] = row
        self._object_index = {obj: i for i, obj in enumerate(self.objects)}
        self._log_typ = np.log(np.stack([self._typ_rows[obj] for obj in self.objects]))
        self._mean_typ = {obj: float(row.mean()) for obj, row in self._typ_rows.items()}
        self._parse_cached = lru_cache(maxsize=16384)(self._parse)
        # the sections read elsewhere (:mod:`.goal_words`), as they are in the file
        self.extra: Mapping[str, Any] = MappingProxyType(
            {k: v for k, v in data.items() if k not in _READ_HERE})

    # --- loading and validation ----------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path | None = None) -> Knowledge:
        """The knowledge file at ``path``; the packaged default (loaded once) when None."""
        if path is None:
            return _default_knowledge()
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc})") from exc
        return cls(data, str(path))

    def _add_phrases(self, kind: str, section: str, name: str, entry: Any) -> None:
        field = f"{section}.{name}"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{field}: expected an object with 'synonyms'")
        synonyms = entry.get("synonyms")
        if not isinstance(synonyms, list) or not all(isinstance(s, str) for s in synonyms):
            raise ValueError(f"{field}.synonyms: expected a list of strings")
        for phrase in [name.replace("_", " "), *synonyms]:
            key = tuple(tokens(phrase))
            if not key:
                raise ValueError(f"{field}.synonyms: {phrase!r} has no words")
            owner = self._lexicon.get(key)
            if owner is not None and owner != (kind, name):
                raise ValueError(
                    f"{field}.synonyms: {phrase!r} already names "
                    f"{_SECTIONS[owner[0]]}.{owner[1]}"
                )
            self._lexicon[key] = (kind, name)

    def _read_object_room(self, table: Any) -> dict[str, dict[str, float]]:
        if not isinstance(table, Mapping):
            raise ValueError("object_room: expected an object")
        rooms = set(self.rooms)
        out: dict[str, dict[str, float]] = {}
        for obj, row in table.items():
            if obj not in self.objects:
                raise ValueError(f"object_room.{obj}: unknown object")
            if not isinstance(row, Mapping):
                raise ValueError(f"object_room.{obj}: expected an object of room: typicality")
            for room, value in row.items():
                if room not in rooms:
                    raise ValueError(f"object_room.{obj}.{room}: unknown room")
                _check_unit(f"object_room.{obj}.{room}", value)
            out[obj] = {room: float(value) for room, value in row.items()}
        for obj in self.objects:
            if obj not in out:
                raise ValueError(f"object_room.{obj}: missing (every object needs typicalities)")
        return out

    def _read_object_object(self, table: Any) -> dict[str, dict[str, float]]:
        return _read_symmetric("object_object", "object", self.objects, table)

    def _read_room_room(self, table: Any) -> np.ndarray:
        """The symmetric ``room_room`` strengths as a matrix in ``rooms`` order."""
        pairs = _read_symmetric("room_room", "room", self.rooms, table)
        index = {room: i for i, room in enumerate(self.rooms)}
        out = np.full((len(self.rooms), len(self.rooms)), ADJACENCY_FLOOR)
        for a, row in pairs.items():
            for b, value in row.items():
                out[index[a], index[b]] = value
        return out

    # --- lookups -------------------------------------------------------------------------

    def typicality(self, obj: str, room: str) -> float:
        """How typical ``obj`` is of ``room``; the floor where the file lists nothing."""
        return self._typ.get(obj, {}).get(room, self.floor)

    def typicalities(self, obj: str) -> Mapping[str, float]:
        """The rooms the file lists for ``obj``, with their typicalities."""
        return MappingProxyType(self._typ.get(obj, {}))

    def typicality_row(self, obj: str) -> np.ndarray:
        """Typicalities of a known object in every room type, in ``rooms`` order (read-only)."""
        return self._typ_rows[obj]

    def mean_typicality(self, obj: str) -> float:
        """Average typicality of ``obj`` over all room types (floor included)."""
        return self._mean_typ.get(obj, self.floor)

    def near(self, a: str, b: str) -> float:
        """Symmetric "usually found near" strength; 0 for pairs the file does not list."""
        return self._near.get(a, {}).get(b, 0.0)

    def neighbours(self, obj: str) -> Mapping[str, float]:
        return MappingProxyType(self._near.get(obj, {}))

    def is_kind_of(self, obj: str, ancestor: str) -> bool:
        """True when ``obj`` is a (possibly indirect) ``kind_of`` ``ancestor``."""
        while obj in self.kind_of:
            obj = self.kind_of[obj]
            if obj == ancestor:
                return True
        return False

    def colors_near(self, a: str, b: str) -> bool:
        """True when the file lists the two colours as easily confused neighbours."""
        return b in self._color_near.get(a, frozenset()) or a in self._color_near.get(
            b, frozenset()
        )

    display = staticmethod(display)  # the module function, for callers holding a Knowledge

    def canonical_object(self, label: str) -> str | None:
        """The object a whole label names ("tv_monitor", "couch" → "sofa"), or None.

        Only a label that is one object phrase counts: "shower_caddy" is not a shower.
        """
        mentions = self.parse(label).mentions
        if len(mentions) == 1 and mentions[0].kind == "object":
            m = mentions[0]
            if m.start == 0 and m.end == len(tokens(label)):
                return m.name
        return None

    def canonical_color(self, name: str) -> str | None:
        """The colour a word names ("grey" → "gray"), or None."""
        colors = self.parse(name).colors
        return next(iter(colors), None)

    # --- parsing -------------------------------------------------------------------------

    def parse(self, text: str) -> Parsed:
        """Recognise rooms, objects, colours and relations in ``text`` (cached)."""
        return self._parse_cached(text)

    def _fold(self, word: str) -> str:
        if word in self._vocab:
            return word
        for suffix, replacement in _PLURALS:
            if word.endswith(suffix):
                candidate = word[: -len(suffix)] + replacement
                if len(candidate) >= 2 and candidate in self._fold_vocab:
                    return candidate
        return word

    def _parse(self, text: str) -> Parsed:
        raw = tokens(text)
        words = [self._fold(t) for t in raw]
        found: list[tuple[str, str, int, int]] = []
        unknown: list[str] = []
        i = 0
        while i < len(words):
            for length in self._lengths.get(words[i], ()):
                if i + length > len(words):
                    continue
                concept = self._lexicon.get(tuple(words[i : i + length]))
                if concept is not None:
                    found.append((*concept, i, i + length))
                    i += length
                    break
            else:
                if words[i] not in STOPWORDS and _number(words[i]) is None:
                    unknown.append(words[i])
                i += 1

        mentions: list[Mention] = []
        for k, (kind, name, start, end) in enumerate(found):
            if kind != "object":
                mentions.append(Mention(kind, name, start, end))
                continue
            color = None
            first = start
            if k > 0 and found[k - 1][0] == "color":
                _, prev_name, prev_start, prev_end = found[k - 1]
                gap = words[prev_end:start]
                if len(gap) <= 1 and all(w not in STOPWORDS and _number(w) is None for w in gap):
                    color, first = prev_name, prev_start
            quantity = _number(words[first - 1]) if first > 0 else None
            if quantity is None:
                quantity = 2 if raw[end - 1] != words[end - 1] else 1
            mentions.append(Mention(kind, name, start, end, quantity, color))

        objects: dict[str, int] = {}
        rooms: dict[str, int] = {}
        colors: dict[str, int] = {}
        for m in mentions:
            if m.kind == "object":
                objects[m.name] = objects.get(m.name, 0) + m.count
            elif m.kind == "room":
                rooms[m.name] = rooms.get(m.name, 0) + 1
            elif m.kind == "color":
                colors[m.name] = colors.get(m.name, 0) + 1

        head: ObjectRef | None = None
        related: list[Related] = []
        relation: str | None = None
        for m in mentions:
            if m.kind == "relation":
                relation = m.name
            elif m.kind == "object":
                if head is None:
                    head = ObjectRef(m.name, m.color)
                    relation = None
                elif relation is not None:
                    related.append(Related(relation, ObjectRef(m.name, m.color)))
        after_in = [
            m.name
            for prev, m in zip(mentions, mentions[1:], strict=False)
            if m.kind == "room" and prev.kind == "relation" and prev.name == "inside"
        ]
        room = after_in[0] if after_in else next(iter(rooms), None)

        return Parsed(
            text=text,
            mentions=tuple(mentions),
            objects=MappingProxyType(objects),
            rooms=MappingProxyType(rooms),
            colors=MappingProxyType(colors),
            head=head,
            related=tuple(related),
            room=room,
            unknown_words=tuple(unknown),
        )

    # --- inference -----------------------------------------------------------------------

    def room_posterior(
        self, objects: Iterable[str], rooms: Iterable[str] | Mapping[str, int] = ()
    ) -> dict[str, float]:
        """P(room type | mentioned objects, named rooms), summing to 1 over all room types.

        Naive Bayes with a uniform prior: each distinct known object multiplies a room's
        weight by its typicality there (the floor where the file lists nothing); counts do
        not matter, so "4 chairs" weigh as one chair. Named ``rooms`` (a mapping gives mention
        counts) take :data:`NAMED_ROOM_WEIGHT` of the mass, shared by mentions, and the
        object posterior the rest. With neither, the posterior is uniform.
        """
        index = self._object_index
        known = list({index[obj]: None for obj in objects if obj in index})
        if known:
            logs = self._log_typ[known].sum(axis=0)
            weights = np.exp(logs - logs.max())
            probs = (weights / weights.sum()).tolist()
        else:
            probs = [1.0 / len(self.rooms)] * len(self.rooms)
        posterior = dict(zip(self.rooms, probs, strict=True))
        named = dict(rooms) if isinstance(rooms, Mapping) else _count(rooms)
        named = {r: n for r, n in named.items() if r in posterior and n > 0}
        if named:
            mentions = sum(named.values())
            posterior = {
                room: NAMED_ROOM_WEIGHT * named.get(room, 0) / mentions
                + (1 - NAMED_ROOM_WEIGHT) * p
                for room, p in posterior.items()
            }
        return posterior

    def next_room_posterior(self, posterior: Mapping[str, float]) -> dict[str, float]:
        """P(type of a room next to it) for a room whose type has ``posterior`` (a
        distribution over ``rooms``, as :meth:`room_posterior` gives): module docstring."""
        p = np.array([posterior.get(room, 0.0) for room in self.rooms])
        return dict(zip(self.rooms, (p @ self._next_room).tolist(), strict=True))


def _read_symmetric(section: str, kind: str, names: Iterable[str], table: Any
                    ) -> dict[str, dict[str, float]]:
    """A symmetric table of strengths in [0, 1] between ``names`` (each pair listed once,
    from either side), both directions filled in; ValueError naming the field."""
    if not isinstance(table, Mapping):
        raise ValueError(f"{section}: expected an object")
    out: dict[str, dict[str, float]] = {name: {} for name in names}
    for a, row in table.items():
        if a not in out:
            raise ValueError(f"{section}.{a}: unknown {kind}")
        if not isinstance(row, Mapping):
            raise ValueError(f"{section}.{a}: expected an object of {kind}: strength")
        for b, value in row.items():
            field = f"{section}.{a}.{b}"
            if b not in out:
                raise ValueError(f"{field}: unknown {kind}")
            if b == a:
                raise ValueError(f"{field}: a{'n' if kind[0] in 'aeiou' else ''} {kind} "
                                 "paired with itself")
            if a in out[b]:
                raise ValueError(f"{field}: duplicates {section}.{b}.{a}")
            _check_unit(field, value)
            out[a][b] = out[b][a] = float(value)
    return out


def _count(items: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in items:
        out[item] = out.get(item, 0) + 1
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(
        value
    )


def _check_unit(field: str, value: Any) -> None:
    if not _is_number(value) or not 0 <= value <= 1:
        raise ValueError(f"{field}: {value!r} not in [0, 1]")


@lru_cache(maxsize=1)
def _default_knowledge() -> Knowledge:
    return Knowledge.load(DEFAULT_PATH)
