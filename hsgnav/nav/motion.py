"""The agent's discrete actions (habitat-lab ObjectNav): stop, move_forward 0.25 m,
turn_left / turn_right 30°.

The agent is a disc whose centre must stay on navigable cells (the grid already
inflates obstacles by its radius). ``move_forward`` advances along the heading in
sub-steps of at most half a cell. At the first sub-step off the navigable cells it
reports a collision and, by default, stops at the last good sub-step: a blocked step
makes only the progress it can in a straight line. With ``slide=True`` it slides along
the obstacle instead, like habitat-sim's navmesh (``allow_sliding``, habitat-lab's
default): a blocked sub-step is replaced by the larger of its x and y components that is
navigable, and the next sub-steps go on from there. Our walls are axis-aligned, so this
is the navmesh's projection onto the wall; along a round or slanted object it is only an
approximation of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hsgnav.nav.grid import NavGrid

ACTIONS = ("stop", "move_forward", "turn_left", "turn_right")


@dataclass(frozen=True)
class Pose2D:
    """Position in metres and yaw about +z (0 faces +x, turning left increases it)."""

    x: float
    y: float
    yaw_rad: float


def wrap_angle_rad(angle_rad: float) -> float:
    """The same angle in (−π, π]."""
    return math.pi - (math.pi - angle_rad) % (2 * math.pi)


def _move_forward(grid: NavGrid, pose: Pose2D, forward_m: float,
                  slide: bool = False) -> tuple[Pose2D, bool]:
    n_sub = max(1, math.ceil(forward_m / (grid.cell_m / 2)))
    dx = math.cos(pose.yaw_rad) * forward_m / n_sub
    dy = math.sin(pose.yaw_rad) * forward_m / n_sub
    # The components a slide may keep, the larger first (a tie: x first, reproducibly).
    slides = sorted([(dx, 0.0), (0.0, dy)], key=lambda d: -abs(d[0] + d[1]))
    x, y = pose.x, pose.y
    collided = False
    for _ in range(n_sub):
        if grid.is_navigable_xy(x + dx, y + dy):
            x, y = x + dx, y + dy
            continue
        collided = True
        if not slide:
            break
        for sx, sy in slides:
            if abs(sx + sy) > 1e-12 and grid.is_navigable_xy(x + sx, y + sy):
                x, y = x + sx, y + sy
                break
        else:
            break
    return Pose2D(x, y, pose.yaw_rad), collided


def apply_action(grid: NavGrid, pose: Pose2D, action: str, *, forward_m: float = 0.25,
                 turn_rad: float = math.radians(30), slide: bool = False,
                 ) -> tuple[Pose2D, bool]:
    """(new pose, collided). ``stop`` leaves the pose; turns never collide. ``slide``:
    a blocked ``move_forward`` slides along the obstacle (module docstring)."""
    if action == "move_forward":
        return _move_forward(grid, pose, forward_m, slide)
    if action == "turn_left":
        return Pose2D(pose.x, pose.y, wrap_angle_rad(pose.yaw_rad + turn_rad)), False
    if action == "turn_right":
        return Pose2D(pose.x, pose.y, wrap_angle_rad(pose.yaw_rad - turn_rad)), False
    if action == "stop":
        return pose, False
    raise ValueError(f"unknown action '{action}', expected one of {ACTIONS}")
