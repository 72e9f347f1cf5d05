"""The realistic detector: errors repeat per instance and viewpoint, follow the confusion
table, name things absent from the houses, and colours are named from the pixels.

Synthetic frames: one object (a centred rectangle at a known depth) in front of a wall,
seen by a pinhole camera placed on a circle around the object's world position, looking
at it; the viewpoint bin is then the camera's bearing around the object.
"""

from __future__ import annotations

import hashlib
import math
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from hsgnav.geometry import PinholeCamera
from hsgnav.scene.catalogue import CATEGORIES
from services.mapper.color_terms import TERMS, basic_term, measure_color, name_pixels
from services.mapper.core import DETECTOR_NAMES, MapperCore, MapperSettings, make_detector
from services.mapper.detector import Detection, DetectorInput, NoiseProfile, SimulatedDetector
from services.mapper.labels import (
    CLASSES,
    EXTRA_PHRASES,
    PROMPT_VOCABULARY,
    SYNONYMS,
    class_name,
    phrases_of,
)
from services.mapper.objects import ObjectMap
from services.mapper.realistic import (
    CONFUSIONS,
    REALISTIC,
    RealisticDetector,
    bearing_bin,
)
from services.mapper.service import MapperConfig

H, W = 120, 160
CAM = PinholeCamera(width_px=W, height_px=H, fx_px=80.0, fy_px=80.0, cx_px=W / 2,
                    cy_px=H / 2, height_m=1.0, min_depth_m=0.1, max_depth_m=10.0)
# The view-tied parts only: no per-frame misses, confusions or false positives.
VIEW_ONLY = replace(REALISTIC, frame=NoiseProfile(), frame_confusion_prob=0.0,
                    view_miss_prob=0.0, fp_site_prob=0.0)
GREY = (128, 128, 128)


def view(category: str, inst: int = 1, bearing_rad: float = 0.0, distance_m: float = 2.0,
         rgb: tuple[int, int, int] = GREY, step: int = 0, jitter_rad: float = 0.0,
         object_xy_m: tuple[float, float] = (0.0, 0.0)) -> DetectorInput:
    """The object ``inst`` seen from ``bearing_rad`` (camera position around the object)
    at ``distance_m``; ``jitter_rad`` turns the camera a little (the object stays in view)."""
    ox, oy = object_xy_m
    x, y = ox + distance_m * math.cos(bearing_rad), oy + distance_m * math.sin(bearing_rad)
    ids = np.zeros((H, W), np.int32)
    depth = np.full((H, W), distance_m + 2.0, np.float32)
    shift = int(round(-math.tan(jitter_rad) * CAM.fx_px))   # the object moves in the image
    window = (slice(40, 80), slice(60 + shift, 100 + shift))
    ids[window], depth[window] = inst, distance_m
    image = np.full((H, W, 3), 90, np.uint8)
    image[window] = rgb
    return DetectorInput(image, depth, ids, {inst: category}, step, camera=CAM, x_m=x, y_m=y,
                         yaw_rad=bearing_rad + math.pi + jitter_rad)


def labels_over_instances(category: str, n: int, detector: RealisticDetector, **kw
                          ) -> Counter:
    return Counter(d.label for i in range(1, n + 1)
                   for d in detector.detect(view(category, inst=i, **kw)))


# -- viewpoint-tied errors --------------------------------------------------------------

def test_view_bin_is_the_cameras_bearing_around_the_object():
    det = RealisticDetector(VIEW_ONLY)
    for k in range(8):
        bearing = -math.pi + (k + 0.5) * math.pi / 4
        f = view("sofa", bearing_rad=bearing, distance_m=2.5, object_xy_m=(3.0, -1.0))
        b, d_bin, d_m = det.view(f, f.instance_id == 1)
        assert b == k == bearing_bin((f.x_m, f.y_m), (3.0, -1.0), 8)
        assert d_bin == 1 and d_m == pytest.approx(2.5, abs=0.05)


