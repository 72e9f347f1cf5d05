"""The frontier agent's recoveries, on hand-made maps (no services)."""

from __future__ import annotations

import math

import msgspec
import numpy as np

from hsgnav.contracts import messages as m
from hsgnav.nav.occupancy import FREE, OCCUPIED
from services.planner.agent import Task
from services.planner.fbe import Nearest
from services.planner.follower import FollowerSettings, FrontierFollower, field_at, way_back
from services.planner.map_state import MapState
from tests.test_hsg_service import two_rooms, update


def fbe_agent(target: str, settings: FollowerSettings | None = None) -> FrontierFollower:
    """The fbe agent (the follower with the nearest-frontier chooser), reset for ``target``."""
    agent = FrontierFollower(Nearest(), settings)
    agent.reset(Task(target))
    return agent

CELL = 0.05


def boxed_in(yaw_rad: float) -> MapState:
    """Open floor; occupied cells 0.3 m round the agent at (2, 2.5) except a gap to the east.
    Inflated by the 0.18 m radius, the ring leaves no 0.25 m move free on the grid."""
    grid = np.full((100, 200), FREE, np.uint8)
    ys, xs = np.mgrid[0:100, 0:200]
    d = np.hypot((xs + 0.5) * CELL - 2.0, (ys + 0.5) * CELL - 2.5)
    bearing = np.arctan2((ys + 0.5) * CELL - 2.5, (xs + 0.5) * CELL - 2.0)
    grid[(np.abs(d - 0.3) < 0.03) & (np.abs(bearing) > 0.35)] = OCCUPIED
    msg = msgspec.structs.replace(update("e", 40, []),
                                  occupancy=m.CompressedArray.from_numpy(grid),
                                  pose=m.Pose(x_m=2.0, y_m=2.5, yaw_rad=yaw_rad))
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    return state


def test_an_agent_the_inflated_map_boxes_in_probes_the_open_heading():
    state = boxed_in(yaw_rad=math.pi / 2)              # facing north, the gap is east
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0))
    assert agent._escape(state) == ["turn_right", "turn_right", "turn_right", "move_forward"]
    actions = [agent.act(state).action for _ in range(30)]  # it stays where it is
    assert actions[24:28] == ["turn_right", "turn_right", "turn_right", "move_forward"]


def test_collision_points_are_forgotten_after_their_time():
    state = MapState("e", agent_radius_m=0.18, blocked_ttl_steps=100)
    state.apply(update("e", 10, []))
    state.add_blocked(3.0, 2.5)
    state.apply(update("e", 11, []))
    assert not state.grid.is_navigable_xy(3.0, 2.5) and state.blocked_xy
    state.apply(update("e", 109, []))
    assert not state.grid.is_navigable_xy(3.0, 2.5)
    state.apply(update("e", 110, []))
    assert state.grid.is_navigable_xy(3.0, 2.5) and not state.blocked_xy


def test_a_viewpoint_against_a_wall_gets_the_wide_goal():
    state = MapState("e", agent_radius_m=0.18)
    state.apply(update("e", 20, []))
    agent = fbe_agent("bed")
    against_wall = (4.93, 1.0)                        # the wall at x = 5 m, inflated
    assert not agent._viewpoint_mask(state, against_wall).any()
    assert agent._viewpoint_mask(state, against_wall, wide=True).any()


def _frontier(fid: int, xy: tuple[float, float]) -> m.Frontier:
    return m.Frontier(id=fid, centroid_xy_m=xy, viewpoint_xy_m=xy, size_cells=20,
                      info_gain_cells=500)


def test_a_frontier_judged_unreachable_gets_another_chance_beside_unreachable_ones():
    """house_0010_ep000's 300 steps of `wait`: a frontier went out of reach and was marked
    unreachable; another one was never reachable and so never marked; with a candidate
    left, the retry never came, and the first one, reachable again, was passed over."""
    rooms = two_rooms()
    ys, xs = np.mgrid[0:100, 0:200]
    ring = np.abs(np.hypot((xs + 0.5) * CELL - 1.0, (ys + 0.5) * CELL - 1.0) - 0.45) < 0.04
    rooms[ring] = OCCUPIED                                  # a sealed pocket round (1, 1)
    closed = rooms.copy()
    closed[40:60, 99:101] = OCCUPIED                        # the door, shut
    east, pocket = _frontier(1, (7.0, 2.5)), _frontier(2, (1.0, 1.0))

    def at(step: int, grid: np.ndarray) -> MapState:
        msg = msgspec.structs.replace(update("e", step, []),
                                      occupancy=m.CompressedArray.from_numpy(grid),
                                      frontiers=[east, pocket])
        state = MapState("e", agent_radius_m=0.18)
        state.apply(msg)
        return state

    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, retry_every_steps=50,
                                             squeeze_radius_m=0.0,    # the retry alone
                                             look_from_m=0.0))
    assert agent.act(at(20, rooms)).reason == "explore"     # towards the east frontier
    assert agent.act(at(21, closed)).reason == "wait"       # neither can be reached now
    assert agent.m.unreachable == {1, 2}
    assert agent.act(at(40, rooms)).reason == "wait"        # the verdicts stand 50 steps
    decision = agent.act(at(80, rooms))
    assert (decision.reason, agent.m.frontier_id) == ("explore", 1)


