"""Each house family keeps the property that defines it, read from the generated file
(rooms and walls), plus the promises every house keeps: reachable rooms, closed outer
walls, door-wide doorways, nothing in front of them. The hallway family is today's house,
byte for byte."""

from __future__ import annotations

import hashlib
import json
from collections import Counter

import numpy as np
import pytest

from hsgnav.cli import main
from hsgnav.scene.families import CONNECTOR_LENGTH_M, FAMILY_SIZES, plan_wings_layout, wings
from hsgnav.scene.generator import FAMILIES, HouseSize, generate_house, generate_houses
from hsgnav.scene.model import Scene, load_scene, scene_to_dict
from hsgnav.scene.styles import SURPRISE_DEFAULT
from tests.test_scene_generator import (
    Raster,
    assert_every_room_is_reachable,
    assert_gap_clear,
    doorway_gaps,
    shoelace_m2,
    wall_slab,
)

SEEDS = (0, 1, 2)
OTHER_FAMILIES = ("wings", "suites", "open-plan")
DOOR_M = 0.9

# sha256 of the saved JSON of generate_house(seed, "h") before families existed (7004f5b),
# the generator record left out: the hallway house must not change.
HALLWAY_SHA256 = {
    0: "787600ad83ba1cea6ecfd83494dcdc21d837112b5006040fd9cd232ff3e53258",
    7: "92080662faa8aafe3645074c0aaf7a3cc24cb02f82f5ea60f385e5e71355a7fa",
}


@pytest.fixture(scope="module")
def houses() -> dict[str, list[Scene]]:
    return {f: [generate_house(s, f"{f}_{s}", family=f) for s in SEEDS] for f in OTHER_FAMILIES}


def file_text(scene: Scene) -> str:
    return json.dumps(scene_to_dict(scene), indent=1) + "\n"  # what save_scene writes


# --- the doorway graph, read from the walls --------------------------------------------

def _bounds(scene: Scene, room_id: str) -> tuple[float, float, float, float]:
    xy = np.array(next(r.polygon for r in scene.rooms if r.id == room_id))
    return xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()


def _shared_edge(a, b) -> tuple[str, float, float, float] | None:
    """(axis, line, lo, hi) of the wall two axis-aligned rooms (x0, y0, x1, y1) share."""
    for axis, (a0, b0, a1, b1), (p0, q0, p1, q1) in (("x", (a[1], b[1], a[3], b[3]),
                                                      (a[0], b[0], a[2], b[2])),
                                                     ("y", (a[0], b[0], a[2], b[2]),
                                                      (a[1], b[1], a[3], b[3]))):
        line = a1 if a1 == b0 else (a0 if a0 == b1 else None)
        lo, hi = max(p0, q0), min(p1, q1)
        if line is not None and hi - lo > 1e-6:
            return axis, float(line), float(lo), float(hi)
    return None


def _wall_cover_m(scene: Scene, axis: str, line: float, lo: float, hi: float) -> float:
    """How much of [lo, hi] on the line is covered by walls running along it."""
    covered = 0.0
    for w in scene.walls:
        if axis == "x" and w.a[1] == w.b[1] == line:
            span = sorted((w.a[0], w.b[0]))
        elif axis == "y" and w.a[0] == w.b[0] == line:
            span = sorted((w.a[1], w.b[1]))
        else:
            continue
        covered += max(0.0, min(hi, span[1]) - max(lo, span[0]))
    return covered


def doorway_graph(scene: Scene) -> tuple[dict[str, set[str]], set[frozenset[str]]]:
    """Rooms joined by at least a door's width of wall-free shared edge, and the pairs
    with no wall at all between them (open edges)."""
    rooms = [r.id for r in scene.rooms]
    graph: dict[str, set[str]] = {r: set() for r in rooms}
    open_pairs = set()
    for i, a in enumerate(rooms):
        for b in rooms[i + 1:]:
            edge = _shared_edge(_bounds(scene, a), _bounds(scene, b))
            if edge is None:
                continue
            free_m = edge[3] - edge[2] - _wall_cover_m(scene, *edge)
            if free_m >= DOOR_M - 1e-6:
                graph[a].add(b)
                graph[b].add(a)
            if free_m >= edge[3] - edge[2] - 1e-6:
                open_pairs.add(frozenset((a, b)))
    return graph, open_pairs


