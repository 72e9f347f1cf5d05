"""ObjectNav metrics on hand-computed cases (habitat-lab definitions)."""

from __future__ import annotations

import math

import pytest

from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.metrics import episode_metrics, mean_ci95, soft_spl, spl, success, summarize


def test_success_needs_stop_and_a_final_distance_below_the_threshold():
    assert success(True, 0.099, 0.1)
    assert not success(True, 0.1, 0.1)
    assert not success(False, 0.0, 0.1)
    assert success(True, 0.15, 0.2) and not success(True, 0.15)


def test_spl_is_success_times_shortest_over_the_longer_path():
    assert spl(True, 5.0, 10.0) == pytest.approx(0.5)
    assert spl(True, 5.0, 5.0) == pytest.approx(1.0)
    assert spl(True, 5.0, 4.0) == pytest.approx(1.0)  # max(d0, p) caps it at 1
    assert spl(False, 5.0, 5.0) == 0.0


def test_soft_spl_replaces_success_with_progress():
    assert soft_spl(10.0, 2.0, 20.0) == pytest.approx(0.8 * 0.5)
    assert soft_spl(10.0, 0.0, 10.0) == pytest.approx(1.0)
    assert soft_spl(10.0, 15.0, 10.0) == 0.0  # ended farther than it started
    assert soft_spl(4.0, 1.0, 2.0) == pytest.approx(0.75)
    assert soft_spl(4.0, math.inf, 2.0) == 0.0


def test_zero_start_distance_is_defined_by_continuity():
    assert spl(True, 0.0, 0.0) == 1.0
    assert spl(True, 0.0, 3.0) == 0.0
    assert soft_spl(0.0, 0.0, 0.0) == 1.0
    assert soft_spl(0.0, 0.5, 0.0) == 0.0


def test_episode_metrics_compute_both_thresholds():
    m = episode_metrics(episode_uid="e0.1", episode_id="e0", scene_id="s0",
                        object_category="bed", stop_called=True, d0_m=8.0, dtg_m=0.15,
                        path_length_m=16.0, steps=70, collisions=3)
    assert not m.success and m.success_0_2m
    assert m.spl == 0.0 and m.spl_0_2m == pytest.approx(0.5)
    assert m.soft_spl == pytest.approx((1 - 0.15 / 8.0) * 0.5)
    assert m.episode_id == "e0" and m.steps == 70 and m.stop_called is True
    assert m.d0_m == 8.0 and m.dtg_m == 0.15 and m.collisions == 3


def test_mean_ci95_is_the_normal_approximation():
    stats = mean_ci95([0.0, 1.0, 1.0, 1.0])
    half = 1.959963984540054 * 0.5 / 2  # s = 0.5 with n − 1, √n = 2
    assert stats["mean"] == pytest.approx(0.75)
    assert stats["ci95"] == pytest.approx([0.75 - half, 0.75 + half])
    assert mean_ci95([]) == {"mean": None, "ci95": None}
    assert mean_ci95([2.0]) == {"mean": 2.0, "ci95": None}


def _episode(i: int, d0: float, dtg: float, stop: bool, path: float) -> EpisodeMetrics:
    return episode_metrics(episode_uid=f"e{i}.1", episode_id=f"e{i}", scene_id="s",
                           object_category="chair", stop_called=stop, d0_m=d0, dtg_m=dtg,
                           path_length_m=path, steps=10 * i, collisions=i)


def test_summarize_reports_overall_and_long_episodes():
    items = [_episode(0, 12.0, 0.05, True, 24.0), _episode(1, 4.0, 0.05, True, 4.0),
             _episode(2, 15.0, 3.0, False, 30.0), _episode(3, 6.0, 0.15, True, 6.0)]
    s = summarize(items)
    assert s["count"] == 4
    overall, long_ = s["overall"], s["long_d0_gt_10m"]
    assert overall["count"] == 4 and long_["count"] == 2
    assert overall["SR"]["mean"] == pytest.approx(0.5)
    assert overall["SR_0_2m"]["mean"] == pytest.approx(0.75)
    assert overall["SPL"]["mean"] == pytest.approx((0.5 + 1.0) / 4)
    assert overall["SPL_0_2m"]["mean"] == pytest.approx((0.5 + 1.0 + 1.0) / 4)
    assert overall["DTG_m"]["mean"] == pytest.approx((0.05 + 0.05 + 3.0 + 0.15) / 4)
    assert long_["SR"]["mean"] == pytest.approx(0.5)
    assert long_["SoftSPL"]["mean"] == pytest.approx((0.5 * (1 - 0.05 / 12) + 0.5 * 0.8) / 2)
    lo, hi = overall["SPL"]["ci95"]
    assert lo < overall["SPL"]["mean"] < hi


def test_summarize_of_nothing_is_empty_but_well_formed():
    s = summarize([])
    assert s["count"] == 0 and s["overall"]["SR"]["mean"] is None
