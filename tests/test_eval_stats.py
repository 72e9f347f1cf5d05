"""benchmarks/eval_stats.py and eval_decisions.py: wall times per run, paired success counts
per pair and the SR difference they can detect, and the planner's decisions."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from tests.test_eval_report import write_run

ROOT = Path(__file__).resolve().parents[1]


def load_script():
    spec = importlib.util.spec_from_file_location("eval_stats",
                                                  ROOT / "benchmarks" / "eval_stats.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pairs_count_shared_and_own_successes_and_identical_episodes(tmp_path, capsys):
    write_run(tmp_path, "a", "hsg", {}, {"e0": "success", "e1": "success", "e2": "never"})
    write_run(tmp_path, "b", "fbe", {}, {"e0": "success", "e1": "never", "e2": "never",
                                         "e3": "success"})
    load_script().main([str(tmp_path / "a"), str(tmp_path / "b")])
    out = capsys.readouterr().out
    # 3 common episodes: e0 succeeds in both, e1 only in a; only e2 is identical (write_run
    # makes fbe's e0 walk twice as far); e3 is in b only.
    # detectable: one discordant pair of 3, mean 1/3, sample variance (1/3 - 1/9) * 3/2 = 1/3,
    # standard error 1/3, times 2.80 = 93.3 pp
    assert "| a | b | 3 | 1 | 1 | 0 | 1 | 93.3 |" in out
    assert out.splitlines()[2].startswith("| a | 3 |")


def test_a_run_is_identical_to_its_archived_copy_and_to_a_later_commits_metrics(tmp_path, capsys):
    """Only what both record counts: the trajectory (the archive drops it) and a metric a
    later commit added are left out; a real metric that differs is not."""
    import json
    write_run(tmp_path, "a", "hsg", {}, {"e0": "success", "e1": "never"})
    rows = [json.loads(line) for line in (tmp_path / "a" / "episodes.jsonl").open()]
    for row in rows:
        row["metrics"]["trajectory_xy_m"] = [[0.0, 0.0], [0.25, 0.0]]
    (tmp_path / "a" / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    archived = tmp_path / "archived"
    archived.mkdir()
    (archived / "a").mkdir()
    (archived / "a" / "run.json").write_text((tmp_path / "a" / "run.json").read_text())
    for row in rows:
        del row["metrics"]["trajectory_xy_m"]
        row["metrics"]["idle_steps"] = 0                    # a metric of a later commit
    rows[1]["metrics"]["steps"] += 1                        # e1 differs in a real metric
    (archived / "a" / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    script = load_script()
    script.main([str(tmp_path / "a"), str(archived / "a")])
    assert f"| {tmp_path / 'a'} | {archived / 'a'} | 2 | 1 | 0 | 0 | 1 |" in capsys.readouterr().out


def test_the_choices_are_read_from_the_planner_logs(tmp_path, capsys):
    write_run(tmp_path, "a", "hsg", {}, {"e0": "success", "e1": "success", "e2": "never"})
    logs = tmp_path / "logs" / "a" / "w0"
    logs.mkdir(parents=True)
    head = "2026-12-14 00:05:08,968 INFO services.planner.service: episode"
    (logs / "planner.log").write_text(
        f"{head} e0.1: 27 steps; decisions {{'approach': 14}}\n"          # no choice made
        f"{head} e1.2: 90 steps; decisions {{'explore': 70}}; choices "
        "{'visit_region': 1}\n"                                           # an earlier run
        f"{head} e1.5: 80 steps; decisions {{'explore': 60}}; choices "
        "{'visit_unexplored': 3, 'visit_zone': 1}\n"
        f"{head} e2.3: 500 steps; decisions {{'explore': 430, 'wait': 50, 'squeeze': 2}}; choices "
        "{'visit_unexplored': 4}\n"
        f"{head} e9.4: 500 steps; decisions {{'explore': 480}}; choices "
        "{'visit_zone': 4}\n"                                             # not in the run
        f"{head} e1.6: 80 steps; decisions {{'explore': 60}}; choices "
        "{'visit_unexplored': 3, 'visit_zone': 1}; as greedy-semantic "
        "{'visit_unexplored/same': 3, 'visit_zone/different': 1}\n"
        f"{head} e2.7: 500 steps; decisions {{'explore': 430, 'wait': 50, 'squeeze': 2}}; "
        "choices {'visit_unexplored': 4}; as greedy-semantic {'visit_unexplored/same': 4}\n")
    load_script().main([str(tmp_path / "a")])
    out = capsys.readouterr().out
    # e1 (last line) and e2: 8 choices, 7 visit_unexplored, 1 visit_zone; e1 chose a zone
    assert "| a | 2 | 8 | 88 % | 0 % | 12 % | 0 % | 1 |" in out
    assert "| a | chose a region or zone | 1 | 1/1 | 1.000 |" in out         # e1
    assert "| a | only visit_unexplored | 1 | 0/1 | 0.000 |" in out          # e2
    # decisions of e0, e1 (last line), e2: 14 + 60 + 482 steps, e2 waited 50 (and failed)
    assert "| a | 3 | 556 | 50 | 1 | 0 | 0 | 2 |" in out
    assert "a, wait steps: e2 50" in out
    # e1.6 and e2.7 repeat e1.5 and e2.3 with the comparison: 7 of 8 decisions were
    # greedy-semantic's frontier, all 7 visit_unexplored ones, not the zone; e2 had no other
    assert "| a | 2 | 88 % of 8 | 100 % of 7 | - | 0 % of 1 | 1 |" in out


def test_the_typed_planner_summaries_give_the_same_figures_as_the_logs(tmp_path, capsys):
    """Runs from session 16 on carry each episode's PlannerSummary in episodes.jsonl: the
    figures of the log test above, from those and no log at all."""
    import json

    write_run(tmp_path, "a", "hsg", {}, {"e0": "success", "e1": "success", "e2": "never"})
    summaries = {
        "e0": {"decisions": {"approach": 14}},
        "e1": {"decisions": {"explore": 60}, "choices": {"visit_unexplored": 3, "visit_zone": 1},
               "as_greedy": {"visit_unexplored/same": 3, "visit_zone/different": 1}},
        "e2": {"decisions": {"explore": 430, "wait": 50, "squeeze": 2},
               "choices": {"visit_unexplored": 4}, "as_greedy": {"visit_unexplored/same": 4}},
    }
    path = tmp_path / "a" / "episodes.jsonl"
    rows = [json.loads(line) for line in path.open()]
    for row in rows:
        episode = row["episode"]["episode_id"]
        row["planner"] = {"episode_uid": f"{episode}.1", "agent": "hsg",
                          "steps": sum(summaries[episode]["decisions"].values()),
                          "choices": {}, "as_greedy": {}, **summaries[episode],
                          "act_ms_p50": {"e0": 2.0, "e1": 4.0, "e2": 9.0}[episode],
                          "act_ms_p90": {"e0": 5.0, "e1": 7.0, "e2": 30.0}[episode],
                          **({} if episode == "e0" else      # a run from before session 30
                             {"act_ms_max": {"e1": 80.0, "e2": 600.0}[episode]})}
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    load_script().main([str(tmp_path / "a")])
    out = capsys.readouterr().out
    assert "| a | 2 | 8 | 88 % | 0 % | 12 % | 0 % | 1 |" in out
    assert "| a | 3 | 556 | 50 | 1 | 0 | 0 | 2 |" in out
    assert "| a | 2 | 88 % of 8 | 100 % of 7 | - | 0 % of 1 | 1 |" in out
    # medians of (2, 4, 9) and (5, 7, 30), and of the two slowest decisions recorded
    assert "| a | 3 | 4.00 | 7.00 | 340.00 | 600.00 |" in out


def test_the_ways_out_are_counted_per_episode_they_touched(tmp_path, capsys):
    import json

    write_run(tmp_path, "a", "fbe", {}, {"e0": "success", "e1": "success", "e2": "never"})
    planner = {
        "e0": {"decisions": {"explore": 40}},                      # untouched
        "e1": {"decisions": {"explore": 50, "explore_afar": 6, "look_afar": 2}},
        "e2": {"decisions": {"explore": 400},
               "watchdogs": {"frontiers_given_up": 1, "spots_given_up": 2}},
    }
    path = tmp_path / "a" / "episodes.jsonl"
    rows = [json.loads(line) for line in path.open()]
    for row in rows:
        episode = row["episode"]["episode_id"]
        row["planner"] = {"episode_uid": f"{episode}.1", "agent": "fbe", "steps": 1,
                          **planner[episode]}
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    load_script().main([str(tmp_path / "a")])
    assert "| a | 2 | 1 | 1 | 2 | 8 |" in capsys.readouterr().out


def test_the_episodes_with_a_decision_reason_are_listed(tmp_path, capsys):
    write_run(tmp_path, "a", "fbe", {}, {"e0": "success", "e1": "never"})
    logs = tmp_path / "logs" / "a" / "w0"
    logs.mkdir(parents=True)
    head = "2026-12-14 00:05:08,968 INFO services.planner.service: episode"
    (logs / "planner.log").write_text(
        f"{head} e0.1: 27 steps; decisions {{'explore': 14}}\n"
        f"{head} e1.2: 500 steps; decisions {{'explore': 430, 'squeeze': 3}}\n")
    load_script().main([str(tmp_path / "a"), "--episodes-with", "wait,squeeze"])
    assert capsys.readouterr().out.strip() == "a: e1"


def test_within_steps_counts_a_success_only_if_it_came_by_then(tmp_path, capsys):
    import json

    import pytest

    def run(name: str, episodes: dict[str, tuple[bool, int, float]]) -> Path:
        d = tmp_path / name
        d.mkdir()
        (d / "episodes.jsonl").write_text("".join(
            json.dumps({"episode": {"episode_id": e}, "wall_s": 1.0,
                        "metrics": {"success": ok, "steps": steps, "spl": spl,
                                    "max_steps": 1000}}) + "\n"
            for e, (ok, steps, spl) in episodes.items()))
        return d

    # a: e0 by step 300, e1 at step 800 (beyond 500), e2 fails; b: e0 and e1 by step 500
    # (500 itself counts: a 500-step run takes its 500th action), e2 at step 900
    a = run("a", {"e0": (True, 300, 0.6), "e1": (True, 800, 0.3), "e2": (False, 1000, 0.0)})
    b = run("b", {"e0": (True, 450, 0.4), "e1": (True, 500, 0.5), "e2": (True, 900, 0.2)})
    load_script().main([str(a), str(b), "--within-steps", "500"])
    out = capsys.readouterr().out
    assert "| a | 3 | 33.3 | 0.200 | 1 |" in out        # e0 only; SPL (0.6 + 0 + 0) / 3
    assert "| b | 3 | 66.7 | 0.300 | 1 |" in out        # e0, e1; (0.4 + 0.5 + 0) / 3
    # paired a − b: SR (0 − 1 + 0) / 3, SPL (0.2 − 0.5 + 0) / 3; e0 both, none a only, e1 b only
    row = next(line for line in out.splitlines() if line.startswith("| a | b | 3 | -33.3 ["))
    assert row.endswith("| 1 | 0 | 1 |") and "| -0.100 [" in row
    load_script().main([str(a), str(b)])
    assert "Within" not in capsys.readouterr().out      # only when asked
    with pytest.raises(SystemExit):
        load_script().main([str(a), "--within-steps", "0"])


def test_the_report_and_the_stats_give_one_interval_for_one_pair(tmp_path, capsys):
    """Both resample the common episodes in sorted id order, whatever each file's order."""
    import json
    import random

    from hsgnav.eval_pairs import paired_differences
    from hsgnav.eval_runs import load_run

    write_run(tmp_path, "a", "hsg", {}, {"e0": "success"})
    write_run(tmp_path, "b", "greedy-semantic", {}, {"e0": "success"})
    ids = [f"x{k:02d}" for k in range(40)]
    draw = random.Random(3)
    for name, order in (("a", draw.sample(ids, len(ids))), ("b", ids)):
        path = tmp_path / name / "episodes.jsonl"
        template = json.loads(path.read_text())
        rows = []
        for ep in order:
            row = json.loads(json.dumps(template))
            row["episode"]["episode_id"] = row["metrics"]["episode_id"] = ep
            row["metrics"]["spl"] = draw.random() if name == "a" else 0.5
            rows.append(row)
        path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    spl = paired_differences(load_run(tmp_path / "a"), load_run(tmp_path / "b"))["overall"]["SPL"]
    assert spl["n"] == 40 and spl["ci95"][0] < spl["mean"] < spl["ci95"][1]
    load_script().main([str(tmp_path / "a"), str(tmp_path / "b"), "--within-steps", "500"])
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.startswith("| a | b | 40 |") and "[" in line)   # the paired row
    lo, hi = spl["ci95"]
    assert f"| {spl['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}] |" in row


