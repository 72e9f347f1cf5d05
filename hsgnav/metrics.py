"""ObjectNav episode metrics with habitat-lab's definitions (``tasks/nav/nav.py``).

* Success: the agent called ``stop`` and its geodesic distance to the nearest view point
  of a goal, d_T, is below the threshold (0.1 m in habitat ObjectNav; 0.2 m reported too,
  as ApexNav and SG-Nav do).
* SPL (Anderson et al. 2018): S · d0 / max(d0, p), with d0 the geodesic distance from the
  start to the nearest view point and p the length of the path the agent walked.
* SoftSPL: max(0, 1 − d_T / d0) · d0 / max(d0, p), success replaced by progress.
* DTG: d_T, the final geodesic distance to the goal.
Degenerate episodes (d0 = 0, which a valid episode never has) are defined by continuity
of the ratio: d0 / max(d0, p) = 1 when both are 0, and progress is 1 exactly when d_T = 0.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hsgnav.contracts.messages import EpisodeMetrics

SUCCESS_THRESHOLD_M = 0.1
LONG_EPISODE_D0_M = 10.0
# the two subsets of summarize(): (the tables' label, its key)
SUBSETS = (("all", "overall"), (f"d0 > {LONG_EPISODE_D0_M:g} m", "long_d0_gt_10m"))
_Z95 = 1.959963984540054
UNBOUNDED = (-math.inf, math.inf)
UNIT_RANGE = (0.0, 1.0)            # SPL, SoftSPL and the shares
NON_NEGATIVE = (0.0, math.inf)     # distances and counts


def success(stop_called: bool, d_final: float, threshold_m: float = SUCCESS_THRESHOLD_M) -> bool:
    """S = stop called and d_T < threshold."""
    return bool(stop_called) and d_final < threshold_m


def _path_ratio(d0: float, path_length: float) -> float:
    """d0 / max(d0, p), 1 when both are 0."""
    denom = max(d0, path_length)
    return 1.0 if denom <= 0 else d0 / denom


def spl(success: bool, d0: float, path_length: float) -> float:
    """SPL = S · d0 / max(d0, p)."""
    return float(success) * _path_ratio(d0, path_length)


def soft_spl(d0: float, d_final: float, path_length: float) -> float:
    """SoftSPL = max(0, 1 − d_T / d0) · d0 / max(d0, p)."""
    if d0 <= 0:
        progress = 1.0 if d_final <= 0 else 0.0
    else:
        progress = max(0.0, 1.0 - d_final / d0)
    return progress * _path_ratio(d0, path_length)


def episode_metrics(*, episode_uid: str, episode_id: str, scene_id: str,
                    object_category: str, stop_called: bool, d0_m: float, dtg_m: float,
                    path_length_m: float, steps: int, collisions: int,
                    success_distance_m: float = SUCCESS_THRESHOLD_M,
                    trajectory_xy_m: list[tuple[float, float]] | None = None,
                    target_seen_step: int = -1, min_dtg_m: float = -1.0,
                    stalled_steps: int = 0, end_reason: str = "",
                    max_steps: int = 0, idle_steps: int = 0,
                    other_instance_dtg_m: float = -1.0) -> EpisodeMetrics:
    """The wire message of one finished episode, from the raw quantities it produced.

    The five from ``target_seen_step`` on (see EpisodeMetrics) feed
    :func:`failure_category`; their defaults mean "not recorded". ``idle_steps``: real time's
    ticks without an action. ``other_instance_dtg_m`` (TextNav; -1: no other instance):
    the wrong-instance stop is S's rule applied to it, the agent not having succeeded."""
    s1 = success(stop_called, dtg_m, success_distance_m)
    wrong_instance = (not s1 and other_instance_dtg_m >= 0
                      and success(stop_called, other_instance_dtg_m, success_distance_m))
    s2 = success(stop_called, dtg_m, 0.2)
    return EpisodeMetrics(
        episode_uid=episode_uid, episode_id=episode_id, scene_id=scene_id,
        object_category=object_category, success=s1, success_0_2m=s2,
        spl=spl(s1, d0_m, path_length_m), spl_0_2m=spl(s2, d0_m, path_length_m),
        soft_spl=soft_spl(d0_m, dtg_m, path_length_m), dtg_m=dtg_m, d0_m=d0_m,
        path_length_m=path_length_m, steps=steps, collisions=collisions,
        stop_called=bool(stop_called), trajectory_xy_m=list(trajectory_xy_m or []),
        target_seen_step=int(target_seen_step), min_dtg_m=float(min_dtg_m),
        stalled_steps=int(stalled_steps), end_reason=end_reason, max_steps=int(max_steps),
        idle_steps=int(idle_steps), other_instance_dtg_m=float(other_instance_dtg_m),
        wrong_instance=bool(wrong_instance))