def test_same_instance_and_view_bin_give_the_same_label_on_every_frame():
    for episode_seed in (0, 1, 2):
        det = RealisticDetector(VIEW_ONLY, seed=5)
        det.reset(episode_seed)           # a new episode in the same house
        for inst in range(1, 41):
            seen = {d.label for step in range(12)
                    for d in det.detect(view("armchair", inst=inst, bearing_rad=0.3,
                                             step=step, jitter_rad=0.02 * (step - 6)))}
            assert len(seen) == 1
    # With the default profile's small per-frame component, the view's label dominates.
    det = RealisticDetector(seed=5)
    for inst in range(1, 21):
        labels = Counter(d.label for step in range(30)
                         for d in det.detect(view("armchair", inst=inst, bearing_rad=0.3,
                                                  step=step)))
        if labels:   # (else: a view it is missed from, every frame)
            assert labels.most_common(1)[0][1] >= 0.85 * sum(labels.values())


def test_different_view_bins_may_read_differently():
    det = RealisticDetector(VIEW_ONLY, seed=5)
    for inst in range(1, 31):
        labels = Counter(d.label for k in range(8) for dist in (1.0, 2.0, 4.0)
                         for d in det.detect(view("armchair", inst=inst, distance_m=dist,
                                                  bearing_rad=k * math.pi / 4 + 0.1)))
        assert sum(labels.values()) == 24          # one detection per view bin
        assert labels["armchair"] >= 12            # right from most sides ...
    # ... and wrong from some: the 24 bins of one instance do not all agree.
    assert len({d.label for k in range(8) for d in det.detect(
        view("armchair", inst=1, bearing_rad=k * math.pi / 4 + 0.1, distance_m=4.0))}) > 1


def test_confusion_rates_follow_the_table_and_grow_with_distance():
    det = RealisticDetector(VIEW_ONLY, seed=1)
    n = 3000
    mid = labels_over_instances("armchair", n, det, distance_m=2.0)
    table = {c.phrase: c.p for c in CONFUSIONS["armchair"]}
    assert mid["sofa"] / n == pytest.approx(table["sofa"], abs=0.025)
    assert mid["chair"] / n == pytest.approx(table["chair"], abs=0.015)
    far = labels_over_instances("armchair", n, det, distance_m=4.0)
    assert far["sofa"] / n == pytest.approx(table["sofa"] * REALISTIC.distance_scale[2],
                                            abs=0.03)
    # Asymmetric: a sofa is rarely an armchair, an armchair often a sofa.
    sofas = labels_over_instances("sofa", n, det, distance_m=2.0)
    assert sofas["armchair"] / n < mid["sofa"] / n / 2


def test_white_cabinet_reads_as_refrigerator_wooden_one_does_not():
    det = RealisticDetector(VIEW_ONLY, seed=2)
    n = 2000
    white = labels_over_instances("cabinet", n, det, rgb=(245, 245, 242))
    wooden = labels_over_instances("cabinet", n, det, rgb=(140, 90, 50))
    assert white["refrigerator"] / n == pytest.approx(0.25, abs=0.03)
    assert wooden["refrigerator"] == 0
    assert wooden["dresser"] > 0
    green_pictures = labels_over_instances("picture", n, det, rgb=(40, 140, 50))
    assert green_pictures["plant"] / n == pytest.approx(0.15, abs=0.025)
    assert labels_over_instances("picture", n, det, rgb=(200, 40, 40))["plant"] == 0


def test_false_labels_name_things_no_house_holds():
    det = RealisticDetector(VIEW_ONLY, seed=3)
    confused = set()
    for category in CONFUSIONS:     # 100 instances each: all four by 60 (seed 3)
        confused |= set(labels_over_instances(category, 100, det, rgb=(240, 240, 240)))
    absent = confused - set(CATEGORIES)
    assert {"radiator", "bidet", "ottoman", "vase"} <= absent
    # False positives, anchored to the world: a camera sweeping a room of bare walls.
    fp_det = RealisticDetector(replace(REALISTIC, fp_site_prob=0.05), seed=3)
    fp_labels = Counter()
    for step in range(200):
        f = view("sofa", step=step, bearing_rad=step * 0.37, distance_m=1.0 + step % 5)
        for d in fp_det.detect(f):
            if d.gt_instance_id == 0:
                assert not (d.mask & (f.instance_id != 0)).any()   # background only
                fp_labels[d.label] += 1
    assert fp_labels and set(fp_labels) - set(CATEGORIES)


