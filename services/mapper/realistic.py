"""The ``realistic`` simulated detector: errors tied to an instance and a viewpoint.

A real open-vocabulary segmenter does not err independently per frame: an armchair reads
as a sofa from some angles *every* time, a white cabinet as a refrigerator from the side,
a patch of wall as a radiator whenever it is seen from the doorway. So here each error is
a deterministic function of (the detector seed, a stable instance key, a viewpoint bin):
a hash of them gives a uniform ``u`` in [0, 1) and ``u`` picks the outcome from a table.
The same instance seen from the same bin gets the same label on every frame and in every
episode in the same house (the seed is the mapper's ``detector_seed``, not the episode's).

- *Instance key*: the sim's instance id (``k + 1`` for the scene's ``k``-th object, stable
  for a house) with its true category (two houses' ``k``-th objects differ).
- *Viewpoint bin*: the camera's bearing around the object in ``bearing_bins`` sectors
  and its distance against ``distance_edges_m``; the object's position is the median of
  its mask's pixels back-projected with their depth (camera + pose of the input), as a
  real pipeline could. Without a camera, every view is bearing bin 0.
- *Confusions*: :data:`CONFUSIONS`, asymmetric (true category -> prompt phrase, base
  probability per viewpoint bin, optionally only for some measured colours), scaled by
  ``distance_scale`` per distance bin; a small per-frame component
  (``frame_confusion_prob`` within the noisy profile's groups) remains.
- *Misses*: per viewpoint bin with ``view_miss_prob`` (an object hidden in clutter from
  one side), and per frame as the noisy profile (distance and area).
- *False positives*: anchored to the world. The frame is cut into ``fp_grid`` cells;
  each cell whose centre is background with depth is back-projected, the point is
  quantised to ``fp_site_m`` and, with ``fp_site_prob`` per (site, bearing bin), the
  detector hallucinates a phrase of the open prompt there (the cell's background pixels
  within ``fp_depth_band_m`` of the centre's depth), on every frame that sees it so.
- *Labels* are prompt phrases (``labels.py``) normalised to the mapper's class names;
  false labels may name things no house holds (ottoman, radiator, bidet, ...).
- *Colours* are measured from the mask's pixels in the frame with the generic basic
  colour terms (``color_terms.py``) and travel in ``Detection.color``.

Randomness per frame comes from ``numpy.random.default_rng(seed)``, reseeded by
:meth:`RealisticDetector.reset` (per episode); the view-tied parts from the fixed seed.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from services.mapper.color_terms import MeasuredColor, measure_color
from services.mapper.detector import (
    PROFILES,
    Detection,
    DetectorInput,
    NoiseProfile,
    _erode,
    confusable_labels,
    visible_instances,
)
from services.mapper.labels import PROMPT_VOCABULARY, class_name, phrases_of


@dataclass(frozen=True)
class Confusion:
    """With probability ``p`` per viewpoint bin, the category answers as ``phrase``;
    with ``colors``, only when the mask's measured colour term is one of them."""

    phrase: str
    p: float
    colors: tuple[str, ...] = ()


def _c(phrase: str, p: float, *colors: str) -> Confusion:
    return Confusion(phrase, p, colors)


