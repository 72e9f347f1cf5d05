"""``benchmarks/stand_in.py``: which files a run's code is made of, and whether they changed."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("stand_in", ROOT / "benchmarks" / "stand_in.py")
stand_in = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stand_in)


def test_a_runs_code_is_its_agents_modules_its_services_and_the_harness():
    fbe = set(stand_in.code_files("fbe"))
    assert {"services/planner/fbe.py", "services/planner/follower.py",
            "services/planner/local_planner.py", "services/planner/service.py",
            "services/sim/core.py", "services/mapper/core.py", "hsgnav/runner.py"} <= fbe
    assert not {"services/planner/hsg_agent.py", "services/planner/vlfm.py"} & fbe
    assert not any(f.startswith("services/hsg/") for f in fbe)
    # fbe runs the gateway since TextNav (issue 25): it parses and verifies for every agent
    assert "services/vlm_gateway/service.py" in fbe
    hsg = set(stand_in.code_files("hsg"))
    assert {"services/planner/hsg_agent.py", "services/planner/pouct.py",
            "services/planner/hsg_sim.py", "services/hsg/service.py"} <= hsg
    assert "services/planner/fbe.py" not in hsg and "services/planner/vlfm.py" not in hsg
    oracle = set(stand_in.code_files("oracle"))
    assert "services/planner/oracle.py" in oracle
    assert not any(f.startswith("services/mapper/") for f in oracle)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_a_run_stands_in_only_while_none_of_its_files_changed(tmp_path):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 1\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, check=True,
                            capture_output=True, text=True).stdout.strip()
    assert stand_in.changed(commit, ["a.py"], root=tmp_path) == []
    (tmp_path / "b.py").write_text("y = 2\n")
    assert stand_in.changed(commit, ["a.py"], root=tmp_path) == []     # not its file
    (tmp_path / "a.py").write_text("x = 2\n")
    assert stand_in.changed(commit, ["a.py", "b.py"], root=tmp_path) == ["a.py", "b.py"]


def test_a_run_of_an_unknown_tree_cannot_stand_in(tmp_path, capsys):
    run = tmp_path / "fbe"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"agent": "fbe",
                                              "episode_commits": {"abc123+dirty": 3}}))
    assert stand_in.main([str(run)]) == 1
    out = capsys.readouterr().out
    assert "abc123+dirty: its tree is not known" in out and "must be rerun" in out
    assert stand_in.main([str(tmp_path / "nothing")]) == 2
