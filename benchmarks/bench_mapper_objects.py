"""Time of the mapper's semantic core: ``SimulatedDetector.detect`` and ``ObjectMap.integrate``.

Frames: 640x480 (the ObjectNav camera) rendered along a survey path through a generated
house: navigable points about ``--spacing`` metres apart, a 12 x 30 deg spin at each. For
each detector profile (perfect, noisy) the frames are detected and integrated in order
into one map, each call timed alone (single thread, wall clock). Prints a markdown table
of median and p90 ms, plus the same for frames with >= 8 detections.

    python benchmarks/bench_mapper_objects.py [--seed 11] [--spacing 2.5]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.geometry import PinholeCamera  # noqa: E402
from hsgnav.nav.grid import build_nav_grid  # noqa: E402
from hsgnav.scene.generator import generate_house  # noqa: E402
from services.mapper.detector import DetectorInput, SimulatedDetector  # noqa: E402
from services.mapper.objects import ObjectMap  # noqa: E402
from services.sim.camera import CameraProfile  # noqa: E402
from services.sim.world import SimWorld  # noqa: E402


def survey(scene, spacing_m: float) -> list[tuple[float, float, float]]:
    """Poses (x, y, yaw): a navigable cell near each lattice point, 12 yaws each."""
    grid = build_nav_grid(scene)
    rows, cols = np.nonzero(grid.navigable)
    cells = np.array([grid.cell_to_world(r, c) for r, c in zip(rows, cols, strict=True)])
    x0, y0, x1, y1 = scene.bounds_xy()
    poses = []
    for x in np.arange(x0 + spacing_m / 2, x1, spacing_m):
        for y in np.arange(y0 + spacing_m / 2, y1, spacing_m):
            d = np.hypot(cells[:, 0] - x, cells[:, 1] - y)
            if d.min() < spacing_m / 2:
                cx, cy = cells[int(np.argmin(d))]
                poses += [(float(cx), float(cy), 2 * math.pi * k / 12) for k in range(12)]
    return poses


def render(scene, profile: CameraProfile, poses) -> list[DetectorInput]:
    frames = []
    with SimWorld(scene, profile) as world:
        for x, y, yaw in poses:
            f = world.render(x, y, yaw)
            cats = {int(i): scene.objects[i - 1].category
                    for i in np.unique(f.instance_id) if i > 0}
            frames.append(DetectorInput(f.rgb, f.depth_m, f.instance_id, cats, len(frames)))
    return frames


def run_profile(name: str, frames, poses, camera: PinholeCamera) -> dict[str, list[float]]:
    detector, objects = SimulatedDetector(name, seed=0), ObjectMap()
    out: dict[str, list[float]] = {"detect": [], "integrate": [], "n": [], "busy": []}
    for frame, (x, y, yaw) in zip(frames, poses, strict=True):
        t0 = time.perf_counter()
        dets = detector.detect(frame)
        t1 = time.perf_counter()
        objects.integrate(dets, frame.depth_m, frame.rgb, camera, x, y, yaw, frame.step)
        t2 = time.perf_counter()
        out["detect"].append((t1 - t0) * 1e3)
        out["integrate"].append((t2 - t1) * 1e3)
        out["n"].append(len(dets))
        if len(dets) >= 8:
            out["busy"].append((t2 - t1) * 1e3)
    out["objects"] = [len(objects.objects)]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--spacing", type=float, default=2.5)
    args = ap.parse_args()
    profile = CameraProfile()
    camera = profile.pinhole()
    scene = generate_house(args.seed, "bench")
    poses = survey(scene, args.spacing)
    frames = render(scene, profile, poses)
    print(f"house seed {args.seed}: {len(scene.objects)} objects, {len(frames)} frames "
          f"640x480, 1 thread\n")
    print("| profile | detections/frame (median, max) | detect median ms | detect p90 ms "
          "| integrate median ms | integrate p90 ms | integrate median ms, >= 8 dets (n) "
          "| instances |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name in ("perfect", "noisy"):
        r = run_profile(name, frames, poses, camera)
        busy = f"{np.median(r['busy']):.2f} ({len(r['busy'])})" if r["busy"] else "-"
        print(f"| {name} | {np.median(r['n']):.0f}, {max(r['n'])} "
              f"| {np.median(r['detect']):.2f} | {np.percentile(r['detect'], 90):.2f} "
              f"| {np.median(r['integrate']):.2f} | {np.percentile(r['integrate'], 90):.2f} "
              f"| {busy} | {r['objects'][0]} |")


if __name__ == "__main__":
    main()
