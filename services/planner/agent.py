"""One protocol for every agent of the planner, and one for the frontier choosers.

An :class:`Agent` is built once per planner service from its settings, then, per episode,
``reset(task)`` and one ``act(state) -> Decision`` per step. The planner service
(:mod:`.service`) knows agents only through this protocol and the registry
(:mod:`.registry`): which inputs an agent needs is the registry's word, not a type test.

Every map-based agent is the one :class:`~services.planner.follower.FrontierFollower`
(spin, approach, recovery, collision handling, path following) with its own
:class:`FrontierChooser`, the one thing agents differ in: which frontier to explore next.
The oracle is an agent of its own that follows the ground-truth field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hsgnav.contracts.messages import Frontier, ObjectInstance
from hsgnav.nav.grid import NavGrid

if TYPE_CHECKING:
    from services.planner.graph_choice import GraphKnowledge
    from services.planner.map_state import MapState


@dataclass(frozen=True)
class GroundTruth:
    """``sim/@rpc/ground_truth``: the navigable grid and the geodesic field to the goal's
    view points (for the oracle, a labelled upper bound)."""

    grid: NavGrid
    goal_field_m: np.ndarray


@dataclass(frozen=True)
class Task:
    """What an episode asks: the target (``sim/@rpc/episode_info``) and, for agents the
    registry marks as oracles, the ground truth."""

    target: str
    instance_text: str | None = None
    agent_radius_m: float = 0.18
    ground_truth: GroundTruth | None = None
    hfov_deg: float = 79.0             # the camera's (sim/@rpc/episode_info)
    max_depth_m: float = 5.0

    @property
    def target_text(self) -> str:
        """What the priors are asked about: the instance's description, else the category."""
        return self.instance_text or self.target


@dataclass
class Decision:
    """One step's action and why. ``reason``: spin | explore | look | approach |
    stop_at_target | recover | squeeze | wait | done (map agents) | oracle. ``target_xy_m``:
    the point the action heads for, where there is one (a frontier's view point, the
    target instance's centroid); shown, never steered by (``PlannerDecision``)."""

    action: str
    reason: str
    target_xy_m: tuple[float, float] | None = None


class Agent(Protocol):
    # The scene graph and priors the service keeps current for it; None: it reads neither.
    knowledge: GraphKnowledge | None

    def reset(self, task: Task) -> None:
        """Forget the last episode; start this one."""

    def act(self, state: MapState) -> Decision:
        """The next action on the map (and pose) of this step."""

    def summary(self) -> dict[str, Any]:
        """The episode's counts beyond the decision reasons (e.g. choices by kind)."""


class FrontierChooser(Protocol):
    knowledge: GraphKnowledge | None
    # True: asked for the frontier at every step (it may switch); False: only when the
    # follower's current frontier is used up (looked at, or out of reach)
    replans_every_step: bool

    def reset(self, task: Task) -> None:
        """Forget the last episode's choices."""

    def observe(self, state: MapState) -> None:
        """See this step's map (and frame score) before the follower decides."""

    def choose(self, state: MapState, candidates: list[Frontier],
               from_agent: np.ndarray) -> Frontier | None:
        """The frontier to explore next, of ``candidates`` (not yet looked at, not judged
        unreachable); ``from_agent``: the geodesic field (m) from the agent on the planning
        grid. None: no choice (the follower then falls back to the nearest frontier)."""

    def summary(self) -> dict[str, Any]:
        """The episode's choice counts (and hsg's decision ``trace``)."""


class TargetRule(Protocol):
    """A further say on which mapped instances the follower takes for the target, on top of
    its stable-label rule (``FrontierFollower.target_objects``)."""

    def reset(self, task: Task) -> None: ...

    def observe(self, state: MapState) -> None:
        """See this step's map before the follower decides."""

    def targets(self, state: MapState, candidates: list[ObjectInstance]
                ) -> list[ObjectInstance]:
        """Of ``candidates`` (what the stable-label rule accepts), the ones it accepts."""
