"""The words of an instance's size, material and shape, and the usual extent of objects.

Both live in the commonsense file (``knowledge/commonsense.json``, read by
:class:`~services.vlm_gateway.knowledge.Knowledge`, which keeps them in ``extra``), written
by hand from how people describe furniture in homes:

- ``attributes``: for each of ``size``, ``material`` and ``shape`` (the goal attributes
  besides ``color``, whose words are the knowledge's colours) canonical snake_case values,
  each with synonym phrases; the value with spaces for underscores is always one of them
  ("wooden", "oak" → ``wood``; "little", "tiny" → ``small``; "circular" → ``round``);
- ``object_size``: the typical extent of an object as ``[long side, short side, height]``
  in metres (long ≥ short > 0, height > 0), for objects whose size varies little between
  homes; objects left out have no typical size (a size clause about them is unobservable).

:class:`GoalWords` checks both (a bad value raises ``ValueError`` naming the field, such as
``object_size.sofa: expected [long, short, height] in metres``). A one-word attribute phrase
must not be a word the knowledge already reads (an object, room, colour or relation):
"iron" is a clothes iron, so metal is "wrought iron". Longer phrases may contain such words.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Any

from services.vlm_gateway.knowledge import Knowledge, tokens

ATTRIBUTE_KINDS = ("size", "material", "shape")    # "color" comes from the knowledge
FLAT_HEIGHT_M = 0.05        # an object whose typical height is at most this is flat (a rug)


@dataclass(frozen=True)
class AttributeWord:
    """One attribute phrase found in a text: tokens ``[start, end)``."""

    attribute: str            # "size", "material" or "shape"
    value: str                # canonical value ("small", "wood", "round")
    start: int
    end: int


class GoalWords:
    """The attribute vocabulary and typical sizes of one :class:`Knowledge`."""

    __slots__ = ("knowledge", "values", "_phrases", "_lengths", "_sizes")

    def __init__(self, knowledge: Knowledge) -> None:
        self.knowledge = knowledge
        extra = knowledge.extra
        self._phrases: dict[tuple[str, ...], tuple[str, str]] = {}
        values: dict[str, tuple[str, ...]] = {kind: () for kind in ATTRIBUTE_KINDS}
        table = extra.get("attributes", {})
        if not isinstance(table, Mapping):
            raise ValueError("attributes: expected an object of size/material/shape")
        for kind, entries in table.items():
            if kind not in ATTRIBUTE_KINDS:
                raise ValueError(f"attributes.{kind}: unknown attribute (known: "
                                 f"{', '.join(ATTRIBUTE_KINDS)})")
            if not isinstance(entries, Mapping):
                raise ValueError(f"attributes.{kind}: expected an object of values")
            for value, entry in entries.items():
                self._add(kind, value, entry)
            values[kind] = tuple(entries)
        self.values: Mapping[str, tuple[str, ...]] = MappingProxyType(values)
        lengths: dict[str, set[int]] = {}
        for key in self._phrases:
            lengths.setdefault(key[0], set()).add(len(key))
        self._lengths = {w: tuple(sorted(n, reverse=True)) for w, n in lengths.items()}
        self._sizes = self._read_sizes(extra.get("object_size", {}))

    def _add(self, kind: str, value: Any, entry: Any) -> None:
        field = f"attributes.{kind}.{value}"
        if not isinstance(value, str) or value != "_".join(tokens(value)) or not value:
            raise ValueError(f"{field}: not a snake_case name")
        synonyms = entry.get("synonyms") if isinstance(entry, Mapping) else None
        if not isinstance(synonyms, list) or not all(isinstance(s, str) for s in synonyms):
            raise ValueError(f"{field}.synonyms: expected a list of strings")
        kn = self.knowledge
        for phrase in [value.replace("_", " "), *synonyms]:
            key = tuple(tokens(phrase))
            if not key:
                raise ValueError(f"{field}.synonyms: {phrase!r} has no words")
            owner = self._phrases.get(key)
            if owner is not None and owner != (kind, value):
                raise ValueError(f"{field}.synonyms: {phrase!r} already names "
                                 f"attributes.{owner[0]}.{owner[1]}")
            if len(key) == 1 and kn.parse(phrase).mentions:
                m = kn.parse(phrase).mentions[0]
                raise ValueError(f"{field}.synonyms: {phrase!r} is the knowledge's "
                                 f"{m.kind} {m.name}")
            self._phrases[key] = (kind, value)

    def _read_sizes(self, table: Any) -> dict[str, tuple[float, float, float]]:
        if not isinstance(table, Mapping):
            raise ValueError("object_size: expected an object of object: [long, short, height]")
        known = set(self.knowledge.objects)
        out: dict[str, tuple[float, float, float]] = {}
        for obj, extent in table.items():
            if obj not in known:
                raise ValueError(f"object_size.{obj}: unknown object")
            ok = (isinstance(extent, list) and len(extent) == 3
                  and all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0
                          for v in extent))
            if not ok or extent[0] < extent[1] or extent[0] > 20 or extent[2] > 5:
                raise ValueError(f"object_size.{obj}: expected [long, short, height] in "
                                 f"metres (long >= short > 0), got {extent!r}")
            out[obj] = (float(extent[0]), float(extent[1]), float(extent[2]))
        return out

    # --- lookups -------------------------------------------------------------------------

    def find(self, words: list[str], start: int) -> AttributeWord | None:
        """The longest attribute phrase starting at token ``start`` of ``words``."""
        for length in self._lengths.get(words[start], ()):
            key = tuple(words[start:start + length])
            if len(key) == length and key in self._phrases:
                kind, value = self._phrases[key]
                return AttributeWord(kind, value, start, start + length)
        return None

    def canonical(self, attribute: str, text: str) -> str | None:
        """The canonical value a whole phrase names for ``attribute`` ("Wooden" → "wood"),
        colours through the knowledge ("grey" → "gray"); None when unknown."""
        if attribute == "color":
            return self.knowledge.canonical_color(text)
        owner = self._phrases.get(tuple(tokens(text)))
        return owner[1] if owner is not None and owner[0] == attribute else None

    def typical_size(self, obj: str) -> tuple[float, float, float] | None:
        """``(long side, short side, height)`` in m of a known object, None if not listed."""
        return self._sizes.get(obj)

    def is_flat(self, obj: str) -> bool | None:
        """True for an object lying flat (typical height ≤ :data:`FLAT_HEIGHT_M`: a rug, a
        mat), False for one standing up, None when its typical size is not listed."""
        size = self._sizes.get(obj)
        return None if size is None else size[2] <= FLAT_HEIGHT_M


@lru_cache(maxsize=1)
def default_words() -> GoalWords:
    """The words of the packaged knowledge (built once)."""
    return GoalWords(Knowledge.load())