def test_false_positives_repeat_where_they_are_seen_again():
    det = RealisticDetector(replace(REALISTIC, fp_site_prob=0.2), seed=4)
    f = view("sofa", bearing_rad=1.0)
    first = [(d.label, d.score) for d in det.detect(f) if d.gt_instance_id == 0]
    assert first
    for step in range(1, 5):   # the same place from the same pose, later frames
        again = [(d.label, d.score) for d in det.detect(replace(f, step=step))
                 if d.gt_instance_id == 0]
        assert again == first


# -- vocabulary -------------------------------------------------------------------------

def test_prompt_vocabulary_is_larger_than_the_catalogue_and_normalises_to_classes():
    assert set(CLASSES) == set(CATEGORIES)
    assert len(PROMPT_VOCABULARY) > 2 * len(CATEGORIES)
    assert set(CONFUSIONS) <= set(CATEGORIES)
    for name in CLASSES:
        assert class_name(name) == name and class_name(name.replace("_", " ")) == name
        assert all(class_name(p) == name for p in phrases_of(name))
    assert class_name("couch") == class_name("Couch") == "sofa"
    assert class_name("television") == "tv_monitor"
    assert class_name("potted  plant") == "plant"
    assert class_name("ottoman") == "ottoman" and class_name("storage box") == "storage_box"
    assert not {class_name(p) for p in EXTRA_PHRASES} & set(CATEGORIES)
    assert set(SYNONYMS.values()) <= set(CLASSES)


def test_a_sofa_is_found_as_sofa_whichever_phrase_answered():
    det = RealisticDetector(VIEW_ONLY, seed=0)
    labels = labels_over_instances("sofa", 500, det)
    assert "couch" not in labels and labels["sofa"] > 0.8 * 500
    assert all(label in CATEGORIES for label in labels)


# -- colours ----------------------------------------------------------------------------

@pytest.mark.parametrize(("rgb", "term"), [
    ((230, 20, 20), "red"), ((250, 250, 250), "white"), ((20, 20, 22), "black"),
    ((128, 128, 128), "gray"), ((30, 60, 200), "blue"), ((30, 150, 40), "green"),
    ((250, 120, 10), "orange"), ((120, 60, 20), "brown"), ((240, 220, 40), "yellow"),
])
def test_a_patch_of_known_rgb_gets_its_basic_term(rgb, term):
    mask = np.zeros((H, W), bool)
    mask[30:70, 40:90] = True
    image = np.zeros((H, W, 3), np.uint8)
    image[mask] = rgb
    name, measured, share = measure_color(image, mask)
    assert name == term and share == 1.0
    assert measured == pytest.approx(tuple(c / 255 for c in rgb), abs=1e-6)
    assert term in TERMS


def test_a_darker_render_of_the_same_object_gets_a_darker_name():
    assert basic_term((0.95, 0.95, 0.93)) == "white"
    assert basic_term((0.95 * 0.6, 0.95 * 0.6, 0.93 * 0.6)) == "gray"
    assert basic_term((0.9, 0.76, 0.22)) == "yellow"
    assert basic_term((0.9 * 0.5, 0.76 * 0.5, 0.22 * 0.5)) == "brown"
    # Through the detector: the same cabinet, lit and in shadow.
    det = RealisticDetector(VIEW_ONLY)
    lit = det.detect(view("cabinet", rgb=(242, 242, 238)))[0]
    shade = det.detect(view("cabinet", rgb=(140, 140, 137)))[0]
    assert lit.color[0] == "white" and shade.color[0] == "gray"


def test_colour_is_robust_to_the_mask_edge_and_reaches_the_object_map():
    mask = np.zeros((H, W), bool)
    mask[30:70, 40:90] = True
    image = np.full((H, W, 3), 30, np.uint8)       # a dark wall behind
    image[31:69, 41:89] = (30, 60, 200)           # the edge pixel row is the wall's
    assert measure_color(image, mask)[0] == "blue"
    assert name_pixels(np.zeros((0, 3), np.uint8))[2] == 0.0
    # The object map takes the detector's measured colour over its own palette naming.
    depth = np.full((H, W), 2.0, np.float32)
    grey = np.full((H, W, 3), 128, np.uint8)
    objects = ObjectMap()
    objects.integrate([Detection(mask, "sofa", 0.8, 0, ("teal", (0.1, 0.5, 0.5), 0.9))],
                      depth, grey, CAM, 0.0, 0.0, 0.0, step=0)
    (inst,) = objects.objects.values()
    assert inst.color_name == "teal"


