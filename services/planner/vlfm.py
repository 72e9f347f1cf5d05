"""``vlfm``: the frontier choice of VLFM (Yokoyama et al., ICRA 2024), with no scene graph.

Each step, the gateway's ``frame_score`` of the frame (one image–text score of the whole
view against "Seems like there is a {target} ahead.") is fused into a value map on the
occupancy grid (:mod:`.value_map`: VLFM's cos² confidence over the field of view and its
confidence-weighted average), over the cells the frame saw: those a ray from the agent
reaches through free cells within the field of view and the depth range
(:func:`visible_cells`). A frontier's value is the median value of the seen cells within
``radius_m`` of its centre. As VLFM's ITM policy (v2) does, every step:

1. the reachable frontiers are sorted by value, best first (equal values: the nearer
   first; with no vision model, the offline scores are often exactly equal, e.g. every
   frame that saw nothing related scores the same floor, where VLFM's continuous
   image–text scores never tie);
2. the last frontier pursued is kept while it is still a frontier (by id, or one within
   ``radius_m`` of it) and its value is at least the value it had, less ``stick_margin``;
3. otherwise the best frontier whose (agent cell, frontier, top two values) was not the
   state of an earlier choice is taken (VLFM's acyclic enforcer: the same choice from the
   same place in the same situation means a loop);
4. if every frontier is such a repeat, the nearest.

No travel cost enters the choice, as in VLFM, except to break ties. Target detection,
approach, stop and motion are the shared follower's (:mod:`.follower`), so vlfm differs
from the other agents in the frontier choice alone. It never reads the scene graph, a
prior or ground truth.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from hsgnav.contracts.messages import Frontier
from hsgnav.nav.occupancy import FREE
from services.planner import value_map as vmap
from services.planner.agent import Task
from services.planner.follower import field_at, nearest_frontier, reachable
from services.planner.map_state import MapState


class VlfmSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``planner.vlfm.*``."""

    radius_m: float = 0.5          # a frontier's value: the median within this radius
    stick_margin: float = 0.01     # keep the last frontier unless its value fell by more
    min_confidence: float = 0.0    # value_map's confidence floor (VLFM's code lifts to 0.25)
    rays: int = 120                # rays cast over the field of view for the seen cells

    def __post_init__(self) -> None:
        if self.radius_m < 0 or self.stick_margin < 0 or self.rays < 2:
            raise ValueError("radius_m >= 0, stick_margin >= 0 and rays >= 2 are required, "
                             f"got {self.radius_m}, {self.stick_margin}, {self.rays}")
        if not 0.0 <= self.min_confidence < 1.0:
            raise ValueError(f"min_confidence: must be in [0, 1), got {self.min_confidence}")


def visible_cells(states: np.ndarray, origin_xy_m: tuple[float, float], cell_m: float,
                  pose_xy: tuple[float, float], yaw_rad: float, hfov_rad: float,
                  max_range_m: float, rays: int) -> np.ndarray:
    """bool [rows, cols]: the cells a frame from ``pose_xy`` sees, by ``rays`` rays spread
    over the field of view, each marching in half-cell steps through free cells and ending
    at the first cell that is not free (an obstacle, which it sees, or unknown space, which
    the depth image did not reach) or at ``max_range_m``."""
    rows, cols = states.shape
    seen = np.zeros(states.shape, dtype=bool)
    angles = yaw_rad + np.linspace(-hfov_rad / 2, hfov_rad / 2, rays)
    steps = np.arange(0.0, max_range_m, cell_m / 2)
    xs = pose_xy[0] + np.cos(angles)[:, None] * steps[None, :]
    ys = pose_xy[1] + np.sin(angles)[:, None] * steps[None, :]
    c = np.floor((xs - origin_xy_m[0]) / cell_m).astype(int)
    r = np.floor((ys - origin_xy_m[1]) / cell_m).astype(int)
    inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
    free = np.zeros(r.shape, dtype=bool)
    free[inside] = states[r[inside], c[inside]] == FREE
    # a ray sees its samples up to and including its first sample that is not free
    blocked_before = np.cumsum(~free, axis=1) - (~free)
    sees = inside & (blocked_before == 0)
    seen[r[sees], c[sees]] = True
    return seen


