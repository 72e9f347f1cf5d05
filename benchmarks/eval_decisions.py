"""The planner's decisions in finished ``hsgnav eval`` runs, from each episode's planner
summary (``planner`` in ``episodes.jsonl``, a ``PlannerSummary``; for runs archived
before it existed, the planner's log line of the episode,
``OUT/logs/NAME/w*/planner.log``). ``benchmarks/eval_stats.py`` prints these sections
after its own (:func:`decision_lines`):

- every agent's ``wait`` decisions (turning in place because no frontier can be walked
  to), and its ``recover`` and ``squeeze`` ones (steps on the thinner map, the last
  resort);
- how many choices were visit(r_u), visit(region), visit(zone) or visit(frontier), in all
  and per episode; every run's successes and mean SPL on the episodes where a graph agent
  chose a region or a zone at least once, and on the others (where does the graph's
  lookahead act, and does it help);
- for hsg runs that have it (``as_greedy``, ``Hsg.as_greedy``): the share of its decisions
  that set out for the frontier greedy-semantic's rule picks from the same frontiers, map
  and priors, in all and by the kind of the choice; and hsg minus every other run on the
  episodes where hsg's choice differed at least once from that rule's and on those where
  it never did (:func:`differing_lines`);
- the follower's ways out (``watchdogs``, and the decisions ``explore_afar`` and
  ``look_afar``).
"""

from __future__ import annotations

import ast
import collections
import json
import re
import statistics
from pathlib import Path

from hsgnav.eval_pairs import interval_text, paired_bootstrap

LONG_WAIT = 50    # an episode that turned in place this often (no frontier to walk to)
KINDS = ("visit_unexplored", "visit_region", "visit_zone", "visit_frontier")

# Runs archived before the planner's summary was typed (session 16) have it only as the
# planner's log line of each episode: read there, and nowhere else.
LEGACY_LINES = {
    "decisions": re.compile(r"episode (\S+?)\.\d+: \d+ steps; decisions (\{.*?\})"),
    "choices": re.compile(r"episode (\S+?)\.\d+: \d+ steps; decisions \{.*?\}; "
                          r"choices (\{.*?\})"),
    "as_greedy": re.compile(r"episode (\S+?)\.\d+: \d+ steps; .*; "
                            r"as greedy-semantic (\{.*?\})"),
}


def summaries(run_dir: Path, episode_ids: set[str], part: str
              ) -> dict[str, collections.Counter]:
    """Episode id -> one part of its planner summary (``decisions``, ``choices``,
    ``as_greedy`` or ``watchdogs``), for the episodes that have it (an archived run's
    planner logs for the parts logged before summaries existed)."""
    out: dict[str, collections.Counter] = {}
    for line in (run_dir / "episodes.jsonl").read_text(encoding="utf-8").splitlines():
        row = json.loads(line)
        episode, summary = row["episode"]["episode_id"], row.get("planner")
        if summary is not None and episode in episode_ids and summary.get(part):
            out[episode] = collections.Counter(summary[part])
    if out or part not in LEGACY_LINES:
        return out
    return _legacy_logged(run_dir, episode_ids, LEGACY_LINES[part])


def _legacy_logged(run_dir: Path, episode_ids: set[str],
                   pattern: re.Pattern) -> dict[str, collections.Counter]:
    """Episode id -> the dict that ``pattern``'s second group holds on the episode's line of
    an archived run's planner logs (the last line of an episode counts: a resumed run may
    have run it before)."""
    out: dict[str, collections.Counter] = {}
    for log in sorted((run_dir.parent / "logs" / run_dir.name).glob("w*/planner.log")):
        for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
            m = pattern.search(line)
            if m and m.group(1) in episode_ids:
                out[m.group(1)] = collections.Counter(ast.literal_eval(m.group(2)))
    return out


def decisions(run_dir: Path, episode_ids: set[str]) -> dict[str, collections.Counter]:
    """Episode id -> its planner decision reasons (explore, wait, recover, ...)."""
    return summaries(run_dir, episode_ids, "decisions")


def choices(run_dir: Path, episode_ids: set[str]) -> dict[str, collections.Counter]:
    """Episode id -> the graph agent's choices by kind."""
    return summaries(run_dir, episode_ids, "choices")


