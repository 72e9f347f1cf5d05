"""``hsgnav eval``: agents × configurations on the same episodes, in parallel pipelines.

A *run* is one agent with one configuration, ``[NAME=]AGENT[:KEY=VALUE,...]``
(:mod:`hsgnav.run_spec`).

Each run gets ``workers`` pipelines (sim, mapper, ... planner as separate processes) on
one shared Zenoh router, each under its own ``{robot}`` key chunk, so they never see each
other's messages. Episodes are dealt out by scene (a scene is loaded by one worker only),
the largest scenes first. A pipeline whose process dies or stops beating is restarted and
the episode it was on runs again from its start (:mod:`hsgnav.supervise`).

Results: ``OUT/NAME/{run.json, episodes.jsonl, summary.json, summary.md, pictures/}``
plus ``videos/`` with ``video`` (:mod:`hsgnav.episode_video`)
(``episodes.partial.jsonl`` while it runs: with ``--resume`` a run killed midway goes on
from the episodes it finished; ``run.json`` has the code's commit (``code_version``) and,
as ``episode_commits``, that of each episode (each line of ``episodes.jsonl`` names it, so
a run resumed at other code says so), the package versions and CPU (``environment``)
and every service's counters, summed over the run's pipelines, as ``service_counters``: what
:mod:`hsgnav.eval_report` lists as irregular events, e.g. a bounded wait that ran out,
says a result may depend on the machine's load; a run's first invocation writes a
provisional ``run.json``, ``"provisional": true`` without the counters and wall times, at
its start, so that a run stopped midway can be archived with what it finished,
benchmarks/archive_runs.py ``--partial``), service logs under ``OUT/logs/NAME/wK``, and
the tables of :mod:`hsgnav.eval_report` (``OUT/report.md`` and its figures) over every run
in ``OUT``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import sys
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

from hsgnav.episodes.model import Episode
from hsgnav.provenance import code_version, environment
from hsgnav.run_spec import RunSpec, RunSpecError, check_model_server, check_run
from hsgnav.supervise import Pipeline, supervise

log = logging.getLogger(__name__)

def deal_by_scene(episodes: Sequence[Episode], workers: int) -> list[list[Episode]]:
    """Whole scenes to ``workers`` chunks, largest scene first to the emptiest chunk
    (longest-processing-time first); the file's order is kept within a chunk."""
    by_scene: dict[str, list[Episode]] = {}
    for ep in episodes:
        by_scene.setdefault(ep.scene_id, []).append(ep)
    chunks: list[list[Episode]] = [[] for _ in range(max(1, workers))]
    for scene in sorted(by_scene, key=lambda s: (-len(by_scene[s]), s)):
        min(chunks, key=len).extend(by_scene[scene])
    order = {ep.episode_id: i for i, ep in enumerate(episodes)}
    return [sorted(c, key=lambda e: order[e.episode_id]) for c in chunks if c]


def long_episodes(episodes: Sequence[Episode], d0_m: float = 10.0) -> list[Episode]:
    return [e for e in episodes if float(e.info.get("geodesic_distance_m", 0.0)) > d0_m]


