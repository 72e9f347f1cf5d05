"""Discrete habitat actions on the navigability grid."""

from __future__ import annotations

import math

import pytest

from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.nav.motion import ACTIONS, Pose2D, apply_action, wrap_angle_rad
from tests.nav_houses import two_rooms


@pytest.fixture(scope="module")
def grid() -> NavGrid:
    return build_nav_grid(two_rooms())


def test_action_names_are_habitats():
    assert ACTIONS == ("stop", "move_forward", "turn_left", "turn_right")


def test_move_forward_advances_a_quarter_metre_along_the_heading(grid):
    pose, collided = apply_action(grid, Pose2D(1.5, 1.5, math.pi / 2), "move_forward")
    assert not collided
    assert (pose.x, pose.y, pose.yaw_rad) == pytest.approx((1.5, 1.75, math.pi / 2))
    pose, _ = apply_action(grid, Pose2D(1.5, 1.5, math.radians(30)), "move_forward")
    assert math.dist((pose.x, pose.y), (1.5, 1.5)) == pytest.approx(0.25)


def test_a_wall_stops_the_agent_before_it_and_reports_a_collision(grid):
    pose, collided = Pose2D(4.0, 3.0, 0.0), False
    for _ in range(8):
        pose, collided = apply_action(grid, pose, "move_forward")
        assert grid.is_navigable_xy(pose.x, pose.y)
    assert collided
    assert 5.0 - 0.05 - 0.18 - 2 * grid.cell_m <= pose.x < 5.0 - 0.05 - 0.18 + 1e-9
    assert pose.y == 3.0
    again, collided = apply_action(grid, pose, "move_forward")
    assert collided and again.x == pytest.approx(pose.x, abs=grid.cell_m / 2)


def test_a_blocked_diagonal_step_stays_on_its_heading_without_sliding(grid):
    start = Pose2D(4.6, 3.0, math.radians(20))
    pose, collided = start, False
    while not collided:
        pose, collided = apply_action(grid, pose, "move_forward")
    heading_y = start.y + (pose.x - start.x) * math.tan(start.yaw_rad)
    assert pose.y == pytest.approx(heading_y, abs=1e-9)


def test_the_agent_walks_through_the_doorway(grid):
    pose = Pose2D(4.0, 2.0, 0.0)
    for _ in range(8):
        pose, collided = apply_action(grid, pose, "move_forward")
        assert not collided
    assert pose.x == pytest.approx(6.0) and pose.y == pytest.approx(2.0)


def test_turns_never_collide_and_wrap_the_yaw(grid):
    pose, collided = apply_action(grid, Pose2D(1.5, 1.5, math.pi - 0.1), "turn_left")
    assert not collided
    assert pose.yaw_rad == pytest.approx(-math.pi + math.radians(30) - 0.1)
    pose, _ = apply_action(grid, Pose2D(1.5, 1.5, -math.pi + 0.1), "turn_right")
    assert pose.yaw_rad == pytest.approx(math.pi - math.radians(30) + 0.1)
    pose = Pose2D(5.0, 1.0, 0.0)  # even inside a wall
    for _ in range(12):
        pose, collided = apply_action(grid, pose, "turn_left")
        assert not collided and -math.pi < pose.yaw_rad <= math.pi
    assert pose.yaw_rad == pytest.approx(0.0, abs=1e-9)


def test_wrap_angle_is_half_open_at_minus_pi():
    assert wrap_angle_rad(math.pi) == pytest.approx(math.pi)
    assert wrap_angle_rad(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle_rad(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle_rad(0.0) == 0.0


def test_stop_keeps_the_pose_and_unknown_actions_fail(grid):
    pose = Pose2D(1.5, 1.5, 0.3)
    assert apply_action(grid, pose, "stop") == (pose, False)
    with pytest.raises(ValueError, match="unknown action"):
        apply_action(grid, pose, "jump")


def test_with_sliding_a_blocked_diagonal_step_goes_on_along_the_wall(grid):
    start = Pose2D(4.6, 3.0, math.radians(20))      # heading for the wall at x = 5 m
    pose, collided = start, False
    while not collided:
        pose, collided = apply_action(grid, pose, "move_forward", slide=True)
    assert grid.is_navigable_xy(pose.x, pose.y)
    heading_y = start.y + (pose.x - start.x) * math.tan(start.yaw_rad)
    assert pose.y > heading_y + 0.01                 # it kept moving along the wall
    x_at_wall = pose.x
    slid, collided = apply_action(grid, pose, "move_forward", slide=True)
    assert collided and slid.x == pytest.approx(x_at_wall, abs=grid.cell_m / 2)
    assert slid.y - pose.y == pytest.approx(0.25 * math.sin(start.yaw_rad), abs=0.02)
    # Straight into the wall there is nothing to slide along: no progress.
    head_on = Pose2D(x_at_wall, 3.0, 0.0)
    again, collided = apply_action(grid, head_on, "move_forward", slide=True)
    assert collided and again.x == pytest.approx(x_at_wall, abs=grid.cell_m / 2)
    assert again.y == 3.0
    # Without a collision, sliding changes nothing.
    free = apply_action(grid, Pose2D(1.5, 1.5, 0.3), "move_forward", slide=True)
    assert free == apply_action(grid, Pose2D(1.5, 1.5, 0.3), "move_forward")
