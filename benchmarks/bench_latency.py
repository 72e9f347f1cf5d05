"""Language-model latency off the control loop (issue 24, point 5): SR / SPL and wall time
per episode against a server of fixed latency, lockstep with deterministic arrival, or in
real time.

For each latency L of ``--latencies`` (seconds), each k of L (k = ceil(L / ``--step-period-s``),
the steps a robot at that rate makes while an answer is on its way; ``--k`` fixes it;
``--k0`` adds a k = 0 run, where every answer is waited for at the step that asked) and
each agent of ``--agents``, this script

1. starts a fake OpenAI-compatible server (tests/fake_openai.py) with ``latency_s`` = L on
   127.0.0.1, in a thread of this process, one per run;
2. runs ``hsgnav eval`` (a subprocess, this Python) with one run ``AGENT=AGENT:KEYS``:
   the gateway on the ``openai`` backend at that server (``vlm_gateway.backend=openai``,
   ``vlm_gateway.openai.base_url``, ``vlm_gateway.openai.max_concurrency`` = ``--slots``;
   with ``--procedures`` only those are routed there, the rest stays offline), its answer
   cache in the run's own folder (``vlm_gateway.cache_path``: a latency's answers never come
   from another's cache), ``answer_latency_steps`` = k for every service the agent runs,
   and deadlines of max(default, 4 L + 5 s) (:func:`deadline_keys`).
   Run-spec keys, not ``HSGNAV_*`` variables, so that the run's name and ``run.json`` carry
   them as the run's own settings. Frames are 320x240 (``HSGNAV_SIM__WIDTH_PX`` / ``HEIGHT_PX``, as
   benchmarks/bench_issue23.sh). Results go to ``OUT/L{L}_k{k}/{AGENT}/``, with
   ``--resume`` so that a killed measurement goes on where it stopped;
3. appends to ``OUT/L{L}_k{k}/{AGENT}/bench_latency.json`` what this invocation saw: the
   HTTP requests at the server by endpoint, the most at once, the eval's exit code, and
   the services' counters of the ``run.json`` the eval wrote (each ``hsgnav eval`` writes
   only its own there, so a ``--resume`` would lose the earlier ones; the table sums the
   invocations).

At the end (and with ``--table-only``, from the folders alone) a markdown table, printed
and written to ``OUT/latency.md``: per run the episodes with metrics, SR (%), mean SPL,
median and p90 of the episodes' wall time (``wall_s`` of ``episodes.jsonl``), the
planner's answer waits summed over the episodes (``PlannerSummary.answer_waits``: answers
due and not yet in at their step; k = 0 counts none, every answer is waited for), and
from the services' counters summed over the invocations, hsg's answer waits
(``hsg.answer_waits``), the gateway's requests merged into one in flight
(``vlm.*.deduplicated``) and its errors by code; then the HTTP requests the server saw.

``--realtime-hz HZ`` (issue 24's real-time half): the same runs with ``realtime_hz`` = HZ
for every service instead of a k (answers are used when they arrive, the sim ticks on its
own clock), into ``OUT/L{L}_rt{HZ}/{AGENT}/``; the table's idle steps per episode are the
ticks the robot stood still because no action was in (``EpisodeMetrics.idle_steps``).
Real time is not deterministic: run it on an otherwise idle machine, more than once.

``--answers offline``: no server; the gateway's offline backend answers every procedure
itself, each answer ``L`` after its call, ``--slots`` at once (``vlm_gateway.delay``,
services/vlm_gateway/backends/delayed.py). The fake server's answers carry no knowledge
(one fixed caption for every zone, a prior of 0.9 when the target's word is in the
description and 0.1 otherwise), so with it a late answer costs nothing because no answer
helps; with offline answers the runs show what arrival time alone costs an agent whose
answers matter, and L = 0 with k = 0 is the offline agent itself.

``--answers hang`` / ``refuse`` with ``--k K``: one lockstep run per agent against a server
that never answers (its latency 10⁶ s: each answer times out at its deadline, then the
circuit breaker opens) or that refuses every request at once (400), into
``OUT/hang_kK/`` and ``OUT/refuse_kK/``. The issue-24 target: with k > 0 a hang costs no
success beyond what the missing answers cost, i.e. the two runs' episodes end alike; only
the wall time differs.

``--dry-run`` prints each run's command and environment and runs nothing. Episodes default
to the benchmark's dev set (``hsgnav bench make --dev --out runs/bench-dev``, made when
missing), its first ``--limit`` episodes.

    python benchmarks/bench_latency.py [--latencies 0,0.5,2,5] [--agents hsg,greedy-semantic]
        [--step-period-s 0.5] [--k K] [--k0] [--answers fake|offline|hang|refuse]
        [--slots 8]
        [--limit 40] [--max-steps 500]
        [--out runs/latency] [--workers 1] [--detector realistic] [--dry-run]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import subprocess
import sys
import threading
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from hsgnav.report import markdown_table  # noqa: E402
from services.planner.registry import AGENTS  # noqa: E402

DEV_SET = ROOT / "runs" / "bench-dev"
FRAME_ENV = {"HSGNAV_SIM__WIDTH_PX": "320", "HSGNAV_SIM__HEIGHT_PX": "240"}
RECORD = "bench_latency.json"                  # per run folder: one entry per invocation
URL_PLACEHOLDER = "http://127.0.0.1:PORT/v1"     # the server's port is known once it runs
ANSWERS = ("fake", "offline", "hang", "refuse")  # --answers: whose answers, see main's help
FAILING = ("hang", "refuse")                     # servers whose every answer is missing
HANG_S = 1e6                                     # --answers hang: the server's latency
HEADER = ("latency s", "k", "agent", "episodes", "SR %", "SPL", "wall/ep median s",
          "wall/ep p90 s", "planner waits", "hsg waits", "idle steps/ep", "deduplicated",
          "gateway errors", "HTTP requests")


@dataclass(frozen=True)
class LatencyRun:
    """One (latency, k, agent) run: where it goes and the run-spec keys of ``hsgnav eval``
    (without the server's URL, see :func:`run_spec_text`)."""

    latency_s: float
    k: int
    agent: str
    out_dir: Path                   # OUT/L{L}_k{k} (real time: OUT/L{L}_rt{Hz}), its --out
    settings: tuple[tuple[str, str], ...]
    realtime_hz: float = 0.0
    answers: str = "fake"           # "fake": the fake OpenAI server; "offline": delayed;
    #                                 "hang" / "refuse": a server that never answers / refuses

    @property
    def run_dir(self) -> Path:
        """The eval's folder of this run (``--out`` / run name)."""
        return self.out_dir / self.agent


def parse_latencies(text: str) -> list[float]:
    """``"0,0.5,2"`` -> [0.0, 0.5, 2.0]; an empty, non-numeric or negative item is an error
    naming ``--latencies``."""
    out = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise ValueError(f"--latencies: '{item}' is not a number of seconds") from None
        if not value >= 0 or not math.isfinite(value):
            raise ValueError(f"--latencies: {item} must be a finite number >= 0")
        out.append(value)
    if len(set(out)) != len(out):
        raise ValueError(f"--latencies: {text} repeats a latency")
    return out


def latency_steps(latency_s: float, period_s: float) -> int:
    """k = ceil(latency / period): the steps taken while an answer is on its way (a ratio
    within 1e-9 of an integer counts as that integer)."""
    if not period_s > 0:
        raise ValueError(f"--step-period-s: must be > 0, got {period_s}")
    return max(0, math.ceil(latency_s / period_s - 1e-9))


def label(latency_s: float) -> str:
    """A latency as folder names and tables write it: 0, 0.5, 2."""
    return f"{latency_s:g}"


def _relative(path: Path) -> str:
    """``path`` relative to the checkout when under it (the evals run there): no path of
    this machine goes into a run.json."""
    path = path.resolve()
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def deadline_keys(latency_s: float, services: tuple[str, ...]) -> list[tuple[str, str]]:
    """Deadlines long enough for a server of ``latency_s`` with a queue: max(the default,
    4 L + 5 s) for the planner's priors and frame scores and hsg's captions (and the
    planner's wait for hsg's graph 10 s longer than those, at least its default), so that an
    answer fails only when the server does, not because it is slow (a failed answer is not
    cached, a cached one never fails: results would depend on the episodes run before)."""
    from services.hsg.service import HsgConfig
    from services.planner.config import PlannerConfig

    need = 4.0 * latency_s + 5.0
    planner, hsg = PlannerConfig(), HsgConfig()
    keys = [(f"planner.{k}", f"{max(getattr(planner, k), need):g}")
            for k in ("prior_wait_s", "frame_score_wait_s")]
    if "hsg" in services:
        hsg_deadline = max(hsg.gateway_deadline_s, need)
        keys += [("hsg.gateway_deadline_s", f"{hsg_deadline:g}"),
                 # the planner waits for a graph that hsg may hold for answers that long
                 ("planner.graph_wait_s", f"{max(planner.graph_wait_s, hsg_deadline + 10):g}")]
    return keys


def build_runs(latencies: list[float], agents: list[str], *, out: Path, period_s: float,
               k: int | None = None, k0: bool = False, slots: int = 8,
               procedures: list[str] | None = None, cache: bool = True,
               realtime_hz: float = 0.0, answers: str = "fake") -> list[LatencyRun]:
    """Every (latency, k, agent) run in order: per latency its k (``k``, else
    :func:`latency_steps`), then 0 with ``k0``; ``procedures`` None routes every procedure
    to the server, else only those; ``cache=False`` switches the gateway's cache off.
    ``realtime_hz`` > 0: real time at that rate instead of lockstep (k does not apply: an
    answer is used when it arrives), one run per latency and agent. ``answers``
    "offline": no server, the offline backend's own answers at the latency
    (``vlm_gateway.delay``, ``slots`` at once; ``procedures`` does not apply); "hang" and
    "refuse" (:data:`FAILING`): one lockstep run per agent at ``k`` (needed), the latencies
    unused, against a server that never answers or refuses every request (400) at once,
    into ``OUT/{answers}_k{k}``."""
    unknown = [a for a in agents if a not in AGENTS]
    if unknown:
        raise ValueError(f"--agents: unknown {', '.join(unknown)} (known: {', '.join(AGENTS)})")
    if slots < 1:
        raise ValueError(f"--slots: must be >= 1, got {slots}")
    if answers not in ANSWERS:
        raise ValueError(f"--answers: must be one of {', '.join(ANSWERS)}, got '{answers}'")
    if answers in FAILING:
        if k is None or k < 1 or realtime_hz > 0:
            raise ValueError(f"--answers {answers}: needs --k K >= 1, in lockstep (what a "
                             "missing answer costs at a deterministic step)")
        latencies, k0 = [0.0], False
    if answers == "offline" and procedures is not None:
        raise ValueError("--procedures: only with --answers fake (offline answers every "
                         "procedure itself)")
    if k is not None and k < 0:
        raise ValueError(f"--k: must be >= 0, got {k}")
    if not realtime_hz >= 0 or not math.isfinite(realtime_hz):
        raise ValueError(f"--realtime-hz: must be a finite number >= 0, got {realtime_hz}")
    runs = []
    for latency in latencies:
        ks = [latency_steps(latency, period_s) if k is None else k]
        if k0 and ks[0] != 0:
            ks.append(0)
        if realtime_hz > 0:
            ks = [0]
        for steps in ks:
            folder = f"L{label(latency)}_" + (f"rt{realtime_hz:g}" if realtime_hz > 0
                                               else f"k{steps}")
            if answers in FAILING:
                folder = f"{answers}_k{steps}"
            out_dir = out / folder
            for agent in agents:
                services = AGENTS[agent].services
                if "vlm_gateway" not in services:
                    raise ValueError(f"--agents: {agent} runs no vlm_gateway")
                keys: list[tuple[str, str]] = []
                if answers == "offline":   # at 0 s nothing is delayed: the offline agent
                    if latency > 0:
                        keys += [("vlm_gateway.delay.latency_s", f"{latency:g}"),
                                 ("vlm_gateway.delay.slots", str(slots))]
                elif procedures is None:
                    keys.append(("vlm_gateway.backend", "openai"))
                else:
                    keys += [(f"vlm_gateway.routes.{p}", "openai") for p in procedures]
                if answers != "offline":
                    keys.append(("vlm_gateway.openai.max_concurrency", str(slots)))
                keys.append(("vlm_gateway.cache_path",
                             _relative(out_dir / agent / "vlm_cache.sqlite")))
                if not cache:
                    keys.append(("vlm_gateway.cache_enabled", "false"))
                keys += deadline_keys(latency, services)
                if realtime_hz > 0:
                    keys += [(f"{s}.realtime_hz", f"{realtime_hz:g}") for s in services]
                else:
                    keys += [(f"{s}.answer_latency_steps", str(steps)) for s in services]
                runs.append(LatencyRun(latency, steps, agent, out_dir, tuple(keys),
                                       realtime_hz, answers))
    return runs


def run_spec_text(run: LatencyRun, base_url: str) -> str:
    """The ``--run`` of ``hsgnav eval``: ``AGENT=AGENT:KEY=VALUE,...`` with the server's
    URL."""
    keys = [*run.settings]
    if run.answers != "offline":
        keys.append(("vlm_gateway.openai.base_url", base_url))
    return f"{run.agent}={run.agent}:" + ",".join(f"{k}={v}" for k, v in keys)


def eval_argv(run: LatencyRun, base_url: str, *, episodes: Path, scenes: Path,
              detector: str, limit: int, max_steps: int, workers: int) -> list[str]:
    """The ``hsgnav eval`` command of ``run`` (this Python, resumable, no pictures), run in
    the checkout: its paths relative to it where under it, so that no path of this machine
    goes into the run's ``run.json``."""
    return [sys.executable, "-m", "hsgnav", "eval", "--episodes", _relative(episodes),
            "--scenes", _relative(scenes), "--detector", detector, "--limit", str(limit),
            "--max-steps", str(max_steps), "--workers", str(workers), "--resume",
            "--no-pictures", "--no-progress", "--no-report",
            "--run", run_spec_text(run, base_url), "--out", _relative(run.out_dir)]


class RequestTally(list):
    """Stands in for ``FakeOpenAI.requests``: counts each request by path and keeps none
    (a measurement's captions would otherwise hold every keyframe in memory)."""

    def __init__(self) -> None:
        super().__init__()
        self.by_path: Counter[str] = Counter()
        self._lock = threading.Lock()

    def append(self, request) -> None:  # noqa: ANN001 - a RecordedRequest
        with self._lock:
            self.by_path[request.path.rsplit("/", 1)[-1]] += 1


def read_lines(run_dir: Path) -> list[dict]:
    """The run's episode lines: ``episodes.jsonl``, else the ``episodes.partial.jsonl`` of
    an invocation that did not finish; lines that do not parse are skipped."""
    for name in ("episodes.jsonl", "episodes.partial.jsonl"):
        path = run_dir / name
        if path.is_file():
            out = []
            for text in path.read_text(encoding="utf-8").splitlines():
                try:
                    out.append(json.loads(text))
                except ValueError:
                    continue
            return out
    return []


def read_json(path: Path) -> dict:
    """``path``'s JSON object; {} when it is missing or does not parse."""
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def _counts(counter: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counter.items()) if v) or "0"


