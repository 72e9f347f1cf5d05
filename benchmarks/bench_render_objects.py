"""How much of a render the objects cost (docs/BENCHMARKS.md, "What an episode costs").

Renders one scene from random poses with every object drawn, then with every object's
links set to alpha 0 (the TinyRenderer skips them: no object pixel in any frame), then
again with the colours restored, which must give the same frames.

    python benchmarks/bench_render_objects.py data/bench_quick/scenes/wings_0001.scene.json
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pybullet as p

from hsgnav.scene.model import load_scene
from services.sim.world import SimWorld


def _render_all(world: SimWorld, poses) -> tuple[float, list]:
    start = time.perf_counter()
    frames = [world.render(*pose) for pose in poses]
    return (time.perf_counter() - start) / len(poses), frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--poses", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    scene = load_scene(args.scene)
    world = SimWorld(scene)
    client = world.client_id
    rng = np.random.default_rng(args.seed)
    x0, y0, x1, y1 = scene.bounds_xy()
    poses = [(float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)),
              float(rng.uniform(-np.pi, np.pi))) for _ in range(args.poses)]
    with_objects, frames = _render_all(world, poses)
    colours = {}
    for body in world._object_bodies:
        for shape in p.getVisualShapeData(body, physicsClientId=client):
            colours[(body, shape[1])] = shape[7]
            p.changeVisualShape(body, shape[1], rgbaColor=[*shape[7][:3], 0.0],
                                physicsClientId=client)
    without, hidden = _render_all(world, poses)
    for (body, link), rgba in colours.items():
        p.changeVisualShape(body, link, rgbaColor=list(rgba), physicsClientId=client)
    _, again = _render_all(world, poses)
    same = all(np.array_equal(a.rgb, b.rgb) and np.array_equal(a.instance_id, b.instance_id)
               for a, b in zip(frames, again, strict=True))
    print(f"{scene.id}: {len(scene.objects)} objects, {len(colours)} links, {args.poses} poses")
    print(f"render s/frame: with objects {with_objects:.4f}, objects hidden {without:.4f} "
          f"({100 * (1 - without / with_objects):.0f} % less)")
    print(f"object pixels while hidden: {sum(int((f.instance_id > 0).sum()) for f in hidden)}; "
          f"frames identical after restoring: {same}")
    world.close()


if __name__ == "__main__":
    main()
