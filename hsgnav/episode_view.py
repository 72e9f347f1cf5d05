"""A top-down picture of one episode: what happened (left) and what the agent built (right).

Left: the house as it truly is (``hsgnav.scene.topdown``) with the goal objects
highlighted, the trajectory, the start (green) and the final position (red). Right, when
the agent had a mapper: the occupancy map M_t as built (unknown grey, free white,
occupied black), the frontiers (orange: centroid, magenta: viewpoint, with their
information gain), the object instances with their stable labels, and the trajectory.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hsgnav.contracts.messages import EpisodeMetrics
from hsgnav.map_view import MapSnapshot
from hsgnav.nav.occupancy import FREE, OCCUPIED, UNKNOWN
from hsgnav.scene.model import Scene
from hsgnav.scene.topdown import TopDownCanvas, draw_scene

STATE_BGR = {UNKNOWN: (200, 200, 200), FREE: (255, 255, 255), OCCUPIED: (40, 40, 40)}
PATH_BGR = (200, 90, 20)
START_BGR = (40, 170, 40)
END_BGR = (30, 30, 220)
FRONTIER_BGR = (0, 140, 255)
VIEWPOINT_BGR = (255, 0, 255)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _draw_path(canvas: TopDownCanvas, trajectory: list[tuple[float, float]]) -> None:
    if len(trajectory) >= 2:
        canvas.polyline(trajectory, PATH_BGR, 2)
    if trajectory:
        cv2.circle(canvas.image, canvas.to_px(*trajectory[0]), 6, START_BGR, -1)
        end = canvas.to_px(*trajectory[-1])
        cv2.drawMarker(canvas.image, end, END_BGR, cv2.MARKER_TILTED_CROSS, 14, 3)


def _paint_occupancy(canvas: TopDownCanvas, snapshot: MapSnapshot) -> None:
    update = snapshot.latest
    states = snapshot.occupancy()
    h, w = canvas.image.shape[:2]
    cols_px, rows_px = np.meshgrid(np.arange(w), np.arange(h))
    x = canvas.min_x + (cols_px - canvas.margin_px) / canvas.px_per_m
    y = canvas.max_y - (rows_px - canvas.margin_px - canvas.title_px) / canvas.px_per_m
    col = np.floor((x - update.origin_xy_m[0]) / update.cell_m).astype(int)
    row = np.floor((y - update.origin_xy_m[1]) / update.cell_m).astype(int)
    inside = (row >= 0) & (row < states.shape[0]) & (col >= 0) & (col < states.shape[1])
    inside &= rows_px >= canvas.title_px
    values = np.full((h, w), UNKNOWN, dtype=np.uint8)
    values[inside] = states[row[inside], col[inside]]
    for state, bgr in STATE_BGR.items():
        canvas.image[inside & (values == state)] = bgr


def _draw_map(canvas: TopDownCanvas, snapshot: MapSnapshot, target: str) -> None:
    _paint_occupancy(canvas, snapshot)
    for f in snapshot.latest.frontiers:
        c = canvas.to_px(*f.centroid_xy_m)
        cv2.circle(canvas.image, c, 4, FRONTIER_BGR, -1)
        if f.viewpoint_xy_m is not None:
            v = canvas.to_px(*f.viewpoint_xy_m)
            cv2.line(canvas.image, c, v, FRONTIER_BGR, 1, cv2.LINE_AA)
            cv2.circle(canvas.image, v, 3, VIEWPOINT_BGR, -1)
        cv2.putText(canvas.image, str(f.info_gain_cells), (c[0] + 5, c[1] - 5), FONT, 0.35,
                    FRONTIER_BGR, 1, cv2.LINE_AA)
    for obj in snapshot.objects.values():
        if len(obj.footprint_xy_m) >= 3:
            rgb = [int(255 * v) for v in obj.color_rgb]
            canvas.fill_polygon(np.asarray(obj.footprint_xy_m), (rgb[2], rgb[1], rgb[0]))
            width = 3 if obj.label == target else 1
            colour = VIEWPOINT_BGR if obj.label == target else (0, 0, 0)
            canvas.outline_polygon(np.asarray(obj.footprint_xy_m), colour, width)
        px = canvas.to_px(*obj.centroid_xyz_m[:2])
        cv2.putText(canvas.image, obj.label, (px[0] + 4, px[1]), FONT, 0.35, (20, 20, 20), 1,
                    cv2.LINE_AA)


def _title(canvas: TopDownCanvas, text: str) -> None:
    cv2.rectangle(canvas.image, (0, 0), (canvas.image.shape[1], canvas.title_px),
                  (255, 255, 255), -1)
    cv2.putText(canvas.image, text, (8, canvas.title_px - 9), FONT, 0.5, (20, 20, 20), 1,
                cv2.LINE_AA)


def _banner(image: np.ndarray, text: str, height_px: int = 34) -> np.ndarray:
    band = np.full((height_px, image.shape[1], 3), 255, np.uint8)
    cv2.putText(band, text, (8, height_px - 11), FONT, 0.6, (20, 20, 20), 1, cv2.LINE_AA)
    return np.concatenate([band, image], axis=0)


def render_episode(scene: Scene, metrics: EpisodeMetrics, goal_object_ids: list[str],
                   snapshot: MapSnapshot | None = None, px_per_m: float = 40.0) -> np.ndarray:
    """The picture as a BGR uint8 image (one or two panels side by side)."""
    left = draw_scene(TopDownCanvas.for_scene(scene, px_per_m), scene, goal_object_ids)
    _draw_path(left, metrics.trajectory_xy_m)
    verdict = "success" if metrics.success else "failure"
    banner = (f"{metrics.episode_id}: find {metrics.object_category}, {verdict}, "
              f"SPL {metrics.spl:.2f}, DTG {metrics.dtg_m:.2f} m, d0 {metrics.d0_m:.1f} m, "
              f"{metrics.steps} steps, {metrics.collisions} collisions")
    if snapshot is None or snapshot.latest is None:
        return _banner(left.image, banner)
    right = TopDownCanvas.for_scene(scene, px_per_m)
    _draw_map(right, snapshot, metrics.object_category)
    _draw_path(right, metrics.trajectory_xy_m)
    _title(right, f"map at step {snapshot.latest.step}: "
                  f"{snapshot.latest.explored_area_m2:.0f} m2, {len(snapshot.objects)} objects, "
                  f"{len(snapshot.latest.frontiers)} frontiers")
    gap = np.full((left.image.shape[0], 8, 3), 255, np.uint8)
    return _banner(np.concatenate([left.image, gap, right.image], axis=1), banner)


def save_episode_picture(path: str | Path, *args, **kw) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), render_episode(*args, **kw)):
        raise OSError(f"could not write image to {path}")
    return path
