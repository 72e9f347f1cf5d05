"""Mapping quality and cost of ``MapperCore`` on oracle sweeps through generated houses.

Sweep (ground truth drives it; the mapper only sees frames): each room's polygon
centroid is snapped to the nearest navigable cell of the sim's grid that is inside the
room, reachable from the first room's point and >= 0.3 m from non-navigable cells
(relaxed in that order when there is none). The agent starts at the first room's point
facing +x and spins 12 x 30 deg; then, greedily, it walks to the geodesically nearest
unvisited room point and spins 12 x 30 deg there. A walk follows the FMM distance field
to the navigable cells within 0.25 m of the point (the goal disc) with the planner's
``FieldFollower`` and the sim's motion (``hsgnav.nav.motion.apply_action`` on the same
grid) until the agent is on the disc. ``FieldFollower.plan`` can circle a small goal
forever (ties at the goal value are broken by the fewest turns, so it keeps taking the
first move of a two-move sequence); after 24 actions without a new lowest field value
the walk goes on with greedy one-move steps (turns + the forward move that lands lowest;
the count is in the occupancy table), and is given up when no move descends. Every
action is one frame; frame 0 is the start pose, as the sim's observation 0. The sweep
ends when every room is visited or at ``--max-steps`` frames (default 1500, never hit by
the default houses). Each pose is rendered with the scene's ``SimWorld`` (through
``SimCore.assets``) and fed to ``MapperCore.integrate`` exactly as the sim service sends
it: rgb, depth, instance ids as uint16, ``visible_categories``, pose and step. The same
frames go to two mappers, detector ``perfect`` and ``noisy`` (episode id = scene id,
detector seed 0), and with ``--realistic`` to a third, detector ``realistic``.

Objects (evaluation only; the mapper never sees this): a GT object is *seen* when it has
>= 200 px (scaled by the pixel count at other resolutions) in at least one frame's
instance mask. A mapper instance *matches* the GT object whose box (position, size, yaw),
inflated by 0.1 m on every side, holds the largest share of the instance's voxel centres,
if that share is >= 0.5 (ties: the smaller box); otherwise it is a false-positive
instance. Recall = seen GT objects with >= 1 matched instance / seen GT objects;
duplicates = (matched instances - matched GT objects) / matched GT objects; label
accuracy = matched instances whose stable label is the GT category / matched instances,
and the same over the instance with the largest total score per matched GT object.

Occupancy: GT is ``build_nav_grid(scene).obstacle`` (walls + object parts in the agent's
height band + outside the rooms) on the same 5 cm lattice. Cells are compared where the
mapper knows them (FREE or OCCUPIED) and the cell is inside a room polygon or under a
wall slab (the house); explored cells beyond are counted apart. Exact: the mapper's state
equals GT; tolerant: the mapper's state occurs in GT within the cell's 3 x 3
neighbourhood (boundaries are a half cell off by construction).

Timing: the process is pinned to one core (``os.sched_setaffinity``) with OMP / OpenBLAS /
MKL threads = 1 set before numpy is imported and ``cv2.setNumThreads(1)``; each
``integrate`` is ``MapperOutput.processing_ms``; its parts are timed by wrapping the
core's components (occupancy integrate, navigable, frontier update, detect, object map
integrate); "other" = the rest (keyframes, bookkeeping). Rendering is not timed.

    python benchmarks/bench_mapping.py [--houses 8] [--seed 0] [--max-steps 1500]
                                       [--resolution 640x480|320x240] [--cpu 0]
                                       [--realistic]
"""

from __future__ import annotations

import argparse
import os
import sys


def _parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--houses", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0, help="generate_houses seed")
    ap.add_argument("--max-steps", type=int, default=1500, help="frames per house at most")
    ap.add_argument("--resolution", default="640x480", choices=("640x480", "320x240"))
    ap.add_argument("--cpu", type=int, default=0, help="core to pin to; -1: do not pin")
    ap.add_argument("--realistic", action="store_true",
                    help="a third mapper with the realistic detector")
    ap.add_argument("--cases", type=int, default=12,
                    help="misses / duplicates / label errors listed per detector")
    return ap.parse_args(argv)


ARGS = _parse_args() if __name__ == "__main__" else None
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported
if ARGS is not None and ARGS.cpu >= 0 and hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {ARGS.cpu})

