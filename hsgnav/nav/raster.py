"""Rasterizing footprints and polygons onto a grid of square cells.

Cell (row, col) covers x in [ox + col·c, ox + (col+1)·c), y likewise with rows; its
centre is at ox + (col + ½)·c. Footprints mark every cell they *overlap* (conservative,
so thin parts such as table legs never fall between cell centres): exactly, by the
separating-axis test, for rectangles; for ellipses, by testing the cell centre against
the ellipse grown by half a cell. Polygons mark the cells whose *centre* lies inside
(half-open crossing rule, so rooms that share an edge never both claim a cell).
Work is vectorised over the footprint's bounding window; loops run over shapes only.
"""

from __future__ import annotations

import math

import numpy as np

from hsgnav.nav.footprint import Footprint

_EPS_M = 1e-7  # shapes that only touch a cell's edge do not mark it


def _window(shape: tuple[int, int], origin_xy: tuple[float, float], cell_m: float,
            lo_xy: tuple[float, float], hi_xy: tuple[float, float]):
    """Row/col slices of the cells overlapping the box [lo, hi] and their centres."""
    ox, oy = origin_xy
    c0 = max(0, math.floor((lo_xy[0] - ox) / cell_m + _EPS_M / cell_m))
    c1 = min(shape[1], math.ceil((hi_xy[0] - ox) / cell_m - _EPS_M / cell_m))
    r0 = max(0, math.floor((lo_xy[1] - oy) / cell_m + _EPS_M / cell_m))
    r1 = min(shape[0], math.ceil((hi_xy[1] - oy) / cell_m - _EPS_M / cell_m))
    if c1 <= c0 or r1 <= r0:
        return None
    xs = ox + (np.arange(c0, c1) + 0.5) * cell_m
    ys = oy + (np.arange(r0, r1) + 0.5) * cell_m
    return (slice(r0, r1), slice(c0, c1)), xs[None, :], ys[:, None]


def footprint_aabb(fp: Footprint) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis-aligned bounds of the footprint (exact for boxes and ellipses)."""
    c, s = abs(math.cos(fp.yaw_rad)), abs(math.sin(fp.yaw_rad))
    hx, hy = fp.half_xy_m
    if fp.shape == "box":
        ex, ey = c * hx + s * hy, s * hx + c * hy
    else:
        ex, ey = math.hypot(c * hx, s * hy), math.hypot(s * hx, c * hy)
    (x, y) = fp.centre_xy
    return (x - ex, y - ey), (x + ex, y + ey)


def rasterize_footprint(mask: np.ndarray, origin_xy: tuple[float, float], cell_m: float,
                        fp: Footprint) -> None:
    """Set, in place, every cell of ``mask`` that the footprint overlaps."""
    lo, hi = footprint_aabb(fp)
    win = _window(mask.shape, origin_xy, cell_m, lo, hi)
    if win is None:
        return
    sl, xs, ys = win
    c, s = math.cos(fp.yaw_rad), math.sin(fp.yaw_rad)
    dx, dy = xs - fp.centre_xy[0], ys - fp.centre_xy[1]
    u, v = c * dx + s * dy, -s * dx + c * dy  # cell centres in the footprint's frame
    h = cell_m / 2
    hx, hy = fp.half_xy_m
    if fp.shape == "box":
        # SAT on the rectangle's axes; the window already did the grid axes.
        reach = h * (abs(c) + abs(s))
        hit = (np.abs(u) < hx + reach - _EPS_M) & (np.abs(v) < hy + reach - _EPS_M)
    else:
        hit = (u / (hx + h)) ** 2 + (v / (hy + h)) ** 2 <= 1.0
    mask[sl] |= hit


def polygon_mask(shape: tuple[int, int], origin_xy: tuple[float, float], cell_m: float,
                 polygon) -> np.ndarray:
    """Bool mask of the cells whose centre is inside the simple polygon (even-odd rule)."""
    out = np.zeros(shape, dtype=bool)
    pts = np.asarray(polygon, dtype=float)
    win = _window(shape, origin_xy, cell_m, tuple(pts.min(0)), tuple(pts.max(0)))
    if win is None:
        return out
    sl, xs, ys = win
    inside = np.zeros((ys.shape[0], xs.shape[1]), dtype=bool)
    for (x0, y0), (x1, y1) in zip(pts, np.roll(pts, -1, axis=0), strict=True):
        if y0 == y1:
            continue  # a horizontal edge is never crossed by a horizontal ray
        spans = (y0 > ys) != (y1 > ys)  # half-open in y
        x_cross = x0 + (ys - y0) * (x1 - x0) / (y1 - y0)
        inside ^= spans & (xs < x_cross)
    out[sl] = inside
    return out
