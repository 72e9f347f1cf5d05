"""ObjectNav episode generation on a scene (habitat-lab ObjectNav conventions); TextNav's
(:mod:`hsgnav.episodes.textnav`) draws with the same pieces.

For each default target category present in the house, the goals are *all* its
instances whose view points (``hsgnav.nav.viewpoints``) reach the largest 4-connected
navigable component; d0 is the FMM geodesic distance from the start to the union of
those view points. A start is a navigable cell centre of that component with
``min_d0_m`` <= d0 < inf (1.0 m by default), and a uniformly random yaw in (−π, π].
A larger ``min_d0_m`` makes a set of long episodes only, e.g. in bigger houses, where
the default draws keep the small houses' distances (a third above 10 m).

Long episodes (d0 > 10 m) are scarce in small houses, so the first
ceil(count · long_fraction_min) draws come from the long starts when the house has any
(category uniform among the categories that have long starts), the rest from all valid
starts; the episodes are then shuffled. Everything draws from one
``numpy.random.default_rng(seed)``, so the same scene and seed give the same episodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hsgnav.episodes.model import Episode
from hsgnav.metrics import LONG_EPISODE_D0_M
from hsgnav.nav.geodesic import distance_field
from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.nav.viewpoints import object_view_points
from hsgnav.scene.model import Scene

DEFAULT_CATEGORIES = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
MIN_D0_M = 1.0
_MAX_DRAWS_PER_EPISODE = 20  # retries to avoid repeating a (category, start cell)


def check_min_d0(min_d0_m: float) -> None:
    """Raise ValueError unless ``min_d0_m`` is a finite distance of at least MIN_D0_M (a
    start closer than 1 m to its goal is not an episode)."""
    if not (math.isfinite(min_d0_m) and min_d0_m >= MIN_D0_M):
        raise ValueError(f"min_d0_m: must be a finite distance >= {MIN_D0_M} m, "
                         f"got {min_d0_m}")


@dataclass(frozen=True)
class CategoryGoal:
    """A category's reachable goals, their view points and the distance field to them."""

    category: str
    object_ids: tuple[str, ...]
    view_points: np.ndarray
    field_m: np.ndarray


def largest_component(navigable: np.ndarray) -> np.ndarray:
    """The largest 4-connected component of the navigable cells (FMM's stencil)."""
    labels, count = ndimage.label(navigable)
    if count == 0:
        return np.zeros_like(navigable)
    sizes = np.bincount(labels.ravel())[1:]
    return labels == (int(np.argmax(sizes)) + 1)


def category_goals(grid: NavGrid, scene: Scene, categories, component: np.ndarray):
    """CategoryGoal for every category with at least one reachable instance."""
    goals = []
    for category in categories:
        ids, union = [], np.zeros(grid.shape, dtype=bool)
        for obj in scene.objects:
            if obj.category != category:
                continue
            vp = object_view_points(grid, scene, obj) & component
            if vp.any():
                ids.append(obj.id)
                union |= vp
        if ids:
            goals.append(CategoryGoal(category, tuple(ids), union,
                                      distance_field(grid, union)))
    return goals


def start_pools(goals, component: np.ndarray, min_d0_m: float = MIN_D0_M):
    """Per goal: flat indices of valid starts (d0 >= ``min_d0_m``), and of long ones
    (d0 > 10 m)."""
    pools = []
    for goal in goals:
        d0 = goal.field_m
        valid = component & np.isfinite(d0) & (d0 >= min_d0_m)
        pools.append((np.flatnonzero(valid),
                      np.flatnonzero(valid & (d0 > LONG_EPISODE_D0_M))))
    return pools


def _draw(rng: np.random.Generator, pools, want_long: bool, used: set) -> tuple[int, int]:
    """(goal index, flat cell index), avoiding repeats while retries last."""
    kind = 1 if want_long else 0
    options = [i for i, pool in enumerate(pools) if pool[kind].size]
    pick = (0, 0)
    for _ in range(_MAX_DRAWS_PER_EPISODE):
        g = options[int(rng.integers(len(options)))]
        cells = pools[g][kind]
        pick = (g, int(cells[int(rng.integers(cells.size))]))
        if pick not in used:
            break
    used.add(pick)
    return pick


