"""Where hsg's search and greedy-semantic part ways, and on what numbers (issue 23).

    python benchmarks/decision_trace.py RUN_DIR [--episode ID]

Reads the decision traces of an hsg run made with ``planner.hsg.trace=true`` (each
episode's ``PlannerSummary.trace`` in ``episodes.jsonl``: per decision the options of each
level with their belief weight, find probability, travel and search costs, POUCT's Q and
visits, the frontiers each tours, the frontier taken and greedy-semantic's pick).

Without ``--episode``: over all decisions, how many set out for another frontier than
greedy-semantic's, by the kind of the choice; and at those, on the last level of the
decision (the one whose option holds the frontier taken), hsg's option against *greedy's
option*, the option of the same level whose tour holds greedy-semantic's frontier:

- ``same option``: greedy's frontier is in the option hsg chose (they differ in the order
  of the tour only);
- otherwise the medians of hsg's and greedy's option's belief share (w / Σw), find
  probability, travel and search (m), and how often hsg's option had the larger share
  (the search bet on the belief), the shorter travel, or neither.

With ``--episode ID``: every decision of that episode, each level as a table.
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import msgspec

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.contracts.messages import GraphDecision, GraphLevel, NodeOption  # noqa: E402


def load_traces(run_dir: Path) -> dict[str, list[GraphDecision]]:
    """Episode id -> its decisions, for the episodes whose summary has a trace."""
    out: dict[str, list[GraphDecision]] = {}
    for line in (run_dir / "episodes.jsonl").read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        row = json.loads(line)
        trace = (row.get("planner") or {}).get("trace")
        if trace:
            out[row["episode"]["episode_id"]] = msgspec.convert(trace, list[GraphDecision])
    return out


def share(level: GraphLevel, option: NodeOption) -> float:
    total = sum(o.weight for o in level.options)
    return option.weight / total if total > 0 else 0.0


def parting(decision: GraphDecision) -> dict[str, Any] | None:
    """hsg's option and greedy's option on the decision's last level (module docstring);
    None where hsg took greedy-semantic's frontier or the trace cannot say."""
    if decision.greedy_frontier is None or decision.frontier == decision.greedy_frontier:
        return None
    if not decision.levels:
        return None
    level = decision.levels[-1]
    by_id = {o.id: o for o in level.options}
    mine = by_id.get(level.chosen)
    if mine is None:
        return None
    if decision.greedy_frontier in mine.frontiers:
        return {"same_option": True}
    theirs = [o for o in level.options if decision.greedy_frontier in o.frontiers
              and o.kind != "rest"] or [o for o in level.options
                                        if decision.greedy_frontier in o.frontiers]
    if not theirs:
        return {"same_option": False, "greedy": None, "hsg": mine, "level": level}
    return {"same_option": False, "greedy": theirs[0], "hsg": mine, "level": level}


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.3g}" if values else "-"


def summary_lines(traces: dict[str, list[GraphDecision]]) -> list[str]:
    decisions = [d for ds in traces.values() for d in ds]
    by_kind: collections.Counter[str] = collections.Counter()
    differ: collections.Counter[str] = collections.Counter()
    parts = []
    for d in decisions:
        by_kind[d.kind] += 1
        p = parting(d)
        if d.greedy_frontier is not None and d.frontier != d.greedy_frontier:
            differ[d.kind] += 1
        if p is not None:
            parts.append(p)
    lines = [f"{len(traces)} episodes, {len(decisions)} decisions; set out for another "
             f"frontier than greedy-semantic's: {sum(differ.values())}", "",
             "| choice | decisions | other frontier than greedy's |", "|---|---:|---:|"]
    lines += [f"| {k} | {n} | {differ[k]} |" for k, n in by_kind.most_common()]
    same = sum(p["same_option"] for p in parts)
    apart = [p for p in parts if not p["same_option"] and p["greedy"] is not None]
    lines += ["", f"Where they part: {len(parts)} decisions; greedy's frontier in hsg's "
              f"option (the tour's order only): {same}; in another option: {len(apart)}; "
              f"in none: {len(parts) - same - len(apart)}.", ""]
    if apart:
        def column(side: str, f) -> list[float]:
            return [f(p["level"], p[side]) for p in apart if f(p["level"], p[side]) is not None]

        rows = [("belief share w / Σw", lambda lv, o: share(lv, o)),
                ("find probability q", lambda lv, o: o.find),
                ("travel m", lambda lv, o: o.travel_m),
                ("search m", lambda lv, o: o.search_m)]
        lines += ["| at those, median | hsg's option | greedy's option |", "|---|---:|---:|"]
        lines += [f"| {name} | {_median(column('hsg', f))} | {_median(column('greedy', f))} |"
                  for name, f in rows]
        bet = sum(share(p["level"], p["hsg"]) > share(p["level"], p["greedy"]) for p in apart)
        nearer = sum((p["hsg"].travel_m or 0.0) < (p["greedy"].travel_m or 0.0) for p in apart)
        kinds = collections.Counter(f"{p['hsg'].kind} over {p['greedy'].kind}" for p in apart)
        lines += ["", f"hsg's option had the larger belief share in {bet} of {len(apart)}, "
                  f"the shorter travel in {nearer}; options (hsg's over greedy's): "
                  + ", ".join(f"{k} {n}" for k, n in kinds.most_common())]
    return lines


def _cell(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def episode_lines(decisions: list[GraphDecision]) -> list[str]:
    lines = []
    for d in decisions:
        lines += ["", f"step {d.step}: {d.kind} {d.node or ''} -> frontier {d.frontier} "
                  f"(greedy-semantic's: {d.greedy_frontier})"]
        for level in d.levels:
            lines += ["", f"{level.level} level, chosen {level.chosen}:", "",
                      "| option | kind | description | share | q | travel m | search m | Q "
                      "| N | frontiers |", "|---|---|---|---:|---:|---:|---:|---:|---:|---|"]
            for o in level.options:
                mark = "**" if o.id == level.chosen else ""
                lines.append(f"| {mark}{o.id}{mark} | {o.kind} | {o.description or '-'} | "
                             f"{share(level, o):.3f} | {o.find:.2f} | {_cell(o.travel_m, 1)} | "
                             f"{o.search_m:.1f} | {_cell(o.q_value)} | {o.visits} | "
                             f"{' '.join(map(str, o.frontiers))} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="an hsg run directory (OUT/NAME)")
    ap.add_argument("--episode", help="print this episode's decisions one by one")
    args = ap.parse_args(argv)
    if not (args.run / "episodes.jsonl").is_file():
        print(f"decision_trace: no episodes.jsonl in {args.run}", file=sys.stderr)
        return 2
    traces = load_traces(args.run)
    if not traces:
        print(f"decision_trace: no decision traces in {args.run} (run hsg with "
              "planner.hsg.trace=true)", file=sys.stderr)
        return 2
    if args.episode is not None:
        if args.episode not in traces:
            print(f"decision_trace: episode '{args.episode}' has no trace in {args.run}",
                  file=sys.stderr)
            return 2
        print("\n".join(episode_lines(traces[args.episode])).lstrip("\n"))
        return 0
    print("\n".join(summary_lines(traces)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
