"""SimulatedDetector: exact under the perfect profile, statistically right under the noisy one.

Synthetic frames (rectangles of known ids at known depths) make the rates checkable:
the noisy profile's documented miss, confusion and false-positive rates must show up over
many frames, confusions must stay inside their groups, and everything is seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from hsgnav.scene.catalogue import CATEGORIES
from services.mapper.detector import (
    CONFUSION_GROUPS,
    PROFILES,
    VOCABULARY,
    DetectorInput,
    NoiseProfile,
    SimulatedDetector,
    confusable_labels,
)

H, W = 120, 160


def frame(boxes: list[tuple[int, str, tuple[int, int, int, int], float]], step: int = 0,
          background_m: float = 3.0, size: tuple[int, int] = (H, W)) -> DetectorInput:
    """Instances ``(id, category, (r0, r1, c0, c1), depth_m)`` over a background wall."""
    ids = np.zeros(size, np.int32)
    depth = np.full(size, background_m, np.float32)
    cats = {}
    for inst, cat, (r0, r1, c0, c1), d in boxes:
        ids[r0:r1, c0:c1] = inst
        depth[r0:r1, c0:c1] = d
        cats[inst] = cat
    rgb = np.full(size + (3,), 128, np.uint8)
    return DetectorInput(rgb, depth, ids, cats, step)


def test_vocabulary_and_groups_name_catalogue_categories():
    assert set(VOCABULARY) == set(CATEGORIES)
    for members in CONFUSION_GROUPS.values():
        assert set(members) <= set(VOCABULARY)
    assert "chair" in confusable_labels("armchair", CONFUSION_GROUPS)
    assert "sofa" in confusable_labels("armchair", CONFUSION_GROUPS)
    assert confusable_labels("piano", CONFUSION_GROUPS) == ()


def test_perfect_profile_returns_exactly_the_visible_instances():
    f = frame([(1, "sofa", (10, 60, 10, 80), 2.0),      # 3500 px
               (2, "plant", (70, 77, 100, 107), 1.0),   # 49 px: under min_pixels
               (3, "lamp", (70, 80, 120, 125), 1.5),    # 50 px: exactly min_pixels
               (5, "chair", (90, 110, 10, 40), 9.0)])   # beyond depth range: still seen
    f.depth_m[f.instance_id == 5] = 0.0
    f.instance_categories.pop(5)                       # ... but the sensor did not name it
    dets = SimulatedDetector("perfect", seed=3, min_pixels=50).detect(f)
    assert [(d.gt_instance_id, d.label, d.score) for d in dets] == [(1, "sofa", 1.0),
                                                                     (3, "lamp", 1.0)]
    for d in dets:
        assert d.mask.dtype == bool and d.mask.shape == (H, W)
        assert np.array_equal(d.mask, f.instance_id == d.gt_instance_id)


def _rate(detector: SimulatedDetector, f: DetectorInput, inst: int, n: int) -> float:
    seen = sum(any(d.gt_instance_id == inst for d in detector.detect(f)) for _ in range(n))
    return 1.0 - seen / n


def test_noisy_misses_rise_with_distance_and_with_small_area():
    prof = PROFILES["noisy"]
    det = SimulatedDetector(prof, seed=0)
    big = (0, 60, 0, 60)                                     # 3600 px
    near = _rate(det, frame([(1, "sofa", big, 1.0)]), 1, 1500)
    mid = _rate(det, frame([(1, "sofa", big, 3.0)]), 1, 1500)
    far = _rate(det, frame([(1, "sofa", big, 4.9)]), 1, 1500)
    small = _rate(det, frame([(1, "sofa", (0, 10, 0, 10), 1.0)]), 1, 1500)   # 100 px
    assert near == pytest.approx(prof.miss_probability(1.0, 3600), abs=0.03)
    assert far == pytest.approx(prof.miss_probability(4.9, 3600), abs=0.05)
    assert near < mid < far
    assert 0.08 <= near <= 0.13 and 0.42 <= far <= 0.56
    assert small == pytest.approx(prof.miss_probability(1.0, 100), abs=0.05) and small > near


def test_noisy_confusions_stay_in_groups_and_score_lower():
    det = SimulatedDetector("noisy", seed=1)
    f = frame([(1, "armchair", (0, 50, 0, 50), 1.0), (2, "piano", (60, 110, 0, 50), 1.0),
               (3, "oven", (0, 50, 60, 110), 1.0)])
    truth = f.instance_categories
    labels: dict[int, list[str]] = {1: [], 2: [], 3: []}
    true_scores, confused_scores = [], []
    for _ in range(1500):
        for d in det.detect(f):
            if d.gt_instance_id == 0:
                continue
            labels[d.gt_instance_id].append(d.label)
            cat = truth[d.gt_instance_id]
            (true_scores if d.label == cat else confused_scores).append(d.score)
            assert d.label == cat or d.label in confusable_labels(cat, CONFUSION_GROUPS)
            assert 0.0 < d.score <= 1.0
    assert set(labels[2]) == {"piano"}                       # in no group: never confused
    grouped = labels[1] + labels[3]
    confusion = sum(lab not in ("armchair", "oven") for lab in grouped) / len(grouped)
    assert confusion == pytest.approx(PROFILES["noisy"].confusion_prob, abs=0.025)
    assert np.mean(true_scores) > np.mean(confused_scores) + 0.15


def test_noisy_false_positives_at_the_configured_rate_on_background_only():
    det = SimulatedDetector("noisy", seed=2)
    f = frame([(1, "bed", (20, 100, 20, 100), 2.0)], size=(240, 320))
    f.depth_m[:30, :] = 0.0                                  # no reading at the top
    n_frames, fps = 2000, []
    for _ in range(n_frames):
        fps += [d for d in det.detect(f) if d.gt_instance_id == 0]
    rate = len(fps) / n_frames
    assert rate == pytest.approx(PROFILES["noisy"].fp_per_frame, abs=0.02)
    lo, hi = PROFILES["noisy"].fp_score_range
    for d in fps:
        assert not (d.mask & (f.instance_id > 0)).any()
        assert not (d.mask & (f.depth_m == 0)).any()
        assert d.mask.sum() >= det.min_pixels and lo <= d.score <= hi
        assert d.label in VOCABULARY


def test_noisy_masks_are_eroded_subsets_of_the_instance():
    det = SimulatedDetector(NoiseProfile(erode_px=1), seed=0)
    f = frame([(1, "sofa", (10, 60, 10, 80), 2.0)])
    (d,) = det.detect(f)
    assert (d.mask <= (f.instance_id == 1)).all()
    assert d.mask.sum() == 48 * 68                           # one pixel off every edge


def test_detector_is_deterministic_by_seed_and_reset():
    frames = [frame([(1, "chair", (0, 40, 0, 40), 1.0 + 0.03 * k),
                     (2, "sofa", (50, 110, 50, 150), 2.0 + 0.02 * k)], step=k)
              for k in range(100)]

    def run(det: SimulatedDetector) -> list[tuple]:
        return [(d.gt_instance_id, d.label, round(d.score, 9), int(d.mask.sum()))
                for f in frames for d in det.detect(f)]

    a = run(SimulatedDetector("noisy", seed=7))
    assert a == run(SimulatedDetector("noisy", seed=7))
    assert a != run(SimulatedDetector("noisy", seed=8))
    det = SimulatedDetector("noisy", seed=99)
    run(det)
    det.reset(7)
    assert run(det) == a
