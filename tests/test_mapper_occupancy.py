"""The occupancy map M_t: synthetic depth with a known answer, growth, and sim frames
against the ground-truth navigability grid.

Agreement rule (``agreement`` below): over the explored cells (FREE or OCCUPIED in the
map) that lie on the ground-truth grid, a cell agrees if the ground truth has the same
state (free = not obstacle) at the cell or at one of its 8 neighbours. The tolerance is
there because the ground truth marks every cell an obstacle touches, even by a
millimetre, while the map marks a surface's cell and frees the cells whose centre is in
front of it; the strict (no tolerance) figure is asserted too.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from hsgnav.geometry import PinholeCamera
from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.scene import load_scene
from hsgnav.scene.generator import generate_house
from services.mapper.occupancy import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    OccupancyMap,
    OccupancySettings,
)
from services.sim.camera import CameraProfile
from services.sim.world import SimWorld

TWO_ROOMS = Path(__file__).parent / "data" / "two_rooms.scene.json"




CAM = CameraProfile().pinhole()


def wall_depth(camera: PinholeCamera, distance_m: float) -> np.ndarray:
    """Depth of a frontal wall ``distance_m`` ahead (perpendicular to the optical axis, so
    constant depth) above a floor at z = 0, with the sensor's [min, max] range."""
    ray_y = (np.arange(camera.height_px) - camera.cy_px) / camera.fy_px
    with np.errstate(divide="ignore"):
        floor = np.where(ray_y > 0, camera.height_m / ray_y, np.inf)
    depth = np.minimum(floor, distance_m)[:, None].repeat(camera.width_px, axis=1)
    depth[(depth < camera.min_depth_m) | (depth > camera.max_depth_m)] = 0.0
    return depth.astype(np.float32)


def state_at(occ: OccupancyMap, x: float, y: float) -> int:
    r, c = occ.world_to_cell(x, y)
    return int(occ.grid[r, c]) if occ.in_bounds(r, c) else UNKNOWN


def agreement(occ: OccupancyMap, gt: NavGrid) -> tuple[float, float, int]:
    """(strict, with one cell of tolerance, explored cells compared); see module doc."""
    g0 = (round(gt.origin_xy[1] / gt.cell_m), round(gt.origin_xy[0] / gt.cell_m))
    rr, cc = np.nonzero(occ.grid)
    gr, gc = rr + occ.origin_cell[0] - g0[0], cc + occ.origin_cell[1] - g0[1]
    inside = (gr >= 0) & (gr < gt.shape[0]) & (gc >= 0) & (gc < gt.shape[1])
    state, gr, gc = occ.grid[rr[inside], cc[inside]], gr[inside], gc[inside]
    occupied = state == OCCUPIED
    strict = np.where(occupied, gt.obstacle[gr, gc], ~gt.obstacle[gr, gc])
    near_obstacle = ndimage.binary_dilation(gt.obstacle, np.ones((3, 3), bool))
    near_free = ndimage.binary_dilation(~gt.obstacle, np.ones((3, 3), bool))
    tolerant = np.where(occupied, near_obstacle[gr, gc], near_free[gr, gc])
    return float(strict.mean()), float(tolerant.mean()), int(len(state))


# -- synthetic depth ---------------------------------------------------------------------


def test_frontal_wall_on_a_cell_edge():
    occ = OccupancyMap()
    occ.integrate(wall_depth(CAM, 3.0), CAM, 1.0, 2.0, 0.0)  # wall face at x = 4.0
    for y in (1.0, 2.0, 3.0):  # across the field of view (±2.47 m at the wall)
        assert state_at(occ, 4.025, y) == OCCUPIED
        assert state_at(occ, 4.075, y) == UNKNOWN  # behind the wall
        x_in_view = 1.0 + abs(y - 2.0) / math.tan(math.radians(37))
        assert all(state_at(occ, x, y) == FREE for x in np.arange(x_in_view, 3.99, 0.05))
    assert state_at(occ, 0.9, 2.0) == UNKNOWN  # behind the camera
    assert state_at(occ, 4.025, 4.6) == UNKNOWN  # outside the field of view
    # the fan is a cone of half-angle HFOV / 2 = 39.5 deg
    assert state_at(occ, 3.0, 2.0 + 2.0 * math.tan(math.radians(37))) == FREE
    assert state_at(occ, 3.0, 2.0 + 2.0 * math.tan(math.radians(42))) == UNKNOWN