# True category -> how it is misread. Probabilities are per (instance, viewpoint bin) at
# the middle distance; the sum per category is the share of views it is wrong from.
CONFUSIONS: dict[str, tuple[Confusion, ...]] = {
    # Upholstered seat with arms: a wide one from the front is a small sofa.
    "armchair": (_c("sofa", 0.20), _c("chair", 0.06)),
    # From behind or the side the backrest looks padded / disappears.
    "chair": (_c("armchair", 0.06), _c("stool", 0.04)),
    # A seat without a back: chair from above, ottoman when padded, side table when round.
    "stool": (_c("chair", 0.10), _c("ottoman", 0.06), _c("side table", 0.04)),
    # A long low seat: a sofa without cushions, a coffee table from the side.
    "bench": (_c("sofa", 0.08), _c("coffee table", 0.06), _c("footstool", 0.04)),
    "sofa": (_c("armchair", 0.04), _c("bed", 0.03)),
    "bed": (_c("sofa", 0.05),),
    # Tables differ by height and context more than by shape; "table" is the generic answer.
    "dining_table": (_c("desk", 0.06), _c("table", 0.06), _c("kitchen island", 0.03)),
    "coffee_table": (_c("bench", 0.05), _c("side table", 0.05), _c("table", 0.05)),
    "side_table": (_c("nightstand", 0.15), _c("stool", 0.05), _c("table", 0.04)),
    "desk": (_c("dining table", 0.06), _c("table", 0.05), _c("counter", 0.03)),
    "kitchen_island": (_c("counter", 0.12), _c("dining table", 0.05)),
    "counter": (_c("kitchen island", 0.10), _c("desk", 0.06), _c("cabinet", 0.04)),
    # Boxes with doors or drawers: the name depends on height and room, not on the look;
    # a white or light-gray one from the side is a refrigerator's plain panel.
    "cabinet": (_c("refrigerator", 0.25, "white", "gray"), _c("dresser", 0.06),
                _c("sideboard", 0.05)),
    "wardrobe": (_c("refrigerator", 0.15, "white", "gray"), _c("cabinet", 0.08),
                 _c("door", 0.04)),
    "dresser": (_c("cabinet", 0.12), _c("sideboard", 0.05), _c("nightstand", 0.03)),
    "nightstand": (_c("cabinet", 0.12), _c("side table", 0.06), _c("dresser", 0.03)),
    "tv_stand": (_c("cabinet", 0.08), _c("dresser", 0.04), _c("sideboard", 0.05)),
    "bookshelf": (_c("cabinet", 0.06), _c("shelf", 0.08)),
    "shoe_rack": (_c("shelf", 0.10), _c("bench", 0.05)),
    # Thin vertical things with a top: a leafy silhouette, a lamp's pole.
    "coat_rack": (_c("lamp", 0.10), _c("potted tree", 0.08)),
    "lamp": (_c("vase", 0.06), _c("plant", 0.05, "green"), _c("coat rack", 0.03)),
    "plant": (_c("vase", 0.06), _c("lamp", 0.03)),
    # White boxes of the kitchen and laundry: the door's shape is all that differs.
    "washing_machine": (_c("dryer", 0.25),),
    "dryer": (_c("washing machine", 0.25),),
    "dishwasher": (_c("oven", 0.12), _c("washing machine", 0.05), _c("cabinet", 0.04)),
    "oven": (_c("dishwasher", 0.08), _c("microwave", 0.04)),
    "microwave": (_c("oven", 0.08), _c("tv", 0.04, "black", "gray")),
    "refrigerator": (_c("wardrobe", 0.04), _c("cabinet", 0.04), _c("door", 0.03)),
    # Open containers.
    "trash_can": (_c("bucket", 0.08), _c("laundry basket", 0.06)),
    "laundry_basket": (_c("trash can", 0.10), _c("box", 0.06)),
    # Bathroom ceramics: a toilet from the front is a bidet; a basin on a cabinet a vanity.
    "toilet": (_c("bidet", 0.08), _c("sink", 0.03)),
    "sink": (_c("vanity", 0.06), _c("cabinet", 0.05), _c("toilet", 0.02)),
    "bathtub": (_c("shower", 0.06), _c("sink", 0.03)),
    "shower": (_c("door", 0.05), _c("window", 0.05), _c("bathtub", 0.04)),
    # A heated towel rail is a radiator to anyone who has not touched it.
    "towel_rack": (_c("radiator", 0.12), _c("shelf", 0.04)),
    # Flat rectangles on a wall: a mirror shows a picture of the room; a mostly green
    # picture (of a plant) reads as a plant; a dark one as a screen.
    "mirror": (_c("picture", 0.12), _c("window", 0.06)),
    "picture": (_c("plant", 0.15, "green"), _c("tv", 0.10, "black", "gray"),
                _c("mirror", 0.04), _c("window", 0.04)),
    "tv_monitor": (_c("picture", 0.06), _c("mirror", 0.03), _c("window", 0.03)),
    "clock": (_c("picture", 0.05), _c("mirror", 0.03)),
    "piano": (_c("desk", 0.06), _c("cabinet", 0.05)),
    "fireplace": (_c("tv stand", 0.05), _c("oven", 0.04), _c("cabinet", 0.04)),
}


def _noisy_misses() -> NoiseProfile:
    return PROFILES["noisy"]


