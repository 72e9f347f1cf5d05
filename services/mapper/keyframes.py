"""Keyframes: past RGB observations kept for zone captions (paper Sec. 4.4).

For each zone the paper picks, among past RGB observations, the keyframe that best covers
the zone and asks a VLM to caption it. This store keeps those candidates: one frame every
``every_steps`` steps, or sooner when an object id not seen in any kept keyframe appears,
as JPEG bytes (``cv2.imencode``) with the agent pose, the step and the visible object ids.
Memory is bounded: beyond ``max_keyframes`` the oldest is evicted.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace

import cv2
import numpy as np


@dataclass(frozen=True)
class Keyframe:
    id: int
    step: int
    x_m: float
    y_m: float
    yaw_rad: float
    object_ids: tuple[int, ...]
    jpeg: bytes

    def decode_rgb(self) -> np.ndarray:
        """The image as uint8 RGB [H, W, 3]."""
        bgr = cv2.imdecode(np.frombuffer(self.jpeg, np.uint8), cv2.IMREAD_COLOR)
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


class KeyframeStore:
    def __init__(self, max_keyframes: int = 200, every_steps: int = 5,
                 jpeg_quality: int = 85) -> None:
        if max_keyframes < 1 or every_steps < 1 or not 0 <= jpeg_quality <= 100:
            raise ValueError("need max_keyframes >= 1, every_steps >= 1, jpeg_quality 0-100")
        self.max_keyframes = max_keyframes
        self.every_steps = every_steps
        self.jpeg_quality = jpeg_quality
        self._frames: OrderedDict[int, Keyframe] = OrderedDict()
        self._next_id = 0
        self._last_step: int | None = None
        self._seen_ids: set[int] = set()

    def __len__(self) -> int:
        return len(self._frames)

    def ids(self) -> list[int]:
        return list(self._frames)

    def maybe_add(self, step: int, rgb: np.ndarray, x_m: float, y_m: float, yaw_rad: float,
                  object_ids, force: bool = False) -> int | None:
        """Keep this frame if ``every_steps`` passed, it shows an object no kept keyframe
        shows, or ``force``; returns its id, or None when it is not kept."""
        ids = tuple(sorted(int(i) for i in object_ids))
        due = force or self._last_step is None or step - self._last_step >= self.every_steps
        if not due and self._seen_ids.issuperset(ids):
            return None
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        kf = Keyframe(self._next_id, step, float(x_m), float(y_m), float(yaw_rad), ids,
                      buf.tobytes())
        self._next_id += 1
        self._frames[kf.id] = kf
        self._last_step = step
        self._seen_ids.update(ids)
        while len(self._frames) > self.max_keyframes:
            self._frames.popitem(last=False)
        return kf.id

    def set_objects(self, keyframe_id: int, object_ids) -> None:
        """Replace a kept keyframe's object ids (known only after the map integrated it)."""
        kf = self._frames.get(keyframe_id)
        if kf is not None:
            ids = tuple(sorted(int(i) for i in object_ids))
            self._frames[keyframe_id] = replace(kf, object_ids=ids)
            self._seen_ids.update(ids)

    def get(self, keyframe_id: int) -> Keyframe | None:
        """The keyframe, or None if it was never kept or has been evicted."""
        return self._frames.get(keyframe_id)
