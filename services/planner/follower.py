r"""The one frontier follower every map-based agent is: what to do at each step, given
which frontier to explore next (its :class:`~services.planner.agent.FrontierChooser`).

Spin first; then, as soon as an object whose stable label is the target is known, go to
the nearest navigable point near it from which it is in line of sight on M_t, and stop;
until then explore the chooser's frontier (walk to its view point, look at it). Paths are
FMM distance fields on the occupancy map inflated by the agent radius, followed with the
discrete actions (``local_planner.FieldFollower``). Around that: collision points,
recovery turns, an escape from a spot the agent has stood on too long, frontiers
retried when the map changed, and a last resort on a thinner grid. It never reads ground
truth: only ``MapUpdate``\ s.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from hsgnav.contracts.messages import Frontier, ObjectInstance
from hsgnav.nav.geodesic import distance_field
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D
from hsgnav.nav.occupancy import OCCUPIED
from services.planner.agent import Decision, FrontierChooser, TargetRule, Task
from services.planner.approach import ApproachGoal
from services.planner.instance import InstanceGoal
from services.planner.local_planner import FieldFollower, MotionSettings, turn_towards
from services.planner.map_state import MapState


class FollowerSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``planner.follower.*``: the follower's, shared by every map-based agent."""

    motion: MotionSettings = MotionSettings()
    approach_distance_m: float = 0.7   # goal: navigable cells this close to the target's
    #                                    footprint (the sim's view points reach 1.0 m) ...
    line_of_sight: bool = True         # ... that see it on M_t (False: through walls too)
    min_target_score: float = 1.0      # accumulated detector score of the stable label
    min_target_confidence: float = 0.5
    viewpoint_goal_m: float = 0.15     # a frontier's viewpoint counts as reached within this
    viewpoint_wide_m: float = 0.5      # ... or this, when the close goal cannot be reached
    initial_spin_steps: int = 12       # look around first (12 × 30° = one revolution)
    max_blocked_moves: int = 3
    max_stalls: int = 6                # turns tried before a frontier counts as unreachable
    retry_every_steps: int = 50        # forget unreachable / looked-at frontiers this often
    escape_after_steps: int = 24       # this long in one place (two turns round): escape
    escape_probe_m: float = 1.0        # how far the escape looks along each heading
    squeeze_radius_m: float = 0.12     # the last resort's inflation (0: no last resort)
    # Issue 22's "a follower that never gets stuck" (0: off, as in the runs before
    # session 17, Table 1's and issue 21's first benchmark runs among them):
    progress_steps: int = 40           # a frontier walked towards this long without
    #                                    getting progress_m closer counts as unreachable
    progress_m: float = 0.25
    stall_steps: int = 60              # this long within stall_radius_m of one point (by the
    #                                    agent's own pose): the spot is given up, and no
    #                                    frontier seen from within stall_radius_m of it is
    #                                    chosen again this episode
    stall_radius_m: float = 1.0        # the sim's progress radius (its `stuck` measure)
    look_from_m: float = 2.0           # no frontier's view point reachable: look at one
    #                                    from the reachable cells nearest it, this close

    def __post_init__(self) -> None:
        if self.squeeze_radius_m < 0:
            raise ValueError(f"squeeze_radius_m: must be >= 0, got {self.squeeze_radius_m}")
        if self.look_from_m < 0:
            raise ValueError(f"look_from_m: must be >= 0, got {self.look_from_m}")
        if min(self.progress_steps, self.stall_steps) < 0 or min(self.progress_m,
                                                                  self.stall_radius_m) <= 0:
            raise ValueError("progress_steps >= 0, stall_steps >= 0, progress_m > 0 and "
                             f"stall_radius_m > 0 are required, got {self.progress_steps}, "
                             f"{self.stall_steps}, {self.progress_m}, {self.stall_radius_m}")


