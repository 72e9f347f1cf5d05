"""The occupancy map M_t (paper Sec. 4.2): a growing 2-D grid of unknown / free / occupied.

Frames and cells follow :class:`hsgnav.nav.grid.NavGrid`: cell (row, col) covers
x in [ox + col·c, ox + (col+1)·c) and y likewise with rows, rows along +y. The cells lie on
one world lattice, cell g = [g·c, (g+1)·c) on each axis, so a map cell is exactly a cell of
any grid whose origin is a multiple of c (the simulator's ground truth is).

Per frame (:meth:`OccupancyMap.integrate`):

* **Obstacles.** Depth pixels (every ``stride_px``-th) are back-projected; a point whose
  height z lies in the open band (obstacle_min_height_m, obstacle_max_height_m),
  5 mm inside its edges, and whose horizontal range is ≤ max_range_m marks its cell
  OCCUPIED. Higher points (a shelf above the agent's head) and the floor do not block, as
  in the simulator's navigability rule (open band; the margin keeps the top of a 0.1 m
  shower tray, seen at 0.1 m ± float noise, out, as the ground truth leaves it). The top
  of the band, 0.95 m, is 7 cm above the agent's height (0.88 m, the camera's too): a
  part that reaches a few millimetres below the agent's top blocks it in the simulator,
  but from the camera at that height only its face above 0.88 m shows. Kitchen worktops
  are such parts (0.876–0.918 m in the generator), and where one overhangs its body (an
  island's 0.2 m breakfast bar) a band ending at 0.88 m left the overhang FREE: agents
  collided there and turned in place for hundreds of steps. Points up to 0.95 m map it;
  the price is that things hanging 0.88–0.95 m high (a lamp's shade) are mapped as
  obstacles although the agent would pass under them.
  Points are pushed ``surface_push_m`` (5 mm) away from the camera before binning, so a
  surface lying on a cell edge (walls of the generator sit on the 5 cm lattice) marks the
  cell behind the edge, the one the ground truth marks, instead of flickering between
  the two with float noise.
* **Free space: a visibility fan.** With no pitch, the pixels of image column u lie in one
  vertical plane through the camera, at bearing yaw − atan((u − cx)/fx), and a pixel of
  depth d is at horizontal range ρ = d·√(1 + ((u − cx)/fx)²). The free range of a column is
  the range of its nearest obstacle point, else of its farthest floor point (z below the
  band), capped at max_range_m. Readings above the band free nothing (a ray going up
  says nothing about the band below it). A column frees nothing if it has no such reading,
  or if one of its floor rows (rows whose ray meets the floor within the depth range) has
  no reading: there, 0 means "nearer than the depth minimum", e.g. a table top 0.4 m
  away above floor seen under it. The polygon camera → column end points, one per run of
  columns, is filled with ``cv2.fillPoly`` (cells whose centre is inside). The floor is
  invisible nearer than h / tan(VFOV / 2) (1.4 m for the ObjectNav camera), so the fan is
  what fills the near field; it cannot see an obstacle lower than 0.88 − 0.62·ρ m at
  range ρ (the bottom ray), e.g. the foot of a 0.54 m bed closer than 0.55 m: those cells
  are freed until a farther pose sees them.
* **Bridges.** The nearest obstacle points of adjacent columns closer than
  ``bridge_max_m`` are joined by an 8-connected line of OCCUPIED cells: a wall seen at a
  grazing angle, whose columns land several cells apart, stays closed (no FREE cell next
  to an UNKNOWN one behind it, which would be a spurious frontier). Gaps under 0.2 m are
  narrower than the agent (0.36 m), so no passage is closed.
* **Precedence.** States are ordered UNKNOWN < FREE < OCCUPIED and a frame writes with
  ``max``: OCCUPIED wins over FREE, within a frame and across frames (occupied cells are
  sticky: the world is static, and it keeps the low obstacles above once seen).

The grid starts as one chunk (``chunk_m`` square) around the first pose and grows by whole
chunks, on a chunk lattice anchored at that pose, when a frame writes outside it; memory is
bounded by the explored extent plus at most a chunk on each side.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from hsgnav.contracts.messages import MAX_GRID_AREA, MAX_GRID_CELLS
from hsgnav.geometry import PinholeCamera
from hsgnav.nav.grid import NavGrid
from hsgnav.nav.occupancy import FREE, OCCUPIED, UNKNOWN, navigable_cells  # noqa: F401

# UNKNOWN < FREE < OCCUPIED: the uint8 cell states, ordered by precedence (re-exported).
_SNAP_CELLS = 1e-9  # as NavGrid: a point on a cell edge belongs to the cell above / right
_FILL_SHIFT = 4  # fillPoly's fractional bits: vertices at 1/16 cell
_BAND_MARGIN_M = 0.005  # a point must be this far inside the open height band (see doc)


@dataclass(frozen=True)
class OccupancySettings:
    cell_m: float = 0.05
    obstacle_min_height_m: float = 0.1     # points between these heights are obstacles
    obstacle_max_height_m: float = 0.95    # see the module doc: 7 cm above the agent's head
    stride_px: int = 2                     # pixel subsampling of the depth image
    chunk_m: float = 4.0                   # the grid grows by whole chunks
    max_range_m: float = 5.0
    surface_push_m: float = 0.005          # obstacle points are pushed this far away from the
    #                                        camera before binning (see module doc)
    bridge_max_m: float = 0.2              # adjacent columns' surfaces closer than this are
    #                                        joined by a line of OCCUPIED cells

    def __post_init__(self) -> None:
        if self.cell_m <= 0 or self.stride_px < 1 or self.max_range_m <= 0:
            raise ValueError("need cell_m > 0, stride_px >= 1 and max_range_m > 0")
        if self.chunk_m < self.cell_m:
            raise ValueError(f"chunk_m must be >= cell_m, got {self.chunk_m}")
        if self.obstacle_min_height_m >= self.obstacle_max_height_m:
            raise ValueError("need obstacle_min_height_m < obstacle_max_height_m")


@dataclass(frozen=True, eq=False)
class _ColumnGeometry:
    """Per-camera constants of the sampled pixel grid (see :func:`_column_geometry`)."""

    rows_px: np.ndarray          # sampled image rows [H']
    cols_px: np.ndarray          # sampled image columns [W']
    ray_x: np.ndarray            # (u − cx)/fx per sampled column [W'] (float32)
    ray_y: np.ndarray            # (v − cy)/fy per sampled row [H', 1] (float32)
    range_per_depth: np.ndarray  # √(1 + ray_x²) [W'] (float32): ρ = d · this
    bearing_rad: np.ndarray      # −atan(ray_x) [W']: the column's bearing relative to yaw


@functools.lru_cache(maxsize=8)
def _column_geometry(camera: PinholeCamera, stride_px: int) -> _ColumnGeometry:
    rows = np.arange(stride_px // 2, camera.height_px, stride_px)
    cols = np.arange(stride_px // 2, camera.width_px, stride_px)
    ray_x = (cols - camera.cx_px) / camera.fx_px
    ray_y = ((rows - camera.cy_px) / camera.fy_px).astype(np.float32)[:, None]
    return _ColumnGeometry(rows, cols, ray_x.astype(np.float32), ray_y,
                           np.sqrt(1.0 + ray_x ** 2).astype(np.float32), -np.arctan(ray_x))


class OccupancyMap:
    """M_t: uint8 ``grid`` [rows, cols] of UNKNOWN / FREE / OCCUPIED, growing by chunks."""

    def __init__(self, settings: OccupancySettings = OccupancySettings()) -> None:
        self.settings = settings
        self.cell_m = settings.cell_m
        self._chunk_cells = max(1, round(settings.chunk_m / settings.cell_m))
        self._anchor_rc: tuple[int, int] | None = None  # global cell of the chunk lattice
        self._origin_rc = (0, 0)  # global (row, col) of local cell (0, 0)
        self.grid = np.zeros((0, 0), dtype=np.uint8)

    @classmethod
    def from_grid(cls, grid: np.ndarray, origin_cell: tuple[int, int] = (0, 0),
                  settings: OccupancySettings = OccupancySettings()) -> OccupancyMap:
        """A map holding a copy of ``grid`` (uint8 states) with cell (0, 0) at world-lattice
        cell ``origin_cell`` (row, col); later growth is by chunks anchored there."""
        occ = cls(settings)
        occ.grid = np.array(grid, dtype=np.uint8)
        occ._origin_rc = occ._anchor_rc = (int(origin_cell[0]), int(origin_cell[1]))
        return occ

    # -- frames --------------------------------------------------------------------------

    @property
    def origin_xy(self) -> tuple[float, float]:
        """World (x, y) of the lower-left corner of cell (0, 0)."""
        return (self._origin_rc[1] * self.cell_m, self._origin_rc[0] * self.cell_m)

    @property
    def origin_cell(self) -> tuple[int, int]:
        """(row, col) of cell (0, 0) on the world lattice (cell g covers [g·c, (g+1)·c)).
        Local (r, c) = global − origin_cell; it changes only when the grid grows."""
        return self._origin_rc

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape  # type: ignore[return-value]

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) holding world (x, y); may be out of bounds."""
        return (math.floor(y / self.cell_m + _SNAP_CELLS) - self._origin_rc[0],
                math.floor(x / self.cell_m + _SNAP_CELLS) - self._origin_rc[1])

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of the cell's centre."""
        return ((self._origin_rc[1] + col + 0.5) * self.cell_m,
                (self._origin_rc[0] + row + 0.5) * self.cell_m)

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.grid.shape[0] and 0 <= col < self.grid.shape[1]

    # -- queries -------------------------------------------------------------------------

    def explored_area_m2(self) -> float:
        """Known (free or occupied) cells × cell area."""
        return float(np.count_nonzero(self.grid)) * self.cell_m ** 2

    def navigable(self, agent_radius_m: float = 0.18) -> np.ndarray:
        """FREE cells whose centre is ≥ agent_radius_m from every OCCUPIED cell (bool).

        The clearance rule of :func:`hsgnav.nav.grid.build_nav_grid`: Euclidean distance
        between cell centres (``distance_transform_edt``) minus half a cell. Computed as a
        dilation of OCCUPIED by the disc {(i, j): √(i² + j²) < r/c + ½} (cells), which is
        the same set (tested) at a tenth of the cost. UNKNOWN is not navigable.
        """
        return navigable_cells(self.grid, self.cell_m, agent_radius_m)

    def to_navgrid(self, agent_radius_m: float = 0.18) -> NavGrid:
        """The map as a :class:`NavGrid` (obstacle = OCCUPIED, navigable as above), so the
        planner can reuse :mod:`hsgnav.nav.motion` and :mod:`hsgnav.nav.geodesic`."""
        return NavGrid(self.origin_xy, self.cell_m, self.grid == OCCUPIED,
                       self.navigable(agent_radius_m), agent_radius_m)

    # -- integration ---------------------------------------------------------------------

    def integrate(self, depth_m: np.ndarray, camera: PinholeCamera, x_m: float, y_m: float,
                  yaw_rad: float) -> tuple[int, int, int, int]:
        """Fuse one depth frame taken from agent pose (x, y, yaw).

        Returns the window (row0, row1, col0, col1), half-open, of the cells whose state
        changed, in the grid after any growth (row0 == row1 when nothing changed). If the
        grid grew, ``origin_cell`` moved: shift cached arrays by the difference.
        """
        obs = self._observe(depth_m, camera, x_m, y_m, yaw_rad)
        camera_rc = np.array([[y_m, x_m]]) / self.cell_m
        written = [w for w in [camera_rc, obs.obstacle_rc, *obs.fans, *obs.bridges] if len(w)]
        lo = np.floor(np.min([w.min(axis=0) for w in written], axis=0)).astype(np.int64)
        hi = np.floor(np.max([w.max(axis=0) for w in written], axis=0)).astype(np.int64) + 1
        self._cover(lo, hi, np.floor(camera_rc[0]).astype(np.int64))
        r0, c0 = lo - self._origin_rc
        r1, c1 = hi - self._origin_rc
        window = self.grid[r0:r1, c0:c1]
        before = window.copy()
        _draw(window, obs.fans, lo, FREE, fill=True)
        _draw(window, obs.bridges, lo, OCCUPIED, fill=False)
        local = obs.obstacle_rc - lo
        window[local[:, 0], local[:, 1]] = OCCUPIED
        return _changed_window(before != window, r0, c0)

    def _observe(self, depth_m: np.ndarray, camera: PinholeCamera, x_m: float, y_m: float,
                 yaw_rad: float) -> _Observation:
        """Obstacle points and the per-column visibility fan of one frame."""
        s = self.settings
        geo = _column_geometry(camera, s.stride_px)
        d = depth_m[geo.rows_px[:, None], geo.cols_px[None, :]]  # [H', W'], 0 = no reading
        height = camera.height_m - geo.ray_y * d
        rho = d * geo.range_per_depth
        obstacle = ((d > 0) & (height > s.obstacle_min_height_m + _BAND_MARGIN_M)
                    & (height < s.obstacle_max_height_m - _BAND_MARGIN_M)
                    & (rho <= s.max_range_m))
        nearest = np.where(obstacle, rho, np.inf).min(axis=0)  # inf: no obstacle
        floor_far = np.where(height < s.obstacle_min_height_m, rho, 0.0).max(axis=0)
        free_range = np.minimum(np.where(np.isfinite(nearest), nearest, floor_far),
                                s.max_range_m)  # 0: frees nothing
        free_range[((d == 0) & _floor_rows(geo, camera)).any(axis=0)] = 0.0  # too near
        bearings = yaw_rad + geo.bearing_rad
        apex = np.array([y_m, x_m])
        fans = _runs(_polar_to_cells(apex, bearings, free_range, self.cell_m), free_range > 0,
                     prepend=apex / self.cell_m)
        has_obstacle = np.isfinite(nearest)
        surface = _polar_to_cells(apex, bearings, np.where(has_obstacle, nearest, 0.0)
                                  + s.surface_push_m, self.cell_m)
        gap_m = np.hypot(*np.diff(surface, axis=0).T) * self.cell_m
        bridges = _runs(surface, has_obstacle, joined=gap_m <= s.bridge_max_m)
        return _Observation(fans, bridges, self._obstacle_cells(d, obstacle, geo, x_m, y_m,
                                                                yaw_rad))

    def _obstacle_cells(self, d: np.ndarray, obstacle: np.ndarray, geo: _ColumnGeometry,
                        x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        """Global cells [N, 2] of the obstacle points, pushed ``surface_push_m`` along their
        ray (:func:`hsgnav.geometry.backproject`'s formulas on the sampled pixels)."""
        i, j = np.nonzero(obstacle)
        pushed = d[i, j] + self.settings.surface_push_m / geo.range_per_depth[j]
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        right = geo.ray_x[j] * pushed
        cells = np.empty((len(i), 2), dtype=np.int64)
        cells[:, 0] = np.floor((y_m + pushed * s - right * c) / self.cell_m + _SNAP_CELLS)
        cells[:, 1] = np.floor((x_m + pushed * c + right * s) / self.cell_m + _SNAP_CELLS)
        return cells

    def _cover(self, lo_rc: np.ndarray, hi_rc: np.ndarray, camera_rc: np.ndarray) -> None:
        """Grow the grid by whole chunks so that global cells [lo, hi) are inside it; the
        first call allocates the chunk centred on the camera's cell."""
        n = self._chunk_cells
        if self._anchor_rc is None:
            self._anchor_rc = (int(camera_rc[0]) - n // 2, int(camera_rc[1]) - n // 2)
            self._origin_rc = self._anchor_rc
            self.grid = np.zeros((n, n), dtype=np.uint8)
        anchor = np.array(self._anchor_rc)
        old_lo = np.array(self._origin_rc)
        old_hi = old_lo + np.array(self.grid.shape)
        if np.all(lo_rc >= old_lo) and np.all(hi_rc <= old_hi):
            return
        new_lo = anchor + np.floor_divide(np.minimum(lo_rc, old_lo) - anchor, n) * n
        new_hi = anchor - np.floor_divide(anchor - np.maximum(hi_rc, old_hi), n) * n
        shape = tuple(int(k) for k in new_hi - new_lo)
        if max(shape) > MAX_GRID_CELLS or shape[0] * shape[1] > MAX_GRID_AREA:
            # what a MapUpdate may carry (a pose 9 km away once asked for 180k x 180k cells)
            raise ValueError(f"pose: the map would grow to {shape[0]} x {shape[1]} cells "
                             f"(at most {MAX_GRID_CELLS} a side, {MAX_GRID_AREA} in all)")
        grid = np.zeros(shape, dtype=np.uint8)
        off = old_lo - new_lo
        grid[off[0]:off[0] + self.grid.shape[0], off[1]:off[1] + self.grid.shape[1]] = self.grid
        self.grid = grid
        self._origin_rc = (int(new_lo[0]), int(new_lo[1]))


@dataclass(frozen=True, eq=False)
class _Observation:
    """One frame in global cell units ((row, col) = (y, x) / cell_m, float)."""

    fans: list[np.ndarray]      # free polygons: the camera, then column endpoints
    bridges: list[np.ndarray]   # polylines joining adjacent columns' nearest surfaces
    obstacle_rc: np.ndarray     # int [N, 2] cells of the obstacle points


def _polar_to_cells(apex_yx: np.ndarray, bearing_rad: np.ndarray, range_m: np.ndarray,
                    cell_m: float) -> np.ndarray:
    """Points at ``range_m`` along ``bearing_rad`` from the apex, as (row, col) [N, 2]."""
    offsets = np.stack([np.sin(bearing_rad), np.cos(bearing_rad)], axis=-1) * range_m[:, None]
    return (offsets + apex_yx) / cell_m


def _runs(points: np.ndarray, keep: np.ndarray, joined: np.ndarray | None = None,
          prepend: np.ndarray | None = None) -> list[np.ndarray]:
    """Split ``points`` into runs of consecutive kept points; ``joined[k]`` False also
    breaks the run between points k and k + 1. ``prepend`` starts every run."""
    breaks = ~keep[:-1] | ~keep[1:]
    if joined is not None:
        breaks |= ~joined
    bounds = np.concatenate([[0], np.flatnonzero(breaks) + 1, [len(points)]])
    runs = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if keep[a]:
            run = points[a:b]
            runs.append(run if prepend is None else np.concatenate([prepend[None], run]))
    return runs


def _draw(window: np.ndarray, shapes: list[np.ndarray], lo_rc: np.ndarray, state: int,
          fill: bool) -> None:
    """Raise the cells of ``window`` (global cell ``lo_rc`` at its (0, 0)) covered by the
    polygons (``fill``) or polylines to ``state``, never lowering a cell (max).

    Pixel coordinates are cell centres: global (row, col) → (col, row) − lo − ½; fillPoly
    fills the cells whose centre is inside, polylines the 8-connected cells along a line.
    """
    if not shapes:
        return
    scale = float(1 << _FILL_SHIFT)
    pts = [np.round((p[:, ::-1] - lo_rc[::-1] - 0.5) * scale).astype(np.int32) for p in shapes]
    mask = np.zeros(window.shape, dtype=np.uint8)
    if fill:
        cv2.fillPoly(mask, pts, state, lineType=cv2.LINE_8, shift=_FILL_SHIFT)
    else:
        cv2.polylines(mask, pts, False, state, lineType=cv2.LINE_8, shift=_FILL_SHIFT)
    np.maximum(window, mask, out=window)


@functools.lru_cache(maxsize=8)
def _floor_rows(geo: _ColumnGeometry, camera: PinholeCamera) -> np.ndarray:
    """Sampled rows [H', 1] whose ray meets the floor within the depth range (floor depth
    h / ray_y ≤ max_depth − 5 cm): there, no reading means something nearer than the
    minimum depth."""
    return geo.ray_y * (camera.max_depth_m - 0.05) > camera.height_m


def _changed_window(changed: np.ndarray, r0: int, c0: int) -> tuple[int, int, int, int]:
    rows = np.flatnonzero(changed.any(axis=1))
    if not len(rows):
        return (r0, r0, c0, c0)
    cols = np.flatnonzero(changed.any(axis=0))
    return (r0 + int(rows[0]), r0 + int(rows[-1]) + 1, c0 + int(cols[0]), c0 + int(cols[-1]) + 1)