import math  # noqa: E402
import time  # noqa: E402
from collections import Counter, defaultdict  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy import ndimage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.geometry import PinholeCamera  # noqa: E402
from hsgnav.nav.geodesic import distance_field  # noqa: E402
from hsgnav.nav.grid import NavGrid, grid_frame, room_mask, wall_mask  # noqa: E402
from hsgnav.nav.motion import Pose2D, apply_action  # noqa: E402
from hsgnav.nav.raster import polygon_mask  # noqa: E402
from hsgnav.scene.generator import generate_houses  # noqa: E402
from hsgnav.scene.model import Scene  # noqa: E402
from services.mapper.core import MapperCore, MapperSettings  # noqa: E402
from services.mapper.objects import voxel_centres  # noqa: E402
from services.mapper.occupancy import FREE, OCCUPIED  # noqa: E402
from services.planner.local_planner import FieldFollower  # noqa: E402
from services.sim.camera import CameraProfile  # noqa: E402
from services.sim.core import SimCore, camera_info  # noqa: E402
from services.sim.service import visible_categories  # noqa: E402

cv2.setNumThreads(1)

PROFILES = ("perfect", "noisy") + (("realistic",) if ARGS is not None and ARGS.realistic
                                   else ())
SPIN = 12                 # turns of 30 deg on arrival
ARRIVE_M = 0.25           # a room point is reached within this (the goal disc)
OPEN_M = 0.3              # preferred clearance of a room point from non-navigable cells
STALL_ACTIONS = 24        # actions without a new lowest field value: FieldFollower is
#                           circling; the leg goes on with greedy one-move steps
SEEN_PX_640 = 200         # pixels in one frame for a GT object to count as seen (640x480)
BOX_MARGIN_M = 0.1        # GT boxes inflated by this for matching
MATCH_SHARE = 0.5         # share of an instance's voxel centres inside the GT box
PARTS = ("occupancy", "navigable", "frontiers", "detect", "objects")


# -- the sweep --------------------------------------------------------------------------

def polygon_centroid(polygon) -> tuple[float, float]:
    """Area centroid of a simple polygon (shoelace)."""
    x, y = np.asarray(polygon, dtype=float).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    if abs(area) < 1e-12:
        return float(x.mean()), float(y.mean())
    return (float(((x + xn) * cross).sum() / (6 * area)),
            float(((y + yn) * cross).sum() / (6 * area)))


def room_points(scene: Scene, grid: NavGrid) -> list[tuple[str, tuple[int, int] | None]]:
    """Per room, the navigable cell nearest its polygon centroid, preferring cells inside
    the room, reachable from the first room's point and >= OPEN_M from non-navigable cells
    (so the goal disc around it is navigable), then inside and reachable, then reachable;
    None: no navigable cell at all."""
    xs, ys = grid.cell_centres()
    reach = grid.navigable
    open_cells = ndimage.distance_transform_edt(grid.navigable) * grid.cell_m >= OPEN_M
    out: list[tuple[str, tuple[int, int] | None]] = []
    for i, room in enumerate(scene.rooms):
        cx, cy = polygon_centroid(room.polygon)
        inside = polygon_mask(grid.shape, grid.origin_xy, grid.cell_m, room.polygon)
        cell = None
        for candidates in (reach & inside & open_cells, reach & inside, reach):
            rows, cols = np.nonzero(candidates)
            if rows.size:
                k = int(np.argmin((xs[0, cols] - cx) ** 2 + (ys[rows, 0] - cy) ** 2))
                cell = (int(rows[k]), int(cols[k]))
                break
        out.append((room.id, cell))
        if i == 0 and cell is not None:  # later rooms: only what the start can reach
            start = np.zeros(grid.shape, dtype=bool)
            start[cell] = True
            reach = np.isfinite(distance_field(grid, start))
    return out


