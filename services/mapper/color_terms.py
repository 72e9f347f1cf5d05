"""Colour names measured from a mask's pixels with a generic table of basic colour terms.

The realistic detector's colour path (``colors.py`` serves the ``perfect`` / ``noisy``
profiles). The terms are the eleven basic colour terms of Berlin & Kay (1969) plus
*beige* and *teal*, the thirteen names the rest of the system (captions, the VLM
gateway's knowledge) understands. Their prototypes are written independently of the
house generator: chips of the xkcd colour-name survey (Munroe, 2010; sRGB hex as
published there, rounded), the term's own chip and a few of its common hyponyms ("navy"
is a blue, "tan" a brown, "silver" a gray). Each chip is a prototype of its term.

Method: the mask is eroded (edges mix with the background and with shadows), at most
``max_samples`` of its pixels are taken evenly, each votes for the term of its nearest
chip in CIELAB with *full* lightness weight, so shading and lighting change the name as
they change what a camera sees (a white cabinet in shadow reads "gray"). The dominant
term is the one with most votes; its colour is the per-channel median of its voters.
"""

from __future__ import annotations

import cv2
import numpy as np

Rgb = tuple[float, float, float]
MeasuredColor = tuple[str, Rgb, float]   # (term, median RGB in [0, 1] of its voters, share)

# term -> xkcd survey chips (hex sRGB) that are prototypes of it.
BASIC_TERMS: dict[str, tuple[str, ...]] = {
    "black": ("000000", "1d1d1d"),                                     # black, near-black
    "white": ("ffffff", "ffffe4", "f4f4f0"),                           # white, off white
    "gray": ("929591", "d8dcd6", "363737", "c5c9c7", "646464"),        # grey, light/dark
    #                                                                    grey, silver, mid
    "red": ("e50000", "840000", "650021", "a03623"),                   # red, dark red,
    #                                                                    maroon, brick
    "orange": ("f97306", "c65102", "fdaa48"),                          # orange, dark/light
    "yellow": ("ffff14", "ceb301", "dbb40c", "fffe7a"),                # yellow, mustard,
    #                                                                    gold, light yellow
    "green": ("15b01a", "033500", "06470c", "96f97b", "677a04", "87ae73"),  # green, dark,
    #                                                                    forest, light,
    #                                                                    olive, sage
    "teal": ("029386", "06c2ac", "014d4e"),                            # teal, turquoise,
    #                                                                    dark teal
    "blue": ("0343df", "001146", "00035b", "95d0fc", "75bbfd", "3a18b1"),  # blue, navy,
    #                                                                    dark, light, sky,
    #                                                                    indigo-ish
    "purple": ("7e1e9c", "9a0eea", "c79fef", "580f41"),                # purple, violet,
    #                                                                    lavender, plum
    "pink": ("ff81c0", "ff028d", "ffd1df", "c20078"),                  # pink, hot/light
    #                                                                    pink, magenta
    "brown": ("653700", "341c02", "ad8150", "d1b26f", "8b5a2b"),       # brown, dark/light
    #                                                                    brown, tan, wood
    "beige": ("e6daa6", "ffffc2", "f5deb3"),                           # beige, cream, wheat
}


def _hex_rgb01(code: str) -> Rgb:
    return (int(code[0:2], 16) / 255.0, int(code[2:4], 16) / 255.0, int(code[4:6], 16) / 255.0)


def _to_lab(rgb01: np.ndarray) -> np.ndarray:
    """[N, 3] float RGB in [0, 1] -> [N, 3] CIELAB (OpenCV: L in [0, 100])."""
    return cv2.cvtColor(np.ascontiguousarray(rgb01, np.float32).reshape(-1, 1, 3),
                        cv2.COLOR_RGB2Lab).reshape(-1, 3)


TERMS: tuple[str, ...] = tuple(BASIC_TERMS)
_CHIP_TERM = np.array([i for i, t in enumerate(TERMS) for _ in BASIC_TERMS[t]])
_CHIP_LAB = _to_lab(np.array([_hex_rgb01(c) for t in TERMS for c in BASIC_TERMS[t]]))


def _lookup_table() -> np.ndarray:
    """Term index of every RGB colour quantised to 5 bits per channel (32^3 entries)."""
    levels = (np.arange(32, dtype=np.float32) + 0.5) / 32
    r, g, b = np.meshgrid(levels, levels, levels, indexing="ij")
    lab = _to_lab(np.stack([r.ravel(), g.ravel(), b.ravel()], axis=1))
    d2 = ((lab[:, None, :] - _CHIP_LAB[None, :, :]) ** 2).sum(axis=2)
    return _CHIP_TERM[np.argmin(d2, axis=1)].astype(np.uint8)


_LUT = _lookup_table()


def term_of_pixels(pixels_rgb: np.ndarray) -> np.ndarray:
    """Term index (into :data:`TERMS`) of each uint8 pixel [N, 3]."""
    q = np.asarray(pixels_rgb, dtype=np.uint8).reshape(-1, 3) >> 3
    return _LUT[(q[:, 0].astype(np.int32) << 10) | (q[:, 1].astype(np.int32) << 5) | q[:, 2]]


def basic_term(rgb01: Rgb) -> str:
    """The basic colour term of one RGB colour in [0, 1] (nearest chip, exact)."""
    d2 = ((_to_lab(np.asarray([rgb01], np.float32)) - _CHIP_LAB) ** 2).sum(axis=1)
    return TERMS[int(_CHIP_TERM[int(np.argmin(d2))])]


def name_pixels(pixels_rgb: np.ndarray) -> MeasuredColor:
    """(dominant term, median RGB in [0, 1] of its pixels, its share) of uint8 [N, 3]."""
    px = np.asarray(pixels_rgb, dtype=np.uint8).reshape(-1, 3)
    if px.shape[0] == 0:
        return "gray", (0.5, 0.5, 0.5), 0.0
    votes = term_of_pixels(px)
    counts = np.bincount(votes, minlength=len(TERMS))
    best = int(np.argmax(counts))
    med = np.median(px[votes == best], axis=0) / 255.0
    return TERMS[best], (float(med[0]), float(med[1]), float(med[2])), float(
        counts[best] / votes.size)


def measure_color(rgb: np.ndarray, mask: np.ndarray, erode_px: int = 2,
                  max_samples: int = 512, min_pixels: int = 20) -> MeasuredColor:
    """The colour of a mask in an RGB frame: :func:`name_pixels` of its eroded interior
    (the whole mask when erosion leaves fewer than ``min_pixels``)."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return name_pixels(np.zeros((0, 3), np.uint8))
    if erode_px > 0:  # on the mask's bounding box only
        r0, c0 = rows.min(), cols.min()
        crop = np.ascontiguousarray(mask[r0:rows.max() + 1, c0:cols.max() + 1], np.uint8)
        kernel = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)
        ir, ic = np.nonzero(cv2.erode(crop, kernel, borderValue=0))
        if ir.size >= min_pixels:
            rows, cols = ir + r0, ic + c0
    step = max(1, rows.size // max_samples)
    return name_pixels(rgb[rows[::step], cols[::step]])
