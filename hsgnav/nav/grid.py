"""The navigability grid: where the agent's centre may be.

A scene is rasterized at ``cell_m`` (5 cm by default) into obstacle cells, which are
  * walls (full-height slabs),
  * object parts whose vertical extent meets the agent's band (0.1 m, agent_height_m):
    a shelf board above the agent's head or a rug below 0.1 m does not block,
  * every cell whose centre lies outside all room polygons;
and navigable cells, whose centre is inside a room and at least ``agent_radius_m`` from
every obstacle cell. The clearance is the Euclidean distance transform between cell
centres minus half a cell, i.e. the distance to the obstacle cell's edge along the grid
axes; since obstacles mark every cell they overlap, the real clearance to the geometry
is ≥ the radius up to a few millimetres on diagonals. Habitat's defaults: radius
0.18 m, height 0.88 m (habitat-lab ObjectNav, ``SIMULATOR.AGENT_0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hsgnav.nav.footprint import part_footprints, wall_footprint
from hsgnav.nav.raster import polygon_mask, rasterize_footprint
from hsgnav.scene.model import Scene

FLOOR_CLEARANCE_M = 0.1  # parts entirely below this (rugs, mats) do not block the agent
_SNAP_CELLS = 1e-9  # so that round coordinates (1.5 on a 5 cm grid) land on one side


@dataclass(frozen=True, eq=False)
class NavGrid:
    """Rows run along +y, columns along +x; cell (0, 0) has its lower-left corner at
    ``origin_xy``. ``obstacle`` and ``navigable`` are bool arrays [rows, cols]."""

    origin_xy: tuple[float, float]
    cell_m: float
    obstacle: np.ndarray
    navigable: np.ndarray
    agent_radius_m: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.navigable.shape  # type: ignore[return-value]

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) = (floor((y - oy) / c), floor((x - ox) / c)); may be out of bounds.
        A point on a cell edge belongs to the cell above / right of it."""
        return (math.floor((y - self.origin_xy[1]) / self.cell_m + _SNAP_CELLS),
                math.floor((x - self.origin_xy[0]) / self.cell_m + _SNAP_CELLS))

    def world_to_cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised ``world_to_cell`` for points [..., 2]: (rows, cols) int arrays."""
        xy = np.asarray(xy, dtype=float)
        cols = np.floor((xy[..., 0] - self.origin_xy[0]) / self.cell_m + _SNAP_CELLS)
        rows = np.floor((xy[..., 1] - self.origin_xy[1]) / self.cell_m + _SNAP_CELLS)
        return rows.astype(np.int64), cols.astype(np.int64)

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of the cell's centre."""
        return (self.origin_xy[0] + (col + 0.5) * self.cell_m,
                self.origin_xy[1] + (row + 0.5) * self.cell_m)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(xs [1, cols], ys [rows, 1]) of all cell centres, for broadcasting."""
        rows, cols = self.shape
        xs = self.origin_xy[0] + (np.arange(cols) + 0.5) * self.cell_m
        ys = self.origin_xy[1] + (np.arange(rows) + 0.5) * self.cell_m
        return xs[None, :], ys[:, None]

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def is_navigable_xy(self, x: float, y: float) -> bool:
        row, col = self.world_to_cell(x, y)
        return self.in_bounds(row, col) and bool(self.navigable[row, col])


def grid_frame(scene: Scene, cell_m: float, margin_m: float):
    """Origin and shape of a grid covering the scene's bounds plus ``margin_m``."""
    min_x, min_y, max_x, max_y = scene.bounds_xy()
    origin = (min_x - margin_m, min_y - margin_m)
    cols = math.ceil((max_x + margin_m - origin[0]) / cell_m - _SNAP_CELLS)
    rows = math.ceil((max_y + margin_m - origin[1]) / cell_m - _SNAP_CELLS)
    return origin, (rows, cols)


def room_mask(scene: Scene, shape, origin_xy, cell_m: float) -> np.ndarray:
    """Cells whose centre lies inside some room polygon."""
    inside = np.zeros(shape, dtype=bool)
    for room in scene.rooms:
        inside |= polygon_mask(shape, origin_xy, cell_m, room.polygon)
    return inside


def wall_mask(scene: Scene, shape, origin_xy, cell_m: float) -> np.ndarray:
    """Cells overlapped by a wall slab."""
    out = np.zeros(shape, dtype=bool)
    for wall in scene.walls:
        rasterize_footprint(out, origin_xy, cell_m, wall_footprint(wall, scene.wall_height_m))
    return out


def object_obstacle_mask(scene: Scene, shape, origin_xy, cell_m: float,
                         band_m: tuple[float, float]) -> np.ndarray:
    """Cells overlapped by an object part whose height range meets ``band_m``."""
    out = np.zeros(shape, dtype=bool)
    for obj in scene.objects:
        for fp in part_footprints(obj):
            if fp.overlaps_band(*band_m):
                rasterize_footprint(out, origin_xy, cell_m, fp)
    return out


def build_nav_grid(scene: Scene, *, cell_m: float = 0.05, agent_radius_m: float = 0.18,
                   agent_height_m: float = 0.88, margin_m: float = 0.5) -> NavGrid:
    """Rasterize ``scene`` and inflate its obstacles by the agent's radius."""
    origin, shape = grid_frame(scene, cell_m, margin_m)
    in_room = room_mask(scene, shape, origin, cell_m)
    obstacle = ~in_room
    obstacle |= wall_mask(scene, shape, origin, cell_m)
    obstacle |= object_obstacle_mask(scene, shape, origin, cell_m,
                                     (FLOOR_CLEARANCE_M, agent_height_m))
    if obstacle.any():
        clearance_m = ndimage.distance_transform_edt(~obstacle) * cell_m - cell_m / 2
    else:
        clearance_m = np.full(shape, np.inf)
    navigable = ~obstacle & (clearance_m >= agent_radius_m - 1e-9)
    return NavGrid(origin, cell_m, obstacle, navigable, agent_radius_m)