# -- determinism, configuration, the other profiles -------------------------------------

def _digest(detections: list[Detection]) -> str:
    h = hashlib.sha256()
    for d in detections:
        h.update(np.packbits(d.mask).tobytes())
        h.update(f"{d.label}|{d.score!r}|{d.gt_instance_id}|{d.color}".encode())
    return h.hexdigest()


def test_realistic_is_deterministic_by_seed():
    frames = [view(cat, inst=i + 1, bearing_rad=0.4 * i, step=i, distance_m=1 + i % 4)
              for i, cat in enumerate(["armchair", "cabinet", "picture", "dryer"] * 10)]

    def run(seed: int, episode: int) -> str:
        det = make_detector("realistic", seed, episode)
        return _digest([d for f in frames for d in det.detect(f)])

    assert run(0, 7) == run(0, 7)
    assert run(0, 7) != run(1, 7)


def _synthetic_frames():
    """The fixed frame sequence the perfect / noisy digests below were recorded on."""
    rng = np.random.default_rng(7)
    cats = ["sofa", "armchair", "chair", "cabinet", "picture", "plant", "towel_rack", "dryer"]
    for step in range(60):
        ids = np.zeros((120, 160), np.int32)
        depth = np.full((120, 160), 3.0, np.float32)
        names = {}
        for k in range(1, 7):
            r0, c0 = int(rng.integers(0, 90)), int(rng.integers(0, 130))
            h, w = int(rng.integers(5, 30)), int(rng.integers(5, 30))
            ids[r0:r0 + h, c0:c0 + w] = k
            depth[r0:r0 + h, c0:c0 + w] = float(rng.uniform(0.5, 6))
            names[k] = cats[(k + step) % len(cats)]
        rgb = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
        yield DetectorInput(rgb, depth, ids, names, step)


def test_perfect_and_noisy_are_unchanged_bit_for_bit():
    # Digests recorded with the detector of 7004f5b (before the realistic profile).
    expected = {"perfect": "fb795d0917d48182", "noisy": "a11fc97ea38e5b22"}
    for name, digest in expected.items():
        h = hashlib.sha256()
        det = SimulatedDetector(name, seed=11)
        for f in _synthetic_frames():
            for d in det.detect(f):
                assert d.color is None
                h.update(np.packbits(d.mask).tobytes())
                h.update(f"{d.label}|{d.score!r}|{d.gt_instance_id}".encode())
        assert h.hexdigest()[:16] == digest
        assert type(make_detector(name, 0, 11)) is SimulatedDetector


def test_realistic_is_selectable_in_settings_service_config_and_cli():
    assert DETECTOR_NAMES == ("perfect", "noisy", "realistic")
    assert MapperConfig(detector="realistic").detector == "realistic"
    with pytest.raises(ValueError, match="realistic"):
        MapperConfig(detector="psychic")
    core = MapperCore(MapperSettings(detector="realistic", detector_seed=3))
    core.reset(CAM, "ep_1")
    assert isinstance(core.detector, RealisticDetector) and core.detector.seed == 3
    f = view("sofa", distance_m=2.0)
    out = core.integrate(rgb=f.rgb, depth_m=f.depth_m, instance_id=f.instance_id,
                         instance_categories=f.instance_categories, x_m=f.x_m, y_m=f.y_m,
                         yaw_rad=f.yaw_rad, step=0)
    assert out.upserted_ids
    from hsgnav.cli import build_parser
    args = build_parser().parse_args(
        ["eval", "--episodes", "e.json", "--scenes", "s", "--detector", "realistic"])
    assert args.detector == "realistic"


def test_the_mapper_never_imports_the_house_generator():
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "services" / "mapper"
    for path in root.rglob("*.py"):
        assert "hsgnav.scene" not in path.read_text(encoding="utf-8"), path
