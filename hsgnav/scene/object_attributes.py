"""What the generator records of each object beyond its colour: material, size class, shape.

The values are those of :mod:`hsgnav.scene.attributes`; the rules, per object of
``category`` with full extents ``size`` and catalogue colour ``color`` (a
:class:`~hsgnav.scene.catalogue.NamedColor` name):

- **size** (categories whose volume range in the catalogue spans at least
  :data:`SIZE_SPAN_MIN`, so that small and large look different): with V the product of
  the extents and V_lo, V_hi those of the catalogue's smallest and largest instance,
  r = ln(V / V_lo) / ln(V_hi / V_lo); ``small`` if r < 1/3, ``large`` if r > 2/3,
  ``medium`` otherwise (a table lamp, below the floor lamp's range, is small).
- **shape**, from the geometry the builders make, never drawn (the rendering has to
  agree): tops of tables, and the faces of mirrors and pictures, are ``square`` when the
  longer side is at most :data:`SQUARE_ASPECT_MAX` times the shorter, ``rectangular``
  otherwise; stools, trash cans, laundry baskets and clocks are ``round``.
- **material**, for the categories of :data:`MATERIALS`: a colour name that says it
  (``oak``, ``clear glass``, ``red brick``, ``silver`` …: :data:`MATERIAL_OF_COLOR`)
  decides; otherwise one is drawn from the category's entries that allow the colour (a
  leather sofa is not pink), with the entries' weights. Categories without an entry
  (appliances, screens, plants, beds, whose colour is the duvet's) get none.

Written from the generator's side, by judgement of ordinary homes; nothing in
``services/`` imports this module (a test checks).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hsgnav.scene import catalogue as cat
from hsgnav.scene.model import Vec3

SIZE_SPAN_MIN = 1.6  # V_hi / V_lo a category needs for small and large to mean something
SQUARE_ASPECT_MAX = 1.15

MATERIAL_OF_COLOR: Mapping[str, str] = {
    "light wooden": "wood", "oak": "wood", "dark wooden": "wood",
    "clear glass": "glass", "frosted glass": "glass", "white marble": "marble",
    "black granite": "stone", "grey stone": "stone", "white stone": "stone",
    "red brick": "brick", "silver": "metal", "gold": "metal", "bronze": "metal",
}

_ANY = None  # an entry that allows every colour
_PAINTED = frozenset({"white", "black", "grey"})  # painted wood, lacquered metal
_LEATHER = frozenset({"black", "brown", "beige", "grey", "white", "red", "navy"})
_CERAMIC = frozenset({"white", "cream", "light grey"})

# category -> (material, weight, colours it allows or _ANY): one household's guess at how
# often each is met in ordinary homes, for the colours that do not decide by themselves.
MATERIALS: Mapping[str, tuple[tuple[str, float, frozenset[str] | None], ...]] = {
    "chair": (("fabric", 5, _ANY), ("wood", 4, _PAINTED), ("plastic", 3, _ANY),
              ("leather", 2, _LEATHER)),
    "armchair": (("fabric", 7, _ANY), ("leather", 3, _LEATHER)),
    "sofa": (("fabric", 7, _ANY), ("leather", 3, _LEATHER)),
    "stool": (("wood", 1, _PAINTED), ("metal", 1, _PAINTED)),
    "bench": (("wood", 1, _PAINTED),),
    "dining_table": (("wood", 6, _PAINTED), ("metal", 1, _PAINTED)),
    "coffee_table": (("wood", 5, _PAINTED), ("metal", 1, _PAINTED)),
    "side_table": (("wood", 6, _PAINTED), ("metal", 1, _PAINTED)),
    "desk": (("wood", 6, _PAINTED), ("metal", 1, _PAINTED)),
    "kitchen_island": (("wood", 1, _PAINTED),),
    "counter": (("wood", 1, _PAINTED),),
    "cabinet": (("wood", 8, _PAINTED), ("metal", 1, _PAINTED)),
    "wardrobe": (("wood", 1, _PAINTED),),
    "dresser": (("wood", 1, _PAINTED),),
    "nightstand": (("wood", 1, _PAINTED),),
    "tv_stand": (("wood", 1, _PAINTED),),
    "bookshelf": (("wood", 1, _PAINTED),),
    "shoe_rack": (("wood", 1, _PAINTED), ("metal", 1, _PAINTED)),
    "coat_rack": (("wood", 1, _PAINTED), ("metal", 1, _PAINTED)),
    "laundry_basket": (("plastic", 6, _ANY), ("fabric", 2, _ANY),
                       ("wicker", 2, frozenset({"white", "black"}))),
    "trash_can": (("plastic", 7, _ANY), ("metal", 3, _PAINTED)),
    "sink": (("ceramic", 1, _CERAMIC), ("wood", 1, _PAINTED)),
    "toilet": (("ceramic", 1, _ANY),),
    "bathtub": (("ceramic", 1, _ANY),),
    "mirror": (("wood", 1, _PAINTED), ("metal", 1, _PAINTED)),
    "shower": (),  # glass panels: the colour says it
    "fireplace": (),  # brick or stone: the colour says it
    "piano": (("wood", 1, _ANY),),
    "lamp": (("fabric", 6, _ANY), ("paper", 3, frozenset({"white", "beige"})),
             ("glass", 1, frozenset({"white"}))),
    "clock": (("metal", 1, _PAINTED), ("wood", 1, _PAINTED), ("plastic", 1, _PAINTED)),
}

_TOPS = ("dining_table", "coffee_table", "side_table", "desk", "kitchen_island")
_FACES = ("mirror", "picture")
_ROUND = ("stool", "trash_can", "laundry_basket", "clock")


def size_class(category: str, size: Vec3) -> str | None:
    """``small``/``medium``/``large`` by r = ln(V / V_lo) / ln(V_hi / V_lo) (module
    docstring), or None for a category whose V_hi / V_lo < SIZE_SPAN_MIN."""
    lo, hi = cat.CATEGORIES[category].size_m
    v_lo, v_hi = math.prod(lo), math.prod(hi)
    if v_hi / v_lo < SIZE_SPAN_MIN:
        return None
    r = math.log(math.prod(size) / v_lo) / math.log(v_hi / v_lo)
    return "small" if r < 1 / 3 else "large" if r > 2 / 3 else "medium"


def shape_of(category: str, size: Vec3) -> str | None:
    """``round``, ``square`` or ``rectangular`` from the built geometry (module
    docstring), None for a category whose instances do not differ in outline."""
    if category in _ROUND:
        return "round"
    if category in _TOPS:
        a, b = size[0], size[1]
    elif category in _FACES:
        a, b = size[0], size[2]
    else:
        return None
    return "square" if max(a, b) <= SQUARE_ASPECT_MAX * min(a, b) else "rectangular"


def draw_material(category: str, color: str, rng: np.random.Generator) -> str | None:
    """None for a category without MATERIALS (a silver fridge has no material said);
    MATERIAL_OF_COLOR[color] when the colour says it; else one of the category's
    MATERIALS entries allowing ``color``, drawn with probability weight / (sum of the
    allowed weights) from one uniform ``rng.random()`` (no draw when one entry is left);
    None when no entry allows it."""
    if category not in MATERIALS:
        return None
    if color in MATERIAL_OF_COLOR:
        return MATERIAL_OF_COLOR[color]
    options = [(m, w) for m, w, allowed in MATERIALS.get(category, ())
               if allowed is None or color in allowed]
    if len(options) <= 1:
        return options[0][0] if options else None
    u = float(rng.random()) * sum(w for _, w in options)
    for material, weight in options:
        u -= weight
        if u < 0:
            return material
    return options[-1][0]


def object_attributes(category: str, size: Vec3, color: str, rng: np.random.Generator
                      ) -> dict[str, str]:
    """The ``attributes`` of one generated object: material (drawn from ``rng``), size
    class and shape, each left out where its rule gives None."""
    found = {"material": draw_material(category, color, rng),
             "size": size_class(category, size), "shape": shape_of(category, size)}
    return {k: v for k, v in found.items() if v is not None}
