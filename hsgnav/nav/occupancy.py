"""Occupancy-grid states shared by the mapper (which builds M_t) and the planner (which
plans on it): cell values, and the navigability of an agent of a given radius."""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from hsgnav.nav.grid import NavGrid

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


@functools.lru_cache(maxsize=8)
def clearance_kernel(radius_cells: float) -> np.ndarray:
    """Offsets (i, j) with √(i² + j²) − ½ < radius: the cells an agent of that radius (in
    cells) would overlap under the clearance rule of :func:`navigable_cells`."""
    limit = radius_cells + 0.5 - 1e-9
    n = math.floor(limit)
    ij = np.arange(-n, n + 1)
    return (np.hypot(ij[:, None], ij[None, :]) < limit).astype(np.uint8)


def navigable_cells(states: np.ndarray, cell_m: float, agent_radius_m: float) -> np.ndarray:
    """FREE cells whose centre is at least ``agent_radius_m`` from every OCCUPIED cell.

    Distances are centre to centre minus half a cell (an occupied cell is a square), the
    same rule as the simulator's grid (``hsgnav.nav.grid``, a distance transform there).
    Computed as a dilation of OCCUPIED by :func:`clearance_kernel`, the same set at a
    tenth of the cost (tested). UNKNOWN is not navigable.
    """
    free = states == FREE
    if not states.size:
        return free
    occupied = (states == OCCUPIED).view(np.uint8)
    blocked = cv2.dilate(occupied, clearance_kernel(agent_radius_m / cell_m),
                         borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return free & (blocked == 0)


def navgrid_from_occupancy(states: np.ndarray, origin_xy: tuple[float, float], cell_m: float,
                           agent_radius_m: float) -> NavGrid:
    """A :class:`NavGrid` over an occupancy map, for the motion and geodesic helpers."""
    return NavGrid(origin_xy=(float(origin_xy[0]), float(origin_xy[1])), cell_m=cell_m,
                   obstacle=states == OCCUPIED,
                   navigable=navigable_cells(states, cell_m, agent_radius_m),
                   agent_radius_m=agent_radius_m)