def summary_row(run: LatencyRun, lines: list[dict], record: dict) -> tuple:
    """The table's row of ``run`` from its episode lines and its ``bench_latency.json``
    (HEADER's columns, counters summed over the invocations; '-' where nothing was
    recorded)."""
    done = [line for line in lines if line.get("metrics")]
    walls = np.asarray([float(line.get("wall_s", 0.0)) for line in done])
    waits: Counter[str] = Counter()
    for line in done:
        waits.update((line.get("planner") or {}).get("answer_waits") or {})
    invocations = record.get("invocations", [])
    hsg: Counter[str] = Counter()
    gateway: Counter[str] = Counter()
    http: Counter[str] = Counter()
    for invocation in invocations:
        counters = invocation.get("service_counters") or {}
        hsg.update(counters.get("hsg") or {})
        gateway.update(counters.get("vlm_gateway") or {})
        http.update(invocation.get("requests") or {})
    dedup = sum(v for k, v in gateway.items() if k.endswith(".deduplicated"))
    errors: Counter[str] = Counter()
    for key, value in gateway.items():
        if ".errors." in key:
            errors[key.rsplit(".", 1)[-1]] += value
    failed = len(lines) - len(done)
    idle = (f"{np.mean([int(line['metrics'].get('idle_steps', 0)) for line in done]):.1f}"
            if done else "-")
    if done:
        sr = f"{100.0 * np.mean([bool(line['metrics']['success']) for line in done]):.1f}"
        spl = f"{np.mean([float(line['metrics']['spl']) for line in done]):.3f}"
        wall50, wall90 = (f"{v:.1f}" for v in np.percentile(walls, [50, 90]))
    else:
        sr = spl = wall50 = wall90 = "-"
    return (run.answers if run.answers in FAILING else label(run.latency_s),
            f"rt {run.realtime_hz:g} Hz" if run.realtime_hz else str(run.k),
            run.agent,
            f"{len(done)}" + (f" (+{failed} failed)" if failed else ""), sr, spl, wall50,
            wall90, _counts(waits) if done else "-",
            str(hsg.get("hsg.answer_waits", 0)) if hsg else "-", idle,
            str(dedup) if gateway else "-", _counts(errors) if gateway else "-",
            str(sum(http.values())) if invocations else "-")


