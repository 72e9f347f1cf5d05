"""The episode picture: the house with the trajectory, and the map as built."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from hsgnav.episode_view import END_BGR, START_BGR, render_episode
from hsgnav.map_view import MapSnapshot
from hsgnav.metrics import episode_metrics
from hsgnav.scene import load_scene
from tests.conftest import DATA
from tests.golden.samples import SAMPLES

SCENE = load_scene(DATA / "two_rooms.scene.json")
METRICS = episode_metrics(episode_uid="e0.1", episode_id="e0", scene_id="two_rooms",
                          object_category="bed", stop_called=True, d0_m=4.5, dtg_m=0.0,
                          path_length_m=4.75, steps=21, collisions=0,
                          trajectory_xy_m=[(1.5, 1.5), (4.0, 2.0), (6.5, 2.0)])


def _has_colour(image: np.ndarray, bgr) -> bool:
    return bool((np.abs(image.astype(int) - bgr).sum(axis=2) < 30).any())


def test_without_a_map_the_picture_is_one_panel_with_start_and_end():
    image = render_episode(SCENE, METRICS, ["o2"])
    assert image.ndim == 3 and image.shape[2] == 3
    assert _has_colour(image, START_BGR) and _has_colour(image, END_BGR)


def test_with_a_map_the_picture_adds_the_map_panel():
    update = SAMPLES["map_update"]
    snapshot = MapSnapshot(update.episode_uid)
    snapshot.apply(update)
    single = render_episode(SCENE, METRICS, ["o2"])
    double = render_episode(SCENE, METRICS, ["o2"], snapshot)
    assert double.shape[0] == single.shape[0]
    assert double.shape[1] > 2 * single.shape[1]
    assert len(snapshot.objects) == 1 and snapshot.objects[3].label == "chair"


def test_snapshot_folds_upserts_and_removals_and_rejects_other_episodes():
    update = SAMPLES["map_update"]
    snapshot = MapSnapshot(update.episode_uid)
    snapshot.apply(update)
    removal = msgspec.structs.replace(update, objects=[], removed_object_ids=[3])
    snapshot.apply(removal)
    assert snapshot.objects == {}
    other = msgspec.structs.replace(update, episode_uid="other.9")
    with pytest.raises(ValueError, match="episode_uid"):
        snapshot.apply(other)
