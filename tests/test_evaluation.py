"""``hsgnav eval``'s run specifications and how episodes are dealt to workers."""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

import pytest

from hsgnav import provenance
from hsgnav.episodes.model import Episode
from hsgnav.evaluation import deal_by_scene, long_episodes
from hsgnav.provenance import code_version
from hsgnav.run_spec import RunSpecError, check_model_server, check_run, parse_run


def test_a_run_is_an_agent_with_planner_or_service_keys():
    run = parse_run("h0=hsg:horizon=0,levels=1")
    assert (run.name, run.agent) == ("h0", "hsg")
    assert run.env() == {"HSGNAV_PLANNER__HSG__HORIZON": "0",
                         "HSGNAV_PLANNER__HSG__LEVELS": "1"}
    # a bare key is looked up in the agent's settings groups; a group key names its group
    run = parse_run("g=greedy-semantic:order=tour,follower.squeeze_radius_m=0,seed=3")
    assert run.env() == {"HSGNAV_PLANNER__GREEDY__ORDER": "tour",
                         "HSGNAV_PLANNER__FOLLOWER__SQUEEZE_RADIUS_M": "0",
                         "HSGNAV_PLANNER__SEED": "3"}
    assert parse_run("x=hsg:planner.hsg.horizon=1").env() == {"HSGNAV_PLANNER__HSG__HORIZON": "1"}
    run = parse_run("hsg:prior=minilm,hsg.update_every=5")
    assert run.name == "hsg_noisy_priorminilm_update_every5"
    assert run.env() == {"HSGNAV_VLM_GATEWAY__ROUTES__PRIOR": "minilm",
                         "HSGNAV_HSG__UPDATE_EVERY": "5"}
    assert parse_run("oracle").name == "oracle"
    assert parse_run("fbe", "perfect").name == "fbe_perfect"
    assert parse_run("greedy-semantic").services[-1] == "planner"


@pytest.mark.parametrize("text, words", [
    ("astar", "unknown agent 'astar'"),
    ("fbe:hsg.update_every=5", "agent 'fbe' runs no hsg"),
    ("hsg:horizon", "'horizon' is not KEY=VALUE"),
    ("hsg:camera.fov=3", "unknown service 'camera'"),
    ("fbe:horizon=1", "agent 'fbe' has no such key"),
    ("Bad Name=hsg", "must be lower-case"),
])
def test_a_wrong_run_is_refused_with_what_is_wrong(text, words):
    with pytest.raises(RunSpecError, match=words):
        parse_run(text)


def test_keys_and_values_are_checked_against_the_services_configurations():
    check_run(parse_run("hsg:horizon=2,prior=minilm,hsg.update_every=5"), {})
    with pytest.raises(RunSpecError, match="horizn"):
        check_run(parse_run("hsg:horizn=2"), {})
    with pytest.raises(RunSpecError, match="routes.prior: must be one of .* got 'gpt'"):
        check_run(parse_run("hsg:prior=gpt"), {})   # not a backend: the gateway refuses it


def test_a_configured_model_server_that_does_not_answer_is_refused_before_the_run():
    """issue 27: an unreachable model server showed only in report.md."""
    from hsgnav.launcher import free_port

    url = f"http://127.0.0.1:{free_port()}/v1"      # nothing listens there
    env = {"HSGNAV_VLM_GATEWAY__OPENAI__BASE_URL": url}
    with pytest.raises(RunSpecError, match=f"the model server at {url} does not answer"):
        check_model_server(parse_run("hsg:prior=openai"), env)
    check_model_server(parse_run("hsg"), env)       # the offline backend needs no server


def episode(i: int, scene: str, d0: float = 5.0) -> Episode:
    return Episode(episode_id=f"{scene}_ep{i}", scene_id=scene, task="objectnav",
                   start_position=(0.0, 0.0),
                   start_yaw_rad=0.0, object_category="bed", goal_object_ids=["o1"],
                   info={"geodesic_distance_m": d0})


def test_whole_scenes_go_to_workers_largest_first_in_file_order():
    eps = [episode(i, s) for s, n in (("a", 3), ("b", 1), ("c", 2)) for i in range(n)]
    chunks = deal_by_scene(eps, 2)
    assert [[e.episode_id for e in c] for c in chunks] == [
        ["a_ep0", "a_ep1", "a_ep2"], ["b_ep0", "c_ep0", "c_ep1"]]
    assert deal_by_scene(eps, 8) == [[e for e in eps if e.scene_id == s] for s in "acb"]
    assert [e.episode_id for e in long_episodes([episode(0, "a", 12.0), episode(1, "a")])] \
        == ["a_ep0"]


def test_the_belief_planner_constants_are_run_keys_and_bad_values_are_refused():
    check_run(parse_run("lam1=hsg:lam=1.0,r_succ=20,gamma=0.9,redecide_every=5"), {})
    for bad in ("levels=3", "gamma=0", "lam=-1", "horizon=-1"):
        with pytest.raises(RunSpecError, match="required"):
            check_run(parse_run(f"hsg:{bad}"), {})
    check_run(parse_run("ref=hsg:unexplored_prior=reference"), {})
    with pytest.raises(RunSpecError, match="unexplored_prior: must be one of complement, "
                                           "reference, got 'median'"):
        check_run(parse_run("hsg:unexplored_prior=median"), {})
    check_run(parse_run("gst=greedy-semantic:greedy_order=tour"), {})
    with pytest.raises(RunSpecError, match="order: must be one of nearest, tour, "
                                           "got 'far'"):
        check_run(parse_run("greedy-semantic:greedy_order=far"), {})


