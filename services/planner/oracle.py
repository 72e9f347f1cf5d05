"""The oracle agent: follows the geodesic shortest path to the nearest view point.

It reads the ground-truth distance field from the sim (``sim/@rpc/ground_truth``), so it
is an upper bound that proves the sim and its metrics, never a method: every table that
shows it labels it ``oracle``.

Motion is the sim's own discrete model (``hsgnav.nav.motion.apply_action``) on the same
navigability grid, so the oracle predicts every move exactly. At each decision it searches
all sequences "k turns, forward, j turns, forward" (two forward moves of look-ahead) and
takes the first forward move of the sequence that ends lowest on the field; two moves of
look-ahead get it round door jambs where a single greedy move would stall.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from hsgnav.nav.geodesic import geodesic_distance_xy
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D, apply_action


@dataclass(frozen=True)
class OracleSettings:
    forward_step_m: float = 0.25
    turn_angle_deg: float = 30.0
    stop_distance_m: float = 0.1     # the sim's success distance


class OracleAgent:
    """Ground-truth shortest-path follower for one episode."""

    def __init__(self, grid: NavGrid, goal_field: np.ndarray,
                 settings: OracleSettings | None = None) -> None:
        self.grid = grid
        self.field = goal_field
        self.s = settings or OracleSettings()
        self._turn_rad = math.radians(self.s.turn_angle_deg)
        self._turns_per_rev = round(360.0 / self.s.turn_angle_deg)
        self._plan: deque[str] = deque()

    def value(self, pose: Pose2D) -> float:
        return geodesic_distance_xy(self.grid, self.field, pose.x, pose.y)

    def _apply(self, pose: Pose2D, action: str) -> Pose2D:
        return apply_action(self.grid, pose, action, forward_m=self.s.forward_step_m,
                            turn_rad=self._turn_rad)[0]

    def _turned(self, pose: Pose2D, k: int) -> tuple[Pose2D, list[str]]:
        """Pose and actions after ``k`` turns (k < 0: right), via the shorter side."""
        action = "turn_left" if k >= 0 else "turn_right"
        for _ in range(abs(k)):
            pose = self._apply(pose, action)
        return pose, [action] * abs(k)

    def _turn_options(self) -> list[int]:
        half = self._turns_per_rev // 2
        return [k for k in range(-half + 1, half + 1)]

    def _best_plan(self, pose: Pose2D) -> list[str] | None:
        best: tuple[float, int, list[str]] | None = None
        for k in self._turn_options():
            turned, turns = self._turned(pose, k)
            first = self._apply(turned, "move_forward")
            v1 = self.value(first)
            if (first.x, first.y) == (pose.x, pose.y):
                continue
            candidates = [(v1, turns + ["move_forward"])]
            for j in self._turn_options():
                turned2, _ = self._turned(first, j)
                second = self._apply(turned2, "move_forward")
                candidates.append((min(v1, self.value(second)), turns + ["move_forward"]))
            for v, plan in candidates:
                key = (v, abs(k), plan)
                if best is None or key[:2] < best[:2]:
                    best = key
        if best is None or not math.isfinite(best[0]) or best[0] >= self.value(pose):
            return None
        return best[2]

    def act(self, pose: Pose2D) -> str:
        """The next action from ``pose``: ``stop`` once within the success distance."""
        if self.value(pose) < self.s.stop_distance_m:
            self._plan.clear()
            return "stop"
        if not self._plan:
            plan = self._best_plan(pose)
            if plan is None:  # nowhere lower to go: stop where we are (counted a failure)
                return "stop"
            self._plan.extend(plan)
        return self._plan.popleft()
