"""Instance descriptions (issue 25, point 1): relations from geometry, natural phrasing,
and every description unique to its instance among all objects of its house."""

from __future__ import annotations

import math

import pytest

from hsgnav.episodes.describe import Clause, describe_scene, matches, phrase, satisfies
from hsgnav.episodes.relations import LOOSE, STRICT, scene_facts
from hsgnav.scene import styles
from hsgnav.scene.generator import generate_houses
from hsgnav.scene.model import Room, Scene, SceneObject, Wall, load_scene
from hsgnav.scene.openings import room_openings
from tests.nav_houses import DATA
from tests.test_scene_generator import doorway_gaps

BLUE, RED, GREEN = (0.2, 0.32, 0.7), (0.72, 0.16, 0.15), (0.2, 0.55, 0.22)
BEIGE, WOOD, WHITE = (0.85, 0.78, 0.62), (0.78, 0.62, 0.43), (0.93, 0.93, 0.91)
SMALL, LARGE = (0.75, 0.75, 0.8), (0.95, 0.9, 1.0)   # an armchair's catalogue extremes


def obj(oid, category, room, xy, extent, rgb, *, z_lo=0.0, yaw=0.0, **attributes):
    return SceneObject(oid, category, room, (xy[0], xy[1], z_lo + extent[2] / 2), yaw,
                       extent, rgb, attributes=attributes)


