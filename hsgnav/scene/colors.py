"""Colour names as a person would say them, from an object's RGB (its ``color_rgb``).

A small palette of everyday names, each with a prototype RGB picked by hand. A colour is
named by the prototype nearest in CIELAB (D65, ΔE*ab, the 1976 Euclidean distance):
:func:`color_name`. Near a border between two names a person may say either, so
:func:`plausible_names` is every name whose prototype is at most
:data:`AMBIGUITY_DE` farther than the nearest one.

The colour named is the object's base colour (what ``color_rgb`` holds and the renderer
shades), not a rendered pixel: a white sofa in shadow is still called white.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

AMBIGUITY_DE = 6.0  # ΔE*ab a second name may lie beyond the nearest and still be said

PALETTE: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("white", (0.94, 0.94, 0.92)),
    ("light grey", (0.78, 0.78, 0.79)),
    ("grey", (0.52, 0.52, 0.53)),
    ("black", (0.12, 0.12, 0.12)),
    ("brown", (0.45, 0.29, 0.18)),
    ("light brown", (0.72, 0.55, 0.36)),
    ("beige", (0.86, 0.79, 0.63)),
    ("red", (0.74, 0.17, 0.16)),
    ("orange", (0.90, 0.50, 0.16)),
    ("yellow", (0.91, 0.79, 0.22)),
    ("light green", (0.48, 0.70, 0.32)),
    ("green", (0.24, 0.52, 0.28)),
    ("dark green", (0.10, 0.34, 0.16)),
    ("teal", (0.13, 0.50, 0.52)),
    ("light blue", (0.70, 0.84, 0.93)),
    ("blue", (0.22, 0.36, 0.72)),
    ("dark blue", (0.13, 0.17, 0.40)),
    ("purple", (0.47, 0.26, 0.56)),
    ("pink", (0.91, 0.61, 0.70)),
)
COLOR_NAMES = tuple(name for name, _ in PALETTE)

_WHITE_D65 = (0.95047, 1.0, 1.08883)


def rgb_to_lab(rgb: Sequence[float]) -> tuple[float, float, float]:
    """CIELAB of an sRGB colour in [0, 1]: linearise (IEC 61966-2-1), to XYZ with the
    sRGB/D65 matrix, then L* = 116 f(Y) − 16, a* = 500 (f(X) − f(Y)), b* = 200 (f(Y) −
    f(Z)), f(t) = t^(1/3) above (6/29)^3 and t / (3 (6/29)^2) + 4/29 below."""
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    x = 0.4124 * lin[0] + 0.3576 * lin[1] + 0.1805 * lin[2]
    y = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    z = 0.0193 * lin[0] + 0.1192 * lin[1] + 0.9505 * lin[2]

    def f(t: float) -> float:
        d = 6 / 29
        return t ** (1 / 3) if t > d ** 3 else t / (3 * d * d) + 4 / 29

    fx, fy, fz = (f(v / w) for v, w in zip((x, y, z), _WHITE_D65, strict=True))
    return 116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)


_PALETTE_LAB = tuple((name, rgb_to_lab(rgb)) for name, rgb in PALETTE)


def _distances(rgb: Sequence[float]) -> list[tuple[float, str]]:
    lab = rgb_to_lab(rgb)
    return sorted((math.dist(lab, p), name) for name, p in _PALETTE_LAB)


def color_name(rgb: Sequence[float]) -> str:
    """The palette name whose prototype is nearest to ``rgb`` in ΔE*ab (a tie goes to
    the alphabetically first name)."""
    return _distances(rgb)[0][1]


def plausible_names(rgb: Sequence[float]) -> frozenset[str]:
    """Every name with ΔE*ab(rgb, prototype) <= nearest + :data:`AMBIGUITY_DE`: what a
    person might call this colour (always holds :func:`color_name`)."""
    ranked = _distances(rgb)
    best = ranked[0][0]
    return frozenset(name for d, name in ranked if d <= best + AMBIGUITY_DE)