def door_of(width_m: float) -> np.ndarray:
    """The two rooms with the door narrowed to ``width_m`` round y = 2.5 m."""
    grid = two_rooms()
    grid[40:60, 99:101] = OCCUPIED
    half = round(width_m / CELL / 2)
    grid[50 - half:50 + half, 99:101] = FREE
    return grid


def narrow_door(width_m: float, step: int = 20) -> MapState:
    """:func:`door_of` with the agent at (4, 2.5) facing east; one frontier in the east
    room."""
    msg = msgspec.structs.replace(update("e", step, []),
                                  occupancy=m.CompressedArray.from_numpy(door_of(width_m)),
                                  frontiers=[_frontier(1, (7.0, 2.5))],
                                  pose=m.Pose(x_m=4.0, y_m=2.5, yaw_rad=0.0))
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    return state


def test_a_passage_the_inflated_map_closes_is_squeezed_through():
    """A 0.3 m door is closed for a 0.18 m radius (0.36 m) and open for 0.12 m: the agent
    walks to it on the thinner map instead of turning in place."""
    state = narrow_door(0.3)
    assert not math.isfinite(field_at(
        state, fbe_agent("bed")._from_agent(state), (7.0, 2.5)))
    waiting = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, squeeze_radius_m=0.0))
    assert waiting.act(state).reason == "wait"
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0))
    decision = agent.act(state)
    assert (decision.action, decision.reason) == ("move_forward", "squeeze")  # facing east
    assert agent.act(narrow_door(0.1)).reason == "wait"   # too narrow even for 0.12 m


def test_the_retry_forgets_the_collision_points():
    state = narrow_door(1.0, step=20)
    state.add_blocked(5.0, 2.5)                            # guessed in the doorway
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0))
    agent.m.unreachable.add(1)
    agent.act(state)                                       # a retry is due (none yet)
    assert not state.blocked_xy and agent.m.last_retry_step == 20


def test_the_way_in_stays_open_for_the_last_resort():
    """A nook entered on a line of navigable cells that the map then closes (walls mapped
    thicker as more depth arrives): its way out is the agent's own path."""
    def at(step: int, pose: tuple[float, float], door_m: float) -> m.MapUpdate:
        return msgspec.structs.replace(update("e", step, []),
                                       occupancy=m.CompressedArray.from_numpy(door_of(door_m)),
                                       frontiers=[_frontier(1, (2.0, 2.5))],
                                       pose=m.Pose(x_m=pose[0], y_m=pose[1], yaw_rad=math.pi))
    state = MapState("e", agent_radius_m=0.18)
    for k, x in enumerate(np.arange(4.0, 6.01, 0.25)):   # west to east through the door
        state.apply(at(20 + k, (float(x), 2.5), 1.0))
    state.apply(at(40, (6.0, 2.5), 0.2))                 # now mapped 0.2 m wide: closed
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0))
    decision = agent.act(state)                          # facing west, the way back
    assert (decision.action, decision.reason) == ("move_forward", "squeeze")
    state.trail_xy = state.trail_xy[-1:]                 # without the path: shut in
    state.apply(at(41, (6.0, 2.5), 0.2))
    assert fbe_agent("bed", FollowerSettings(initial_spin_steps=0)).act(state).reason == "wait"


