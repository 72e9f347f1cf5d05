"""benchmarks/decision_trace.py: where hsg's choice and greedy-semantic's part, from the
decision traces of a run (``planner.hsg.trace``)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import msgspec

from hsgnav.contracts import messages as m

ROOT = Path(__file__).resolve().parents[1]


def load_script():
    spec = importlib.util.spec_from_file_location(
        "decision_trace", ROOT / "benchmarks" / "decision_trace.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def option(id_: str, kind: str, weight: float, travel: float, frontiers: list[int]):
    return m.NodeOption(id=id_, kind=kind, weight=weight, find=0.7, travel_m=travel,
                        search_m=2.0, q_value=1.0, visits=10, frontiers=frontiers)


def write_run(tmp_path: Path) -> Path:
    level = m.GraphLevel(level="region", chosen="opening:1", options=[
        option("region:0", "region", 1.0, 3.0, [1, 2]),
        option("opening:1", "opening", 3.0, 9.0, [3])])
    decisions = {
        "e0": [m.GraphDecision(step=12, kind="visit_unexplored", node="opening:1", frontier=3,
                               greedy_frontier=1, levels=[level]),             # apart
               m.GraphDecision(step=30, kind="visit_region", node="region:0", frontier=2,
                               greedy_frontier=1, levels=[msgspec.structs.replace(
                                   level, chosen="region:0")])],               # same option
        "e1": [m.GraphDecision(step=12, kind="visit_region", node="region:0", frontier=1,
                               greedy_frontier=1, levels=[level])],            # as greedy
    }
    run = tmp_path / "hsg"
    run.mkdir()
    lines = [json.dumps({"episode": {"episode_id": e}, "metrics": None,
                         "planner": {"episode_uid": f"{e}.1", "agent": "hsg", "steps": 40,
                                     "trace": msgspec.to_builtins(ds)}})
             for e, ds in decisions.items()]
    lines.append(json.dumps({"episode": {"episode_id": "e2"}, "planner": None}))  # none
    (run / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    return run


def test_the_summary_counts_where_hsg_and_greedy_part_and_on_what(tmp_path, capsys):
    assert load_script().main([str(write_run(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 episodes, 3 decisions; set out for another frontier than "
                          "greedy-semantic's: 2")
    assert "| visit_region | 2 | 1 |" in out and "| visit_unexplored | 1 | 1 |" in out
    # every level: region:0 tours 1 2, opening:1 tours 3: no twins
    assert ("Levels with two options that tour the same frontiers (a region and its "
            "opening, say: one walk, two beliefs): 0 of 3; the chosen option one of them: "
            "0.") in out
    # e0: step 12 chose opening:1, step 30 region:0 with opening:1 still there (Q 1.0 each)
    assert ("Region-level choices while the previous one was still an option: kept 0, "
            "switched 1 (median Q of the new over the old 0:") in out
    assert ("Where they part: 2 decisions; greedy's frontier in hsg's option (the tour's "
            "order only): 1; in another option: 1; in none: 0.") in out
    assert "| belief share w / Σw | 0.75 | 0.25 |" in out
    assert "| travel m | 9 | 3 |" in out
    assert ("hsg's option had the larger belief share in 1 of 1, the shorter travel in 0; "
            "options (hsg's over greedy's): opening over region 1") in out


def test_one_episode_is_printed_decision_by_decision(tmp_path, capsys):
    script = load_script()
    run = write_run(tmp_path)
    assert script.main([str(run), "--episode", "e0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("step 12: visit_unexplored opening:1 -> frontier 3 "
                          "(greedy-semantic's: 1)")
    assert "| **opening:1** | opening | - | 0.750 | 0.70 | 9.0 | 2.0 | 1.00 | 10 | 3 |" in out
    assert script.main([str(run), "--episode", "e9"]) == 2
    assert "episode 'e9' has no trace" in capsys.readouterr().err


def test_a_run_without_traces_is_one_line_and_exit_2(tmp_path, capsys):
    run = tmp_path / "fbe"
    run.mkdir()
    (run / "episodes.jsonl").write_text(json.dumps({"episode": {"episode_id": "e0"},
                                                    "planner": {"steps": 3}}) + "\n")
    assert load_script().main([str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "planner.hsg.trace=true" in err


def test_greedys_option_is_of_the_same_kind_as_hsgs_where_one_holds_its_frontier():
    """Frontier 1 is in region 0's option and in its opening u:0; hsg took opening u:9:
    greedy's option is u:0 (an opening against an opening), not the region."""
    level = m.GraphLevel(level="region", chosen="u:9", options=[
        option("region:0", "region", 1.0, 3.0, [1, 2]),
        option("u:0", "opening", 2.0, 3.5, [1]),
        option("u:9", "opening", 3.0, 9.0, [7])])
    decision = m.GraphDecision(step=5, kind="visit_unexplored", node="u:9", frontier=7,
                               greedy_frontier=1, levels=[level])
    part = load_script().parting(decision)
    assert (part["hsg"].id, part["greedy"].id) == ("u:9", "u:0")