def rect(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def walls(*segments) -> tuple[Wall, ...]:
    return tuple(Wall(a, b, 0.1) for a, b in segments)


def office_house() -> Scene:
    """A living room, an office (two doors) and a hallway in a row. Armchair a0 is small,
    blue, next to the office's bookshelf; each other armchair shares three of those four
    things with it: a1 (living room), a2 (large), a3 (red), a4 (no bookshelf)."""
    rooms = (Room("r0", "living_room", rect(0, 0, 6, 5)), Room("r1", "office", rect(6, 0, 12, 5)),
             Room("r2", "hallway", rect(12, 0, 15, 5)))
    shelf = (1.2, 0.4, 1.8)
    objects = (
        obj("b0", "bookshelf", "r0", (3.0, 4.75), shelf, WOOD),
        obj("a1", "armchair", "r0", (1.825, 4.5), SMALL, BLUE, size="small"),
        obj("b1", "bookshelf", "r1", (9.0, 4.75), shelf, WOOD),
        obj("a0", "armchair", "r1", (7.825, 4.5), SMALL, BLUE, size="small"),
        obj("a2", "armchair", "r1", (10.275, 4.5), LARGE, BLUE, size="large"),
        obj("a3", "armchair", "r1", (9.0, 3.8), SMALL, RED, size="small"),
        obj("a4", "armchair", "r1", (10.5, 2.0), SMALL, BLUE, size="small"),
    )
    return Scene("office", 2.5, rooms, walls(
        ((0, 0), (15, 0)), ((15, 0), (15, 5)), ((15, 5), (0, 5)), ((0, 5), (0, 0)),
        ((6, 0), (6, 0.5)), ((6, 1.5), (6, 5)), ((12, 0), (12, 0.5)), ((12, 1.5), (12, 5))),
        objects)


def bedroom_house() -> Scene:
    """A bedroom [0, 5] x [0, 4] whose one door (x 2-3 on y = 0) opens onto a hallway."""
    rooms = (Room("r0", "bedroom", rect(0, 0, 5, 4)), Room("r1", "hallway", rect(0, -1.5, 5, 0)))
    objects = (
        obj("bed", "bed", "r0", (2.5, 2.9), (1.4, 2.0, 0.6), WHITE),
        obj("n", "nightstand", "r0", (1.0, 3.75), (0.5, 0.4, 0.55), WOOD),
        obj("l1", "lamp", "r0", (1.0, 3.75), (0.3, 0.3, 0.45), BEIGE, z_lo=0.55),
        obj("l2", "lamp", "r1", (0.4, -0.75), (0.4, 0.4, 1.5), BEIGE),
        obj("d1", "dresser", "r0", (4.3, 3.75), (1.0, 0.45, 0.8), WOOD),
        obj("p1", "picture", "r0", (4.3, 3.965), (0.6, 0.03, 0.5), RED, z_lo=1.3),
        obj("p2", "picture", "r0", (4.93, 2.0), (0.6, 0.03, 0.5), RED, z_lo=1.3,
            yaw=math.pi / 2),
        obj("d2", "dresser", "r0", (0.28, 1.8), (1.0, 0.45, 0.8), WOOD, yaw=math.pi / 2),
        obj("c1", "chair", "r0", (1.2, 2.6), (0.45, 0.45, 0.9), GREEN),
        obj("c2", "chair", "r0", (3.8, 2.6), (0.45, 0.45, 0.9), GREEN),
        obj("k1", "plant", "r0", (3.5, 0.3), (0.4, 0.4, 0.8), GREEN),
        obj("k2", "plant", "r0", (4.6, 2.4), (0.4, 0.4, 0.8), GREEN),
    )
    return Scene("bedroom", 2.5, rooms, walls(
        ((0, -1.5), (5, -1.5)), ((5, -1.5), (5, 4)), ((5, 4), (0, 4)), ((0, 4), (0, -1.5)),
        ((0, 0), (2, 0)), ((3, 0), (5, 0))), objects)


def texts(scene: Scene) -> dict[str, str | None]:
    found = describe_scene(scene)
    return {o.id: found[o.id].text if o.id in found else None for o in scene.objects}


def test_a_description_says_what_the_object_looks_like_and_where_it_is():
    """The shortest unique description that has both (it can need four clauses), else
    the shortest that says where, else the shortest."""
    said = texts(office_house())
    assert said["a0"] == "the small blue armchair next to the bookshelf in the office"
    assert said["a4"] is None   # all it has, a0 has too: no description, never a goal
    assert said["a2"] == "the large armchair next to the bookshelf"
    assert said["a3"] == "the red armchair next to the bookshelf"


def test_relations_read_from_the_geometry():
    said = texts(bedroom_house())
    assert said["l1"] == "the beige lamp on the nightstand"
    assert said["d1"] == "the light brown dresser under a picture"   # two pictures: "a"
    assert said["p1"] == "the red picture above a dresser"
    assert said["c1"] == "the green chair to the left of the bed as seen from the door"
    assert said["k1"] == "the green plant by the door"
    assert said["l2"] == "the beige lamp in the hallway"
    strict = scene_facts(bedroom_house(), STRICT)
    assert ("right_of", "bed") in strict["c2"].relations
    assert ("next_to", "nightstand") not in strict["l1"].relations   # on it, not beside


def test_a_relation_holds_strictly_only_within_a_room():
    """A mirror on the hallway side of the bedroom's wall is not above the dresser."""
    house = bedroom_house()
    mirror = obj("m", "mirror", "r1", (4.3, -0.04), (0.6, 0.03, 0.8), WHITE, z_lo=1.2)
    scene = Scene(house.id, 2.5, house.rooms, house.walls, house.objects + (mirror,))
    assert ("above", "dresser") not in scene_facts(scene, STRICT)["m"].relations


def test_several_rooms_of_a_type_are_one_of_them():
    scene = load_scene(DATA / "textnav_two_beds.scene.json")
    assert phrase(scene, "o3", (Clause("color", "blue"), Clause("room", "bedroom"))) == \
        "the blue bed in one of the bedrooms"


def test_openings_are_the_wall_gaps_the_generator_left():
    for scene in generate_houses(3, 12, style=styles.MIXED, surprise=0.2):
        openings = room_openings(scene)
        doors = [o for ops in openings.values() for o in ops]
        assert all(o.is_door for o in doors)   # the hallway family has no open sides
        assert len(doors) == 2 * len(doorway_gaps(scene))   # each gap: both rooms' door


@pytest.fixture(scope="module")
def many_houses() -> list[Scene]:
    families = ("hallway", "wings", "suites", "open-plan")
    return [s for k, f in enumerate(families)
            for s in generate_houses(2, 600 + k, prefix=f, family=f, style=styles.MIXED,
                                     surprise=styles.SURPRISE_DEFAULT)]


def test_every_description_is_unique_to_its_instance_among_all_objects(many_houses):
    described = total = 0
    for scene in many_houses:
        found = describe_scene(scene)
        strict, loose = scene_facts(scene, STRICT), scene_facts(scene, LOOSE)
        for d in found.values():
            assert satisfies(strict[d.object_id], d.category, d.clauses)
            assert matches(loose, d) == [d.object_id], (scene.id, d)
            assert d.text.startswith("the ") and "  " not in d.text
        assert len({d.text for d in found.values()}) == len(found)   # no two alike
        assert describe_scene(scene) == found   # deterministic
        described += len(found)
        total += len(scene.objects)
    assert described / total >= 0.85   # most objects can be picked out



def test_a_shade_of_the_hue_said_is_taken_for_it():
    """A reader takes a dark blue bed for "the blue bed": the loose colour of a shade holds
    its hue, so "blue" cannot single out a blue bed beside a dark blue one (session 27: a
    dev episode's "blue bed next to the nightstand" had a navy twin by another)."""
    navy = (0.14, 0.18, 0.4)
    rooms = (Room("r0", "bedroom", rect(0, 0, 5, 4)), Room("r1", "bedroom", rect(5, 0, 10, 4)))
    objects = (obj("b1", "bed", "r0", (2.5, 2.9), (1.4, 2.0, 0.6), BLUE),
               obj("b2", "bed", "r1", (7.5, 2.9), (1.4, 2.0, 0.6), navy),
               obj("n1", "nightstand", "r0", (1.0, 3.75), (0.5, 0.4, 0.55), WOOD),
               obj("n2", "nightstand", "r1", (6.0, 3.75), (0.5, 0.4, 0.55), WOOD))
    scene = Scene("beds", 2.5, rooms, walls(((0, 0), (10, 0)), ((10, 0), (10, 4)),
                                            ((10, 4), (0, 4)), ((0, 4), (0, 0))), objects)
    strict, loose = scene_facts(scene, STRICT), scene_facts(scene, LOOSE)
    assert strict["b2"].colors == {"dark blue"} and loose["b2"].colors == {"blue", "dark blue"}
    assert loose["b1"].colors == {"blue"}             # a mid blue is not "the dark blue bed"
    said = texts(scene)
    assert said["b1"] is None                          # "the blue bed ..." fits both
    assert said["b2"] == "the dark blue bed in one of the bedrooms"
