"""A service SIGKILLed mid-episode: the evaluation restarts the pipeline and runs the
episode again, to the clean run's result (issue 26; benchmarks/bench_restarts.py, whose
every-service figures are in docs/journal/2026-12-24-s20-fuzz-restarts.md)."""

from __future__ import annotations

import json

from benchmarks import bench_restarts


def test_an_episode_whose_mapper_is_killed_ends_as_without_the_kill(tmp_path):
    # 0.3 s after the episode's first map: CI's quicker machine had walked all 50 steps
    # 1.5 s in (the fault then interrupted nothing; the report now says so)
    code = bench_restarts.main(["--episodes", "1", "--faults", "mapper", "--max-steps", "50",
                                "--after-s", "0.3", "--frame", "160x120", "--out", str(tmp_path)])
    report = (tmp_path / "restarts.md").read_text()
    assert code == 0, report
    assert "mapper (pid" in report and "1 of 1 episodes with the same metrics" in report
    assert "1 of 1 faults sent interrupted their episode" in report
    (line,) = (tmp_path / "faulted" / "hsg" / "episodes.jsonl").read_text().splitlines()
    assert json.loads(line)["interrupted"] == ["mapper exited (-9)"]


def test_the_compose_runner_reruns_an_episode_whose_planner_died(tmp_path):
    """``hsgnav run`` against services it does not own (compose's, a launch's): the planner
    SIGKILLed mid-episode and brought back as compose's restart policy would, the runner
    notices the silence, waits for it and runs the episode again, to the same result."""
    import asyncio
    import os
    import subprocess
    import sys

    from hsgnav.contracts.registry import channel
    from hsgnav.datasets import prepare_demo
    from hsgnav.launcher import LocalLauncher
    from hsgnav.runtime.config import ServiceConfig, load_config
    from hsgnav.runtime.node import Node

    data = tmp_path / "data"
    episodes = prepare_demo(data, houses=1, per_house=1)
    env = {"HSGNAV_PLANNER__AGENT": "oracle", "HSGNAV_SIM__SCENES_DIR": str(data / "scenes"),
           "HSGNAV_SIM__WIDTH_PX": "160", "HSGNAV_SIM__HEIGHT_PX": "120"}

    async def at_step(client: dict[str, str], step: int) -> None:
        config = load_config(ServiceConfig, "runner", environ={**os.environ, **client})
        node = await Node.open(config.zenoh, config.robot)
        frames = node.subscribe(channel("sim.observation"))
        try:
            frame = await frames.get(timeout_s=120.0)
            while frame.step < step:
                frame = await frames.get(timeout_s=120.0)
        finally:
            await node.close()

    with LocalLauncher(["router", "sim", "planner"], data_dir=tmp_path,
                       extra_env=env) as launcher:
        client = launcher.client_env()
        runner = subprocess.Popen(
            [sys.executable, "-m", "hsgnav", "run", "--data", str(data), "--episodes",
             str(episodes), "--agent", "oracle", "--max-steps", "300"],
            env={**os.environ, **client}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True)
        asyncio.run(at_step(client, 5))              # 5 of the oracle's 62 steps
        launcher.processes["planner"].kill()
        launcher.processes["planner"].wait()
        launcher.restart("planner")                  # compose: restart: unless-stopped
        out, err = runner.communicate(timeout=300)
    assert runner.returncode == 0, out + err
    (line,) = (data / "results" / "oracle" / "episodes.jsonl").read_text().splitlines()
    row = json.loads(line)
    assert row["interrupted"] and "planner" in row["interrupted"][0], row["interrupted"]
    assert row["metrics"]["success"] and row["metrics"]["steps"] > 10


def test_what_went_wrong_at_the_gateway_in_an_episode_is_said_at_once():
    """issue 27: a model server that fails shows on the console after the episode, not
    only in report.md."""
    from hsgnav.contracts.messages import GatewayStats, ProcedureStats
    from hsgnav.supervise import gateway_errors, gateway_news

    def stats(errors: dict[str, int], breaker: str = "closed") -> GatewayStats:
        proc = ProcedureStats(requests=10, answered=10, cache_hits=0, errors=errors,
                              latency_p50_ms=1.0, latency_p90_ms=1.0, latency_p99_ms=1.0)
        return GatewayStats(queue_depth=0, in_flight=0, max_queue=32, cache_hit_rate=0.0,
                            cache_entries=0, procedures={"prior": proc, "caption": proc},
                            backends={"openai": breaker}, routes={"prior": "openai"})
    quiet = stats({})
    assert gateway_news({}, quiet) is None
    failing = stats({"unavailable": 3})
    assert gateway_errors(failing) == {"unavailable": 6}          # two procedures
    assert gateway_news({}, failing) == "6 answers were errors (unavailable 6)"
    assert gateway_news({"unavailable": 6}, failing) is None       # nothing new
    assert gateway_news({"unavailable": 6}, stats({"unavailable": 4}, "open")) == \
        "2 answers were errors (unavailable 2); the openai backend's breaker is open"


def test_a_restarted_gateways_errors_are_reported_from_its_own_zero():
    """The new gateway of a restarted pipeline counts from 0: its 4 errors are news, not
    hidden behind the 6 of the gateway before it."""
    from hsgnav.contracts.messages import GatewayStats, ProcedureStats
    from hsgnav.supervise import GatewayErrorsSeen

    def stats(errors: dict[str, int]) -> GatewayStats:
        proc = ProcedureStats(requests=10, answered=10, cache_hits=0, errors=errors,
                              latency_p50_ms=1.0, latency_p90_ms=1.0, latency_p99_ms=1.0)
        return GatewayStats(queue_depth=0, in_flight=0, max_queue=32, cache_hit_rate=0.0,
                            cache_entries=0, procedures={"prior": proc},
                            backends={"openai": "closed"}, routes={"prior": "openai"})
    seen = GatewayErrorsSeen()
    assert seen.news(stats({"timeout": 6})) == "6 answers were errors (timeout 6)"
    assert seen.news(stats({"timeout": 6})) is None                 # the next episode: quiet
    seen.restarted()
    assert seen.news(stats({"timeout": 4})) == "4 answers were errors (timeout 4)"
    assert seen.news(stats({"timeout": 5})) == "1 answer was an error (timeout 1)"