def run_spec(spec: RunSpec, episodes: Sequence[Episode], *, out_dir: Path, scenes_dir: Path,
             detector: str, workers: int, max_steps: int, router, progress: bool,
             pictures: bool = True, extra_env: dict[str, str] | None = None,
             wait_s: float = 120.0, resume: bool = False,
             experiment: dict | None = None, video: bool = False) -> list:
    """One run: its pipelines, its episodes dealt among them, its result files.

    Each finished episode is appended to ``OUT/NAME/episodes.partial.jsonl`` as it ends;
    with ``resume`` the episodes already there (or in a finished ``episodes.jsonl``) with
    metrics are kept and not run again."""
    from hsgnav.progress import Progress
    from hsgnav.report import (
        read_result_lines,
        result_line,
        result_row,
        stream_header,
        stream_line,
    )

    run_dir = out_dir / spec.name
    run_dir.mkdir(parents=True, exist_ok=True)
    partial = run_dir / "episodes.partial.jsonl"
    commit = code_version()
    settings = environment_settings({**os.environ, **(extra_env or {})})
    kept = {}
    beyond = run_dir / BEYOND
    if resume:
        check_resume_settings(run_dir / "run.json", settings)
        set_aside(run_dir, {e.episode_id for e in episodes})
        # lines written before they recorded their commit take the earlier run.json's
        earlier = _recorded_commit(run_dir / "run.json")
        kept = read_result_lines(beyond, episodes, earlier)
        kept.update(read_result_lines(run_dir / "episodes.jsonl", episodes, earlier))
        kept.update(read_result_lines(partial, episodes, earlier))
        if kept:
            print(f"run {spec.name}: {len(kept)} of {len(episodes)} episodes kept from "
                  f"an earlier run ({run_dir})")
    else:
        beyond.unlink(missing_ok=True)
    todo = [e for e in episodes if e.episode_id not in kept]
    if not (run_dir / "run.json").is_file():   # replaced by _finish's (module docstring)
        _write_run_json(run_dir, {**_run_record(spec, detector, workers, commit, settings,
                                                max_steps, experiment), "provisional": True})
    with partial.open("w", encoding="utf-8") as fh:   # what is kept, then what comes
        for e in episodes:
            if e.episode_id in kept:
                fh.write(result_line(spec.name, kept[e.episode_id]))
    if not todo:   # nothing ran: the earlier invocation's counters, workers and wall, kept
        earlier_run = _recorded_run(run_dir / "run.json")
        return _finish(spec, episodes, list(kept.values()), run_dir=run_dir,
                       scenes_dir=scenes_dir, detector=detector,
                       workers=earlier_run["workers"], max_steps=max_steps,
                       wall_s=earlier_run["wall_s"], pictures=False, commit=commit,
                       settings=settings, counters=earlier_run["service_counters"],
                       experiment=experiment)
    episodes_all, episodes = episodes, todo
    chunks = deal_by_scene(episodes, workers)
    pipelines = [Pipeline(spec, k, out_dir=out_dir, scenes_dir=scenes_dir, detector=detector,
                          rewriter=router.rewriter, extra_env=extra_env or {},
                          secure=router.secure)
                 for k in range(len(chunks))]
    print(f"\nrun {spec.name}: agent {spec.agent}"
          + (f" ({', '.join(f'{k}={v}' for k, v in spec.settings.items())})"
             if spec.settings else "")
          + f", {len(episodes)} episodes, {len(chunks)} worker(s)"
          + (f" of the {workers} asked for (episodes are dealt by whole scenes, and these "
             f"are in {len({e.scene_id for e in episodes})})" if len(chunks) < workers
             else ""))
    start = time.monotonic()
    bar = Progress(len(episodes), f"run {spec.name}", enabled=progress)
    bar.row(stream_header())

    def on_result(result) -> None:
        bar.row(stream_line(result_row(result)))
        bar.advance()
        with partial.open("a", encoding="utf-8") as fh:
            fh.write(result_line(spec.name, replace(result, commit=commit)))

    counters: dict[str, dict[str, int]] = {}

    async def main() -> list:
        return await asyncio.gather(*(
            supervise(p, c, client_env=router.client_env(), max_steps=max_steps,
                    wait_s=wait_s, on_result=on_result, counters=counters, video=video)
            for p, c in zip(pipelines, chunks, strict=True)))

    try:
        for p in pipelines:
            p.start()
        per_worker = asyncio.run(main())
    finally:
        for p in pipelines:
            p.stop()
        bar.close()
    new = [replace(r, commit=commit) for chunk in per_worker for r in chunk]
    return _finish(spec, episodes_all, [*kept.values(), *new], run_dir=run_dir,
                   scenes_dir=scenes_dir, detector=detector, workers=len(chunks),
                   max_steps=max_steps, wall_s=time.monotonic() - start,
                   pictures=pictures, commit=commit, drawn=new, counters=counters,
                   settings=settings, experiment=experiment)