def table(runs: list[LatencyRun]) -> str:
    """The markdown table of every run, read from its folder."""
    rows = [summary_row(r, read_lines(r.run_dir), read_json(r.run_dir / RECORD))
            for r in runs]
    return markdown_table(HEADER, rows)


def server_text(run: LatencyRun) -> str:
    """The server :func:`measure` starts for ``run``, in words (``--dry-run``)."""
    return {"fake": f"server: FakeOpenAI(latency_s={run.latency_s}) at {URL_PLACEHOLDER}",
            "hang": f"server: FakeOpenAI(latency_s={HANG_S:g}), never answers",
            "refuse": "server: FakeOpenAI(otherwise=Fault.status(400))",
            }.get(run.answers, "offline answers, no server")


def measure(run: LatencyRun, argv_for, env: dict[str, str]) -> int:
    """One run against a fresh fake server of its latency (``--answers offline``: none, the
    gateway delays its own answers); the eval's exit code. What the invocation saw is
    appended to the run's ``bench_latency.json`` (module docstring)."""
    from tests.fake_openai import FakeOpenAI

    tally = RequestTally()
    from tests.fake_openai import Fault

    server = {"fake": lambda: FakeOpenAI(latency_s=run.latency_s),
              "hang": lambda: FakeOpenAI(latency_s=HANG_S),
              "refuse": lambda: FakeOpenAI(otherwise=Fault.status(400)),
              }.get(run.answers, lambda: None)()   # as server_text(run) says
    with server or contextlib.nullcontext():
        if server is not None:
            server.requests = tally
        argv = argv_for(run, server.base_url if server is not None else "")
        print(f"\n== latency {label(run.latency_s)} s, k {run.k}, {run.agent}, "
              f"{run.answers} answers: {' '.join(argv)}", flush=True)
        before = _mtime(run.run_dir / "run.json")
        rc = subprocess.call(argv, env=env, cwd=ROOT)
        max_in_flight = server.max_in_flight if server is not None else 0
    run.run_dir.mkdir(parents=True, exist_ok=True)
    # counters of a run.json this invocation wrote (an eval that died wrote none)
    written = _mtime(run.run_dir / "run.json") not in (None, before)
    counters = (read_json(run.run_dir / "run.json").get("service_counters") or {}
                if written else {})
    path = run.run_dir / RECORD
    record = read_json(path) or {"latency_s": run.latency_s, "k": run.k,
                                 "answers": run.answers, "invocations": []}
    record["invocations"].append({"requests": dict(sorted(tally.by_path.items())),
                                  "max_in_flight": max_in_flight, "eval_exit": rc,
                                  "service_counters": counters})
    path.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return rc


