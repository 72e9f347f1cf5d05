"""Render-time benchmark of :class:`services.sim.world.SimWorld`.

Renders a fixed set of agent poses on two scenes, the small ``two_rooms`` example and a
denser generated house (15 m x 12 m, nine rooms, ~60 multi-part objects), at 640x480
(the ObjectNav camera) and 320x240, and prints a markdown table of median and p90 wall
time per ``render()`` call (RGB + metric depth + instance ids, numpy post-processing
included). A second table splits the 640x480 time into pybullet's ``getCameraImage``
(with and without ``ER_NO_SEGMENTATION_MASK``) and our post-processing.

    python benchmarks/bench_render.py [--repeats N] [--renderer tiny|egl]
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

import pybullet as p  # noqa: E402

from hsgnav.scene.model import Scene, load_scene, parse_scene  # noqa: E402
from services.sim.camera import CameraProfile  # noqa: E402
from services.sim.world import RenderSettings, SimWorld  # noqa: E402

TWO_ROOMS = ROOT / "tests" / "data" / "two_rooms.scene.json"

# -- a denser house -------------------------------------------------------------------

Parts = list[dict]


def _part(shape: str, offset: tuple, size: tuple, rgb: tuple) -> dict:
    return {"shape": shape, "offset": list(offset), "size": list(size), "color_rgb": list(rgb)}


def _chair(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h, seat_z = 0.46, 0.46, 0.9, 0.46
    legs = [_part("cylinder", (sx * 0.19, sy * 0.19, -h / 2 + seat_z / 2 - 0.02),
                  (0.04, 0.04, seat_z - 0.04), (0.25, 0.18, 0.12))
            for sx in (-1, 1) for sy in (-1, 1)]
    return (w, d, h), legs + [
        _part("box", (0, 0, -h / 2 + seat_z - 0.03), (w, d, 0.06), rgb),
        _part("box", (0, d / 2 - 0.03, -h / 2 + seat_z + 0.22), (w, 0.05, 0.4), rgb)]


def _table(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h = 1.4, 0.85, 0.75
    legs = [_part("box", (sx * (w / 2 - 0.06), sy * (d / 2 - 0.06), -0.02), (0.06, 0.06, h - 0.04),
                  rgb) for sx in (-1, 1) for sy in (-1, 1)]
    return (w, d, h), legs + [_part("box", (0, 0, h / 2 - 0.02), (w, d, 0.04), rgb)]


def _sofa(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h = 2.0, 0.9, 0.84
    cushion = tuple(min(1.0, c * 1.15) for c in rgb)
    return (w, d, h), [
        _part("box", (0, 0, -h / 2 + 0.2), (w, d, 0.4), rgb),
        _part("box", (0, d / 2 - 0.1, 0.1), (w, 0.2, 0.64), rgb),
        _part("box", (-w / 2 + 0.1, 0, -h / 2 + 0.31), (0.2, d, 0.62), rgb),
        _part("box", (w / 2 - 0.1, 0, -h / 2 + 0.31), (0.2, d, 0.62), rgb),
        _part("box", (-0.4, -0.1, -h / 2 + 0.46), (0.78, 0.66, 0.12), cushion),
        _part("box", (0.4, -0.1, -h / 2 + 0.46), (0.78, 0.66, 0.12), cushion)]


def _bed(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h = 1.6, 2.1, 1.0
    frame = (0.45, 0.3, 0.2)
    return (w, d, h), [
        _part("box", (0, -0.05, -h / 2 + 0.15), (w, d - 0.1, 0.3), frame),
        _part("box", (0, -0.05, -h / 2 + 0.4), (w - 0.05, d - 0.15, 0.2), rgb),
        _part("box", (0, d / 2 - 0.05, 0), (w, 0.1, h), frame),
        _part("box", (-0.38, d / 2 - 0.35, -h / 2 + 0.56), (0.6, 0.35, 0.12), (0.95, 0.95, 0.95)),
        _part("box", (0.38, d / 2 - 0.35, -h / 2 + 0.56), (0.6, 0.35, 0.12), (0.95, 0.95, 0.95))]


def _plant(rgb: tuple) -> tuple[tuple, Parts]:
    return (0.5, 0.5, 1.1), [
        _part("cylinder", (0, 0, -0.4), (0.32, 0.32, 0.3), (0.62, 0.33, 0.2)),
        _part("sphere", (0, 0, 0.15), (0.5, 0.5, 0.8), rgb)]


def _tv(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h = 1.3, 0.45, 1.25
    return (w, d, h), [
        _part("box", (0, 0, -h / 2 + 0.25), (w, d, 0.5), rgb),
        _part("box", (0, 0.05, -h / 2 + 0.54), (0.3, 0.2, 0.08), (0.1, 0.1, 0.1)),
        _part("box", (0, 0.05, h / 2 - 0.35), (1.2, 0.06, 0.7), (0.05, 0.05, 0.06))]


def _toilet(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h = 0.45, 0.7, 0.8
    return (w, d, h), [
        _part("cylinder", (0, -0.1, -h / 2 + 0.2), (0.4, 0.5, 0.4), rgb),
        _part("box", (0, d / 2 - 0.1, 0.05), (0.45, 0.2, 0.5), rgb)]


def _lamp(rgb: tuple) -> tuple[tuple, Parts]:
    h = 1.6
    return (0.4, 0.4, h), [
        _part("cylinder", (0, 0, -h / 2 + 0.02), (0.3, 0.3, 0.04), (0.2, 0.2, 0.2)),
        _part("cylinder", (0, 0, -0.1), (0.03, 0.03, 1.36), (0.2, 0.2, 0.2)),
        _part("cylinder", (0, 0, h / 2 - 0.14), (0.4, 0.4, 0.28), rgb)]


def _bookshelf(rgb: tuple) -> tuple[tuple, Parts]:
    w, d, h = 1.0, 0.35, 1.8
    parts = [_part("box", (0, 0.15, 0), (w, 0.05, h), rgb),
             _part("box", (-w / 2 + 0.02, 0, 0), (0.04, d, h), rgb),
             _part("box", (w / 2 - 0.02, 0, 0), (0.04, d, h), rgb)]
    book_colours = [(0.7, 0.15, 0.15), (0.15, 0.35, 0.6), (0.85, 0.7, 0.2), (0.2, 0.5, 0.3)]
    for k in range(4):
        z = -h / 2 + 0.1 + k * 0.45
        parts.append(_part("box", (0, 0, z), (w - 0.08, d, 0.03), rgb))
        parts.append(_part("box", (0, -0.02, z + 0.15), (w - 0.2, d - 0.1, 0.26),
                           book_colours[k]))
    return (w, d, h), parts


FURNITURE = {
    "chair": (_chair, [(0.55, 0.35, 0.2), (0.8, 0.2, 0.2), (0.3, 0.3, 0.35)]),
    "table": (_table, [(0.6, 0.42, 0.25), (0.85, 0.85, 0.82)]),
    "sofa": (_sofa, [(0.2, 0.3, 0.75), (0.55, 0.55, 0.5), (0.6, 0.25, 0.25)]),
    "bed": (_bed, [(0.9, 0.9, 0.92), (0.6, 0.7, 0.85)]),
    "plant": (_plant, [(0.15, 0.55, 0.2), (0.25, 0.45, 0.15)]),
    "tv_monitor": (_tv, [(0.35, 0.25, 0.18), (0.9, 0.9, 0.9)]),
    "toilet": (_toilet, [(0.97, 0.97, 0.97)]),
    "lamp": (_lamp, [(0.95, 0.9, 0.7)]),
    "bookshelf": (_bookshelf, [(0.5, 0.35, 0.22)]),
}

ROOM_CONTENTS = {
    "living_room": ["sofa", "tv_monitor", "chair", "chair", "plant", "lamp", "bookshelf",
                    "plant"],
    "kitchen": ["table", "chair", "chair", "chair", "chair", "plant", "lamp"],
    "bedroom": ["bed", "chair", "lamp", "plant", "bookshelf", "tv_monitor", "plant"],
    "bathroom": ["toilet", "plant", "lamp", "plant", "chair"],
    "office": ["table", "chair", "bookshelf", "lamp", "tv_monitor", "plant", "chair", "plant"],
    "dining_room": ["table", "chair", "chair", "chair", "chair", "plant", "lamp", "plant"],
}


def make_dense_scene(seed: int = 0, cols: int = 3, rows: int = 3, room_w_m: float = 5.0,
                     room_h_m: float = 4.0) -> Scene:
    """A grid of rooms with 1 m doorways between neighbours, furnished by room type."""
    rng = random.Random(seed)
    types = list(ROOM_CONTENTS)
    width, height = cols * room_w_m, rows * room_h_m
    walls = [{"a": a, "b": b, "thickness_m": 0.1} for a, b in [
        ([0, 0], [width, 0]), ([width, 0], [width, height]),
        ([width, height], [0, height]), ([0, height], [0, 0])]]
    door_m = 1.0
    for c in range(1, cols):  # vertical walls between columns, a doorway per room
        x = c * room_w_m
        for r in range(rows):
            y0, y1 = r * room_h_m, (r + 1) * room_h_m
            mid = (y0 + y1) / 2
            walls += [{"a": [x, y0], "b": [x, mid - door_m / 2], "thickness_m": 0.1},
                      {"a": [x, mid + door_m / 2], "b": [x, y1], "thickness_m": 0.1}]
    for r in range(1, rows):
        y = r * room_h_m
        for c in range(cols):
            x0, x1 = c * room_w_m, (c + 1) * room_w_m
            mid = (x0 + x1) / 2
            walls += [{"a": [x0, y], "b": [mid - door_m / 2, y], "thickness_m": 0.1},
                      {"a": [mid + door_m / 2, y], "b": [x1, y], "thickness_m": 0.1}]
    rooms, objects = [], []
    for r in range(rows):
        for c in range(cols):
            rid = f"r{len(rooms)}"
            rtype = types[len(rooms) % len(types)]
            x0, y0 = c * room_w_m, r * room_h_m
            rooms.append({"id": rid, "type": rtype, "polygon": [
                [x0, y0], [x0 + room_w_m, y0], [x0 + room_w_m, y0 + room_h_m],
                [x0, y0 + room_h_m]]})
            # The room centre stays free: the benchmark's (and a test's) standing point.
            placed: list[tuple[float, float, float]] = [
                (x0 + room_w_m / 2, y0 + room_h_m / 2, 0.5)]
            for category in ROOM_CONTENTS[rtype]:
                builder, colours = FURNITURE[category]
                size, parts = builder(rng.choice(colours))
                radius = math.hypot(size[0], size[1]) / 2
                for _ in range(100):  # rejection sampling of a free footprint
                    x = rng.uniform(x0 + 0.3 + radius, x0 + room_w_m - 0.3 - radius)
                    y = rng.uniform(y0 + 0.3 + radius, y0 + room_h_m - 0.3 - radius)
                    if all(math.hypot(x - px, y - py) > radius + pr for px, py, pr in placed):
                        break
                else:
                    continue
                placed.append((x, y, radius))
                objects.append({
                    "id": f"o{len(objects)}", "category": category, "room": rid,
                    "position": [x, y, size[2] / 2], "yaw_rad": rng.uniform(-math.pi, math.pi),
                    "size": list(size), "color_rgb": parts[-1]["color_rgb"], "parts": parts})
    return parse_scene({"format": "hsgnav-scene/1", "id": f"dense_{seed}", "wall_height_m": 2.5,
                        "rooms": rooms, "walls": walls, "objects": objects})


# -- measuring ------------------------------------------------------------------------


def bench_poses(scene: Scene, n_yaws: int = 6) -> list[tuple[float, float, float]]:
    """Room centres, several headings each: views across rooms, through doorways."""
    poses = []
    for room in scene.rooms:
        xs = [q[0] for q in room.polygon]
        ys = [q[1] for q in room.polygon]
        cx, cy = sum(xs) / len(xs), sum(ys) / len(ys)
        poses += [(cx, cy, 2 * math.pi * k / n_yaws + 0.3) for k in range(n_yaws)]
    return poses


def time_ms(fn, poses, repeats: int) -> np.ndarray:
    fn(*poses[0])  # warm-up: first call sets up the renderer's buffers
    times = []
    for i in range(repeats):
        pose = poses[i % len(poses)]
        t0 = time.perf_counter()
        fn(*pose)
        times.append((time.perf_counter() - t0) * 1000.0)
    return np.array(times)


def raw_camera_image(world: SimWorld, flags: int):
    """pybullet's getCameraImage alone, as SimWorld calls it, with the given flags."""
    kwargs = dict(world._image_kwargs, flags=flags)
    cam = world.camera

    def call(x_m: float, y_m: float, yaw_rad: float) -> None:
        view = p.computeViewMatrix((x_m, y_m, cam.height_m),
                                   (x_m + math.cos(yaw_rad), y_m + math.sin(yaw_rad),
                                    cam.height_m), (0, 0, 1), physicsClientId=world.client_id)
        p.getCameraImage(cam.width_px, cam.height_px, view, world._projection,
                         physicsClientId=world.client_id, **kwargs)
    return call


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40, help="renders per table row")
    parser.add_argument("--renderer", default="tiny", choices=["tiny", "egl"])
    args = parser.parse_args(argv)
    settings = RenderSettings(renderer=args.renderer)
    dense = make_dense_scene()
    scenes = {"two_rooms": load_scene(TWO_ROOMS),
              f"dense ({len(dense.objects)} obj, "
              f"{sum(len(o.effective_parts()) for o in dense.objects)} parts)": dense}
    print(f"renderer={args.renderer}, numpy={bool(p.isNumpyEnabled())}, "
          f"repeats={args.repeats}\n")
    print("| resolution | scene | median ms | p90 ms | fps |")
    print("|---|---|---:|---:|---:|")
    breakdown = []
    for width, height in [(640, 480), (320, 240)]:
        camera = replace(CameraProfile(), width_px=width, height_px=height)
        for name, scene in scenes.items():
            with SimWorld(scene, camera, settings) as world:
                poses = bench_poses(scene)
                t = time_ms(world.render, poses, args.repeats)
                med = float(np.median(t))
                print(f"| {width}x{height} | {name} | {med:.1f} | "
                      f"{np.percentile(t, 90):.1f} | {1000.0 / med:.1f} |")
                if width == 640:
                    raw = np.median(time_ms(raw_camera_image(world, 0), poses, args.repeats))
                    noseg = np.median(time_ms(raw_camera_image(world, p.ER_NO_SEGMENTATION_MASK),
                                              poses, args.repeats))
                    breakdown.append((name, med, raw, noseg))
    print("\n640x480 breakdown (median ms):\n")
    print("| scene | render() | getCameraImage | getCameraImage NO_SEGMENTATION_MASK |")
    print("|---|---:|---:|---:|")
    for name, med, raw, noseg in breakdown:
        print(f"| {name} | {med:.1f} | {raw:.1f} | {noseg:.1f} |")


if __name__ == "__main__":
    main()