def test_each_run_is_broken_down_by_d0_bin_and_family(tmp_path, capsys):
    from tests.test_eval_report import FAMILIES, table_rows

    write_run(tmp_path, "a", "hsg", {}, {"e0": "success", "e1": "wrong_stop", "e2": "success",
                                         "e3": "never", "e5": "wrong_stop"}, families=FAMILIES)
    load_script().main([str(tmp_path / "a")])
    out = capsys.readouterr().out
    assert out.splitlines()[2].startswith("| a | 5 |")         # the wall-time table first
    assert table_rows(out, "all")[0][1:4] == ["a", "5", "40.0 [11.8, 76.9]"]
    assert table_rows(out, "all")[0][7] == "40.0 [11.8, 76.9]"        # e1, e5 stopped wrong
    assert table_rows(out, "[5, 10)")[0][2:4] == ["2", "0.0 [0.0, 65.8]"]    # e3, e5
    assert table_rows(out, "[10, 15)")[0][4] == "1.000"                       # e0
    assert table_rows(out, "[15, ∞)")[0][7] == "100.0 [20.7, 100.0]"         # e1
    assert table_rows(out, "apartment")[0][2:4] == ["2", "50.0 [9.5, 90.5]"]  # e0, e1
    assert table_rows(out, "custom")[0][2] == "1"                             # e5: old line


