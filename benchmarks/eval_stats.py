"""Figures of finished ``hsgnav eval`` runs that the report does not print.

    python benchmarks/eval_stats.py RUN_DIR [RUN_DIR ...]

For each run (``OUT/NAME`` with ``episodes.jsonl``): the median wall time per step and
that of the episodes that used the whole step budget (min, median, max); and, where the
planner's summaries record it (session 16 on), the agent's own time per decision (the
median over episodes of each episode's median and 90th percentile).

For each run: SR, SPL, SoftSPL, DTG and the share of wrong stops (stop called, not a
success) over all its episodes, per d0 bin and per house family (``hsgnav.breakdown``, the
report's rule; :func:`breakdown_lines`).

For each pair of runs, on their common episodes: how many succeed in both, only in the
first, only in the second; whether every metric but the episode uid is identical (the
determinism check of two runs of one configuration; the trajectory counts only where both
runs have it, so that a run pairs with its archived copy in ``benchmarks/results``, and
any metric only where both record it, so that runs of two commits pair where a later one
added a metric); and
the SR difference that this many pairs with this discordance would detect with 80 % power
(:func:`detectable_sr_pp`).

For the graph agents, from the planner's summary of each episode (``planner`` in
``episodes.jsonl``, a ``PlannerSummary``; for runs archived before it existed, the
planner's log line of the episode, ``OUT/logs/NAME/w*/planner.log``):

- how many choices were visit(r_u), visit(region), visit(zone) or visit(frontier), in all
  and per episode;
- every run's successes and mean SPL on the episodes where that agent chose a region or a
  zone at least once, and on the others (where does the graph's lookahead act, and does
  it help);
- for hsg runs that have it (``as_greedy``, ``Hsg.as_greedy``):
  the share of its decisions that set out for the frontier greedy-semantic's rule picks
  from the same frontiers, map and priors, in all and by the kind of the choice; and
  hsg minus every other run on the episodes where hsg's choice differed at least once
  from that rule's and on those where it never did (:func:`differing_lines`).

With ``--within-steps N``: every run's SR and SPL had its budget been N steps (a success
counts only if it came by step N, SPL 0 otherwise; valid because no planner decision reads
the budget: ``max_steps`` appears nowhere in ``services/planner``), and per pair the paired
differences with the report's bootstrap intervals (:func:`within_steps_lines`).

Per run, the path coverage (:func:`coverage_lines`): how much of its walk went over ground
walked before, over all episodes and those that ran out of steps.

For every agent: its ``wait`` decisions (turning in place because no frontier can be
walked to) and its ``recover`` and ``squeeze`` ones (steps on the thinner map, the last
resort).
"""

from __future__ import annotations

import argparse
import ast
import collections
import itertools
import json
import re
import statistics
from pathlib import Path

LONG_WAIT = 50    # an episode that turned in place this often (no frontier to walk to)
KINDS = ("visit_unexplored", "visit_region", "visit_zone", "visit_frontier")


def load(run_dir: Path) -> dict[str, dict]:
    """Episode id -> {"wall_s", "metrics"} of the episodes that have metrics."""
    out = {}
    for line in (run_dir / "episodes.jsonl").read_text(encoding="utf-8").splitlines():
        row = json.loads(line)
        if row.get("metrics"):
            out[row["episode"]["episode_id"]] = row
    return out


def wall_line(name: str, rows: dict[str, dict]) -> str:
    per_step = [r["wall_s"] / r["metrics"]["steps"] for r in rows.values()
                if r["metrics"]["steps"] > 0]
    full = sorted(r["wall_s"] for r in rows.values()
                  if r["metrics"]["steps"] >= r["metrics"].get("max_steps", 500) > 0)
    text = f"| {name} | {len(rows)} | {statistics.median(per_step):.3f} |"
    if full:
        text += f" {len(full)} | {full[0]:.1f} | {statistics.median(full):.1f} | {full[-1]:.1f} |"
    else:
        text += " 0 | - | - | - |"
    return text


def act_ms(rows: dict[str, dict]) -> tuple[list[float], list[float]] | None:
    """Each episode's median and 90th-percentile decision time (the planner's summary,
    ``act_ms_p50``/``act_ms_p90``), for the episodes that recorded them; None if none did."""
    summaries = [r.get("planner") or {} for r in rows.values()]
    timed = [s for s in summaries if s.get("act_ms_p50", -1.0) >= 0]
    if not timed:
        return None
    return [s["act_ms_p50"] for s in timed], [s["act_ms_p90"] for s in timed]