def _toilet_behind_the_wall(door_open: bool = True, table: str = "") -> MapState:
    """two_rooms() with a toilet against the east face of the wall at x = 5 m, 1.5 m south
    of the door; the agent in the west room. ``table``: "mapped" or "unmapped", a low table
    just east of the toilet (occupied cells, with or without an object instance)."""
    from tests.test_hsg_service import obj

    grid = two_rooms()
    if not door_open:
        grid[40:60, 99:101] = OCCUPIED
    toilet = obj(1, "toilet", 5.35, 1.0)
    objects = [toilet]
    grid[15:25, 102:112] = OCCUPIED                       # its footprint, 5.1-5.6 x 0.75-1.25
    if table:
        grid[15:25, 112:122] = OCCUPIED                   # 5.6-6.1 x 0.75-1.25
        if table == "mapped":
            objects.append(obj(2, "coffee_table", 5.85, 1.0))
    msg = msgspec.structs.replace(update("e", 40, objects, full=True),
                                  occupancy=m.CompressedArray.from_numpy(grid),
                                  pose=m.Pose(x_m=2.0, y_m=2.5, yaw_rad=0.0))
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    return state


def _at_xy(state: MapState, mask: np.ndarray, x: float, y: float) -> bool:
    return bool(mask[state.grid.world_to_cell(x, y)])


def test_the_approach_goal_is_in_view_of_the_target_not_behind_a_wall():
    state = _toilet_behind_the_wall()
    agent = fbe_agent("toilet", FollowerSettings(initial_spin_steps=0))
    targets = agent.target_objects(state)
    assert [t.label for t in targets] == ["toilet"]
    goal = agent._approach_mask(state, targets)
    assert not _at_xy(state, goal, 4.7, 1.0)          # 0.4 m away, through the wall
    assert _at_xy(state, goal, 5.8, 1.0) and _at_xy(state, goal, 5.35, 1.5)
    through = fbe_agent("toilet", FollowerSettings(initial_spin_steps=0, line_of_sight=False))
    assert _at_xy(state, through._approach_mask(state, targets), 4.7, 1.0)
    # Mapped furniture does not hide the target (the camera sees over it); unmapped
    # occupied cells do.
    far = fbe_agent("toilet", FollowerSettings(initial_spin_steps=0, approach_distance_m=1.0))
    for table, in_view in (("mapped", True), ("unmapped", False)):
        tabled = _toilet_behind_the_wall(table=table)
        goal = far._approach_mask(tabled, far.target_objects(tabled))
        assert _at_xy(tabled, goal, 6.4, 1.0) == in_view       # beyond the table
        assert _at_xy(tabled, goal, 5.35, 1.6) and not _at_xy(tabled, goal, 4.7, 1.0)
    # ... and with nothing in view reachable (the door shut), the near cells are the goal.
    shut = _toilet_behind_the_wall(door_open=False)
    assert _at_xy(shut, agent._approach_mask(shut, agent.target_objects(shut)), 4.7, 1.0)


def test_the_progress_watchdog_gives_up_a_frontier_the_agent_gets_no_closer_to():
    """An agent that does not get nearer its frontier (here: its moves are never applied,
    the same map and pose every step) gives the frontier up after ``progress_steps``."""
    state = narrow_door(1.0, step=20)                     # frontier 1 through an open door
    settings = FollowerSettings(initial_spin_steps=0, progress_steps=5,
                                escape_after_steps=1000)
    agent = fbe_agent("bed", settings)
    agent.m.last_retry_step = 20                         # no retry due for 50 steps
    reasons = [agent.act(state).reason for _ in range(7)]
    assert reasons[:5] == ["explore"] * 5 and 1 in agent.m.unreachable
    assert agent.m.gave_up == 1 and agent.summary()["watchdogs"]["frontiers_given_up"] == 1
    off = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, escape_after_steps=1000,
                                            progress_steps=0))
    assert [off.act(state).reason for _ in range(7)] == ["explore"] * 7


def _two_frontiers(near_xy: tuple[float, float]) -> MapState:
    """:func:`narrow_door` (1 m open) with a second frontier ``near_xy``, by the agent."""
    state = narrow_door(1.0, step=20)
    state.frontiers = [*state.frontiers, _frontier(2, near_xy)]
    return state


def test_the_stall_watchdog_gives_up_a_spot_and_its_frontiers():
    """An agent that stays put (its moves never applied) by a near frontier gives the spot
    up after ``stall_steps`` and sets out for the far frontier; off, it never does."""
    state = _two_frontiers((4.5, 2.5))
    settings = FollowerSettings(initial_spin_steps=0, stall_steps=5, escape_after_steps=1000)
    agent = fbe_agent("bed", settings)
    agent.m.last_retry_step = 20
    decisions = [agent.act(state) for _ in range(8)]
    assert [d.reason for d in decisions] == ["explore"] * 8
    assert [agent.m.frontier_id] == [1] and agent.m.dead_spots == [(4.0, 2.5)]
    assert agent.m.dead_frontiers == {2}        # the one it set out for from the spot
    assert agent.m.way_back is None             # it never was anywhere else
    assert agent.summary()["watchdogs"] == {"frontiers_given_up": 0, "spots_given_up": 1}
    off = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, escape_after_steps=1000,
                                            stall_steps=0))
    for _ in range(8):
        off.act(state)
    assert off.m.frontier_id == 2 and "watchdogs" not in off.summary()