def mean_ci95(values, bounds: tuple[float, float] = UNBOUNDED) -> dict[str, Any]:
    """Mean and a normal-approximation 95 % interval, mean ± 1.96·s/√n (s with n − 1),
    clipped to ``bounds``, the range the values can take (an SPL's [0, 1]): for few
    values, or a mean near an end of the range, the symmetric interval reaches past it
    (SPL 0.3 [-0.29, 0.89] from three episodes), where no mean of such values can lie.
    ``ci95`` is None below two values, ``mean`` None for none."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return {"mean": None, "ci95": None}
    mean = float(x.mean())
    if x.size < 2 or not np.all(np.isfinite(x)):
        return {"mean": mean, "ci95": None}
    half = _Z95 * float(x.std(ddof=1)) / math.sqrt(x.size)
    lo, hi = bounds
    return {"mean": mean, "ci95": [max(lo, mean - half), min(hi, mean + half)]}


def wilson_ci95(successes) -> dict[str, Any]:
    """A success rate and its 95 % Wilson score interval (Wilson 1927), which stays inside
    [0, 1] and keeps its coverage near 0 and 1 and for small n, where the normal
    approximation of :func:`mean_ci95` does neither; ``ci95`` None for no episodes."""
    x = np.asarray(list(successes), dtype=float)
    n = x.size
    if n == 0:
        return {"mean": None, "ci95": None}
    p = float(x.mean())
    z2 = _Z95 ** 2
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = _Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # the interval holds p (at p = 0 its lower end is 0 but for rounding: 5.6e-17)
    return {"mean": p, "ci95": [max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))]}


def summary_block(items: list[EpisodeMetrics]) -> dict[str, Any]:
    """``count`` and ``{"mean", "ci95"}`` of each metric over ``items``: Wilson intervals
    for the shares (SR, SR_0_2m, wrong_stop: the share of episodes that are wrong stops,
    :func:`is_wrong_stop`), the normal approximation clipped to each metric's range for
    the others."""
    return {
        "count": len(items),
        "SR": wilson_ci95(float(m.success) for m in items),
        "SR_0_2m": wilson_ci95(float(m.success_0_2m) for m in items),
        "SPL": mean_ci95((m.spl for m in items), UNIT_RANGE),
        "SPL_0_2m": mean_ci95((m.spl_0_2m for m in items), UNIT_RANGE),
        "SoftSPL": mean_ci95((m.soft_spl for m in items), UNIT_RANGE),
        "DTG_m": mean_ci95((m.dtg_m for m in items), NON_NEGATIVE),
        "steps": mean_ci95((m.steps for m in items), NON_NEGATIVE),
        "collisions": mean_ci95((m.collisions for m in items), NON_NEGATIVE),
        "wrong_stop": wilson_ci95(float(is_wrong_stop(m)) for m in items),
        # TextNav: the share of episodes that stopped at another instance of the category
        # (always 0 for ObjectNav, whose goals are every instance)
        "wrong_instance": wilson_ci95(float(getattr(m, "wrong_instance", False))
                                      for m in items),
    }


def summarize(metrics: list[EpisodeMetrics]) -> dict[str, Any]:
    """Means with 95 % intervals, over all episodes and over long ones (d0 > 10 m).

    Any objects with EpisodeMetrics' attributes will do (the wire message of
    ``hsgnav.contracts`` too). A non-finite DTG makes its mean inf and its ci95 None.

    ``{"count": n, "overall": {...}, "long_d0_gt_10m": {...}}``, each block holding
    ``count`` and ``{"mean", "ci95"}`` for SR, SR_0_2m, SPL, SPL_0_2m, SoftSPL, DTG_m,
    steps, collisions, wrong_stop and wrong_instance (:func:`summary_block`).
    """
    long_items = [m for m in metrics if m.d0_m > LONG_EPISODE_D0_M]
    return {"count": len(metrics), "overall": summary_block(list(metrics)),
            "long_d0_gt_10m": summary_block(long_items)}


# --- failure categories ----------------------------------------------------------------

STUCK_STEPS = 100
CATEGORIES = ("success", "wrong_stop", "stuck", "seen_not_reached", "never_seen", "unknown")


def is_wrong_stop(m: EpisodeMetrics) -> bool:
    """The agent called stop (``stop_called``, or ``end_reason`` "stop") and did not
    succeed: it took something else for the goal, or stopped short of it."""
    return not m.success and (bool(m.stop_called) or m.end_reason == "stop")


def failure_category(m: EpisodeMetrics) -> str:
    """One exclusive category per episode, the first that holds of:

    * ``success``;
    * ``wrong_stop``: stop called, not a success (:func:`is_wrong_stop`);
    * ``unknown``: a message from before the failure fields (``end_reason`` "");
    * ``stuck``: not stopped, and the last ``STUCK_STEPS`` steps or more stayed within the
      sim's progress radius (1 m) of one point;
    * ``seen_not_reached``: a goal object was in view (``target_seen_step`` >= 0);
    * ``never_seen``: otherwise.
    """
    if m.success:
        return "success"
    if is_wrong_stop(m):
        return "wrong_stop"
    if not m.end_reason:
        return "unknown"
    if m.stalled_steps >= STUCK_STEPS:
        return "stuck"
    if m.target_seen_step >= 0:
        return "seen_not_reached"
    return "never_seen"


def budget_exhausted(m: EpisodeMetrics) -> bool:
    """The episode ran out of steps (overlaps the categories: stuck ones usually do)."""
    return m.end_reason == "max_steps"


def failure_counts(metrics) -> dict[str, int]:
    """Episodes per category (every one of :data:`CATEGORIES`) plus ``budget_exhausted``."""
    counts = dict.fromkeys(CATEGORIES, 0)
    counts["budget_exhausted"] = 0
    for m in metrics:
        counts[failure_category(m)] += 1
        counts["budget_exhausted"] += int(budget_exhausted(m))
    return counts


PATH_CELL_M = 1.0   # the grid of path_coverage: about a step's reach around the agent


def path_coverage(trajectory_xy_m, cell_m: float = PATH_CELL_M) -> dict[str, float]:
    """How much of a walk went over ground it had walked before: the trajectory as a
    sequence of ``cell_m`` grid cells (consecutive repeats merged, so turning in place
    counts once), ``cells`` the distinct ones and ``rewalked`` the share of entries into a
    cell already entered. A search that oscillates between two ends of a corridor re-walks
    most of its path and covers few cells."""
    seen: set[tuple[int, int]] = set()
    previous = None
    entries = again = 0
    for x, y in trajectory_xy_m:
        cell = (math.floor(x / cell_m), math.floor(y / cell_m))
        if cell == previous:
            continue
        entries += 1
        again += cell in seen
        seen.add(cell)
        previous = cell
    return {"cells": len(seen), "rewalked": again / entries if entries else 0.0}
