"""TextNav episodes (issue 25, point 2): one described goal of a category the house holds
at least twice, d0 to that instance alone, ObjectNav's rules otherwise; the hand-written
two-beds file whose distractor is nearer than the goal."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from hsgnav import cli
from hsgnav.episodes.describe import Clause, describe_scene, matches, phrase, satisfies
from hsgnav.episodes.model import episodes_to_dict, load_episodes, parse_episodes
from hsgnav.episodes.relations import LOOSE, scene_facts
from hsgnav.episodes.textnav import (
    MIN_SAME_CATEGORY,
    distractor_shares,
    generate_textnav_episodes,
)
from hsgnav.nav.geodesic import distance_field, geodesic_distance_xy
from hsgnav.nav.grid import build_nav_grid
from hsgnav.nav.viewpoints import goal_view_points
from hsgnav.scene import styles
from hsgnav.scene.generator import generate_houses
from hsgnav.scene.model import load_scene
from tests.nav_houses import DATA

TWO_BEDS = DATA / "textnav_two_beds.scene.json"


def d0(grid, scene, object_ids, xy) -> float:
    field = distance_field(grid, goal_view_points(grid, scene, object_ids))
    return geodesic_distance_xy(grid, field, *xy)


def _check(scene, episodes):
    grid = build_nav_grid(scene)
    counts = Counter(o.category for o in scene.objects)
    texts = {d.object_id: d.text for d in describe_scene(scene).values()}
    for ep in episodes:
        (goal,) = ep.goal_object_ids
        assert ep.task == "textnav" and ep.instance_text == texts[goal]
        assert scene.object_by_id(goal).category == ep.object_category
        assert counts[ep.object_category] >= MIN_SAME_CATEGORY
        assert grid.is_navigable_xy(*ep.start_position)
        assert -math.pi < ep.start_yaw_rad <= math.pi
        here = d0(grid, scene, ep.goal_object_ids, ep.start_position)
        assert ep.info["geodesic_distance_m"] == pytest.approx(here, abs=1e-4)
        assert here >= 1.0
        others = [o.id for o in scene.objects if o.category == ep.object_category
                  and o.id != goal]
        assert ep.info["distractors"] == len(others)
        nearest = min(d0(grid, scene, (i,), ep.start_position) for i in others)
        if ep.info["distractor_d0_m"] is not None:
            assert ep.info["distractor_d0_m"] == pytest.approx(nearest, abs=1e-4)
    assert parse_episodes(episodes_to_dict(episodes)) == episodes


def test_two_beds_episodes_have_one_described_goal_and_its_own_d0():
    scene = load_scene(TWO_BEDS)
    episodes = generate_textnav_episodes(scene, count=8, seed=4)
    assert len(episodes) == 8 and {e.goal_object_ids for e in episodes} <= {("o0",), ("o3",)}
    assert {e.instance_text for e in episodes} <= {"the white bed next to the dresser",
                                                   "the blue bed next to the wardrobe"}
    _check(scene, episodes)
    assert generate_textnav_episodes(scene, count=8, seed=4) == episodes
    assert generate_textnav_episodes(scene, count=8, seed=5) != episodes


def test_a_category_held_once_is_never_a_goal():
    scene = load_scene(DATA / "two_rooms.scene.json")   # one sofa, one plant, one bed
    assert generate_textnav_episodes(scene, count=5, seed=0) == []


@pytest.fixture(scope="module")
def houses():
    return [s for k, family in enumerate(("hallway", "wings", "suites", "open-plan"))
            for s in generate_houses(2, 700 + k, prefix=family.replace("-", "_"),
                                     family=family, style=styles.MIXED,
                                     surprise=styles.SURPRISE_DEFAULT)]


def test_generated_houses_follow_objectnavs_rules_with_distractors(houses):
    episodes = []
    for i, scene in enumerate(houses):
        some = generate_textnav_episodes(scene, count=6, seed=i, long_fraction_min=0.5)
        _check(scene, some)
        long = sum(e.info["geodesic_distance_m"] > 10.0 for e in some)
        assert long >= 3 or scene.family == "hallway"   # where the house has long starts
        episodes += some
    shares = distractor_shares(episodes)
    assert shares["same_category"] == 1.0 and shares["other_room"] >= 0.3
    assert shares["nearer"] > 0.3
    assert len({e.object_category for e in episodes}) >= 4


def test_the_hand_written_file_asks_for_the_far_bed_by_colour_and_neighbour():
    """Each episode's distractor is nearer to the start; its text is met by the goal
    alone, and by its colour alone or its neighbour alone as well."""
    scene = load_scene(TWO_BEDS)
    grid = build_nav_grid(scene)
    loose = scene_facts(scene, LOOSE)
    for ep, clauses in zip(load_episodes(DATA / "textnav_two_beds.episodes.json"), (
            (Clause("color", "blue"), Clause("next_to", "wardrobe")),
            (Clause("color", "white"), Clause("next_to", "dresser"))), strict=True):
        (goal,) = ep.goal_object_ids
        (other,) = [o.id for o in scene.objects if o.category == "bed" and o.id != goal]
        assert phrase(scene, goal, clauses) == ep.instance_text
        goal_d0 = d0(grid, scene, (goal,), ep.start_position)
        assert goal_d0 == pytest.approx(ep.info["geodesic_distance_m"], abs=1e-4)
        assert d0(grid, scene, (other,), ep.start_position) < goal_d0 - 3.0
        for said in (clauses, clauses[:1], clauses[1:]):
            assert [i for i, f in loose.items() if satisfies(f, "bed", said)] == [goal]
        assert matches(loose, describe_scene(scene)[goal]) == [goal]


def test_cli_generates_textnav_and_reports_the_shares(tmp_path, capsys):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / TWO_BEDS.name).write_bytes(TWO_BEDS.read_bytes())
    out = tmp_path / "tn.json.gz"
    assert cli.main(["episodes", "generate", "--task", "textnav", "--scenes", str(scenes),
                     "--per-scene", "4", "--seed", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "same-category distractor in 100 %, in another room in 100 %" in printed
    episodes = load_episodes(out)
    assert len(episodes) == 4 and all(e.task == "textnav" for e in episodes)
    more = tmp_path / "more.json.gz"
    assert cli.main(["episodes", "generate", "--task", "textnav", "--scenes", str(scenes),
                     "--per-scene", "4", "--seed", "2", "--extend", str(out),
                     "--out", str(more)]) == 0
    assert [e.episode_id for e in load_episodes(more)][:4] == [e.episode_id for e in episodes]