def test_hsg_is_compared_with_every_run_where_its_choice_differed_from_greedys():
    """Issue 23, point 5: hsg minus greedy-semantic on exactly the episodes where hsg's
    choice differed from greedy-semantic's rule (split by the share), and on the others."""
    import collections

    from benchmarks.eval_decisions import differing_lines

    def row(success: bool, spl: float) -> dict:
        return {"metrics": {"success": success, "spl": spl}}

    hsg = {"e0": row(True, 0.5), "e1": row(False, 0.0), "e2": row(True, 0.4),
           "e3": row(True, 0.3)}
    greedy = {"e0": row(True, 0.5), "e1": row(True, 0.6), "e2": row(False, 0.0),
              "e3": row(True, 0.5)}
    agreement = {"hsg": {
        "e0": collections.Counter({"visit_unexplored/same": 4}),            # never
        "e1": collections.Counter({"visit_unexplored/different": 3,          # 3 of 4
                                   "visit_unexplored/same": 1}),
        "e2": collections.Counter({"visit_zone/different": 1,                # 1 of 4
                                   "visit_unexplored/same": 3}),
        "e3": collections.Counter({"visit_region/different": 2}),            # all
    }}
    lines = differing_lines(agreement, {"hsg": hsg, "greedy-semantic": greedy})
    rows = {line.split(" | ")[1]: line for line in lines if line.startswith("| hsg − ")}
    # at least once: e1 (-1), e2 (+1), e3 (0): mean 0 pp; SPL -0.6, +0.4, -0.2: -0.133
    assert rows["differs at least once"].startswith("| hsg − greedy-semantic | differs at "
                                                    "least once | 3 | +0.0 [")
    assert "| -0.133 [" in rows["differs at least once"]
    assert rows["in half its decisions or more"].split(" | ")[2:4] == ["2", "-50.0 [-100.0, +0.0]"]
    # one episode: the difference, no interval
    assert rows["in fewer than half"].split(" | ")[2:5] == ["1", "+100.0", "+0.400 |"]
    assert rows["never differs"].split(" | ")[2:5] == ["1", "+0.0", "+0.000 |"]
    # greedy-semantic has no as_greedy: it is only ever the second of a pair
    assert not any(line.startswith("| greedy-semantic − ") for line in lines)


