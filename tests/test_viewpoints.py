"""View points: navigable cells within 1 m of an object that can see it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

from hsgnav.nav.grid import build_nav_grid
from hsgnav.nav.viewpoints import footprint_mask, goal_view_points, object_view_points
from tests.nav_houses import box_object, empty_room, two_rooms


def _cells_xy(grid, mask):
    xs, ys = grid.cell_centres()
    rows, cols = np.nonzero(mask)
    return xs[0, cols], ys[rows, 0]


def test_bed_view_points_lie_in_the_bedroom_within_a_metre_of_the_bed():
    scene = two_rooms()
    grid = build_nav_grid(scene)
    vp = object_view_points(grid, scene, "o2")
    assert vp.any() and not np.any(vp & ~grid.navigable)
    x, y = _cells_xy(grid, vp)
    assert x.min() > 5.05 and x.min() == pytest.approx(6.0, abs=2 * grid.cell_m)
    gap = np.hypot(np.maximum(np.maximum(7.0 - x, x - 8.6), 0),
                   np.maximum(np.maximum(1.0 - y, y - 3.0), 0))  # to the bed's rectangle
    assert gap.max() <= 1.0 + grid.cell_m
    assert vp[grid.world_to_cell(6.5, 2.0)]


def test_view_points_accept_an_object_or_its_id():
    scene = two_rooms()
    grid = build_nav_grid(scene)
    by_id = object_view_points(grid, scene, "o0")
    assert np.array_equal(by_id, object_view_points(grid, scene, scene.object_by_id("o0")))
    union = goal_view_points(grid, scene, ["o0", "o2"])
    assert np.array_equal(union, by_id | object_view_points(grid, scene, "o2"))


def test_a_wall_hides_an_object_from_the_other_side():
    scene = two_rooms()
    plant = box_object("o9", "plant", "r1", (5.4, 0.5), (0.3, 0.3, 0.6))
    scene = dataclasses.replace(scene, objects=scene.objects + (plant,))
    grid = build_nav_grid(scene)
    vp = object_view_points(grid, scene, "o9")
    behind = grid.world_to_cell(4.7, 0.5)
    assert grid.navigable[behind] and not vp[behind]  # 0.55 m away, through the wall
    assert vp[grid.world_to_cell(5.7, 1.0)]
    x, _ = _cells_xy(grid, vp)
    assert x.min() > 4.95 - 0.3  # only doorway cells on the living-room side, if any


@pytest.mark.parametrize("height_m, hidden", [(2.0, True), (0.5, False)])
def test_only_objects_taller_than_camera_and_target_occlude(height_m, hidden):
    target = box_object("o0", "tv_monitor", "r0", (5.0, 3.0), (0.4, 0.4, 0.5))
    screen = box_object("o1", "wardrobe", "r0", (5.0, 3.6), (1.6, 0.2, height_m))
    scene = empty_room(10.0, 6.0, objects=[target, screen])
    grid = build_nav_grid(scene)
    vp = object_view_points(grid, scene, "o0")
    behind = grid.world_to_cell(5.0, 4.0)
    assert grid.navigable[behind]
    assert vp[behind] != hidden
    assert vp[grid.world_to_cell(5.0, 2.2)]


def test_view_points_respect_max_distance():
    scene = empty_room(10.0, 6.0, objects=[box_object("o0", "chair", "r0", (5.0, 3.0),
                                                      (0.5, 0.5, 0.9))])
    grid = build_nav_grid(scene)
    near = object_view_points(grid, scene, "o0", max_distance_m=0.5)
    far = object_view_points(grid, scene, "o0")
    assert near.sum() < far.sum() and not np.any(near & ~far)
    dist_m = ndimage.distance_transform_edt(~footprint_mask(grid, scene.objects[0])) * 0.05
    assert dist_m[far].max() <= 1.0 + 1e-9 and dist_m[near].max() <= 0.5 + 1e-9
