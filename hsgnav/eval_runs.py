"""Finished evaluation runs as data: what ran (agent, detector, settings, commits), the
metrics of its episodes, and which runs differ from which in their settings.

A run directory ``OUT/<name>/`` holds ``run.json`` (``{"name", "agent", "detector",
"settings", ...}``) and ``episodes.jsonl`` (``hsgnav.report.write_results``);
:func:`load_run` reads one into a :class:`Run`. The report (:mod:`hsgnav.eval_report`),
the figures and ``benchmarks/`` read runs through here.
"""

from __future__ import annotations

import collections
import functools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from hsgnav import breakdown as bd
from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.report import line_commit
from hsgnav.runtime.config import COMMON_KEYS

CURVE_KEYS = ("horizon", "levels")
# Counter names (``Node.count`` in the services) of events a quiet lockstep run never has.
IRREGULAR = re.compile(r"late|overflow|oversized|malformed|rejected|errors|replayed|"
                       r"repeated|corrupt")


def irregular_counters(counters: Mapping[str, Mapping[str, int]]) -> dict[str, int]:
    """``service: counter`` -> count of the :data:`IRREGULAR` ones above 0."""
    return {f"{service}: {key}": n for service, by_key in sorted(counters.items())
            for key, n in sorted(by_key.items()) if n > 0 and IRREGULAR.search(key)}


@dataclass(frozen=True)
class Run:
    """One run directory: what ran, and the metrics of its finished episodes.

    ``episode_ids``: every line of ``episodes.jsonl`` in order, errors included;
    ``error_list``: (episode id, error) of the episodes without metrics;
    ``episodes``: episode id -> the episode's dict as written (scene, target, ...).
    """

    name: str
    agent: str
    detector: str
    settings: Mapping[str, Any]
    metrics: Sequence[EpisodeMetrics]
    errors: int = 0
    episode_ids: Sequence[str] = ()
    error_list: Sequence[tuple[str, str]] = ()
    episodes: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    # service -> counter -> count, from run.json; None: not recorded (an older run)
    service_counters: Mapping[str, Mapping[str, int]] | None = None
    commit: str | None = None          # run.json's code commit; None: not recorded
    # commit -> episodes it ran, from the lines' ``commit`` (run.json's for a line without)
    episode_commits: Mapping[str, int] = field(default_factory=dict)
    # package -> version (hsgnav.provenance.environment); None: not recorded
    environment: Mapping[str, str] | None = None

    def irregular(self) -> dict[str, int]:
        """``service: counter`` -> count of the :data:`IRREGULAR` counters above 0."""
        return irregular_counters(self.service_counters or {})

    def families(self) -> dict[str, str]:
        """Episode id -> house family (:func:`hsgnav.breakdown.episode_family`)."""
        return {e: bd.episode_family(ep) for e, ep in self.episodes.items()}

    def by_episode(self) -> dict[str, EpisodeMetrics]:
        """Episode id -> metrics (the first line of an id counts)."""
        out: dict[str, EpisodeMetrics] = {}
        for m in self.metrics:
            out.setdefault(m.episode_id, m)
        return out


# --- loading -----------------------------------------------------------------------------

def load_run(run_dir: Path) -> Run:
    """``run_dir/run.json`` and ``run_dir/episodes.jsonl`` (absent: no episodes yet)."""
    meta = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    metrics: list[EpisodeMetrics] = []
    ids: list[str] = []
    error_list: list[tuple[str, str]] = []
    episodes: dict[str, Mapping[str, Any]] = {}
    commits: collections.Counter[str] = collections.Counter()
    path = run_dir / "episodes.jsonl"
    lines = path.read_bytes().splitlines() if path.is_file() else []
    unreadable = 0
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            row = json.loads(line.decode("utf-8"))
        except ValueError:   # a run killed mid-write, or bytes that are not UTF-8
            unreadable += 1
            error_list.append((f"line{i + 1}", "unreadable line"))
            continue
        ep = row.get("episode") or {}
        ep_id = str(ep.get("episode_id", f"line{i + 1}"))
        ids.append(ep_id)
        episodes.setdefault(ep_id, ep)
        commit = line_commit(row, meta.get("commit"))
        if commit:
            commits[str(commit)] += 1
        if row.get("metrics") is None:
            error_list.append((ep_id, str(row.get("error") or "no metrics")))
        else:
            metrics.append(msgspec.convert(row["metrics"], EpisodeMetrics))
    return Run(name=str(meta.get("name") or run_dir.name), agent=str(meta.get("agent", "?")),
               detector=str(meta.get("detector", "?")),
               settings=_bare_planner_keys(meta.get("settings") or {}),
               metrics=tuple(metrics),
               errors=len(error_list), episode_ids=tuple(ids), error_list=tuple(error_list),
               episodes=episodes, service_counters=meta.get("service_counters"),
               commit=meta.get("commit"), environment=meta.get("environment"),
               episode_commits=dict(sorted(commits.items())))


