"""The agent's RGB-D camera: resolution, field of view, mounting height and depth range.

Defaults are the habitat-lab ObjectNav conventions (640x480, HFOV 79 deg, 0.88 m above
the floor, depth 0.5-5.0 m) so that numbers from the literature carry over. The camera
looks horizontally (no pitch) along the agent's yaw.

Frames: the *optical* frame is OpenCV's (x right, y down, z forward), the one the
pinhole intrinsics below refer to; the *agent* frame is x forward, y left, z up.
Pixel ``(u, v)`` = (column, row) indexes the image array ``img[v, u]``, and its centre
is at continuous coordinate ``(u + 0.5, v + 0.5)``; ``cx, cy`` are given for integer
indices, so a pixel's ray is ``((u - cx) / fx, (v - cy) / fy, 1)`` in the optical frame.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from hsgnav._validate import as_float, as_int
from hsgnav.errors import FormatError
from hsgnav.geometry import PinholeCamera, world_T_camera


@dataclass(frozen=True)
class CameraProfile:
    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 79.0
    height_m: float = 0.88
    min_depth_m: float = 0.5
    max_depth_m: float = 5.0

    def __post_init__(self) -> None:
        if self.width_px < 1 or self.height_px < 1:
            raise ValueError(f"image size must be positive, got {self.width_px}x{self.height_px}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if not 0.0 <= self.min_depth_m < self.max_depth_m:
            raise ValueError("need 0 <= min_depth_m < max_depth_m, got "
                             f"{self.min_depth_m}, {self.max_depth_m}")

    @property
    def aspect(self) -> float:
        """Width over height (square pixels)."""
        return self.width_px / self.height_px

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view implied by HFOV and the aspect ratio (square pixels)."""
        half_h = math.radians(self.hfov_deg) / 2
        return math.degrees(2 * math.atan(math.tan(half_h) / self.aspect))

    def intrinsics(self) -> tuple[float, float, float, float]:
        """Pinhole (fx, fy, cx, cy) in pixels, for integer pixel indices (see module doc)."""
        fx = (self.width_px / 2) / math.tan(math.radians(self.hfov_deg) / 2)
        return fx, fx, (self.width_px - 1) / 2, (self.height_px - 1) / 2

    def pinhole(self) -> PinholeCamera:
        """The same camera as the mapper sees it (``hsgnav.geometry.PinholeCamera``)."""
        fx, fy, cx, cy = self.intrinsics()
        return PinholeCamera(self.width_px, self.height_px, fx, fy, cx, cy, self.height_m,
                             self.min_depth_m, self.max_depth_m)

    def intrinsics_matrix(self) -> np.ndarray:
        """The 3x3 matrix K of :meth:`intrinsics`."""
        fx, fy, cx, cy = self.intrinsics()
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    def world_T_camera(self, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        """4x4 pose of the optical frame (OpenCV axes) for an agent at (x, y) facing yaw."""
        return world_T_camera(x_m, y_m, yaw_rad, self.height_m)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, raw: Any, *, path: str = "camera") -> CameraProfile:
        """Read a (possibly partial) dict; missing keys keep their defaults.

        Unknown keys are ignored, as everywhere in hsgnav's formats, so that a newer
        sender can add fields. A wrong value raises FormatError naming the field.
        """
        if not isinstance(raw, dict):
            raise FormatError(path, f"expected an object, got {type(raw).__name__}")
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in raw:
                continue
            where = f"{path}.{f.name}"
            if f.name.endswith("_px"):
                values[f.name] = as_int(raw[f.name], where, min_value=1)
            else:
                values[f.name] = as_float(raw[f.name], where, min_value=0.0)
        try:
            return cls(**values)
        except ValueError as exc:
            raise FormatError(path, str(exc)) from None
