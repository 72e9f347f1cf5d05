"""Frames rendered along a survey path, and the evaluation of an object map against them.

The path: points of a lattice over the sim's navigability grid, snapped to navigable cell
centres and ordered greedily by distance; at each point the agent spins 12 x 30 deg.
The evaluation uses the detections' ``gt_instance_id`` through ``ObjectMap.last_assignment``
(bookkeeping outside the map: the map itself never reads it).
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import dataclass, field, replace

import numpy as np

from hsgnav.geometry import PinholeCamera
from hsgnav.nav.grid import build_nav_grid
from hsgnav.scene.model import Scene
from services.mapper.detector import DetectorInput, SimulatedDetector
from services.mapper.objects import ObjectMap, ObjectMapSettings
from services.sim.camera import CameraProfile
from services.sim.world import SimWorld


@dataclass(frozen=True)
class Shot:
    x_m: float
    y_m: float
    yaw_rad: float
    frame: DetectorInput




def survey_points(scene: Scene, spacing_m: float) -> list[tuple[float, float]]:
    """Navigable cell centres near a lattice of ``spacing_m``, in greedy path order."""
    grid = build_nav_grid(scene)
    rows, cols = np.nonzero(grid.navigable)
    cells = np.array([grid.cell_to_world(r, c) for r, c in zip(rows, cols, strict=True)])
    x0, y0, x1, y1 = scene.bounds_xy()
    points = []
    for x in np.arange(x0 + spacing_m / 2, x1, spacing_m):
        for y in np.arange(y0 + spacing_m / 2, y1, spacing_m):
            d = np.hypot(cells[:, 0] - x, cells[:, 1] - y)
            if d.min() < spacing_m / 2:
                points.append(tuple(cells[int(np.argmin(d))]))
    ordered = [points.pop(0)]
    while points:
        last = ordered[-1]
        points.sort(key=lambda p: math.hypot(p[0] - last[0], p[1] - last[1]))
        ordered.append(points.pop(0))
    return ordered


def render_survey(scene: Scene, profile: CameraProfile, spacing_m: float,
                  n_yaws: int = 12) -> list[Shot]:
    shots = []
    with SimWorld(scene, profile) as world:
        for x, y in survey_points(scene, spacing_m):
            for k in range(n_yaws):
                yaw = 2 * math.pi * k / n_yaws
                f = world.render(x, y, yaw)
                present = np.unique(f.instance_id)
                cats = {int(i): scene.objects[i - 1].category for i in present if i > 0}
                shots.append(Shot(x, y, yaw, DetectorInput(f.rgb, f.depth_m, f.instance_id,
                                                           cats, len(shots))))
    return shots


@dataclass
class MapRun:
    """A map built over shots, with the bookkeeping needed to score it."""

    objects: ObjectMap
    votes: dict[int, Counter] = field(default_factory=lambda: defaultdict(Counter))
    n_detections: int = 0

    def owners(self) -> dict[int, int]:
        """Instance id -> the gt id most of its detections came from (0: false positive)."""
        return {i: self.votes[i].most_common(1)[0][0] for i in self.objects.objects}


def build_map(shots: list[Shot], camera: PinholeCamera, detector: SimulatedDetector,
              settings: ObjectMapSettings | None = None, scrub_gt: bool = False) -> MapRun:
    """Run detector + map over the shots; ``scrub_gt`` replaces the gt ids the map is given
    by random ones (0 included), so a map that read them would change."""
    run = MapRun(ObjectMap(settings))
    rng = np.random.default_rng(12345)
    for shot in shots:
        dets = detector.detect(shot.frame)
        truth = [d.gt_instance_id for d in dets]
        if scrub_gt:
            dets = [replace(d, gt_instance_id=int(rng.integers(0, 3))) for d in dets]
        run.objects.integrate(dets, shot.frame.depth_m, shot.frame.rgb, camera, shot.x_m,
                              shot.y_m, shot.yaw_rad, shot.frame.step)
        run.n_detections += len(dets)
        for inst_id, gt in zip(run.objects.last_assignment, truth, strict=True):
            if inst_id:
                run.votes[inst_id][gt] += 1
        _move_votes(run)
    run.objects.merge()
    _move_votes(run)
    return run


def _move_votes(run: MapRun) -> None:
    for gone, kept in run.objects.last_merges.items():
        run.votes[kept] += run.votes.pop(gone, Counter())


def visible_objects(shots: list[Shot], min_frames: int = 3, min_pixels: int = 200) -> set[int]:
    """Instance ids seen in >= min_frames frames with >= min_pixels pixels each."""
    counts: Counter = Counter()
    for shot in shots:
        areas = np.bincount(shot.frame.instance_id.ravel())
        counts.update(int(i) for i in np.flatnonzero(areas >= min_pixels) if i > 0)
    return {i for i, n in counts.items() if n >= min_frames}


@dataclass(frozen=True)
class MapScore:
    n_targets: int          # objects that should be mapped (visible_objects)
    recall: float           # share of targets with >= 1 instance
    duplicates: float       # extra instances per target
    label_accuracy: float   # share of true-object instances whose stable label is right
    n_false: int            # instances made mostly of false positives
    centroid_errors_m: dict[int, float]  # per target (its largest instance), xy distance


def distance_to_footprint_m(obj, xy: tuple[float, float]) -> float:
    """xy distance from a point to the object's rotated footprint rectangle (0 inside)."""
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    dx, dy = xy[0] - obj.position[0], xy[1] - obj.position[1]
    u, v = c * dx + s * dy, -s * dx + c * dy
    return math.hypot(max(abs(u) - obj.size[0] / 2, 0.0), max(abs(v) - obj.size[1] / 2, 0.0))


def score_map(run: MapRun, scene: Scene, targets: set[int]) -> MapScore:
    owner = run.owners()
    per_target: dict[int, list[int]] = defaultdict(list)
    for inst_id, gt in owner.items():
        per_target[gt].append(inst_id)
    real = [i for i, gt in owner.items() if gt > 0]
    right = [i for i in real
             if run.objects.objects[i].stable_label == scene.objects[owner[i] - 1].category]
    errors = {}
    for t in targets:
        if per_target.get(t):
            inst = max((run.objects.objects[i] for i in per_target[t]),
                       key=lambda o: o.voxels.size)
            obj = scene.objects[t - 1]
            errors[t] = math.dist(inst.centroid_xyz_m[:2], obj.position[:2])
    found = [t for t in targets if per_target.get(t)]
    extra = sum(len(per_target[t]) - 1 for t in found)
    return MapScore(len(targets), len(found) / max(1, len(targets)),
                    extra / max(1, len(targets)), len(right) / max(1, len(real)),
                    len(per_target.get(0, [])), errors)
