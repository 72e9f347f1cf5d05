"""Basic colour names for object instances ("the blue sofa"), from the pixels of a mask.

Method: every sampled pixel votes for the nearest prototype of a small palette of basic
colour names in CIELAB, with lightness down-weighted (x0.5) so that shading (a face
turned away from the light is darker) changes the name less than hue does. The
dominant name is the one with most votes; its colour is the mean of the pixels that voted
for it. This is the "largest cluster" of a k-means without the iterations: the clusters
are the palette's, fixed, which also makes names stable across views.
"""

from __future__ import annotations

import cv2
import numpy as np

Rgb = tuple[float, float, float]

# Prototypes per name, RGB in [0, 1]; several per name where a name covers a range.
PALETTE: dict[str, tuple[Rgb, ...]] = {
    "red": ((0.72, 0.16, 0.15), (0.55, 0.12, 0.12), (0.62, 0.30, 0.22)),
    "orange": ((0.90, 0.50, 0.16), (0.80, 0.42, 0.14)),
    "yellow": ((0.90, 0.76, 0.22), (0.92, 0.82, 0.40), (0.80, 0.66, 0.26)),
    "green": ((0.26, 0.50, 0.30), (0.20, 0.55, 0.22), (0.46, 0.70, 0.30), (0.10, 0.36, 0.16)),
    "teal": ((0.14, 0.50, 0.52),),
    "blue": ((0.20, 0.32, 0.70), (0.14, 0.18, 0.40), (0.22, 0.40, 0.78), (0.30, 0.42, 0.75)),
    "purple": ((0.46, 0.26, 0.56),),
    "pink": ((0.90, 0.58, 0.68), (0.92, 0.64, 0.72)),
    "brown": ((0.46, 0.30, 0.20), (0.40, 0.26, 0.16), (0.66, 0.48, 0.30), (0.55, 0.38, 0.22)),
    "beige": ((0.85, 0.78, 0.62), (0.78, 0.62, 0.43), (0.95, 0.92, 0.82)),
    "white": ((0.93, 0.93, 0.91), (0.98, 0.98, 0.98)),
    "gray": ((0.52, 0.53, 0.55), (0.76, 0.77, 0.79), (0.35, 0.35, 0.36)),
    "black": ((0.12, 0.12, 0.13), (0.05, 0.06, 0.08)),
}
_LIGHTNESS_WEIGHT = 0.5


def _to_lab(rgb01: np.ndarray) -> np.ndarray:
    """[N, 3] float RGB in [0, 1] -> [N, 3] CIELAB, lightness scaled by the weight."""
    lab = cv2.cvtColor(np.ascontiguousarray(rgb01, np.float32).reshape(-1, 1, 3),
                       cv2.COLOR_RGB2Lab).reshape(-1, 3)
    lab[:, 0] *= _LIGHTNESS_WEIGHT
    return lab


_NAMES = tuple(PALETTE)
_PROTO_NAME = np.array([i for i, name in enumerate(_NAMES) for _ in PALETTE[name]])
_PROTO_LAB = _to_lab(np.array([rgb for name in _NAMES for rgb in PALETTE[name]]))


def _lookup_table() -> np.ndarray:
    """Name index of every RGB colour quantised to 5 bits per channel (32^3 entries)."""
    levels = (np.arange(32, dtype=np.float32) + 0.5) / 32
    r, g, b = np.meshgrid(levels, levels, levels, indexing="ij")
    lab = _to_lab(np.stack([r.ravel(), g.ravel(), b.ravel()], axis=1))
    d2 = ((lab[:, None, :] - _PROTO_LAB[None, :, :]) ** 2).sum(axis=2)
    return _PROTO_NAME[np.argmin(d2, axis=1)].astype(np.uint8)


_LUT = _lookup_table()


def dominant_color(pixels_rgb: np.ndarray) -> tuple[str, Rgb, float]:
    """(name, mean RGB in [0, 1] of its pixels, share of pixels) of uint8 pixels [N, 3].

    Each pixel's name comes from a 32^3 lookup table of the palette (5 bits per channel).
    """
    px = np.asarray(pixels_rgb, dtype=np.uint8).reshape(-1, 3)
    if px.shape[0] == 0:
        return "gray", (0.5, 0.5, 0.5), 0.0
    q = px >> 3
    votes = _LUT[(q[:, 0].astype(np.int32) << 10) | (q[:, 1].astype(np.int32) << 5) | q[:, 2]]
    counts = np.bincount(votes, minlength=len(_NAMES))
    best = int(np.argmax(counts))
    mean = px[votes == best].mean(axis=0) / 255.0
    return _NAMES[best], (float(mean[0]), float(mean[1]), float(mean[2])), float(
        counts[best] / votes.size)


def color_name(rgb01: Rgb) -> str:
    """The palette name nearest to one RGB colour in [0, 1]."""
    lab = _to_lab(np.asarray([rgb01], dtype=np.float32))
    d2 = ((lab - _PROTO_LAB) ** 2).sum(axis=1)
    return _NAMES[int(_PROTO_NAME[int(np.argmin(d2))])]