@dataclass
class _Memory:
    frontier_id: int | None = None
    looked_at: set[int] = field(default_factory=set)
    unreachable: set[int] = field(default_factory=set)
    plan: deque[str] = field(default_factory=deque)
    last_pose: Pose2D | None = None
    last_action: str = ""
    blocked_moves: int = 0
    stalls: int = 0
    last_retry_step: int = 0
    wide_goal: set[int] = field(default_factory=set)   # frontiers approached to within 0.5 m
    still_steps: int = 0                # steps since the agent last changed position
    still_at: tuple[float, float] | None = None
    progress: tuple[int, float, int] | None = None   # frontier id, best distance, steps since
    follow_value_m: float = math.inf    # the last _follow's distance from the agent to its goal
    anchor: tuple[float, float] | None = None   # the stall watchdog's point ...
    anchor_steps: int = 0               # ... and the steps since the agent was farther
    dead_spots: list[tuple[float, float]] = field(default_factory=list)   # given up
    gave_up: int = 0                    # frontiers the progress watchdog gave up
    seen_from_afar: set[int] = field(default_factory=set)   # frontiers _look_from_afar did
    anchor_frontiers: set[int] = field(default_factory=set)  # pursued since the anchor's set
    dead_frontiers: set[int] = field(default_factory=set)    # ... when its spot was given up
    way_back: tuple[float, float] | None = None   # the trail point backing out walks to ...
    way_back_steps: int = 0                        # ... and the steps it has taken
    holds: int = 0                                 # steps held for a verification


