"""Camera geometry shared by the sim (rendering) and the mapper (back-projection).

Frames: world is metres, z up; the agent stands at (x, y) facing ``yaw_rad`` (0 = +x,
counter-clockwise). The camera's optical frame follows OpenCV: x right, y down, z forward,
at ``height_m`` above the floor, no pitch. A pixel (u, v) (column, row) with depth d along
the optical axis is at ((u − cx)/fx · d, (v − cy)/fy · d, d) in the optical frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    height_m: float
    min_depth_m: float
    max_depth_m: float

    @classmethod
    def from_info(cls, info) -> PinholeCamera:
        """From a :class:`hsgnav.contracts.messages.CameraInfo`."""
        return cls(info.width_px, info.height_px, info.fx_px, info.fy_px, info.cx_px,
                   info.cy_px, info.camera_height_m, info.min_depth_m, info.max_depth_m)

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan((self.width_px / 2) / self.fx_px)


def world_T_camera(x_m: float, y_m: float, yaw_rad: float, height_m: float) -> np.ndarray:
    """4x4 pose of the optical frame in the world for an agent at (x, y) facing yaw.

    Columns of the rotation are the optical axes in world coordinates: x (right) is
    (sin yaw, −cos yaw, 0), y (down) is −z, z (forward) is (cos yaw, sin yaw, 0).
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([
        [s, 0.0, c, x_m],
        [-c, 0.0, s, y_m],
        [0.0, -1.0, 0.0, height_m],
        [0.0, 0.0, 0.0, 1.0],
    ])


def pixel_rays(camera: PinholeCamera, stride: int = 1) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray, np.ndarray]:
    """(rows, cols, ray_x, ray_y) of the pixel grid sampled every ``stride`` pixels.

    ``ray_x = (u − cx)/fx`` and ``ray_y = (v − cy)/fy``: multiply by depth for the optical
    frame coordinates. Arrays are flat, in row-major order of the sampled grid.
    """
    rows = np.arange(stride // 2, camera.height_px, stride)
    cols = np.arange(stride // 2, camera.width_px, stride)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    rr, cc = rr.ravel(), cc.ravel()
    ray_x = ((cc - camera.cx_px) / camera.fx_px).astype(np.float32)
    ray_y = ((rr - camera.cy_px) / camera.fy_px).astype(np.float32)
    return rr, cc, ray_x, ray_y


def backproject(depth_m: np.ndarray, camera: PinholeCamera, x_m: float, y_m: float,
                yaw_rad: float, stride: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points (float32 [N, 3]) of the valid depth pixels, with their (rows, cols).

    Valid = depth > 0 (0 means no reading: outside [min_depth_m, max_depth_m]).
    """
    rr, cc, ray_x, ray_y = pixel_rays(camera, stride)
    d = depth_m[rr, cc]
    valid = d > 0
    rr, cc, ray_x, ray_y, d = rr[valid], cc[valid], ray_x[valid], ray_y[valid], d[valid]
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    right = ray_x * d          # optical x
    down = ray_y * d           # optical y
    points = np.empty((d.size, 3), dtype=np.float32)
    points[:, 0] = x_m + d * c + right * s
    points[:, 1] = y_m + d * s - right * c
    points[:, 2] = camera.height_m - down
    return points, rr, cc