def test_the_bets_are_scored_by_the_distance_to_the_goal_on_the_true_grid(tmp_path, capsys):
    """Episode e0 of two_rooms looks for the bed at (7.8, 2.0): at step 12 hsg set out for
    a frontier beside it and greedy-semantic's rule for one by the start; at step 30 the
    other way round."""
    level = m.GraphLevel(level="region", chosen="u:1", options=[
        option("u:0", "opening", 1.0, 3.0, [1]), option("u:1", "opening", 2.0, 6.0, [2])])
    near, far = (6.0, 2.0), (1.0, 1.0)          # a view point of the bed; 5.05 m from one
    decisions = [m.GraphDecision(step=12, kind="visit_unexplored", node="u:1", frontier=2,
                                 greedy_frontier=1, levels=[level], frontier_xy_m=near,
                                 greedy_xy_m=far),
                 m.GraphDecision(step=30, kind="visit_unexplored", node="u:0", frontier=1,
                                 greedy_frontier=2, levels=[msgspec.structs.replace(
                                     level, chosen="u:0")], frontier_xy_m=far,
                                 greedy_xy_m=near)]
    script = load_script()
    distances = script.goal_distances({"e0": decisions}, ROOT / "tests" / "data" /
                                      "two_rooms.episodes.json", ROOT / "tests" / "data")
    (a12, b12), (a30, b30) = distances[("e0", 12)], distances[("e0", 30)]
    assert a12 == 0.0 and b12 > 5.0 and (a30, b30) == (b12, a12)
    line = script.bet_lines(distances)[-1]
    assert line.startswith("Where the frontiers differ (2 decisions with both distances "
                           "known): hsg's frontier nearer a goal view point in 1, "
                           "greedy-semantic's in 1, level in 0")


def test_a_view_point_off_the_true_grid_is_read_at_the_nearest_navigable_cell():
    """(6.9, 2.0) is about 0.1 m inside the (turned) bed's inflated footprint (the map had
    not seen that corner): read there, at a view point of the bed; the bed's centre is out
    of reach."""
    from hsgnav.nav.geodesic import distance_field
    from hsgnav.nav.grid import build_nav_grid
    from hsgnav.nav.viewpoints import goal_view_points
    from hsgnav.scene.model import load_scene

    script = load_script()
    scene = load_scene(ROOT / "tests" / "data" / "two_rooms.scene.json")
    grid = build_nav_grid(scene, cell_m=0.05, agent_radius_m=0.18, agent_height_m=0.88)
    field = distance_field(grid, goal_view_points(grid, scene, ["o2"], max_distance_m=1.0))
    assert not grid.is_navigable_xy(6.9, 2.0)
    assert 0.0 < script.near_field(grid, field, (6.9, 2.0)) <= 0.2
    assert script.near_field(grid, field, (7.8, 2.0)) == float("inf")
    assert script.near_field(grid, field, (6.0, 2.0)) == 0.0