def _types(scene: Scene) -> dict[str, str]:
    return {r.id: r.type for r in scene.rooms}


# --- hallway, determinism, names -------------------------------------------------------

@pytest.mark.parametrize("seed", sorted(HALLWAY_SHA256))
def test_hallway_family_is_the_house_of_before_families_byte_for_byte(seed):
    scene = generate_house(seed, "h")
    raw = scene_to_dict(scene)
    assert raw.pop("generator") == {"family": "hallway", "style": "classic",
                                    "surprise": 0.0}  # the only addition, with ...
    for obj in raw["objects"]:
        obj.pop("attributes", None)  # ... the objects' attributes of issue 25
    text = json.dumps(raw, indent=1) + "\n"
    assert hashlib.sha256(text.encode()).hexdigest() == HALLWAY_SHA256[seed]
    assert file_text(generate_house(seed, "h", family="hallway")) == file_text(scene)
    assert scene.family == "hallway"


@pytest.mark.parametrize("family", OTHER_FAMILIES)
def test_same_seed_and_family_give_the_same_file(family, houses):
    again = generate_house(SEEDS[0], f"{family}_{SEEDS[0]}", family=family)
    assert file_text(again) == file_text(houses[family][0])
    assert again.family == family
    assert file_text(houses[family][0]) != file_text(houses[family][1])


def test_families_differ_and_an_unknown_one_is_refused_by_name():
    assert FAMILIES == ("hallway", "wings", "suites", "open-plan")
    rooms = {f: [r.type for r in generate_house(3, "h", family=f).rooms] for f in FAMILIES}
    assert len({tuple(t) for t in rooms.values()}) == len(FAMILIES)
    with pytest.raises(ValueError, match="hallway, wings, suites, open-plan"):
        generate_house(3, "h", family="castle")
    with pytest.raises(ValueError, match="castle"):
        generate_houses(1, 3, family="castle")
    with pytest.raises(ValueError, match="castle"):
        generate_house(3, "h", HouseSize(), family="castle")
    cramped = HouseSize(rooms=(11, 11), area_m2=(80.0, 80.0))
    for family in OTHER_FAMILIES:
        with pytest.raises(ValueError, match=f"{family} house .* give it more area"):
            generate_house(3, "h", cramped, family)


# --- the promises of every house --------------------------------------------------------

@pytest.mark.parametrize("family", OTHER_FAMILIES)
def test_every_family_keeps_the_promises_of_every_house(family, houses):
    scenes = houses[family]
    assert_every_room_is_reachable(scenes)
    for scene in scenes:
        graph, open_pairs = doorway_graph(scene)
        reached, todo = {"r0"}, ["r0"]
        while todo:
            for nxt in graph[todo.pop()] - reached:
                reached.add(nxt)
                todo.append(nxt)
        assert reached == set(graph), scene.id  # every room through doorways
        raster = Raster(scene)
        labels = _outside_labels(raster, scene)
        inside = raster.fill(np.asarray(r.polygon) for r in scene.rooms)
        assert not np.any(inside & labels), scene.id  # outer walls closed
        widths = [hi - lo for _, _, lo, hi in doorway_gaps(scene)]
        assert min(widths) >= DOOR_M - 1e-6, scene.id
        if family != "open-plan":
            assert not open_pairs and max(widths) <= 1.2 + 1e-6, scene.id
        _assert_doorways_clear(scene)


def _outside_labels(raster: Raster, scene: Scene) -> np.ndarray:
    from scipy import ndimage

    labels, _ = ndimage.label(~raster.fill(wall_slab(w) for w in scene.walls))
    return labels == labels[0, 0]


def _assert_doorways_clear(scene: Scene) -> None:
    for axis, coord, lo, hi in doorway_gaps(scene):
        assert_gap_clear(scene, axis, coord, lo, hi)


