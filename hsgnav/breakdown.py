"""Episode results by start distance and by house family.

One rule for the report (:mod:`hsgnav.eval_report`), the per-run summary
(:func:`hsgnav.report.write_results`) and ``benchmarks/eval_stats.py``:

* an episode's *d0 bin* is the interval of :data:`D0_BIN_EDGES_M` that holds its
  ``metrics.d0_m`` (the geodesic start distance the sim measured), left-closed, the last
  one open: [0, 5), [5, 10), [10, 15), [15, ∞) m;
* its *family* is ``episode["info"]["family"]`` of its ``episodes.jsonl`` line (the house
  family the generator drew, :attr:`hsgnav.scene.model.Scene.family`), or
  :data:`~hsgnav.scene.model.CUSTOM_FAMILY` for a line written before episodes recorded it;
* each cell holds the summary's block (:func:`hsgnav.metrics.summary_block`: n, SR, SPL,
  SoftSPL, DTG and the share of wrong stops, each with its 95 % interval).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeVar

from hsgnav.metrics import summary_block
from hsgnav.scene.model import CUSTOM_FAMILY

D0_BIN_EDGES_M = (0.0, 5.0, 10.0, 15.0)   # lower edges; the last bin has no upper one
GROUPINGS = ("d0_m", "family")            # the keys of a breakdown

M = TypeVar("M")   # anything with EpisodeMetrics' attributes


def _edge_text(edge_m: float) -> str:
    return "∞" if math.isinf(edge_m) else f"{edge_m:g}"


def d0_bin_labels(edges_m: Sequence[float] = D0_BIN_EDGES_M) -> tuple[str, ...]:
    """``"[0, 5)"``, ..., ``"[15, ∞)"``: one per bin, in order."""
    uppers = [*edges_m[1:], math.inf]
    return tuple(f"[{_edge_text(lo)}, {_edge_text(hi)})"
                 for lo, hi in zip(edges_m, uppers, strict=True))


def d0_bin(d0_m: float, edges_m: Sequence[float] = D0_BIN_EDGES_M) -> str:
    """The label of the bin that holds ``d0_m`` (below the first edge: the first bin)."""
    index = max(0, sum(d0_m >= edge for edge in edges_m) - 1)
    return d0_bin_labels(edges_m)[index]


def episode_family(episode: Mapping[str, Any] | None) -> str:
    """The family an ``episodes.jsonl`` line's episode records in ``info``;
    :data:`CUSTOM_FAMILY` for one that records none (an older line)."""
    info = (episode or {}).get("info")
    family = info.get("family") if isinstance(info, Mapping) else None
    return family if isinstance(family, str) and family else CUSTOM_FAMILY


def group(metrics: Iterable[M], family_of: Mapping[str, str]) -> dict[str, dict[str, list[M]]]:
    """``{"d0_m": {bin: [...]}, "family": {family: [...]}}``: every d0 bin in order (empty
    ones too, so that tables of several runs line up), the families sorted by name.
    ``family_of``: episode id -> family (:func:`episode_family`); an id it lacks is
    :data:`CUSTOM_FAMILY`."""
    by_d0: dict[str, list[M]] = {label: [] for label in d0_bin_labels()}
    by_family: dict[str, list[M]] = {}
    for m in metrics:
        by_d0[d0_bin(m.d0_m)].append(m)
        by_family.setdefault(family_of.get(m.episode_id, CUSTOM_FAMILY), []).append(m)
    return {"d0_m": by_d0, "family": dict(sorted(by_family.items()))}


def breakdown(metrics: Iterable[M], family_of: Mapping[str, str]
              ) -> dict[str, dict[str, dict[str, Any]]]:
    """:func:`group`, each cell summarised (:func:`hsgnav.metrics.summary_block`)."""
    return {by: {label: summary_block(items) for label, items in cells.items()}
            for by, cells in group(metrics, family_of).items()}
