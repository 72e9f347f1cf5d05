"""TextNav episodes: go to the one object a sentence describes (InstanceNav's text goals).

A goal is an object of one of ``categories`` that (1) shares its category with at least
one other object of the house (:data:`MIN_SAME_CATEGORY` instances in all), so that the
category alone does not find it, (2) has a unique description
(:func:`hsgnav.episodes.describe.describe_scene`), which is the episode's
``instance_text``, and (3) has view points on the largest 4-connected navigable
component. ``goal_object_ids`` is that object alone; d0 is the FMM geodesic distance to
its own view points, never to another instance's.

The draws follow ObjectNav's rules (:mod:`hsgnav.episodes.generate`: the same start pools,
d0 >= ``min_d0_m``, the first ceil(count · long_fraction_min) episodes from the long
starts (d0 > 10 m) where the house has any, yaw uniform in (−π, π], then a shuffle), with
one difference: a draw picks a category uniformly among those with a start of the kind
wanted, then one of its goals uniformly, then a start, so that a category of many
instances (a dining room's chairs) does not crowd out the others. Everything draws from
one ``numpy.random.default_rng(seed)``.

``info`` adds to ObjectNav's: ``distractors`` (other objects of the goal's category in
the house), ``distractors_other_room`` (those in another room than the goal) and
``distractor_d0_m`` (geodesic distance from the start to the nearest reachable one's view
points; None when none is reachable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hsgnav.episodes.describe import Description, describe_scene
from hsgnav.episodes.generate import (
    DEFAULT_CATEGORIES,
    MIN_D0_M,
    CategoryGoal,
    check_min_d0,
    draw_starts,
    largest_component,
    make_episode,
    start_pools,
)
from hsgnav.episodes.model import Episode
from hsgnav.nav.geodesic import distance_field
from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.nav.viewpoints import object_view_points
from hsgnav.scene.model import Scene

TEXTNAV_CATEGORIES = DEFAULT_CATEGORIES  # InstanceNav's text goals are ObjectNav's six
MIN_SAME_CATEGORY = 2
_MAX_DRAWS_PER_EPISODE = 20


@dataclass(frozen=True)
class TextGoal:
    """One goal instance: its view points and distance field (``goal``), its
    description, and the other instances of its category."""

    goal: CategoryGoal
    description: Description
    distractors: tuple[str, ...]
    distractors_other_room: tuple[str, ...]


def instance_goal(grid: NavGrid, scene: Scene, object_id: str, component: np.ndarray
                  ) -> CategoryGoal | None:
    """The CategoryGoal of one instance alone (its view points on ``component`` and the
    FMM field to them), or None when it has none there."""
    obj = scene.object_by_id(object_id)
    vp = object_view_points(grid, scene, obj) & component
    if not vp.any():
        return None
    return CategoryGoal(obj.category, (obj.id,), vp, distance_field(grid, vp))


def text_goals(grid: NavGrid, scene: Scene, categories: Sequence[str],
               component: np.ndarray) -> tuple[list[TextGoal], dict[str, CategoryGoal]]:
    """The TextNav goals of a house (module docstring, in object order), and the
    CategoryGoal of every reachable instance of their categories (goals and distractors),
    by object id."""
    counts: dict[str, int] = {}
    for obj in scene.objects:
        counts[obj.category] = counts.get(obj.category, 0) + 1
    wanted = [o for o in scene.objects
              if o.category in categories and counts[o.category] >= MIN_SAME_CATEGORY]
    if not wanted:
        return [], {}
    descriptions = describe_scene(scene)
    instances = {o.id: g for o in wanted
                 if (g := instance_goal(grid, scene, o.id, component)) is not None}
    goals = []
    for obj in wanted:
        if obj.id not in descriptions or obj.id not in instances:
            continue
        others = tuple(o.id for o in wanted if o.category == obj.category and o.id != obj.id)
        elsewhere = tuple(i for i in others if scene.object_by_id(i).room != obj.room)
        goals.append(TextGoal(instances[obj.id], descriptions[obj.id], others, elsewhere))
    return goals, instances


def _draw(rng: np.random.Generator, goals: list[TextGoal], pools, want_long: bool,
          used: set) -> tuple[int, int]:
    """(goal index, flat cell): a category uniformly among those with a start of the
    wanted kind, one of its goals uniformly, a start uniformly; again while the pair was
    drawn before and retries last."""
    kind = 1 if want_long else 0
    by_category: dict[str, list[int]] = {}
    for i, goal in enumerate(goals):
        if pools[i][kind].size:
            by_category.setdefault(goal.goal.category, []).append(i)
    names = sorted(by_category)
    pick = (0, 0)
    for _ in range(_MAX_DRAWS_PER_EPISODE):
        members = by_category[names[int(rng.integers(len(names)))]]
        g = members[int(rng.integers(len(members)))]
        cells = pools[g][kind]
        pick = (g, int(cells[int(rng.integers(cells.size))]))
        if pick not in used:
            break
    used.add(pick)
    return pick


def _nearest_distractor_m(goal: TextGoal, instances: dict[str, CategoryGoal], row: int,
                          col: int) -> float | None:
    found = [float(instances[i].field_m[row, col]) for i in goal.distractors
             if i in instances]
    found = [d for d in found if math.isfinite(d)]
    return round(min(found), 4) if found else None


def generate_textnav_episodes(scene: Scene, *, count: int, seed: int,
                              categories: Sequence[str] = TEXTNAV_CATEGORIES,
                              long_fraction_min: float = 1 / 3,
                              min_d0_m: float = MIN_D0_M, first_index: int = 0,
                              grid: NavGrid | None = None) -> list[Episode]:
    """``count`` TextNav episodes of ``scene`` (module docstring), numbered from
    ``first_index``; none when the house has no goal with a start at d0 >= ``min_d0_m``."""
    check_min_d0(min_d0_m)
    grid = grid if grid is not None else build_nav_grid(scene)
    component = largest_component(grid.navigable)
    goals, instances = text_goals(grid, scene, categories, component)
    pools = start_pools([g.goal for g in goals], component, min_d0_m)
    if not any(pool[0].size for pool in pools):
        return []
    used: set = set()
    drawn = draw_starts(seed, pools, count, long_fraction_min,
                        lambda rng, long: _draw(rng, goals, pools, long, used))
    episodes = []
    for i, (g, flat, yaw) in enumerate(drawn):
        goal = goals[g]
        row, col = np.unravel_index(flat, grid.shape)
        extra = {"distractors": len(goal.distractors),
                 "distractors_other_room": len(goal.distractors_other_room),
                 "distractor_d0_m": _nearest_distractor_m(goal, instances, int(row),
                                                          int(col))}
        episodes.append(make_episode(grid, scene, goal.goal, flat, yaw, first_index + i,
                                     task="textnav", instance_text=goal.description.text,
                                     extra_info=extra))
    return episodes


def distractor_shares(episodes: Sequence[Episode]) -> dict[str, float | int]:
    """Over TextNav episodes (their ``info``): how many, and the shares with a
    same-category distractor, with one in another room than the goal, with a reachable
    one, and with a reachable one nearer (geodesic) to the start than the goal."""
    n = len(episodes)

    def share(test) -> float:
        return round(sum(1 for e in episodes if test(e.info)) / n, 3) if n else float("nan")

    return {"episodes": n,
            "same_category": share(lambda i: i["distractors"] > 0),
            "other_room": share(lambda i: i["distractors_other_room"] > 0),
            "reachable": share(lambda i: i["distractor_d0_m"] is not None),
            "nearer": share(lambda i: i["distractor_d0_m"] is not None
                            and i["distractor_d0_m"] < i["geodesic_distance_m"])}
