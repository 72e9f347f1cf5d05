"""One pipeline under watch: run its episodes, notice a fault within seconds, restart the
pipeline and run the interrupted episode again from its start.

A *pipeline* is one robot's services (sim, mapper, ... planner) with a runner node of its
own. Two kinds:

- :class:`Pipeline`: processes this one starts (``hsgnav eval`` and the demo, through a
  ``LocalLauncher``); a restart stops and starts all of them under a new robot key;
- :class:`RunningServices`: services someone else runs (compose, ``hsgnav launch``), which
  bring a dead one back by their own restart policy; a restart here waits for every
  service to be alive again.

:func:`supervise` is the same for both (issue 26): a process that dies or stops beating
(:class:`~hsgnav.runtime.heartbeat.Watchdog`) is noticed within seconds, not at the
episode timeout, and the episode it was on is run again from its start, so it ends as it
would have without the fault (episodes are deterministic; its line says what interrupted
it).
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated

import msgspec

from hsgnav.episodes.model import Episode
from hsgnav.runtime.config import ServiceConfig
from hsgnav.runtime.heartbeat import STALE_S

log = logging.getLogger(__name__)

MAX_RESTARTS = 3   # pipeline restarts in a row without an episode finished in between
RERUNS = 2         # times one episode is run again after a fault cut it short


class RunnerConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """The runner's keys (``HSGNAV_RUNNER__*``): how it watches its pipeline. They decide
    when a service counts as stuck, not what an episode does, so a run's ``run.json`` does
    not hold them among its settings and a ``--resume`` may change them."""

    # No heartbeat for this long: the service is stuck, and the pipeline is restarted. On a
    # machine shared with heavier work (a lane at a high nice value) a service can be
    # starved that long without being stuck: raise it there (session 24: a TextNav run at
    # autogroup nice 19 beside eight lanes ended after three such restarts in a row).
    heartbeat_stale_s: Annotated[float, msgspec.Meta(gt=0)] = STALE_S


class Pipeline:
    """One worker's services (a LocalLauncher) under robot key ``robot``."""

    def __init__(self, spec, worker: int, *, out_dir: Path, scenes_dir: Path,
                 detector: str, rewriter, extra_env: dict[str, str],
                 secure: Path | None = None) -> None:
        self.spec, self.worker, self.secure = spec, worker, secure
        self.out_dir, self.scenes_dir = out_dir, scenes_dir
        self.detector, self.rewriter, self.extra_env = detector, rewriter, extra_env
        self.launcher = None
        self.starts = 0

    @property
    def robot(self) -> str:
        return f"w{self.worker}s{self.starts}"

    def start(self) -> None:
        from hsgnav.launcher import LocalLauncher

        self.starts += 1
        env = {"HSGNAV_SIM__SCENES_DIR": str(self.scenes_dir.resolve()),
               "HSGNAV_PLANNER__AGENT": self.spec.agent,
               "HSGNAV_MAPPER__DETECTOR": self.detector,
               "HSGNAV_HSG__STATE_DIR": str((self.out_dir / self.spec.name / "hsg").resolve()),
               "HSGNAV_HSG__PICTURE_EVERY": "0",    # the final graph.png only: CPU for runs
               **self.extra_env, **self.spec.env(), "HSGNAV_ROBOT": self.robot}
        self.launcher = LocalLauncher(
            self.spec.services, data_dir=self.out_dir, extra_env=env,
            rewriter=self.rewriter, secure=self.secure,
            log_dir=self.out_dir / "logs" / self.spec.name / f"w{self.worker}")
        self.launcher.start()

    def dead(self) -> str | None:
        """'sim exited (1), ...' when a process of this pipeline has ended."""
        if self.launcher is None:
            return None
        codes = {n: p.returncode for n, p in self.launcher.processes.items()
                 if p.poll() is not None}
        return ", ".join(f"{n} exited ({c})" for n, c in codes.items()) or None

    def stop(self) -> None:
        if self.launcher is not None:
            self.launcher.stop()
            self.launcher = None

    @property
    def where(self) -> str:
        """Where its processes log."""
        return str(self.launcher.log_dir if self.launcher is not None
                   else self.out_dir / "logs" / self.spec.name)