@dataclass(frozen=True)
class RealisticProfile:
    """Parameters of :class:`RealisticDetector` (see the module doc)."""

    bearing_bins: int = 8                          # 45 deg sectors around the object
    distance_edges_m: tuple[float, ...] = (1.5, 3.0)
    distance_scale: tuple[float, ...] = (0.6, 1.0, 1.5)  # confusion p x this, per bin
    confusions: dict[str, tuple[Confusion, ...]] = field(
        default_factory=lambda: dict(CONFUSIONS))
    view_miss_prob: float = 0.05
    # Per-frame misses, the per-frame confusion groups and the true-label score drop are
    # the noisy profile's; its confusion_prob and false positives are not used.
    frame: NoiseProfile = field(default_factory=_noisy_misses)
    frame_confusion_prob: float = 0.02
    true_score_mean: float = 0.75
    score_sd: float = 0.05                          # per-frame score noise
    confused_score_range: tuple[float, float] = (0.35, 0.70)  # per view, from the hash
    fp_grid: tuple[int, int] = (6, 8)               # rows x columns of candidate cells
    fp_site_m: float = 0.5
    fp_site_prob: float = 0.002
    fp_depth_band_m: float = 0.3
    fp_score_range: tuple[float, float] = (0.15, 0.45)
    erode_px: int = 1
    color_erode_px: int = 2
    vocabulary: tuple[str, ...] = PROMPT_VOCABULARY


REALISTIC = RealisticProfile()


