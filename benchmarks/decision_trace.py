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
  of the tour only); else greedy's option is the one of the same kind as hsg's (an opening
  against an opening: a frontier is in its region's option and in one of its openings),
  else any but the rest;
- otherwise the medians of hsg's and greedy's option's belief share (w / Σw), find
  probability, travel and search (m), and how often hsg's option had the larger share
  (the search bet on the belief), the shorter travel, or neither.

How often the region level left its previous choice while that was still an option, and
by how much Q the new choice led. And how often two options of a level tour exactly the
same frontiers (an explored region
whose frontiers all open onto one opening: the same walk under two beliefs).

With ``--episodes FILE --scenes DIR`` (the run's), also whether the bets were good: at each
decision where the two frontiers differ, the geodesic distance on the house's true
navigable grid from each frontier's view point to the nearest view point of a goal object
(the sim's rule, its default settings; a view point off that grid is read at the nearest
navigable cell within 0.5 m, :func:`near_field`), and how often hsg's frontier was the
nearer. This
reads the houses' ground truth, as the sim's metrics do; the agent never does.

With ``--episode ID``: every decision of that episode, each level as a table.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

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
    holding = [o for o in level.options if decision.greedy_frontier in o.frontiers]
    # a frontier is in its region's option and in an opening of that region: compare like
    # with like where one can, then anything but the rest (r_u, z_u), then the rest
    theirs = ([o for o in holding if o.kind == mine.kind]
              or [o for o in holding if o.kind != "rest"] or holding)
    if not theirs:
        return {"same_option": False, "greedy": None, "hsg": mine, "level": level}
    return {"same_option": False, "greedy": theirs[0], "hsg": mine, "level": level}


NEAR_M = 0.5      # near_field's reach: about the agent's width and a cell of the map's


def goal_distances(traces: dict[str, list[GraphDecision]], episodes: Path, scenes: Path
                   ) -> dict[tuple[str, int], tuple[float, float]]:
    """(episode id, decision step) -> the geodesic distances (m) from hsg's frontier and
    from greedy-semantic's to the nearest goal view point, where the two differ and both
    are known (module docstring)."""
    from hsgnav.episodes.model import load_episodes
    from hsgnav.nav.geodesic import distance_field
    from hsgnav.nav.grid import build_nav_grid
    from hsgnav.nav.viewpoints import goal_view_points
    from hsgnav.scene.model import load_scene
    from services.sim.core import SimSettings

    s = SimSettings()
    specs = {e.episode_id: e for e in load_episodes(episodes)}
    grids: dict[str, Any] = {}
    out = {}
    for episode_id, decisions in sorted(traces.items()):
        spec = specs.get(episode_id)
        apart = [d for d in decisions if d.frontier_xy_m is not None
                 and d.greedy_xy_m is not None and d.frontier != d.greedy_frontier]
        if spec is None or not apart:
            continue
        if spec.scene_id not in grids:
            scene = load_scene(scenes / f"{spec.scene_id}.scene.json")
            grids[spec.scene_id] = (scene, build_nav_grid(
                scene, cell_m=s.grid_cell_m, agent_radius_m=s.agent_radius_m,
                agent_height_m=s.agent_height_m))
        scene, grid = grids[spec.scene_id]
        field = distance_field(grid, goal_view_points(
            grid, scene, spec.goal_object_ids, max_distance_m=s.view_point_distance_m))
        for d in apart:
            out[(episode_id, d.step)] = (near_field(grid, field, d.frontier_xy_m),
                                         near_field(grid, field, d.greedy_xy_m))
    return out


def near_field(grid, field, xy: tuple[float, float], radius_m: float = NEAR_M) -> float:
    """The field at ``xy``, or, where that cell is off the true navigable grid (a view point
    the agent's map took for free, by an obstacle the map had not seen), its least value
    plus the straight distance over the navigable cells within ``radius_m``; inf beyond."""
    row, col = grid.world_to_cell(*xy)
    if grid.in_bounds(row, col) and math.isfinite(field[row, col]):
        return float(field[row, col])
    k = int(math.ceil(radius_m / grid.cell_m))
    r0, r1 = max(row - k, 0), min(row + k + 1, grid.shape[0])
    c0, c1 = max(col - k, 0), min(col + k + 1, grid.shape[1])
    if r0 >= r1 or c0 >= c1:
        return math.inf
    rows, cols = np.mgrid[r0:r1, c0:c1]
    reach = np.hypot(rows - row, cols - col) * grid.cell_m
    values = np.where(reach <= radius_m, field[r0:r1, c0:c1] + reach, np.inf)
    return float(values.min())


def bet_lines(distances: dict[tuple[str, int], tuple[float, float]]) -> list[str]:
    known = [(a, b) for a, b in distances.values() if math.isfinite(a) and math.isfinite(b)]
    if not known:
        return []
    nearer = sum(a < b for a, b in known)
    farther = sum(a > b for a, b in known)
    return ["", f"Where the frontiers differ ({len(known)} decisions with both distances "
            f"known): hsg's frontier nearer a goal view point in {nearer}, greedy-semantic's "
            f"in {farther}, level in {len(known) - nearer - farther}; median distance "
            f"hsg's {statistics.median(a for a, _ in known):.1f} m, greedy-semantic's "
            f"{statistics.median(b for _, b in known):.1f} m, median difference "
            f"{statistics.median(a - b for a, b in known):+.1f} m."]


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
    levels = [lv for d in decisions for lv in d.levels]
    twins = sum(len({tuple(o.frontiers) for o in lv.options}) < len(lv.options)
                for lv in levels)
    chosen_twin = sum(
        sum(o.frontiers == chosen.frontiers for o in lv.options) > 1
        for lv in levels for chosen in lv.options if chosen.id == lv.chosen)
    lines += ["", f"Levels with two options that tour the same frontiers (a region and its "
              f"opening, say: one walk, two beliefs): {twins} of {len(levels)}; the chosen "
              f"option one of them: {chosen_twin}."]
    switches, kept, gaps = 0, 0, []
    for ds in traces.values():
        for before, now in zip(ds, ds[1:], strict=False):
            if not (before.levels and now.levels):
                continue
            options = {o.id: o for o in now.levels[0].options}
            old = options.get(before.levels[0].chosen)
            if old is None:
                continue
            if now.levels[0].chosen == old.id:
                kept += 1
                continue
            switches += 1
            new = options[now.levels[0].chosen]
            if new.q_value is not None and old.q_value is not None:
                gaps.append(new.q_value - old.q_value)
    if switches + kept:
        lines += [f"Region-level choices while the previous one was still an option: kept "
                  f"{kept}, switched {switches} (median Q of the new over the old "
                  f"{_median(gaps)}: what the search saw change, not its noise, where that "
                  "is large)."]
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
    ap.add_argument("--episodes", type=Path, help="the run's episode file (with --scenes: "
                    "the distances to the goal, module docstring)")
    ap.add_argument("--scenes", type=Path, help="the run's scenes folder")
    args = ap.parse_args(argv)
    if (args.episodes is None) != (args.scenes is None):
        ap.error("--episodes and --scenes go together")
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
    lines = summary_lines(traces)
    if args.episodes is not None:
        lines += bet_lines(goal_distances(traces, args.episodes, args.scenes))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
