"""Figures of finished ``hsgnav eval`` runs that the report does not print.

    python benchmarks/eval_stats.py RUN_DIR [RUN_DIR ...]

For each run (``OUT/NAME`` with ``episodes.jsonl``): the median wall time per step and
that of the episodes that used the whole step budget (min, median, max); and, where the
planner's summaries record it (session 16 on), the agent's own time per decision (the
median over episodes of each episode's median and 90th percentile, and of its slowest
decision, with the slowest of all: session 30 on).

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

With ``--within-steps N``: every run's SR and SPL had its budget been N steps (a success
counts only if it came by step N, SPL 0 otherwise; valid because no planner decision reads
the budget: ``max_steps`` appears nowhere in ``services/planner``), and per pair the paired
differences with the report's bootstrap intervals (:func:`within_steps_lines`).

Per run, the path coverage (:func:`coverage_lines`): how much of its walk went over ground
walked before, over all episodes and those that ran out of steps.

Then the planner's decisions (``benchmarks/eval_decisions.py``: its ``wait``, ``recover``
and ``squeeze`` steps, the graph agents' choices by kind, how often hsg set out where
greedy-semantic's rule would have, and the follower's ways out).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from benchmarks.eval_decisions import decision_lines, decisions  # noqa: E402
from hsgnav.eval_pairs import interval_text, paired_bootstrap  # noqa: E402


class RunError(ValueError):
    """A RUN_DIR that is not a finished run, or a line of its ``episodes.jsonl`` that is
    not an episode's record: the message names the file (and the line)."""


def load(run_dir: Path) -> dict[str, dict]:
    """Episode id -> {"wall_s", "metrics"} of the episodes that have metrics."""
    path = run_dir / "episodes.jsonl"
    if not path.is_file():
        raise RunError(f"{run_dir}: not a finished run (no episodes.jsonl)")
    out = {}
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        try:
            row = json.loads(line)
            episode = row["episode"]["episode_id"]
        except (ValueError, TypeError, KeyError):
            raise RunError(f"{path}:{n}: not an episode's record") from None
        if row.get("metrics"):
            out[episode] = row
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


def act_ms(rows: dict[str, dict]) -> tuple[list[float], list[float], list[float]] | None:
    """Each episode's median, 90th-percentile and slowest decision time (the planner's
    summary, ``act_ms_p50``/``act_ms_p90``/``act_ms_max``), for the episodes that recorded
    them (the slowest: those that did, session 30 on); None if none did."""
    summaries = [r.get("planner") or {} for r in rows.values()]
    timed = [s for s in summaries if s.get("act_ms_p50", -1.0) >= 0]
    if not timed:
        return None
    slowest = [s["act_ms_max"] for s in timed if s.get("act_ms_max", -1.0) >= 0]
    return [s["act_ms_p50"] for s in timed], [s["act_ms_p90"] for s in timed], slowest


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


def within(row: dict, steps: int) -> tuple[bool, float]:
    """(success, SPL) of an episode had its budget been ``steps``."""
    m = row["metrics"]
    ok = bool(m["success"]) and m["steps"] <= steps
    return ok, (float(m["spl"]) if ok else 0.0)


def within_steps_lines(runs: dict[str, dict], steps: int) -> list[str]:
    """SR and SPL of each run within ``steps``, and a − b of each pair on their common
    episodes (95 % paired bootstrap, as eval_report's Table 3)."""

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
                         + (f"{interval_text(sr, 100, 1)} | {interval_text(spl, 1, 3)}" if common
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
    try:
        runs = {(d.name if names.count(d.name) == 1 else str(d)): load(d) for d in args.runs}
    except RunError as exc:
        ap.error(str(exc))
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
              "| median of their 90th percentiles | median of their slowest | slowest |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, (p50, p90, top) in ((n, t) for n, t in timed.items() if t):
            slowest = f"{statistics.median(top):.2f} | {max(top):.2f}" if top else "- | -"
            print(f"| {name} | {len(p50)} | {statistics.median(p50):.2f} "
                  f"| {statistics.median(p90):.2f} | {slowest} |")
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
    lines = decision_lines(runs, args.runs)
    if lines:
        print("\n".join(lines))


if __name__ == "__main__":
    main()
