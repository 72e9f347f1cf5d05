"""ObjectMap on frames rendered by SimWorld, and the keyframe store.

Frames: 320x240 along a survey path (navigable points ~2 m apart, 12 x 30 deg at each)
through ``two_rooms`` and a generated house. With perfect detection every object seen in
>= 3 frames with >= 200 px must get one instance with the right stable label and a
centroid on the object; with noisy detection the same within looser bounds. The map must
not depend on ``Detection.gt_instance_id`` (same map with it scrambled).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hsgnav.scene import load_scene
from hsgnav.scene.generator import generate_house
from services.mapper.detector import Detection, SimulatedDetector
from services.mapper.keyframes import KeyframeStore
from services.mapper.objects import (
    ObjectMap,
    ObjectMapSettings,
    near_share,
    voxel_centres,
    voxel_keys,
)
from services.sim.camera import CameraProfile
from tests.conftest import DATA
from tests.mapper_frames import (
    build_map,
    distance_to_footprint_m,
    render_survey,
    score_map,
    visible_objects,
)

PROFILE = CameraProfile(width_px=320, height_px=240)
CAMERA = PROFILE.pinhole()


@pytest.fixture(scope="module")
def two_rooms():
    scene = load_scene(DATA / "two_rooms.scene.json")
    return scene, render_survey(scene, PROFILE, spacing_m=2.0)


@pytest.fixture(scope="module")
def house():
    scene = generate_house(11, "house_objects")
    return scene, render_survey(scene, PROFILE, spacing_m=2.0)


# -- voxel keys -------------------------------------------------------------------------


def test_voxel_keys_round_trip_and_neighbourhood_share():
    pts = np.array([[0.01, 0.01, 0.01], [-0.01, 2.49, 0.31], [0.03, 0.02, 0.04]])
    keys = voxel_keys(pts, 0.05)
    assert keys.size == 2 and np.all(np.diff(keys) > 0)      # sorted, deduplicated
    centres = voxel_centres(keys, 0.05)
    assert np.allclose(sorted(map(tuple, centres)), [(-0.025, 2.475, 0.325),
                                                     (0.025, 0.025, 0.025)])
    ref = voxel_keys(np.array([[0.0, 0.0, 0.0]]) + 0.001, 0.05)
    near = voxel_keys(np.array([[0.06, -0.04, 0.06], [0.16, 0.0, 0.0]]), 0.05)
    assert near_share(near, ref) == 0.5                     # diagonal neighbour yes, 3 away no


# -- maps on rendered frames --------------------------------------------------------------


def _check_perfect(scene, shots):
    run = build_map(shots, CAMERA, SimulatedDetector("perfect", seed=0))
    targets = visible_objects(shots)
    score = score_map(run, scene, targets)
    assert score.n_targets >= 3 and score.recall == 1.0
    assert score.duplicates <= 0.10
    assert score.label_accuracy == 1.0 and score.n_false == 0
    for t, err in score.centroid_errors_m.items():
        obj = scene.objects[t - 1]
        if max(obj.size[:2]) <= 1.2:  # a long object seen in parts may be split (counter)
            assert err <= 0.3, (obj.category, err)
    for inst_id, gt in run.owners().items():
        centroid = run.objects.objects[inst_id].centroid_xyz_m[:2]
        assert distance_to_footprint_m(scene.objects[gt - 1], centroid) <= 0.1
    assert np.mean(list(score.centroid_errors_m.values())) <= 0.15
    return run, score


def test_perfect_detection_two_rooms_one_instance_per_object(two_rooms):
    scene, shots = two_rooms
    run, score = _check_perfect(scene, shots)
    assert len(run.objects.objects) == 3
    sofa = next(o for o in run.objects.objects.values() if o.stable_label == "sofa")
    assert sofa.color_name == "blue"
    assert sofa.label_confidence == 1.0 and sofa.n_observations >= 3
    lo, hi = np.array(sofa.bbox_min_xyz_m), np.array(sofa.bbox_max_xyz_m)
    assert np.all(lo <= sofa.centroid_xyz_m) and np.all(sofa.centroid_xyz_m <= hi)
    hull = np.array(sofa.footprint_xy_m())
    assert 3 <= len(hull) <= 32
    assert hull[:, 0].min() >= 0.9 and hull[:, 0].max() <= 3.1    # sofa spans x 1..3
    x, y = hull[:, 0], hull[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert 0.5 < area <= 2.0 * 0.9 + 0.3                       # counter-clockwise, ~1.8 m2


def test_perfect_detection_house(house):
    scene, shots = house
    _, score = _check_perfect(scene, shots)
    assert score.n_targets >= 30
    print(f"\nperfect house: recall {score.recall:.2f} duplicates {score.duplicates:.2f} "
          f"labels {score.label_accuracy:.2f} targets {score.n_targets}")


def test_noisy_detection_house_looser_bounds(house):
    scene, shots = house
    run = build_map(shots, CAMERA, SimulatedDetector("noisy", seed=0))
    score = score_map(run, scene, visible_objects(shots))
    print(f"\nnoisy house: recall {score.recall:.2f} duplicates {score.duplicates:.2f} "
          f"labels {score.label_accuracy:.2f} false {score.n_false}")
    assert score.recall >= 0.9
    assert score.duplicates <= 0.25
    assert score.label_accuracy >= 0.85
    assert score.n_false <= 0.1 * len(shots)                  # ~0.05 FP per frame
    assert np.median(list(score.centroid_errors_m.values())) <= 0.3


def _snapshot(objects: ObjectMap) -> list[tuple]:
    return [(i, o.voxels.tobytes(), sorted(o.label_scores.items()), o.n_observations,
             o.color_name) for i, o in sorted(objects.objects.items())]


def test_map_never_reads_gt_instance_id(house):
    scene, shots = house
    shots = shots[:96]
    honest = build_map(shots, CAMERA, SimulatedDetector("noisy", seed=5))
    scrubbed = build_map(shots, CAMERA, SimulatedDetector("noisy", seed=5), scrub_gt=True)
    assert _snapshot(honest.objects) == _snapshot(scrubbed.objects)
    assert len(honest.objects.objects) > 5


def test_periodic_merge_reports_removed_ids_and_sums_labels(two_rooms):
    scene, shots = two_rooms
    shot = next(s for s in shots if (s.frame.instance_id == 1).sum() > 2000)  # the sofa
    mask = shot.frame.instance_id == 1
    cols = np.flatnonzero(mask.any(axis=0))
    lo, hi = np.percentile(cols, [35, 65]).astype(int)
    left, right = mask.copy(), mask.copy()
    left[:, hi:] = False                                      # two overlapping parts
    right[:, :lo] = False
    settings = ObjectMapSettings(relabel_overlap_threshold=0.95, merge_overlap_threshold=0.2,
                                 merge_every_steps=10)
    objects = ObjectMap(settings)
    f = shot.frame
    args = (f.depth_m, f.rgb, CAMERA, shot.x_m, shot.y_m, shot.yaw_rad)
    (first,), _ = objects.integrate([Detection(left, "sofa", 0.9)], *args, step=0)
    (second,), gone = objects.integrate([Detection(right, "armchair", 0.4)], *args, step=1)
    assert len(objects.objects) == 2 and not gone             # another label: not associated
    assert objects.integrate([], *args, step=5) == (set(), set())
    assert len(objects.objects) == 2                         # labels incompatible: no merge
    objects.objects[first].label_scores["armchair"] = 0.1    # now compatible labels
    up, gone = objects.integrate([], *args, step=10)
    assert (up, gone) == ({first}, {second}) and objects.last_merges == {second: first}
    kept = objects.objects[first]
    assert list(objects.objects) == [first]
    assert kept.stable_label == "sofa" and kept.label_scores["armchair"] == pytest.approx(0.5)
    assert kept.n_observations == 2 and (kept.first_seen_step, kept.last_seen_step) == (0, 1)


def test_integrate_ignores_detections_without_depth(two_rooms):
    _, shots = two_rooms
    f = shots[0].frame
    mask = np.zeros(f.depth_m.shape, bool)
    mask[:5, :5] = True
    depth = np.zeros_like(f.depth_m)
    objects = ObjectMap()
    up, gone = objects.integrate([Detection(mask, "chair", 0.8)], depth, f.rgb, CAMERA,
                                 0.0, 0.0, 0.0, step=0)
    assert up == set() and gone == set() and objects.last_assignment == [0]


# -- keyframes ----------------------------------------------------------------------------


def test_keyframe_store_is_bounded_and_returns_decodable_jpegs(two_rooms):
    _, shots = two_rooms
    store = KeyframeStore(max_keyframes=4, every_steps=5)
    kept = []
    for k, shot in enumerate(shots[:30]):
        ids = [int(i) for i in np.unique(shot.frame.instance_id) if i > 0]
        kf = store.maybe_add(k, shot.frame.rgb, shot.x_m, shot.y_m, shot.yaw_rad, ids)
        if kf is not None:
            kept.append(kf)
    assert len(store) == 4 and store.ids() == kept[-4:]
    assert len(kept) >= 30 // 5
    assert store.get(kept[0]) is None                         # evicted
    kf = store.get(kept[-1])
    rgb = kf.decode_rgb()
    assert rgb.shape == shots[0].frame.rgb.shape and rgb.dtype == np.uint8
    src = shots[kf.step].frame.rgb.astype(float)
    assert np.abs(rgb.astype(float) - src).mean() < 6.0        # JPEG q85 is close
    assert math.isclose(kf.x_m, shots[kf.step].x_m)


def test_keyframe_store_adds_early_for_new_objects():
    store = KeyframeStore(every_steps=10)
    img = np.zeros((8, 8, 3), np.uint8)
    assert store.maybe_add(0, img, 0, 0, 0, [1]) == 0
    assert store.maybe_add(1, img, 0, 0, 0, [1]) is None
    assert store.maybe_add(2, img, 0, 0, 0, [1, 2]) == 1     # object 2 is new
    assert store.maybe_add(12, img, 0, 0, 0, []) == 2        # every_steps passed
    assert store.maybe_add(13, img, 0, 0, 0, [], force=True) == 3
    store.set_objects(3, [7, 5])
    assert store.get(3).object_ids == (5, 7)
    assert store.maybe_add(14, img, 0, 0, 0, [7]) is None     # 7 is no longer new


def test_detection_replace_keeps_mask(two_rooms):
    _, shots = two_rooms
    d = Detection(shots[0].frame.instance_id > 0, "sofa", 0.5, 3)
    assert replace(d, gt_instance_id=0).mask is d.mask