def _finish(spec: RunSpec, episodes: Sequence[Episode], results: list, *, run_dir: Path,
            scenes_dir: Path, detector: str, workers: int, max_steps: int, wall_s: float,
            pictures: bool, commit: str | None, drawn: list | None = None,
            counters: dict[str, dict[str, int]] | None = None,
            settings: dict[str, str] | None = None,
            experiment: dict | None = None) -> list:
    """The run's files, in the episode file's order; the partial file goes."""
    from hsgnav.eval_runs import irregular_counters
    from hsgnav.report import (
        SUMMARY_HEADER,
        markdown_table,
        summary_rows,
        write_pictures,
        write_results,
    )

    by_id = {r.episode.episode_id: r for r in results}
    results = [by_id[e.episode_id] for e in episodes if e.episode_id in by_id]
    summary = write_results(run_dir, spec.name, results)
    _write_run_json(run_dir, {
        **_run_record(spec, detector, workers, commit, settings, max_steps, experiment),
        # the commit that ran each episode: more than one after a --resume at other code
        "episode_commits": episode_commits(results),
        "wall_s": round(wall_s, 1),
        # wall_s is this invocation's (a --resume runs only the rest); the episodes' own
        # wall times add up across invocations
        "episodes_wall_s": round(sum(r.wall_s for r in results), 1),
        # this invocation's too; a service that died takes its counters with it
        "service_counters": {k: dict(sorted(v.items()))
                             for k, v in sorted((counters or {}).items())}})
    (run_dir / "episodes.partial.jsonl").unlink(missing_ok=True)
    if pictures:
        write_pictures(run_dir, drawn if drawn is not None else results, scenes_dir)
    print()
    print(markdown_table(SUMMARY_HEADER, summary_rows(spec.name, summary)))
    print(f"{len(results)} episodes in {wall_s:.1f} s")
    irregular = irregular_counters(counters or {})
    if irregular:   # at once, not only in report.md (issue 27: a failing model server)
        print(f"run {spec.name}: irregular service events: "
              + ", ".join(f"{k} {n}" for k, n in irregular.items())
              + f" (counters in {run_dir / 'run.json'})", file=sys.stderr)
    return results


def _run_record(spec: RunSpec, detector: str, workers: int, commit: str | None,
                settings: dict[str, str] | None, max_steps: int,
                experiment: dict | None) -> dict:
    """What ``run.json`` says of a run before any episode: what decides its episodes."""
    return {**spec.describe(), "detector": detector, "workers": workers,
            "commit": commit, "environment": environment(),
            "environment_settings": settings or {}, "max_steps": max_steps,
            # the experiment file as read and completed (hsgnav.experiment); None: options
            "experiment": experiment}


def _write_run_json(run_dir: Path, record: dict) -> None:
    (run_dir / "run.json").write_text(json.dumps(record, indent=1, sort_keys=True) + "\n",
                                      encoding="utf-8")


BEYOND = "episodes.beyond.jsonl"


def set_aside(run_dir: Path, wanted: set[str]) -> int:
    """Keep the finished lines of ``episodes.jsonl`` and ``episodes.partial.jsonl`` whose
    episodes this invocation does not run (a ``--resume --limit`` smaller than what an
    earlier invocation finished) in :data:`BEYOND`, which a later ``--resume`` reads: the
    run's files hold this invocation's episodes only, and nothing finished is lost. The
    number of lines set aside."""
    path = run_dir / BEYOND
    have: set[str] = set()
    lines: list[str] = []
    if path.is_file():
        for raw in path.read_bytes().splitlines():
            try:
                have.add(json.loads(raw.decode("utf-8"))["episode"]["episode_id"])
                lines.append(raw.decode("utf-8"))
            except (ValueError, KeyError, TypeError):
                continue
    added = 0
    for name in ("episodes.jsonl", "episodes.partial.jsonl"):
        source = run_dir / name
        if not source.is_file():
            continue
        for raw in source.read_bytes().splitlines():
            try:
                line = json.loads(raw.decode("utf-8"))
                episode_id = line["episode"]["episode_id"]
            except (ValueError, KeyError, TypeError):
                continue
            if episode_id in wanted or episode_id in have or line.get("metrics") is None:
                continue
            have.add(episode_id)
            lines.append(raw.decode("utf-8"))
            added += 1
    if added:
        path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return added


def environment_settings(environ: Mapping[str, str]) -> dict[str, str]:
    """The ``HSGNAV_*`` settings a run's processes got from the caller's environment (its
    frame size, ``HSGNAV_REALTIME_HZ``, ``HSGNAV_ANSWER_LATENCY_STEPS`` ...): recorded in
    ``run.json``, since they change the episodes as much as the run's own keys do. A value
    under the current folder is written relative to it (no path of this machine). The
    runner's own keys (``HSGNAV_RUNNER__*``, :class:`hsgnav.supervise.RunnerConfig`: when
    a service counts as stuck) change no episode and are left out."""
    here = os.getcwd().rstrip(os.sep) + os.sep
    return {k: v.replace(here, "") for k, v in sorted(environ.items())
            if k.startswith("HSGNAV_") and k != "HSGNAV_ROBOT"
            and not k.startswith("HSGNAV_RUNNER__")}


