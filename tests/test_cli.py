"""The ``hsgnav`` command: seeded data is reproducible, eval writes its tables."""

from __future__ import annotations

import json
import shutil

import pytest

from hsgnav.cli import main
from hsgnav.episodes import load_episodes
from hsgnav.eval_runs import load_run
from hsgnav.provenance import code_version, environment
from tests.conftest import DATA


def _generate(out, seed: int) -> None:
    assert main(["scenes", "generate", "--count", "4", "--seed", str(seed),
                 "--out", str(out / "scenes")]) == 0
    assert main(["episodes", "generate", "--scenes", str(out / "scenes"), "--per-scene", "6",
                 "--seed", str(seed), "--out", str(out / "episodes.json.gz")]) == 0


def test_same_seed_gives_byte_identical_houses_and_episodes(tmp_path):
    _generate(tmp_path / "a", 11)
    _generate(tmp_path / "b", 11)
    assert main(["scenes", "generate", "--count", "1", "--seed", "12",    # another seed
                 "--out", str(tmp_path / "c")]) == 0
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.*"))
    assert len(files) == 5
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()
    assert (tmp_path / "a" / "scenes" / "house_0000.scene.json").read_bytes() != \
        (tmp_path / "c" / "house_0000.scene.json").read_bytes()
    episodes = load_episodes(tmp_path / "a" / "episodes.json.gz")
    assert len(episodes) == 24
    long_share = sum(e.info["geodesic_distance_m"] > 10 for e in episodes) / len(episodes)
    assert long_share >= 1 / 3