class RunningServices:
    """A pipeline that runs already (compose's services, ``hsgnav launch``), watched and not
    owned: it has no processes to see die (the watchdog names a dead or stuck service by
    its beats), :meth:`stop` is nothing, and after :meth:`start` :func:`supervise` waits
    for every service to be alive again (compose's ``restart: unless-stopped`` and the
    launch's own restarts bring a dead one back; a stuck one that nobody restarts ends the
    run when that wait runs out)."""

    worker = 0

    def __init__(self, spec, robot: str, *, out_dir: Path, scenes_dir: Path) -> None:
        self.spec, self.robot = spec, robot
        self.out_dir, self.scenes_dir = out_dir, scenes_dir

    def dead(self) -> str | None:
        return None

    def start(self) -> None:
        log.warning("run %s: waiting for the services to be alive again", self.spec.name)

    def stop(self) -> None:
        return None

    @property
    def where(self) -> str:
        return "the services' own logs (docker compose logs, or the launch's runs/logs)"


async def service_counters(node, services: Sequence[str], timeout_s: float = 5.0
                           ) -> dict[str, dict[str, int]]:
    """Each service's counters (its ``info`` answer); a service that does not answer is
    left out, with a warning."""
    from hsgnav.contracts.messages import InfoRequest
    from hsgnav.contracts.registry import info_channel
    from hsgnav.runtime.node import RpcError

    out = {}
    for name in services:
        try:
            info = await node.request(info_channel(name), InfoRequest(), timeout_s)
        except RpcError as exc:
            log.warning("no counters from %s: %s", name, exc)
            continue
        out[name] = {str(k): int(v) for k, v in info.counters.items()}
    return out


def add_counters(total: dict[str, dict[str, int]], more: dict[str, dict[str, int]]) -> None:
    for service, counters in more.items():
        mine = total.setdefault(service, {})
        for key, n in counters.items():
            mine[key] = mine.get(key, 0) + n


def gateway_errors(stats) -> dict[str, int]:
    """``{error code: count}`` over every procedure of a ``GatewayStats``."""
    out: dict[str, int] = {}
    for proc in stats.procedures.values():
        for code, n in proc.errors.items():
            out[code] = out.get(code, 0) + n
    return out


def gateway_news(before: dict[str, int], stats) -> str | None:
    """What went wrong at the gateway since ``before`` (its :func:`gateway_errors` then):
    the answers that were errors, by code, and the backends whose breaker is open; None
    when nothing did (issue 27: a failing model server showed only in report.md)."""
    now = gateway_errors(stats)
    more = {c: n - before.get(c, 0) for c, n in sorted(now.items()) if n > before.get(c, 0)}
    opened = sorted(b for b, state in stats.backends.items() if state == "open")
    total = sum(more.values())
    parts = ([f"{total} {'answer was an error' if total == 1 else 'answers were errors'} "
              f"({', '.join(f'{c} {n}' for c, n in more.items())})"] if more else [])
    parts += [f"the {b} backend's breaker is open" for b in opened]
    return "; ".join(parts) or None


class GatewayErrorsSeen:
    """The gateway's errors reported on the console so far, so that each episode's line
    names only its own (:func:`gateway_news`). A (re)started pipeline's gateway counts from
    0: :meth:`restarted` forgets the old one's, or its errors would hide the new one's until
    they outnumbered them."""

    def __init__(self) -> None:
        self.seen: dict[str, int] = {}

    def restarted(self) -> None:
        self.seen = {}

    def news(self, stats) -> str | None:
        """:func:`gateway_news` since the last call (or restart), and remember ``stats``."""
        news = gateway_news(self.seen, stats)
        self.seen = gateway_errors(stats)
        return news


async def _report_gateway(node, pipeline, episode: Episode, seen: GatewayErrorsSeen) -> None:
    """After an episode, say on the console at once what went wrong at the gateway in it."""
    from hsgnav.contracts.messages import GatewayStatsRequest
    from hsgnav.contracts.registry import channel
    from hsgnav.runtime.node import RpcError

    try:
        stats = await node.request(channel("vlm_gateway.stats"), GatewayStatsRequest(), 2.0)
    except (RpcError, TimeoutError):
        return                     # the watchdog speaks for a gateway that does not answer
    news = seen.news(stats)
    if news:
        log.warning("run %s, episode %s: the gateway: %s", pipeline.spec.name,
                    episode.episode_id, news)


@dataclasses.dataclass(frozen=True)
class Trouble:
    """Why a pipeline cannot go on: 'sim exited (1)', 'mapper stuck: no heartbeat for 5.2 s
    (last seq 40)'; ``silent``: a service's beats stopped (which CPU starvation causes too)."""

    text: str
    silent: bool = False

    def __str__(self) -> str:
        return self.text


def _dead(pipeline) -> Trouble | None:
    dead = pipeline.dead()
    return Trouble(dead) if dead else None


def _trouble(pipeline, watchdog) -> Trouble | None:
    """A process that exited, else the services stuck now, else None."""
    dead = _dead(pipeline)
    if dead is not None:
        return dead
    stuck = watchdog.stuck()
    if not stuck:
        return None
    return Trouble(", ".join(f"{s} stuck: {why}" for s, why in stuck.items()),
                   silent=any(why.silent for why in stuck.values()))


