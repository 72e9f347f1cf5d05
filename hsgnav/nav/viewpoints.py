"""View points: the navigable cells from which an object counts as reached.

Habitat-lab ObjectNav: "navigable points within 1.0 m of the object from which it is
visible". Here a cell is a view point of object O when
  1. it is navigable,
  2. its centre is within ``max_distance_m`` of O's footprint (Euclidean distance
     transform to the cells of all O's parts, whatever their height), and
  3. O is in line of sight: the 2-D segment from the cell centre to at least one sample
     point of O (its centre and, per part, the centre plus 8 points on the footprint's
     outline — corners and edge midpoints of a box, the axis ends and diagonals of an
     ellipse — pulled half a cell inward) crosses no occluder cell. Occluders are wall
     cells and the cells of other objects' parts whose top is higher than both the
     camera (``camera_height_m``, 0.88 m in habitat) and O's top, since the camera sees
     over anything lower. O's own cells never occlude.
The segments are sampled every half cell, all candidate cells at once per sample point,
on a crop of the grid around the object (every segment stays inside it), so the cost
does not grow with the house.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from hsgnav.nav.footprint import Footprint, object_top_m, part_footprints
from hsgnav.nav.grid import NavGrid, wall_mask
from hsgnav.nav.raster import footprint_aabb, rasterize_footprint
from hsgnav.scene.model import Scene, SceneObject

_MAX_POINTS_PER_BATCH = 2_000_000  # bounds the (cells × samples-per-segment) arrays


def footprint_mask(grid: NavGrid, obj: SceneObject) -> np.ndarray:
    """Cells overlapped by any part of the object."""
    out = np.zeros(grid.shape, dtype=bool)
    for fp in part_footprints(obj):
        rasterize_footprint(out, grid.origin_xy, grid.cell_m, fp)
    return out


def _outline_points(fp: Footprint, inset_m: float) -> list[tuple[float, float]]:
    hx, hy = max(fp.half_xy_m[0] - inset_m, 0.0), max(fp.half_xy_m[1] - inset_m, 0.0)
    if fp.shape == "box":
        local = [(sx * hx, sy * hy) for sx in (-1, 0, 1) for sy in (-1, 0, 1)]
    else:
        local = [(0.0, 0.0)] + [(hx * math.cos(a), hy * math.sin(a))
                                for a in np.arange(8) * math.pi / 4]
    c, s = math.cos(fp.yaw_rad), math.sin(fp.yaw_rad)
    x0, y0 = fp.centre_xy
    return [(x0 + c * u - s * v, y0 + s * u + c * v) for u, v in local]


def sample_points(obj: SceneObject, inset_m: float) -> np.ndarray:
    """[S, 2] world points of the object that a view point must see one of."""
    pts = [(obj.position[0], obj.position[1])]
    for fp in part_footprints(obj):
        pts += _outline_points(fp, inset_m)
    return np.asarray(pts, dtype=float)


def occluder_mask(grid: NavGrid, scene: Scene, target: SceneObject,
                  camera_height_m: float) -> np.ndarray:
    """Walls and other objects' parts taller than both the camera and the target."""
    occ = wall_mask(scene, grid.shape, grid.origin_xy, grid.cell_m)
    min_top_m = max(camera_height_m, object_top_m(target))
    for obj in scene.objects:
        if obj.id == target.id:
            continue
        for fp in part_footprints(obj):
            if fp.z_hi_m > min_top_m:
                rasterize_footprint(occ, grid.origin_xy, grid.cell_m, fp)
    return occ


