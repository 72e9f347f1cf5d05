"""Geodesic distances by FMM: accuracy, obstacles, and the edge cases of skfmm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsgnav.nav.geodesic import distance_field, geodesic_between, geodesic_distance_xy
from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.nav.viewpoints import object_view_points
from hsgnav.scene.model import Room, Scene, Wall
from tests.nav_houses import empty_room, two_rooms


@pytest.fixture(scope="module")
def two_rooms_grid() -> NavGrid:
    return build_nav_grid(two_rooms())


@pytest.mark.parametrize("a, b", [((1.0, 1.0), (8.0, 4.0)), ((1.0, 1.0), (9.0, 1.0)),
                                  ((2.0, 5.0), (8.0, 0.5)), ((5.0, 3.0), (5.5, 3.3))])
def test_straight_line_in_an_empty_room_is_within_2_percent_plus_a_cell(a, b):
    grid = build_nav_grid(empty_room(10.0, 6.0))
    euclid = math.dist(grid.cell_to_world(*grid.world_to_cell(*a)),
                       grid.cell_to_world(*grid.world_to_cell(*b)))
    assert abs(geodesic_between(grid, a, b) - euclid) <= 0.02 * euclid + grid.cell_m


def test_field_is_zero_on_targets_and_one_cell_next_to_them(two_rooms_grid):
    grid = two_rooms_grid
    row, col = grid.world_to_cell(2.0, 2.0)
    target = np.zeros(grid.shape, dtype=bool)
    target[row, col] = True
    field = distance_field(grid, target)
    assert field.dtype == np.float32
    assert field[row, col] == 0.0
    assert field[row, col + 1] == pytest.approx(grid.cell_m, abs=1e-6)
    assert field[row + 1, col] == pytest.approx(grid.cell_m, abs=1e-6)
    assert np.all(np.isinf(field[~grid.navigable]))


def test_field_is_one_lipschitz_between_neighbour_cells(two_rooms_grid):
    grid = two_rooms_grid
    field = distance_field(grid, object_view_points(grid, two_rooms(), "o2"))
    both = np.isfinite(field[:, 1:]) & np.isfinite(field[:, :-1])
    step = np.abs(field[:, 1:][both] - field[:, :-1][both])
    assert step.max() <= grid.cell_m * 1.001


def test_two_rooms_start_to_bed_matches_the_file_and_goes_through_the_door(two_rooms_grid):
    grid = two_rooms_grid
    view_points = object_view_points(grid, two_rooms(), "o2")
    d0 = geodesic_distance_xy(grid, distance_field(grid, view_points), 1.5, 1.5)
    assert d0 == pytest.approx(4.9, abs=0.5)  # the episode file's informative value
    assert 4.4 < d0 < 4.7  # measured 4.54: to x ≈ 6.0 via the doorway at y ≈ 1.7
    # Below the doorway the wall forces a detour up to y ≈ 1.725 (jamb + radius) and back.
    detour = geodesic_between(grid, (4.0, 0.5), (6.0, 0.5))
    assert detour >= 2 * math.hypot(1.0, 1.725 - 0.5) - 0.05 > 2.0 + 1.0
    assert geodesic_between(grid, (4.0, 0.5), (6.0, 0.5)) == pytest.approx(
        geodesic_between(grid, (6.0, 0.5), (4.0, 0.5)), abs=2 * grid.cell_m)


def test_unreachable_and_off_grid_points_are_infinite(two_rooms_grid):
    grid = two_rooms_grid
    assert math.isinf(geodesic_between(grid, (1.5, 1.5), (5.0, 1.0)))  # target in a wall
    assert math.isinf(geodesic_between(grid, (5.0, 1.0), (1.5, 1.5)))  # start in a wall
    assert math.isinf(geodesic_between(grid, (-50.0, 0.0), (1.5, 1.5)))
    field = distance_field(grid, np.zeros(grid.shape, dtype=bool))
    assert np.all(np.isinf(field))
    field = distance_field(grid, grid.obstacle)  # a mask that touches no navigable cell
    assert np.all(np.isinf(field))


def test_a_closed_room_is_unreachable_from_the_other():
    rooms = (Room("r0", "a", ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))),
             Room("r1", "b", ((4.0, 0.0), (8.0, 0.0), (8.0, 4.0), (4.0, 4.0))))
    corners = [(0.0, 0.0), (8.0, 0.0), (8.0, 4.0), (0.0, 4.0)]
    walls = [Wall(p, q, 0.1) for p, q in zip(corners, corners[1:] + corners[:1], strict=True)]
    walls.append(Wall((4.0, 0.0), (4.0, 4.0), 0.1))
    grid = build_nav_grid(Scene("closed", 2.5, rooms, tuple(walls), ()))
    assert math.isinf(geodesic_between(grid, (1.0, 1.0), (6.0, 1.0)))
    assert geodesic_between(grid, (6.0, 3.0), (6.0, 1.0)) == pytest.approx(2.0, abs=0.06)


def _hand_grid(navigable: np.ndarray) -> NavGrid:
    return NavGrid((0.0, 0.0), 0.05, ~navigable, navigable, 0.18)


def test_isolated_target_cells_get_zero_and_the_rest_infinity():
    navigable = np.zeros((7, 7), dtype=bool)
    navigable[3, 3] = True  # a lone navigable cell
    target = navigable.copy()
    field = distance_field(_hand_grid(navigable), target)
    assert field[3, 3] == 0.0 and np.isinf(field).sum() == 48


def test_an_isolated_target_component_does_not_spoil_a_reachable_one():
    navigable = np.zeros((9, 12), dtype=bool)
    navigable[1:8, 1:6] = True   # the component with a reachable target
    navigable[4, 9] = True       # an isolated target cell
    navigable[1:3, 8:11] = True  # a component without any target
    target = np.zeros_like(navigable)
    target[4, 1] = target[4, 9] = True
    field = distance_field(_hand_grid(navigable), target)
    assert field[4, 9] == 0.0 and field[4, 1] == 0.0
    assert field[4, 5] == pytest.approx(4 * 0.05, abs=0.01)
    assert np.all(np.isinf(field[1:3, 8:11]))
    assert np.all(np.isfinite(field[1:8, 1:6]))


def test_a_target_filling_its_component_is_all_zero():
    navigable = np.zeros((5, 5), dtype=bool)
    navigable[1:4, 1:4] = True
    field = distance_field(_hand_grid(navigable), navigable)
    assert np.all(field[navigable] == 0.0) and np.all(np.isinf(field[~navigable]))