def _nearest_euclidean_m(grid: NavGrid, view_points: np.ndarray, x: float, y: float) -> float:
    xs, ys = grid.cell_centres()
    rows, cols = np.nonzero(view_points)
    return float(np.min(np.hypot(xs[0, cols] - x, ys[rows, 0] - y)))


def start_xy(grid: NavGrid, flat: int) -> tuple[float, float]:
    """The world position (rounded to 0.1 mm, as episode files hold it) of a flat cell."""
    row, col = np.unravel_index(flat, grid.shape)
    x, y = (round(v, 4) for v in grid.cell_to_world(int(row), int(col)))
    return x, y


def make_episode(grid: NavGrid, scene: Scene, goal: CategoryGoal, flat: int,
                 yaw_rad: float, index: int, *, task: str = "objectnav",
                 instance_text: str | None = None, extra_info: dict | None = None
                 ) -> Episode:
    """The episode starting at flat cell ``flat`` with goal ``goal``; ``info`` holds d0
    (``goal.field_m`` there), the Euclidean distance to the nearest goal view point, the
    number of view points and the family, then ``extra_info``."""
    row, col = np.unravel_index(flat, grid.shape)
    x, y = start_xy(grid, flat)
    euclidean_m = _nearest_euclidean_m(grid, goal.view_points, x, y)
    info = {"geodesic_distance_m": round(float(goal.field_m[row, col]), 4),
            "euclidean_distance_m": round(euclidean_m, 4),
            "num_view_points": int(goal.view_points.sum()), "family": scene.family,
            **(extra_info or {})}
    return Episode(episode_id=f"{scene.id}_ep{index:03d}", scene_id=scene.id,
                   task=task, start_position=(x, y), start_yaw_rad=yaw_rad,
                   object_category=goal.category, goal_object_ids=goal.object_ids,
                   instance_text=instance_text, info=info)


def generate_episodes(scene: Scene, *, count: int, seed: int,
                      categories=DEFAULT_CATEGORIES, long_fraction_min: float = 1 / 3,
                      min_d0_m: float = MIN_D0_M, first_index: int = 0,
                      grid: NavGrid | None = None) -> list[Episode]:
    """``count`` ObjectNav episodes (fewer only when the house has no valid start, i.e.
    none with d0 >= ``min_d0_m``: then none), numbered from ``first_index``
    (``house_0000_ep005`` …; only the ids depend on it). ``info`` holds
    geodesic_distance_m (d0), euclidean_distance_m (start to the nearest goal view point),
    num_view_points and the house's family (:attr:`Scene.family`)."""
    check_min_d0(min_d0_m)
    grid = grid if grid is not None else build_nav_grid(scene)
    component = largest_component(grid.navigable)
    goals = category_goals(grid, scene, categories, component)
    pools = start_pools(goals, component, min_d0_m)
    if not any(pool[0].size for pool in pools):
        return []
    used: set = set()
    drawn = draw_starts(seed, pools, count, long_fraction_min,
                        lambda rng, long: _draw(rng, pools, long, used))
    return [make_episode(grid, scene, goals[g], flat, yaw, first_index + i)
            for i, (g, flat, yaw) in enumerate(drawn)]


def draw_starts(seed: int, pools, count: int, long_fraction_min: float, draw_one
                ) -> list[tuple[int, int, float]]:
    """``count`` (goal index, start cell, yaw) from ``np.random.default_rng(seed)``, in
    episode order: the first ceil(count · ``long_fraction_min``) drawn long (when any pool
    has long starts) by ``draw_one(rng, long)``, each with a yaw in (−π, π], then shuffled
    so the long ones are not all first. ObjectNav and TextNav draw the same way."""
    has_long = any(pool[1].size for pool in pools)
    n_long = math.ceil(count * long_fraction_min) if has_long else 0
    rng = np.random.default_rng(seed)
    drawn = []
    for i in range(count):
        g, flat = draw_one(rng, i < n_long)
        drawn.append((g, flat, math.pi - float(rng.uniform(0.0, 2 * math.pi))))
    return [drawn[j] for j in rng.permutation(count)]