class FrontierFollower:
    """An :class:`~services.planner.agent.Agent`: the follower with ``chooser``'s frontiers."""

    def __init__(self, chooser: FrontierChooser, settings: FollowerSettings | None = None,
                 target_rule: TargetRule | None = None,
                 instance: InstanceGoal | None = None) -> None:
        self.chooser = chooser
        self.s = settings or FollowerSettings()
        self.target_rule = target_rule    # None: the stable-label rule of target_objects
        # TextInstanceNav: which instance the text means, and the check before the stop
        self.instance = instance or InstanceGoal()
        self.reset(Task(""))

    @property
    def knowledge(self):
        """The chooser's scene graph and priors (None for a chooser that reads none)."""
        return self.chooser.knowledge

    def reset(self, task: Task) -> None:
        self.target = task.target
        self.m = _Memory()
        self._field: np.ndarray | None = None     # _from_agent's last field and its key
        self._field_key: tuple | None = None
        self.approach = ApproachGoal(self.s.approach_distance_m, self.s.line_of_sight)
        self.chooser.reset(task)
        if self.target_rule is not None:
            self.target_rule.reset(task)
        self.instance.reset(task)

    def summary(self) -> dict[str, Any]:
        out = dict(self.chooser.summary())
        watchdogs = {"frontiers_given_up": self.m.gave_up,
                     "spots_given_up": len(self.m.dead_spots)}
        if any(watchdogs.values()):
            out["watchdogs"] = watchdogs
        if self.instance.summary():
            out["instance"] = self.instance.summary()
        return out

    # --- targets ---------------------------------------------------------------------
    def target_objects(self, state: MapState) -> list[ObjectInstance]:
        """Instances whose stable label is the target, strongly enough (the mapper fuses
        every view's label scores per instance), and that the agent's own target rule, if
        it has one, accepts too; for TextInstanceNav, the one the text most likely means
        (:class:`~services.planner.instance.InstanceGoal`)."""
        stable = [o for o in state.objects.values()
                  if o.label == self.target
                  and o.label_scores.get(o.label, 0.0) >= self.s.min_target_score
                  and o.label_confidence >= self.s.min_target_confidence]
        if self.target_rule is not None:
            stable = self.target_rule.targets(state, stable)
        return self.instance.targets(state, stable)

    def _approach_mask(self, state: MapState, objects: list[ObjectInstance]) -> np.ndarray:
        """The approach goal of ``objects`` (:class:`~services.planner.approach.ApproachGoal`)."""
        return self.approach.mask(state, objects, lambda: self._from_agent(state))

    # --- the decision ----------------------------------------------------------------
    def act(self, state: MapState) -> Decision:
        assert state.grid is not None and state.pose is not None
        self._note_collision(state)
        self.chooser.observe(state)
        if self.target_rule is not None:
            self.target_rule.observe(state)
        decision = self._decide(state)
        self.m.last_pose, self.m.last_action = state.pose, decision.action
        return decision

    def _note_collision(self, state: MapState) -> None:
        """After a collision the sim reported, block the agent's whole width just ahead:
        something the camera never showed (low and close, below the field of view) is
        within one sub-step of the agent's radius."""
        if self.m.last_action != "move_forward":
            return
        if not state.collided:
            self.m.blocked_moves = 0
            return
        pose = state.pose
        ahead = state.agent_radius_m + 0.03
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        for side in (-0.15, 0.0, 0.15):
            state.add_blocked(pose.x + ahead * c - side * s, pose.y + ahead * s + side * c)
        self.m.blocked_moves += 1
        self.m.plan.clear()

    def _decide(self, state: MapState) -> Decision:
        if state.step < self.s.initial_spin_steps:
            return Decision("turn_left", "spin")
        xy = (state.pose.x, state.pose.y)
        self.m.still_steps = self.m.still_steps + 1 if xy == self.m.still_at else 0
        self.m.still_at = xy
        self._watch_place(state)
        if self.m.still_steps >= self.s.escape_after_steps and not self.m.plan:
            self.m.still_steps = 0
            self.m.plan = deque(self._escape(state))
        if self.m.blocked_moves >= self.s.max_blocked_moves:
            self.m.blocked_moves = 0
            self.m.plan = deque(["turn_left"] * 3)  # face away from what keeps blocking us
        if self.m.plan:
            return Decision(self.m.plan.popleft(), "recover")
        if self.m.way_back is not None:
            decision = self._back_out(state)
            if decision is not None:
                return decision
        targets = self.target_objects(state)
        if targets:
            decision = self._approach(state, targets)
            if decision is not None:
                return decision
        return self._explore(state)

    def _watch_place(self, state: MapState) -> None:
        """The stall watchdog: ``stall_steps`` steps within ``stall_radius_m`` of one point
        (the anchor moves when the agent gets farther, as the sim's `stuck` measure does)
        give the spot up. Whatever kept the agent there is a frontier near it (one in a
        nook behind a cabinet that neither the planning grid nor the last resort's can
        reach; the agent wedged between chairs and squeezing at the nearest one), or one
        the agent set out for from there and could not walk towards (the discrete moves
        stall in a corner, frontier after frontier, suites_0000_ep004). Neither is chosen
        again (:meth:`_dead`), so the agent turns to the next; and it backs out the way it
        came (:meth:`_back_out`), since a nook it walked into between pieces of furniture
        can close behind it on every map it plans on (open_plan_0002_ep007)."""
        if not self.s.stall_steps:
            return
        xy = (state.pose.x, state.pose.y)
        if self.m.anchor is None or math.dist(xy, self.m.anchor) > self.s.stall_radius_m:
            self.m.anchor, self.m.anchor_steps = xy, 0
            self.m.anchor_frontiers = set()
            return
        self.m.anchor_steps += 1
        if self.m.anchor_steps >= self.s.stall_steps:
            self.m.dead_spots.append(self.m.anchor)
            self.m.dead_frontiers |= self.m.anchor_frontiers
            self.m.anchor_steps = 0
            self.m.frontier_id = None
            self.m.way_back = way_back(state.trail_xy, self.m.anchor,
                                       self.s.stall_radius_m + 0.5)
            self.m.way_back_steps = 0

    def _back_out(self, state: MapState) -> Decision | None:
        """One step towards :attr:`_Memory.way_back`, replanned at every step on the last
        resort's thinner grid, where the agent's own trail is navigable
        (:meth:`MapState.thin_grid`): a partial move is not reversible by replaying it,
        and a replayed trail runs into what the partial move stopped at. Done within
        0.3 m of the point, when no move gets closer, or after ``stall_steps`` steps."""
        gx, gy = self.m.way_back
        self.m.way_back_steps += 1
        if (math.hypot(state.pose.x - gx, state.pose.y - gy) <= 0.3
                or self.m.way_back_steps > self.s.stall_steps):
            self.m.way_back = None
            return None
        radius = self.s.squeeze_radius_m
        grid = (state.thin_grid(radius) if 0.0 < radius < state.agent_radius_m
                else state.grid)
        xs, ys = grid.cell_centres()
        goal = ((xs - gx) ** 2 + (ys - gy) ** 2 <= 0.3 ** 2) & grid.navigable
        plan = FieldFollower(grid, distance_field(grid, goal), self.s.motion).plan(state.pose)
        if not plan:
            self.m.way_back = None
            return None
        return Decision(plan[0], "back_out")

    def _dead(self, frontier: Frontier) -> bool:
        """Whether the stall watchdog gave ``frontier`` up: its view point lies near a spot
        given up, or the agent set out for it from there."""
        if frontier.id in self.m.dead_frontiers:
            return True
        vx, vy = frontier.viewpoint_xy_m
        return any(math.hypot(vx - x, vy - y) <= self.s.stall_radius_m
                   for x, y in self.m.dead_spots)

    def _escape(self, state: MapState) -> list[str]:
        """Turns towards the heading with the longest run of non-occupied cells, then one
        forward move, planned on the occupancy states, not on the inflated grid: where the
        inflated map boxes the agent in (a start in a tight corner, walls mapped thicker
        than they are) only a real move can tell, and a collision is remembered."""
        turn = math.radians(self.s.motion.turn_angle_deg)
        n = round(2 * math.pi / turn)
        grid, states = state.grid, state.states
        best_k, best_free = 0, -1.0
        for k in range(-(n // 2) + 1, n // 2 + 1):
            yaw = state.pose.yaw_rad + k * turn
            free = 0.0
            for d in np.arange(grid.cell_m, self.s.escape_probe_m, grid.cell_m):
                r, c = grid.world_to_cell(state.pose.x + d * math.cos(yaw),
                                          state.pose.y + d * math.sin(yaw))
                if not grid.in_bounds(r, c) or states[r, c] == OCCUPIED:
                    break
                free = d
            if free > best_free + 1e-9 or (abs(free - best_free) <= 1e-9
                                           and abs(k) < abs(best_k)):
                best_k, best_free = k, free
        action = "turn_left" if best_k >= 0 else "turn_right"
        return [action] * abs(best_k) + ["move_forward"]

    def _follow(self, state: MapState, goal: np.ndarray) -> str | None:
        """The first action towards ``goal``; a turn when the field is reachable but no
        move sequence descends it (a discretisation stall); None when unreachable."""
        field_m = distance_field(state.grid, goal)
        follower = FieldFollower(state.grid, field_m, self.s.motion)
        if self.s.progress_steps:        # only the progress watchdog reads it
            self.m.follow_value_m = follower.value(state.pose)
        plan = follower.plan(state.pose)
        if plan:
            self.m.stalls = 0
            return plan[0]
        reachable = np.isfinite(field_m[self._near_agent(state)]).any()
        if reachable and self.m.stalls < self.s.max_stalls:
            self.m.stalls += 1
            return "turn_left"
        self.m.stalls = 0
        return None

    def _approach(self, state: MapState, targets: list[ObjectInstance]) -> Decision | None:
        goal = self._approach_mask(state, targets)
        row, col = state.grid.world_to_cell(state.pose.x, state.pose.y)
        at = (float(targets[0].centroid_xyz_m[0]), float(targets[0].centroid_xyz_m[1]))
        if state.grid.in_bounds(row, col) and goal[row, col]:
            if self.instance.active and not self.instance.may_stop(targets[0]):
                # TextInstanceNav: hold, looking left and right, until the verdict lands
                self.m.holds += 1
                return Decision("turn_left" if self.m.holds % 2 else "turn_right", "verify",
                                at)
            return Decision("stop", "stop_at_target", at)
        action = self._follow(state, goal) if goal.any() else None
        return Decision(action, "approach", at) if action else None

    def _explore(self, state: MapState) -> Decision:
        frontier = self._current_frontier(state)
        while frontier is not None:
            vx, vy = frontier.viewpoint_xy_m
            wide = frontier.id in self.m.wide_goal
            reach_m = (self.s.viewpoint_wide_m if wide else self.s.viewpoint_goal_m) + 0.1
            if math.hypot(state.pose.x - vx, state.pose.y - vy) <= reach_m:
                turn = turn_towards(state.pose, frontier.centroid_xy_m,
                                    self.s.motion.turn_angle_deg)
                if turn is not None:
                    return Decision(turn, "look", frontier.centroid_xy_m)
                self.m.looked_at.add(frontier.id)
            else:
                self.m.anchor_frontiers.add(frontier.id)
                action = self._follow(state, self._viewpoint_mask(state, (vx, vy), wide))
                if action is not None and not self._no_progress(frontier.id):
                    return Decision(action, "explore", (vx, vy))
                if action is not None:        # the watchdog gave up on it: choose again
                    self.m.unreachable.add(frontier.id)
                    self.m.gave_up += 1
                    self.m.frontier_id = None
                    frontier = self._current_frontier(state)
                    continue
                if not wide:
                    # A viewpoint against a wall or at the map's edge: the discrete moves
                    # may not get within 0.15 m of it; 0.5 m shows the frontier as well.
                    self.m.wide_goal.add(frontier.id)
                    continue
                self.m.unreachable.add(frontier.id)
            self.m.frontier_id = None
            frontier = self._current_frontier(state)
        if self.m.looked_at or self.m.unreachable or self._any_dead(state):
            # until those frontiers get another chance (a given-up spot's never do: with
            # only those left, the agent turns in place rather than stops)
            return self._look_from_afar(state) or self._squeeze(state) or self._wait(state)
        remaining = self._candidates(state)
        if remaining:
            # Frontiers remain but the agent's own choice gave none (the hsg agent's chosen
            # node may have no reachable frontier): never stop while a frontier is left.
            # Take the plain nearest one, or wait until the map changes.
            nearest = nearest_frontier(state, remaining, self._from_agent(state))
            if nearest is not None:
                self.m.frontier_id = nearest.id
                action = self._follow(state, self._viewpoint_mask(state,
                                                                   nearest.viewpoint_xy_m))
                if action is not None:
                    return Decision(action, "explore", nearest.viewpoint_xy_m)
            self.m.unreachable.update(f.id for f in remaining)
            return self._look_from_afar(state) or self._squeeze(state) or self._wait(state)
        return Decision("stop", "done")

    def _no_progress(self, frontier_id: int) -> bool:
        """The progress watchdog: whether the walk to ``frontier_id`` has gone
        ``progress_steps`` steps without getting ``progress_m`` closer (by the distance
        field of the step, :attr:`_Memory.follow_value_m`). It catches what the follower's
        ranking cannot see, e.g. a cycle between two cells (sessions 13 and 14:
        docs/journal/2026-12-18-s13-far120-tour-cycle.md, 2026-12-18-s14-table1-one-commit.md)."""
        if self.s.progress_steps == 0:
            return False
        d = self.m.follow_value_m
        if self.m.progress is None or self.m.progress[0] != frontier_id:
            self.m.progress = (frontier_id, d, 0)
            return False
        _, best, since = self.m.progress
        if d < best - self.s.progress_m:
            self.m.progress = (frontier_id, d, 0)
            return False
        self.m.progress = (frontier_id, best, since + 1)
        return since + 1 >= self.s.progress_steps

    def _look_from_afar(self, state: MapState) -> Decision | None:
        """With no frontier's view point reachable, walk to the reachable cells nearest the
        centre of a frontier, within ``look_from_m`` of it (those within 0.5 m of the
        nearest such distance), and look at it from there; each frontier once an episode.
        A frontier's view point is in the unknown space it borders; where furniture hid
        that space from every view so far (the free floor past an armchair in a hallway,
        open_plan_0001_ep008), no view point can be reached, and a look from the nearest
        place the map does reach shows the floor and opens the way."""
        radius = self.s.look_from_m
        if radius <= 0:
            return None
        from_agent = self._from_agent(state)
        xs, ys = state.grid.cell_centres()
        best: tuple[float, Frontier, np.ndarray] | None = None
        for f in state.frontiers:
            if (f.viewpoint_xy_m is None or f.id in self.m.seen_from_afar
                    or f.id in self.m.looked_at or self._dead(f)):
                continue
            cx, cy = f.centroid_xy_m
            dist = np.hypot(xs - cx, ys - cy)
            ok = (dist <= radius) & np.isfinite(from_agent)
            if not ok.any():
                continue
            goal = ok & (dist <= dist[ok].min() + 0.5)
            cost = float(from_agent[goal].min())
            if best is None or cost < best[0]:
                best = (cost, f, goal)
        if best is None:
            return None
        _, frontier, goal = best
        row, col = state.grid.world_to_cell(state.pose.x, state.pose.y)
        if state.grid.in_bounds(row, col) and goal[row, col]:
            turn = turn_towards(state.pose, frontier.centroid_xy_m, self.s.motion.turn_angle_deg)
            if turn is not None:
                return Decision(turn, "look_afar")
            self.m.seen_from_afar.add(frontier.id)
            return None
        action = self._follow(state, goal)
        if action is None:
            self.m.seen_from_afar.add(frontier.id)     # not to be tried again
            return None
        return Decision(action, "explore_afar")

    def _wait(self, state: MapState) -> Decision:
        """Turn in place until the map changes."""
        return Decision("turn_left", "wait")

    def _squeeze(self, state: MapState) -> Decision | None:
        """The last resort before turning in place: the nearest frontier that can be
        reached with obstacles inflated by ``squeeze_radius_m`` instead of the agent's
        radius, one step towards it. The mapper's obstacles are thicker than the real ones
        (depth noise, a cell's width): a 0.5 m passage between a wall and a piece of
        furniture, which the agent fits through, maps as blocked on the inflated grid, and
        an agent that walked in cannot plan its way out (the episodes with hundreds of
        `wait` steps in docs/journal/2026-12-14-s05-wait-fixes-lambda-seed300.md). A wrong
        guess costs collisions, which the collision points then record."""
        radius = self.s.squeeze_radius_m
        if not 0.0 < radius < state.agent_radius_m:
            return None
        thin = state.thin_grid(radius)
        frontiers = [f for f in state.frontiers if f.viewpoint_xy_m is not None
                     and f.id not in self.m.looked_at and not self._dead(f)]
        if not frontiers:
            return None
        from_agent = self._from_agent(state, thin)
        dists = [field_at(state, from_agent, f.viewpoint_xy_m) for f in frontiers]
        nearest = int(np.argmin(dists))
        if not math.isfinite(dists[nearest]):
            return None
        goal = self._viewpoint_mask(state, frontiers[nearest].viewpoint_xy_m, wide=True,
                                    grid=thin)
        plan = FieldFollower(thin, distance_field(thin, goal), self.s.motion).plan(state.pose)
        return Decision(plan[0], "squeeze") if plan else None

    def _viewpoint_mask(self, state: MapState, xy: tuple[float, float],
                        wide: bool = False, grid: NavGrid | None = None) -> np.ndarray:
        grid = grid or state.grid
        radius = self.s.viewpoint_wide_m if wide else self.s.viewpoint_goal_m
        xs, ys = grid.cell_centres()
        near = (xs - xy[0]) ** 2 + (ys - xy[1]) ** 2 <= radius ** 2
        return near & grid.navigable

    def _current_frontier(self, state: MapState):
        candidates = self._candidates(state)
        retry_due = (self.m.last_retry_step == 0
                     or state.step - self.m.last_retry_step >= self.s.retry_every_steps)
        if (retry_due and (self.m.looked_at or self.m.unreachable)
                and not self._reaches_any(state, candidates)):
            # The map has changed since those verdicts: give every frontier another chance.
            # "No candidate left" is not enough: candidates the agent cannot reach never
            # get a verdict (the choice skips them), and a frontier judged unreachable that
            # has since become reachable would be passed over for good while the agent
            # turns in place (house_0010_ep000: 300 steps of `wait` with a frontier 1.8 m
            # away on the inflated grid).
            # The collision points go too (from the next update): across a narrow passage
            # they can be what keeps it closed, and a real obstacle is hit again.
            self._retry(state)
            candidates = self._candidates(state)
        if not self.chooser.replans_every_step:
            for f in candidates:
                if f.id == self.m.frontier_id:
                    return f
        if not candidates:
            return None
        best = self.chooser.choose(state, candidates, self._from_agent(state))
        if best is not None:
            self.m.frontier_id = best.id
        return best

    def _retry(self, state: MapState) -> None:
        self.m.looked_at.clear()
        self.m.unreachable.clear()
        self.m.wide_goal.clear()
        state.forget_blocked()
        self.m.last_retry_step = state.step

    def _candidates(self, state: MapState) -> list:
        return [f for f in state.frontiers if f.viewpoint_xy_m is not None
                and f.id not in self.m.looked_at and f.id not in self.m.unreachable
                and not (self.m.dead_spots and self._dead(f))]

    def _any_dead(self, state: MapState) -> bool:
        return bool(self.m.dead_spots) and any(
            self._dead(f) for f in state.frontiers if f.viewpoint_xy_m is not None)

    def _reaches_any(self, state: MapState, frontiers: list) -> bool:
        """Whether the agent can reach the viewpoint of any of ``frontiers`` on M_t."""
        if not frontiers:
            return False
        return bool(reachable(state, frontiers, self._from_agent(state)))

    def _from_agent(self, state: MapState, grid: NavGrid | None = None) -> np.ndarray:
        """Geodesic distance (m) from the agent on ``grid`` (FMM; default the inflated
        planning grid), computed once per map update, pose and grid."""
        grid = grid or state.grid
        key = (state.step, id(grid), state.pose)
        if self._field_key == key and self._field is not None:
            return self._field
        row, col = grid.world_to_cell(state.pose.x, state.pose.y)
        start = np.zeros(grid.shape, dtype=bool)
        if grid.in_bounds(row, col):
            start[row, col] = True
        self._field = distance_field(grid, start | self._near_agent(state, grid=grid))
        self._field_key = key
        return self._field

    def _near_agent(self, state: MapState, radius_m: float = 0.3,
                    grid: NavGrid | None = None) -> np.ndarray:
        """Navigable cells near the agent (on ``grid``, default the planning grid): its own
        cell may be inside the inflation of an obstacle the mapper saw more conservatively
        than the sim's geometry."""
        grid = grid or state.grid
        xs, ys = grid.cell_centres()
        near = (xs - state.pose.x) ** 2 + (ys - state.pose.y) ** 2 <= radius_m ** 2
        return near & grid.navigable


def way_back(trail_xy: list[tuple[float, float]], away_from: tuple[float, float],
             distance_m: float) -> tuple[float, float] | None:
    """The latest of the agent's positions ``trail_xy`` farther than ``distance_m`` from
    ``away_from``: where it came from into that spot. None when it never was that far."""
    for xy in reversed(trail_xy):
        if math.dist(xy, away_from) > distance_m:
            return xy
    return None


def field_at(state: MapState, field_m: np.ndarray, xy: tuple[float, float]) -> float:
    """``field_m`` at ``xy``; for a point on a cell the inflated grid blocks (a viewpoint or
    an anchor next to an obstacle), the nearest finite value within four cells (0.2 m at
    5 cm); inf when there is none. Every agent judges reachability by this."""
    r, c = state.grid.world_to_cell(*xy)
    if not state.grid.in_bounds(r, c):
        return math.inf
    value = float(field_m[r, c])
    if math.isfinite(value):
        return value
    window = field_m[max(r - 4, 0):r + 5, max(c - 4, 0):c + 5]
    finite = window[np.isfinite(window)]
    return float(finite.min()) if finite.size else math.inf


def reachable(state: MapState, candidates: list[Frontier], from_agent: np.ndarray
              ) -> list[Frontier]:
    """The ``candidates`` whose view point the agent can reach on M_t (:func:`field_at`)."""
    return [f for f in candidates
            if math.isfinite(field_at(state, from_agent, f.viewpoint_xy_m))]


def nearest_frontier(state: MapState, candidates: list[Frontier], from_agent: np.ndarray
                     ) -> Frontier | None:
    """Yamauchi's rule: the frontier whose view point is geodesically nearest to the agent
    (the first of equals); None when none is reachable."""
    best, best_d = None, math.inf
    for f in candidates:
        d = field_at(state, from_agent, f.viewpoint_xy_m)
        if d < best_d:
            best, best_d = f, d
    return best