def test_scenes_generate_takes_a_house_size_and_refuses_a_bad_one(tmp_path, capsys):
    assert main(["scenes", "generate", "--count", "1", "--seed", "3", "--rooms", "14-16",
                 "--area-m2", "220-300", "--out", str(tmp_path)]) == 0
    scene = json.loads((tmp_path / "house_0000.scene.json").read_text())
    assert 14 <= len(scene["rooms"]) <= 16
    assert main(["scenes", "generate", "--count", "1", "--seed", "3", "--rooms", "9-5",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "rooms must be" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
    with pytest.raises(SystemExit):
        main(["scenes", "generate", "--count", "1", "--seed", "3", "--rooms", "many",
              "--out", str(tmp_path)])


def test_episodes_generate_takes_a_d0_floor_and_refuses_an_impossible_one(tmp_path, capsys):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(DATA / "two_rooms.scene.json", scenes)
    out = tmp_path / "far.json"
    assert main(["episodes", "generate", "--scenes", str(scenes), "--per-scene", "4",
                 "--min-d0-m", "3", "--out", str(out)]) == 0
    episodes = load_episodes(out)
    assert len(episodes) == 4
    assert all(e.info["geodesic_distance_m"] >= 3.0 for e in episodes)
    capsys.readouterr()
    # the two rooms are a few metres across: no start is 50 m from a target
    none = tmp_path / "none.json"
    assert main(["episodes", "generate", "--scenes", str(scenes), "--min-d0-m", "50",
                 "--out", str(none)]) == 2
    err = capsys.readouterr().err
    assert "two_rooms: no start with d0 >= 50.0 m" in err and "no episodes" in err
    assert not none.exists()
    assert main(["episodes", "generate", "--scenes", str(scenes), "--min-d0-m", "0.2",
                 "--out", str(none)]) == 2
    assert "min_d0_m: must be a finite distance >= 1.0 m" in capsys.readouterr().err
    assert not none.exists()


def test_episodes_generate_extends_a_set_that_its_runs_resume_on(tmp_path, capsys):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(DATA / "two_rooms.scene.json", scenes)
    first, more = tmp_path / "first.json", tmp_path / "more.json.gz"
    assert main(["episodes", "generate", "--scenes", str(scenes), "--per-scene", "3",
                 "--seed", "1", "--out", str(first)]) == 0
    assert main(["episodes", "generate", "--scenes", str(scenes), "--per-scene", "3",
                 "--seed", "2", "--extend", str(first), "--out", str(more)]) == 0
    old, both = load_episodes(first), load_episodes(more)
    assert [e.to_dict() for e in both[:3]] == [e.to_dict() for e in old]
    assert [e.episode_id for e in both] == [f"two_rooms_ep{i:03d}" for i in range(6)]
    # the new ones are seed 2's own draws, only numbered on
    alone = tmp_path / "alone.json"
    assert main(["episodes", "generate", "--scenes", str(scenes), "--per-scene", "3",
                 "--seed", "2", "--out", str(alone)]) == 0
    assert ([dict(e.to_dict(), episode_id=None) for e in load_episodes(alone)]
            == [dict(e.to_dict(), episode_id=None) for e in both[3:]])
    capsys.readouterr()
    # FILE's own seed draws only what it has: refused, nothing written
    same = tmp_path / "same.json"
    assert main(["episodes", "generate", "--scenes", str(scenes), "--per-scene", "3",
                 "--seed", "1", "--extend", str(first), "--out", str(same)]) == 2
    err = capsys.readouterr().err
    assert "3 drawn episode(s) already in" in err and "give another seed" in err
    assert not same.exists()
    assert main(["episodes", "generate", "--scenes", str(scenes), "--seed", "2",
                 "--extend", str(tmp_path / "missing.json"), "--out", str(same)]) == 2
    assert "missing.json" in capsys.readouterr().err
    assert not same.exists()


def test_scenes_show_writes_a_png(tmp_path):
    out = tmp_path / "two_rooms.png"
    assert main(["scenes", "show", str(DATA / "two_rooms.scene.json"), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def two_rooms_scenes(tmp_path, monkeypatch):
    """A scenes folder with the example scene, and small frames for the sim."""
    monkeypatch.setenv("HSGNAV_SIM__WIDTH_PX", "160")
    monkeypatch.setenv("HSGNAV_SIM__HEIGHT_PX", "120")
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(DATA / "two_rooms.scene.json", scenes)
    return scenes


def test_eval_runs_the_example_episodes_through_the_services(tmp_path, two_rooms_scenes,
                                                             capsys):
    """From an experiment file (issue 27), the options given replacing its values."""
    scenes = two_rooms_scenes
    exp = tmp_path / "exp.yaml"
    exp.write_text(f"episodes: {DATA / 'two_rooms.episodes.json'}\nscenes: {scenes}\n"
                   "runs: [fbe]\nout: elsewhere\nsettings: {sim.hfov_deg: 78}\n")
    code = main(["eval", "--config", str(exp), "--agent", "oracle", "--out",
                 str(tmp_path / "out"), "--no-progress", "--set", "sim.hfov_deg=79.0"])
    assert code == 0
    meta = json.loads((tmp_path / "out" / "oracle" / "run.json").read_text())
    assert meta["experiment"]["runs"] == ["oracle"] and meta["experiment"]["progress"] is False
    assert meta["experiment"]["settings"] == {"sim.hfov_deg": "79.0"}
    assert meta["environment_settings"]["HSGNAV_SIM__HFOV_DEG"] == "79.0"
    lines = (tmp_path / "out" / "oracle" / "episodes.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    assert [r["episode"]["episode_id"] for r in rows] == ["e0", "e1"]
    assert all(r["metrics"]["success"] for r in rows)
    summary = json.loads((tmp_path / "out" / "oracle" / "summary.json").read_text())
    assert summary["overall"]["SR"]["mean"] == 1.0 and summary["errors"] == 0
    assert "| oracle | all" in capsys.readouterr().out


def test_two_runs_of_the_hsg_agent_give_identical_episodes_and_one_report(tmp_path,
                                                                          monkeypatch):
    """The issue's determinism check, through all five services: same seed, same results."""
    from hsgnav.datasets import prepare_demo

    monkeypatch.setenv("HSGNAV_SIM__WIDTH_PX", "160")
    monkeypatch.setenv("HSGNAV_SIM__HEIGHT_PX", "120")
    episodes = prepare_demo(tmp_path / "data")
    out = tmp_path / "out"
    code = main(["eval", "--episodes", str(episodes), "--scenes", str(tmp_path / "data" / "scenes"),
                 "--run", "a=hsg", "--run", "b=hsg", "--limit", "1", "--max-steps", "120",
                 "--out", str(out), "--no-progress", "--no-pictures"])
    assert code == 0

    def metrics(name):
        rows = [json.loads(line) for line in (out / name / "episodes.jsonl").open()]
        return [{k: v for k, v in r["metrics"].items() if k != "episode_uid"} for r in rows]

    first, second = metrics("a"), metrics("b")
    assert len(first) == 1 and first == second
    assert sum(m["steps"] for m in first) > 20        # it did explore
    meta = json.loads((out / "a" / "run.json").read_text())
    assert meta["agent"] == "hsg"
    assert meta["commit"] == code_version()          # which code made these numbers
    assert meta["environment"]["numpy"] == environment()["numpy"]  # and which libraries
    # Every service's counters, and none of the events that would make a run load-dependent.
    counters = meta["service_counters"]
    assert set(counters) == {"sim", "mapper", "vlm_gateway", "hsg", "planner"}
    decided = sum(n for k, n in counters["planner"].items() if k.startswith("planner.reason."))
    assert decided == sum(m["steps"] for m in first)
    assert load_run(out / "a").irregular() == {}
    log = (out / "logs" / "a" / "w0" / "planner.log").read_text()
    assert "choices {'visit_" in log        # the hsg choices of each episode, by kind
    report = (out / "report.md").read_text()
    assert "| a " in report and "| b " in report
    assert "## Irregular service events" in report
    assert (out / "table1.png").is_file()


def test_a_resumed_run_keeps_the_episodes_it_finished(tmp_path, two_rooms_scenes, capsys):
    scenes = two_rooms_scenes
    args = ["eval", "--episodes", str(DATA / "two_rooms.episodes.json"), "--scenes",
            str(scenes), "--run", "oracle", "--out", str(tmp_path / "out"), "--no-progress",
            "--no-pictures", "--no-report"]
    assert main([*args, "--limit", "1"]) == 0
    run_dir = tmp_path / "out" / "oracle"
    first = (run_dir / "episodes.jsonl").read_text()
    assert not (run_dir / "episodes.partial.jsonl").exists()
    now = json.loads((run_dir / "run.json").read_text())["commit"]
    assert json.loads(first)["commit"] == now                   # each line names its code
    # A run killed midway: its partial file holds e0 and half a line. Its e0 line predates
    # lines naming their commit, so it takes the earlier run.json's.
    (run_dir / "episodes.jsonl").unlink()
    old = {k: v for k, v in json.loads(first).items() if k != "commit"}
    (run_dir / "episodes.partial.jsonl").write_text(
        json.dumps(old, sort_keys=True) + "\n" + '{"agent": "oracle", "epi')
    meta = json.loads((run_dir / "run.json").read_text())
    (run_dir / "run.json").write_text(json.dumps({**meta, "commit": "0123456789ab"}))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0
    assert "1 of 2 episodes kept" in capsys.readouterr().out
    rows = [json.loads(line) for line in (run_dir / "episodes.jsonl").read_text().splitlines()]
    assert [r["episode"]["episode_id"] for r in rows] == ["e0", "e1"]
    assert rows[0] == {**old, "commit": "0123456789ab"}          # kept as it was
    assert rows[1]["commit"] == now
    for row in rows:              # the planner's typed account travels with the metrics
        assert row["planner"]["agent"] == "oracle"
        assert row["planner"]["decisions"] == {"oracle": row["metrics"]["steps"]}
    assert all(r["metrics"]["success"] for r in rows)
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["episodes_wall_s"] == pytest.approx(sum(r["wall_s"] for r in rows), abs=0.1)
    assert meta["commit"] == now
    assert meta["episode_commits"] == dict(sorted({"0123456789ab": 1, now: 1}.items()))
    assert load_run(run_dir).episode_commits == meta["episode_commits"]
    # a --resume with nothing left to run keeps the counters, workers and wall time of the
    # invocation that ran
    counters = meta["service_counters"]
    assert counters.get("planner") and meta["workers"] == 1 and meta["wall_s"] > 0
    assert main([*args, "--resume"]) == 0
    again = json.loads((run_dir / "run.json").read_text())
    assert again["service_counters"] == counters
    assert (again["workers"], again["wall_s"]) == (meta["workers"], meta["wall_s"])


def test_a_run_stopped_in_its_first_invocation_can_be_archived_and_resumed(
        tmp_path, two_rooms_scenes, monkeypatch):
    """A run writes a provisional run.json at its start (session 26: lanes stopped before
    their first run.json could not be archived, and were lost with the machine)."""
    import hsgnav.evaluation as evaluation
    from benchmarks.archive_runs import archive

    def stopped(self):   # the machine goes away before the first episode ends
        raise KeyboardInterrupt

    args = ["eval", "--episodes", str(DATA / "two_rooms.episodes.json"), "--scenes",
            str(two_rooms_scenes), "--run", "oracle", "--out", str(tmp_path / "out"),
            "--no-progress", "--no-pictures", "--no-report"]
    run_dir = tmp_path / "out" / "oracle"
    with monkeypatch.context() as patch:
        patch.setattr(evaluation.Pipeline, "start", stopped)
        with pytest.raises(KeyboardInterrupt):
            main(args)
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["provisional"] is True and meta["agent"] == "oracle"
    assert "service_counters" not in meta and "wall_s" not in meta
    assert meta["commit"] == evaluation.code_version()
    assert archive([run_dir], tmp_path / "kept", partial=True)   # nothing finished yet
    assert main([*args, "--resume"]) == 0
    meta = json.loads((run_dir / "run.json").read_text())
    assert "provisional" not in meta and meta["service_counters"].get("planner")


def test_the_demo_describes_every_agent():
    """``hsgnav demo --agents`` offers each agent of the registry, with its line."""
    from hsgnav.cli import build_parser, demo_description
    from services.planner.registry import AGENTS

    for name, spec in AGENTS.items():
        assert demo_description(name).startswith(spec.description)
        assert "planner processes" in demo_description(name)
    parser = build_parser()
    assert parser.parse_args(["demo", "--agents", *AGENTS]).agents == list(AGENTS)
    assert build_parser().parse_args(["demo"]).agents == ["hsg", "fbe", "oracle"]


def test_a_resume_with_a_smaller_limit_sets_the_rest_aside_and_loses_nothing(
        tmp_path, two_rooms_scenes, capsys):
    """A --resume --limit 1 after 2 finished episodes: the run's files hold 1, the other
    waits in episodes.beyond.jsonl, and the next --resume keeps both (it ran them before
    and lost them: session 19, Table 1's slices)."""
    args = ["eval", "--episodes", str(DATA / "two_rooms.episodes.json"), "--scenes",
            str(two_rooms_scenes), "--run", "oracle", "--out", str(tmp_path / "out"),
            "--no-progress", "--no-pictures", "--no-report"]
    assert main(args) == 0
    run_dir = tmp_path / "out" / "oracle"
    assert main([*args, "--resume", "--limit", "1"]) == 0
    assert len((run_dir / "episodes.jsonl").read_text().splitlines()) == 1
    aside = [json.loads(line) for line in (run_dir / "episodes.beyond.jsonl").read_text()
             .splitlines()]
    assert [a["episode"]["episode_id"] for a in aside] == ["e1"]
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0
    assert "2 of 2 episodes kept" in capsys.readouterr().out
    assert len((run_dir / "episodes.jsonl").read_text().splitlines()) == 2


@pytest.mark.parametrize("argv, option", [
    (["eval", "--workers", "0", "--episodes", "e", "--scenes", "s"], "--workers"),
    (["eval", "--workers", "-1", "--episodes", "e", "--scenes", "s"], "--workers"),
    (["scenes", "generate", "--count", "0", "--out", "x"], "--count"),
    (["episodes", "generate", "--per-scene", "0", "--scenes", "s", "--out", "x"],
     "--per-scene"),
    (["eval", "--limit", "0", "--episodes", "e", "--scenes", "s"], "--limit"),
])
def test_a_count_below_one_is_refused_before_anything_starts(argv, option, capsys):
    """issue 27: --workers 0 and -1 ran one worker, --count 0 wrote nothing with exit 0."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert f"argument {option}: must be at least 1" in capsys.readouterr().err


def test_bad_input_files_are_one_line_and_exit_2_before_anything_starts(tmp_path, capsys):
    """issue 27: a missing file, a scene the episodes name but the folder lacks, a field
    error or an unknown field in a scene or episode file, a run key the agent never reads
    and a bad experiment file gave tracebacks, started every service first, or passed."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(DATA / "two_rooms.scene.json", scenes)
    episodes = json.loads((DATA / "two_rooms.episodes.json").read_text())
    episodes["episodes"][0]["scene_id"] = "nowhere"
    absent = tmp_path / "absent.json"
    absent.write_text(json.dumps(episodes))
    bad = tmp_path / "bad"
    bad.mkdir()
    scene = json.loads((DATA / "two_rooms.scene.json").read_text())
    scene["wall_height_m"] = "tall"
    (bad / "two_rooms.scene.json").write_text(json.dumps(scene))
    ok_episodes = str(DATA / "two_rooms.episodes.json")
    ok = ["--episodes", ok_episodes, "--scenes", str(scenes)]
    typo = tmp_path / "typo"
    typo.mkdir()
    scene = json.loads((DATA / "two_rooms.scene.json").read_text())
    scene["objects"][0]["yaw_deg"] = 90
    (typo / "two_rooms.scene.json").write_text(json.dumps(scene))
    typo_episodes = tmp_path / "typo.episodes.json"
    episodes = json.loads((DATA / "two_rooms.episodes.json").read_text())
    episodes["episodes"][0]["goal"] = "bed"
    typo_episodes.write_text(json.dumps(episodes))
    bad_exp = tmp_path / "bad.yaml"
    bad_exp.write_text(f"episodes: {ok_episodes}\nscenes: {scenes}\nwrkers: 2\n")
    cases = [
        (["eval", "--episodes", str(tmp_path / "none.json"), "--scenes", str(scenes)],
         "No such file or directory"),
        (["eval", "--episodes", str(absent), "--scenes", str(scenes)],
         "no scene file for nowhere"),
        (["eval", "--episodes", ok_episodes, "--scenes", str(tmp_path / "no")],
         "no scenes folder"),
        (["eval", "--episodes", ok_episodes, "--scenes", str(bad)], "field 'wall_height_m'"),
        (["scenes", "show", str(tmp_path / "none.scene.json")], "No such file or directory"),
        # unknown fields, refused as the formats say (a typo was silently ignored)
        (["eval", "--episodes", ok_episodes, "--scenes", str(typo)],
         "field 'objects[0].yaw_deg': unknown field"),
        (["scenes", "show", str(typo / "two_rooms.scene.json")], "unknown field"),
        (["eval", "--episodes", str(typo_episodes), "--scenes", str(scenes)],
         "field 'episodes[0].goal': unknown field"),
        # run options the agent never reads (x=fbe:horizon=2 was run and labelled)
        (["eval", *ok, "--run", "x=fbe:horizon=2"], "agent 'fbe' has no such key"),
        (["eval", *ok, "--run", "x=fbe:planner.hsg.horizon=2"],
         "agent 'fbe' does not read the hsg settings"),
        (["eval", *ok, "--run", "x=fbe:hsg.update_every=2"], "agent 'fbe' runs no hsg"),
        (["eval", *ok, "--run", "x=fbe:sim.no_such_key=2"], "no_such_key"),
        # the experiment file and its command-line forms
        (["eval", "--config", str(tmp_path / "none.yaml")], "No such file or directory"),
        (["eval", "--config", str(bad_exp)], "unknown field `wrkers`"),
        (["eval", "--scenes", str(scenes)], "missing required field `episodes`"),
        (["eval", *ok, "--set", "sim.width_px"], "--set 'sim.width_px': expected"),
        (["eval", *ok, "--set", "width_px=3"], "settings: 'width_px' is not SERVICE.KEY"),
        (["eval", *ok, "--set", "hsg.no_such_key=3"], "no_such_key"),   # no run has hsg
        (["eval", *ok, "--episode-id", "e9"], "no episode e9"),
    ]
    for argv, says in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], (argv, err)


def test_a_services_help_lists_every_key_with_its_variable_and_default(capsys):
    """issue 27: a service's --help listed no keys."""
    from hsgnav.runtime.config import load_config
    from services import config_type

    with pytest.raises(SystemExit) as exit_:
        main(["sim", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "HSGNAV_SIM__WIDTH_PX" in out and "HSGNAV_ZENOH__CONNECT" in out
    rows = dict(line.split(None, 1) for line in out.split("keys (variable, default):\n")[1]
                .splitlines())
    assert rows["HSGNAV_SIM__WIDTH_PX"].strip() == "640"
    # each variable it names is one the service reads
    config = load_config(config_type("sim"), "sim",
                         environ={var: "1" for var in rows if "WIDTH" in var or "HEIGHT" in var})
    assert config.width_px == 1


def test_a_backend_whose_extra_is_missing_is_refused_when_the_config_loads(monkeypatch):
    """issue 27: optional extras present for the settings that need them, checked before
    any process starts (like hsg.recording without rerun-sdk)."""
    import importlib.util

    from hsgnav.run_spec import RunSpecError, check_run, parse_run

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "sentence_transformers"
                        else real(name, *a))
    with pytest.raises(RunSpecError, match="needs the minilm extra"):
        check_run(parse_run("m=hsg:prior=minilm"), {})
    check_run(parse_run("hsg"), {})            # the offline backend needs nothing
