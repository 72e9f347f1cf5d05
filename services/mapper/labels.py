"""The realistic detector's text prompt (an open vocabulary) and the label normalisation.

An open-vocabulary segmenter (YOLOE, Grounding-DINO) is prompted with a list of phrases
and answers with one of them. A pipeline prompts with more than the classes it acts on,
synonyms included (a couch is a sofa), and maps each phrase to its own class name; that
map is perception knowledge the mapper owns here, written without reference to any house
generator. Rules:

- a phrase in :data:`SYNONYMS` becomes its class name ("couch" -> ``sofa``,
  "television" -> ``tv_monitor``), so the agent finds a sofa as ``sofa`` whichever
  phrase the detector answered with;
- any other phrase becomes its own snake_case class name ("ottoman" -> ``ottoman``,
  "potted tree" is a plant but "radiator" stays ``radiator``): things the houses may not
  hold flow into the map as objects that simply never match an ObjectNav goal.

Generic phrases are kept apart on purpose: "table" is ``table``, not ``dining_table``,
as a real pipeline cannot tell which table its detector meant.
"""

from __future__ import annotations

# The class names the mapper acts on (the ObjectNav categories and what rooms hold).
CLASSES: tuple[str, ...] = (
    "chair", "armchair", "sofa", "stool", "bench", "bed", "dining_table", "coffee_table",
    "side_table", "desk", "kitchen_island", "counter", "cabinet", "wardrobe", "dresser",
    "nightstand", "tv_stand", "bookshelf", "shoe_rack", "coat_rack", "refrigerator", "oven",
    "microwave", "dishwasher", "washing_machine", "dryer", "laundry_basket", "trash_can",
    "sink", "toilet", "bathtub", "shower", "towel_rack", "mirror", "tv_monitor", "piano",
    "fireplace", "lamp", "plant", "clock", "picture",
)

# Prompt phrase -> class name, for the phrases that are not their class's own name.
SYNONYMS: dict[str, str] = {
    "couch": "sofa", "settee": "sofa",
    "easy chair": "armchair", "dining chair": "chair", "office chair": "chair",
    "bar stool": "stool",
    "dining table": "dining_table", "coffee table": "coffee_table",
    "side table": "side_table", "end table": "side_table",
    "writing desk": "desk", "kitchen island": "kitchen_island",
    "kitchen counter": "counter", "countertop": "counter",
    "closet": "wardrobe", "armoire": "wardrobe",
    "chest of drawers": "dresser",
    "night stand": "nightstand", "bedside table": "nightstand",
    "tv stand": "tv_stand", "media console": "tv_stand",
    "bookcase": "bookshelf", "shoe rack": "shoe_rack", "coat rack": "coat_rack",
    "coat stand": "coat_rack",
    "fridge": "refrigerator", "stove": "oven", "cooker": "oven",
    "washing machine": "washing_machine", "washer": "washing_machine",
    "tumble dryer": "dryer", "clothes dryer": "dryer",
    "laundry basket": "laundry_basket", "hamper": "laundry_basket",
    "trash can": "trash_can", "garbage can": "trash_can", "wastebasket": "trash_can",
    "washbasin": "sink", "bath tub": "bathtub", "bath": "bathtub",
    "shower stall": "shower", "towel rack": "towel_rack", "towel rail": "towel_rack",
    "television": "tv_monitor", "tv": "tv_monitor", "monitor": "tv_monitor",
    "floor lamp": "lamp", "table lamp": "lamp",
    "houseplant": "plant", "potted plant": "plant", "potted tree": "plant",
    "painting": "picture", "poster": "picture", "picture frame": "picture",
    "wall clock": "clock",
}

# Phrases naming things no class stands for: furniture of other houses and household
# objects. They are what false positives and some confusions answer with.
EXTRA_PHRASES: tuple[str, ...] = (
    "ottoman", "footstool", "bean bag", "radiator", "bidet", "vase", "box", "storage box",
    "suitcase", "bucket", "sideboard", "console table", "table", "shelf", "window", "door",
    "curtain", "rug", "pillow", "bag", "fan", "speaker", "laptop", "air conditioner",
    "vanity", "chest", "aquarium", "umbrella",
)


def prompt_vocabulary() -> tuple[str, ...]:
    """The detector's full prompt: every class's own name (spaces for underscores), the
    synonyms and the extra phrases; sorted, no duplicates."""
    own = {c.replace("_", " ") for c in CLASSES}
    return tuple(sorted(own | set(SYNONYMS) | set(EXTRA_PHRASES)))


PROMPT_VOCABULARY: tuple[str, ...] = prompt_vocabulary()


def class_name(phrase: str) -> str:
    """The mapper's class name of a prompt phrase (see the module doc)."""
    p = " ".join(phrase.lower().split())
    return SYNONYMS.get(p) or p.replace(" ", "_")


def phrases_of(name: str) -> tuple[str, ...]:
    """The prompt phrases that normalise to class ``name`` (its own name first)."""
    own = name.replace("_", " ")
    return (own,) + tuple(sorted(p for p, c in SYNONYMS.items() if c == name and p != own))