async def supervise(pipeline: Pipeline | RunningServices, episodes: list[Episode], *,
                    client_env: dict[str, str], max_steps: int, wait_s: float, on_result,
                    counters: dict[str, dict[str, int]] | None = None,
                    video: bool = False) -> list:
    """Run ``episodes`` on ``pipeline``; the services' counters of each start are added to
    ``counters``; ``video``: ``OUT/NAME/videos/{episode_id}.mp4`` of each episode.

    When a process dies or stops beating, the pipeline is restarted and the episode it was
    on is run again from its start (module docstring). An episode interrupted more than
    :data:`RERUNS` times is
    reported with the fault; a pipeline that fails :data:`MAX_RESTARTS` times in a row,
    without finishing an episode in between, ends the run."""
    from hsgnav.report import video_factory
    from hsgnav.runner import EpisodeResult, Runner, wait_for_services
    from hsgnav.runtime.config import load_config
    from hsgnav.runtime.heartbeat import Watchdog
    from hsgnav.runtime.node import Node

    results = []
    queue = list(episodes)
    interrupted: dict[str, list[str]] = {}   # episode id -> what cut its attempts short
    gateway_seen = GatewayErrorsSeen()
    in_a_row = 0
    while queue:
        env = {**os.environ, **client_env, "HSGNAV_ROBOT": pipeline.robot}
        config = load_config(RunnerConfig, "runner", environ=env)
        node = await Node.open(config.zenoh, config.robot)
        gateway_seen.restarted()
        death = None
        try:
            up = asyncio.ensure_future(wait_for_services(node, pipeline.spec.services, wait_s))
            while not up.done() and not (death := _dead(pipeline)):
                await asyncio.wait({up}, timeout=1.0)
            if death:            # a process died while the pipeline was coming up
                up.cancel()
            elif up.exception() is not None:
                raise RuntimeError(f"run {pipeline.spec.name} worker {pipeline.worker}: "
                                   f"{up.exception()}; no process exited "
                                   f"(logs in {pipeline.where})")
            runner = Runner(node, max_steps=max_steps,
                            collect_maps="mapper" in pipeline.spec.services,
                            video=video_factory(pipeline.out_dir / pipeline.spec.name,
                                                pipeline.scenes_dir, pipeline.spec.services)
                            if video else None)
            watchdog = Watchdog(node, pipeline.spec.services,
                                stale_s=config.heartbeat_stale_s)
            await watchdog.ready(2 * config.heartbeat_stale_s)
            while queue and not death:
                episode = queue[0]
                task = asyncio.ensure_future(runner.run_one(episode))
                result = None
                while not task.done():
                    await asyncio.wait({task}, timeout=1.0)
                    death = _trouble(pipeline, watchdog)
                    if death and not task.done():
                        task.cancel()
                        why = interrupted.setdefault(episode.episode_id, [])
                        why.append(str(death))
                        if len(why) > RERUNS:
                            result = EpisodeResult(episode, None,
                                                   f"{death} ({RERUNS} reruns already)", 0.0)
                        break
                else:
                    result = task.result()
                if result is not None:
                    result = dataclasses.replace(result, interrupted=tuple(
                        interrupted.get(episode.episode_id, ())))
                    queue.pop(0)
                    results.append(result)
                    on_result(result)
                    if "vlm_gateway" in pipeline.spec.services:
                        await _report_gateway(node, pipeline, episode, gateway_seen)
                    if result.metrics is not None:
                        in_a_row = 0
                    death = death or _trouble(pipeline, watchdog)
                if death:
                    break
            watchdog.close()
            if counters is not None:
                add_counters(counters, await service_counters(node, pipeline.spec.services))
        finally:
            await node.close()
        if queue:
            in_a_row += 1
            if in_a_row > MAX_RESTARTS:
                hint = (f"; a service starved of CPU on a loaded machine looks stuck too: "
                        f"HSGNAV_RUNNER__HEARTBEAT_STALE_S (now {config.heartbeat_stale_s:g} "
                        f"s) waits longer" if death is not None and death.silent else "")
                raise RuntimeError(f"run {pipeline.spec.name} worker {pipeline.worker}: "
                                   f"{death}, {MAX_RESTARTS} restarts in a row already "
                                   f"(logs in {pipeline.where}){hint}")
            log.error("run %s worker %d: %s; restarting it%s", pipeline.spec.name,
                      pipeline.worker, death,
                      f" and running {queue[0].episode_id} again"
                      if queue[0].episode_id in interrupted else "")
            pipeline.stop()
            await asyncio.to_thread(pipeline.start)
    return results
