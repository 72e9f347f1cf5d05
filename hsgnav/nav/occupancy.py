"""Occupancy-grid states shared by the mapper (which builds M_t) and the planner (which
plans on it): cell values, and the navigability of an agent of a given radius."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from hsgnav.nav.grid import NavGrid

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


def navigable_cells(states: np.ndarray, cell_m: float, agent_radius_m: float) -> np.ndarray:
    """FREE cells whose centre is at least ``agent_radius_m`` from every OCCUPIED cell.

    Distances are centre to centre minus half a cell (an occupied cell is a square), the
    same rule as the simulator's grid (``hsgnav.nav.grid``). UNKNOWN is not navigable.
    """
    free = states == FREE
    occupied = states == OCCUPIED
    if not occupied.any():
        return free
    clearance_m = ndimage.distance_transform_edt(~occupied) * cell_m - cell_m / 2
    return free & (clearance_m >= agent_radius_m)


def navgrid_from_occupancy(states: np.ndarray, origin_xy: tuple[float, float], cell_m: float,
                           agent_radius_m: float) -> NavGrid:
    """A :class:`NavGrid` over an occupancy map, for the motion and geodesic helpers."""
    return NavGrid(origin_xy=(float(origin_xy[0]), float(origin_xy[1])), cell_m=cell_m,
                   obstacle=states == OCCUPIED,
                   navigable=navigable_cells(states, cell_m, agent_radius_m),
                   agent_radius_m=agent_radius_m)