def pair_line(a: str, ra: dict, b: str, rb: dict) -> str:
    common = sorted(set(ra) & set(rb))
    both = sum(ra[e]["metrics"]["success"] and rb[e]["metrics"]["success"] for e in common)
    only_a = sum(ra[e]["metrics"]["success"] and not rb[e]["metrics"]["success"]
                 for e in common)
    only_b = sum(rb[e]["metrics"]["success"] and not ra[e]["metrics"]["success"]
                 for e in common)

    def same(e: str) -> bool:
        ma, mb = ra[e]["metrics"], rb[e]["metrics"]
        # only what both runs record counts: the trajectory where both kept it (an archived
        # run has none), a metric where both commits have it (a later one may add some)
        strip = {"episode_uid"} | (set(ma) ^ set(mb))
        return ({k: v for k, v in ma.items() if k not in strip}
                == {k: v for k, v in mb.items() if k not in strip})

    identical = sum(same(e) for e in common)
    return (f"| {a} | {b} | {len(common)} | {both} | {only_a} | {only_b} | {identical} | "
            f"{detectable_sr_pp(len(common), only_a, only_b)} |")


def detectable_sr_pp(n: int, only_a: int, only_b: int) -> str:
    """The SR difference (pp) that n paired episodes with this discordance detect with 80 %
    power at the 5 % level (two-sided): (1.96 + 0.84) x the standard error of the mean
    per-episode difference (+1, -1 or 0). A difference well below it is not going to show
    in intervals like the report's, whatever its sign."""
    if n < 2:
        return "-"
    mean = (only_a - only_b) / n
    var = ((only_a + only_b) / n - mean ** 2) * n / (n - 1)
    return f"{100 * 2.80 * (max(var, 0.0) / n) ** 0.5:.1f}"


def _interval(stat: dict, scale: float, digits: int) -> str:
    """A paired bootstrap's mean and 95 % interval, scaled; the mean alone below two
    episodes (no interval)."""
    mean = f"{scale * stat['mean']:+.{digits}f}"
    if not stat["ci95"]:
        return mean
    lo, hi = stat["ci95"]
    return f"{mean} [{scale * lo:+.{digits}f}, {scale * hi:+.{digits}f}]"


def within(row: dict, steps: int) -> tuple[bool, float]:
    """(success, SPL) of an episode had its budget been ``steps``."""
    m = row["metrics"]
    ok = bool(m["success"]) and m["steps"] <= steps
    return ok, (float(m["spl"]) if ok else 0.0)


def within_steps_lines(runs: dict[str, dict], steps: int) -> list[str]:
    """SR and SPL of each run within ``steps``, and a − b of each pair on their common
    episodes (95 % paired bootstrap, as eval_report's Table 3)."""
    from hsgnav.eval_pairs import paired_bootstrap

    lines = [f"Within {steps} steps (a success counts only if it came by step {steps}; "
             "SPL 0 otherwise):", "", "| run | episodes | SR % | SPL | successes beyond "
             f"{steps} steps |", "|---|---:|---:|---:|---:|"]
    for name, rows in runs.items():
        cut = [within(r, steps) for r in rows.values()]
        late = sum(bool(r["metrics"]["success"]) for r in rows.values()) - sum(
            ok for ok, _ in cut)
        lines.append(f"| {name} | {len(cut)} | {100 * statistics.mean(c[0] for c in cut):.1f}"
                     f" | {statistics.mean(c[1] for c in cut):.3f} | {late} |")
    if len(runs) > 1:
        lines += ["", "| run A | run B | common | ΔSR pp A − B | ΔSPL A − B | both succeed | "
                  "only A | only B |", "|---|---|---:|---:|---:|---:|---:|---:|"]
        for (a, ra), (b, rb) in itertools.combinations(runs.items(), 2):
            common = sorted(set(ra) & set(rb))
            wa = {e: within(ra[e], steps) for e in common}
            wb = {e: within(rb[e], steps) for e in common}
            sr = paired_bootstrap([float(wa[e][0]) - float(wb[e][0]) for e in common])
            spl = paired_bootstrap([wa[e][1] - wb[e][1] for e in common])
            both = sum(wa[e][0] and wb[e][0] for e in common)
            only_a = sum(wa[e][0] and not wb[e][0] for e in common)
            only_b = sum(wb[e][0] and not wa[e][0] for e in common)
            lines.append(f"| {a} | {b} | {len(common)} | "
                         + (f"{_interval(sr, 100, 1)} | {_interval(spl, 1, 3)}" if common
                            else "- | -")
                         + f" | {both} | {only_a} | {only_b} |")
    return lines


def coverage(row: dict) -> dict[str, float] | None:
    """The episode's path coverage: archived (``path``) or from its trajectory."""
    from hsgnav.metrics import path_coverage

    if row.get("path"):
        return row["path"]
    trajectory = row["metrics"].get("trajectory_xy_m")
    return path_coverage(trajectory) if trajectory else None


