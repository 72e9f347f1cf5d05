"""TextInstanceNav end to end (issue 25): ``hsgnav eval`` on a TextNav episode through
every service, with the offline backend and with the fake OpenAI server; the agent parses
the text, verifies the instance before it stops and reports it."""

from __future__ import annotations

import json
import shutil

import pytest

from hsgnav.cli import main
from hsgnav.episodes import load_episodes
from tests.conftest import DATA


@pytest.fixture
def textnav_episode(tmp_path, monkeypatch):
    """The example scene, its TextNav episode alone, and small frames for the sim."""
    monkeypatch.setenv("HSGNAV_SIM__WIDTH_PX", "160")
    monkeypatch.setenv("HSGNAV_SIM__HEIGHT_PX", "120")
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(DATA / "two_rooms.scene.json", scenes)
    raw = json.loads((DATA / "two_rooms.episodes.json").read_text())
    raw["episodes"] = [e for e in raw["episodes"] if e["task"] == "textnav"]
    assert len(raw["episodes"]) == 1
    path = tmp_path / "textnav.episodes.json"
    path.write_text(json.dumps(raw))
    assert load_episodes(path)[0].instance_text
    return path, scenes


def _eval(path, scenes, out, *runs) -> list[dict]:
    args = ["eval", "--episodes", str(path), "--scenes", str(scenes), "--out", str(out),
            "--no-progress", "--no-pictures", "--no-report", "--max-steps", "300",
            "--detector", "perfect"]
    for run in runs:
        args += ["--run", run]
    assert main(args) == 0
    return [json.loads(line) for run in runs
            for line in (out / run.split("=")[0] / "episodes.jsonl").read_text().splitlines()]


def test_a_textnav_episode_is_verified_before_the_stop_with_the_offline_backend(
        tmp_path, textnav_episode):
    path, scenes = textnav_episode
    rows = _eval(path, scenes, tmp_path / "out", "fbe=fbe",
                 "fbe_noverify=fbe:instance.verify=false")
    verified, free = rows
    assert verified["metrics"]["success"] and free["metrics"]["success"]
    assert verified["planner"]["instance"]["verified"] >= 1
    assert verified["planner"]["decisions"].get("verify", 0) >= 1   # held for the verdict
    assert "verify" not in free["planner"]["decisions"] and not free["planner"]["instance"]


def test_a_textnav_episode_runs_against_an_openai_compatible_server(tmp_path,
                                                                    textnav_episode):
    from tests.fake_openai import FakeOpenAI

    path, scenes = textnav_episode
    with FakeOpenAI() as server:
        keys = (f"vlm_gateway.backend=openai,vlm_gateway.openai.base_url={server.base_url},"
                f"vlm_gateway.cache_path={tmp_path / 'cache.sqlite'}")
        (row,) = _eval(path, scenes, tmp_path / "out", f"fbe=fbe:{keys}")
        asked = [r.path for r in server.requests]
    assert row["metrics"]["success"], row["metrics"]
    assert row["planner"]["instance"].get("verified", 0) >= 1
    assert asked                                   # the parse and the verdict went there


@pytest.mark.parametrize("agent", ["fbe", "hsg"])
def test_the_described_bed_is_found_past_a_nearer_bed_of_another_colour(tmp_path,
                                                                         monkeypatch, agent):
    """issue 25's acceptance: two beds in two bedrooms; the text names the farther one by
    its colour and its neighbour. The agent succeeds only at that one (the sim measures
    success at the described instance alone): with the check before the stop it passes the
    nearer bed over (its mapped colour contradicts the text) or rejects it, and goes on;
    without it, it stops there."""
    monkeypatch.setenv("HSGNAV_SIM__WIDTH_PX", "160")
    monkeypatch.setenv("HSGNAV_SIM__HEIGHT_PX", "120")
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(DATA / "textnav_two_beds.scene.json", scenes)
    path = DATA / "textnav_two_beds.episodes.json"
    episodes = load_episodes(path)
    assert all(e.info["distractor_d0_m"] < e.info["geodesic_distance_m"] for e in episodes)
    rows = _eval(path, scenes, tmp_path / "out", f"{agent}={agent}",
                 f"{agent}_nv={agent}:instance.verify=false")
    verified, unverified = rows[:2], rows[2:]
    for row in verified:
        assert row["metrics"]["success"], (row["episode"]["episode_id"], row["metrics"])
        instance = row["planner"]["instance"]     # the nearer bed: its colour, as mapped,
        assert instance.get("rejected", 0) + instance.get("passed_over", 0) >= 1  # or judged
        assert row["planner"]["instance"].get("verified", 0) >= 1
    for row in unverified:    # no check: the first bed it reaches, the nearer, wrong one
        assert not row["metrics"]["success"] and row["metrics"]["end_reason"] == "stop"
        assert row["metrics"]["wrong_instance"]       # the sim names it: the other bed
    assert not any(row["metrics"]["wrong_instance"] for row in verified)
