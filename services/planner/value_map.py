"""VLFM's value map (Yokoyama et al., ICRA 2024, Sec. IV-B), pure numpy, without IO.

A 2-D grid in the occupancy grid's geometry (cell (0, 0) has its lower-left corner at
``origin_xy_m``, rows run along +y, columns along +x, like :class:`hsgnav.nav.grid.NavGrid`)
holding per cell a value v in [0, 1] and a confidence c in [0, 1] (c = 0: never seen).

- Observation: one score s in [0, 1] per frame (the image-text similarity of the whole frame
  with "Seems like there is a {target} ahead.") is spread over the cells of the camera's
  view cone: apex at the agent's (x, y), axis along ``yaw_rad``, half-angle HFOV/2, cell
  centres at most ``max_range_m`` away, and, if given, only the ``visible`` cells (VLFM keeps
  the part of the cone the depth image reveals). Every other cell is left untouched.
- Confidence of the observation at a cell whose centre is seen at angle θ off the optical
  axis: ``c_new = cos²((θ / (HFOV/2)) · π/2)``, 1 on the axis and 0 at the cone's edge
  (the paper's form; the official code lifts it to ``m + (1 - m) · c_new`` with m = 0.25,
  available here as ``min_confidence``).
- Fusion, per cell with c_new > 0 (the paper's weighted average, the official code's
  ``use_max_confidence=False`` default):
  ``v ← (c_old · v_old + c_new · s) / (c_old + c_new)`` and
  ``c ← (c_old² + c_new²) / (c_old + c_new)``,
  i.e. the confidence is itself the confidence-weighted average of the two confidences, so
  it never exceeds max(c_old, c_new) ≤ 1 and a weak side view cannot overwrite a head-on one.
- Frontier value (:func:`value_at`): the value of the cell holding the frontier's point, or,
  with ``radius_m`` > 0, the median value of the seen cells within that radius (the code
  uses 0.5 m); 0.0 outside the grid or where nothing was seen.
- Growth (:func:`reseat`): the occupancy grid's origin moves in whole cells; the map is
  re-seated on the new origin and shape, old cells keeping their values
  (:func:`reseat_mask` moves an older frame's seen cells the same way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_SNAP_CELLS = 1e-9  # as in hsgnav.nav.grid: a point on a cell edge belongs to the upper cell
_WHOLE_CELL_TOL = 1e-6  # how far an origin shift may be from a whole number of cells


@dataclass(frozen=True, eq=False)
class ValueMap:
    """``value`` and ``confidence`` are float arrays [rows, cols]; never mutate them."""

    origin_xy_m: tuple[float, float]
    cell_m: float
    value: np.ndarray
    confidence: np.ndarray

    def __post_init__(self) -> None:
        _check_cell(self.cell_m)
        if self.value.ndim != 2 or self.value.shape != self.confidence.shape:
            raise ValueError(f"value: expected a 2-D array shaped like confidence "
                             f"{self.confidence.shape}, got {self.value.shape}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.value.shape  # type: ignore[return-value]


def _check_cell(cell_m: float) -> None:
    if not cell_m > 0:
        raise ValueError(f"cell_m: must be > 0, got {cell_m}")


def _check_shape(shape: tuple[int, int]) -> tuple[int, int]:
    if len(shape) != 2 or any(int(n) != n or n < 1 for n in shape):
        raise ValueError(f"shape: expected two positive ints (rows, cols), got {shape}")
    return int(shape[0]), int(shape[1])


def empty(origin_xy_m: tuple[float, float], cell_m: float, shape: tuple[int, int]) -> ValueMap:
    """A map that has seen nothing: v = 0, c = 0 everywhere."""
    _check_cell(cell_m)
    rows, cols = _check_shape(shape)
    origin = (float(origin_xy_m[0]), float(origin_xy_m[1]))
    return ValueMap(origin, float(cell_m), np.zeros((rows, cols)), np.zeros((rows, cols)))


def _window(shape: tuple[int, int], origin_xy_m: tuple[float, float], cell_m: float,
            xy: tuple[float, float], radius_m: float) -> tuple[slice, slice]:
    """The rows and columns whose cell centres can lie within ``radius_m`` of ``xy``."""
    rows, cols = shape
    c0 = max(0, math.floor((xy[0] - radius_m - origin_xy_m[0]) / cell_m - 0.5))
    c1 = min(cols, math.ceil((xy[0] + radius_m - origin_xy_m[0]) / cell_m + 0.5))
    r0 = max(0, math.floor((xy[1] - radius_m - origin_xy_m[1]) / cell_m - 0.5))
    r1 = min(rows, math.ceil((xy[1] + radius_m - origin_xy_m[1]) / cell_m + 0.5))
    return slice(r0, max(r0, r1)), slice(c0, max(c0, c1))


def _cone_at(rr: np.ndarray, cc: np.ndarray, origin_xy_m: tuple[float, float], cell_m: float,
             pose_xy: tuple[float, float], yaw_rad: float, hfov_rad: float,
             max_range_m: float, min_confidence: float) -> np.ndarray:
    """:func:`cone_confidence` at the cells ``(rr, cc)`` only (index arrays)."""
    dx = origin_xy_m[0] + (cc + 0.5) * cell_m - pose_xy[0]
    dy = origin_xy_m[1] + (rr + 0.5) * cell_m - pose_xy[1]
    dist = np.hypot(dx, dy)
    bearing = np.arctan2(dy, dx) - yaw_rad
    theta = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing)))  # wrapped to [0, π]
    theta = np.where(dist > 0, theta, 0.0)
    half = hfov_rad / 2
    conf = np.cos(np.minimum(theta / half, 1.0) * (math.pi / 2)) ** 2
    conf = min_confidence + (1.0 - min_confidence) * conf
    inside = (theta <= half) & (dist <= max_range_m)
    return np.where(inside, conf, 0.0)


def _check_cone(hfov_rad: float, max_range_m: float, min_confidence: float) -> None:
    if not 0.0 < hfov_rad < math.pi:
        raise ValueError(f"hfov_rad: must be in (0, pi), got {hfov_rad}")
    if not max_range_m > 0:
        raise ValueError(f"max_range_m: must be > 0, got {max_range_m}")
    if not 0.0 <= min_confidence < 1.0:
        raise ValueError(f"min_confidence: must be in [0, 1), got {min_confidence}")


def cone_confidence(shape: tuple[int, int], origin_xy_m: tuple[float, float], cell_m: float,
                    pose_xy: tuple[float, float], yaw_rad: float, hfov_rad: float,
                    max_range_m: float, min_confidence: float = 0.0) -> np.ndarray:
    """c_new per cell [rows, cols]: ``m + (1 - m) · cos²((θ / (HFOV/2)) · π/2)`` for cells
    whose centre is within ``max_range_m`` of ``pose_xy`` and at most HFOV/2 off the axis
    ``yaw_rad`` (the agent's own cell counts as on the axis), 0 elsewhere."""
    _check_cell(cell_m)
    shape = _check_shape(shape)
    _check_cone(hfov_rad, max_range_m, min_confidence)
    out = np.zeros(shape)
    rows, cols = _window(shape, origin_xy_m, cell_m, pose_xy, max_range_m)
    rr, cc = np.mgrid[rows, cols]
    out[rows, cols] = _cone_at(rr, cc, origin_xy_m, cell_m, pose_xy, yaw_rad, hfov_rad,
                               max_range_m, min_confidence)
    return out


def update(vm: ValueMap, score: float, pose_xy: tuple[float, float], yaw_rad: float,
           hfov_rad: float, max_range_m: float, visible: np.ndarray | None = None,
           min_confidence: float = 0.0) -> ValueMap:
    """Fuse one frame's ``score`` into the cone (∩ ``visible``, a bool mask [rows, cols]);
    returns a new map, ``vm`` is unchanged. Only the cone's bounding window is computed."""
    if not 0.0 <= score <= 1.0:
        raise ValueError(f"score: must be in [0, 1], got {score}")
    _check_cone(hfov_rad, max_range_m, min_confidence)
    if visible is not None:
        visible = np.asarray(visible)
        if visible.shape != vm.shape:
            raise ValueError(f"visible: expected shape {vm.shape}, got {visible.shape}")
    rows, cols = _window(vm.shape, vm.origin_xy_m, vm.cell_m, pose_xy, max_range_m)
    if visible is None:
        rr, cc = (a.ravel() for a in np.mgrid[rows, cols])
    else:   # only the visible cells of the window need their confidence
        rr, cc = np.nonzero(visible[rows, cols])
        rr, cc = rr + rows.start, cc + cols.start
    c_new = _cone_at(rr, cc, vm.origin_xy_m, vm.cell_m, pose_xy, yaw_rad, hfov_rad,
                     max_range_m, min_confidence)
    seen = c_new > 0
    rr, cc, c_obs = rr[seen], cc[seen], c_new[seen]
    value, confidence = vm.value.copy(), vm.confidence.copy()
    c_old, v_old = confidence[rr, cc], value[rr, cc]
    total = c_old + c_obs  # > 0 on ``seen``
    value[rr, cc] = (c_old * v_old + c_obs * score) / total
    confidence[rr, cc] = (c_old**2 + c_obs**2) / total
    return ValueMap(vm.origin_xy_m, vm.cell_m, value, confidence)


def value_at(vm: ValueMap, xy: tuple[float, float], radius_m: float = 0.0) -> float:
    """The value at world ``xy``: its cell's (``radius_m`` = 0) or the median over seen cells
    whose centres lie within ``radius_m``; 0.0 outside the grid or where nothing was seen."""
    if radius_m < 0:
        raise ValueError(f"radius_m: must be >= 0, got {radius_m}")
    ox, oy = vm.origin_xy_m
    if radius_m == 0:
        row = math.floor((xy[1] - oy) / vm.cell_m + _SNAP_CELLS)
        col = math.floor((xy[0] - ox) / vm.cell_m + _SNAP_CELLS)
        rows, cols = vm.shape
        if not (0 <= row < rows and 0 <= col < cols) or vm.confidence[row, col] <= 0:
            return 0.0
        return float(vm.value[row, col])
    rows, cols = _window(vm.shape, vm.origin_xy_m, vm.cell_m, xy, radius_m)
    xs = ox + (np.arange(cols.start, cols.stop) + 0.5) * vm.cell_m - xy[0]
    ys = oy + (np.arange(rows.start, rows.stop) + 0.5) * vm.cell_m - xy[1]
    near = np.hypot(xs[None, :], ys[:, None]) <= radius_m
    picked = vm.value[rows, cols][near & (vm.confidence[rows, cols] > 0)]
    return float(np.median(picked)) if picked.size else 0.0


def _offset(origin_from: tuple[float, float], origin_to: tuple[float, float],
            cell_m: float) -> tuple[int, int]:
    """(dr, dc): an index on ``origin_from`` plus (dr, dc) is the same cell on ``origin_to``
    (whole cells apart)."""
    shift = [(origin_from[i] - origin_to[i]) / cell_m for i in (1, 0)]  # (rows, cols)
    if any(abs(s - round(s)) > _WHOLE_CELL_TOL for s in shift):
        raise ValueError(f"origin_xy_m: must be whole cells ({cell_m} m) from "
                         f"{origin_from}, got {origin_to}")
    return round(shift[0]), round(shift[1])


def _move(old: np.ndarray, out: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """Copy ``old`` into ``out`` shifted by (dr, dc); what falls outside is dropped."""
    rows, cols = out.shape
    r0, r1 = max(0, dr), min(rows, old.shape[0] + dr)
    c0, c1 = max(0, dc), min(cols, old.shape[1] + dc)
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = old[r0 - dr:r1 - dr, c0 - dc:c1 - dc]
    return out


def reseat(vm: ValueMap, origin_xy_m: tuple[float, float], shape: tuple[int, int]) -> ValueMap:
    """The map on a new ``origin_xy_m`` (whole cells away) and ``shape``, same cell size:
    cells present in both keep v and c, new cells are unseen, cells left out are dropped."""
    rows, cols = _check_shape(shape)
    dr, dc = _offset(vm.origin_xy_m, origin_xy_m, vm.cell_m)
    out = empty((float(origin_xy_m[0]), float(origin_xy_m[1])), vm.cell_m, (rows, cols))
    _move(vm.value, out.value, dr, dc)
    _move(vm.confidence, out.confidence, dr, dc)
    return out


def reseat_mask(mask: np.ndarray, origin_xy_m: tuple[float, float],
                to_origin_xy_m: tuple[float, float], shape: tuple[int, int],
                cell_m: float) -> np.ndarray:
    """A bool mask on the grid at ``origin_xy_m`` moved onto the grid at ``to_origin_xy_m``
    of ``shape`` (whole cells away, same cell size), like :func:`reseat`: e.g. the cells an
    older frame saw, on the grid of today."""
    _check_cell(cell_m)
    dr, dc = _offset(tuple(origin_xy_m), tuple(to_origin_xy_m), cell_m)
    return _move(np.asarray(mask, dtype=bool), np.zeros(_check_shape(shape), dtype=bool),
                 dr, dc)