def segments_clear(grid: NavGrid, occ: np.ndarray, starts_xy: np.ndarray,
                   point_xy: np.ndarray) -> np.ndarray:
    """For each start [N, 2], whether the segment to ``point_xy`` avoids ``occ`` (sampled
    every half cell)."""
    length_m = float(np.max(np.linalg.norm(starts_xy - point_xy, axis=1), initial=0.0))
    n_t = max(2, math.ceil(length_m / (grid.cell_m / 2)) + 1)
    t = np.linspace(0.0, 1.0, n_t)[None, :, None]
    out = np.empty(len(starts_xy), dtype=bool)
    batch = max(1, _MAX_POINTS_PER_BATCH // n_t)
    for i in range(0, len(starts_xy), batch):
        p0 = starts_xy[i:i + batch, None, :]
        rows, cols = grid.world_to_cells(p0 + t * (point_xy - p0))
        rows = np.clip(rows, 0, grid.shape[0] - 1)
        cols = np.clip(cols, 0, grid.shape[1] - 1)
        out[i:i + batch] = ~occ[rows, cols].any(axis=1)
    return out


def crop_around(grid: NavGrid, obj: SceneObject, pad_m: float) -> tuple[NavGrid, tuple]:
    """The sub-grid over the object's footprint bounds grown by ``pad_m``, and its slices
    in ``grid``."""
    boxes = [footprint_aabb(fp) for fp in part_footprints(obj)]
    lo = np.min([b[0] for b in boxes], axis=0) - pad_m
    hi = np.max([b[1] for b in boxes], axis=0) + pad_m
    (r0, c0), (r1, c1) = grid.world_to_cell(*lo), grid.world_to_cell(*hi)
    r0, c0 = max(r0, 0), max(c0, 0)
    r1, c1 = min(max(r1 + 1, r0), grid.shape[0]), min(max(c1 + 1, c0), grid.shape[1])
    sl = (slice(r0, r1), slice(c0, c1))
    origin = (grid.origin_xy[0] + c0 * grid.cell_m, grid.origin_xy[1] + r0 * grid.cell_m)
    sub = NavGrid(origin, grid.cell_m, grid.obstacle[sl], grid.navigable[sl],
                  grid.agent_radius_m)
    return sub, sl


def object_view_points(grid: NavGrid, scene: Scene, obj: SceneObject | str, *,
                       max_distance_m: float = 1.0,
                       camera_height_m: float = 0.88) -> np.ndarray:
    """Bool mask of the object's view points (see the module docstring)."""
    if isinstance(obj, str):
        obj = scene.object_by_id(obj)
    sub, sl = crop_around(grid, obj, max_distance_m + 2 * grid.cell_m)
    out = np.zeros(grid.shape, dtype=bool)
    out[sl] = _view_points_on(sub, scene, obj, max_distance_m, camera_height_m)
    return out


def _view_points_on(grid: NavGrid, scene: Scene, obj: SceneObject, max_distance_m: float,
                    camera_height_m: float) -> np.ndarray:
    own = footprint_mask(grid, obj)
    if not own.any():
        return np.zeros(grid.shape, dtype=bool)
    near_m = ndimage.distance_transform_edt(~own) * grid.cell_m
    candidates = grid.navigable & (near_m <= max_distance_m + 1e-9)
    if not candidates.any():
        return candidates
    occ = occluder_mask(grid, scene, obj, camera_height_m) & ~own
    return cells_seeing(grid, occ, candidates, sample_points(obj, grid.cell_m / 2))


def cells_seeing(grid: NavGrid, occ: np.ndarray, cells: np.ndarray,
                 points) -> np.ndarray:
    """The ``cells`` (bool mask) from whose centre the segment to at least one of
    ``points`` ([S, 2] world xy, tried in order) avoids ``occ``."""
    rows, cols = np.nonzero(cells)
    out = np.zeros(grid.shape, dtype=bool)
    if rows.size == 0:
        return out
    xs, ys = grid.cell_centres()
    starts = np.stack([xs[0, cols], ys[rows, 0]], axis=1)
    visible = np.zeros(rows.size, dtype=bool)
    for point in points:
        todo = ~visible
        if not todo.any():
            break
        visible[todo] = segments_clear(grid, occ, starts[todo], np.asarray(point, dtype=float))
    out[rows[visible], cols[visible]] = True
    return out


def goal_view_points(grid: NavGrid, scene: Scene, object_ids, *,
                     max_distance_m: float = 1.0, camera_height_m: float = 0.88) -> np.ndarray:
    """Union of the view points of the given objects (ids or objects)."""
    out = np.zeros(grid.shape, dtype=bool)
    for obj in object_ids:
        out |= object_view_points(grid, scene, obj, max_distance_m=max_distance_m,
                                  camera_height_m=camera_height_m)
    return out
