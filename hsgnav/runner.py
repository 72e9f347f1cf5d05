"""The episode runner: resets episodes on the sim and collects their metrics over Zenoh.

It drives nothing itself: after ``sim/@rpc/reset`` the agent (the planner process) steps
the episode; the runner waits for the sim's ``episode_status`` saying it ended and then
reads ``sim/@rpc/metrics``. An episode the sim refuses is reported with its error and the
run goes on.

With ``video`` (a factory of :class:`~hsgnav.episode_video.EpisodeVideo`, per episode)
it also subscribes to ``sim/observation`` and ``planner/decision`` and hands each
observation, map state and decision of the running episode to that episode's video, which
writes it frame by frame. Those subscriptions are made only then: a normal run decodes no
frame. Their queues are bounded and drop the oldest (counted by the node:
``sim.observation.sample_overflow``; the video counts the steps it lost).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hsgnav.contracts.messages import (
    EpisodeMetrics,
    EpisodeSpec,
    EpisodeStatus,
    MetricsRequest,
    Observation,
    PlannerSummary,
    PlannerSummaryRequest,
    ResetRequest,
)
from hsgnav.contracts.registry import channel
from hsgnav.episodes.model import Episode
from hsgnav.map_view import MapSnapshot
from hsgnav.runtime.node import Node, RpcError

if TYPE_CHECKING:
    from hsgnav.episode_video import EpisodeVideo

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EpisodeResult:
    episode: Episode
    metrics: EpisodeMetrics | None
    error: str | None
    wall_s: float
    map: MapSnapshot | None = None     # the mapper's last state, when maps are collected
    # the code that ran it (hsgnav.provenance.code_version), set by the evaluation; a
    # --resume'd run can hold episodes of several commits
    commit: str | None = None
    planner: PlannerSummary | None = None   # planner/@rpc/summary; None: not answered
    # what cut earlier attempts of this episode short (a service that died or stopped
    # beating); it was run again from its start (hsgnav.supervise.supervise)
    interrupted: tuple[str, ...] = ()


def episode_spec(episode: Episode) -> EpisodeSpec:
    return EpisodeSpec(episode_id=episode.episode_id, scene_id=episode.scene_id,
                       task=episode.task, start_position=episode.start_position,
                       start_yaw_rad=episode.start_yaw_rad,
                       object_category=episode.object_category,
                       goal_object_ids=list(episode.goal_object_ids),
                       instance_text=episode.instance_text)


async def wait_for_services(node: Node, names: Sequence[str], timeout_s: float) -> None:
    """Wait until every service in ``names`` has declared its liveliness token."""
    deadline = time.monotonic() + timeout_s
    while True:
        alive = set(await node.alive_services(timeout_s=1.0))
        missing = [n for n in names if n not in alive]
        if not missing:
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f"services not alive after {timeout_s:.0f} s: "
                               f"{', '.join(missing)} (alive: {', '.join(sorted(alive))})")
        await asyncio.sleep(0.2)


def episode_timeout(max_steps: int) -> float:
    """How long an episode may take before the runner gives it up: 600 s, or 1.2 s a step
    for longer episodes (a 1000-step episode on a loaded 2-core machine runs at about
    0.6 s a step; session 27 lost two to a fixed 600 s)."""
    return max(600.0, 1.2 * max_steps)


class Runner:
    def __init__(self, node: Node, *, max_steps: int = 500, episode_timeout_s: float | None = None,
                 rpc_timeout_s: float = 60.0, collect_maps: bool = False,
                 summary_timeout_s: float = 5.0,
                 video: Callable[[Episode], EpisodeVideo] | None = None) -> None:
        self.node = node
        self.max_steps = max_steps
        self.episode_timeout_s = (episode_timeout(max_steps) if episode_timeout_s is None
                                  else episode_timeout_s)
        self.rpc_timeout_s = rpc_timeout_s
        self.summary_timeout_s = summary_timeout_s
        self._status = node.subscribe(channel("sim.episode_status"))
        self._maps: dict[str, MapSnapshot] = {}
        self._new_video = video
        self._video: EpisodeVideo | None = None            # the running episode's
        self._videos_done: deque[str] = deque(maxlen=8)     # uids whose video is closed
        if collect_maps:
            self._map_updates = node.subscribe(channel("mapper.update"))
            node.spawn(self._fold_maps())
        if video is not None:
            node.spawn(self._collect(node.subscribe(channel("sim.observation"))))
            node.spawn(self._collect(node.subscribe(channel("planner.decision"))))

    async def _fold_maps(self) -> None:
        """Keep the mapper's state of the running episode (for the episode pictures)."""
        async for update in self._map_updates:
            snapshot = self._maps.get(update.episode_uid)
            if snapshot is None:
                self._maps.clear()  # only the running episode is kept
                snapshot = self._maps[update.episode_uid] = MapSnapshot(update.episode_uid)
            snapshot.apply(update)
            self._feed(update.episode_uid, "map", snapshot)

    def _video_of(self, uid: str) -> EpisodeVideo | None:
        """The running episode's video if ``uid`` is its episode: the first uid seen after
        the reset (messages of step 0 can come before the reset's reply), never one whose
        video is closed."""
        video = self._video
        if video is None or uid in self._videos_done:
            return None
        if video.uid is None:
            video.uid = uid
        return video if video.uid == uid else None

    async def _collect(self, subscription) -> None:
        """Observations and decisions to the running episode's video."""
        async for message in subscription:
            kind = "observation" if isinstance(message, Observation) else "decision"
            self._feed(message.episode_uid, kind, message)

    def _feed(self, uid: str, kind: str, item) -> None:
        """``item`` to the running episode's video, if ``uid`` is its episode; a video that
        fails is counted and logged, and the episode goes on (its video stops)."""
        video = self._video_of(uid)
        if video is None:
            return
        try:
            getattr(video, kind)(item)
        except Exception as exc:   # a picture must never stop an episode
            self.node.count("runner.video.errors")
            log.error("episode %s: video failed (%s: %s); no more frames", uid,
                      type(exc).__name__, exc)
            self._videos_done.append(uid)

    def _close_video(self, uid: str | None) -> None:
        video, self._video = self._video, None
        if video is None:
            return
        self._videos_done.append(video.uid or uid or "")
        try:
            path = video.close()
        except Exception as exc:   # as in _feed: the episode's result stands
            self.node.count("runner.video.errors")
            log.error("episode %s: video not closed (%s: %s)", uid, type(exc).__name__, exc)
            return
        self.node.count("runner.video.frames", video.written)
        self.node.count("runner.video.steps_missing", video.steps_missing)
        log.info("episode %s: video %s, %d frames, %d steps without a frame", uid, path,
                 video.written, video.steps_missing)

    async def _wait_done(self, uid: str) -> EpisodeStatus:
        """The episode's end, or TimeoutError after ``episode_timeout_s``."""
        deadline = time.monotonic() + self.episode_timeout_s
        while True:
            try:
                status = await self._status.get(timeout_s=max(0.0, deadline - time.monotonic()))
            except TimeoutError:
                raise TimeoutError(f"episode {uid} did not end within "
                                   f"{self.episode_timeout_s:.0f} s") from None
            if status.episode_uid == uid and status.done:
                return status

    async def run_one(self, episode: Episode) -> EpisodeResult:
        start = time.monotonic()
        uid = None
        if self._new_video is not None:
            self._video = self._new_video(episode)
        try:
            reply = await self.node.request(
                channel("sim.reset"),
                ResetRequest(episode=episode_spec(episode), max_steps=self.max_steps),
                self.rpc_timeout_s)
            uid = reply.info.episode_uid
            await self._wait_done(uid)
            metrics = await self.node.request(channel("sim.metrics"),
                                              MetricsRequest(episode_uid=uid),
                                              self.rpc_timeout_s)
            summary = await self._planner_summary(uid)
            await asyncio.sleep(0)  # let the last map update be folded in
            if self._video is not None:
                await self._video_settle(metrics.steps)
            return EpisodeResult(episode, metrics, None, time.monotonic() - start,
                                 self._maps.get(uid), planner=summary)
        except (RpcError, TimeoutError) as exc:
            log.error("episode %s: %s", episode.episode_id, exc)
            return EpisodeResult(episode, None, str(exc), time.monotonic() - start)
        finally:
            self._close_video(uid)

    async def _video_settle(self, last_step: int, timeout_s: float = 2.0) -> None:
        """Wait (at most ``timeout_s``) for the last step's observation and map to reach the
        video: they can come after the episode's end is announced."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            frames = self._video.frames
            if frames.newest >= last_step and (not frames.wants_map
                                               or max(frames.maps, default=-1) >= last_step):
                return
            await asyncio.sleep(0.05)

    async def _planner_summary(self, uid: str) -> PlannerSummary | None:
        """The planner's account of the episode; None (counted, logged) when it has none."""
        try:
            return await self.node.request(channel("planner.summary"),
                                           PlannerSummaryRequest(episode_uid=uid),
                                           self.summary_timeout_s)
        except (RpcError, TimeoutError) as exc:
            self.node.count("runner.planner_summary_errors")
            log.warning("episode %s: no planner summary (%s)", uid, exc)
            return None

    async def run(self, episodes: Sequence[Episode],
                  on_result: Callable[[EpisodeResult], None] | None = None
                  ) -> list[EpisodeResult]:
        results = []
        for episode in episodes:
            result = await self.run_one(episode)
            results.append(result)
            if on_result is not None:
                on_result(result)
        return results