def test_wall_inside_a_cell_and_a_turned_camera():
    occ = OccupancyMap()
    occ.integrate(wall_depth(CAM, 2.52), CAM, 2.0, 1.0, math.pi / 2)  # facing +y: y = 3.52
    assert state_at(occ, 2.0, 3.525) == OCCUPIED
    assert state_at(occ, 2.0, 3.475) == FREE
    assert state_at(occ, 2.0, 3.575) == UNKNOWN
    rows, cols = np.nonzero(occ.grid == OCCUPIED)
    ys = {occ.cell_to_world(r, c)[1] for r, c in zip(rows, cols, strict=True)}
    assert np.allclose(list(ys), 3.525)  # one straight line of cells


def test_a_wall_nearer_than_the_depth_minimum_adds_nothing():
    occ = OccupancyMap()
    assert CAM.min_depth_m == 0.5
    window = occ.integrate(wall_depth(CAM, 0.3), CAM, 0.0, 0.0, 0.0)  # every reading is 0
    assert window[0] == window[1]
    assert not occ.grid.any()


def test_above_band_points_neither_block_nor_free():
    # only the upper half sees something (a shelf at 2 m, above the agent); the floor
    # rows see nothing, which means "too near" there, so the column adds no free space
    depth = wall_depth(CAM, 2.0)
    depth[int(CAM.cy_px) - 40:] = 0.0      # rows seeing z > 1.08 m at 2 m only
    assert CAM.height_m + 2.0 * 40 / CAM.fy_px > OccupancySettings().obstacle_max_height_m
    occ = OccupancyMap()
    occ.integrate(depth, CAM, 0.0, 0.0, 0.0)
    assert not (occ.grid == OCCUPIED).any()
    assert not (occ.grid == FREE).any()


def test_changed_window_covers_every_change_and_repeats_change_nothing():
    occ = OccupancyMap()
    occ.integrate(wall_depth(CAM, 3.0), CAM, 1.0, 2.0, 0.0)
    before, origin = occ.grid.copy(), occ.origin_cell
    r0, r1, c0, c1 = occ.integrate(wall_depth(CAM, 2.0), CAM, 1.0, 2.0, math.pi / 2)
    assert occ.origin_cell == origin
    changed = np.argwhere(before != occ.grid)
    assert len(changed)
    assert changed[:, 0].min() == r0 and changed[:, 0].max() == r1 - 1
    assert changed[:, 1].min() == c0 and changed[:, 1].max() == c1 - 1
    window = occ.integrate(wall_depth(CAM, 2.0), CAM, 1.0, 2.0, math.pi / 2)
    assert window[0] == window[1]


def test_growth_keeps_cells_in_place_and_memory_bounded():
    settings = OccupancySettings()
    occ = OccupancyMap(settings)
    occ.integrate(wall_depth(CAM, 3.0), CAM, 1.0, 2.0, 0.0)
    chunk = round(settings.chunk_m / settings.cell_m)
    snapshot = {occ.cell_to_world(r, c): occ.grid[r, c] for r, c in np.argwhere(occ.grid > 0)}
    origin0 = occ.origin_xy
    poses = [(-8.0, 2.0, math.pi), (1.0, -9.0, -math.pi / 2), (12.0, 7.0, math.pi / 4)]
    for x, y, yaw in poses:
        occ.integrate(wall_depth(CAM, 3.0), CAM, x, y, yaw)
    assert occ.origin_xy != origin0
    shift = np.subtract(origin0, occ.origin_xy) / settings.chunk_m  # whole chunks
    np.testing.assert_allclose(shift, np.round(shift), atol=1e-9)
    assert occ.grid.shape[0] % chunk == 0 and occ.grid.shape[1] % chunk == 0
    for (x, y), state in snapshot.items():  # world coordinates preserved
        assert state_at(occ, x, y) == state
    rows, cols = np.nonzero(occ.grid)
    extent = np.array([rows.max() - rows.min() + 1, cols.max() - cols.min() + 1])
    assert np.all(np.array(occ.grid.shape) <= extent + 2 * chunk)
    assert np.all(np.array(occ.grid.shape) >= extent)


