"""ObjectNav metrics on hand-computed cases (habitat-lab definitions)."""

from __future__ import annotations

import math

import msgspec
import pytest

from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.metrics import (
    CATEGORIES,
    STUCK_STEPS,
    budget_exhausted,
    episode_metrics,
    failure_category,
    failure_counts,
    mean_ci95,
    soft_spl,
    spl,
    success,
    summarize,
)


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


def _ended(stop: bool, dtg: float = 3.0, seen: int = -1, stalled: int = 0,
           reason: str | None = None) -> EpisodeMetrics:
    return episode_metrics(episode_uid="e0.1", episode_id="e0", scene_id="s",
                           object_category="bed", stop_called=stop, d0_m=8.0, dtg_m=dtg,
                           path_length_m=9.0, steps=500, collisions=0, target_seen_step=seen,
                           min_dtg_m=min(8.0, dtg), stalled_steps=stalled,
                           end_reason=reason or ("stop" if stop else "max_steps"),
                           max_steps=500)


def test_failure_categories_are_exclusive_and_checked_in_order():
    assert failure_category(_ended(True, dtg=0.05, seen=4, stalled=200)) == "success"
    assert failure_category(_ended(True, dtg=2.0, seen=4, stalled=200)) == "wrong_stop"
    assert failure_category(_ended(False, seen=4, stalled=STUCK_STEPS)) == "stuck"
    assert failure_category(_ended(False, seen=4, stalled=STUCK_STEPS - 1)) == "seen_not_reached"
    assert failure_category(_ended(False, seen=0)) == "seen_not_reached"
    assert failure_category(_ended(False, stalled=12)) == "never_seen"
    assert budget_exhausted(_ended(False)) and not budget_exhausted(_ended(True))


def test_messages_without_the_failure_fields_are_categorised_as_far_as_they_allow():
    old = {"episode_uid": "e0.1", "episode_id": "e0", "scene_id": "s",
           "object_category": "bed", "success": False, "success_0_2m": False, "spl": 0.0,
           "spl_0_2m": 0.0, "soft_spl": 0.0, "dtg_m": 3.0, "d0_m": 8.0,
           "path_length_m": 9.0, "steps": 500, "collisions": 0, "stop_called": False}
    m = msgspec.convert(old, EpisodeMetrics)
    assert (m.target_seen_step, m.min_dtg_m, m.stalled_steps, m.end_reason, m.max_steps) \
        == (-1, -1.0, 0, "", 0)
    assert failure_category(m) == "unknown" and not budget_exhausted(m)
    stopped = msgspec.convert({**old, "stop_called": True}, EpisodeMetrics)
    assert failure_category(stopped) == "wrong_stop"
    won = msgspec.convert({**old, "stop_called": True, "success": True}, EpisodeMetrics)
    assert failure_category(won) == "success"


def test_failure_counts_cover_every_category_and_the_budget_flag():
    items = [_ended(True, dtg=0.05), _ended(True), _ended(False, stalled=150),
             _ended(False, seen=3), _ended(False, seen=3), _ended(False)]
    counts = failure_counts(items)
    assert counts == {"success": 1, "wrong_stop": 1, "stuck": 1, "seen_not_reached": 2,
                      "never_seen": 1, "unknown": 0, "budget_exhausted": 4}
    assert list(counts)[:len(CATEGORIES)] == list(CATEGORIES)
    assert sum(counts[c] for c in CATEGORIES) == len(items)


def test_success_rates_get_wilson_intervals_inside_0_1():
    from hsgnav.metrics import wilson_ci95

    stats = wilson_ci95([1.0] * 9 + [0.0])          # 9 of 10
    lo, hi = stats["ci95"]
    assert stats["mean"] == 0.9
    assert lo == pytest.approx(0.5958, abs=1e-3) and hi == pytest.approx(0.9821, abs=1e-3)
    assert wilson_ci95([1.0] * 5)["ci95"][1] == 1.0    # never above 1
    assert wilson_ci95([0.0] * 5)["ci95"][0] == 0.0
    assert wilson_ci95([]) == {"mean": None, "ci95": None}


def test_summary_intervals_stay_within_each_metrics_range():
    """Three episodes, one a success on the shortest path: SPL 1/3 ± 0.65 by the normal
    approximation, [-0.32, 0.99], where no mean SPL can lie below 0 (this gave SPL
    intervals below 0 in the reports); the interval is clipped to [0, 1], DTG's to >= 0."""
    from hsgnav.metrics import UNIT_RANGE

    items = [_episode(1, 5.0, 0.05, True, 5.0), _episode(2, 5.0, 3.0, False, 9.0),
             _episode(3, 5.0, 0.1, False, 9.0)]
    s = summarize(items)["overall"]
    half = 1.959963984540054 * (1 / 3) ** 0.5 / 3 ** 0.5
    assert s["SPL"]["mean"] == pytest.approx(1 / 3)
    assert s["SPL"]["ci95"] == pytest.approx([0.0, 1 / 3 + half])
    assert s["DTG_m"]["ci95"][0] == 0.0
    for key in ("SR", "SPL", "SPL_0_2m", "SoftSPL", "wrong_stop"):
        lo, hi = s[key]["ci95"]
        assert 0.0 <= lo <= s[key]["mean"] <= hi <= 1.0, key
    high = mean_ci95([1.0, 1.0, 0.1], UNIT_RANGE)["ci95"]
    assert high[1] == 1.0 and high[0] < 0.7
    assert mean_ci95([1.0, 1.0, 0.1])["ci95"][1] > 1.0      # unbounded unless told


def test_a_wrong_stop_is_a_stop_that_is_not_a_success():
    from hsgnav.metrics import is_wrong_stop

    stopped_short = _episode(1, 5.0, 3.0, True, 2.0)
    reached = _episode(2, 5.0, 0.05, True, 5.0)
    out_of_steps = msgspec.structs.replace(_episode(3, 5.0, 3.0, False, 9.0),
                                           end_reason="max_steps")
    stop_by_reason = msgspec.structs.replace(out_of_steps, end_reason="stop")
    assert is_wrong_stop(stopped_short) and failure_category(stopped_short) == "wrong_stop"
    assert not is_wrong_stop(reached) and not is_wrong_stop(out_of_steps)
    assert is_wrong_stop(stop_by_reason)        # end_reason "stop" without stop_called
    share = summarize([stopped_short, reached, out_of_steps, stop_by_reason])["overall"]
    assert share["wrong_stop"]["mean"] == 0.5


def test_path_coverage_counts_cells_walked_again_not_turns_in_place():
    from hsgnav.metrics import path_coverage

    assert path_coverage([]) == {"cells": 0, "rewalked": 0.0}
    # out along a corridor and back: 0.5 -> 3.5 m in x, then back to 0.5; turning in place
    # at the far end repeats a point (one entry)
    there = [(0.5 + 0.25 * i, 0.5) for i in range(13)]
    walk = there + [there[-1]] * 3 + there[::-1]
    cover = path_coverage(walk)
    # cells x = 0, 1, 2, 3 out (4 entries), then 2, 1, 0 again (3 entries, all seen)
    assert cover == {"cells": 4, "rewalked": 3 / 7}
    assert path_coverage(walk, cell_m=10.0) == {"cells": 1, "rewalked": 0.0}