def sweep(scene: Scene, grid: NavGrid, max_steps: int, stats: dict[str, int]):
    """Yields poses, one per frame, along the sweep (module doc); ``stats`` counts the
    rooms ``reached`` and the legs ``given_up``."""
    points = [c for _, c in room_points(scene, grid) if c is not None]
    stats.update(reached=0, given_up=0, greedy_moves=0, rooms=len(scene.rooms))
    if not points:
        return
    xs, ys = grid.cell_centres()
    pose = Pose2D(*grid.cell_to_world(*points[0]), 0.0)
    stats["reached"], todo, n = 1, points[1:], 1
    yield pose
    while True:
        for _ in range(SPIN):
            if n >= max_steps:
                return
            pose = apply_action(grid, pose, "turn_left")[0]
            yield pose
            n += 1
        if not todo:
            return
        here = np.zeros(grid.shape, dtype=bool)
        here[grid.world_to_cell(pose.x, pose.y)] = True
        from_here = distance_field(grid, here)
        gx, gy = grid.cell_to_world(*todo.pop(int(np.argmin([from_here[c] for c in todo]))))
        goal = grid.navigable & ((xs - gx) ** 2 + (ys - gy) ** 2 <= ARRIVE_M ** 2)
        follower = FieldFollower(grid, distance_field(grid, goal))
        best, since_best = follower.value(pose), 0
        while follower.value(pose) > 0:
            stalled = since_best >= STALL_ACTIONS  # FieldFollower circling (module doc)
            plan = greedy_step(grid, follower, pose) if stalled else follower.plan(pose)
            if plan is None:
                break
            stats["greedy_moves"] += int(stalled)
            for action in plan:
                if n >= max_steps:
                    return
                pose = apply_action(grid, pose, action)[0]
                yield pose
                n += 1
                value = follower.value(pose)
                since_best = 0 if value < best - 1e-6 else since_best + 1
                best = min(best, value)
        stats["reached" if follower.value(pose) == 0 else "given_up"] += 1


def greedy_step(grid: NavGrid, follower: FieldFollower, pose: Pose2D) -> list[str] | None:
    """Turns + one forward move that lands lowest on the field, if lower than here."""
    best: tuple[float, int, list[str]] | None = None
    for k in range(-5, 7):
        action = "turn_left" if k >= 0 else "turn_right"
        turned = pose
        for _ in range(abs(k)):
            turned = apply_action(grid, turned, action)[0]
        value = follower.value(apply_action(grid, turned, "move_forward")[0])
        if best is None or (value, abs(k)) < best[:2]:
            best = (value, abs(k), [action] * abs(k) + ["move_forward"])
    return best[2] if best is not None and best[0] < follower.value(pose) else None


# -- instrumentation --------------------------------------------------------------------

@dataclass
class Run:
    """One mapper over one house, with evaluation bookkeeping kept outside the mapper."""

    core: MapperCore
    times: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    last_gt: list[int] = field(default_factory=list)
    votes: dict[int, Counter] = field(default_factory=lambda: defaultdict(Counter))
    detections_of: Counter = field(default_factory=Counter)  # gt id -> detections (0: FP)


def _timed(run: Run, key: str, fn, hook=None):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        run.times[key].append((time.perf_counter() - t0) * 1e3)
        if hook is not None:
            hook(out)
        return out
    return wrapper


def instrument(run: Run) -> None:
    """Time the core's parts; remember each frame's detections' gt ids (evaluation)."""
    c = run.core

    def keep_gt(dets):
        run.last_gt = [d.gt_instance_id for d in dets]

    c.occupancy.integrate = _timed(run, "occupancy", c.occupancy.integrate)
    c.occupancy.navigable = _timed(run, "navigable", c.occupancy.navigable)
    c.frontier_tracker.update = _timed(run, "frontiers", c.frontier_tracker.update)
    c.detector.detect = _timed(run, "detect", c.detector.detect, keep_gt)
    c.objects.integrate = _timed(run, "objects", c.objects.integrate)


def after_frame(run: Run, processing_ms: float) -> None:
    run.times["integrate"].append(processing_ms)
    objects = run.core.objects
    for inst_id, gt in zip(objects.last_assignment, run.last_gt, strict=True):
        run.detections_of[gt] += 1
        if inst_id:
            run.votes[inst_id][gt] += 1
    for gone, kept in objects.last_merges.items():
        run.votes[kept] += run.votes.pop(gone, Counter())


# -- evaluation -------------------------------------------------------------------------

