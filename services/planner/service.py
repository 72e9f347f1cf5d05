"""The planner service shell: one decision per step, in lockstep with the sim.

- ``agent: oracle`` acts on every ``sim/observation`` with the ground-truth distance
  field (``sim/@rpc/ground_truth``): the labelled upper bound.
- ``agent: fbe`` acts on every ``mapper/update`` (the map of step t) and never reads
  ground truth; the target comes from ``sim/@rpc/episode_info``.
- ``agent: hsg`` (the paper's, :mod:`.hsg_agent`) acts like ``fbe`` but chooses frontiers
  by Alg. 1 on the latest ``hsg/graph``; ``agent: greedy-semantic``
  (:mod:`.greedy_agent`, the VLFM-like baseline) takes the frontier of the highest prior on the
  same graph and priors, with no lookahead. At the steps where the hsg service rebuilds
  (every ``graph_every`` map updates) it waits for that step's graph, at most
  ``graph_wait_s``, and asks the gateway for the priors of new descriptions, waiting at
  most ``prior_wait_s``: lockstep runs are reproducible, and a slow service or model only
  makes the agent use an older graph or the fallback prior.

Either way it answers with ``sim/@rpc/step {step: t, action}``.
"""

from __future__ import annotations

import asyncio
import collections
import logging

from hsgnav.contracts.messages import (
    Action,
    EpisodeInfoRequest,
    GroundTruthRequest,
    MapUpdate,
    Observation,
    StepRequest,
)
from hsgnav.contracts.registry import channel
from hsgnav.gateway_client import GatewayClient
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D
from hsgnav.runtime.config import ServiceConfig
from hsgnav.runtime.node import Node, RpcError
from hsgnav.runtime.service import Service, service_main
from services.planner.belief import check_unexplored_rule
from services.planner.fbe import FbeSettings, FrontierAgent
from services.planner.graph_view import GraphView
from services.planner.greedy_agent import GREEDY_ORDERS, GreedySemanticAgent, GreedySettings
from services.planner.hsg_agent import HsgAgent, HsgAgentSettings
from services.planner.map_state import MapState
from services.planner.oracle import OracleAgent

log = logging.getLogger(__name__)

AGENTS = ("oracle", "fbe", "hsg", "greedy-semantic")
GRAPH_AGENTS = ("hsg", "greedy-semantic")   # they read hsg/graph and the gateway's priors


class PlannerConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """Keys of the planner service (``HSGNAV_PLANNER__<KEY>`` in the environment)."""

    agent: str = "oracle"
    rpc_timeout_s: float = 10.0
    approach_distance_m: float = 0.7
    min_target_score: float = 1.0
    squeeze_radius_m: float = 0.12     # the last resort's inflation when nothing can be
    #                                    reached on the map (fbe.py; 0: none)
    # agent: hsg
    horizon: int = 3                   # H of POUCT (0: the greedy ablation)
    levels: int = 2                    # 1: regions only
    evidence: bool = True              # False: the no-evidence ablation
    num_sims: int = 300
    gamma: float = 0.95                # POUCT discount
    r_succ: float = 10.0               # Eq. 8: reward of finding the target ...
    lam: float = 0.1                   # ... and the cost per metre travelled (lambda)
    redecide_every: int = 10           # steps between decisions of the hsg agent
    unexplored: str = "prior"          # visit(r_u): "prior" (best zone priors) | "tour" (all)
    #                                    | "lookahead" (POUCT over frontier groups)
    unexplored_prior: str = "complement"   # p(r_u): "complement" (1 - best explored prior)
    #                                    | "reference" (the prior of an unexplored room; belief.py)
    # agent: greedy-semantic
    greedy_order: str = "nearest"      # of the top-valued frontiers: the nearest (VLFM) |
    #                                    "tour": the first of their open tour (greedy_agent.py)
    graph_every: int = 10              # the hsg service's update_every
    graph_wait_s: float = 5.0
    prior_wait_s: float = 5.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.agent not in AGENTS:
            raise ValueError(f"agent: must be one of {', '.join(AGENTS)}, got '{self.agent}'")
        if self.horizon < 0 or self.levels not in (1, 2) or self.num_sims < 1:
            raise ValueError("horizon >= 0, levels 1 or 2 and num_sims >= 1 are required, "
                             f"got {self.horizon}, {self.levels}, {self.num_sims}")
        if self.unexplored not in ("prior", "tour", "lookahead"):
            raise ValueError("unexplored: must be prior, tour or lookahead, got "
                             f"'{self.unexplored}'")
        check_unexplored_rule(self.unexplored_prior)
        if self.greedy_order not in GREEDY_ORDERS:
            raise ValueError(f"greedy_order: must be one of {', '.join(GREEDY_ORDERS)}, "
                             f"got '{self.greedy_order}'")
        if self.squeeze_radius_m < 0:
            raise ValueError(f"squeeze_radius_m: must be >= 0, got {self.squeeze_radius_m}")
        if not 0 < self.gamma <= 1 or self.lam < 0 or self.redecide_every < 1:
            raise ValueError("0 < gamma <= 1, lam >= 0 and redecide_every >= 1 are required, "
                             f"got {self.gamma}, {self.lam}, {self.redecide_every}")


