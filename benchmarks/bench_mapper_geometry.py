"""Benchmark of the mapper's geometric core: ``OccupancyMap.integrate`` and
``FrontierTracker.update`` (services/mapper/occupancy.py, frontiers.py).

Frames are rendered along a path through a generated house: from the first room's centre
the agent walks (habitat discrete actions, following the ground-truth geodesic field with
the planner's ``FieldFollower``) to the nearest unvisited room centre and spins there
(12 × 30°), until every room is visited or ``--max-frames`` are taken. Every frame is
rendered at 640x480 and at 320x240 and integrated into one map per resolution; frontiers
are updated after every 640x480 frame with the map's navigable cells computed outside
(``OccupancyMap.navigable``, timed on its own row). Only the mapper calls are timed, on
one core (``cv2.setNumThreads(1)``), with ``time.perf_counter``; rendering is excluded.
The last row times the full frontier step (navigable + update) 30 times on the final map.

    python benchmarks/bench_mapper_geometry.py [--seed N] [--max-frames N]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.nav.geodesic import distance_field  # noqa: E402
from hsgnav.nav.grid import NavGrid, build_nav_grid  # noqa: E402
from hsgnav.nav.motion import Pose2D, apply_action  # noqa: E402
from hsgnav.scene.generator import generate_house  # noqa: E402
from services.mapper.frontiers import FrontierTracker  # noqa: E402
from services.mapper.occupancy import OccupancyMap  # noqa: E402
from services.planner.local_planner import FieldFollower  # noqa: E402
from services.sim.camera import CameraProfile  # noqa: E402
from services.sim.world import SimWorld  # noqa: E402

RESOLUTIONS = ((640, 480), (320, 240))




def room_centres(grid: NavGrid, scene) -> list[tuple[float, float]]:
    """The navigable cell nearest each room's centroid."""
    rows, cols = np.nonzero(grid.navigable)
    xs, ys = grid.cell_centres()
    xs, ys = xs[0, cols], ys[rows, 0]
    out = []
    for room in scene.rooms:
        cx, cy = np.mean(room.polygon, axis=0)
        k = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
        out.append((float(xs[k]), float(ys[k])))
    return out


def walk(grid: NavGrid, pose: Pose2D, goal_xy: tuple[float, float], max_steps: int):
    """Poses after each action following the geodesic field to ``goal_xy``."""
    target = np.zeros(grid.shape, dtype=bool)
    target[grid.world_to_cell(*goal_xy)] = True
    follower = FieldFollower(grid, distance_field(grid, target))
    poses: list[Pose2D] = []
    while len(poses) < max_steps and math.dist((pose.x, pose.y), goal_xy) > 0.3:
        actions = follower.plan(pose)
        if not actions:
            break
        for action in actions:
            pose = apply_action(grid, pose, action)[0]
            poses.append(pose)
    return poses


def tour(scene, grid: NavGrid, max_frames: int) -> list[Pose2D]:
    """Room-to-room walk with a spin at every room centre (see module doc)."""
    centres = room_centres(grid, scene)
    pose = Pose2D(*centres[0], 0.0)
    poses, todo = [pose], centres[1:]
    while len(poses) < max_frames:
        for _ in range(12):
            pose = apply_action(grid, pose, "turn_left")[0]
            poses.append(pose)
        if not todo:
            break
        goal = min(todo, key=lambda c: math.dist(c, (pose.x, pose.y)))
        todo.remove(goal)
        steps = walk(grid, pose, goal, max_frames - len(poses))
        poses += steps
        pose = steps[-1] if steps else pose
    return poses[:max_frames]


def stats_ms(samples_s: list[float]) -> tuple[float, float]:
    ms = np.asarray(samples_s) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 90))


def run(seed: int, max_frames: int) -> None:
    scene = generate_house(seed, f"house_{seed}")
    grid = build_nav_grid(scene)
    poses = tour(scene, grid, max_frames)
    times: dict[str, list[float]] = {}
    maps: dict[tuple[int, int], OccupancyMap] = {}
    tracker = FrontierTracker()
    frontier_counts = []
    for width, height in RESOLUTIONS:
        profile = CameraProfile(width_px=width, height_px=height)
        cam, occ = profile.pinhole(), OccupancyMap()
        maps[(width, height)] = occ
        key = f"OccupancyMap.integrate {width}x{height}"
        with SimWorld(scene, profile) as world:
            for pose in poses:
                depth = world.render(pose.x, pose.y, pose.yaw_rad).depth_m
                t0 = time.perf_counter()
                occ.integrate(depth, cam, pose.x, pose.y, pose.yaw_rad)
                times.setdefault(key, []).append(time.perf_counter() - t0)
                if width != 640:
                    continue
                t0 = time.perf_counter()
                navigable = occ.navigable(tracker.settings.agent_radius_m)
                t1 = time.perf_counter()
                frontiers = tracker.update(occ, navigable)
                t2 = time.perf_counter()
                times.setdefault("OccupancyMap.navigable (640x480 map)", []).append(t1 - t0)
                times.setdefault("FrontierTracker.update (640x480 map)", []).append(t2 - t1)
                frontier_counts.append(len(frontiers))
    occ = maps[RESOLUTIONS[0]]
    final = []
    for _ in range(30):  # the full update on the final (largest) map
        t0 = time.perf_counter()
        tracker.update(occ, occ.navigable(tracker.settings.agent_radius_m))
        final.append(time.perf_counter() - t0)
    times["navigable + update, final map"] = final
    report(scene, seed, poses, times, maps, frontier_counts)


def report(scene, seed, poses, times, maps, frontier_counts) -> None:
    occ = maps[RESOLUTIONS[0]]
    print(f"house seed {seed}: {len(scene.rooms)} rooms, {len(scene.objects)} objects; "
          f"{len(poses)} frames along the tour; one core, rendering excluded\n")
    print("| call | median ms | p90 ms |")
    print("|---|---:|---:|")
    for key, samples in times.items():
        median, p90 = stats_ms(samples)
        print(f"| {key} | {median:.2f} | {p90:.2f} |")
    print()
    for (w, h), m in maps.items():
        rows, cols = m.grid.shape
        print(f"{w}x{h}: explored {m.explored_area_m2():.1f} m2, grid {rows}x{cols} cells "
              f"({rows * cols * m.cell_m ** 2:.0f} m2, {m.grid.nbytes / 1e6:.2f} MB)")
    print(f"frontiers per update: median {np.median(frontier_counts):.0f}, "
          f"max {max(frontier_counts)}, final {frontier_counts[-1]} "
          f"(final explored {occ.explored_area_m2():.1f} m2)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=7, help="generated house (7: 12 rooms)")
    parser.add_argument("--max-frames", type=int, default=1000,
                        help="cap on the tour (house 7's full tour is ~650 frames)")
    args = parser.parse_args()
    cv2.setNumThreads(1)  # one core, as the mapper's budget assumes
    run(args.seed, args.max_frames)


if __name__ == "__main__":
    main()
