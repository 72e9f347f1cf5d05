"""The 2-D detector interface of the mapper and a simulated open-vocabulary detector.

The paper (Sec. 4.2) runs an open-vocabulary segmenter (YOLOE) on each RGB frame and lifts
its instance masks to 3-D following ConceptGraphs. In simulation, the sim delivers a
semantic sensor like habitat's: a per-pixel instance id and, for the ids in the frame,
their true category. :class:`SimulatedDetector` turns that into *detections* (mask, label,
score) through a :class:`NoiseProfile`: misses that grow with distance and shrink with
pixel area, confusions between similar categories, false positives on background, and
eroded mask edges. Everything downstream (association, fusion, the scene graph) sees only
detections + depth + pose, never the sensor itself.

``Detection.gt_instance_id`` is bookkeeping for evaluation only: the mapper never reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np

from hsgnav.geometry import PinholeCamera
from services.mapper.labels import CLASSES


@dataclass(frozen=True)
class Detection:
    """One 2-D instance: a boolean mask [H, W], an open-vocabulary label and a score.

    ``gt_instance_id``: the sim's instance id behind the mask (0 for a false positive);
    for evaluation only, never used by the mapper.
    """

    mask: np.ndarray
    label: str
    score: float
    gt_instance_id: int = 0
    # (colour name, RGB in [0, 1], share of the mask) measured by the detector; None: the
    # object map names the colour itself (services/mapper/colors.py).
    color: tuple[str, tuple[float, float, float], float] | None = None


@dataclass(frozen=True)
class DetectorInput:
    """What a detector sees of one observation (the sim's semantic sensor included).

    ``camera`` and the agent's pose (``x_m``, ``y_m``, ``yaw_rad``) let a detector place
    what it sees in the world (the realistic profile's viewpoint bins); None: unknown.
    """

    rgb: np.ndarray                      # uint8 [H, W, 3]
    depth_m: np.ndarray                  # float32 [H, W], 0 = no reading
    instance_id: np.ndarray              # int32 [H, W], 0 = no object
    instance_categories: dict[int, str]  # instance id -> true category, ids in the frame
    step: int
    camera: PinholeCamera | None = None
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


class Detector(Protocol):
    def detect(self, frame: DetectorInput) -> list[Detection]: ...


# Groups of categories a detector plausibly mixes up (similar shape or function). A label
# may sit in several groups; a confusion picks uniformly among the other members of all
# groups that hold the true label. Labels in no group are never confused.
CONFUSION_GROUPS: dict[str, tuple[str, ...]] = {
    "seating": ("chair", "armchair", "stool", "bench"),
    "couch": ("sofa", "armchair"),
    "tables": ("dining_table", "coffee_table", "side_table", "desk", "kitchen_island",
               "counter"),
    "storage": ("cabinet", "dresser", "nightstand", "wardrobe", "tv_stand", "bookshelf",
                "shoe_rack"),
    "flat_on_wall": ("tv_monitor", "picture", "mirror", "clock"),
    "bathroom": ("toilet", "sink", "bathtub", "shower"),
    "appliances": ("refrigerator", "washing_machine", "dryer", "dishwasher", "oven",
                   "microwave"),
    "bins": ("trash_can", "laundry_basket"),
    "tall_thin": ("lamp", "coat_rack", "plant"),
    "bed_like": ("bed", "sofa"),
}

# The detector's text prompt (noisy, perfect): the mapper's class names (false positives
# draw from it); the realistic profile prompts with a larger open list (labels.py).
VOCABULARY: tuple[str, ...] = CLASSES


def confusable_labels(label: str, groups: dict[str, tuple[str, ...]]) -> tuple[str, ...]:
    """The other members of every group that holds ``label``, sorted (deterministic)."""
    others = {m for members in groups.values() if label in members for m in members}
    others.discard(label)
    return tuple(sorted(others))


@dataclass(frozen=True)
class NoiseProfile:
    """How a simulated detector errs. Distances are the median valid depth of the mask.

    - miss: ``p = miss_base + miss_slope_per_m * max(0, d - miss_near_m)``, plus
      ``small_miss_extra * (1 - area / small_area_px)`` for masks smaller than
      ``small_area_px``, clipped to ``miss_max``; masks under the detector's
      ``min_pixels`` are always missed. A mask without valid depth counts as
      ``no_depth_distance_m`` away.
    - confusion: with ``confusion_prob`` the label is replaced by a uniformly chosen
      member of its :data:`CONFUSION_GROUPS`.
    - scores: true labels ~ N(``true_score_mean``, ``score_sd``), lowered by
      ``score_drop_per_m`` per metre beyond ``miss_near_m``; confused labels
      ~ N(``confused_score_mean``, ``score_sd``); both clipped to [0.05, 1].
    - false positives: a Poisson number per frame (mean ``fp_per_frame``); each is a random
      rectangle (sides drawn in ``fp_size_px``) restricted to background pixels with
      valid depth, a random label of the vocabulary and a score uniform in
      ``fp_score_range``.
    - ``erode_px``: mask edges eroded by this many pixels (segmenters are unsure at edges;
      it also keeps masks off the depth discontinuity behind an object).
    """

    miss_base: float = 0.0
    miss_near_m: float = 1.5
    miss_slope_per_m: float = 0.0
    small_area_px: int = 0
    small_miss_extra: float = 0.0
    miss_max: float = 0.9
    no_depth_distance_m: float = 5.0
    confusion_prob: float = 0.0
    confusion_groups: dict[str, tuple[str, ...]] = field(
        default_factory=lambda: dict(CONFUSION_GROUPS))
    true_score_mean: float = 1.0
    confused_score_mean: float = 1.0
    score_sd: float = 0.0
    score_drop_per_m: float = 0.0
    fp_per_frame: float = 0.0
    fp_size_px: tuple[int, int] = (30, 120)
    fp_score_range: tuple[float, float] = (0.10, 0.35)
    erode_px: int = 0
    vocabulary: tuple[str, ...] = VOCABULARY

    def miss_probability(self, distance_m: float, area_px: int) -> float:
        p = self.miss_base + self.miss_slope_per_m * max(0.0, distance_m - self.miss_near_m)
        if area_px < self.small_area_px:
            p += self.small_miss_extra * (1.0 - area_px / self.small_area_px)
        return float(min(max(p, 0.0), self.miss_max))


PROFILES: dict[str, NoiseProfile] = {
    # Every visible instance with >= min_pixels pixels, its true label, score 1, no FP.
    "perfect": NoiseProfile(),
    # A YOLOE-class open-vocabulary segmenter in sim: ~10 % missed up to 1.5 m, rising to
    # ~50 % at 5 m (slope 0.4 / 3.5 m); masks under 400 px (at 640x480) up to +30 %
    # more; ~8 % of labels confused within a group; true scores ~0.75 (confused ~0.5,
    # sd 0.1); ~0.05 false positives per frame at scores 0.10-0.35; 1 px edge erosion.
    "noisy": NoiseProfile(
        miss_base=0.10, miss_near_m=1.5, miss_slope_per_m=0.40 / 3.5, small_area_px=400,
        small_miss_extra=0.30, miss_max=0.9, confusion_prob=0.08, true_score_mean=0.75,
        confused_score_mean=0.50, score_sd=0.10, score_drop_per_m=0.03, fp_per_frame=0.05,
        erode_px=1),
}


class SimulatedDetector:
    """A :class:`Detector` over the sim's semantic sensor, noisy by a :class:`NoiseProfile`.

    Deterministic: the same seed and the same frames give the same detections
    (``numpy.random.default_rng``); :meth:`reset` reseeds it, e.g. per episode.
    ``min_pixels``, ``small_area_px`` and the false-positive sizes are pixels of the
    frame as given (the defaults are meant for 640x480).
    """

    def __init__(self, profile: NoiseProfile | str = "noisy", seed: int = 0,
                 min_pixels: int = 50) -> None:
        self.profile = PROFILES[profile] if isinstance(profile, str) else profile
        self.min_pixels = min_pixels
        self._confusable: dict[str, tuple[str, ...]] = {}
        self.reset(seed)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def detect(self, frame: DetectorInput) -> list[Detection]:
        detections = []
        for inst, category, area_px in visible_instances(frame, self.min_pixels):
            det = self._detect_instance(frame, inst, category, area_px)
            if det is not None:
                detections.append(det)
        detections += self._false_positives(frame)
        return detections

    def _detect_instance(self, frame: DetectorInput, inst: int, category: str, area_px: int
                         ) -> Detection | None:
        prof, rng = self.profile, self._rng
        mask = frame.instance_id == inst
        if prof.miss_base > 0 or prof.miss_slope_per_m > 0 or prof.small_miss_extra > 0:
            depth = frame.depth_m[mask]
            depth = depth[depth > 0]
            distance_m = float(np.median(depth)) if depth.size else prof.no_depth_distance_m
            p_miss = prof.miss_probability(distance_m, area_px)
            if rng.random() < p_miss:
                return None
        else:
            distance_m = 0.0
        if prof.erode_px > 0:
            mask = _erode(mask, prof.erode_px)
            if mask.sum() < max(1, self.min_pixels):
                return None
        label, score = self._label_and_score(category, distance_m)
        return Detection(mask, label, score, inst)

    def _label_and_score(self, category: str, distance_m: float) -> tuple[str, float]:
        prof, rng = self.profile, self._rng
        others = self._confusable.get(category)
        if others is None:
            others = self._confusable[category] = confusable_labels(category,
                                                                    prof.confusion_groups)
        if prof.confusion_prob > 0 and others and rng.random() < prof.confusion_prob:
            label, mean = others[int(rng.integers(len(others)))], prof.confused_score_mean
        else:
            label = category
            mean = prof.true_score_mean - prof.score_drop_per_m * max(
                0.0, distance_m - prof.miss_near_m)
        noise = rng.normal(0.0, prof.score_sd) if prof.score_sd > 0 else 0.0
        return label, float(np.clip(mean + noise, 0.05, 1.0))

    def _false_positives(self, frame: DetectorInput) -> list[Detection]:
        prof, rng = self.profile, self._rng
        if prof.fp_per_frame <= 0:
            return []
        out = []
        height, width = frame.instance_id.shape
        lo, hi = prof.fp_size_px
        for _ in range(int(rng.poisson(prof.fp_per_frame))):
            h, w = (int(rng.integers(lo, hi + 1)) for _ in range(2))
            r0 = int(rng.integers(0, max(1, height - h)))
            c0 = int(rng.integers(0, max(1, width - w)))
            mask = np.zeros((height, width), dtype=bool)
            window = (slice(r0, r0 + h), slice(c0, c0 + w))
            mask[window] = (frame.instance_id[window] == 0) & (frame.depth_m[window] > 0)
            label = prof.vocabulary[int(rng.integers(len(prof.vocabulary)))]
            score = float(rng.uniform(*prof.fp_score_range))
            if mask.sum() >= max(1, self.min_pixels):
                out.append(Detection(mask, label, score, 0))
        return out


def visible_instances(frame: DetectorInput, min_pixels: int):
    """(instance id, true category, pixels) of each instance the sensor names in the frame
    with at least ``min_pixels`` pixels, in id order: what a simulated detector may report."""
    ids = frame.instance_id.ravel()
    areas = np.bincount(ids, minlength=1) if ids.size else np.zeros(1, np.int64)
    for inst in np.flatnonzero(areas[1:] >= max(1, min_pixels)) + 1:
        category = frame.instance_categories.get(int(inst))
        if category is not None:  # the sensor did not name it: nothing to report
            yield int(inst), category, int(areas[inst])


def _erode(mask: np.ndarray, radius_px: int) -> np.ndarray:
    """Binary erosion by a (2r+1)^2 square, computed on the mask's bounding box only."""
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    r0, r1 = max(rows[0] - radius_px, 0), rows[-1] + radius_px + 1
    c0, c1 = max(cols[0] - radius_px, 0), cols[-1] + radius_px + 1
    kernel = np.ones((2 * radius_px + 1, 2 * radius_px + 1), np.uint8)
    crop = cv2.erode(np.ascontiguousarray(mask[r0:r1, c0:c1]).view(np.uint8), kernel,
                     borderValue=0)
    out = np.zeros_like(mask)
    out[r0:r1, c0:c1] = crop.view(bool)
    return out
