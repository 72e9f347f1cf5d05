"""The oracle agent: follows the geodesic shortest path to the nearest view point.

It reads the ground-truth distance field from the sim (``sim/@rpc/ground_truth``), so it
is an upper bound that proves the sim and its metrics, never a method: every table that
shows it labels it ``oracle``. Motion is the sim's own discrete model on the same grid,
so every move is predicted exactly (``local_planner.FieldFollower``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D
from services.planner.local_planner import FieldFollower, MotionSettings


@dataclass(frozen=True)
class OracleSettings:
    motion: MotionSettings = MotionSettings()
    stop_distance_m: float = 0.1     # the sim's success distance


class OracleAgent:
    """Ground-truth shortest-path follower for one episode."""

    def __init__(self, grid: NavGrid, goal_field: np.ndarray,
                 settings: OracleSettings | None = None) -> None:
        self.s = settings or OracleSettings()
        self.follower = FieldFollower(grid, goal_field, self.s.motion)
        self._plan: deque[str] = deque()

    def act(self, pose: Pose2D) -> str:
        """The next action from ``pose``: ``stop`` once within the success distance."""
        if self.follower.value(pose) < self.s.stop_distance_m:
            self._plan.clear()
            return "stop"
        if not self._plan:
            plan = self.follower.plan(pose)
            if plan is None:  # nowhere lower to go: stop where we are (counted a failure)
                return "stop"
            self._plan.extend(plan)
        return self._plan.popleft()
