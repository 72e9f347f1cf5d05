"""The navigability grid: rasterization of walls, objects and rooms, and inflation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.scene.model import Part, Room, Scene, Wall
from tests.nav_houses import box_object, empty_room, two_rooms


@pytest.fixture(scope="module")
def grid() -> NavGrid:
    return build_nav_grid(two_rooms())


def _segment_rect_distance_m(px, py, wall: Wall) -> np.ndarray:
    """Distance from points to a wall slab (butt-ended rectangle)."""
    (ax, ay), (bx, by) = wall.a, wall.b
    length = math.hypot(bx - ax, by - ay)
    ux, uy = (bx - ax) / length, (by - ay) / length
    u = (px - ax) * ux + (py - ay) * uy
    v = -(px - ax) * uy + (py - ay) * ux
    du = np.maximum(np.maximum(-u, u - length), 0.0)
    dv = np.maximum(np.abs(v) - wall.thickness_m / 2, 0.0)
    return np.hypot(du, dv)


def test_cell_and_world_coordinates_round_trip(grid):
    row, col = grid.world_to_cell(1.5, 1.5)
    x, y = grid.cell_to_world(row, col)
    assert abs(x - 1.5) <= grid.cell_m / 2 + 1e-9 and abs(y - 1.5) <= grid.cell_m / 2 + 1e-9
    assert grid.world_to_cell(x, y) == (row, col)
    assert grid.cell_to_world(0, 0) == pytest.approx(
        (grid.origin_xy[0] + grid.cell_m / 2, grid.origin_xy[1] + grid.cell_m / 2))
    assert not grid.in_bounds(-1, 0) and not grid.in_bounds(0, grid.shape[1])
    assert not grid.is_navigable_xy(-100.0, 0.0)


def test_grid_covers_the_scene_with_its_margin(grid):
    assert grid.origin_xy == pytest.approx((-0.55, -0.55))
    assert grid.shape == (math.ceil(5.1 / 0.05), math.ceil(10.1 / 0.05))
    assert grid.obstacle.shape == grid.navigable.shape and grid.navigable.dtype == bool


def test_episode_start_is_navigable_and_walls_are_obstacles(grid):
    assert grid.is_navigable_xy(1.5, 1.5)
    assert grid.is_navigable_xy(5.0, 2.0)  # the doorway's middle
    for x, y in [(5.0, 1.0), (5.0, 3.0), (0.0, 2.0), (4.5, 4.0)]:
        assert grid.obstacle[grid.world_to_cell(x, y)]
    assert grid.obstacle[grid.world_to_cell(-0.3, 2.0)]  # outside every room
    assert not grid.is_navigable_xy(5.0, 1.6)  # within the radius of the door jamb
    assert not grid.is_navigable_xy(0.1, 2.0)


def test_navigable_cells_keep_the_agent_radius_from_walls_and_the_bed(grid):
    scene = two_rooms()
    xs, ys = grid.cell_centres()
    rows, cols = np.nonzero(grid.navigable)
    px, py = xs[0, cols], ys[rows, 0]
    for wall in scene.walls:
        assert _segment_rect_distance_m(px, py, wall).min() >= 0.18 - 0.005
    bed = Wall((7.8, 1.0), (7.8, 3.0), 1.6)  # the bed's footprint as a slab
    assert _segment_rect_distance_m(px, py, bed).min() >= 0.18 - 0.005
    assert grid.obstacle[grid.world_to_cell(7.8, 2.0)]


def test_inflation_is_tight_to_within_a_cell(grid):
    row, _ = grid.world_to_cell(2.0, 2.0)
    xs = grid.cell_centres()[0][0, grid.navigable[row]]
    assert 0.05 + 0.18 <= xs.min() <= 0.05 + 0.18 + 2 * grid.cell_m


def test_only_parts_within_the_agent_height_band_block():
    parts = (Part("box", (0.0, 0.0, 0.0), (1.0, 1.0, 0.1), (0.5, 0.5, 0.5)),)
    shelf = box_object("o0", "shelf", "r0", (2.0, 2.0), (1.0, 1.0, 0.1), z_lo_m=1.2)
    rug = box_object("o1", "rug", "r0", (5.0, 2.0), (1.0, 1.0, 0.02))
    table = box_object("o2", "table", "r0", (8.0, 2.0), (1.0, 1.0, 0.75))
    top_only = box_object("o3", "lamp", "r0", (5.0, 4.5), (1.0, 1.0, 0.1), z_lo_m=0.8,
                          parts=parts)
    grid = build_nav_grid(empty_room(objects=[shelf, rug, table, top_only]))
    assert grid.is_navigable_xy(2.0, 2.0)
    assert grid.is_navigable_xy(5.0, 2.0)
    assert grid.obstacle[grid.world_to_cell(8.0, 2.0)]
    assert grid.obstacle[grid.world_to_cell(5.0, 4.5)]  # 0.8–0.9 m meets the band


def test_thin_parts_and_rotated_boxes_rasterize_conservatively():
    leg = box_object("o0", "table", "r0", (2.013, 2.013), (0.02, 0.02, 0.7),
                     parts=(Part("cylinder", (0.0, 0.0, 0.0), (0.02, 0.02, 0.7), (0, 0, 0)),))
    diamond = box_object("o1", "box", "r0", (6.0, 3.0), (1.0, 1.0, 0.5),
                         yaw_rad=math.pi / 4)
    grid = build_nav_grid(empty_room(objects=[leg, diamond]))
    assert grid.obstacle[grid.world_to_cell(2.013, 2.013)]
    assert grid.obstacle[grid.world_to_cell(6.0, 3.0 + 0.68)]  # near the top corner
    corner_gap = grid.world_to_cell(6.0 + 0.45, 3.0 + 0.45)  # inside the AABB, outside
    assert not grid.obstacle[corner_gap]


def test_rooms_sharing_an_edge_without_a_wall_are_one_open_space():
    a = Room("r0", "kitchen", ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)))
    b = Room("r1", "living_room", ((4.0, 0.0), (8.0, 0.0), (8.0, 4.0), (4.0, 4.0)))
    corners = [(0.0, 0.0), (8.0, 0.0), (8.0, 4.0), (0.0, 4.0)]
    walls = tuple(Wall(p, q, 0.1) for p, q in zip(corners, corners[1:] + corners[:1],
                                                   strict=True))
    grid = build_nav_grid(Scene("open", 2.5, (a, b), walls, ()))
    row, _ = grid.world_to_cell(0.0, 2.0)
    c0, c1 = grid.world_to_cell(0.5, 2.0)[1], grid.world_to_cell(7.5, 2.0)[1]
    assert grid.navigable[row, c0:c1 + 1].all()