def load_runs(out_dir: Path) -> list[Run]:
    """Every ``out_dir/<name>/`` with a ``run.json``, in the order of the names."""
    out_dir = Path(out_dir)
    return [load_run(d) for d in sorted(out_dir.iterdir())
            if d.is_dir() and (d / "run.json").is_file()]


def restrict(run: Run, episode_ids: set[str]) -> Run:
    """``run`` with only the episodes in ``episode_ids`` (errors included), e.g. a baseline
    of the main evaluation cut to the episodes of an ablation set."""
    keep = [e for e in run.episode_ids if e in episode_ids]
    return Run(name=run.name, agent=run.agent, detector=run.detector, settings=run.settings,
               metrics=tuple(m for m in run.metrics if m.episode_id in episode_ids),
               errors=sum(1 for e, _ in run.error_list if e in episode_ids),
               episode_ids=tuple(keep),
               error_list=tuple(x for x in run.error_list if x[0] in episode_ids),
               episodes={e: v for e, v in run.episodes.items() if e in episode_ids},
               service_counters=run.service_counters, commit=run.commit,
               environment=run.environment)


def _bare_planner_keys(settings: Mapping[str, Any]) -> dict[str, Any]:
    """``hsgnav eval`` writes ``planner.hsg.horizon`` (``planner.horizon`` before the
    settings groups); planner keys are the bare ones of a run specification
    (``hsg:horizon=0``), and so they are here."""
    from services.planner.config import GROUPS

    out = {}
    for k, v in settings.items():
        key = str(k).removeprefix("planner.")
        head, dot, rest = key.partition(".")
        out[rest if dot and head in GROUPS else key] = v
    return out


def settings_text(settings: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(settings.items())) or "-"


@functools.cache
def _planner_defaults() -> dict[str, Any]:
    """The planner's own defaults of the agent keys (``PlannerConfig``): a run that leaves
    a key out ran with its default, so ``{}`` and ``{horizon: 3}`` are the same setting."""
    from services.planner.config import GROUPS, PlannerConfig  # lazy: the planner's deps

    config = PlannerConfig()
    out = {k: getattr(config, k) for k in PlannerConfig.__struct_fields__
           if k not in COMMON_KEYS and k != "agent" and k not in GROUPS}
    for group in GROUPS:
        settings = getattr(config, group)
        out.update({k: getattr(settings, k) for k in settings.__struct_fields__
                    if k != "motion"})
    return out


def _comparable(value: Any) -> str:
    """``"2"``, ``2`` and ``2.0`` alike, ``"false"`` and ``False`` alike (settings from the
    command line are strings, the defaults are typed)."""
    text = str(value).strip().lower()
    try:
        return repr(float(text))
    except ValueError:
        return text


def settings_diff(run: Run, ref: Run) -> str:
    """The settings in which two runs of one agent differ, each key that either leaves out
    taken at the planner's default (``-`` for a key with no default)."""
    defaults = _planner_defaults()

    def value(r: Run, key: str) -> Any:
        return r.settings.get(key, defaults.get(key, "-"))

    keys = sorted(set(run.settings) | set(ref.settings))
    parts = [f"{k}={value(run, k)}" for k in keys
             if _comparable(value(run, k)) != _comparable(value(ref, k))]
    if run.detector != ref.detector:
        parts.insert(0, f"detector={run.detector}")
    return ", ".join(parts)


def defaults_run(runs: Sequence[Run]) -> Run:
    """The first of ``runs`` (one agent's) that ran with the agent's defaults, every
    setting it names at the planner's default; the first run when none did. Table 3's
    reference unless one is named (issue 27: an ablation listed first became it)."""
    defaults = _planner_defaults()
    for r in runs:
        if all(k in defaults and _comparable(v) == _comparable(defaults[k])
               for k, v in r.settings.items()):
            return r
    return runs[0]


def curve_runs(runs: Sequence[Run]) -> list[Run]:
    """The largest set of ``hsg`` runs that have a ``horizon`` and differ only in
    ``horizon`` and ``levels`` (and not in the detector), at least two distinct
    (horizon, levels) pairs; [] if there is none."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        if r.agent != "hsg" or "horizon" not in r.settings:
            continue
        rest = {k: v for k, v in r.settings.items() if k not in CURVE_KEYS}
        key = json.dumps([r.detector, rest], sort_keys=True, default=str)
        groups.setdefault(key, []).append(r)
    best: list[Run] = []
    for group in groups.values():
        pairs = {(str(r.settings.get("horizon")), str(r.settings.get("levels", "-")))
                 for r in group}
        if len(pairs) >= 2 and len(group) > len(best):
            best = group
    return best
