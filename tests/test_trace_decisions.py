"""``benchmarks/trace/sitecustomize.py``: one JSON line per decision, only when asked."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from services.planner.follower import FollowerSettings, FrontierFollower
from tests.test_planner_fbe import fbe_agent, narrow_door

ROOT = Path(__file__).resolve().parents[1]


def _load(monkeypatch, folder):
    if folder is None:
        monkeypatch.delenv("PLANNER_TRACE_DIR", raising=False)
    else:
        monkeypatch.setenv("PLANNER_TRACE_DIR", str(folder))
    monkeypatch.setattr(FrontierFollower, "act", FrontierFollower.act)  # undone after
    spec = importlib.util.spec_from_file_location(
        "trace_sitecustomize", ROOT / "benchmarks" / "trace" / "sitecustomize.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)


def test_each_decision_is_a_line_with_the_followers_state(tmp_path, monkeypatch):
    _load(monkeypatch, tmp_path / "trace")
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0))
    state = narrow_door(1.0, step=20)
    decision = agent.act(state)
    (path,) = (tmp_path / "trace").glob("decisions-*.jsonl")
    (line,) = [json.loads(s) for s in path.read_text().splitlines()]
    assert (line["episode"], line["step"], line["pose"]) == ("e", 20, [4.0, 2.5, 0.0])
    assert (line["action"], line["reason"]) == (decision.action, decision.reason)
    assert line["frontier"] == 1 and line["frontiers"] == 1


def test_without_the_variable_nothing_is_wrapped(monkeypatch):
    act = FrontierFollower.act
    _load(monkeypatch, None)
    assert FrontierFollower.act is act