def test_environment_names_python_and_the_installed_numeric_packages():
    import numpy
    import scipy

    env = provenance.environment()
    assert env["python"] == platform.python_version()
    assert env["numpy"] == numpy.__version__ and env["scipy"] == scipy.__version__
    assert set(env) <= {"python", "cpu", "blas", *provenance.NUMERIC_PACKAGES}
    assert "openblas" in env.get("blas", "openblas")   # the kernels numpy picked, if known


def test_environment_lists_the_same_blas_whatever_the_caller_imported():
    """OpenCV bundles its own OpenBLAS: loaded or not before the call, the record is one."""
    code = ("import sys, json\n"
            "if sys.argv[1] == 'cv2': import cv2\n"
            "from hsgnav.provenance import environment\n"
            "print(json.dumps(environment().get('blas')))")
    out = [subprocess.run([sys.executable, "-c", code, first], capture_output=True,
                          text=True, check=True).stdout for first in ("cv2", "plain")]
    assert out[0] == out[1]


def test_code_version_is_the_checkouts_commit_or_none(monkeypatch):
    """``run.json``'s ``commit``: the short hash of HEAD (+dirty), None without git."""
    root = Path(provenance.__file__).resolve().parent.parent
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode == 0:
        version = code_version()
        assert version is not None
        assert version.removesuffix("+dirty") == head.stdout.strip()

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(provenance.subprocess, "run", no_git)
    assert code_version() is None


def test_settings_from_the_environment_are_recorded_and_a_resume_must_keep_them(tmp_path,
                                                                                 monkeypatch):
    import json

    from hsgnav.evaluation import check_resume_settings, environment_settings
    from hsgnav.run_spec import RunSpecError

    monkeypatch.chdir(tmp_path)
    env = {"HSGNAV_REALTIME_HZ": "2", "HSGNAV_SIM__WIDTH_PX": "320", "HSGNAV_ROBOT": "r3",
           "HSGNAV_VLM_GATEWAY__CACHE_PATH": str(tmp_path / "c.sqlite"), "PATH": "/bin",
           "HSGNAV_RUNNER__HEARTBEAT_STALE_S": "30"}     # the runner's: changes no episode
    settings = environment_settings(env)
    assert settings == {"HSGNAV_REALTIME_HZ": "2", "HSGNAV_SIM__WIDTH_PX": "320",
                        "HSGNAV_VLM_GATEWAY__CACHE_PATH": "c.sqlite"}
    run_json = tmp_path / "run.json"
    check_resume_settings(run_json, settings)                 # nothing earlier: fine
    run_json.write_text(json.dumps({"commit": "x"}))
    check_resume_settings(run_json, settings)                 # written before they were
    run_json.write_text(json.dumps({"environment_settings": settings}))
    check_resume_settings(run_json, settings)
    with pytest.raises(RunSpecError, match="HSGNAV_REALTIME_HZ is '0' here and was '2'"):
        check_resume_settings(run_json, {**settings, "HSGNAV_REALTIME_HZ": "0"})
    with pytest.raises(RunSpecError, match="HSGNAV_SIM__WIDTH_PX is '\\(unset\\)' here"):
        check_resume_settings(run_json, {"HSGNAV_REALTIME_HZ": "2",
                                         "HSGNAV_VLM_GATEWAY__CACHE_PATH": "c.sqlite"})


def test_the_runner_waits_as_long_as_its_setting_says_before_a_silent_service_is_stuck():
    from hsgnav.runtime.config import ConfigError, load_config
    from hsgnav.runtime.heartbeat import STALE_S
    from hsgnav.supervise import RunnerConfig

    assert load_config(RunnerConfig, "runner", environ={}).heartbeat_stale_s == STALE_S
    config = load_config(RunnerConfig, "runner",
                         environ={"HSGNAV_RUNNER__HEARTBEAT_STALE_S": "30",
                                  "HSGNAV_SIM__WIDTH_PX": "320"})    # another's: ignored
    assert config.heartbeat_stale_s == 30.0
    with pytest.raises(ConfigError, match="heartbeat_stale_s"):
        load_config(RunnerConfig, "runner", environ={"HSGNAV_RUNNER__HEARTBEAT_STALE_S": "0"})


def test_irregular_service_events_show_on_stderr_when_a_run_ends(tmp_path, capsys):
    """issue 27: a model server that failed showed only in report.md."""
    from hsgnav.evaluation import _finish

    spec = parse_run("fbe")
    counters = {"vlm_gateway": {"vlm_gateway.openai.errors": 3, "vlm_gateway.requests": 9},
                "planner": {"planner.prior_wait.late": 0}}
    _finish(spec, [], [], run_dir=tmp_path, scenes_dir=tmp_path, detector="noisy",
            workers=1, max_steps=10, wall_s=0.0, pictures=False, commit=None,
            counters=counters)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vlm_gateway: vlm_gateway.openai.errors 3" in err[0]
    assert "requests" not in err[0] and "late" not in err[0]
