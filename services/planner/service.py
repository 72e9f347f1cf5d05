"""The planner service shell: one decision per observation, in lockstep with the sim.

For each ``sim/observation`` of a running episode the agent picks an action and the
planner calls ``sim/@rpc/step`` with that observation's step number. Agents are chosen
by configuration (``agent: oracle`` for now).
"""

from __future__ import annotations

import logging

from hsgnav.contracts.messages import Action, GroundTruthRequest, Observation, StepRequest
from hsgnav.contracts.registry import channel
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D
from hsgnav.runtime.config import ServiceConfig
from hsgnav.runtime.node import Node, RpcError
from hsgnav.runtime.service import Service, service_main
from services.planner.oracle import OracleAgent, OracleSettings

log = logging.getLogger(__name__)

AGENTS = ("oracle",)


class PlannerConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    agent: str = "oracle"
    rpc_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if self.agent not in AGENTS:
            raise ValueError(f"agent: must be one of {', '.join(AGENTS)}, got '{self.agent}'")


class PlannerService(Service[PlannerConfig]):
    """Chooses actions from observations (lockstep)."""

    name = "planner"

    def __init__(self, config: PlannerConfig) -> None:
        super().__init__(config)
        self._episode_uid: str | None = None
        self._agent: OracleAgent | None = None
        self._last_step = -1

    async def start(self, node: Node) -> None:
        await super().start(node)
        self._observations = node.subscribe(channel("sim.observation"))

    async def run(self) -> None:
        async for obs in self._observations:
            try:
                await self._decide(obs)
            except RpcError as exc:
                self.node.count("planner.rpc_errors")
                log.warning("episode %s step %d: %s", obs.episode_uid, obs.step, exc)

    async def _oracle_for(self, uid: str) -> OracleAgent:
        gt = await self.node.request(channel("sim.ground_truth"),
                                     GroundTruthRequest(episode_uid=uid),
                                     self.config.rpc_timeout_s)
        navigable = gt.navigable.to_numpy()
        grid = NavGrid(origin_xy=tuple(gt.origin_xy_m), cell_m=gt.cell_m,
                       obstacle=~navigable, navigable=navigable, agent_radius_m=0.0)
        return OracleAgent(grid, gt.distance_to_goal_m.to_numpy(), OracleSettings())

    async def _decide(self, obs: Observation) -> None:
        if obs.done:
            return
        if obs.episode_uid != self._episode_uid:
            self._agent = await self._oracle_for(obs.episode_uid)
            self._episode_uid = obs.episode_uid
            self._last_step = -1
        if obs.step <= self._last_step:  # a repeated frame: that step is decided already
            self.node.count("planner.repeated_observations")
            return
        self._last_step = obs.step
        assert self._agent is not None
        action = self._agent.act(Pose2D(obs.pose.x_m, obs.pose.y_m, obs.pose.yaw_rad))
        await self.node.request(channel("sim.step"),
                                StepRequest(episode_uid=obs.episode_uid, step=obs.step,
                                            action=Action(action)),
                                self.config.rpc_timeout_s)
        self.node.count("planner.actions")


def main(argv=None) -> int:
    return service_main(PlannerService, PlannerConfig, argv)
