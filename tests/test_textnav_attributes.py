"""Object attributes (issue 25, point 1): the format's field, the generator's draws, the
colour names, and every existing field of the generated houses and ObjectNav episodes
unchanged by them."""

from __future__ import annotations

import copy
import hashlib
import json
import math

import numpy as np
import pytest

from hsgnav import bench
from hsgnav.episodes.generate import generate_episodes
from hsgnav.episodes.model import episodes_to_dict
from hsgnav.errors import FormatError
from hsgnav.scene import catalogue as cat
from hsgnav.scene import styles
from hsgnav.scene.attributes import ATTRIBUTES
from hsgnav.scene.colors import COLOR_NAMES, color_name, plausible_names
from hsgnav.scene.generator import generate_houses
from hsgnav.scene.model import parse_scene, scene_to_dict
from hsgnav.scene.object_attributes import draw_material, shape_of, size_class
from tests.conftest import DATA

# Computed at cf3b4ff, before attributes existed: the
# first house of each benchmark family, its scene as sorted JSON and its 10 ObjectNav
# episodes (the main set's seeds and long share) as sorted JSON.
SCENES_SHA256 = "d6de8cf4e7392e59af01b0fdae219dfe91c3d18bcb501472b7f2c150d2b634a2"
OBJECTNAV_SHA256 = "e2042530efcb1e4ed16323495f067d57f2564d20d56675571bc2df5e9590354e"


@pytest.fixture(scope="module")
def first_houses():
    return [(k, scene)
            for k, family in enumerate(bench.FAMILY_HOUSES)
            for scene in generate_houses(1, bench.SCENE_SEED + k,
                                         prefix=family.replace("-", "_"), family=family,
                                         style=styles.MIXED,
                                         surprise=styles.SURPRISE_DEFAULT)]


def without_attributes(raw: dict) -> dict:
    raw = copy.deepcopy(raw)
    for obj in raw["objects"]:
        obj.pop("attributes", None)
    return raw


def test_houses_and_objectnav_episodes_are_what_they_were_before_attributes(first_houses):
    scenes, episodes = hashlib.sha256(), hashlib.sha256()
    for k, scene in first_houses:
        scenes.update(json.dumps(without_attributes(scene_to_dict(scene)),
                                 sort_keys=True).encode())
        eps = generate_episodes(scene, count=bench.PER_HOUSE, seed=bench.EPISODE_SEED + 1000 * k,
                                long_fraction_min=bench.LONG_FRACTION)
        episodes.update(json.dumps(episodes_to_dict(eps), sort_keys=True).encode())
    assert scenes.hexdigest() == SCENES_SHA256
    assert episodes.hexdigest() == OBJECTNAV_SHA256


def test_every_generated_object_has_valid_attributes_consistent_with_its_look(first_houses):
    for _, scene in first_houses:
        assert parse_scene(scene_to_dict(scene)) == scene   # they round-trip
        for obj in scene.objects:
            assert set(obj.attributes) <= set(ATTRIBUTES)
            assert all(v in ATTRIBUTES[k] for k, v in obj.attributes.items())
            named = cat.palette_name(obj.category, obj.color_rgb)
            material = obj.attributes.get("material")
            if named in ("light wooden", "oak", "dark wooden"):
                assert material == "wood", obj
            if named in ("clear glass", "frosted glass"):
                assert material == "glass", obj
            if material == "leather":
                assert named in ("black", "brown", "beige", "grey", "white", "red", "navy")
            assert obj.attributes.get("size") == size_class(obj.category, obj.size)
            assert obj.attributes.get("shape") == shape_of(obj.category, obj.size)
    materials = {o.attributes.get("material") for _, s in first_houses for o in s.objects}
    assert {"wood", "fabric", "metal", "ceramic"} <= materials