def test_navigable_matches_the_edt_clearance_rule():
    rng = np.random.default_rng(3)
    grid = rng.choice([UNKNOWN, FREE, OCCUPIED], size=(90, 70), p=[0.2, 0.79, 0.01])
    occ = OccupancyMap.from_grid(grid.astype(np.uint8), origin_cell=(-20, 30))
    for radius_m in (0.18, 0.1, 0.25):
        clearance_m = ndimage.distance_transform_edt(grid != OCCUPIED) * 0.05 - 0.025
        expected = (grid == FREE) & (clearance_m >= radius_m - 1e-9)
        np.testing.assert_array_equal(occ.navigable(radius_m), expected)
    nav = occ.to_navgrid(0.18)
    assert nav.origin_xy == pytest.approx((1.5, -1.0))
    np.testing.assert_array_equal(nav.obstacle, grid == OCCUPIED)
    np.testing.assert_array_equal(nav.navigable, occ.navigable(0.18))
    assert nav.world_to_cell(1.52, -0.97) == occ.world_to_cell(1.52, -0.97) == (0, 0)


def test_an_empty_map_answers_every_query():
    occ = OccupancyMap()
    assert occ.grid.shape == (0, 0) and occ.explored_area_m2() == 0.0
    assert occ.navigable().shape == (0, 0)
    assert occ.to_navgrid().shape == (0, 0)
    assert not occ.in_bounds(*occ.world_to_cell(0.0, 0.0))


def test_frames_and_explored_area():
    occ = OccupancyMap.from_grid(np.array([[0, 1], [2, 1]], np.uint8), origin_cell=(4, -2))
    assert occ.origin_xy == pytest.approx((-0.1, 0.2))
    assert occ.cell_to_world(1, 1) == pytest.approx((-0.025, 0.275))
    assert occ.world_to_cell(-0.025, 0.275) == (1, 1)
    assert occ.in_bounds(1, 1) and not occ.in_bounds(2, 0)
    assert occ.explored_area_m2() == pytest.approx(3 * 0.0025)


# -- sim frames against ground truth -----------------------------------------------------


def spins(points_xy, n_yaw: int = 12):
    return [(x, y, 2 * math.pi * k / n_yaw) for x, y in points_xy for k in range(n_yaw)]


def map_scene(scene, poses, profile: CameraProfile,
              settings: OccupancySettings | None = None) -> OccupancyMap:
    occ, cam = OccupancyMap(settings or OccupancySettings()), profile.pinhole()
    with SimWorld(scene, profile) as world:
        for x, y, yaw in poses:
            occ.integrate(world.render(x, y, yaw).depth_m, cam, x, y, yaw)
    return occ


def room_centres(gt: NavGrid, scene) -> list[tuple[float, float]]:
    """The navigable cell nearest each room's centroid."""
    rows, cols = np.nonzero(gt.navigable)
    xs, ys = gt.cell_centres()
    xs, ys = xs[0, cols], ys[rows, 0]
    out = []
    for room in scene.rooms:
        cx, cy = np.mean(room.polygon, axis=0)
        k = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
        out.append((float(xs[k]), float(ys[k])))
    return out


def test_two_rooms_agrees_with_ground_truth():
    scene = load_scene(TWO_ROOMS)
    gt = build_nav_grid(scene)
    occ = map_scene(scene, spins([(2.0, 1.8), (6.5, 2.0)]), CameraProfile())
    strict, tolerant, n = agreement(occ, gt)
    print(f"two_rooms: {n} explored cells, agreement strict {strict:.4f}, "
          f"1-cell tolerance {tolerant:.4f}")
    assert tolerant >= 0.98 and strict >= 0.95
    in_rooms_free = ~gt.obstacle
    assert n * 0.0025 >= 0.8 * in_rooms_free.sum() * 0.0025  # most of the house is explored