def inside_boxes(scene: Scene, points: np.ndarray, margin_m: float) -> np.ndarray:
    """Bool [n_objects, n_points]: point inside the object's yawed box + margin."""
    out = np.zeros((len(scene.objects), len(points)), dtype=bool)
    for k, obj in enumerate(scene.objects):
        c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
        dx, dy = points[:, 0] - obj.position[0], points[:, 1] - obj.position[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        out[k] = ((np.abs(u) <= obj.size[0] / 2 + margin_m)
                  & (np.abs(v) <= obj.size[1] / 2 + margin_m)
                  & (np.abs(points[:, 2] - obj.position[2]) <= obj.size[2] / 2 + margin_m))
    return out


def match_instances(scene: Scene, core: MapperCore) -> dict[int, int]:
    """Instance id -> GT object index + 1 (0: false positive), see module doc."""
    volume = np.array([(o.size[0] + 2 * BOX_MARGIN_M) * (o.size[1] + 2 * BOX_MARGIN_M)
                       * (o.size[2] + 2 * BOX_MARGIN_M) for o in scene.objects])
    out = {}
    for inst in core.objects.objects.values():
        centres = voxel_centres(inst.voxels, inst.voxel_m)
        share = inside_boxes(scene, centres, BOX_MARGIN_M).mean(axis=1)
        best = max(range(len(share)), key=lambda k: (share[k], -volume[k]))
        out[inst.id] = best + 1 if share[best] >= MATCH_SHARE else 0
    return out


@dataclass
class ObjectScore:
    seen: int
    found: int
    matched_instances: int
    matched_objects: int
    right_labels: int
    top_right: int
    fp_instances: int
    instances: int
    frames: int
    misses: list[str]
    duplicates: list[str]
    label_errors: list[str]
    fp_cases: list[str]
    provenance_agree: int


def score_objects(scene: Scene, run: Run, seen: set[int], max_px: np.ndarray,
                  max_depth_px: np.ndarray, frames: int) -> ObjectScore:
    objs = run.core.objects.objects
    match = match_instances(scene, run.core)
    per_gt: dict[int, list[int]] = defaultdict(list)
    for inst_id, gt in match.items():
        if gt:
            per_gt[gt].append(inst_id)
    matched = [i for i, gt in match.items() if gt]
    right = [i for i in matched if objs[i].stable_label == scene.objects[match[i] - 1].category]
    top_right = sum(
        objs[max(ids, key=lambda i: objs[i].total_score)].stable_label
        == scene.objects[gt - 1].category for gt, ids in per_gt.items())
    owner = {i: run.votes[i].most_common(1)[0][0] if run.votes[i] else 0 for i in objs}
    agree = sum(owner[i] == match[i] for i in objs)

    def desc(k: int) -> str:
        o = scene.objects[k - 1]
        return f"{scene.id}/{o.id} {o.category}"

    misses = []
    for k in sorted(seen - set(per_gt)):
        by_prov = [i for i in objs if owner[i] == k]
        note = ("; instances from its detections: " + ", ".join(
            f"#{i} {objs[i].stable_label} ({objs[i].voxels.size} vox)" for i in by_prov)
            if by_prov else "")
        misses.append(f"{desc(k)}: max {int(max_px[k])} px ({int(max_depth_px[k])} with "
                      f"depth), {run.detections_of[k]} detections{note}")
    def inst(i: int) -> str:
        src = ", ".join(f"{'FP' if g == 0 else scene.objects[g - 1].id}:{n}"
                        for g, n in run.votes[i].most_common(3))
        return (f"#{i} '{objs[i].stable_label}' {objs[i].voxels.size} vox "
                f"n={objs[i].n_observations} (detections of {src})")

    duplicates = [f"{desc(k)}: " + "; ".join(inst(i) for i in ids)
                  for k, ids in sorted(per_gt.items()) if len(ids) > 1]
    label_errors = [f"{desc(match[i])} -> {inst(i)} "
                    + str({k: round(v, 2) for k, v in objs[i].label_scores.items()})
                    for i in matched if i not in right]
    fp_cases = [f"{scene.id} {inst(i)}" for i in objs if not match[i]]
    return ObjectScore(len(seen), len(seen & set(per_gt)), len(matched), len(per_gt),
                       len(right), top_right, len(fp_cases), len(objs), frames, misses,
                       duplicates, label_errors, fp_cases, agree)


@dataclass
class OccScore:
    cells: int          # explored cells inside the house
    exact: int
    tolerant: int
    free_cells: int
    free_right: int
    occ_cells: int
    occ_right: int
    outside: int        # explored cells beyond the house (not compared)
    explored_m2: float
    gt_free_m2: float
    gt_free_seen: float  # share of GT free cells the mapper knows


def score_occupancy(scene: Scene, grid: NavGrid, core: MapperCore) -> OccScore:
    occ = core.occupancy
    c = grid.cell_m
    origin, shape = grid_frame(scene, c, 0.5)
    assert origin == grid.origin_xy and shape == grid.shape
    g0 = (round(grid.origin_xy[1] / c), round(grid.origin_xy[0] / c))
    assert abs(g0[0] * c - grid.origin_xy[1]) < 1e-6 and abs(g0[1] * c - grid.origin_xy[0]) < 1e-6
    house = room_mask(scene, shape, origin, c) | wall_mask(scene, shape, origin, c)
    # the GT on the mapper's frame (cells beyond the GT grid: outside, obstacle)
    m = occ.grid
    gt_obst = np.ones(m.shape, dtype=bool)
    gt_house = np.zeros(m.shape, dtype=bool)
    r_off, c_off = occ.origin_cell[0] - g0[0], occ.origin_cell[1] - g0[1]
    r0, c0 = max(0, -r_off), max(0, -c_off)  # mapper window inside the GT grid
    r1 = min(m.shape[0], grid.shape[0] - r_off)
    c1 = min(m.shape[1], grid.shape[1] - c_off)
    win_gt = (slice(r0 + r_off, r1 + r_off), slice(c0 + c_off, c1 + c_off))
    gt_obst[r0:r1, c0:c1] = grid.obstacle[win_gt]
    gt_house[r0:r1, c0:c1] = house[win_gt]
    gt_free = gt_house & ~gt_obst
    explored = m > 0
    cmp = explored & gt_house
    mapped_occ = m == OCCUPIED
    exact = cmp & (mapped_occ == gt_obst)
    near_obst = ndimage.binary_dilation(gt_obst, np.ones((3, 3), bool))
    near_free = ndimage.binary_dilation(gt_free, np.ones((3, 3), bool))
    tol = cmp & np.where(mapped_occ, near_obst, near_free)
    free = cmp & (m == FREE)
    occd = cmp & mapped_occ
    gt_free_all = house & ~grid.obstacle
    seen_free = int(np.count_nonzero(gt_free & explored))
    return OccScore(int(cmp.sum()), int(exact.sum()), int(tol.sum()), int(free.sum()),
                    int((free & ~gt_obst).sum()), int(occd.sum()), int((occd & gt_obst).sum()),
                    int(np.count_nonzero(explored & ~gt_house)), occ.explored_area_m2(),
                    float(gt_free_all.sum()) * c * c,
                    seen_free / max(1, int(gt_free_all.sum())))


# -- the run ----------------------------------------------------------------------------

@dataclass
class HouseResult:
    scene: Scene
    frames: int
    tour: dict[str, int]    # sweep stats: rooms reached, legs given up, greedy moves
    objects: dict[str, ObjectScore]
    occupancy: OccScore
    occupancy_identical: bool
    times: dict[str, dict[str, list[float]]]
    final_instances: dict[str, int]
    wall_s: float


def run_house(scene: Scene, profile: CameraProfile, max_steps: int) -> HouseResult:
    t_start = time.perf_counter()
    sim = SimCore(lambda _sid: scene, profile)
    assets = sim.assets(scene.id)
    camera = PinholeCamera.from_info(camera_info(profile))
    runs = {}
    for name in PROFILES:
        core = MapperCore(MapperSettings(detector=name, detector_seed=0))
        core.reset(camera, scene.id)
        runs[name] = Run(core)
        instrument(runs[name])
    n_obj = len(scene.objects)
    max_px = np.zeros(n_obj + 1, dtype=np.int64)
    max_depth_px = np.zeros(n_obj + 1, dtype=np.int64)
    frames, tour = 0, {}
    for step, pose in enumerate(sweep(scene, assets.grid, max_steps, tour)):
        f = assets.world.render(pose.x, pose.y, pose.yaw_rad)
        instance_id = f.instance_id.astype(np.uint16)
        categories = visible_categories(instance_id, scene)
        depth = f.depth_m.astype(np.float32, copy=False)
        for run in runs.values():
            out = run.core.integrate(rgb=f.rgb, depth_m=depth, instance_id=instance_id,
                                     instance_categories=categories, x_m=pose.x, y_m=pose.y,
                                     yaw_rad=pose.yaw_rad, step=step)
            after_frame(run, out.processing_ms)
        flat = instance_id.ravel()
        np.maximum(max_px, np.bincount(flat, minlength=n_obj + 1), out=max_px)
        np.maximum(max_depth_px, np.bincount(flat[depth.ravel() > 0], minlength=n_obj + 1),
                   out=max_depth_px)
        frames += 1
    seen_px = SEEN_PX_640 * profile.width_px * profile.height_px / (640 * 480)
    seen = {int(k) for k in np.flatnonzero(max_px >= seen_px) if k > 0}
    objects = {name: score_objects(scene, run, seen, max_px, max_depth_px, frames)
               for name, run in runs.items()}
    occ = score_occupancy(scene, assets.grid, runs["perfect"].core)
    identical = all(np.array_equal(runs["perfect"].core.occupancy.grid, r.core.occupancy.grid)
                    for r in runs.values())
    sim.close()
    return HouseResult(scene, frames, tour, objects, occ, identical,
                       {n: dict(r.times) for n, r in runs.items()},
                       {n: len(r.core.objects.objects) for n, r in runs.items()},
                       time.perf_counter() - t_start)


# -- tables -----------------------------------------------------------------------------

def pct(a: float, b: float) -> str:
    return f"{100 * a / b:.1f}" if b else "-"


def object_rows(label: str, s: ObjectScore) -> str:
    extra = s.matched_instances - s.matched_objects
    return (f"| {label} | {s.frames} | {s.seen} | {s.found} | {pct(s.found, s.seen)} "
            f"| {s.matched_instances} | {pct(extra, s.matched_objects)} "
            f"| {pct(s.right_labels, s.matched_instances)} | {pct(s.top_right, s.matched_objects)} "
            f"| {s.fp_instances} | {100 * s.fp_instances / max(1, s.frames):.2f} "
            f"| {s.instances} | {pct(s.provenance_agree, s.instances)} |")


def total_objects(scores: list[ObjectScore]) -> ObjectScore:
    fields = ("seen", "found", "matched_instances", "matched_objects", "right_labels",
              "top_right", "fp_instances", "instances", "frames", "provenance_agree")
    sums = {f: sum(getattr(s, f) for s in scores) for f in fields}
    return ObjectScore(**sums, misses=[], duplicates=[], label_errors=[], fp_cases=[])


def occ_row(label: str, o: OccScore, frames: int, tour: dict[str, int]) -> str:
    return (f"| {label} | {frames} | {tour['reached']}/{tour['rooms']} "
            f"| {tour['greedy_moves']} | {o.cells} | {pct(o.exact, o.cells)} "
            f"| {pct(o.tolerant, o.cells)} | {pct(o.free_right, o.free_cells)} "
            f"| {pct(o.occ_right, o.occ_cells)} | {o.outside} | {o.explored_m2:.1f} "
            f"| {o.gt_free_m2:.1f} | {100 * o.gt_free_seen:.1f} |")


def report(results: list[HouseResult], args, profile: CameraProfile, total_s: float) -> None:
    n_frames = sum(r.frames for r in results)
    pinned = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "?"
    print(f"{len(results)} houses (generate_houses({args.houses}, seed={args.seed})), "
          f"{profile.width_px}x{profile.height_px}, max {args.max_steps} frames per house, "
          f"{n_frames} frames; cpus {pinned}; total {total_s:.0f} s\n")
    obj_head = ("| house | frames | seen GT | found | recall % | matched inst | dup % "
                "| label acc % | top-score label acc % | FP inst | FP inst / 100 frames "
                "| instances | provenance agrees % |")
    for name in PROFILES:
        print(f"Objects, detector `{name}`:\n")
        print(obj_head)
        print("|---" + "|---:" * 12 + "|")
        for r in results:
            s = r.objects[name]
            print(object_rows(f"{r.scene.id} ({len(r.scene.objects)} obj)", s))
        print(object_rows("**all**", total_objects([r.objects[name] for r in results])))
        print()
    print("Occupancy (the grid does not depend on the detector):\n")
    print("| house | frames | rooms reached | greedy moves | explored cells in house | exact % | "
          "3x3 tolerant % | FREE right % | OCCUPIED right % | explored beyond house "
          "| explored m2 | GT free m2 | GT free explored % |")
    print("|---" + "|---:" * 12 + "|")
    tot = OccScore(0, 0, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0)
    seen_free_m2 = 0.0
    for r in results:
        o = r.occupancy
        print(occ_row(r.scene.id, o, r.frames, r.tour))
        for f in ("cells", "exact", "tolerant", "free_cells", "free_right", "occ_cells",
                  "occ_right", "outside", "explored_m2", "gt_free_m2"):
            setattr(tot, f, getattr(tot, f) + getattr(o, f))
        seen_free_m2 += o.gt_free_seen * o.gt_free_m2
    tot.gt_free_seen = seen_free_m2 / max(tot.gt_free_m2, 1e-9)
    tours = {k: sum(r.tour[k] for r in results) for k in results[0].tour}
    print(occ_row("**all**", tot, n_frames, tours))
    print(f"\n{', '.join(PROFILES)} occupancy grids identical: "
          f"{all(r.occupancy_identical for r in results)}\n")
    print(f"Timing per frame, ms (one core, {profile.width_px}x{profile.height_px}, "
          f"{n_frames} frames):\n")
    print("| detector | integrate median | integrate p90 | occupancy | navigable | frontiers "
          "| detect | objects | other | instances at end | explored m2 at end |")
    print("|---" + "|---:" * 10 + "|")
    for name in PROFILES:
        all_t = defaultdict(list)
        for r in results:
            for k, v in r.times[name].items():
                all_t[k] += v
        total = np.asarray(all_t["integrate"])
        parts = {k: np.asarray(all_t[k]) for k in PARTS}
        other = total - sum(parts.values())
        inst = sum(r.final_instances[name] for r in results)
        area = sum(r.occupancy.explored_m2 for r in results)
        cells = " | ".join(f"{np.median(parts[k]):.2f}" for k in PARTS)
        print(f"| {name} | {np.median(total):.2f} | {np.percentile(total, 90):.2f} | {cells} "
              f"| {np.median(other):.2f} | {inst} (sum) | {area:.0f} (sum) |")
    print("\nper house, integrate median / p90 ms (perfect; noisy), instances, explored m2:\n")
    print("| house | perfect median | perfect p90 | noisy median | noisy p90 | instances "
          "perfect / noisy | explored m2 | wall s |")
    print("|---" + "|---:" * 7 + "|")
    for r in results:
        tp, tn = (np.asarray(r.times[n]["integrate"]) for n in ("perfect", "noisy"))
        print(f"| {r.scene.id} | {np.median(tp):.2f} | {np.percentile(tp, 90):.2f} "
              f"| {np.median(tn):.2f} | {np.percentile(tn, 90):.2f} "
              f"| {r.final_instances['perfect']} / {r.final_instances['noisy']} "
              f"| {r.occupancy.explored_m2:.1f} | {r.wall_s:.0f} |")
    for name in PROFILES:
        print(f"\nCases, detector `{name}` (at most {args.cases} of each):")
        for title, attr in (("missed (seen, no matched instance)", "misses"),
                            ("duplicates", "duplicates"), ("label errors", "label_errors"),
                            ("false-positive instances", "fp_cases")):
            items = [x for r in results for x in getattr(r.objects[name], attr)]
            print(f"- {title}: {len(items)}")
            for x in items[:args.cases]:
                print(f"    {x}")


def main(args: argparse.Namespace) -> None:
    width, height = (int(v) for v in args.resolution.split("x"))
    profile = CameraProfile(width_px=width, height_px=height)
    t0 = time.perf_counter()
    results = []
    for scene in generate_houses(args.houses, args.seed):
        results.append(run_house(scene, profile, args.max_steps))
        r = results[-1]
        print(f"# {scene.id}: {r.frames} frames, {r.wall_s:.0f} s", file=sys.stderr, flush=True)
    report(results, args, profile, time.perf_counter() - t0)


if __name__ == "__main__":
    main(ARGS)
