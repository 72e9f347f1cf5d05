"""The planner service shell: one decision per step, in lockstep with the sim.

Which agent runs is ``agent``, a name of the registry (:mod:`.registry`), which also says
what its steps act on:

- agents without a mapper (the ``oracle``) act on every ``sim/observation``, with the
  ground-truth distance field (``sim/@rpc/ground_truth``) when the registry marks them as
  oracles: the labelled upper bound;
- map agents (``fbe``, ``hsg``, ``greedy-semantic``) act on every ``mapper/update`` (the
  map of step t) and never read ground truth; the target comes from
  ``sim/@rpc/episode_info``;
- graph agents (those that run the ``hsg`` service: ``hsg``, ``greedy-semantic``) also read
  the latest ``hsg/graph``. At the steps where the hsg service rebuilds (every
  ``graph_every`` map updates) the planner waits for that step's graph, at most
  ``graph_wait_s``, and asks the gateway for the priors of new descriptions (deadline
  ``prior_wait_s``). An answer asked for at step t is folded in at step
  t + ``answer_latency_steps`` (:class:`~hsgnav.runtime.arrivals.Arrivals`), waited for
  then if it is not in yet; until then the agent uses the fallback prior. Lockstep runs are
  reproducible whatever the model's speed; with 0 the answer is waited for at the step
  that asked, as before issue 24;
- frame agents (``vlfm``, ``apexnav``) ask the gateway to score each step's frame; the score
  of step t lands the same way, at t + ``answer_latency_steps``, with the pose and the
  occupancy of step t (:class:`~services.planner.map_state.ScoredFrame`).

In real time (``realtime_hz`` > 0) the planner waits for nothing: not for the graph, and
gateway answers are folded in when they have arrived (``Arrivals(as_they_come=True)``).
When it falls behind the sim's clock it folds in every update that came meanwhile and
decides on the newest only (the steps between are ticks the robot stands still,
``planner.realtime.steps_skipped``).

TextInstanceNav episodes (an ``instance_text``): the gateway parses the text at the first
step and verifies a candidate before the agent stops at it (:mod:`.text_goal`,
:mod:`.instance`); both answers land like the others.

The waits at a due step for an answer not yet in are counted per episode
(``PlannerSummary.answer_waits``: ``priors``, ``frame_scores``, ``verdicts``, and ``hsg``,
the scene graph's, as its newest graph reports them) and per
service (``planner.prior_waits``, ``planner.frame_score_waits``, ``planner.verify_waits``).

Either way it answers with ``sim/@rpc/step {step: t, action}``, after publishing the
decision on ``planner/decision`` (a ``PlannerDecision``: action, reason, goal point; for the
runner's episode video, no subscriber needed).
"""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import logging
import time

import numpy as np

from hsgnav.contracts.messages import (
    Action,
    EpisodeInfoRequest,
    ErrorCode,
    GroundTruthRequest,
    MapUpdate,
    Observation,
    PlannerDecision,
    PlannerSummary,
    PlannerSummaryRequest,
    StepRequest,
)
from hsgnav.contracts.registry import channel
from hsgnav.gateway_client import GatewayClient
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D
from hsgnav.runtime.arrivals import Arrivals
from hsgnav.runtime.node import Node, RpcError, ServiceFault
from hsgnav.runtime.service import Service, service_main
from services.planner.agent import Agent, GroundTruth, Task
from services.planner.config import PlannerConfig
from services.planner.graph_view import GraphView
from services.planner.map_state import MapState, ScoredFrame
from services.planner.registry import agent_spec
from services.planner.text_goal import TextGoal

log = logging.getLogger(__name__)
KEPT_SUMMARIES = 16   # episodes whose planner/@rpc/summary is kept after they ended