def test_generated_house_agrees_with_ground_truth():
    scene = generate_house(3, "house_test")
    gt = build_nav_grid(scene)
    points = room_centres(gt, scene)
    occ = map_scene(scene, spins(points, n_yaw=8), CameraProfile(width_px=320, height_px=240))
    strict, tolerant, n = agreement(occ, gt)
    print(f"house 3 ({len(scene.rooms)} rooms): {n} explored cells, agreement strict "
          f"{strict:.4f}, 1-cell tolerance {tolerant:.4f}")
    assert tolerant >= 0.97 and strict >= 0.95
    for x, y in points:  # the agent's own cells are mapped free
        assert state_at(occ, x, y) == FREE


def test_a_worktop_overhanging_at_the_agents_height_is_mapped_as_an_obstacle():
    """A kitchen island as the generator makes it: body up to 0.878 m, worktop 0.878-0.918 m
    overhanging the body by 0.2 m on one side. The worktop meets the agent's band (0.1,
    0.88 m) by 2 mm, so it blocks in the simulator, but from the camera at 0.88 m only its
    front face shows, above 0.875 m: mapped with a band ending at the agent's height the
    overhang was FREE, and agents turned in place beside such islands (seed 400,
    house_0000_ep005: 500 steps in a 1 m pocket, every agent)."""
    from hsgnav.scene.model import parse_scene

    scene = parse_scene({
        "format": "hsgnav-scene/1", "id": "island", "wall_height_m": 2.5,
        "rooms": [{"id": "r0", "type": "kitchen", "polygon": [[0, 0], [5, 0], [5, 3], [0, 3]]}],
        "walls": [{"a": [0, 0], "b": [5, 0], "thickness_m": 0.1},
                  {"a": [5, 0], "b": [5, 3], "thickness_m": 0.1},
                  {"a": [5, 3], "b": [0, 3], "thickness_m": 0.1},
                  {"a": [0, 3], "b": [0, 0], "thickness_m": 0.1}],
        "objects": [{"id": "o0", "category": "kitchen_island", "room": "r0",
                     "position": [2.5, 1.6, 0.46], "yaw_rad": 0.0, "size": [1.271, 0.853, 0.916],
                     "color_rgb": [0.12, 0.12, 0.13],
                     "parts": [{"shape": "box", "offset": [0, 0.15, -0.02],
                                "size": [1.171, 0.553, 0.876], "color_rgb": [0.12, 0.12, 0.13]},
                               {"shape": "box", "offset": [0, 0, 0.438],
                                "size": [1.271, 0.853, 0.04], "color_rgb": [0.9, 0.89, 0.86]}]}]},
                        source="island")
    gt = build_nav_grid(scene)
    # the worktop spans y 1.17-2.03, the body y 1.47-2.03: the overhang is y 1.17-1.47
    under = [(2.5, y) for y in np.arange(1.175, 1.45, 0.05)]
    assert all(gt.obstacle[gt.world_to_cell(x, y)] for x, y in under)
    poses = [(x, 0.45, math.pi / 2) for x in (2.0, 2.5, 3.0)]   # facing the overhang side
    profile = CameraProfile(width_px=320, height_px=240)
    new = map_scene(scene, poses, profile)
    assert state_at(new, *under[0]) == OCCUPIED                   # the worktop's front face
    assert not any(state_at(new, x, y) == FREE for x, y in under)
    old = map_scene(scene, poses, profile, OccupancySettings(obstacle_max_height_m=0.88))
    assert all(state_at(old, x, y) == FREE for x, y in under[:-1])   # up to the body's face


def test_a_pose_kilometres_away_is_refused_before_the_map_grows_to_it():
    """issue 26: a frame at (9 km, 9 km) once asked for a 180k x 180k grid."""
    occ = OccupancyMap()
    occ.integrate(wall_depth(CAM, 3.0), CAM, 1.0, 2.0, 0.0)
    before = occ.grid.copy()
    with pytest.raises(ValueError, match="pose: the map would grow to"):
        occ.integrate(wall_depth(CAM, 3.0), CAM, 9000.0, 9000.0, 0.0)
    assert np.array_equal(occ.grid, before)
