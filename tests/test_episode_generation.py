"""ObjectNav episode generation: validity, determinism, goals and long episodes."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from hsgnav.episodes.generate import (
    DEFAULT_CATEGORIES,
    category_goals,
    generate_episodes,
    largest_component,
)
from hsgnav.episodes.model import episodes_to_dict, parse_episodes
from hsgnav.nav.geodesic import distance_field, geodesic_distance_xy
from hsgnav.nav.grid import build_nav_grid
from hsgnav.nav.viewpoints import goal_view_points
from hsgnav.scene.model import Wall
from tests.nav_houses import box_object, room_row, two_rooms


def _row_house():
    objects = [box_object("o0", "bed", "r0", (1.5, 2.0), (2.0, 1.6, 0.6)),
               box_object("o1", "chair", "r4", (18.5, 1.0), (0.5, 0.5, 0.9)),
               box_object("o2", "chair", "r2", (10.0, 3.4), (0.5, 0.5, 0.9)),
               box_object("o3", "table", "r3", (14.0, 2.0), (1.2, 0.8, 0.75))]
    return room_row(5, 4.0, objects=objects)


def _check_valid(scene, episodes):
    grid = build_nav_grid(scene)
    for ep in episodes:
        x, y = ep.start_position
        assert grid.is_navigable_xy(x, y)
        assert -math.pi < ep.start_yaw_rad <= math.pi
        goals = {scene.object_by_id(g).category for g in ep.goal_object_ids}
        assert goals == {ep.object_category}
        field = distance_field(grid, goal_view_points(grid, scene, ep.goal_object_ids))
        d0 = geodesic_distance_xy(grid, field, x, y)
        assert math.isfinite(d0) and d0 >= 1.0
        assert ep.info["geodesic_distance_m"] == pytest.approx(d0, abs=1e-4)
        assert ep.info["euclidean_distance_m"] <= d0 + 0.05
        assert ep.info["num_view_points"] > 0


def test_two_rooms_episodes_are_valid_and_recomputable():
    scene = two_rooms()
    episodes = generate_episodes(scene, count=12, seed=3)
    assert len(episodes) == 12
    assert [e.episode_id for e in episodes] == [f"two_rooms_ep{i:03d}" for i in range(12)]
    assert all(e.task == "objectnav" and e.scene_id == "two_rooms" for e in episodes)
    assert {e.object_category for e in episodes} <= {"bed", "plant", "sofa"}
    assert len({(e.start_position, e.object_category) for e in episodes}) == 12
    _check_valid(scene, episodes)
    assert parse_episodes(episodes_to_dict(episodes)) == episodes  # a valid file


def test_generation_is_deterministic_by_seed():
    scene = two_rooms()
    grid = build_nav_grid(scene)
    a = generate_episodes(scene, count=8, seed=11, grid=grid)
    b = generate_episodes(scene, count=8, seed=11)
    c = generate_episodes(scene, count=8, seed=12, grid=grid)
    assert [e.to_dict() for e in a] == [e.to_dict() for e in b]
    assert [e.to_dict() for e in a] != [e.to_dict() for e in c]


def test_goals_are_all_reachable_instances_of_the_category():
    scene = two_rooms()
    second_bed = box_object("o5", "bed", "r0", (3.5, 1.0), (1.6, 1.0, 0.5))
    # A chair sealed in a closet without a door: present, but never reachable.
    closet = tuple(Wall(a, b, 0.05) for a, b in [((0.8, 1.8), (1.6, 1.8)),
                                                 ((1.6, 1.8), (1.6, 2.6)),
                                                 ((1.6, 2.6), (0.8, 2.6)),
                                                 ((0.8, 2.6), (0.8, 1.8))])
    chair = box_object("o6", "chair", "r0", (1.2, 2.2), (0.4, 0.4, 0.9))
    scene = dataclasses.replace(scene, objects=scene.objects + (second_bed, chair),
                                walls=scene.walls + closet)
    episodes = generate_episodes(scene, count=20, seed=0)
    assert {e.object_category for e in episodes} == {"bed", "plant", "sofa"}
    beds = [e for e in episodes if e.object_category == "bed"]
    assert beds and all(e.goal_object_ids == ("o2", "o5") for e in beds)
    _check_valid(scene, episodes)


def test_at_least_a_third_of_the_episodes_are_long_when_the_house_allows():
    scene = _row_house()
    episodes = generate_episodes(scene, count=15, seed=5)
    long_ = [e for e in episodes if e.info["geodesic_distance_m"] > 10.0]
    assert len(long_) >= 5
    _check_valid(scene, episodes)
    no_long = generate_episodes(scene, count=6, seed=5, long_fraction_min=0.0)
    assert len(no_long) == 6


def test_a_d0_floor_gives_only_starts_at_least_that_far():
    scene = _row_house()
    grid = build_nav_grid(scene)
    far = generate_episodes(scene, count=8, seed=5, min_d0_m=12.0, grid=grid)
    assert len(far) == 8
    assert all(e.info["geodesic_distance_m"] >= 12.0 for e in far)
    _check_valid(scene, far)
    # the floor's default is the old rule: the same draws, episode for episode
    assert [e.to_dict() for e in generate_episodes(scene, count=8, seed=5, grid=grid)] == \
        [e.to_dict() for e in generate_episodes(scene, count=8, seed=5, min_d0_m=1.0,
                                                grid=grid)]
    # no start is 100 m from anything in a 20 m row of rooms: no episodes
    assert generate_episodes(scene, count=3, seed=5, min_d0_m=100.0, grid=grid) == []
    for bad in (0.5, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="min_d0_m"):
            generate_episodes(scene, count=3, seed=5, min_d0_m=bad, grid=grid)


def test_a_house_without_target_categories_gives_no_episodes():
    scene = dataclasses.replace(two_rooms(), objects=())
    assert generate_episodes(scene, count=5, seed=0) == []
    assert generate_episodes(two_rooms(), count=5, seed=0, categories=("toilet",)) == []


def _house_allows_long(scene, grid) -> bool:
    component = largest_component(grid.navigable)
    return any(np.any(component & np.isfinite(g.field_m) & (g.field_m > 10.0))
               for g in category_goals(grid, scene, DEFAULT_CATEGORIES, component))


def test_generated_houses_have_a_third_long_episodes_when_possible():
    generator = pytest.importorskip("hsgnav.scene.generator")
    for scene in generator.generate_houses(3, seed=0):
        grid = build_nav_grid(scene)
        episodes = generate_episodes(scene, count=9, seed=1, grid=grid)
        assert len(episodes) == 9, f"no episodes on {scene.id}"
        _check_valid(scene, episodes[:3])
        assert re.fullmatch(rf"{re.escape(scene.id)}_ep\d{{3}}", episodes[0].episode_id)
        n_long = sum(e.info["geodesic_distance_m"] > 10.0 for e in episodes)
        if _house_allows_long(scene, grid):
            assert n_long >= 3
        else:
            assert n_long == 0