def _mtime(path: Path) -> int | None:
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--latencies", default="0,0.5,2,5", help="seconds, comma-separated")
    parser.add_argument("--agents", default="hsg,greedy-semantic", help="comma-separated")
    parser.add_argument("--step-period-s", type=float, default=0.5,
                        help="the robot's step period (default 0.5: 2 Hz)")
    parser.add_argument("--k", type=int, help="answer_latency_steps for every latency")
    parser.add_argument("--k0", action="store_true", help="also a k = 0 run per latency")
    parser.add_argument("--realtime-hz", type=float, default=0.0,
                        help="real time at this rate (e.g. 2) instead of lockstep")
    parser.add_argument("--answers", default="fake", choices=ANSWERS,
                        help="fake: the fake OpenAI server's (HTTP, one fixed caption, "
                        "keyword priors); offline: the offline backend's own answers, each "
                        "LATENCY after its call (vlm_gateway.delay), no server; hang / "
                        "refuse: a server that never answers / refuses every request (with "
                        "--k, one run per agent: a hang should cost no more than refusals)")
    parser.add_argument("--slots", type=int, default=8,
                        help="openai.max_concurrency (offline answers: delay.slots)")
    parser.add_argument("--procedures", help="only these to the server (comma-separated, "
                        "e.g. prior,frame_score); default: every procedure")
    parser.add_argument("--no-cache", action="store_true",
                        help="the gateway caches nothing (no answer shared across episodes)")
    parser.add_argument("--episodes", type=Path, default=DEV_SET / "episodes.json.gz")
    parser.add_argument("--scenes", type=Path, default=DEV_SET / "scenes")
    parser.add_argument("--detector", default="realistic")
    parser.add_argument("--limit", type=int, default=40)
    parser.add_argument("--max-steps", type=int, default=500)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "latency")
    parser.add_argument("--dry-run", action="store_true", help="print the runs, run nothing")
    parser.add_argument("--table-only", action="store_true",
                        help="the table of the runs already in OUT, nothing run")
    args = parser.parse_args(argv)
    # the evals run in the checkout: paths given relative to here are made absolute
    args.episodes, args.scenes, args.out = (p.resolve() for p in
                                            (args.episodes, args.scenes, args.out))
    try:
        runs = build_runs(parse_latencies(args.latencies), args.agents.split(","),
                          out=args.out, period_s=args.step_period_s, k=args.k, k0=args.k0,
                          slots=args.slots, cache=not args.no_cache,
                          realtime_hz=args.realtime_hz, answers=args.answers,
                          procedures=args.procedures.split(",") if args.procedures else None)
    except ValueError as exc:
        parser.error(str(exc))

    def argv_for(run: LatencyRun, base_url: str) -> list[str]:
        return eval_argv(run, base_url, episodes=args.episodes, scenes=args.scenes,
                         detector=args.detector, limit=args.limit,
                         max_steps=args.max_steps, workers=args.workers)

    if args.dry_run:
        env_text = " ".join(f"{k}={v}" for k, v in FRAME_ENV.items())
        for run in runs:
            print(f"# latency {label(run.latency_s)} s, k {run.k}, {run.agent} "
                  f"({server_text(run)})")
            print(env_text, " ".join(argv_for(run, URL_PLACEHOLDER)))
        return 0
    rcs = []
    if not args.table_only:
        if args.episodes == (DEV_SET / "episodes.json.gz").resolve() \
                and not args.episodes.is_file():
            subprocess.check_call([sys.executable, "-m", "hsgnav", "bench", "make", "--dev",
                                   "--out", str(DEV_SET)], cwd=ROOT)
        env = {**os.environ, **FRAME_ENV}
        rcs = [measure(run, argv_for, env) for run in runs]
    text = table(runs)
    print("\n" + text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "latency.md").write_text(text + "\n", encoding="utf-8")
    print(f"\n{args.out / 'latency.md'}")
    return max(rcs, default=0)


if __name__ == "__main__":
    sys.exit(main())