def test_with_only_a_given_up_spots_frontiers_left_the_agent_turns_rather_than_stops():
    state = _two_frontiers((4.5, 2.5))
    state.frontiers = state.frontiers[1:]                   # only the near one
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, stall_steps=3,
                                              escape_after_steps=1000))
    agent.m.last_retry_step = 20
    reasons = [agent.act(state).reason for _ in range(6)]
    assert reasons[:3] == ["explore"] * 3 and set(reasons[3:]) <= {"wait", "squeeze"}
    assert "done" not in reasons


def test_the_way_back_is_the_latest_trail_point_out_of_reach():
    trail = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (1.0, 0.0), (1.2, 0.1)]
    assert way_back(trail, (1.2, 0.1), 0.7) == (2.0, 0.0)      # the last one that far
    assert way_back(trail, (1.2, 0.1), 1.1) == (0.0, 0.0)
    assert way_back(trail, (1.0, 0.0), 1.5) is None


def test_backing_out_walks_the_trail_the_inflated_map_has_closed():
    """:func:`boxed_in`, come in from the east: no 0.25 m move is free on the planning
    grid, but the trail is on the thin grid, and the agent backs out along it, replanning
    at every step, until it is within 0.3 m of the way back; off (no thin grid), the
    planning grid has no move, and it does not try."""
    trail = [(3.0, 2.5), (2.75, 2.5), (2.5, 2.5), (2.25, 2.5), (2.0, 2.5)]
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0))
    agent.m.way_back = (3.0, 2.5)
    for yaw, action in ((math.pi / 2, "turn_right"), (0.0, "move_forward")):
        state = boxed_in(yaw_rad=yaw)               # facing north, then east
        state.trail_xy = list(trail)
        decision = agent.act(state)
        assert (decision.action, decision.reason) == (action, "back_out")
    state.apply(msgspec.structs.replace(update("e", 41, []),
                                        pose=m.Pose(x_m=2.75, y_m=2.5, yaw_rad=0.0)))
    assert agent.act(state).reason != "back_out" and agent.m.way_back is None
    off = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, squeeze_radius_m=0.0))
    off.m.way_back = (3.0, 2.5)
    assert off.act(boxed_in(yaw_rad=math.pi / 2)).reason != "back_out"
    assert off.m.way_back is None


def test_with_no_view_point_reachable_a_frontier_is_looked_at_from_the_nearest_cells():
    """The door shut and the west room's pocket sealed: neither frontier's view point can
    be reached. The agent walks to the cells nearest the pocket's centre, faces it, and
    only then turns in place; without the fallback it turns in place at once."""
    grid = two_rooms()
    ys, xs = np.mgrid[0:100, 0:200]
    grid[np.abs(np.hypot((xs + 0.5) * CELL - 1.0, (ys + 0.5) * CELL - 1.0) - 0.45) < 0.04] = (
        OCCUPIED)
    grid[40:60, 99:101] = OCCUPIED
    msg = msgspec.structs.replace(update("e", 20, []),
                                  occupancy=m.CompressedArray.from_numpy(grid),
                                  frontiers=[_frontier(1, (7.0, 2.5)), _frontier(2, (1.0, 1.0))])
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    off = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, squeeze_radius_m=0.0,
                                            look_from_m=0.0))
    assert off.act(state).reason == "wait"
    agent = fbe_agent("bed", FollowerSettings(initial_spin_steps=0, squeeze_radius_m=0.0))
    agent.m.last_retry_step = 20
    assert agent.act(state).reason == "explore_afar"             # towards the pocket
    for yaw, reason in ((0.0, "look_afar"), (-math.pi / 2, "wait")):   # then faces it
        state.apply(msgspec.structs.replace(msg, step=21, pose=m.Pose(x_m=1.0, y_m=1.8,
                                                                     yaw_rad=yaw)))
        assert agent.act(state).reason == reason                # 0.8 m from its centre
    assert agent.m.seen_from_afar == {2}
