"""The planner's view of M_t and O_t: the folded ``MapUpdate``s (``hsgnav.map_view``)
plus what planning needs on top: the navigability grid for the agent's radius and the
collision points the depth camera did not show."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from hsgnav.contracts.messages import Frontier, MapUpdate, ObjectInstance
from hsgnav.map_view import MapSnapshot
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.motion import Pose2D
from hsgnav.nav.occupancy import OCCUPIED, navgrid_from_occupancy


@dataclass(frozen=True, eq=False)
class ScoredFrame:
    """A frame's score (vlfm) with where it was taken: the step, the pose and the occupancy
    of that step, so that a score landing k steps later (issue 24) is spread over what that
    frame saw, not over what the agent sees when it lands."""

    step: int
    score: float | None                   # None: the gateway did not answer
    pose: Pose2D
    states: np.ndarray                    # that step's occupancy (never mutated)
    origin_xy: tuple[float, float]
    cell_m: float


@dataclass
class MapState:
    episode_uid: str
    agent_radius_m: float = 0.18
    step: int = -1
    pose: Pose2D | None = None
    grid: NavGrid | None = None
    states: np.ndarray | None = None
    frontiers: list[Frontier] = field(default_factory=list)
    blocked_xy: list[tuple[float, float]] = field(default_factory=list)
    blocked_step: list[int] = field(default_factory=list)   # when each point was added
    blocked_ttl_steps: int = 100      # a collision point is forgotten after this many steps
    snapshot: MapSnapshot | None = None
    collided: bool = False
    frames: list[ScoredFrame] = field(default_factory=list)  # frame scores landing now
    trail_xy: list[tuple[float, float]] = field(default_factory=list)  # the agent's path
    _thin: tuple[float, NavGrid] | None = field(default=None, repr=False)

    @property
    def objects(self) -> dict[int, ObjectInstance]:
        return self.snapshot.objects if self.snapshot else {}

    def apply(self, update: MapUpdate) -> None:
        """Fold one update in (updates of one episode, in step order)."""
        if self.snapshot is None:
            self.snapshot = MapSnapshot(self.episode_uid)
        self.snapshot.apply(update)
        self.step = update.step
        self.frames = []
        self.collided = update.collided
        self.pose = Pose2D(update.pose.x_m, update.pose.y_m, update.pose.yaw_rad)
        if not self.trail_xy or self.trail_xy[-1] != (self.pose.x, self.pose.y):
            self.trail_xy.append((self.pose.x, self.pose.y))
        self.frontiers = list(update.frontiers)
        states = update.occupancy.to_numpy().copy()
        self._mark_blocked(states, update.origin_xy_m, update.cell_m)
        self.states = states
        self.grid = navgrid_from_occupancy(states, update.origin_xy_m, update.cell_m,
                                           self.agent_radius_m)
        self._carve_agent(self.grid)
        self._thin = None

    def frame(self, score: float | None = None) -> ScoredFrame:
        """This step's frame, with ``score``."""
        return ScoredFrame(self.step, score, self.pose, self.states,
                           tuple(float(v) for v in self.grid.origin_xy), self.grid.cell_m)

    def set_pose(self, step: int, pose: Pose2D) -> None:
        """An agent without a map (the oracle): only the step and the pose."""
        self.step, self.pose = step, pose

    def thin_grid(self, radius_m: float) -> NavGrid:
        """The same map with obstacles inflated by ``radius_m`` (less than the agent's
        radius) instead, and the agent's own path navigable: for the planner's last resort
        when nothing can be reached on :attr:`grid` (``FollowerSettings.squeeze_radius_m``).
        Built once per update.

        The path is what the agent has walked, so it can be walked back, whatever the map
        has made of it since: the mapper's walls thicken as more depth comes in, and a
        nook the agent entered on a line of navigable cells (between a sofa and a side
        table) can close behind it (house_0014_ep006: 287 steps of `wait` in such a nook).
        Cells that are OCCUPIED stay blocked (the collision points among them)."""
        if self._thin is None or self._thin[0] != radius_m:
            grid = navgrid_from_occupancy(self.states, self.grid.origin_xy, self.grid.cell_m,
                                          radius_m)
            self._carve_agent(grid)
            self._carve_trail(grid)
            self._thin = (radius_m, grid)
        return self._thin[1]

    def _carve_trail(self, grid: NavGrid) -> None:
        if len(self.trail_xy) < 2:
            return
        rows, cols = grid.world_to_cells(np.asarray(self.trail_xy))
        path = np.stack([cols, rows], axis=1).astype(np.int32).reshape(-1, 1, 2)
        mask = np.zeros(grid.shape, dtype=np.uint8)
        cv2.polylines(mask, [path], isClosed=False, color=1, thickness=1, lineType=cv2.LINE_4)
        grid.navigable[(mask > 0) & (self.states != OCCUPIED)] = True

    def _carve_agent(self, grid: NavGrid) -> None:
        """The agent stands where it is: its own cell is navigable even when the mapper's
        inflated obstacles (a conservative map) say otherwise, so it can always move out."""
        xs, ys = grid.cell_centres()
        r_m = grid.cell_m * 0.75
        near = (xs - self.pose.x) ** 2 + (ys - self.pose.y) ** 2 <= r_m ** 2
        grid.navigable[near & (self.states != OCCUPIED)] = True

    def forget_blocked(self) -> None:
        """Drop every collision point (from the next update on): they are guesses, and
        across a narrow passage they can close it for good."""
        self.blocked_xy.clear()
        self.blocked_step.clear()

    def add_blocked(self, x_m: float, y_m: float) -> None:
        """Remember a collision point the depth camera did not show (e.g. a thin leg), for
        ``blocked_ttl_steps``: a point guessed from a collision at a door jamb can close the
        doorway, and a real obstacle is hit, and remembered, again."""
        self.blocked_xy.append((x_m, y_m))
        self.blocked_step.append(self.step)

    def _mark_blocked(self, states: np.ndarray, origin_xy, cell_m: float) -> None:
        keep = [i for i, t in enumerate(self.blocked_step)
                if self.step - t < self.blocked_ttl_steps]
        self.blocked_xy = [self.blocked_xy[i] for i in keep]
        self.blocked_step = [self.blocked_step[i] for i in keep]
        for x, y in self.blocked_xy:
            row = int((y - origin_xy[1]) // cell_m)
            col = int((x - origin_xy[0]) // cell_m)
            if 0 <= row < states.shape[0] and 0 <= col < states.shape[1]:
                cv2.circle(states, (col, row), 1, OCCUPIED, -1)

    def footprint_mask(self, obj: ObjectInstance) -> np.ndarray:
        """The object's floor footprint rasterised on the current grid."""
        assert self.grid is not None
        mask = np.zeros(self.grid.shape, dtype=np.uint8)
        pts = np.asarray(obj.footprint_xy_m or [obj.centroid_xyz_m[:2]], dtype=np.float64)
        cols = (pts[:, 0] - self.grid.origin_xy[0]) / self.grid.cell_m
        rows = (pts[:, 1] - self.grid.origin_xy[1]) / self.grid.cell_m
        poly = np.stack([cols, rows], axis=1).round().astype(np.int32)
        if len(poly) >= 3:
            cv2.fillPoly(mask, [poly], 1)
        for c, r in poly:
            if 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1]:
                mask[r, c] = 1
        return mask.astype(bool)
