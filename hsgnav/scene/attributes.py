"""The ``attributes`` of a scene object in the ``hsgnav-scene/1`` format: names and values.

An object may carry ``"attributes": {"material": "wood", "size": "small", "shape":
"square"}``; every key is optional, and the mapping may be absent. The colour is not an
attribute: it is the object's ``color_rgb``, named as seen by :mod:`hsgnav.scene.colors`.

- ``material``: what the visible body is made of (:data:`MATERIALS`).
- ``size``: the object's size class within its category (:data:`SIZES`): ``small``,
  ``medium`` or ``large`` (the generator's rule: :mod:`hsgnav.scene.object_attributes`).
- ``shape``: the outline where a category's instances differ (:data:`SHAPES`): a
  ``round`` stool top, a ``square`` or ``rectangular`` table top, mirror or picture.

These are the format's vocabulary only: a user's own file may use them, and
:func:`parse_attributes` refuses any other name or value.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hsgnav.errors import FormatError

MATERIALS = ("wood", "metal", "glass", "fabric", "leather", "plastic", "ceramic", "stone",
             "marble", "brick", "wicker", "paper")
SIZES = ("small", "medium", "large")
SHAPES = ("round", "square", "rectangular")
ATTRIBUTES: Mapping[str, tuple[str, ...]] = {"material": MATERIALS, "size": SIZES,
                                             "shape": SHAPES}


def parse_attributes(raw: Any, path: str) -> dict[str, str]:
    """The validated mapping of ``raw`` (a JSON object of attribute name -> value), in
    :data:`ATTRIBUTES` order. Raises FormatError naming ``{path}`` when it is not an
    object, ``{path}.{name}`` for an unknown name or a value outside that name's list."""
    if not isinstance(raw, dict):
        raise FormatError(path, f"expected an object, got {type(raw).__name__}")
    for name, value in raw.items():
        if name not in ATTRIBUTES:
            raise FormatError(f"{path}.{name}", "unknown attribute; known: "
                              + "|".join(ATTRIBUTES))
        allowed = ATTRIBUTES[name]
        if not isinstance(value, str) or value not in allowed:
            raise FormatError(f"{path}.{name}",
                              f"must be one of {'|'.join(allowed)}, got {value!r}")
    return {name: raw[name] for name in ATTRIBUTES if name in raw}