def unit_hash(*key: object) -> float:
    """A uniform number in [0, 1) that is a deterministic function of ``key``."""
    digest = hashlib.blake2b(repr(key).encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") / 2.0**64


def bearing_bin(camera_xy_m: tuple[float, float], object_xy_m: tuple[float, float],
                bins: int) -> int:
    """Sector (0 .. bins-1, counter-clockwise from -x) of the camera seen from the object."""
    angle = math.atan2(camera_xy_m[1] - object_xy_m[1], camera_xy_m[0] - object_xy_m[0])
    return int((angle + math.pi) / (2 * math.pi) * bins) % bins


def distance_bin(distance_m: float, edges_m: tuple[float, ...]) -> int:
    return int(np.searchsorted(np.asarray(edges_m), distance_m, side="right"))


def _world_xy(frame: DetectorInput, rows: np.ndarray, cols: np.ndarray, depth: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """World x, y of pixels with depth along the optical axis (hsgnav.geometry frames)."""
    cam = frame.camera
    assert cam is not None
    right = (cols - cam.cx_px) / cam.fx_px * depth
    c, s = math.cos(frame.yaw_rad), math.sin(frame.yaw_rad)
    return frame.x_m + depth * c + right * s, frame.y_m + depth * s - right * c


class RealisticDetector:
    """A :class:`~services.mapper.detector.Detector` whose errors repeat per instance and
    viewpoint (see the module doc). ``seed`` keys the view-tied errors (fixed for a house
    across episodes); :meth:`reset` reseeds only the per-frame randomness."""

    def __init__(self, profile: RealisticProfile = REALISTIC, seed: int = 0,
                 min_pixels: int = 50) -> None:
        self.profile = profile
        self.seed = seed
        self.min_pixels = min_pixels
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def detect(self, frame: DetectorInput) -> list[Detection]:
        detections = []
        for inst, category, area_px in visible_instances(frame, self.min_pixels):
            det = self._detect_instance(frame, inst, category, area_px)
            if det is not None:
                detections.append(det)
        return detections + self._false_positives(frame)

    # -- instances ----------------------------------------------------------------------

    def view(self, frame: DetectorInput, mask: np.ndarray) -> tuple[int, int, float]:
        """(bearing bin, distance bin, distance m) of the camera around the masked object."""
        prof = self.profile
        rows, cols = np.nonzero(mask)
        depth = frame.depth_m[rows, cols]
        valid = depth > 0
        if not valid.any():
            d_m = prof.frame.no_depth_distance_m
            return 0, distance_bin(d_m, prof.distance_edges_m), d_m
        rows, cols, depth = rows[valid], cols[valid], depth[valid]
        step = max(1, rows.size // 256)
        rows, cols, depth = rows[::step], cols[::step], depth[::step].astype(np.float64)
        median_m = float(np.median(depth))
        if frame.camera is None:
            return 0, distance_bin(median_m, prof.distance_edges_m), median_m
        near = np.abs(depth - median_m) <= 0.5      # not the wall behind a mask's edge
        xs, ys = _world_xy(frame, rows[near], cols[near], depth[near])
        centre = (float(np.median(xs)), float(np.median(ys)))
        d_m = math.hypot(frame.x_m - centre[0], frame.y_m - centre[1])
        return (bearing_bin((frame.x_m, frame.y_m), centre, prof.bearing_bins),
                distance_bin(d_m, prof.distance_edges_m), d_m)

    def _detect_instance(self, frame: DetectorInput, inst: int, category: str, area_px: int
                         ) -> Detection | None:
        prof, rng = self.profile, self._rng
        mask = frame.instance_id == inst
        bearing, dist_bin, distance_m = self.view(frame, mask)
        key = (self.seed, inst, category, bearing, dist_bin)
        if unit_hash("miss", *key) < prof.view_miss_prob:
            return None
        if rng.random() < prof.frame.miss_probability(distance_m, area_px):
            return None
        if prof.erode_px > 0:
            mask = _erode(mask, prof.erode_px)
            if mask.sum() < max(1, self.min_pixels):
                return None
        color = measure_color(frame.rgb, mask, prof.color_erode_px)
        phrase, score = self._phrase_and_score(key, category, color, dist_bin, distance_m)
        return Detection(mask, class_name(phrase), score, inst, color)

    def _phrase_and_score(self, key: tuple, category: str, color: MeasuredColor,
                          dist_bin: int, distance_m: float) -> tuple[str, float]:
        prof, rng = self.profile, self._rng
        scale = prof.distance_scale[min(dist_bin, len(prof.distance_scale) - 1)]
        u, acc = unit_hash("label", *key), 0.0
        noise = float(rng.normal(0.0, prof.score_sd)) if prof.score_sd > 0 else 0.0
        lo, hi = prof.confused_score_range
        for conf in prof.confusions.get(category, ()):
            if conf.colors and color[0] not in conf.colors:
                continue
            acc += conf.p * scale
            if u < acc:
                score = lo + (hi - lo) * unit_hash("score", *key)
                return conf.phrase, float(np.clip(score + noise, 0.05, 1.0))
        others = confusable_labels(category, prof.frame.confusion_groups)
        if prof.frame_confusion_prob > 0 and others and rng.random() < prof.frame_confusion_prob:
            label = others[int(rng.integers(len(others)))]
            return label, float(np.clip(lo + noise, 0.05, 1.0))
        phrases = phrases_of(category)   # the true class, under one of its phrases
        phrase = phrases[int(unit_hash("phrase", *key) * len(phrases))]
        mean = prof.true_score_mean - prof.frame.score_drop_per_m * max(
            0.0, distance_m - prof.frame.miss_near_m)
        return phrase, float(np.clip(mean + noise, 0.05, 1.0))

    # -- false positives ----------------------------------------------------------------

    def _false_positives(self, frame: DetectorInput) -> list[Detection]:
        prof = self.profile
        if frame.camera is None or prof.fp_site_prob <= 0:
            return []
        height, width = frame.instance_id.shape
        n_rows, n_cols = prof.fp_grid
        ch, cw = height // n_rows, width // n_cols
        out = []
        for i in range(n_rows):
            for j in range(n_cols):
                r, c = i * ch + ch // 2, j * cw + cw // 2
                d = float(frame.depth_m[r, c])
                if frame.instance_id[r, c] != 0 or d <= 0:
                    continue
                xs, ys = _world_xy(frame, np.array([r]), np.array([c]), np.array([d]))
                cam = frame.camera
                z = cam.height_m - (r - cam.cy_px) / cam.fy_px * d
                site = tuple(int(math.floor(v / prof.fp_site_m)) for v in (xs[0], ys[0], z))
                bearing = bearing_bin((frame.x_m, frame.y_m), (xs[0], ys[0]),
                                      prof.bearing_bins)
                key = (self.seed, "fp", site, bearing)
                if unit_hash("site", *key) >= prof.fp_site_prob:
                    continue
                det = self._fp_detection(frame, key, (i * ch, j * cw, ch, cw), d)
                if det is not None:
                    out.append(det)
        return out

    def _fp_detection(self, frame: DetectorInput, key: tuple,
                      cell: tuple[int, int, int, int], depth_m: float) -> Detection | None:
        prof = self.profile
        r0, c0, ch, cw = cell
        window = (slice(r0, r0 + ch), slice(c0, c0 + cw))
        mask = np.zeros(frame.instance_id.shape, dtype=bool)
        mask[window] = ((frame.instance_id[window] == 0) & (frame.depth_m[window] > 0)
                        & (np.abs(frame.depth_m[window] - depth_m) <= prof.fp_depth_band_m))
        if mask.sum() < max(1, self.min_pixels):
            return None
        phrase = prof.vocabulary[int(unit_hash("fp label", *key) * len(prof.vocabulary))]
        lo, hi = prof.fp_score_range
        score = lo + (hi - lo) * unit_hash("fp score", *key)
        color = measure_color(frame.rgb, mask, prof.color_erode_px)
        return Detection(mask, class_name(phrase), float(score), 0, color)