def choice_line(name: str, per_episode: dict[str, collections.Counter]) -> str:
    total = sum(per_episode.values(), collections.Counter())
    n = sum(total.values())
    cells = [f"{100 * total[k] / n:.0f} %" if n else "-" for k in KINDS]
    # episodes in which the choice was ever something other than visit(r_u)
    other = sum(any(k != "visit_unexplored" for k in c) for c in per_episode.values())
    return f"| {name} | {len(per_episode)} | {n} | {' | '.join(cells)} | {other} |"


def split_line(name: str, label: str, ids: set[str], runs: dict[str, dict]) -> str:
    cells = []
    for rows in runs.values():
        common = [e for e in ids if e in rows]
        spl = statistics.mean(rows[e]["metrics"]["spl"] for e in common) if common else None
        cells += [f"{sum(rows[e]['metrics']['success'] for e in common)}/{len(common)}",
                  "-" if spl is None else f"{spl:.3f}"]
    return f"| {name} | {label} | {len(ids)} | {' | '.join(cells)} |"



def watchdog_episodes(run_dir: Path, episode_ids: set[str]) -> dict[str, collections.Counter]:
    """Episode id -> what the follower's watchdogs gave up (and its look-from-afar steps,
    ``afar``), for the episodes where any of it happened."""
    out = summaries(run_dir, episode_ids, "watchdogs")
    for episode, made in decisions(run_dir, episode_ids).items():
        afar = made["explore_afar"] + made["look_afar"]
        if afar:
            out.setdefault(episode, collections.Counter())["afar"] = afar
    return {e: c for e, c in out.items() if any(c.values())}


def differing_lines(agreement: dict[str, dict[str, collections.Counter]],
                    runs: dict[str, dict]) -> list[str]:
    """Each hsg run (one with ``as_greedy``) minus each other run, on the episodes where
    hsg set out at least once for another frontier than greedy-semantic's rule picks and on
    the episodes where it never did (issue 23, point 5: where hsg's planning acts, does it
    help), split by the share of its decisions that differed (half or more, fewer):
    common episodes, ΔSR pp and ΔSPL with the report's 95 % paired bootstrap."""
    lines = []
    for name, per_episode in agreement.items():
        def share(c: collections.Counter) -> float:
            n = sum(c.values())
            return sum(v for k, v in c.items() if k.endswith("/different")) / n if n else 0.0

        shares = {e: share(c) for e, c in per_episode.items()}
        subsets = (("differs at least once", {e for e, s in shares.items() if s > 0}),
                   ("in half its decisions or more", {e for e, s in shares.items() if s >= 0.5}),
                   ("in fewer than half", {e for e, s in shares.items() if 0 < s < 0.5}),
                   ("never differs", {e for e, s in shares.items() if s == 0}))
        for other, rows in runs.items():
            if other == name:
                continue
            for label, ids in subsets:
                common = sorted(e for e in ids if e in rows and e in runs[name])
                if not common:
                    continue
                a, b = runs[name], rows
                sr = paired_bootstrap([float(a[e]["metrics"]["success"])
                                       - float(b[e]["metrics"]["success"]) for e in common])
                spl = paired_bootstrap([a[e]["metrics"]["spl"] - b[e]["metrics"]["spl"]
                                        for e in common])
                lines.append(f"| {name} − {other} | {label} | {len(common)} | "
                             f"{interval_text(sr, 100, 1)} | {interval_text(spl, 1, 3)} |")
    if not lines:
        return []
    return (["Where hsg's choice differs from greedy-semantic's rule (episodes with at "
             "least one decision for another frontier) and where it never does; 95 % "
             "paired bootstrap:", "",
             "| pair | episodes | common | ΔSR pp | ΔSPL |", "|---|---|---:|---:|---:|"]
            + lines)


def as_greedy_line(name: str, per_episode: dict[str, collections.Counter]) -> str:
    """How often the hsg run set out for greedy-semantic's frontier, overall and by the
    kind of its choice."""
    total = sum(per_episode.values(), collections.Counter())

    def share(kinds) -> str:
        same = sum(total[f"{k}/same"] for k in kinds)
        n = same + sum(total[f"{k}/different"] for k in kinds)
        return f"{100 * same / n:.0f} % of {n}" if n else "-"

    always = sum(all(k.endswith("/same") for k, v in c.items() if v) for c in per_episode.values())
    return (f"| {name} | {len(per_episode)} | {share(KINDS)} | "
            + " | ".join(share([k]) for k in KINDS[:3]) + f" | {always} |")