def coverage_lines(runs: dict[str, dict]) -> list[str]:
    """Per run, the medians of :func:`hsgnav.metrics.path_coverage` over its episodes and
    over those that ran out of steps without success (a search that oscillates re-walks
    its path and covers few cells); runs without trajectories are left out."""
    lines = []
    for name, rows in runs.items():
        cover = {e: c for e, r in rows.items() if (c := coverage(r)) is not None}
        if not cover:
            continue
        out = [e for e in cover if not rows[e]["metrics"]["success"]
               and rows[e]["metrics"].get("end_reason") == "max_steps"]

        def medians(ids: list[str], cover: dict = cover) -> str:
            if not ids:
                return "0 | - | -"
            return (f"{len(ids)} | {statistics.median(cover[e]['rewalked'] for e in ids):.2f} | "
                    f"{statistics.median(cover[e]['cells'] for e in ids):.0f}")

        lines.append(f"| {name} | {medians(list(cover))} | {medians(out)} |")
    if not lines:
        return []
    return (["Path coverage (1 m cells; medians): the share of the walk over cells walked "
             "before, and the distinct cells:", "",
             "| run | episodes | re-walked | cells | out of steps | re-walked | cells |",
             "|---|---:|---:|---:|---:|---:|---:|"] + lines)


def breakdown_lines(runs: dict[str, dict]) -> list[str]:
    """Each run's figures over all episodes, per d0 bin and per house family, as the
    report's tables (its intervals); a run whose lines do not hold whole metrics is left
    out."""
    import msgspec

    from hsgnav.breakdown import breakdown, episode_family
    from hsgnav.contracts.messages import EpisodeMetrics
    from hsgnav.metrics import summary_block
    from hsgnav.report import breakdown_header, breakdown_row, markdown_table

    cells = {}
    for name, rows in runs.items():
        try:
            metrics = [msgspec.convert(r["metrics"], EpisodeMetrics) for r in rows.values()]
        except msgspec.ValidationError:
            continue
        families = {m.episode_id: episode_family(rows[e]["episode"])
                    for e, m in zip(rows, metrics, strict=True)}
        cells[name] = {"all": summary_block(metrics), **breakdown(metrics, families)}
    if not cells:
        return []
    lines = ["By start distance d0 and house family (SR and wrong stops: Wilson 95 % "
             "intervals, the others the normal approximation clipped to their range; "
             "wrong stops: share of episodes):", ""]
    for by in ("d0_m", "family"):
        labels = list(dict.fromkeys(label for c in cells.values() for label in c[by]))
        rows = [breakdown_row("all", name, c["all"]) for name, c in cells.items()
                if by == "d0_m"]
        rows += [breakdown_row(label, name, c[by][label]) for label in labels
                 for name, c in cells.items() if label in c[by]]
        lines += [markdown_table(breakdown_header(by, "run"), rows), ""]
    return lines[:-1]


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


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--episodes-with", metavar="REASON[,REASON]",
                    help="print only, per run, the episodes whose planner took any of these "
                         "decisions (e.g. wait,squeeze: the ones a change to that branch can "
                         "affect, to run again with --resume)")
    ap.add_argument("--within-steps", type=int, metavar="N",
                    help="also SR and SPL had the budget been N steps, and their paired "
                         "differences")
    args = ap.parse_args(argv)
    if args.within_steps is not None and args.within_steps < 1:
        ap.error(f"--within-steps: must be a step count >= 1, got {args.within_steps}")
    names = [d.name for d in args.runs]
    runs = {(d.name if names.count(d.name) == 1 else str(d)): load(d) for d in args.runs}
    if args.episodes_with:
        wanted = args.episodes_with.split(",")
        for name, d in zip(runs, args.runs, strict=True):
            hit = sorted(e for e, c in decisions(d, set(runs[name])).items()
                         if any(c[r] for r in wanted))
            print(f"{name}: {' '.join(hit)}")
        return
    print("| run | episodes | s/step median | budget-long episodes | min s | median s | max s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, rows in runs.items():
        print(wall_line(name, rows))
    timed = {name: act_ms(rows) for name, rows in runs.items()}
    if any(timed.values()):
        print()
        print("| run | episodes timed | decision ms: median of the episodes' medians "
              "| median of their 90th percentiles |")
        print("|---|---:|---:|---:|")
        for name, (p50, p90) in ((n, t) for n, t in timed.items() if t):
            print(f"| {name} | {len(p50)} | {statistics.median(p50):.2f} "
                  f"| {statistics.median(p90):.2f} |")
    if len(runs) > 1:
        print()
        print("| run A | run B | common | both succeed | only A | only B | identical metrics "
              "| detectable ΔSR pp (80 % power) |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        for (a, ra), (b, rb) in itertools.combinations(runs.items(), 2):
            print(pair_line(a, ra, b, rb))
    if args.within_steps is not None:
        print()
        print("\n".join(within_steps_lines(runs, args.within_steps)))
    table = breakdown_lines(runs)
    if table:
        print()
        print("\n".join(table))
    paths = coverage_lines(runs)
    if paths:
        print()
        print("\n".join(paths))
    reasons = {name: decisions(d, set(runs[name])) for name, d in zip(runs, args.runs,
                                                                      strict=True)}
    if any(reasons.values()):
        print()
        print(f"| run | episodes logged | steps | wait steps | episodes with >= {LONG_WAIT} "
              "wait steps | their successes | recover steps | squeeze steps |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for name, per_episode in reasons.items():
            if per_episode:
                long_waits = [e for e, c in per_episode.items() if c["wait"] >= LONG_WAIT]
                steps = sum(sum(c.values()) for c in per_episode.values())
                print(f"| {name} | {len(per_episode)} | {steps} | "
                      f"{sum(c['wait'] for c in per_episode.values())} | {len(long_waits)} | "
                      f"{sum(runs[name][e]['metrics']['success'] for e in long_waits)} | "
                      f"{sum(c['recover'] for c in per_episode.values())} | "
                      f"{sum(c['squeeze'] for c in per_episode.values())} |")
        for name, per_episode in reasons.items():
            waits = sorted((e, c["wait"]) for e, c in per_episode.items()
                           if c["wait"] >= LONG_WAIT)
            if waits:
                print(f"\n{name}, wait steps: " + ", ".join(f"{e} {n}" for e, n in waits))
    picked = {name: choices(d, set(runs[name])) for name, d in zip(runs, args.runs,
                                                                   strict=True)}
    if any(picked.values()):
        print()
        print("| run | episodes logged | choices | " + " | ".join(KINDS)
              + " | episodes with a choice other than visit_unexplored |")
        print("|---|---:|---:|" + "---:|" * len(KINDS) + "---:|")
        for name, per_episode in picked.items():
            if per_episode:
                print(choice_line(name, per_episode))
        print()
        print("| choices of | subset | episodes | "
              + " | ".join(f"{n} successes | {n} SPL" for n in runs) + " |")
        print("|---|---|---:|" + "---:|---:|" * len(runs))
        for name, per_episode in picked.items():
            if not any(k in ("visit_region", "visit_zone") for c in per_episode.values()
                       for k in c):
                continue
            node = {e for e, c in per_episode.items()
                    if c.get("visit_region") or c.get("visit_zone")}
            for label, ids in (("chose a region or zone", node),
                               ("only visit_unexplored", set(per_episode) - node)):
                print(split_line(name, label, ids, runs))
    agreement = {name: summaries(d, set(runs[name]), "as_greedy")
                 for name, d in zip(runs, args.runs, strict=True)}
    if any(agreement.values()):
        print()
        print("Decisions at which hsg set out for the frontier greedy-semantic's rule picks "
              "from the same frontiers, map and priors:\n")
        print("| run | episodes logged | all decisions | " + " | ".join(KINDS[:3])
              + " | episodes with no other |")
        print("|---|---:|---:|" + "---:|" * 3 + "---:|")
        for name, per_episode in agreement.items():
            if per_episode:
                print(as_greedy_line(name, per_episode))
        lines = differing_lines(agreement, runs)
        if lines:
            print()
            print("\n".join(lines))
    watched = {name: watchdog_episodes(d, set(runs[name]))
               for name, d in zip(runs, args.runs, strict=True)}
    if any(watched.values()):
        print("\nThe follower's ways out (PlannerSummary `watchdogs`, and the decisions "
              "`explore_afar`, `look_afar`); an episode none of them touched ran as it "
              "would have with them off:\n")
        print("| run | episodes touched | their successes | frontiers given up | spots given "
              "up | look-from-afar steps |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, per_episode in watched.items():
            total = sum(per_episode.values(), collections.Counter())
            wins = sum(runs[name][e]["metrics"]["success"] for e in per_episode)
            print(f"| {name} | {len(per_episode)} | {wins} | {total['frontiers_given_up']} | "
                  f"{total['spots_given_up']} | {total['afar']} |")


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
    from hsgnav.eval_pairs import paired_bootstrap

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
                             f"{_interval(sr, 100, 1)} | {_interval(spl, 1, 3)} |")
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


if __name__ == "__main__":
    main()
