"""Frontiers of the occupancy map M_t and their information gain IG(f) (paper Sec. 5.1).

A frontier cell is a FREE cell with an UNKNOWN 4-neighbour (cells outside the grid are
UNKNOWN). Frontier cells are clustered with 8-connectivity; clusters under ``min_cells``
are noise, clusters longer than ``max_extent_m`` along their principal axis are halved at
their mean, recursively (FUEL, Zhou et al. 2021, Sec. IV-B). Each frontier gets

* a **viewpoint**: among the navigable cells within ``viewpoint_radius_m`` of a cell of the
  cluster, the one nearest the cluster's centroid, preferring (among the few nearest) one
  with a clear line of sight (no OCCUPIED cell) to the cluster cell nearest the centroid;
* an **information gain** IG(f): the number of distinct UNKNOWN cells that ``ig_rays``
  rays cast from the viewpoint reach within ``sensor_range_m``, each ray stopping at its
  first OCCUPIED cell. This is the potential of f to expand the observed free space that
  the paper aggregates per region into the exploration evidence
  e(r) = Σ_{f ∈ F(r), IG(f) > τ} IG(f) / (Σ_{f ∈ F(r)} IG(f) + ε) (Sec. 5.1), and FUEL's
  coverage of a viewpoint, counted on unknown cells. A frontier without a viewpoint
  cannot be reached and gets IG 0;
* an **id**, stable across updates: new clusters take the id of the previous frontier
  they overlap most (one to one, largest overlap first), then of the nearest unmatched
  previous centroid within ``match_radius_m``; otherwise a fresh id.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from services.mapper.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class FrontierSettings:
    min_cells: int = 5              # smaller clusters are noise
    max_extent_m: float = 2.0       # larger clusters are split (PCA halving as in FUEL)
    viewpoint_radius_m: float = 1.0  # a viewpoint is a navigable cell within this distance
    sensor_range_m: float = 5.0
    ig_rays: int = 72
    agent_radius_m: float = 0.18
    match_radius_m: float = 0.5     # id fallback: nearest previous centroid within this
    los_candidates: int = 8         # viewpoint candidates tested for line of sight


@dataclass(frozen=True, eq=False)
class Frontier:
    id: int                          # stable across updates (see module doc)
    rows: np.ndarray                 # its cells, in the grid passed to update()
    cols: np.ndarray
    centroid_xy_m: tuple[float, float]
    viewpoint_xy_m: tuple[float, float] | None  # None if no navigable cell is near
    info_gain_cells: int             # IG(f), see module doc


def frontier_mask(grid: np.ndarray) -> np.ndarray:
    """FREE cells with an UNKNOWN 4-neighbour (outside the grid counts as UNKNOWN)."""
    unknown = np.pad(grid == UNKNOWN, 1, constant_values=True)
    near_unknown = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    return (grid == FREE) & near_unknown


def split_cluster(rows: np.ndarray, cols: np.ndarray, max_extent_cells: float
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Halve the cluster at its mean along its principal axis until every part spans at
    most ``max_extent_cells`` along its own principal axis (FUEL's PCA split)."""
    span_r, span_c = rows.max() - rows.min(), cols.max() - cols.min()
    if span_r ** 2 + span_c ** 2 <= max_extent_cells ** 2:  # the bounding box bounds it
        return [(rows, cols)]
    pts = np.stack([rows, cols], axis=1).astype(np.float64)
    centred = pts - pts.mean(axis=0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    proj = centred @ vecs[:, -1]
    if proj.max() - proj.min() <= max_extent_cells:
        return [(rows, cols)]
    low = proj < 0
    return (split_cluster(rows[low], cols[low], max_extent_cells)
            + split_cluster(rows[~low], cols[~low], max_extent_cells))


def cluster_frontiers(grid: np.ndarray, settings: FrontierSettings, cell_m: float
                      ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(rows, cols) of each frontier: 8-connected components of frontier cells with at
    least ``min_cells`` cells, split to ``max_extent_m``."""
    labels, n = ndimage.label(frontier_mask(grid), structure=_EIGHT)
    if n == 0:
        return []
    rr, cc = np.nonzero(labels)
    lab = labels[rr, cc]
    order = np.argsort(lab, kind="stable")
    rr, cc, lab = rr[order], cc[order], lab[order]
    bounds = np.flatnonzero(np.diff(lab)) + 1
    clusters = []
    for r, c in zip(np.split(rr, bounds), np.split(cc, bounds), strict=True):
        if len(r) >= settings.min_cells:
            clusters += split_cluster(r, c, settings.max_extent_m / cell_m)
    return clusters


def _line_clear(grid: np.ndarray, a_rc: np.ndarray, b_rc: np.ndarray) -> np.ndarray:
    """No OCCUPIED cell on the segments between the centres of cells ``a_rc`` [..., 2] and
    ``b_rc`` (broadcast against it), sampled every ½ cell; bool [...]."""
    a_rc, b_rc = np.broadcast_arrays(a_rc, b_rc)
    n = int(np.abs(a_rc - b_rc).max(initial=0)) * 2 + 2
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = (a_rc[..., None, :] + 0.5 + t * (b_rc - a_rc)[..., None, :]).astype(np.int64)
    return ~(grid[pts[..., 0], pts[..., 1]] == OCCUPIED).any(axis=-1)


def _centroid_rc(rows: np.ndarray, cols: np.ndarray) -> tuple[float, float]:
    """Mean cell index; the continuous centroid is this + ½ (cell centres)."""
    return float(rows.sum()) / len(rows), float(cols.sum()) / len(cols)


def _centre_and_target(rows: np.ndarray, cols: np.ndarray, centroid_rc: tuple[float, float]
                       ) -> tuple[np.ndarray, np.ndarray, float]:
    """The cell holding the centroid, the cluster cell nearest it and their distance."""
    centre = np.floor([centroid_rc[0] + 0.5, centroid_rc[1] + 0.5]).astype(np.int64)
    d2 = (rows - centre[0]) ** 2 + (cols - centre[1]) ** 2
    j = int(np.argmin(d2))
    return centre, np.array([rows[j], cols[j]]), float(np.sqrt(d2[j]))


def _pick_in_sight(grid: np.ndarray, cand: np.ndarray, target: np.ndarray) -> tuple[int, int]:
    """The first candidate (nearest first) in line of sight of ``target``, else the first."""
    clear = _line_clear(grid, cand, target)
    best = cand[int(np.argmax(clear))] if clear.any() else cand[0]
    return int(best[0]), int(best[1])


def _nearest_candidates(navigable: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                        centre: np.ndarray, reach_cells: float, k: int) -> np.ndarray:
    """The ``k`` navigable cells within ``reach_cells`` of some cluster cell that are
    nearest ``centre`` (ties by row, then column), as [≤ k, 2]. Exact, per cluster."""
    pad = math.ceil(reach_cells)
    r0, c0 = max(int(rows.min()) - pad, 0), max(int(cols.min()) - pad, 0)
    r1 = min(int(rows.max()) + pad + 1, navigable.shape[0])
    c1 = min(int(cols.max()) + pad + 1, navigable.shape[1])
    nav_r, nav_c = np.nonzero(navigable[r0:r1, c0:c1])
    nav_r += r0
    nav_c += c0
    order = np.argsort((nav_r - centre[0]) ** 2 + (nav_c - centre[1]) ** 2, kind="stable")
    reach2 = reach_cells ** 2 + 1e-9
    found: list[np.ndarray] = []
    for start in range(0, len(order), 64):  # nearest first: usually the first batch decides
        pick = order[start:start + 64]
        d2 = ((nav_r[pick, None] - rows[None, :]) ** 2
              + (nav_c[pick, None] - cols[None, :]) ** 2).min(axis=1)
        found.append(pick[d2 <= reach2])
        if sum(len(f) for f in found) >= k:
            break
    near = np.concatenate(found)[:k] if found else np.zeros(0, dtype=np.int64)
    return np.stack([nav_r[near], nav_c[near]], axis=1)


def choose_viewpoint(grid: np.ndarray, navigable: np.ndarray, rows: np.ndarray,
                     cols: np.ndarray, settings: FrontierSettings, cell_m: float
                     ) -> tuple[int, int] | None:
    """The navigable cell within ``viewpoint_radius_m`` of the cluster that is nearest the
    cell holding its centroid; among the ``los_candidates`` nearest, the first with a
    clear line of sight to the cluster cell nearest the centroid (see module doc)."""
    centre, target, _ = _centre_and_target(rows, cols, _centroid_rc(rows, cols))
    cand = _nearest_candidates(navigable, rows, cols, centre,
                               settings.viewpoint_radius_m / cell_m, settings.los_candidates)
    return _pick_in_sight(grid, cand, target) if len(cand) else None


@functools.lru_cache(maxsize=8)
def _disc_offsets(radius_cells: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d_row, d_col, distance) of the cells within the radius, nearest first, ties by
    row then column (the order of :func:`_nearest_candidates`)."""
    n = math.floor(radius_cells)
    dr, dc = np.mgrid[-n:n + 1, -n:n + 1]
    dr, dc = dr.ravel(), dc.ravel()
    d2 = dr ** 2 + dc ** 2
    keep = d2 <= radius_cells ** 2 + 1e-9
    order = np.lexsort((dc[keep], dr[keep], d2[keep]))
    return dr[keep][order], dc[keep][order], np.sqrt(d2[keep][order])


def choose_viewpoints(grid: np.ndarray, navigable: np.ndarray,
                      clusters: list[tuple[np.ndarray, np.ndarray]], settings: FrontierSettings,
                      cell_m: float, centroids_rc: list[tuple[float, float]] | None = None
                      ) -> list[tuple[int, int] | None]:
    """:func:`choose_viewpoint` for every cluster, batched.

    By the triangle inequality every cell within R − δ of the centroid cell (δ: its
    distance to the nearest cluster cell) is within R of the cluster, so the nearest
    navigable cells of that disc, read for all clusters at once from a table of offsets
    sorted by distance, are the answer whenever the disc holds ``los_candidates`` of them;
    the other clusters go through the exact per-cluster search.
    """
    if not clusters:
        return []
    k, reach = settings.los_candidates, settings.viewpoint_radius_m / cell_m
    if centroids_rc is None:
        centroids_rc = [_centroid_rc(r, c) for r, c in clusters]
    info = [_centre_and_target(r, c, m) for (r, c), m in zip(clusters, centroids_rc, strict=True)]
    centres = np.array([i[0] for i in info])
    targets = np.array([i[1] for i in info])
    slack = reach - np.array([i[2] for i in info])
    d_row, d_col, dist = _disc_offsets(reach)
    cand_r = centres[:, :1] + d_row[None]  # [F, M]
    cand_c = centres[:, 1:] + d_col[None]
    inside = (cand_r >= 0) & (cand_r < grid.shape[0]) & (cand_c >= 0) & (cand_c < grid.shape[1])
    ok = np.zeros(cand_r.shape, dtype=bool)
    ok[inside] = navigable[cand_r[inside], cand_c[inside]]
    ok &= dist[None] <= slack[:, None] + 1e-9
    batched = np.count_nonzero(ok, axis=1) >= k
    views: list[tuple[int, int] | None] = [None] * len(clusters)
    if batched.any():
        rank = np.cumsum(ok, axis=1)
        f_idx, m_idx = np.nonzero(ok & (rank <= k) & batched[:, None])
        cand = np.stack([cand_r[f_idx, m_idx], cand_c[f_idx, m_idx]], axis=-1).reshape(-1, k, 2)
        fs = f_idx.reshape(-1, k)[:, 0]
        clear = _line_clear(grid, cand, targets[fs][:, None, :])  # [B, k]
        first = np.where(clear.any(axis=1), np.argmax(clear, axis=1), 0)
        for f, best in zip(fs, cand[np.arange(len(fs)), first], strict=True):
            views[f] = (int(best[0]), int(best[1]))
    for f in np.flatnonzero(~batched):
        views[f] = choose_viewpoint(grid, navigable, *clusters[f], settings, cell_m)
    return views


@dataclass(frozen=True, eq=False)
class _RayFan:
    """Cells traversed by ``n`` rays from a cell centre, as offsets, for IG ray casting.

    Counting distinct cells: most (ray, step) entries are the only entry of their cell
    (``single``) and count as they are; the cells several rays share (near the start and
    the padding) are grouped, ``shared`` sorted by cell with ``shared_starts`` where each
    cell's entries begin, for one ``logical_or.reduceat``.
    """

    d_rows: np.ndarray         # int32 [n_rays, L]: row offsets along each ray, padded by repeats
    d_cols: np.ndarray
    single: np.ndarray         # bool [n_rays · L]: the entry's cell has no other entry
    shared: np.ndarray         # int [k]: the other entries, grouped by cell
    shared_starts: np.ndarray  # int [cells]: first entry of each shared cell in ``shared``
    reach_cells: int           # R: largest |offset|


@functools.lru_cache(maxsize=8)
def _ray_fan(n_rays: int, range_cells: float) -> _RayFan:
    """Sample each ray every 0.05 cell up to ``range_cells`` and keep the cells it enters,
    in order (a near-exact traversal: only corner clips under 0.05 cell are missed)."""
    angles = 2 * math.pi * np.arange(n_rays) / n_rays
    t = np.arange(0.0, range_cells, 0.05)
    d_rows = np.floor(0.5 + np.sin(angles)[:, None] * t).astype(np.int64)
    d_cols = np.floor(0.5 + np.cos(angles)[:, None] * t).astype(np.int64)
    rays_r, rays_c = [], []
    for dr, dc in zip(d_rows, d_cols, strict=True):
        keep = np.ones(len(dr), dtype=bool)
        keep[1:] = (np.diff(dr) != 0) | (np.diff(dc) != 0)
        rays_r.append(dr[keep])
        rays_c.append(dc[keep])
    length = max(len(r) for r in rays_r)
    pad_r = np.stack([np.pad(r, (0, length - len(r)), mode="edge") for r in rays_r])
    pad_c = np.stack([np.pad(c, (0, length - len(c)), mode="edge") for c in rays_c])
    reach = int(max(np.abs(pad_r).max(), np.abs(pad_c).max()))
    cell_id = ((pad_r + reach) * (2 * reach + 1) + (pad_c + reach)).ravel()
    _, inverse, counts = np.unique(cell_id, return_inverse=True, return_counts=True)
    single = counts[inverse] == 1
    shared = np.flatnonzero(~single)
    shared = shared[np.argsort(cell_id[shared], kind="stable")]
    starts = np.flatnonzero(np.diff(cell_id[shared], prepend=-1))
    return _RayFan(pad_r.astype(np.int32), pad_c.astype(np.int32), single, shared, starts,
                   reach)


def information_gain(grid: np.ndarray, viewpoints_rc: np.ndarray, settings: FrontierSettings,
                     cell_m: float) -> np.ndarray:
    """IG of each viewpoint [F, 2] (int cells): distinct UNKNOWN cells reached by the ray
    fan before its first OCCUPIED cell (see module doc). Vectorised over viewpoints."""
    n = len(viewpoints_rc)
    if not n:
        return np.zeros(0, dtype=np.int64)
    fan = _ray_fan(settings.ig_rays, settings.sensor_range_m / cell_m)
    pad = fan.reach_cells
    padded = np.pad(grid, pad, constant_values=UNKNOWN)  # outside the map is unknown
    width = padded.shape[1]
    start = ((viewpoints_rc[:, 0] + pad) * width + (viewpoints_rc[:, 1] + pad)).astype(np.int32)
    offsets = fan.d_rows * np.int32(width) + fan.d_cols
    values = np.take(padded.ravel(), start[:, None, None] + offsets[None])  # [F, rays, L]
    blocked = np.logical_or.accumulate(values == OCCUPIED, axis=2)
    seen = ((values == UNKNOWN) & ~blocked).reshape(n, -1)
    shared = np.logical_or.reduceat(seen[:, fan.shared], fan.shared_starts, axis=1)
    return np.count_nonzero(seen & fan.single, axis=1) + np.count_nonzero(shared, axis=1)


class FrontierTracker:
    """Frontiers of successive maps with ids that persist (see module doc)."""

    def __init__(self, settings: FrontierSettings = FrontierSettings()) -> None:
        self.settings = settings
        self._next_id = 0
        self._prev_ids: list[int] = []
        self._prev_centroids_rc = np.zeros((0, 2))  # global cell coordinates
        self._prev_labels = np.zeros((0, 0), dtype=np.int32)  # index + 1 into _prev_ids
        self._prev_origin = (0, 0)

    def update(self, occ: OccupancyMap, navigable: np.ndarray | None = None) -> list[Frontier]:
        """The frontiers of ``occ`` now, with ids carried over from the previous call.

        ``navigable``: ``occ.navigable(agent_radius_m)`` if the caller has it already.
        Frontier cells index ``occ.grid`` as it is now (until the map grows).
        """
        s = self.settings
        grid, cell = occ.grid, occ.cell_m
        if navigable is None:
            navigable = occ.navigable(s.agent_radius_m)
        clusters = cluster_frontiers(grid, s, cell)
        centroids = [_centroid_rc(r, c) for r, c in clusters]
        views = choose_viewpoints(grid, navigable, clusters, s, cell, centroids)
        reachable = [k for k, v in enumerate(views) if v is not None]
        gains = np.zeros(len(clusters), dtype=np.int64)
        gains[reachable] = information_gain(
            grid, np.array([views[k] for k in reachable], dtype=np.int64).reshape(-1, 2), s, cell)
        ids = self._assign_ids(clusters, np.array(centroids).reshape(-1, 2), occ)
        frontiers = []
        for (r, c), (mr, mc), view, gain, fid in zip(clusters, centroids, views, gains, ids,
                                                     strict=True):
            cx = (occ.origin_cell[1] + mc + 0.5) * cell
            cy = (occ.origin_cell[0] + mr + 0.5) * cell
            frontiers.append(Frontier(fid, r, c, (cx, cy),
                                      None if view is None else occ.cell_to_world(*view),
                                      int(gain)))
        return frontiers

    def _assign_ids(self, clusters: list[tuple[np.ndarray, np.ndarray]],
                    centroids_rc: np.ndarray, occ: OccupancyMap) -> list[int]:
        """Ids by overlap with the previous frontiers, then by centroid distance."""
        origin = np.array(occ.origin_cell)
        ids: list[int | None] = [None] * len(clusters)
        taken: set[int] = set()
        for k, prev in self._overlaps(clusters, origin):
            if ids[k] is None and prev not in taken:
                ids[k] = self._prev_ids[prev]
                taken.add(prev)
        centroids = centroids_rc + origin
        reach = self.settings.match_radius_m / occ.cell_m
        free_prev = [p for p in range(len(self._prev_ids)) if p not in taken]
        for k in range(len(clusters)):
            if ids[k] is not None or not free_prev:
                continue
            dist = np.hypot(*(self._prev_centroids_rc[free_prev] - centroids[k]).T)
            j = int(np.argmin(dist))
            if dist[j] <= reach:
                ids[k] = self._prev_ids[free_prev.pop(j)]
        assigned = []
        for fid in ids:
            if fid is None:
                fid, self._next_id = self._next_id, self._next_id + 1
            assigned.append(fid)
        self._remember(clusters, assigned, centroids, occ)
        return assigned

    def _overlaps(self, clusters, origin: np.ndarray) -> list[tuple[int, int]]:
        """(new index, previous index) pairs with shared cells, largest overlap first."""
        if not clusters or not self._prev_ids:
            return []
        k = np.concatenate([np.full(len(r), i) for i, (r, _) in enumerate(clusters)])
        rows = np.concatenate([r for r, _ in clusters]) + origin[0] - self._prev_origin[0]
        cols = np.concatenate([c for _, c in clusters]) + origin[1] - self._prev_origin[1]
        shape = self._prev_labels.shape
        inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
        prev = np.zeros(len(k), dtype=np.int64)
        prev[inside] = self._prev_labels[rows[inside], cols[inside]]
        hit = prev > 0
        pairs, counts = np.unique(k[hit] * (len(self._prev_ids) + 1) + prev[hit],
                                  return_counts=True)
        order = np.argsort(-counts, kind="stable")
        n = len(self._prev_ids) + 1
        return [(int(p // n), int(p % n) - 1) for p in pairs[order]]

    def _remember(self, clusters, ids: list[int], centroids_rc: np.ndarray,
                  occ: OccupancyMap) -> None:
        labels = np.zeros(occ.grid.shape, dtype=np.int32)
        for i, (r, c) in enumerate(clusters):
            labels[r, c] = i + 1
        self._prev_labels, self._prev_origin = labels, occ.origin_cell
        self._prev_ids, self._prev_centroids_rc = list(ids), centroids_rc