class PlannerService(Service[PlannerConfig]):
    """Chooses actions (lockstep)."""

    name = "planner"

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__(config)
        self.spec = agent_spec(config.agent)
        self.agent: Agent = self.spec.make(config)
        self._episode_uid: str | None = None
        self._last_step = -1
        self._map: MapState | None = None
        self._target_text = ""
        self._graph = None
        self._reasons: collections.Counter[str] = collections.Counter()   # this episode's
        self._act_ms: list[float] = []                                      # and per step
        self._summaries: collections.OrderedDict[str, PlannerSummary] = \
            collections.OrderedDict()
        self._waits: collections.Counter[str] = collections.Counter()     # this episode's
        # the priors in flight, by the (id, description) pairs each request asked for
        self._realtime = config.realtime_hz > 0
        self._priors: Arrivals[tuple[tuple[str, str], ...], object] = Arrivals(
            config.answer_latency_steps, on_wait=lambda: self._waited("priors", "prior"),
            as_they_come=self._realtime)
        # the frame scores in flight, by the frame each scores, and those landed since the
        # last decision
        self._frames: Arrivals[ScoredFrame, object] = Arrivals(
            config.answer_latency_steps,
            on_wait=lambda: self._waited("frame_scores", "frame_score"),
            as_they_come=self._realtime)
        self._scored: list[ScoredFrame] = []

    def _waited(self, kind: str, counter: str) -> None:
        self._waits[kind] += 1
        self.node.count(f"planner.{counter}_waits")

    async def start(self, node: Node) -> None:
        await super().start(node)
        self._inputs = node.subscribe(channel(self.spec.input_channel))
        node.serve(channel("planner.summary"), self._summary_rpc)
        self._decisions = node.publisher(channel("planner.decision"))
        if self.spec.reads_graph:
            self._graphs = node.subscribe(channel("hsg.graph"))
        gateway = None
        if "vlm_gateway" in self.spec.services:
            gateway = self._gateway = GatewayClient(node, deadline_s=self.config.prior_wait_s)
        self._text = TextGoal(node, gateway, self.config.answer_latency_steps, self._realtime,
                              on_wait=lambda: self._waited("verdicts", "verify"))

    async def run(self) -> None:
        async for message in self._inputs:
            batch = [message]
            if self._realtime:   # fold in all that came meanwhile; decide on the newest
                while self._inputs.pending():
                    batch.append(await self._inputs.get(timeout_s=0.1))
                if len(batch) > 1:
                    self.node.count("planner.realtime.steps_skipped", len(batch) - 1)
            for i, message in enumerate(batch):
                try:
                    await self._on_input(message, decide=i == len(batch) - 1)
                except RpcError as exc:
                    self.node.count("planner.rpc_errors")
                    log.warning("episode %s step %d: %s", message.episode_uid, message.step,
                                exc)
                except Exception:  # a bug in an agent must not stop the service or episode
                    self.node.count("planner.decision_errors")
                    log.exception("episode %s step %d: the agent failed; turning in place",
                                  message.episode_uid, message.step)
                    await self._safe_action(message)

    async def stop(self) -> None:
        # The last episode's closing update can arrive after the runner has stopped us.
        if self._episode_uid is not None and self._reasons:
            self._end_episode(" (at shutdown)")
        await super().stop()

    def _summary(self) -> PlannerSummary:
        chooser = self.agent.summary()
        return PlannerSummary(
            episode_uid=self._episode_uid or "", agent=self.config.agent,
            steps=sum(self._reasons.values()), decisions=dict(self._reasons.most_common()),
            choices=dict(collections.Counter(chooser.get("choices", {})).most_common()),
            as_greedy=dict(sorted(chooser.get("as_greedy", {}).items())),
            watchdogs=dict(sorted(chooser.get("watchdogs", {}).items())),
            instance=dict(sorted(chooser.get("instance", {}).items())),
            trace=list(chooser.get("trace", [])),
            act_ms_p50=_percentile(self._act_ms, 50), act_ms_p90=_percentile(self._act_ms, 90),
            act_ms_max=_percentile(self._act_ms, 100),
            answer_waits=dict(sorted(self._episode_waits().items())))

    def _episode_waits(self) -> dict[str, int]:
        """The planner's waits by kind, and hsg's (as its newest graph of the episode
        reports them)."""
        waits = dict(self._waits)
        graph = self._graph
        if graph is not None and graph.episode_uid == self._episode_uid and graph.answer_waits:
            waits["hsg"] = graph.answer_waits
        return waits

    def _end_episode(self, note: str = "") -> None:
        """Keep the episode's summary for ``planner/@rpc/summary`` and log it (for a
        reader of the log; the runner asks for the summary itself)."""
        if self._episode_uid is None or self._episode_uid in self._summaries:
            return
        summary = self._summary()
        self._summaries[summary.episode_uid] = summary
        while len(self._summaries) > KEPT_SUMMARIES:
            self._summaries.popitem(last=False)
        extra = f"; choices {summary.choices}" if summary.choices else ""
        if summary.as_greedy:
            extra += f"; as greedy-semantic {summary.as_greedy}"
        log.info("episode %s: %d steps; decisions %s%s%s", summary.episode_uid,
                 summary.steps, summary.decisions, extra, note)

    async def _summary_rpc(self, request: PlannerSummaryRequest) -> PlannerSummary:
        """The summary of a kept episode, or of the running one so far."""
        kept = self._summaries.get(request.episode_uid)
        if kept is not None:
            return kept
        if request.episode_uid == self._episode_uid:
            return self._summary()
        raise ServiceFault(ErrorCode.NOT_FOUND, f"no episode '{request.episode_uid}' here "
                           f"(the last {KEPT_SUMMARIES} are kept)", "episode_uid")

    async def _safe_action(self, message) -> None:
        """Answer a step whose decision failed with ``turn_left`` (lockstep: an unanswered
        step would stall the episode until the runner's timeout)."""
        if message.done:
            return
        try:
            await self.node.request(channel("sim.step"), StepRequest(
                episode_uid=message.episode_uid, step=message.step, action=Action.TURN_LEFT),
                self.config.rpc_timeout_s)
        except RpcError as exc:
            log.warning("episode %s step %d: %s", message.episode_uid, message.step, exc)

    def _is_new_step(self, uid: str, step: int) -> bool | None:
        """None for a repeat of a decided step, True for a new episode, False otherwise."""
        if uid != self._episode_uid:
            return True
        if step <= self._last_step:
            self.node.count("planner.repeated_inputs")
            return None
        return False

    async def _on_input(self, message: Observation | MapUpdate, decide: bool = True) -> None:
        """Fold ``message`` in and, if ``decide``, answer its step with the agent's action
        (real time folds in the steps it is behind on without deciding them)."""
        if message.done:
            if message.episode_uid == self._episode_uid and self._reasons:
                self._end_episode()
            return
        new = self._is_new_step(message.episode_uid, message.step)
        if new is None:
            return
        if new:
            await self._start_episode(message.episode_uid)
        self._last_step = message.step
        if isinstance(message, Observation):
            self._map.set_pose(message.step, Pose2D(message.pose.x_m, message.pose.y_m,
                                                    message.pose.yaw_rad))
        else:
            self._map.apply(message)
            if self.spec.reads_graph:
                await self._follow_graph(message)
            if self.spec.frame_scores:
                self._ask_frame_score(message)
                self._scored += await self._land_frame_scores(message.step)
        instance = getattr(self.agent, "instance", None)   # the map agents' TextNav goal
        if instance is not None:
            await self._text.land(message.step, instance, self._map)
        if not decide:
            return
        if self._scored:
            self._map.frames, self._scored = self._scored, []
        start = time.perf_counter()
        decision = self.agent.act(self._map)
        self._act_ms.append((time.perf_counter() - start) * 1e3)
        if instance is not None:
            knowledge = self.agent.knowledge
            self._text.ask(message.step, instance, self._map,
                           knowledge.view if knowledge is not None else None)
        action, reason = decision.action, decision.reason
        self.node.count(f"planner.reason.{reason}")
        self._reasons[reason] += 1
        await self._decisions.put(PlannerDecision(
            episode_uid=message.episode_uid, step=message.step, action=Action(action),
            reason=reason, target_xy_m=_xy(decision.target_xy_m)))
        await self.node.request(channel("sim.step"),
                                StepRequest(episode_uid=message.episode_uid, step=message.step,
                                            action=Action(action)),
                                self.config.rpc_timeout_s)

    async def _start_episode(self, uid: str) -> None:
        timeout = self.config.rpc_timeout_s
        info = await self.node.request(channel("sim.episode_info"),
                                       EpisodeInfoRequest(episode_uid=uid), timeout)
        truth = None
        if self.spec.ground_truth:
            gt = await self.node.request(channel("sim.ground_truth"),
                                         GroundTruthRequest(episode_uid=uid), timeout)
            navigable = gt.navigable.to_numpy()
            # The field's navigable mask is already inflated by the agent radius.
            grid = NavGrid(origin_xy=tuple(gt.origin_xy_m), cell_m=gt.cell_m,
                           obstacle=~navigable, navigable=navigable, agent_radius_m=0.0)
            truth = GroundTruth(grid, gt.distance_to_goal_m.to_numpy())
        if self._episode_uid is not None and self._reasons:
            self._end_episode(" (at the next episode)")   # its closing update never came
        task = Task(info.object_category, info.instance_text, info.agent_radius_m, truth,
                    hfov_deg=info.camera.hfov_deg, max_depth_m=info.camera.max_depth_m)
        self.agent.reset(task)
        self._map = MapState(uid, agent_radius_m=info.agent_radius_m)
        instance = getattr(self.agent, "instance", None)
        if instance is not None:
            self._text.start(0, instance, info.object_category)
        self._priors.clear()
        self._frames.clear()
        self._scored = []
        self._waits.clear()
        self._target_text = task.target_text
        self._episode_uid = uid
        self._last_step = -1
        self._reasons.clear()
        self._act_ms.clear()

    def _ask_frame_score(self, update: MapUpdate) -> None:
        """Ask the gateway to score this step's frame from the mapper's detections in it
        (deadline ``frame_score_wait_s``); it lands at ``step + answer_latency_steps``."""
        self._frames.ask(update.step, self._map.frame(), self._gateway.frame_score(
            self._target_text, detections=update.frame_detections,
            deadline_s=self.config.frame_score_wait_s))

    async def _land_frame_scores(self, step: int) -> list[ScoredFrame]:
        """The frames whose scores are due at ``step`` (waiting for those not in yet), each
        with its score; None, counted, where the request failed."""
        out = []
        for landed in await self._frames.land(step):
            try:
                score = landed.result().score
            except RpcError as exc:
                self.node.count(f"planner.frame_score_errors.{exc.code.value}")
                score = None
            out.append(dataclasses.replace(landed.key, score=score))
        return out

    async def _follow_graph(self, update: MapUpdate) -> None:
        """Fold in the newest graph of this episode (waiting for this step's when one is
        due), then the gateway's priors of its new descriptions (bounded waits)."""
        due = update.step % self.config.graph_every == 0 and not self._realtime
        deadline = asyncio.get_running_loop().time() + self.config.graph_wait_s
        while True:
            while self._graphs.pending():
                graph = await self._graphs.get(timeout_s=0.1)
                if graph.episode_uid == update.episode_uid:
                    self._graph = graph
            current = self._graph is not None and self._graph.episode_uid == update.episode_uid
            if not due or (current and self._graph.step >= update.step):
                break
            remaining = deadline - asyncio.get_running_loop().time()
            if remaining <= 0:
                self.node.count("planner.graph_late")
                break
            try:
                graph = await self._graphs.get(timeout_s=remaining)
            except TimeoutError:
                self.node.count("planner.graph_late")
                break
            if graph.episode_uid == update.episode_uid:
                self._graph = graph
        if self._graph is not None and self._graph.episode_uid == update.episode_uid:
            self._ask_priors(update.step)
        await self._land_priors(update.step)

    def _ask_priors(self, step: int) -> None:
        """Ask the gateway for the priors of the newest graph's descriptions that have
        none and are not asked for yet; they land at ``step + answer_latency_steps``."""
        knowledge = self.agent.knowledge
        if knowledge.view is None or knowledge.view.graph.version != self._graph.version:
            knowledge.set_graph(GraphView(self._graph))
        asked = {d for key in self._priors.in_flight() for _, d in key}
        missing = {k: d for k, d in knowledge.descriptions().items() if d not in asked}
        if missing:
            self._priors.ask(step, tuple(missing.items()),
                             self._gateway.prior(self._target_text, missing))

    async def _land_priors(self, step: int) -> None:
        """Fold in the priors due at ``step`` (waiting for those not in yet); a request
        that failed is counted, and its descriptions are asked for again."""
        for landed in await self._priors.land(step):
            try:
                reply = landed.result()
            except RpcError as exc:
                self.node.count(f"planner.prior_errors.{exc.code.value}")
                continue
            ids = dict(landed.key)
            self.agent.knowledge.land({score.id: (ids[score.id], score.score)
                                       for score in reply.scores})


def _xy(xy) -> tuple[float, float] | None:
    return None if xy is None else (float(xy[0]), float(xy[1]))


def _percentile(values: list[float], q: float) -> float:
    return round(float(np.percentile(values, q)), 3) if values else -1.0


def main(argv=None) -> int:
    return service_main(PlannerService, PlannerConfig, argv)