def test_path_coverage_comes_from_the_trajectory_or_the_archive(tmp_path, capsys):
    """A corridor walked there and back re-walks half its entries; an archived line brings
    the same figures in ``path`` (benchmarks/archive_runs.py) without the trajectory."""
    import json

    write_run(tmp_path, "a", "fbe", {}, {"e0": "success", "e1": "never"})
    path = tmp_path / "a" / "episodes.jsonl"
    rows = [json.loads(line) for line in path.open()]
    rows[0]["metrics"]["trajectory_xy_m"] = [[0.5, 0.5], [1.5, 0.5], [0.5, 0.5]]
    rows[1]["metrics"].pop("trajectory_xy_m", None)
    rows[1]["path"] = {"cells": 30, "rewalked": 0.6}
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    script = load_script()
    lines = script.coverage_lines({"a": script.load(tmp_path / "a")})
    # e0: entries 0, 1, 0 -> 1 of 3 again, 2 cells; e1 archived; e1 ran out of steps
    assert lines[-1] == "| a | 2 | 0.47 | 16 | 1 | 0.60 | 30 |"


def test_a_folder_that_is_not_a_run_or_a_broken_line_is_one_line(tmp_path, capsys):
    """No traceback: the folder (or the file and line) is named, exit status 2."""
    import pytest

    write_run(tmp_path, "a", "fbe", {}, {"e0": "success"})
    (tmp_path / "logs").mkdir()
    with pytest.raises(SystemExit) as stop:
        load_script().main([str(tmp_path / "a"), str(tmp_path / "logs")])
    assert stop.value.code == 2
    assert f"{tmp_path / 'logs'}: not a finished run (no episodes.jsonl)" in capsys.readouterr().err
    with (tmp_path / "a" / "episodes.jsonl").open("a") as f:
        f.write('{"episode": {}}\n')
    with pytest.raises(SystemExit):
        load_script().main([str(tmp_path / "a")])
    assert "episodes.jsonl:2: not an episode's record" in capsys.readouterr().err
