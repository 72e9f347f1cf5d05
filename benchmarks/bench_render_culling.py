"""Would the tiny renderer be faster if the bodies outside the camera's view were hidden?

    python benchmarks/bench_render_culling.py SCENE.json [SCENE.json ...] [--poses 60]
        [--size 320x240]

Session 22 asked it to make episodes faster with identical frames: the sim's render is the
largest part of a step. For each scene, random poses on the floor (seed 0) whose frame has
a depth reading on at least half its pixels, and per pose, median ms of

- ``plain``: :meth:`SimWorld.render` as the sim calls it;
- ``culled``: the same after moving every body whose bounding box lies wholly outside the
  horizontal field of view (widened by 3 degrees each side) far away, and back after the
  render; the frames are compared with the plain ones, pixel for pixel;
- ``nothing``: ``getCameraImage`` with every body far away (what clearing, reading back and
  the per-body overhead cost on their own).

The answer on the benchmark's houses was no (session 22): the culled render is slower,
because moving bodies costs more than the bodies outside the view cost the renderer (a
few ms for all of them); the time goes to the pixels of what is in view.
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

import pybullet as p  # noqa: E402

from hsgnav.scene.model import load_scene  # noqa: E402
from services.sim.camera import CameraProfile  # noqa: E402
from services.sim.world import Frame, SimWorld  # noqa: E402

AWAY = (1.0e4, 1.0e4, -1.0e4)
MARGIN_RAD = math.radians(3.0)


def body_boxes(world: SimWorld) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Every body's axis-aligned box (over its base and links)."""
    client = world.client_id
    out = {}
    for body in range(p.getNumBodies(physicsClientId=client)):
        links = range(-1, p.getNumJoints(body, physicsClientId=client))
        boxes = [p.getAABB(body, link, physicsClientId=client) for link in links]
        out[body] = (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))
    return out


def outside_view(box: tuple[np.ndarray, np.ndarray], x: float, y: float, yaw: float,
                 half_fov_rad: float) -> bool:
    """Whether all four corners of the box's footprint lie beyond one side of the view."""
    lo, hi = box
    corners = [(cx, cy) for cx in (lo[0], hi[0]) for cy in (lo[1], hi[1])]
    for side in (1.0, -1.0):
        edge = yaw + side * (half_fov_rad + MARGIN_RAD)
        nx, ny = math.cos(edge + side * math.pi / 2), math.sin(edge + side * math.pi / 2)
        if all((cx - x) * nx + (cy - y) * ny > 0 for cx, cy in corners):
            return True
    return False


def same(a: Frame, b: Frame) -> bool:
    return (np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_m, b.depth_m)
            and np.array_equal(a.instance_id, b.instance_id))


def measure(scene_path: Path, n_poses: int, width: int, height: int) -> dict:
    scene = load_scene(scene_path)
    camera = CameraProfile(width_px=width, height_px=height)
    with SimWorld(scene, camera) as world:
        client = world.client_id
        boxes = body_boxes(world)
        home = {b: p.getBasePositionAndOrientation(b, physicsClientId=client) for b in boxes}
        half_fov = math.radians(camera.hfov_deg) / 2
        x0, y0, x1, y1 = scene.bounds_xy()
        rng = random.Random(0)
        poses = []
        while len(poses) < n_poses:
            pose = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(0.0, 2 * math.pi))
            if (world.render(*pose).depth_m > 0).mean() > 0.5:
                poses.append(pose)
        plain, culled, hidden, identical = [], [], [], 0
        for pose in poses:
            t = time.perf_counter()
            frame = world.render(*pose)
            plain.append(time.perf_counter() - t)
            t = time.perf_counter()
            away = [b for b, box in boxes.items() if outside_view(box, *pose, half_fov)]
            for b in away:
                p.resetBasePositionAndOrientation(b, AWAY, (0, 0, 0, 1), physicsClientId=client)
            other = world.render(*pose)
            for b in away:
                p.resetBasePositionAndOrientation(b, *home[b], physicsClientId=client)
            culled.append(time.perf_counter() - t)
            hidden.append(len(away))
            identical += same(frame, other)
        for b in boxes:
            p.resetBasePositionAndOrientation(b, AWAY, (0, 0, 0, 1), physicsClientId=client)
        nothing = []
        for pose in poses:
            t = time.perf_counter()
            world.render(*pose)
            nothing.append(time.perf_counter() - t)
    return {"scene": scene_path.name, "bodies": len(boxes), "hidden": statistics.median(hidden),
            "plain": 1e3 * statistics.median(plain), "culled": 1e3 * statistics.median(culled),
            "nothing": 1e3 * statistics.median(nothing), "identical": identical,
            "poses": len(poses)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+", type=Path)
    ap.add_argument("--poses", type=int, default=60)
    ap.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    print("| scene | bodies | hidden (median) | plain ms | culled ms | nothing in view ms "
          "| identical frames |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for path in args.scenes:
        r = measure(path, args.poses, width, height)
        print(f"| {r['scene']} | {r['bodies']} | {r['hidden']:.0f} | {r['plain']:.1f} | "
              f"{r['culled']:.1f} | {r['nothing']:.1f} | {r['identical']} of {r['poses']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