class PlannerService(Service[PlannerConfig]):
    """Chooses actions (lockstep)."""

    name = "planner"

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__(config)
        self._episode_uid: str | None = None
        self._last_step = -1
        self._oracle: OracleAgent | None = None
        self._fbe: FrontierAgent | None = None
        self._map: MapState | None = None
        self._graph = None
        self._reasons: collections.Counter[str] = collections.Counter()   # this episode's

    async def start(self, node: Node) -> None:
        await super().start(node)
        if self.config.agent == "oracle":
            self._inputs = node.subscribe(channel("sim.observation"))
        else:
            self._inputs = node.subscribe(channel("mapper.update"))
        if self.config.agent in GRAPH_AGENTS:
            self._graphs = node.subscribe(channel("hsg.graph"))
            self._gateway = GatewayClient(node, deadline_s=self.config.prior_wait_s)

    async def run(self) -> None:
        async for message in self._inputs:
            try:
                await self._on_input(message)
            except RpcError as exc:
                self.node.count("planner.rpc_errors")
                log.warning("episode %s step %d: %s", message.episode_uid, message.step, exc)
            except Exception:  # a bug in an agent must not stop the service or the episode
                self.node.count("planner.decision_errors")
                log.exception("episode %s step %d: the agent failed; turning in place",
                              message.episode_uid, message.step)
                await self._safe_action(message)

    async def stop(self) -> None:
        # The last episode's closing update can arrive after the runner has stopped us.
        if self._episode_uid is not None and self._reasons:
            self._log_episode(self._last_step + 1, " (at shutdown)")
        await super().stop()

    def _log_episode(self, steps: int, note: str = "") -> None:
        """The episode's one INFO line: its decision reasons and, for the graph agents, its
        choices (benchmarks/eval_stats.py reads them)."""
        choices = ""
        if isinstance(self._fbe, HsgAgent):
            choices = f"; choices {dict(self._fbe.choice_counts.most_common())}"
            if self._fbe.compare_with_greedy:
                choices += f"; as greedy-semantic {dict(sorted(self._fbe.as_greedy.items()))}"
        log.info("episode %s: %d steps; decisions %s%s%s", self._episode_uid, steps,
                 dict(self._reasons.most_common()), choices, note)
        self._reasons.clear()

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

    async def _on_input(self, message: Observation | MapUpdate) -> None:
        if message.done:
            if message.episode_uid == self._episode_uid and self._reasons:
                self._log_episode(message.step)
            return
        new = self._is_new_step(message.episode_uid, message.step)
        if new is None:
            return
        if new:
            await self._start_episode(message.episode_uid)
        self._last_step = message.step
        if isinstance(message, Observation):
            action, reason = self._oracle.act(
                Pose2D(message.pose.x_m, message.pose.y_m, message.pose.yaw_rad)), "oracle"
        else:
            self._map.apply(message)
            if isinstance(self._fbe, HsgAgent):
                await self._follow_graph(message)
            decision = self._fbe.act(self._map)
            action, reason = decision.action, decision.reason
        self.node.count(f"planner.reason.{reason}")
        self._reasons[reason] += 1
        await self.node.request(channel("sim.step"),
                                StepRequest(episode_uid=message.episode_uid, step=message.step,
                                            action=Action(action)),
                                self.config.rpc_timeout_s)

    async def _start_episode(self, uid: str) -> None:
        timeout = self.config.rpc_timeout_s
        if self.config.agent == "oracle":
            gt = await self.node.request(channel("sim.ground_truth"),
                                         GroundTruthRequest(episode_uid=uid), timeout)
            navigable = gt.navigable.to_numpy()
            # The field's navigable mask is already inflated by the agent radius.
            grid = NavGrid(origin_xy=tuple(gt.origin_xy_m), cell_m=gt.cell_m,
                           obstacle=~navigable, navigable=navigable, agent_radius_m=0.0)
            self._oracle = OracleAgent(grid, gt.distance_to_goal_m.to_numpy())
        else:
            info = await self.node.request(channel("sim.episode_info"),
                                           EpisodeInfoRequest(episode_uid=uid), timeout)
            fbe = FbeSettings(approach_distance_m=self.config.approach_distance_m,
                              min_target_score=self.config.min_target_score,
                              squeeze_radius_m=self.config.squeeze_radius_m)
            if self.config.agent in GRAPH_AGENTS:
                c = self.config
                settings = HsgAgentSettings(
                    fbe=fbe, horizon=c.horizon, levels=c.levels, evidence=c.evidence,
                    num_sims=c.num_sims, gamma=c.gamma, r_succ=c.r_succ, lam=c.lam,
                    redecide_every=c.redecide_every, unexplored=c.unexplored,
                    unexplored_prior=c.unexplored_prior,
                    seed=c.seed)
                self._fbe = (HsgAgent(info.object_category, settings) if c.agent == "hsg"
                             else GreedySemanticAgent(info.object_category, settings,
                                                      GreedySettings(order=c.greedy_order)))
                self._target_text = info.instance_text or info.object_category
            else:
                self._fbe = FrontierAgent(info.object_category, fbe)
            self._map = MapState(uid, agent_radius_m=info.agent_radius_m)
        self._episode_uid = uid
        self._last_step = -1
        self._reasons.clear()

    async def _follow_graph(self, update: MapUpdate) -> None:
        """Fold in the newest graph of this episode (waiting for this step's when one is
        due), then the gateway's priors of its new descriptions (bounded waits)."""
        due = update.step % self.config.graph_every == 0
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
        if self._graph is None or self._graph.episode_uid != update.episode_uid:
            return
        agent = self._fbe
        if agent.view is None or agent.view.graph.version != self._graph.version:
            agent.set_graph(GraphView(self._graph))
        missing = agent.descriptions()
        if missing:
            try:
                reply = await self._gateway.prior(self._target_text, missing)
            except RpcError as exc:
                self.node.count(f"planner.prior_errors.{exc.code.value}")
                return
            for score in reply.scores:
                agent.priors[missing[score.id]] = score.score


def main(argv=None) -> int:
    return service_main(PlannerService, PlannerConfig, argv)