# --- wings -----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_wings_are_joined_by_long_corridors_and_each_has_a_bathroom(seed, houses):
    scene = houses["wings"][SEEDS.index(seed)]
    area_m2 = sum(shoelace_m2(r.polygon) for r in scene.rooms)
    assert 200.0 <= area_m2 <= 450.0, area_m2
    layout = plan_wings_layout(np.random.default_rng(seed), FAMILY_SIZES["wings"])
    assert [r.polygon() for r in layout.rects] == [r.polygon for r in scene.rooms]
    groups = wings(layout)
    assert 2 <= len(groups) <= 3
    bathrooms = []
    for group in groups:
        in_wing = [i for i in group if layout.types[i] == "bathroom"]
        assert in_wing, (seed, group)
        bathrooms.append(in_wing[0])
    grouped = set().union(*groups)
    connectors = [i for i in range(len(layout.rects)) if i not in grouped]
    assert len(connectors) == len(groups) - 1
    for i in connectors:
        rect = layout.rects[i]
        assert max(rect.width_m, rect.depth_m) >= CONNECTOR_LENGTH_M[0] >= 6.0
        ends = [next(k for k, g in enumerate(groups) if (set(d.rooms) - {i}) <= g)
                for d in layout.doorways if i in d.rooms]
        assert len(ends) == 2 and ends[0] != ends[1]  # it joins two wings
    centres = np.array([[(layout.rects[i].x0 + layout.rects[i].x1) / 2,
                         (layout.rects[i].y0 + layout.rects[i].y1) / 2] for i in bathrooms])
    gaps_m = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    assert gaps_m[np.triu_indices(len(bathrooms), 1)].min() >= 6.0  # no bathroom next door


# --- suites ----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_suite_rooms_open_only_onto_their_host(seed, houses):
    scene = houses["suites"][SEEDS.index(seed)]
    graph, _ = doorway_graph(scene)
    types = _types(scene)
    counts = Counter(types.values())
    assert counts["pantry"] == counts["office"] == 1
    for inner, host in (("pantry", "kitchen"), ("office", "living_room")):
        for room in (r for r, t in types.items() if t == inner):
            assert [types[n] for n in graph[room]] == [host], (scene.id, room)
    ensuite = [r for r, t in types.items()
               if t == "bathroom" and [types[n] for n in graph[r]] == ["bedroom"]]
    assert ensuite, scene.id
    for room in ensuite:  # behind the bedroom: reachable only through it
        bedroom = next(iter(graph[room]))
        assert len(graph[bedroom]) >= 2


# --- open plan -------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_open_plan_holds_zones_with_no_wall_between_them(seed, houses):
    scene = houses["open-plan"][SEEDS.index(seed)]
    _, open_pairs = doorway_graph(scene)
    types = _types(scene)
    groups: list[set[str]] = []
    for pair in open_pairs:
        touching = [g for g in groups if g & pair]
        merged = set(pair).union(*touching)
        groups = [g for g in groups if not g & pair] + [merged]
    big = max(groups, key=len)
    assert len(big) >= 3, groups
    zone_types = {types[r] for r in big}
    assert len(zone_types) >= 3 and {"living_room", "kitchen", "dining_room"} <= zone_types
    for pair in open_pairs:  # a walkway stays clear along every open edge
        axis, line, lo, hi = _shared_edge(*(_bounds(scene, r) for r in sorted(pair)))
        assert_gap_clear(scene, axis, line, lo, hi)
    held = Counter(o.room for o in scene.objects)
    assert all(held[r] >= 3 for r in big), held  # every zone still gets furnished


# --- command line ----------------------------------------------------------------------

def test_scenes_generate_takes_a_family_and_show_names_it(tmp_path, capsys):
    out = tmp_path / "suites"
    assert main(["scenes", "generate", "--family", "suites", "--count", "1", "--seed", "4",
                 "--out", str(out)]) == 0
    scene = load_scene(out / "house_0000.scene.json")
    assert scene.family == "suites"
    made = generate_houses(1, 4, family="suites", style="mixed",  # the command's defaults
                           surprise=SURPRISE_DEFAULT)[0]
    assert file_text(made) == (out / "house_0000.scene.json").read_text()
    assert main(["scenes", "show", str(out / "house_0000.scene.json"),
                 "--out", str(tmp_path / "s.png")]) == 0
    assert main(["scenes", "generate", "--family", "wings", "--rooms", "4-6", "--count", "1",
                 "--seed", "4", "--out", str(tmp_path / "bad")]) == 2
    assert "at least 9 rooms" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["scenes", "generate", "--family", "castle", "--count", "1", "--seed", "4",
              "--out", str(tmp_path)])