def test_size_class_is_the_log_volume_third_within_the_category_range():
    lo, hi = cat.CATEGORIES["sofa"].size_m
    assert size_class("sofa", lo) == "small" and size_class("sofa", hi) == "large"
    mid = tuple(math.sqrt(a * b) for a, b in zip(lo, hi, strict=True))  # r = 1/2
    assert size_class("sofa", mid) == "medium"
    assert size_class("lamp", (0.25, 0.25, 0.4)) == "small"   # a table lamp
    assert size_class("dishwasher", (0.6, 0.6, 0.84)) is None   # sizes hardly differ


def test_shape_comes_from_the_geometry():
    assert shape_of("side_table", (0.5, 0.48, 0.6)) == "square"
    assert shape_of("dining_table", (1.6, 0.9, 0.75)) == "rectangular"
    assert shape_of("picture", (0.6, 0.03, 0.58)) == "square"   # the face: x and z
    assert shape_of("stool", (0.4, 0.4, 0.6)) == "round"
    assert shape_of("sofa", (2.0, 0.9, 0.8)) is None


def test_materials_are_drawn_only_among_those_the_colour_allows():
    rng = np.random.default_rng(0)
    drawn = {draw_material("sofa", "pink", rng) for _ in range(200)}
    assert drawn == {"fabric"}
    drawn = {draw_material("sofa", "black", rng) for _ in range(200)}
    assert drawn == {"fabric", "leather"}
    assert draw_material("coffee_table", "clear glass", rng) == "glass"
    assert draw_material("refrigerator", "silver", rng) is None   # nothing said


def test_the_attribute_stream_is_seeded_per_house_and_object():
    a = generate_houses(2, 31, style=styles.MIXED, surprise=0.2)
    b = generate_houses(2, 31, style=styles.MIXED, surprise=0.2)
    assert [[o.attributes for o in s.objects] for s in a] == \
        [[o.attributes for o in s.objects] for s in b]


def _scene_with(attributes) -> dict:
    raw = json.loads((DATA / "two_rooms.scene.json").read_text())
    raw["objects"][0]["attributes"] = attributes
    return raw


@pytest.mark.parametrize("attributes, field, says", [
    ({"colour": "blue"}, "objects[0].attributes.colour", "unknown attribute"),
    ({"size": "huge"}, "objects[0].attributes.size", "small|medium|large"),
    ({"material": 3}, "objects[0].attributes.material", "must be one of"),
    (["wood"], "objects[0].attributes", "expected an object"),
])
def test_bad_attributes_are_refused_by_field(attributes, field, says):
    with pytest.raises(FormatError) as err:
        parse_scene(_scene_with(attributes))
    assert err.value.field == field and says in err.value.problem


def test_attributes_are_read_written_and_absent_when_not_given():
    scene = parse_scene(_scene_with({"shape": "rectangular", "material": "fabric"}))
    assert scene.objects[0].attributes == {"material": "fabric", "shape": "rectangular"}
    out = scene_to_dict(scene)
    assert out["objects"][0]["attributes"] == {"material": "fabric", "shape": "rectangular"}
    assert list(out["objects"][0])[-1] == "attributes"   # written last
    assert "attributes" not in out["objects"][1]
    assert hash(scene.objects[0]) == hash(scene.objects[0])   # still hashable


@pytest.mark.parametrize("rgb, name", [
    ((0.93, 0.93, 0.91), "white"), ((0.12, 0.12, 0.13), "black"),
    ((0.14, 0.18, 0.40), "dark blue"), ((0.66, 0.48, 0.30), "light brown"),
    ((0.40, 0.26, 0.16), "brown"), ((0.72, 0.16, 0.15), "red"),
    ((0.14, 0.50, 0.52), "teal"), ((0.10, 0.36, 0.16), "dark green"),
    ((0.76, 0.77, 0.79), "light grey"), ((0.90, 0.58, 0.68), "pink"),
])
def test_colour_names_of_the_catalogues_colours(rgb, name):
    assert color_name(rgb) == name
    assert name in plausible_names(rgb) <= set(COLOR_NAMES)


def test_a_colour_between_two_names_may_be_called_either():
    assert plausible_names((0.86, 0.90, 0.92)) == {"white", "light grey"}   # frosted glass
    assert plausible_names((0.20, 0.32, 0.70)) == {"blue"}
