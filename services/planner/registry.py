"""Every agent the planner can run, by name: the one list the planner service, ``hsgnav
eval``, the CLI, the demo and the report read.

Adding an agent is one entry here plus its chooser's file (docs/ARCHITECTURE.md, "Adding
an agent", and ``tests/test_planner_registry.py``, which adds one):

    AGENTS["random"] = AgentSpec(
        "a random frontier", MAP_PIPELINE,
        lambda c: FrontierFollower(RandomFrontier(c.seed), c.follower), ("follower",))

``services``: the processes a pipeline runs for it (``sim`` and ``planner`` always; the
planner reads ``mapper/update`` when ``mapper`` is among them, else ``sim/observation``;
``hsg/graph`` and the gateway's priors when ``hsg`` is). ``settings``: the planner
configuration's groups it reads (``planner.GROUP.KEY``; a run's bare ``KEY`` is looked up
in them). ``role``: ``method`` (the paper's), ``baseline`` (paired against the method in
the report) or ``oracle`` (reads ground truth: a labelled upper bound).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from services.planner.agent import Agent
    from services.planner.config import PlannerConfig

ROLES = ("method", "baseline", "oracle")
ORACLE_PIPELINE = ("sim", "planner")
MAP_PIPELINE = ("sim", "mapper", "planner")
# fbe: the map and the gateway, which it asks nothing for ObjectNav and, for TextNav, to
# parse the text and verify a candidate before it stops (as every agent does)
MAP_GATEWAY_PIPELINE = ("sim", "mapper", "vlm_gateway", "planner")
GRAPH_PIPELINE = ("sim", "mapper", "vlm_gateway", "hsg", "planner")
FRAME_PIPELINE = ("sim", "mapper", "vlm_gateway", "planner")


@dataclass(frozen=True)
class AgentSpec:
    description: str                      # one line, for the CLI, the demo and the report
    services: tuple[str, ...]
    make: Callable[[PlannerConfig], Agent]
    settings: tuple[str, ...] = ()
    role: str = "baseline"
    frame_scores: bool = False            # asks the gateway to score each step's frame

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"role: must be one of {', '.join(ROLES)}, got '{self.role}'")
        if not {"sim", "planner"} <= set(self.services):
            raise ValueError(f"services: an agent runs sim and planner, got {self.services}")
        if self.frame_scores and not {"mapper", "vlm_gateway"} <= set(self.services):
            raise ValueError("frame_scores: needs the mapper's detections and the gateway, "
                             f"got {self.services}")

    @property
    def ground_truth(self) -> bool:
        """Whether it reads ``sim/@rpc/ground_truth`` (the oracle)."""
        return self.role == "oracle"

    @property
    def input_channel(self) -> str:
        """What each of its steps acts on: the map of the step, or the bare observation."""
        return "mapper.update" if "mapper" in self.services else "sim.observation"

    @property
    def reads_graph(self) -> bool:
        return "hsg" in self.services


def _follower(chooser, c: PlannerConfig, target_rule=None) -> Agent:
    """The one follower of every map agent, with ``chooser`` (and its TextInstanceNav
    goal, :mod:`services.planner.instance`)."""
    from services.planner.follower import FrontierFollower
    from services.planner.instance import InstanceGoal
    return FrontierFollower(chooser, c.follower, target_rule=target_rule,
                            instance=InstanceGoal(c.instance))


def _oracle(c: PlannerConfig) -> Agent:
    from services.planner.oracle import OracleAgent
    return OracleAgent(c.oracle)


def _fbe(c: PlannerConfig) -> Agent:
    from services.planner.fbe import Nearest
    return _follower(Nearest(), c)


def _hsg(c: PlannerConfig) -> Agent:
    from services.planner.hsg_agent import Hsg
    return _follower(Hsg(c.hsg, c.graph, c.seed), c)


def _vlfm(c: PlannerConfig) -> Agent:
    from services.planner.vlfm import Vlfm
    return _follower(Vlfm(c.vlfm), c)


def _apexnav(c: PlannerConfig) -> Agent:
    from services.planner.apexnav import Apex, TargetFusion
    return _follower(Apex(c.apexnav, c.vlfm, c.seed), c, target_rule=TargetFusion(c.apexnav))


def _greedy(c: PlannerConfig) -> Agent:
    from services.planner.greedy_agent import GraphGreedy
    return _follower(GraphGreedy(c.greedy, c.graph, c.seed), c)


AGENTS: dict[str, AgentSpec] = {
    "hsg": AgentSpec(
        "hsg, the paper's (scene graph + belief POUCT over regions and zones)",
        GRAPH_PIPELINE, _hsg, ("hsg", "graph", "follower", "instance"), role="method"),
    "greedy-semantic": AgentSpec(
        "greedy-semantic (greedy over the scene graph: the best-valued frontier, no "
        "search; the paper's H = 0)", GRAPH_PIPELINE, _greedy,
        ("greedy", "graph", "follower", "instance")),
    "vlfm": AgentSpec(
        "vlfm (VLFM-like: a value map of each frame's image-text score, the best-valued "
        "frontier; no scene graph)", FRAME_PIPELINE, _vlfm, ("vlfm", "follower", "instance"),
        frame_scores=True),
    "apexnav": AgentSpec(
        "apexnav (after ApexNav: vlfm's value map, an adaptive switch between the nearest "
        "frontier and a tour of the high-valued ones, target-centric fusion of each "
        "instance's views; no scene graph)", FRAME_PIPELINE, _apexnav,
        ("apexnav", "vlfm", "follower", "instance"), frame_scores=True),
    "fbe": AgentSpec(
        "fbe (frontier exploration: the nearest frontier, no semantics)", MAP_GATEWAY_PIPELINE,
        _fbe,
        ("follower", "instance")),
    "oracle": AgentSpec(
        "oracle (ground truth: a labelled upper bound)", ORACLE_PIPELINE, _oracle,
        ("oracle",), role="oracle"),
}


def agent_spec(name: str) -> AgentSpec:
    """The registry's entry, or ValueError naming the known agents."""
    try:
        return AGENTS[name]
    except KeyError:
        raise ValueError(f"agent: must be one of {', '.join(AGENTS)}, got '{name}'") from None


def baselines() -> tuple[str, ...]:
    """The agents the report pairs the method against."""
    return tuple(name for name, spec in AGENTS.items() if spec.role == "baseline")
