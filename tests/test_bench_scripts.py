"""The benchmark scripts' run specs: every ``--run`` of benchmarks/bench_issue23.sh and of
benchmarks/bench_latency.py parses and loads as its processes would (a typo there costs
hours of evaluation); bench_latency's table from its run folders."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hsgnav.run_spec import check_run, parse_run
from hsgnav.runtime.config import load_config
from services.planner.config import PlannerConfig
from services.vlm_gateway.service import GatewayConfig

ROOT = Path(__file__).resolve().parents[1]


def test_every_run_of_bench_issue23_is_a_valid_run_spec():
    text = (ROOT / "benchmarks" / "bench_issue23.sh").read_text()
    text = text.replace("$h.", "planner.hsg.")
    table3 = re.findall(r'--run ([a-z0-9_]+=hsg[^\s"\\]*)', text)
    assert [s.split("=")[0] for s in table3] == [
        "hsg", "no_evidence", "h0", "no_zones", "uniform", "one_ru", "minilm"]
    curve = [f"l{level}h{horizon}=hsg:planner.hsg.levels={level},"
             f"planner.hsg.horizon={horizon}" for level in (1, 2) for horizon in range(6)]
    assert 'runs+=(--run "l${level}h${horizon}=hsg:planner.hsg.levels=$level,' \
        'planner.hsg.horizon=$horizon")' in text
    for spec in [*table3, *curve]:
        check_run(parse_run(spec, "realistic"), dict(os.environ))


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_latency",
                                                  ROOT / "benchmarks" / "bench_latency.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_latency"] = module
    spec.loader.exec_module(module)
    return module


def test_bench_latency_runs_one_eval_per_latency_k_and_agent_with_loadable_settings(
        bench, tmp_path):
    latencies = bench.parse_latencies("0,0.5,2,5")
    runs = bench.build_runs(latencies, ["hsg", "greedy-semantic"], out=tmp_path,
                            period_s=0.5, k0=True, slots=8)
    expected = [(lat, k, agent) for lat in latencies
                for k in dict.fromkeys([math.ceil(lat / 0.5), 0])
                for agent in ("hsg", "greedy-semantic")]
    assert [(r.latency_s, r.k, r.agent) for r in runs] == expected
    assert [r.k for r in runs if r.agent == "hsg"] == [0, 1, 0, 4, 0, 10, 0]
    assert len({r.run_dir for r in runs}) == len(runs)
    assert runs[2].run_dir == tmp_path / "L0.5_k1" / "hsg"
    url = "http://127.0.0.1:8123/v1"
    cache_paths = set()
    for run in runs:
        spec = parse_run(bench.run_spec_text(run, url), "realistic")
        assert spec.name == run.agent and spec.agent == run.agent
        env = {**os.environ, **bench.FRAME_ENV}
        check_run(spec, env)               # every service of the agent loads these keys
        env.update(spec.env())
        gateway = load_config(GatewayConfig, "vlm_gateway", environ=env)
        assert gateway.backend == "openai" and gateway.openai.base_url == url
        assert gateway.openai.max_concurrency == 8
        assert gateway.answer_latency_steps == run.k
        assert (ROOT / gateway.cache_path).parent == run.run_dir.resolve()
        cache_paths.add(gateway.cache_path)
        planner = load_config(PlannerConfig, "planner", environ=env)
        assert planner.answer_latency_steps == run.k
        assert planner.prior_wait_s == max(5.0, 4 * run.latency_s + 5)
        hsg_deadline = max(20.0, 4 * run.latency_s + 5)      # hsg's caption deadline
        assert planner.graph_wait_s == max(PlannerConfig().graph_wait_s, hsg_deadline + 10)
        argv = bench.eval_argv(run, url, episodes=tmp_path / "e.json.gz", scenes=tmp_path,
                               detector="realistic", limit=40, max_steps=500, workers=1)
        assert argv[argv.index("--out") + 1] == str(run.out_dir) and "--resume" in argv
    assert len(cache_paths) == len(runs)   # a fresh cache per run, so per latency
    # under the checkout (where the evals run), relative: no path of this machine in run.json
    inside = bench.build_runs([2.0], ["hsg"], out=ROOT / "runs" / "latency", period_s=0.5)[0]
    argv = bench.eval_argv(inside, url, episodes=ROOT / "runs" / "bench-dev" / "e.json.gz",
                           scenes=ROOT / "runs" / "bench-dev" / "scenes", detector="realistic",
                           limit=40, max_steps=500, workers=1)
    assert [argv[argv.index(o) + 1] for o in ("--episodes", "--scenes", "--out")] == [
        "runs/bench-dev/e.json.gz", "runs/bench-dev/scenes", "runs/latency/L2_k4"]
    assert bench.build_runs([2.0], ["hsg"], out=tmp_path, period_s=0.5, k=3)[0].k == 3
    only = bench.build_runs([2.0], ["hsg"], out=tmp_path, period_s=0.5,
                            procedures=["prior"])[0]
    assert ("vlm_gateway.routes.prior", "openai") in only.settings
    check_run(parse_run(bench.run_spec_text(only, url), "realistic"), dict(os.environ))


def test_bench_latency_with_offline_answers_delays_the_gateway_and_starts_no_server(
        bench, tmp_path):
    runs = bench.build_runs([0.0, 2.0], ["hsg", "greedy-semantic"], out=tmp_path,
                            period_s=0.5, slots=8, answers="offline")
    assert [(r.latency_s, r.k, r.agent) for r in runs] == [
        (0.0, 0, "hsg"), (0.0, 0, "greedy-semantic"), (2.0, 4, "hsg"), (2.0, 4, "greedy-semantic")]
    for run in runs:
        text = bench.run_spec_text(run, "")
        assert "openai" not in text              # neither backend nor URL: nothing over HTTP
        spec = parse_run(text, "realistic")
        env = {**os.environ, **bench.FRAME_ENV}
        check_run(spec, env)
        env.update(spec.env())
        gateway = load_config(GatewayConfig, "vlm_gateway", environ=env)
        assert gateway.backend == "offline"
        assert ("vlm_gateway.delay.slots", "8") in run.settings or run.latency_s == 0
        assert gateway.delay.latency_s == run.latency_s and gateway.answer_latency_steps == run.k
        assert load_config(PlannerConfig, "planner", environ=env).answer_latency_steps == run.k
    with pytest.raises(ValueError, match="--answers"):
        bench.build_runs([0.0], ["hsg"], out=tmp_path, period_s=0.5, answers="real")
    with pytest.raises(ValueError, match="--procedures"):
        bench.build_runs([0.0], ["hsg"], out=tmp_path, period_s=0.5, answers="offline",
                         procedures=["prior"])
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_latency.py"), "--dry-run",
         "--answers", "offline", "--latencies", "2", "--agents", "hsg",
         "--out", str(tmp_path / "o")], capture_output=True, text=True, check=True,
        timeout=120).stdout
    assert "offline answers, no server" in out and "delay.latency_s=2" in out


def test_bench_latency_hang_and_refuse_runs_one_lockstep_run_per_agent_at_k(bench, tmp_path):
    for answers in ("hang", "refuse"):
        runs = bench.build_runs([0.0, 2.0], ["hsg", "greedy-semantic"], out=tmp_path,
                                period_s=0.5, k=4, k0=True, answers=answers)
        assert [(r.k, r.agent, r.run_dir.parent.name) for r in runs] == [
            (4, "hsg", f"{answers}_k4"), (4, "greedy-semantic", f"{answers}_k4")]
        url = "http://127.0.0.1:8123/v1"
        spec = parse_run(bench.run_spec_text(runs[0], url), "realistic")
        env = {**os.environ, **bench.FRAME_ENV}
        check_run(spec, env)
        env.update(spec.env())
        gateway = load_config(GatewayConfig, "vlm_gateway", environ=env)
        assert gateway.backend == "openai" and gateway.openai.base_url == url
        planner = load_config(PlannerConfig, "planner", environ=env)
        assert planner.answer_latency_steps == 4
        assert planner.prior_wait_s == PlannerConfig().prior_wait_s    # the default deadline
        for bad in ({"k": None}, {"k": 0}, {"k": 4, "realtime_hz": 2.0}):
            with pytest.raises(ValueError, match=f"--answers {answers}"):
                bench.build_runs([0.0], ["hsg"], out=tmp_path, period_s=0.5, answers=answers,
                                 **bad)
    import httpx

    from tests.fake_openai import FakeOpenAI, Fault
    with FakeOpenAI(otherwise=Fault.status(400)) as server:
        server.script(Fault.status(503))
        codes = [httpx.post(server.base_url + "/chat/completions", json={}).status_code
                 for _ in range(3)]
    assert codes == [503, 400, 400]          # the script first, then every request refused


def test_bench_latency_refuses_bad_arguments_naming_them(bench, tmp_path):
    for text in ("0,x", "-1", "0,0"):
        with pytest.raises(ValueError, match="--latencies"):
            bench.parse_latencies(text)
    with pytest.raises(ValueError, match="--agents"):
        bench.build_runs([0.0], ["nope"], out=tmp_path, period_s=0.5)
    with pytest.raises(ValueError, match="--agents"):
        bench.build_runs([0.0], ["oracle"], out=tmp_path, period_s=0.5)   # no gateway
    with pytest.raises(ValueError, match="--step-period-s"):
        bench.build_runs([0.5], ["hsg"], out=tmp_path, period_s=0.0)
    assert bench.latency_steps(0.3, 0.1) == 3 and bench.latency_steps(0.0, 0.5) == 0


def test_bench_latency_table_reads_the_run_folders(bench, tmp_path):
    run = bench.build_runs([2.0], ["hsg"], out=tmp_path, period_s=0.5)[0]
    run.run_dir.mkdir(parents=True)
    lines = [{"wall_s": w, "metrics": {"success": s, "spl": p},
              "planner": {"answer_waits": {"priors": n}}}
             for w, s, p, n in ((10.0, True, 0.5, 1), (20.0, False, 0.0, 2),
                                (30.0, True, 0.7, 0))]
    lines.append({"wall_s": 1.0, "metrics": None, "planner": None, "error": "sim died"})
    (run.run_dir / "episodes.jsonl").write_text(
        "".join(json.dumps(line) + "\n" for line in lines) + "{not json\n")
    (run.run_dir / bench.RECORD).write_text(json.dumps({"invocations": [
        {"requests": {"completions": 5}, "service_counters": {
            "hsg": {"hsg.answer_waits": 4},
            "vlm_gateway": {"vlm.prior.deduplicated": 2, "vlm.prior.errors.timeout": 3}}},
        {"requests": {"completions": 2}, "service_counters": {   # a --resume
            "vlm_gateway": {"vlm.caption.deduplicated": 1, "vlm.caption.errors.overloaded": 1,
                            "vlm.prior.errors.timeout": 1}}}]}))
    row = bench.table([run]).splitlines()[2]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells == ["2", "4", "hsg", "3 (+1 failed)", "66.7", "0.400", "20.0", "28.0",
                     "priors 3", "4", "0.0", "3", "overloaded 1, timeout 4", "7"]


def test_bench_latency_in_real_time_sets_realtime_hz_for_every_service_and_no_k(bench,
                                                                               tmp_path):
    runs = bench.build_runs([0.0, 2.0], ["hsg"], out=tmp_path, period_s=0.5, k0=True,
                            realtime_hz=2.0)
    assert [(r.latency_s, r.k, r.run_dir.parent.name) for r in runs] == [
        (0.0, 0, "L0_rt2"), (2.0, 0, "L2_rt2")]
    url = "http://127.0.0.1:8123/v1"
    spec = parse_run(bench.run_spec_text(runs[1], url), "realistic")
    env = {**os.environ, **bench.FRAME_ENV, **spec.env()}
    check_run(spec, env)
    from services.sim.service import SimConfig
    for config, name in ((SimConfig, "sim"), (PlannerConfig, "planner"),
                         (GatewayConfig, "vlm_gateway")):
        loaded = load_config(config, name, environ=env)
        assert loaded.realtime_hz == 2.0 and loaded.answer_latency_steps == 0
    with pytest.raises(ValueError, match="--realtime-hz"):
        bench.build_runs([0.0], ["hsg"], out=tmp_path, period_s=0.5, realtime_hz=-1)


def test_bench_latency_dry_run_prints_every_run_and_runs_nothing(tmp_path):
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_latency.py"), "--dry-run",
         "--latencies", "0,2", "--agents", "hsg", "--k0", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, check=True, timeout=120).stdout
    commands = [line for line in out.splitlines() if " -m hsgnav eval " in line]
    assert len(commands) == 3                      # L0 k0, L2 k4, L2 k0
    assert all(line.startswith("HSGNAV_SIM__WIDTH_PX=320 HSGNAV_SIM__HEIGHT_PX=240 ")
               for line in commands)
    assert [re.search(r"--out (\S+)", line).group(1) for line in commands] == [
        str(tmp_path / "o" / d) for d in ("L0_k0", "L2_k4", "L2_k0")]
    assert not (tmp_path / "o").exists()