def decision_lines(runs: dict[str, dict], run_dirs: list[Path]) -> list[str]:
    """The sections of the module's docstring for ``runs`` (name -> episode id -> row, as
    ``eval_stats.load`` reads them) whose folders are ``run_dirs``, in that order: the
    lines to print, each section after an empty one; none where no run has a summary."""
    out: list[str] = []
    reasons = {name: decisions(d, set(runs[name])) for name, d in zip(runs, run_dirs,
                                                                      strict=True)}
    if any(reasons.values()):
        out.append("")
        out.append(f"| run | episodes logged | steps | wait steps | episodes with >= {LONG_WAIT} "
              "wait steps | their successes | recover steps | squeeze steps |")
        out.append("|---|---:|---:|---:|---:|---:|---:|---:|")
        for name, per_episode in reasons.items():
            if per_episode:
                long_waits = [e for e, c in per_episode.items() if c["wait"] >= LONG_WAIT]
                steps = sum(sum(c.values()) for c in per_episode.values())
                out.append(f"| {name} | {len(per_episode)} | {steps} | "
                      f"{sum(c['wait'] for c in per_episode.values())} | {len(long_waits)} | "
                      f"{sum(runs[name][e]['metrics']['success'] for e in long_waits)} | "
                      f"{sum(c['recover'] for c in per_episode.values())} | "
                      f"{sum(c['squeeze'] for c in per_episode.values())} |")
        for name, per_episode in reasons.items():
            waits = sorted((e, c["wait"]) for e, c in per_episode.items()
                           if c["wait"] >= LONG_WAIT)
            if waits:
                out.append(f"\n{name}, wait steps: " + ", ".join(f"{e} {n}" for e, n in waits))
    picked = {name: choices(d, set(runs[name])) for name, d in zip(runs, run_dirs,
                                                                   strict=True)}
    if any(picked.values()):
        out.append("")
        out.append("| run | episodes logged | choices | " + " | ".join(KINDS)
              + " | episodes with a choice other than visit_unexplored |")
        out.append("|---|---:|---:|" + "---:|" * len(KINDS) + "---:|")
        for name, per_episode in picked.items():
            if per_episode:
                out.append(choice_line(name, per_episode))
        out.append("")
        out.append("| choices of | subset | episodes | "
              + " | ".join(f"{n} successes | {n} SPL" for n in runs) + " |")
        out.append("|---|---|---:|" + "---:|---:|" * len(runs))
        for name, per_episode in picked.items():
            if not any(k in ("visit_region", "visit_zone") for c in per_episode.values()
                       for k in c):
                continue
            node = {e for e, c in per_episode.items()
                    if c.get("visit_region") or c.get("visit_zone")}
            for label, ids in (("chose a region or zone", node),
                               ("only visit_unexplored", set(per_episode) - node)):
                out.append(split_line(name, label, ids, runs))
    agreement = {name: summaries(d, set(runs[name]), "as_greedy")
                 for name, d in zip(runs, run_dirs, strict=True)}
    if any(agreement.values()):
        out.append("")
        out.append("Decisions at which hsg set out for the frontier greedy-semantic's rule picks "
              "from the same frontiers, map and priors:\n")
        out.append("| run | episodes logged | all decisions | " + " | ".join(KINDS[:3])
              + " | episodes with no other |")
        out.append("|---|---:|---:|" + "---:|" * 3 + "---:|")
        for name, per_episode in agreement.items():
            if per_episode:
                out.append(as_greedy_line(name, per_episode))
        lines = differing_lines(agreement, runs)
        if lines:
            out.append("")
            out.append("\n".join(lines))
    watched = {name: watchdog_episodes(d, set(runs[name]))
               for name, d in zip(runs, run_dirs, strict=True)}
    if any(watched.values()):
        out.append("\nThe follower's ways out (PlannerSummary `watchdogs`, and the decisions "
              "`explore_afar`, `look_afar`); an episode none of them touched ran as it "
              "would have with them off:\n")
        out.append("| run | episodes touched | their successes | frontiers given up | spots given "
              "up | look-from-afar steps |")
        out.append("|---|---:|---:|---:|---:|---:|")
        for name, per_episode in watched.items():
            total = sum(per_episode.values(), collections.Counter())
            wins = sum(runs[name][e]["metrics"]["success"] for e in per_episode)
            out.append(f"| {name} | {len(per_episode)} | {wins} | {total['frontiers_given_up']} | "
                  f"{total['spots_given_up']} | {total['afar']} |")
    return out