class FrameValues:
    """The value map an episode's frame scores build (shared by vlfm and apexnav)."""

    def __init__(self, settings: VlfmSettings) -> None:
        self.s = settings
        self.reset(Task(""))

    def reset(self, task: Task) -> None:
        self.task = task
        self.map: vmap.ValueMap | None = None
        self.scored = self.unscored = 0

    def observe(self, state: MapState) -> None:
        """Fuse the frame scores landing at this step (``state.frames``) into the value map,
        each over the cells its own frame saw, from its own pose and its step's occupancy
        (with ``answer_latency_steps`` k > 0 the score of step t lands at t + k)."""
        grid = state.grid
        if grid is None or state.pose is None:
            return
        origin = tuple(float(v) for v in grid.origin_xy)
        if self.map is None:
            self.map = vmap.empty(origin, grid.cell_m, grid.shape)
        elif self.map.origin_xy_m != origin or self.map.shape != grid.shape:
            self.map = vmap.reseat(self.map, origin, grid.shape)
        hfov = math.radians(self.task.hfov_deg)
        for frame in state.frames:
            if frame.score is None:
                self.unscored += 1
                continue
            pose = (frame.pose.x, frame.pose.y)
            seen = visible_cells(frame.states, frame.origin_xy, frame.cell_m, pose,
                                 frame.pose.yaw_rad, hfov, self.task.max_depth_m, self.s.rays)
            if frame.origin_xy != origin or seen.shape != grid.shape:
                seen = vmap.reseat_mask(seen, frame.origin_xy, origin, grid.shape,
                                        grid.cell_m)
            self.map = vmap.update(self.map, frame.score, pose, frame.pose.yaw_rad, hfov,
                                   self.task.max_depth_m, seen, self.s.min_confidence)
            self.scored += 1

    def value(self, frontier: Frontier) -> float:
        """The median value of the seen cells within ``radius_m`` of the frontier's centre."""
        if self.map is None:
            return 0.0
        return vmap.value_at(self.map, frontier.centroid_xy_m, self.s.radius_m)


class Vlfm:
    """A :class:`~services.planner.agent.FrontierChooser`: VLFM's value-map frontier."""

    knowledge = None
    replans_every_step = True        # the follower asks for the frontier at every step

    def __init__(self, settings: VlfmSettings | None = None) -> None:
        self.s = settings or VlfmSettings()
        self.values = FrameValues(self.s)
        self.reset(Task(""))

    def reset(self, task: Task) -> None:
        self.values.reset(task)
        self._last: tuple[int, tuple[float, float], float] | None = None  # id, xy, value
        self._states: set[tuple] = set()     # the acyclic enforcer's earlier choices
        self.counts = {"kept": 0, "best": 0, "cyclic_skipped": 0, "nearest": 0}

    def summary(self) -> dict[str, dict[str, int]]:
        counts = {**self.counts, "frames_scored": self.values.scored,
                  "frames_unscored": self.values.unscored}
        return {"choices": {k: v for k, v in counts.items() if v}}

    def observe(self, state: MapState) -> None:
        self.values.observe(state)

    def value(self, frontier: Frontier) -> float:
        return self.values.value(frontier)

    def choose(self, state: MapState, candidates: list[Frontier],
               from_agent: np.ndarray) -> Frontier | None:
        open_ = reachable(state, candidates, from_agent)
        if not open_:
            return None
        scored = sorted(((self.value(f), f) for f in open_),
                        key=lambda vf: (-vf[0], field_at(state, from_agent,
                                                         vf[1].viewpoint_xy_m), vf[1].id))
        top_two = tuple(round(v, 4) for v, _ in scored[:2])
        pick = self._kept(scored)
        if pick is not None:
            self.counts["kept"] += 1
        else:
            here = state.grid.world_to_cell(state.pose.x, state.pose.y)
            for value, f in scored:
                if (here, f.id, top_two) in self._states:
                    self.counts["cyclic_skipped"] += 1
                    continue
                pick = (value, f)
                self.counts["best"] += 1
                break
            if pick is None:
                nearest = nearest_frontier(state, open_, from_agent)
                pick = (self.value(nearest), nearest)
                self.counts["nearest"] += 1
            self._states.add((here, pick[1].id, top_two))
        value, frontier = pick
        self._last = (frontier.id, frontier.centroid_xy_m, value)
        return frontier

    def _kept(self, scored: list[tuple[float, Frontier]]) -> tuple[float, Frontier] | None:
        """The last frontier pursued (or one within ``radius_m`` of it), if its value has
        not fallen by more than ``stick_margin``."""
        if self._last is None:
            return None
        last_id, last_xy, last_value = self._last
        same = [vf for vf in scored if vf[1].id == last_id]
        if not same:
            same = [vf for vf in scored
                    if math.dist(vf[1].centroid_xy_m, last_xy) <= self.s.radius_m]
        if same and same[0][0] + self.s.stick_margin > last_value:
            return same[0]
        return None