def check_resume_settings(run_json: Path, settings: dict[str, str]) -> None:
    """A ``--resume`` must run the rest under the settings of what it keeps: RunSpecError
    naming the first setting that differs from the earlier ``run.json``'s (one written
    before it recorded them is not checked)."""
    try:
        earlier = json.loads(run_json.read_text(encoding="utf-8")).get("environment_settings")
    except (OSError, ValueError, AttributeError):
        return
    if not isinstance(earlier, dict) or earlier == settings:
        return
    for key in sorted({*earlier, *settings}):
        if earlier.get(key) != settings.get(key):
            raise RunSpecError(
                f"--resume {run_json.parent.name}: {key} is {settings.get(key, '(unset)')!r} "
                f"here and was {earlier.get(key, '(unset)')!r} in the episodes kept "
                f"({run_json}); set it as before, or run into another --out")


def _recorded_run(run_json: Path) -> dict:
    """What an invocation that runs nothing keeps of the earlier one's ``run.json``: its
    ``service_counters`` ({} without), ``workers`` (0) and ``wall_s`` (0.0)."""
    try:
        earlier = json.loads(run_json.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        earlier = {}
    earlier = earlier if isinstance(earlier, dict) else {}
    counters, workers, wall = (earlier.get(k) for k in ("service_counters", "workers", "wall_s"))
    return {"service_counters": counters if isinstance(counters, dict) else {},
            "workers": workers if isinstance(workers, int) and workers >= 0 else 0,
            "wall_s": float(wall) if isinstance(wall, int | float) and wall >= 0 else 0.0}


def _recorded_commit(run_json: Path) -> str | None:
    """The ``commit`` of an earlier invocation's ``run.json``; None without one."""
    try:
        commit = json.loads(run_json.read_text(encoding="utf-8")).get("commit")
    except (OSError, ValueError, AttributeError):
        return None
    return commit if isinstance(commit, str) else None


def episode_commits(results: Sequence) -> dict[str, int]:
    """Commit -> the number of ``results`` it ran (``unrecorded`` for those without)."""
    return dict(sorted(Counter(r.commit or "unrecorded" for r in results).items()))


def run_matrix(runs: Sequence[RunSpec], episodes: Sequence[Episode], *, out_dir: Path,
               scenes_dir: Path, detector: str = "noisy", workers: int = 1,
               max_steps: int = 500, progress: bool = True, pictures: bool = True,
               extra_env: dict[str, str] | None = None, report: bool = True,
               resume: bool = False, secure: Path | None = None,
               experiment: dict | None = None, video: bool = False) -> int:
    """Every run on the same ``episodes`` through one router; 0 when no episode failed.
    ``secure``: a ``hsgnav secure init --robot '*'`` folder (the workers' robots are named
    at run time): TLS, a password per process and the access-control list."""
    from hsgnav.launcher import LocalLauncher

    environ = {**os.environ, **(extra_env or {})}
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise RunSpecError(f"run names repeat: {', '.join(names)}")
    for spec in runs:
        check_run(spec, environ)
        check_model_server(spec, environ)
    out_dir.mkdir(parents=True, exist_ok=True)
    failed = 0
    with LocalLauncher(["router"], data_dir=out_dir, log_dir=out_dir / "logs",
                       secure=secure) as router:
        for spec in runs:
            results = run_spec(spec, episodes, out_dir=out_dir, scenes_dir=scenes_dir,
                               detector=detector, workers=workers, max_steps=max_steps,
                               router=router, progress=progress, pictures=pictures,
                               extra_env=extra_env, resume=resume, experiment=experiment,
                               video=video)
            failed += sum(r.metrics is None for r in results)
            router.check_running()
    if report:
        from hsgnav.eval_report import write_eval_report

        path = write_eval_report(out_dir)
        print(f"\ntables and figures of every run in {out_dir}: {path}")
    return 0 if failed == 0 else 1
