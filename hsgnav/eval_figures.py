"""The evaluation report's figures (``table1.png``, ``breakdown.png``, ``failures.png``,
``curve.png``; :mod:`hsgnav.eval_report` writes the tables beside them). matplotlib is
imported here only, and only when a figure is drawn.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hsgnav import breakdown as bd
from hsgnav.metrics import CATEGORIES, LONG_EPISODE_D0_M, SUBSETS, failure_counts

if TYPE_CHECKING:
    from hsgnav.eval_runs import Run


def sort_key(value: Any) -> tuple:
    """A setting's value in order: numbers (and numeric strings) by value before the rest,
    booleans and words by name (the curve's horizons and levels)."""
    if isinstance(value, bool):
        return (1, str(value))
    if isinstance(value, int | float):
        return (0, float(value))
    try:
        return (0, float(value))
    except (TypeError, ValueError):
        return (1, str(value))


def new_figure(width_in: float, height_in: float):
    """A matplotlib figure on the Agg canvas (no display, no pyplot state): what every
    figure of the reports, and the benchmarks' own, is drawn on."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _bar_value(stat: Mapping[str, Any], scale: float) -> tuple[float, float, float]:
    """Height and the lower/upper error lengths (NaN/0 where missing), the interval
    clipped to [0, scale] (SR and SPL are shares)."""
    if stat["mean"] is None:
        return float("nan"), 0.0, 0.0
    mean = stat["mean"] * scale
    if stat["ci95"] is None or not np.isfinite(mean):
        return mean, 0.0, 0.0
    lo, hi = (min(max(v * scale, 0.0), scale) for v in stat["ci95"])
    return mean, max(0.0, mean - lo), max(0.0, hi - mean)


def plot_table1(path: Path, runs: Sequence[Run], summaries: Sequence[dict]) -> None:
    """Grouped bars: SR % and SPL per run, all episodes and d0 > 10 m, 95 % CI bars."""
    fig = new_figure(max(6.0, 1.2 * len(runs) + 3), 4.0)
    axes = fig.subplots(1, 2)
    x = np.arange(len(runs))
    width = 0.38
    for ax, (metric, scale, label) in zip(axes, (("SR", 100.0, "SR %"), ("SPL", 1.0, "SPL")),
                                          strict=True):
        for j, (subset, key) in enumerate(SUBSETS):
            vals = [_bar_value(s[key][metric], scale) for s in summaries]
            heights = [v[0] for v in vals]
            err = np.array([[v[1] for v in vals], [v[2] for v in vals]])
            bars = ax.bar(x + (j - 0.5) * width, heights, width, yerr=err, capsize=3,
                          label=subset)
            # each bar's value above it: an SR of 0 is a visible "0", not a missing bar
            ax.bar_label(bars, labels=["" if not np.isfinite(h) else
                                       (f"{h:.0f}" if metric == "SR" else f"{h:.2f}")
                                       for h in heights], fontsize=7, padding=2)
        ax.set_xticks(x, [r.name for r in runs], rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(label)
        ax.set_ylim(0, 100 * 1.1 if metric == "SR" else 1.1)   # room for the labels
        ax.set_title(label)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def plot_breakdown(path: Path, runs: Sequence[Run], cells: Sequence[dict]) -> None:
    """SR % and SPL against the d0 bin, one line with markers per run (95 % CI bars; the
    runs side by side within a bin)."""
    fig = new_figure(10.0, 4.0)
    axes = fig.subplots(1, 2)
    labels = bd.d0_bin_labels()
    x = np.arange(len(labels), dtype=float)
    shift = 0.3 / max(1, len(runs))
    for ax, (metric, scale, label) in zip(axes, (("SR", 100.0, "SR %"), ("SPL", 1.0, "SPL")),
                                          strict=True):
        for k, (r, c) in enumerate(zip(runs, cells, strict=True)):
            vals = [_bar_value(c["d0_m"][b][metric], scale) for b in labels]
            ax.errorbar(x + (k - (len(runs) - 1) / 2) * shift, [v[0] for v in vals],
                        yerr=np.array([[v[1] for v in vals], [v[2] for v in vals]]),
                        marker="o", capsize=3, label=r.name)
        ax.set_xticks(x, labels)
        ax.set_ylim(-0.03 * scale, 1.05 * scale)
        ax.set_xlabel("d0 m (geodesic start distance)")
        ax.set_ylabel(label)
        ax.set_title(f"{label} against d0")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def plot_failures(path: Path, runs: Sequence[Run]) -> None:
    """Stacked bars of the failure categories (episode counts) per run."""
    fig = new_figure(max(6.0, 0.9 * len(runs) + 4), 4.0)
    ax = fig.subplots()
    x = np.arange(len(runs))
    counts = [failure_counts(r.metrics) for r in runs]
    bottom = np.zeros(len(runs))
    for cat in CATEGORIES:
        h = np.array([c[cat] for c in counts], dtype=float)
        if cat == "unknown" and not h.any():
            continue
        ax.bar(x, h, 0.6, bottom=bottom, label=cat)
        bottom += h
    errors = np.array([r.errors for r in runs], dtype=float)
    if errors.any():
        ax.bar(x, errors, 0.6, bottom=bottom, label="error", color="black")
    ax.set_xticks(x, [r.name for r in runs], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("episodes")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    fig.savefig(path)


def plot_curve(path: Path, points: Sequence[dict[str, Any]],
               baselines: Sequence[dict[str, Any]] = ()) -> None:
    """SR % and SPL against the horizon H, one line per level count L (95 % CI bars), and
    a dashed line per baseline run."""
    fig = new_figure(9.0, 4.0)
    axes = fig.subplots(1, 2)
    levels: dict[str, list[dict[str, Any]]] = {}
    for p in points:
        levels.setdefault(str(p["L"]), []).append(p)
    hs = sorted({p["H"] for p in points}, key=sort_key)
    pos = {h: i for i, h in enumerate(hs)}
    numeric = all(sort_key(h)[0] == 0 for h in hs)
    for ax, (metric, scale, label) in zip(axes, (("SR", 100.0, "SR %"), ("SPL", 1.0, "SPL")),
                                          strict=True):
        for lvl, pts in levels.items():
            xs = [float(p["H"]) if numeric else pos[p["H"]] for p in pts]
            vals = [_bar_value(p[metric], scale) for p in pts]
            ax.errorbar(xs, [v[0] for v in vals],
                        yerr=np.array([[v[1] for v in vals], [v[2] for v in vals]]),
                        marker="o", capsize=3, label=f"L = {lvl}")
        for b, style in zip(baselines, itertools.cycle(("--", ":", "-."))):
            if b[metric]["mean"] is not None:
                ax.axhline(b[metric]["mean"] * scale, color="0.4", linestyle=style,
                           linewidth=1.0, label=b["run"])
        ax.set_xticks([float(h) for h in hs] if numeric else range(len(hs)),
                      [str(h) for h in hs])
        ax.set_ylim(-0.03 * scale, 1.05 * scale)
        ax.set_xlabel("horizon H")
        ax.set_ylabel(label)
        ax.set_title(f"{label}, d0 > {LONG_EPISODE_D0_M:g} m")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
