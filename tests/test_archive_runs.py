"""benchmarks/archive_runs.py: a committed copy of finished runs gives the same tables."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

from hsgnav.eval_pairs import paired_differences
from hsgnav.eval_runs import load_run
from tests.test_eval_report import write_run

ROOT = Path(__file__).resolve().parents[1]


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def fake_runs(root: Path) -> None:
    write_run(root, "a", "hsg", {"horizon": "0"}, {"e0": "success", "e1": "never"})
    write_run(root, "b", "greedy-semantic", {}, {"e0": "success", "e1": "success"},
              commit="0123456789ab")
    head = "2026-12-18 00:05:08,968 INFO services.planner.service: episode"
    for worker, text in (("w0", f"{head} e0.1: 27 steps; decisions {{'explore': 14}}; "
                                "choices {'visit_zone': 2}\nDEBUG noise\n"),
                         ("w1", f"{head} e1.2: 500 steps; decisions {{'explore': 480}}; "
                                "choices {'visit_unexplored': 5}\n")):
        log = root / "logs" / "a" / worker
        log.mkdir(parents=True)
        (log / "planner.log").write_text(text)
    path = root / "a" / "episodes.jsonl"       # a trajectory, as hsgnav eval writes it
    rows = [json.loads(x) for x in path.read_text().splitlines()]
    rows[0]["metrics"]["trajectory_xy_m"] = [[0.0, 0.0], [0.25, 0.0]]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_the_archive_keeps_the_tables_and_drops_the_trajectories(tmp_path, capsys):
    src, out = tmp_path / "src", tmp_path / "out"
    src.mkdir()
    fake_runs(src)
    script = load_script("archive_runs")
    assert script.main([str(src / "a"), str(src / "b"), "--out", str(out),
                        "--commit", "fedcba987654", "--this-environment"]) == 0
    a, b = load_run(out / "a"), load_run(out / "b")
    assert a.metrics[0].trajectory_xy_m == []
    assert load_run(src / "a").metrics[0].trajectory_xy_m != []
    archived = [json.loads(x) for x in (out / "a" / "episodes.jsonl").read_text().splitlines()]
    assert archived[0]["path"] == {"cells": 1, "rewalked": 0.0}   # both points in one cell
    assert "path" not in archived[1]                               # it had no trajectory
    assert [m.success for m in a.metrics] == [True, False]
    assert paired_differences(a, b) == paired_differences(load_run(src / "a"),
                                                          load_run(src / "b"))
    assert (a.commit, b.commit) == ("fedcba987654", "0123456789ab")   # b had its own
    meta = json.loads((out / "a" / "run.json").read_text())
    assert "commit_source" in meta and "environment_source" in meta
    assert meta["environment"]["numpy"] == a.environment["numpy"] == np.__version__
    log = (out / "logs" / "a" / "w0" / "planner.log").read_text().splitlines()
    assert len(log) == 2 and "e0.1" in log[0] and "e1.2" in log[1]   # w0's, then w1's
    capsys.readouterr()
    stats = load_script("eval_stats")
    stats.main([str(src / "a")])
    original = capsys.readouterr().out
    stats.main([str(out / "a")])
    assert capsys.readouterr().out == original.replace(str(src), str(out))
    # both workers' lines were read: 7 choices, 2 of them zones (e0 in w0, e1 in w1)
    assert "| a | 2 | 7 | 71 % | 0 % | 29 % | 0 % | 1 |" in original


def test_an_unfinished_run_is_refused_and_nothing_is_written(tmp_path, capsys):
    src, out = tmp_path / "src", tmp_path / "out"
    src.mkdir()
    fake_runs(src)
    (src / "a" / "episodes.jsonl").rename(src / "a" / "episodes.partial.jsonl")
    assert load_script("archive_runs").main([str(src / "b"), str(src / "a"),
                                             "--out", str(out)]) == 2
    assert "a: no episodes.jsonl (the run has not finished" in capsys.readouterr().err
    assert not out.exists()


def test_a_stopped_run_is_archived_with_what_it_finished_when_asked(tmp_path):
    import json

    src, out = tmp_path / "src", tmp_path / "out"
    src.mkdir()
    fake_runs(src)
    done = (src / "a" / "episodes.jsonl").read_text().splitlines()
    (src / "a" / "episodes.jsonl").unlink()
    (src / "a" / "episodes.partial.jsonl").write_text(
        "\n".join(done) + '\n{"agent": "hsg", "epi')          # stopped mid-write
    assert load_script("archive_runs").main([str(src / "a"), "--out", str(out),
                                             "--partial"]) == 0
    rows = (out / "a" / "episodes.jsonl").read_text().splitlines()
    assert [json.loads(r)["episode"] for r in rows] == [json.loads(r)["episode"] for r in done]
    meta = json.loads((out / "a" / "run.json").read_text())
    assert meta["archived_partial"] is True and meta["episodes_archived"] == len(done)


def test_parts_of_one_run_are_merged_and_parts_of_two_runs_refused(tmp_path, capsys):
    """A run split over two checkouts (``--episode-id``) is archived as one."""
    counters = {"sim": {"sim.step.replies": 3}}
    for part, eps in (("p1", {"e0": "success"}), ("p2", {"e1": "never"})):
        (tmp_path / part).mkdir()
        write_run(tmp_path / part, "fbe", "fbe", {}, eps, commit="0123456789ab",
                  counters=counters)
        lines = tmp_path / part / "fbe" / "episodes.jsonl"     # each line names its commit
        lines.write_text("".join(json.dumps({**json.loads(x), "commit": "0123456789ab"}) + "\n"
                                 for x in lines.read_text().splitlines()))
    script, out = load_script("archive_runs"), tmp_path / "out"
    p1, p2 = tmp_path / "p1" / "fbe", tmp_path / "p2" / "fbe"
    assert script.main([str(p1), str(p2), "--out", str(out)]) == 0
    rows = [json.loads(x) for x in (out / "fbe" / "episodes.jsonl").read_text().splitlines()]
    assert [r["episode"]["episode_id"] for r in rows] == ["e0", "e1"]
    meta = json.loads((out / "fbe" / "run.json").read_text())
    assert meta["merged_parts"] == 2 and meta["commit"] == "0123456789ab"
    assert meta["episode_commits"] == {"0123456789ab": 2}     # counted from the lines
    assert meta["service_counters"] == {"sim": {"sim.step.replies": 6}}
    assert [m.success for m in load_run(out / "fbe").metrics] == [True, False]

    assert script.main([str(p1), str(p1), "--out", str(tmp_path / "twice")]) == 2
    assert "episode e0 is also in" in capsys.readouterr().err
    meta2 = json.loads((p2 / "run.json").read_text())
    (p2 / "run.json").write_text(json.dumps({**meta2, "settings": {"horizon": "0"}}))
    assert script.main([str(p1), str(p2), "--out", str(tmp_path / "two")]) == 2
    assert "run.json's settings {'horizon': '0'} is not" in capsys.readouterr().err
    assert not (tmp_path / "twice").exists() and not (tmp_path / "two").exists()


def test_a_broken_run_json_or_line_is_one_line_naming_it(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    fake_runs(src)
    script = load_script("archive_runs")
    (src / "a" / "run.json").write_text("{not json")
    assert script.main([str(src / "a"), "--out", str(tmp_path / "out")]) == 2
    assert "a/run.json: not JSON" in capsys.readouterr().err
    (src / "b" / "episodes.jsonl").write_text('{"metrics": null}\n')
    assert script.main([str(src / "b"), "--out", str(tmp_path / "out")]) == 2
    assert "episodes line 1 names no episode (episode.episode_id)" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_partial_file_and_an_earlier_invocations_lines_are_archived_together(tmp_path):
    """A partial file holding only the newest episodes (lines put back by hand, session
    23) beside an earlier invocation's episodes.jsonl: both are archived, once each."""
    src, out = tmp_path / "src", tmp_path / "out"
    src.mkdir()
    fake_runs(src)
    first, second = (src / "a" / "episodes.jsonl").read_text().splitlines()
    (src / "a" / "episodes.jsonl").write_text(first + "\n")
    (src / "a" / "episodes.partial.jsonl").write_text(first + "\n" + second + "\n")
    assert load_script("archive_runs").main([str(src / "a"), "--out", str(out / "1"),
                                             "--partial"]) == 0
    (src / "a" / "episodes.partial.jsonl").write_text(second + "\n")
    assert load_script("archive_runs").main([str(src / "a"), "--out", str(out / "2"),
                                             "--partial"]) == 0
    for n in ("1", "2"):
        rows = (out / n / "a" / "episodes.jsonl").read_text().splitlines()
        assert [json.loads(r)["episode"]["episode_id"] for r in rows] == ["e0", "e1"]
