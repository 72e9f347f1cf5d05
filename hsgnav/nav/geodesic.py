"""Geodesic distances on the navigability grid by the Fast Marching Method.

``skfmm.distance`` solves the eikonal equation |∇T| = 1 from the zero level set of φ,
with non-navigable cells masked out (they neither carry nor pass the front). We set
φ = −1 on target cells and +1 elsewhere, so the zero level set lies half a cell outside
the targets; adding ``cell_m / 2`` to the positive distances turns them into distances
to the target cells' centres, and target cells get 0.

Discretisation: the scheme (skfmm's default second order, first order next to the
front) measures 4-connected grid paths smoothed by the eikonal update; on a 5 cm grid a
straight segment in an empty room comes out within about 1 % + 1 cell of its Euclidean
length (``tests/test_geodesic.py`` pins 2 % + 1 cell). Habitat's geodesics are exact
shortest paths on a navmesh; the residual is far below the 0.1 m success radius for
the paths that matter and a small bias on SPL's d0 (a few cm over 10 m).
"""

from __future__ import annotations

import numpy as np
import skfmm

from hsgnav.nav.grid import NavGrid


def distance_field(grid: NavGrid, target_mask: np.ndarray) -> np.ndarray:
    """Geodesic distance (float32 metres) from every cell to the nearest target cell.

    Targets are ``target_mask & grid.navigable``; 0 on them, ``np.inf`` on cells that
    are not navigable or cannot reach any target (including when no target is
    navigable, or a target component has no navigable neighbour).
    """
    targets = np.asarray(target_mask, dtype=bool) & grid.navigable
    field = np.full(grid.shape, np.inf, dtype=np.float32)
    if not targets.any():
        return field
    phi = np.where(targets, -1.0, 1.0)
    try:
        dist = skfmm.distance(np.ma.MaskedArray(phi, ~grid.navigable), dx=grid.cell_m)
    except ValueError:  # no zero contour: every target is isolated or fills its component
        field[targets] = 0.0
        return field
    values = np.ma.filled(dist, np.inf)  # skfmm masks the cells the front never reached
    reached = grid.navigable & np.isfinite(values) & (values > 0)
    field[reached] = values[reached] + grid.cell_m / 2
    field[targets] = 0.0
    return field


def geodesic_distance_xy(grid: NavGrid, field: np.ndarray, x: float, y: float) -> float:
    """The field read at the cell holding (x, y); inf outside the grid or unreachable."""
    row, col = grid.world_to_cell(x, y)
    if not grid.in_bounds(row, col):
        return float("inf")
    return float(field[row, col])


def geodesic_between(grid: NavGrid, a_xy: tuple[float, float],
                     b_xy: tuple[float, float]) -> float:
    """Geodesic distance between two points (cell centre to cell centre); inf when
    either is off the navigable cells or they are not connected."""
    row, col = grid.world_to_cell(*b_xy)
    if not grid.in_bounds(row, col) or not grid.navigable[row, col]:
        return float("inf")
    target = np.zeros(grid.shape, dtype=bool)
    target[row, col] = True
    return geodesic_distance_xy(grid, distance_field(grid, target), *a_xy)
