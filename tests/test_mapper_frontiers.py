"""Frontiers of M_t: extraction, splitting, viewpoints, information gain and stable ids,
on hand-drawn grids with a known answer and on maps built from sim frames."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hsgnav.nav.grid import build_nav_grid
from hsgnav.scene import load_scene, parse_scene
from services.mapper.frontiers import (
    FrontierSettings,
    FrontierTracker,
    choose_viewpoint,
    choose_viewpoints,
    cluster_frontiers,
    frontier_mask,
    information_gain,
)
from services.mapper.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from services.sim.camera import CameraProfile
from services.sim.world import SimWorld
from tests.test_mapper_occupancy import spins

TWO_ROOMS = Path(__file__).parent / "data" / "two_rooms.scene.json"
CELL = 0.05


def room_with_openings(east_gap=(130, 151), west_gap=(130, 151)) -> np.ndarray:
    """A 15 m square of UNKNOWN holding a known 4 m room (rows/cols 100-179 FREE, walls of
    OCCUPIED around it). The east wall has a 1 m gap onto the unknown rest of the world;
    the west wall a 1 m gap into a closed 1 m x 1.5 m closet whose inside is UNKNOWN."""
    grid = np.zeros((300, 300), dtype=np.uint8)
    grid[99:181, 99:181] = OCCUPIED
    grid[100:180, 100:180] = FREE
    grid[124:157, 78:100] = OCCUPIED  # the closet's walls
    grid[125:156, 79:99] = UNKNOWN    # and its inside
    if east_gap:
        grid[east_gap[0]:east_gap[1], 180] = UNKNOWN
    if west_gap:
        grid[west_gap[0]:west_gap[1], 99] = UNKNOWN
    return grid


def test_frontier_mask_is_free_next_to_unknown():
    grid = np.array([[1, 1, 1, 0],
                     [1, 1, 2, 0],
                     [1, 1, 1, 1],
                     [1, 1, 1, 1]], dtype=np.uint8)
    expected = np.array([[1, 1, 1, 0],  # the grid's edge counts as unknown
                         [1, 0, 0, 0],
                         [1, 0, 0, 1],
                         [1, 1, 1, 1]], dtype=bool)
    np.testing.assert_array_equal(frontier_mask(grid), expected)


def test_small_clusters_are_noise_and_long_ones_are_split():
    grid = np.full((200, 200), FREE, dtype=np.uint8)
    grid[50, 50] = UNKNOWN              # a one-cell hole: 4 frontier cells, noise
    grid[100:102, 20:140] = UNKNOWN     # a 6 m long unknown strip
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = OCCUPIED  # no border frontier
    settings = FrontierSettings()
    clusters = cluster_frontiers(grid, settings, CELL)
    assert all(len(r) >= settings.min_cells for r, _ in clusters)
    assert not any(np.any((r == 50) & (c == 49)) for r, c in clusters)
    assert len(clusters) >= 3
    for rows, cols in clusters:
        span_m = math.hypot(np.ptp(rows), np.ptp(cols)) * CELL
        assert span_m <= settings.max_extent_m + 1e-9
    covered = np.zeros_like(grid, dtype=bool)
    for rows, cols in clusters:
        covered[rows, cols] = True
    np.testing.assert_array_equal(covered[90:110], frontier_mask(grid)[90:110])


def test_information_gain_counts_unknown_cells_until_occupied():
    settings = FrontierSettings()
    grid = np.zeros((301, 301), dtype=np.uint8)
    grid[150, 150] = FREE
    open_ig = information_gain(grid, np.array([[150, 150]]), settings, CELL)[0]
    rays, reach = settings.ig_rays, settings.sensor_range_m / CELL
    # each ray enters ~reach·(|cos| + |sin|) cells; rays share the cells near the start
    assert 0.8 * rays * reach < open_ig < rays * reach * 4 / math.pi
    rr, cc = np.mgrid[:301, :301]
    ring = np.abs(np.hypot(rr - 150, cc - 150) - 10) < 0.75
    grid[ring] = OCCUPIED
    walled_ig = information_gain(grid, np.array([[150, 150], [0, 0]]), settings, CELL)
    assert 0 < walled_ig[0] <= np.count_nonzero(np.hypot(rr - 150, cc - 150) < 10)
    assert walled_ig[1] > walled_ig[0]  # from the corner, outside the ring


def test_ig_of_an_open_room_beats_a_closet_and_viewpoints_are_near_and_navigable():
    occ = OccupancyMap.from_grid(room_with_openings())
    nav = occ.navigable(0.18)
    frontiers = FrontierTracker().update(occ, nav)
    assert len(frontiers) == 2
    east = max(frontiers, key=lambda f: f.centroid_xy_m[0])
    west = min(frontiers, key=lambda f: f.centroid_xy_m[0])
    assert east.centroid_xy_m == pytest.approx((179.5 * CELL, 140.5 * CELL))
    closet_cells = np.count_nonzero(room_with_openings()[124:157, 78:100] == UNKNOWN)
    assert 0 < west.info_gain_cells <= closet_cells
    assert east.info_gain_cells > 3 * west.info_gain_cells
    for f in frontiers:
        vr, vc = occ.world_to_cell(*f.viewpoint_xy_m)
        assert nav[vr, vc]
        assert np.min(np.hypot(f.rows - vr, f.cols - vc)) * CELL <= 1.0 + 1e-9
        # unknown cells do not block: the centroid's own (frontier) cell is navigable
        assert f.viewpoint_xy_m == pytest.approx(f.centroid_xy_m)


def test_no_viewpoint_when_nothing_navigable_is_near():
    grid = room_with_openings()
    nav = np.zeros(grid.shape, dtype=bool)
    frontiers = FrontierTracker().update(OccupancyMap.from_grid(grid), nav)
    assert frontiers and all(f.viewpoint_xy_m is None and f.info_gain_cells == 0
                             for f in frontiers)


def test_ids_persist_across_small_changes_and_growth():
    tracker = FrontierTracker()
    first = {f.centroid_xy_m[0] > 7: f.id for f in
             tracker.update(OccupancyMap.from_grid(room_with_openings()))}
    grid = room_with_openings()
    grid[135:146, 180:183] = FREE  # the agent peeked through the east gap
    grid[132:135, 99] = OCCUPIED   # and saw more of the west jamb
    second = {f.centroid_xy_m[0] > 7: f.id for f in
              tracker.update(OccupancyMap.from_grid(grid))}
    assert second == first
    # the same map after growth: padded by 80 cells on the low sides, origin shifted
    grown = np.zeros((grid.shape[0] + 80, grid.shape[1] + 80), dtype=np.uint8)
    grown[80:, 80:] = grid
    third = tracker.update(OccupancyMap.from_grid(grown, origin_cell=(-80, -80)))
    assert {f.centroid_xy_m[0] > 7: f.id for f in third} == first
    grown[99 + 80, 120 + 80:160 + 80] = UNKNOWN  # a new opening in the south wall
    fourth = tracker.update(OccupancyMap.from_grid(grown, origin_cell=(-80, -80)))
    new = [f for f in fourth if f.id not in first.values()]
    assert len(fourth) == 3 and len(new) == 1
    assert new[0].centroid_xy_m == pytest.approx((139.5 * CELL + 0.025, 100.5 * CELL))


@pytest.fixture(scope="module")
def two_rooms_map():
    scene = load_scene(TWO_ROOMS)
    profile = CameraProfile(width_px=320, height_px=240)
    occ, cam = OccupancyMap(), profile.pinhole()
    with SimWorld(scene, profile) as world:
        for x, y, yaw in spins([(1.5, 1.5)]):
            occ.integrate(world.render(x, y, yaw).depth_m, cam, x, y, yaw)
    return scene, occ


def test_a_frontier_at_the_edge_of_the_seen_area(two_rooms_map):
    scene, occ = two_rooms_map
    gt = build_nav_grid(scene)
    nav = occ.navigable()
    frontiers = FrontierTracker().update(occ, nav)
    assert frontiers
    mask = frontier_mask(occ.grid)
    for f in frontiers:
        assert mask[f.rows, f.cols].all()
    # seen through the doorway (x = 5, y in [1.5, 2.5]): a frontier inside the bedroom
    beyond = [f for f in frontiers if f.centroid_xy_m[0] > 5.1]
    assert beyond and any(f.viewpoint_xy_m is not None for f in beyond)
    for f in frontiers:
        if f.viewpoint_xy_m is not None:
            assert gt.is_navigable_xy(*f.viewpoint_xy_m)
            assert f.info_gain_cells > 0


def test_batched_viewpoints_equal_the_exact_search(two_rooms_map):
    _, occ = two_rooms_map
    settings = FrontierSettings()
    nav = occ.navigable()
    clusters = cluster_frontiers(occ.grid, settings, CELL)
    batched = choose_viewpoints(occ.grid, nav, clusters, settings, CELL)
    exact = [choose_viewpoint(occ.grid, nav, r, c, settings, CELL) for r, c in clusters]
    assert batched == exact


def test_a_closed_room_fully_observed_has_no_frontiers():
    w_m, h_m = 3.0, 2.6
    corners = [[0, 0], [w_m, 0], [w_m, h_m], [0, h_m]]
    scene = parse_scene({
        "format": "hsgnav-scene/1", "id": "closed", "wall_height_m": 2.5,
        "rooms": [{"id": "r0", "type": "bedroom", "polygon": corners}],
        "walls": [{"a": corners[k], "b": corners[(k + 1) % 4], "thickness_m": 0.1}
                  for k in range(4)],
        "objects": []})
    profile = CameraProfile()
    occ, cam = OccupancyMap(), profile.pinhole()
    tracker = FrontierTracker()
    with SimWorld(scene, profile) as world:
        for k, (x, y, yaw) in enumerate(spins([(w_m / 2, h_m / 2)])):
            occ.integrate(world.render(x, y, yaw).depth_m, cam, x, y, yaw)
            if k == 0:
                assert tracker.update(occ)  # one view leaves frontiers
    assert tracker.update(occ) == []
    interior_m2 = (w_m - 0.1) * (h_m - 0.1)  # walls are 0.1 m thick, centred on the lines
    assert np.count_nonzero(occ.grid == FREE) * CELL ** 2 == pytest.approx(interior_m2,
                                                                           rel=0.02)


def test_an_empty_map_has_no_frontiers():
    assert FrontierTracker().update(OccupancyMap()) == []
