"""Paired differences between two runs on their common episodes: the mean of per-episode
differences in SR (percentage points) and SPL, with a 95 % percentile bootstrap interval,
over all episodes, the long ones, and per d0 bin and house family.

The episodes are resampled in sorted id order, so one pair gives one interval whatever
the order of each run's file (``benchmarks/eval_stats.py`` resamples the same way).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hsgnav import breakdown as bd
from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.eval_runs import Run
from hsgnav.metrics import LONG_EPISODE_D0_M, SUBSETS

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0


def paired_bootstrap(diffs: Sequence[float], resamples: int = BOOTSTRAP_RESAMPLES,
                     seed: int = BOOTSTRAP_SEED) -> dict[str, Any]:
    """Mean of per-episode differences and its 95 % percentile interval over
    ``resamples`` resamples of the episodes (``numpy.random.default_rng(seed)``);
    ``ci95`` None below two episodes."""
    d = np.asarray(list(diffs), dtype=float)
    if d.size == 0:
        return {"mean": None, "ci95": None, "n": 0}
    mean = float(d.mean())
    if d.size < 2:
        return {"mean": mean, "ci95": None, "n": 1}
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, d.size, size=(resamples, d.size))
    boot = d[idx].mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"mean": mean, "ci95": [float(lo), float(hi)], "n": int(d.size)}


def interval_text(stat: Mapping[str, Any], scale: float, digits: int) -> str:
    """A :func:`paired_bootstrap` result as text: its mean and 95 % interval, scaled, signed,
    ``digits`` decimals ("+2.5 [-1.3, +6.4]"); the mean alone where there is no interval
    (fewer than two episodes)."""
    mean = f"{scale * stat['mean']:+.{digits}f}"
    if not stat["ci95"]:
        return mean
    lo, hi = stat["ci95"]
    return f"{mean} [{scale * lo:+.{digits}f}, {scale * hi:+.{digits}f}]"


def _paired(ma: Mapping[str, EpisodeMetrics], mb: Mapping[str, EpisodeMetrics],
            ids: Sequence[str]) -> dict[str, Any]:
    """n, and the bootstrap of the differences in SR (percentage points) and SPL over
    ``ids``: each a mean of per-episode differences in [-100, 100] pp and [-1, 1], so
    the percentile interval stays in those ranges."""
    return {"n": len(ids),
            "SR_pp": paired_bootstrap([100.0 * (float(ma[e].success) - float(mb[e].success))
                                       for e in ids]),
            "SPL": paired_bootstrap([ma[e].spl - mb[e].spl for e in ids])}


def paired_differences(a: Run, b: Run) -> dict[str, dict[str, Any]]:
    """``a`` minus ``b`` on their common episodes: SR in percentage points and SPL, over
    all common episodes and the long ones (d0 of ``a``). The episodes are resampled in
    sorted id order, as ``benchmarks/eval_stats.py`` does, so both give one interval for
    one pair whatever the order of each run's file."""
    ma, mb = a.by_episode(), b.by_episode()
    common = sorted(e for e in ma if e in mb)
    out = {}
    for _, key in SUBSETS:
        ids = common if key == "overall" else [
            e for e in common if ma[e].d0_m > LONG_EPISODE_D0_M]
        out[key] = _paired(ma, mb, ids)
    return out


def paired_by_group(a: Run, b: Run) -> dict[str, dict[str, dict[str, Any]]]:
    """:func:`paired_differences` in each d0 bin and house family
    (:func:`hsgnav.breakdown.group`, by ``a``'s d0 and family), in sorted id order."""
    ma, mb = a.by_episode(), b.by_episode()
    common = [ma[e] for e in sorted(ma) if e in mb]
    return {by: {label: _paired(ma, mb, [m.episode_id for m in items])
                 for label, items in cells.items()}
            for by, cells in bd.group(common, a.families()).items()}


def verdict(diff: Mapping[str, Any]) -> str:
    ahead, behind = [], []
    for label, key in (("SR", "SR_pp"), ("SPL", "SPL")):
        ci = diff[key]["ci95"]
        if ci is None:
            continue
        if ci[0] > 0:
            ahead.append(label)
        elif ci[1] < 0:
            behind.append(label)
    if diff["n"] < 2:
        return "-"
    parts = []
    if ahead:
        parts.append("hsg ahead on " + "+".join(ahead))
    if behind:
        parts.append("baseline ahead on " + "+".join(behind))
    return "; ".join(parts) or "no clear difference"
