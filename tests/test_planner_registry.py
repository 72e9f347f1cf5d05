"""The planner's one agent registry: an example agent added with one entry and one chooser
(the one docs/ARCHITECTURE.md shows) runs an episode through the real services; no agent
class subclasses another; settings are groups, each default declared once."""

from __future__ import annotations

import ast
import random
from pathlib import Path

import numpy as np
import pytest

from hsgnav.contracts.messages import Frontier
from hsgnav.run_spec import parse_run
from hsgnav.runner import Runner
from hsgnav.runtime.config import ConfigError, load_config
from hsgnav.runtime.service import start_service
from services.planner import registry
from services.planner.agent import Task
from services.planner.config import GROUPS, PlannerConfig, resolve_key
from services.planner.follower import FrontierFollower, field_at
from services.planner.map_state import MapState
from services.planner.registry import MAP_PIPELINE, AgentSpec
from services.planner.service import PlannerService
from tests.conftest import open_node
from tests.test_mapper_service import start_pipeline
from tests.test_sim_service import EPISODES

PLANNER = Path(__file__).resolve().parents[1] / "services" / "planner"


class RandomFrontier:
    """The example chooser: any reachable frontier, from its own seeded stream."""

    knowledge = None
    replans_every_step = False

    def __init__(self, seed: int) -> None:
        self.seed = seed
        self.calls = 0

    def reset(self, task: Task) -> None:
        self.rng = random.Random(self.seed)

    def observe(self, state: MapState) -> None:
        """It keeps nothing from the map."""

    def choose(self, state: MapState, candidates: list[Frontier],
               from_agent: np.ndarray) -> Frontier | None:
        self.calls += 1
        reachable = [f for f in candidates
                     if np.isfinite(field_at(state, from_agent, f.viewpoint_xy_m))]
        return self.rng.choice(reachable) if reachable else None

    def summary(self) -> dict[str, dict[str, int]]:
        return {"choices": {"random": self.calls}}


@pytest.fixture
def with_random(monkeypatch):
    made: list[FrontierFollower] = []

    def make(c: PlannerConfig) -> FrontierFollower:
        made.append(FrontierFollower(RandomFrontier(c.seed), c.follower))
        return made[-1]

    monkeypatch.setitem(registry.AGENTS, "random",
                        AgentSpec("a random frontier", MAP_PIPELINE, make, ("follower",)))
    return made


def test_an_agent_added_to_the_registry_runs_an_episode_through_the_services(run,
                                                                             with_random):
    assert parse_run("random:squeeze_radius_m=0.1").services == list(MAP_PIPELINE)

    async def main():
        node = await open_node()
        sim, _, _ = await start_pipeline(node, detector="perfect")
        planner = PlannerService(PlannerConfig(robot=node.robot, agent="random", seed=4))
        await start_service(planner, node)
        node.spawn(planner.run())
        try:
            results = await Runner(node, max_steps=60).run(EPISODES[:1])
            assert results[0].error is None and results[0].metrics.steps > 12
            assert planner.node.counters.get("planner.decision_errors", 0) == 0
        finally:
            await sim.stop()
            await node.close()
    run(main(), timeout_s=120)
    assert len(with_random) == 1                  # built once, reset for each episode


def test_the_example_agent_explores_its_choosers_frontier(with_random):
    from tests.test_planner_hsg_agent import SETTLED, setup

    _, state = setup("armchair")                  # frontiers 1, 2 and 3; no armchair known
    agent = registry.AGENTS["random"].make(PlannerConfig(agent="random", follower=SETTLED))
    agent.reset(Task("armchair"))
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.chooser.calls == 1
    assert agent.m.frontier_id in {1, 2, 3}
    assert agent.summary() == {"choices": {"random": 1}}


def test_no_agent_class_subclasses_another_and_the_service_tests_no_agent_type():
    own: dict[str, list[str]] = {}
    for path in PLANNER.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                own[node.name] = [ast.unparse(b) for b in node.bases]
    subclassing = {name: bases for name, bases in own.items()
                   if any(b.split(".")[-1] in own for b in bases)}
    assert subclassing == {}
    service = ast.parse((PLANNER / "service.py").read_text())
    tested = [ast.unparse(n.args[1]) for n in ast.walk(service)
              if isinstance(n, ast.Call) and ast.unparse(n.func) == "isinstance"]
    assert tested == ["Observation"]    # the message's type, never the agent's


def test_every_agent_is_built_and_reset_from_its_registry_entry():
    for name, spec in registry.AGENTS.items():
        agent = spec.make(PlannerConfig(agent=name))
        assert set(spec.settings) <= set(GROUPS), name
        assert (agent.knowledge is not None) == spec.reads_graph, name
        if not spec.ground_truth:
            agent.reset(Task("bed"))
            assert agent.summary() is not None
    with pytest.raises(ValueError, match="agent: must be one of hsg, greedy-semantic"):
        PlannerConfig(agent="astar")


def test_settings_are_groups_with_each_default_declared_once():
    config = load_config(PlannerConfig, "planner", environ={
        "HSGNAV_PLANNER__AGENT": "hsg", "HSGNAV_PLANNER__HSG__HORIZON": "0",
        "HSGNAV_PLANNER__FOLLOWER__SQUEEZE_RADIUS_M": "0.05"})
    assert (config.hsg.horizon, config.follower.squeeze_radius_m) == (0, 0.05)
    assert config.hsg.num_sims == 300 and config.graph.redecide_every == 10
    with pytest.raises(ConfigError, match=r"unknown field `horizn` - at `\$.hsg`"):
        load_config(PlannerConfig, "planner", environ={"HSGNAV_PLANNER__HSG__HORIZN": "0"})
    with pytest.raises(ConfigError, match=r"levels 1 or 2 .* at `\$.hsg`"):
        load_config(PlannerConfig, "planner", environ={"HSGNAV_PLANNER__HSG__LEVELS": "3"})
    top = set(PlannerConfig.__struct_fields__)
    fields = [f for g in GROUPS for f in getattr(PlannerConfig(), g).__struct_fields__
              if f != "motion"]
    assert len(fields) == len(set(fields)) and not top & set(fields)
    assert resolve_key("hsg", "horizon") == "hsg.horizon"
    assert resolve_key("greedy-semantic", "greedy_order") == "greedy.order"   # renamed
