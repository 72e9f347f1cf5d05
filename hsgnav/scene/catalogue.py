"""The furniture catalogue of the house generator: what exists, how big, what colour, how built.

Each :class:`Category` knows its realistic size range (metres, in its own frame: x along
the wall it backs onto, y its depth with the back at +y, z up), a palette of named colours
and a builder that turns a size and a colour into primitive :class:`Part`s, so that a
chair rendered in RGB has legs, a seat and a backrest rather than being a grey box.

``ROOM_RULES`` says which categories a room of each type holds, how likely and how many,
and how they are placed (against a wall, in a corner, beside/around/on another object);
``UNEXPECTED`` lists categories that may turn up where one would not look first (a plant in
a bathroom), which is what makes semantic priors only priors.

Only the generator uses this module; a scene file never refers to it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hsgnav.scene.model import Part, Vec3

Rgb = tuple[float, float, float]


@dataclass(frozen=True)
class NamedColor:
    name: str
    rgb: Rgb


def _c(name: str, r: float, g: float, b: float) -> NamedColor:
    return NamedColor(name, (r, g, b))


WHITE = _c("white", 0.93, 0.93, 0.91)
BLACK = _c("black", 0.12, 0.12, 0.13)
GREY = _c("grey", 0.52, 0.53, 0.55)
SILVER = _c("silver", 0.76, 0.77, 0.79)
LIGHT_WOOD = _c("light wooden", 0.78, 0.62, 0.43)
OAK = _c("oak", 0.66, 0.48, 0.30)
DARK_WOOD = _c("dark wooden", 0.40, 0.26, 0.16)

WOOD = (LIGHT_WOOD, OAK, DARK_WOOD, WHITE, BLACK)
FABRIC = (_c("red", 0.72, 0.16, 0.15), _c("blue", 0.20, 0.32, 0.70), _c("green", 0.26, 0.50, 0.30),
          GREY, _c("beige", 0.85, 0.78, 0.62), _c("yellow", 0.90, 0.76, 0.22),
          _c("orange", 0.90, 0.50, 0.16), _c("purple", 0.46, 0.26, 0.56), BLACK,
          _c("brown", 0.46, 0.30, 0.20), _c("teal", 0.14, 0.50, 0.52), _c("pink", 0.90, 0.58, 0.68))
BEDDING = (WHITE, _c("blue", 0.30, 0.42, 0.75), GREY, _c("beige", 0.86, 0.80, 0.66),
           _c("green", 0.40, 0.62, 0.42), _c("red", 0.70, 0.20, 0.22),
           _c("yellow", 0.92, 0.82, 0.40), _c("pink", 0.92, 0.64, 0.72),
           _c("navy", 0.14, 0.18, 0.40))
APPLIANCE = (WHITE, SILVER, BLACK)
CERAMIC = (WHITE, _c("cream", 0.95, 0.92, 0.82), _c("light grey", 0.80, 0.81, 0.82))
FOLIAGE = (_c("green", 0.20, 0.55, 0.22), _c("dark green", 0.10, 0.36, 0.16),
           _c("light green", 0.46, 0.70, 0.30))
PLASTIC = (_c("blue", 0.22, 0.40, 0.78), _c("red", 0.78, 0.20, 0.18), WHITE, GREY,
           _c("green", 0.30, 0.62, 0.32), BLACK, _c("yellow", 0.92, 0.80, 0.20))
METAL = (BLACK, SILVER, _c("gold", 0.80, 0.66, 0.26), _c("bronze", 0.55, 0.38, 0.22))
STONE = (_c("white marble", 0.90, 0.89, 0.86), _c("black granite", 0.16, 0.16, 0.17),
         _c("grey stone", 0.60, 0.60, 0.58))
BRICK = (_c("red brick", 0.62, 0.30, 0.22), _c("white stone", 0.88, 0.86, 0.82),
         _c("grey stone", 0.55, 0.55, 0.53))
GLASS = (_c("clear glass", 0.74, 0.86, 0.92), _c("frosted glass", 0.86, 0.90, 0.92))
SCREEN_RGB: Rgb = (0.06, 0.08, 0.12)
BULB_RGB: Rgb = (1.0, 0.95, 0.75)


def shade(rgb: Rgb, factor: float) -> Rgb:
    """Darker (factor < 1) or lighter (factor > 1, towards white) version of a colour."""
    if factor <= 1.0:
        return tuple(round(c * factor, 4) for c in rgb)  # type: ignore[return-value]
    t = min(factor - 1.0, 1.0)
    return tuple(round(c + (1.0 - c) * t, 4) for c in rgb)  # type: ignore[return-value]


def _pick(rng: np.random.Generator, palette: tuple[NamedColor, ...]) -> Rgb:
    return palette[int(rng.integers(len(palette)))].rgb


class _Parts:
    """Collects parts in a frame with x, y at the object's centre and z from its bottom.

    Builders think bottom-up ("legs from 0 to 0.42 m"); the model wants offsets from the
    box centre, so the conversion lives here once.
    """

    def __init__(self, size_m: Vec3) -> None:
        self.half_height_m = size_m[2] / 2
        self.parts: list[Part] = []

    def _add(self, shape: str, x: float, y: float, z_bottom: float, size: Vec3, rgb: Rgb) -> None:
        offset = (round(x, 4), round(y, 4), round(z_bottom + size[2] / 2 - self.half_height_m, 4))
        clean = tuple(max(round(s, 4), 0.002) for s in size)
        self.parts.append(Part(shape, offset, clean, tuple(rgb)))  # type: ignore[arg-type]

    def box(self, x: float, y: float, z: float, sx: float, sy: float, sz: float, rgb: Rgb) -> None:
        self._add("box", x, y, z, (sx, sy, sz), rgb)

    def cyl(self, x: float, y: float, z: float, diameter: float, height: float, rgb: Rgb) -> None:
        self._add("cylinder", x, y, z, (diameter, diameter, height), rgb)

    def sph(self, x: float, y: float, z: float, sx: float, sy: float, sz: float, rgb: Rgb) -> None:
        self._add("sphere", x, y, z, (sx, sy, sz), rgb)

    def done(self) -> tuple[Part, ...]:
        return tuple(self.parts)


Builder = Callable[[Vec3, Rgb, np.random.Generator], tuple[Part, ...]]


# --- seating ---------------------------------------------------------------------------

def _legs(p: _Parts, w: float, d: float, height: float, leg_m: float, rgb: Rgb) -> None:
    for sx in (-1, 1):
        for sy in (-1, 1):
            p.box(sx * (w - leg_m) / 2, sy * (d - leg_m) / 2, 0.0, leg_m, leg_m, height, rgb)


def build_chair(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    seat_m = min(0.46, 0.55 * h)
    frame = _pick(rng, WOOD)
    _legs(p, w, d, seat_m - 0.05, 0.04, frame)
    p.box(0, 0, seat_m - 0.05, w, d, 0.05, rgb)
    p.box(0, d / 2 - 0.03, seat_m, w, 0.06, h - seat_m, rgb)
    return p.done()


def build_stool(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    leg = _pick(rng, METAL)
    for sx in (-1, 1):
        for sy in (-1, 1):
            p.cyl(sx * (w / 2 - 0.06), sy * (d / 2 - 0.06), 0.0, 0.03, h - 0.05, leg)
    p.cyl(0, 0, h - 0.05, min(w, d), 0.05, rgb)
    return p.done()


def _upholstered(size: Vec3, rgb: Rgb, n_cushions: int, arms: bool) -> tuple[Part, ...]:
    """Sofa-like furniture: feet, a base, seat cushions, a backrest and armrests."""
    w, d, h = size
    p = _Parts(size)
    feet_m, seat_m, back_m = 0.06, 0.42, 0.2
    arm_m = 0.16 if arms else 0.0
    _legs(p, w, d, feet_m, 0.05, shade(rgb, 0.4))
    p.box(0, 0, feet_m, w, d, seat_m - 0.1 - feet_m, rgb)
    cushion_w = (w - 2 * arm_m) / n_cushions
    for i in range(n_cushions):
        x = -w / 2 + arm_m + (i + 0.5) * cushion_w
        p.box(x, -back_m / 2, seat_m - 0.1, cushion_w - 0.02, d - back_m, 0.1, shade(rgb, 1.12))
    p.box(0, d / 2 - back_m / 2, feet_m, w, back_m, h - feet_m, rgb)
    if arms:
        for sx in (-1, 1):
            p.box(sx * (w - arm_m) / 2, -back_m / 2, feet_m, arm_m, d - back_m,
                  min(0.64, h) - feet_m, shade(rgb, 0.9))
    return p.done()


def build_sofa(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    return _upholstered(size, rgb, 3 if size[0] > 1.9 else 2, arms=True)


def build_armchair(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    return _upholstered(size, rgb, 1, arms=True)


def build_bench(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    for sx in (-1, 1):
        p.box(sx * (w / 2 - 0.1), 0, 0, 0.04, d - 0.04, h - 0.05, shade(rgb, 0.75))
    p.box(0, 0, h - 0.05, w, d, 0.05, rgb)
    return p.done()


# --- beds and tables -------------------------------------------------------------------

def build_bed(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """Head at +y against the wall; the duvet carries the dominant colour."""
    w, d, h = size
    p = _Parts(size)
    wood = _pick(rng, WOOD)
    frame_m, mattress_m, head_m = 0.3, 0.2, 0.06
    p.box(0, -head_m / 2, 0, w, d - head_m, frame_m, wood)
    p.box(0, -head_m / 2, frame_m, w - 0.04, d - head_m - 0.04, mattress_m, WHITE.rgb)
    duvet_d = 0.68 * (d - head_m)
    p.box(0, -d / 2 + duvet_d / 2, frame_m + mattress_m - 0.1, w, duvet_d, 0.14, rgb)
    n_pillows = 2 if w > 1.2 else 1
    pillow_w = (w - 0.2) / n_pillows
    for i in range(n_pillows):
        x = -w / 2 + 0.1 + (i + 0.5) * pillow_w
        p.sph(x, d / 2 - head_m - 0.22, frame_m + mattress_m - 0.02, pillow_w - 0.08, 0.36, 0.14,
              shade(rgb, 1.6))
    p.box(0, d / 2 - head_m / 2, 0, w, head_m, h, wood)
    return p.done()


def _table(size: Vec3, top_rgb: Rgb, leg_rgb: Rgb, top_m: float = 0.04,
           leg_m: float = 0.05) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    _legs(p, w - 0.04, d - 0.04, h - top_m, leg_m, leg_rgb)
    p.box(0, 0, h - top_m, w, d, top_m, top_rgb)
    return p.done()


def build_table(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    return _table(size, rgb, shade(rgb, 0.7))


def build_coffee_table(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    _legs(p, w - 0.04, d - 0.04, h - 0.04, 0.05, shade(rgb, 0.7))
    p.box(0, 0, 0.08, w - 0.1, d - 0.1, 0.02, shade(rgb, 0.85))
    p.box(0, 0, h - 0.04, w, d, 0.04, rgb)
    return p.done()


def build_desk(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A top on a drawer pedestal (one side) and a panel (other side); front is -y."""
    w, d, h = size
    p = _Parts(size)
    top_m, ped_w = 0.04, 0.4
    body = shade(rgb, 0.85)
    p.box(-w / 2 + ped_w / 2, 0, 0, ped_w, d - 0.04, h - top_m, body)
    for i in range(3):
        z = 0.05 + i * (h - top_m - 0.08) / 3
        p.box(-w / 2 + ped_w / 2, -d / 2 + 0.02, z + 0.06, 0.12, 0.02, 0.02, SILVER.rgb)
    p.box(w / 2 - 0.02, 0, 0, 0.04, d - 0.04, h - top_m, body)
    p.box(0.2, d / 2 - 0.04, 0.3, w - ped_w - 0.2, 0.02, h - top_m - 0.3, body)
    p.box(0, 0, h - top_m, w, d, top_m, rgb)
    return p.done()


def build_kitchen_island(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.05, 0, w - 0.1, d - 0.3, h - 0.04, rgb)
    p.box(0, 0, h - 0.04, w, d, 0.04, _pick(rng, STONE))
    return p.done()


# --- storage ---------------------------------------------------------------------------

def _fronts(p: _Parts, w: float, d: float, z0: float, height: float, n: int, rgb: Rgb,
            vertical_handles: bool) -> None:
    """n door or drawer fronts side by side (or stacked) on the -y face, with handles."""
    for i in range(n):
        if vertical_handles:
            fw = (w - 0.02) / n
            x = -w / 2 + 0.01 + (i + 0.5) * fw
            p.box(x, -d / 2 + 0.01, z0, fw - 0.01, 0.02, height, shade(rgb, 1.08))
            hx = x + (fw / 2 - 0.05) * (1 if i % 2 == 0 else -1)
            p.box(hx, -d / 2 + 0.005, z0 + height * 0.45, 0.02, 0.01, min(0.2, height * 0.3),
                  SILVER.rgb)
        else:
            fh = height / n
            z = z0 + i * fh
            p.box(0, -d / 2 + 0.01, z + 0.005, w - 0.02, 0.02, fh - 0.01, shade(rgb, 1.08))
            p.box(0, -d / 2 + 0.005, z + fh / 2, min(0.2, w * 0.3), 0.01, 0.02, SILVER.rgb)


def build_cabinet(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0, w, d - 0.02, h, rgb)
    _fronts(p, w, d, 0.05, h - 0.08, 2 if w > 0.5 else 1, rgb, vertical_handles=True)
    return p.done()


def build_wardrobe(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0, w, d - 0.02, h, rgb)
    _fronts(p, w, d, 0.08, h - 0.14, 3 if w > 1.4 else 2, rgb, vertical_handles=True)
    return p.done()


def build_dresser(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0, w, d - 0.02, h, rgb)
    _fronts(p, w, d, 0.06, h - 0.1, 3 if h < 0.95 else 4, rgb, vertical_handles=False)
    return p.done()


def build_nightstand(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0, w, d - 0.02, h, rgb)
    _fronts(p, w, d, h * 0.55, h * 0.35, 1, rgb, vertical_handles=False)
    return p.done()


def build_tv_stand(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0.04, w, d - 0.02, h - 0.04, rgb)
    p.box(0, 0, 0, w - 0.1, d - 0.1, 0.04, shade(rgb, 0.5))
    _fronts(p, w, d, 0.08, h - 0.14, 3 if w > 1.3 else 2, rgb, vertical_handles=False)
    return p.done()


def build_bookshelf(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """Open shelves with blocks of coloured books, so it reads as a bookshelf, not a box."""
    w, d, h = size
    p = _Parts(size)
    board = 0.02
    p.box(0, d / 2 - 0.005, 0, w, 0.01, h, shade(rgb, 0.85))
    for sx in (-1, 1):
        p.box(sx * (w - board) / 2, 0, 0, board, d, h, rgb)
    n_shelves = max(2, int(h / 0.36))
    gap = (h - board) / n_shelves
    for i in range(n_shelves + 1):
        p.box(0, 0, min(i * gap, h - board), w - 2 * board, d, board, rgb)
    inner_w = w - 2 * board
    for i in range(n_shelves):
        x = -inner_w / 2
        while x < inner_w / 2 - 0.08:
            bw = min(float(rng.uniform(0.08, 0.3)), inner_w / 2 - x)
            bh = gap * float(rng.uniform(0.55, 0.85))
            book = _pick(rng, FABRIC)
            p.box(x + bw / 2, 0.01, i * gap + board, bw - 0.005, d - 0.06, bh, book)
            x += bw + float(rng.uniform(0.0, 0.12))
    return p.done()


def build_shoe_rack(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    for sx in (-1, 1):
        p.box(sx * (w / 2 - 0.01), 0, 0, 0.02, d, h, rgb)
    n_shelves = 3 if h > 0.5 else 2
    step = (h - 0.02) / (n_shelves - 1)
    for i in range(n_shelves):
        z = i * step
        p.box(0, 0, z, w - 0.04, d, 0.02, rgb)
        if i < n_shelves - 1:
            shoe = _pick(rng, FABRIC)
            for k in range(int((w - 0.04) / 0.2)):
                p.box(-w / 2 + 0.12 + k * 0.2, 0, z + 0.02, 0.09, d - 0.06, min(0.1, step - 0.04),
                      shoe)
    return p.done()


def build_coat_rack(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.cyl(0, 0, 0, min(w, d), 0.04, rgb)
    p.cyl(0, 0, 0.04, 0.04, h - 0.1, rgb)
    p.sph(0, 0, h - 0.06, 0.06, 0.06, 0.06, rgb)
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        p.box(sx * 0.08, sy * 0.08, h - 0.3, 0.12 if sx else 0.02, 0.12 if sy else 0.02, 0.02, rgb)
    coat = _pick(rng, FABRIC)
    p.box(0.1, 0, h - 1.0, 0.1, 0.3, 0.7, coat)
    return p.done()


# --- kitchen and laundry ---------------------------------------------------------------

def build_counter(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    top_m = 0.04
    p.box(0, 0.03, 0, w - 0.02, 0.06, 0.1, shade(rgb, 0.5))
    p.box(0, 0.02, 0.1, w, d - 0.04, h - top_m - 0.1, rgb)
    _fronts(p, w, d - 0.02, 0.12, h - top_m - 0.14, max(1, int(w / 0.5)), rgb,
            vertical_handles=True)
    p.box(0, 0, h - top_m, w, d, top_m, _pick(rng, STONE))
    return p.done()


def build_sink(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A vanity or sink cabinet with a white basin and a tap: the basin makes it a sink."""
    w, d, h = size
    p = _Parts(size)
    top_z = h - 0.2
    p.box(0, 0.01, 0, w, d - 0.02, top_z - 0.03, rgb)
    _fronts(p, w, d, 0.08, top_z - 0.15, 2 if w > 0.6 else 1, rgb, vertical_handles=True)
    p.box(0, 0, top_z - 0.03, w, d, 0.03, _pick(rng, STONE))
    basin = min(0.45, 0.75 * w, 0.7 * d)
    p.cyl(0, -0.03, top_z, basin, 0.1, WHITE.rgb)
    p.cyl(0, -0.03, top_z + 0.09, basin * 0.8, 0.012, SILVER.rgb)
    p.box(0, d / 2 - 0.06, top_z, 0.04, 0.04, 0.2, SILVER.rgb)
    return p.done()


def build_refrigerator(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.02, 0, w, d - 0.04, h, rgb)
    split = 0.65 * h
    p.box(0, -d / 2 + 0.02, 0.02, w - 0.02, 0.04, split - 0.03, shade(rgb, 1.05))
    p.box(0, -d / 2 + 0.02, split, w - 0.02, 0.04, h - split - 0.02, shade(rgb, 1.05))
    p.box(w / 2 - 0.06, -d / 2 + 0.0025, split - 0.45, 0.02, 0.005, 0.35, shade(rgb, 0.55))
    p.box(w / 2 - 0.06, -d / 2 + 0.0025, split + 0.05, 0.02, 0.005, 0.25, shade(rgb, 0.55))
    return p.done()


def build_oven(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A range cooker: body, dark glass door, black hob with four burners."""
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0, w, d - 0.02, h - 0.03, rgb)
    p.box(0, -d / 2 + 0.01, 0.12, w * 0.8, 0.02, h * 0.5, SCREEN_RGB)
    p.box(0, -d / 2 + 0.005, h * 0.7, w * 0.7, 0.01, 0.03, SILVER.rgb)
    p.box(0, 0, h - 0.03, w, d, 0.015, BLACK.rgb)
    for sx in (-1, 1):
        for sy in (-1, 1):
            p.cyl(sx * w / 4, sy * d / 4, h - 0.015, min(w, d) * 0.3, 0.015, (0.25, 0.25, 0.27))
    return p.done()


def build_microwave(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.005, 0, w, d - 0.01, h, rgb)
    p.box(-w * 0.12, -d / 2 + 0.005, h * 0.15, w * 0.62, 0.01, h * 0.7, SCREEN_RGB)
    p.box(w * 0.36, -d / 2 + 0.005, h * 0.2, w * 0.16, 0.01, h * 0.6, shade(rgb, 0.7))
    return p.done()


def build_dishwasher(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.01, 0, w, d - 0.02, h, rgb)
    p.box(0, -d / 2 + 0.01, 0.1, w - 0.02, 0.02, h - 0.22, shade(rgb, 1.06))
    p.box(0, -d / 2 + 0.005, h - 0.1, w - 0.04, 0.01, 0.08, shade(rgb, 0.6))
    p.box(0, -d / 2 + 0.0025, h - 0.2, w * 0.6, 0.005, 0.025, SILVER.rgb)
    return p.done()


def _front_loader(size: Vec3, rgb: Rgb, door_rgb: Rgb) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.02, 0, w, d - 0.04, h, rgb)
    door = 0.65 * min(w, h)
    p.sph(0, -d / 2 + 0.02, h * 0.42 - door / 2, door, 0.04, door, door_rgb)
    p.box(0, -d / 2 + 0.02, h - 0.12, w - 0.04, 0.04, 0.1, shade(rgb, 0.85))
    p.cyl(w * 0.3, -d / 2 + 0.02, h - 0.1, 0.05, 0.06, SILVER.rgb)
    return p.done()


def build_washing_machine(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    return _front_loader(size, rgb, (0.25, 0.32, 0.40))


def build_dryer(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    return _front_loader(size, rgb, SILVER.rgb)


def build_laundry_basket(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.cyl(0, 0, 0, min(w, d) * 0.92, h - 0.04, rgb)
    p.cyl(0, 0, h - 0.04, min(w, d), 0.04, shade(rgb, 0.8))
    clothes = _pick(rng, FABRIC)
    p.sph(0, 0, h - 0.1, min(w, d) * 0.7, min(w, d) * 0.7, 0.1, clothes)
    return p.done()


def build_trash_can(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.cyl(0, 0, 0, min(w, d) * 0.94, h - 0.04, rgb)
    p.cyl(0, 0, h - 0.04, min(w, d), 0.04, shade(rgb, 0.7))
    return p.done()


# --- bathroom --------------------------------------------------------------------------

def build_toilet(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """Tank box at the back (+y); pedestal, bowl cylinder and seat in front."""
    w, d, h = size
    p = _Parts(size)
    tank_d, seat_z = 0.2, 0.38
    p.box(0, d / 2 - tank_d / 2, h - 0.4, w, tank_d, 0.38, rgb)
    p.box(0, d / 2 - tank_d / 2, h - 0.02, w, tank_d, 0.02, shade(rgb, 0.92))
    bowl = min(w, d - tank_d)
    bowl_y = -d / 2 + bowl / 2
    neck_d = d / 2 - tank_d - bowl_y
    p.box(0, bowl_y + neck_d / 2, 0, w * 0.5, neck_d, seat_z, rgb)
    p.cyl(0, bowl_y, 0, bowl * 0.55, 0.16, rgb)
    p.cyl(0, bowl_y, 0.16, bowl, seat_z - 0.16, rgb)
    p.cyl(0, bowl_y, seat_z, bowl, 0.03, shade(rgb, 0.95))
    return p.done()


def build_bathtub(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A hollow tub: floor plus four walls, so its inside shows from above."""
    w, d, h = size
    p = _Parts(size)
    rim = 0.08
    p.box(0, 0, 0, w, d, 0.12, rgb)
    p.box(0, 0, 0.12, w - 2 * rim, d - 2 * rim, 0.02, (0.70, 0.82, 0.90))
    for sy in (-1, 1):
        p.box(0, sy * (d - rim) / 2, 0, w, rim, h, rgb)
    for sx in (-1, 1):
        p.box(sx * (w - rim) / 2, 0, 0, rim, d - 2 * rim, h, rgb)
    p.cyl(w / 2 - 0.15, d / 2 - rim / 2, h - 0.03, 0.04, 0.03, SILVER.rgb)
    return p.done()


def build_shower(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """Tray, two glass panels on the open sides, a pole and a head at the back wall."""
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0, 0, w, d, 0.1, WHITE.rgb)
    p.box(0, -d / 2 + 0.01, 0.1, w, 0.02, h - 0.1, rgb)
    p.box(-w / 2 + 0.01, 0.01, 0.1, 0.02, d - 0.02, h - 0.1, rgb)
    p.cyl(w / 4, d / 2 - 0.04, 0.1, 0.03, h - 0.35, SILVER.rgb)
    p.cyl(w / 4, d / 2 - 0.14, h - 0.3, 0.2, 0.03, SILVER.rgb)
    return p.done()


def build_towel_rack(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """Wall-mounted bar with a towel hanging from it; the towel is the dominant colour."""
    w, d, h = size
    p = _Parts(size)
    for sx in (-1, 1):
        p.box(sx * (w / 2 - 0.01), 0.01, h - 0.05, 0.02, d - 0.02, 0.04, SILVER.rgb)
    p.box(0, -d / 2 + 0.03, h - 0.04, w, 0.02, 0.02, SILVER.rgb)
    p.box(0, -d / 2 + 0.03, 0, w * 0.8, 0.04, h - 0.04, rgb)
    return p.done()


def build_mirror(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.005, 0, w, d - 0.01, h, rgb)
    p.box(0, -d / 2 + 0.005, 0.04, w - 0.08, 0.01, h - 0.08, (0.80, 0.87, 0.90))
    return p.done()


# --- living room and decoration --------------------------------------------------------

def build_tv_monitor(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A thin screen on a neck and foot; the bezel carries the colour, the face is dark."""
    w, d, h = size
    p = _Parts(size)
    screen_h = min(h - 0.06, 0.6 * w)
    p.box(0, 0, 0, min(0.4 * w, 0.5), d, 0.02, rgb)
    p.box(0, 0.02, 0.02, 0.06, 0.04, h - screen_h, rgb)
    p.box(0, 0.02, h - screen_h, w, 0.05, screen_h, rgb)
    p.box(0, -0.0075, h - screen_h + 0.02, w - 0.04, 0.005, screen_h - 0.04, SCREEN_RGB)
    return p.done()


def build_piano(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """An upright piano: tall case at the back, keyboard shelf in front, white keys."""
    w, d, h = size
    p = _Parts(size)
    case_d = 0.34
    p.box(0, d / 2 - case_d / 2, 0, w, case_d, h, rgb)
    key_d = d - case_d
    p.box(0, -d / 2 + key_d / 2, 0.66, w - 0.1, key_d, 0.08, rgb)
    p.box(0, -d / 2 + key_d / 2 + 0.02, 0.74, w - 0.2, key_d - 0.06, 0.02, WHITE.rgb)
    for sx in (-1, 1):
        p.box(sx * (w / 2 - 0.08), -d / 2 + 0.03, 0, 0.05, 0.05, 0.66, rgb)
    return p.done()


def build_fireplace(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.025, 0, w - 0.1, d - 0.05, h - 0.06, rgb)
    p.box(0, -d / 2 + 0.035, 0.1, w * 0.5, 0.02, h * 0.5, (0.05, 0.05, 0.05))
    p.box(0, -d / 2 + 0.025, 0.12, w * 0.3, 0.01, h * 0.12, (0.95, 0.45, 0.10))
    p.box(0, 0, h - 0.06, w, d, 0.06, shade(rgb, 0.7))
    return p.done()


def build_lamp(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """Base, pole and a drum shade (the dominant colour); floor and table lamps alike."""
    w, d, h = size
    p = _Parts(size)
    shade_h = min(0.35, 0.3 * h)
    metal = _pick(rng, METAL)
    p.cyl(0, 0, 0, min(w, d) * 0.6, 0.03, metal)
    p.cyl(0, 0, 0.03, 0.03, h - shade_h - 0.03 + 0.05, metal)
    p.sph(0, 0, h - 0.8 * shade_h, 0.08, 0.08, 0.6 * shade_h, BULB_RGB)
    p.cyl(0, 0, h - shade_h, min(w, d), shade_h, rgb)
    return p.done()


def build_plant(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A pot with a ball of foliage; tall plants get a visible stem."""
    w, d, h = size
    p = _Parts(size)
    pot_d = 0.6 * min(w, d)
    pot_h = min(0.35, 0.3 * h)
    pot = _pick(rng, (_c("terracotta", 0.70, 0.38, 0.22), WHITE, GREY, BLACK))
    p.cyl(0, 0, 0, pot_d, pot_h, pot)
    foliage_h = min(h - pot_h, max(0.3, 0.75 * h))
    if h - pot_h - foliage_h > 0.02:
        p.cyl(0, 0, pot_h, 0.03, h - foliage_h - pot_h + 0.05, (0.40, 0.28, 0.16))
    p.sph(0, 0, h - foliage_h, w, d, foliage_h, rgb)
    return p.done()


def build_clock(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A wall clock: a disc (flattened ellipsoid) rim, a white face and two hands."""
    w, d, h = size
    p = _Parts(size)
    p.sph(0, 0.1 * d, 0, w, 0.8 * d, h, rgb)
    p.sph(0, -0.1 * d, 0.075 * h, 0.85 * w, 0.8 * d, 0.85 * h, WHITE.rgb)
    p.box(0, -d / 2 + 0.002, h / 2 - 0.01, 0.015, 0.004, 0.32 * h, BLACK.rgb)
    p.box(0.1 * w, -d / 2 + 0.002, h / 2 - 0.01, 0.22 * w, 0.004, 0.015, BLACK.rgb)
    return p.done()


def build_picture(size: Vec3, rgb: Rgb, rng: np.random.Generator) -> tuple[Part, ...]:
    """A frame, a canvas of the dominant colour and two blocks of other colours on it."""
    w, d, h = size
    p = _Parts(size)
    p.box(0, 0.005, 0, w, d - 0.01, h, _pick(rng, WOOD))
    p.box(0, -d / 2 + 0.005, 0.04, w - 0.08, 0.01, h - 0.08, rgb)
    for _ in range(2):
        bw = float(rng.uniform(0.15, 0.35)) * w
        bh = float(rng.uniform(0.15, 0.35)) * h
        x = float(rng.uniform(-(w - 0.1 - bw) / 2, (w - 0.1 - bw) / 2))
        z = float(rng.uniform(0.06, h - 0.06 - bh))
        p.box(x, -d / 2 + 0.0015, z, bw, 0.003, bh, _pick(rng, FABRIC))
    return p.done()


# --- the catalogue ---------------------------------------------------------------------

SizeRange = tuple[Vec3, Vec3]


@dataclass(frozen=True)
class Category:
    """One kind of object the generator can place.

    ``size_m`` is the (min, max) of the full extents on the floor; ``on_top_size_m`` the
    range used when it stands on another object (a table lamp); ``mount_m`` the range of
    the bottom height for wall-mounted things (None: stands on a floor or a surface).
    ``template`` writes the description from the colour name.
    """

    name: str
    noun: str
    size_m: SizeRange
    palette: tuple[NamedColor, ...]
    build: Builder
    on_top_size_m: SizeRange | None = None
    mount_m: tuple[float, float] | None = None
    template: str = "a {color} {noun}"

    def sample_size(self, rng: np.random.Generator, on_top: bool = False) -> Vec3:
        lo, hi = self.on_top_size_m if (on_top and self.on_top_size_m) else self.size_m
        return tuple(round(float(rng.uniform(a, b)), 3) for a, b in zip(lo, hi, strict=True))  # type: ignore[return-value]

    def sample_color(self, rng: np.random.Generator) -> NamedColor:
        return self.palette[int(rng.integers(len(self.palette)))]

    def describe(self, color: NamedColor) -> str:
        text = self.template.format(color=color.name, noun=self.noun)
        return re.sub(r"\ba ([aeiou])", r"an \1", text)  # "a oak dresser" -> "an oak dresser"


def _cat(name: str, noun: str, lo: Vec3, hi: Vec3, palette: tuple[NamedColor, ...],
         build: Builder, **kw) -> Category:
    return Category(name, noun, (lo, hi), palette, build, **kw)


CATEGORIES: dict[str, Category] = {c.name: c for c in (
    _cat("chair", "chair", (0.42, 0.45, 0.8), (0.5, 0.55, 0.98), FABRIC + WOOD, build_chair),
    _cat("armchair", "armchair", (0.75, 0.75, 0.8), (0.95, 0.9, 1.0), FABRIC, build_armchair),
    _cat("sofa", "sofa", (1.6, 0.85, 0.8), (2.4, 1.0, 0.95), FABRIC, build_sofa),
    _cat("stool", "stool", (0.35, 0.35, 0.45), (0.42, 0.42, 0.75), WOOD + METAL, build_stool),
    _cat("bench", "bench", (0.9, 0.35, 0.42), (1.4, 0.45, 0.5), WOOD, build_bench),
    _cat("bed", "bed", (0.95, 1.95, 0.85), (1.8, 2.15, 1.2), BEDDING, build_bed),
    _cat("dining_table", "dining table", (1.2, 0.8, 0.73), (1.9, 1.0, 0.77), WOOD, build_table),
    _cat("coffee_table", "coffee table", (0.8, 0.45, 0.38), (1.2, 0.65, 0.48), WOOD + GLASS,
         build_coffee_table),
    _cat("side_table", "side table", (0.4, 0.4, 0.5), (0.55, 0.55, 0.65), WOOD, build_table),
    _cat("desk", "desk", (1.1, 0.55, 0.72), (1.6, 0.75, 0.76), WOOD, build_desk),
    _cat("kitchen_island", "kitchen island", (1.2, 0.8, 0.88), (2.0, 1.0, 0.92), WOOD + APPLIANCE,
         build_kitchen_island),
    _cat("counter", "kitchen counter", (1.0, 0.6, 0.88), (2.4, 0.65, 0.92), WOOD + APPLIANCE,
         build_counter),
    _cat("cabinet", "cabinet", (0.5, 0.35, 0.7), (1.1, 0.5, 1.3), WOOD, build_cabinet),
    _cat("wardrobe", "wardrobe", (1.0, 0.55, 1.9), (1.8, 0.62, 2.2), WOOD, build_wardrobe),
    _cat("dresser", "dresser", (0.8, 0.42, 0.75), (1.4, 0.52, 1.05), WOOD, build_dresser),
    _cat("nightstand", "nightstand", (0.4, 0.35, 0.5), (0.55, 0.45, 0.62), WOOD, build_nightstand),
    _cat("tv_stand", "tv stand", (1.1, 0.38, 0.4), (1.8, 0.48, 0.6), WOOD, build_tv_stand),
    _cat("bookshelf", "bookshelf", (0.7, 0.28, 1.1), (1.2, 0.38, 2.0), WOOD, build_bookshelf),
    _cat("shoe_rack", "shoe rack", (0.6, 0.28, 0.4), (1.0, 0.35, 0.7), WOOD + METAL,
         build_shoe_rack),
    _cat("coat_rack", "coat rack", (0.4, 0.4, 1.6), (0.5, 0.5, 1.85), WOOD + METAL,
         build_coat_rack),
    _cat("refrigerator", "refrigerator", (0.6, 0.62, 1.7), (0.9, 0.75, 2.0), APPLIANCE,
         build_refrigerator),
    _cat("oven", "oven", (0.6, 0.6, 0.88), (0.9, 0.65, 0.92), APPLIANCE, build_oven),
    _cat("microwave", "microwave", (0.45, 0.35, 0.26), (0.55, 0.42, 0.32), APPLIANCE,
         build_microwave),
    _cat("dishwasher", "dishwasher", (0.6, 0.58, 0.82), (0.6, 0.62, 0.86), APPLIANCE,
         build_dishwasher),
    _cat("washing_machine", "washing machine", (0.6, 0.58, 0.84), (0.62, 0.65, 0.88), APPLIANCE,
         build_washing_machine),
    _cat("dryer", "dryer", (0.6, 0.58, 0.84), (0.62, 0.65, 0.88), APPLIANCE, build_dryer),
    _cat("laundry_basket", "laundry basket", (0.38, 0.38, 0.45), (0.5, 0.5, 0.6), PLASTIC,
         build_laundry_basket),
    _cat("trash_can", "trash can", (0.25, 0.25, 0.35), (0.4, 0.4, 0.7), PLASTIC + APPLIANCE,
         build_trash_can),
    _cat("sink", "sink", (0.55, 0.45, 1.0), (1.0, 0.6, 1.1), WOOD + CERAMIC, build_sink),
    _cat("toilet", "toilet", (0.38, 0.62, 0.72), (0.44, 0.72, 0.82), CERAMIC, build_toilet),
    _cat("bathtub", "bathtub", (1.5, 0.7, 0.5), (1.8, 0.8, 0.6), CERAMIC, build_bathtub),
    _cat("shower", "shower", (0.8, 0.8, 2.0), (1.0, 1.0, 2.1), GLASS, build_shower,
         template="a shower with {color} panels"),
    _cat("towel_rack", "towel rack", (0.45, 0.1, 0.45), (0.7, 0.12, 0.6), FABRIC,
         build_towel_rack, mount_m=(0.8, 1.0), template="a towel rack with a {color} towel"),
    _cat("mirror", "mirror", (0.45, 0.03, 0.6), (0.9, 0.04, 1.0), WOOD + METAL, build_mirror,
         mount_m=(1.1, 1.3), template="a mirror with a {color} frame"),
    _cat("tv_monitor", "tv", (0.8, 0.22, 0.55), (1.4, 0.3, 0.95), (BLACK, GREY, SILVER, WHITE),
         build_tv_monitor, on_top_size_m=((0.55, 0.18, 0.42), (1.3, 0.28, 0.9))),
    _cat("piano", "piano", (1.4, 0.55, 1.1), (1.55, 0.65, 1.3), (BLACK, DARK_WOOD, WHITE),
         build_piano),
    _cat("fireplace", "fireplace", (1.2, 0.35, 1.0), (1.8, 0.5, 1.2), BRICK, build_fireplace),
    _cat("lamp", "lamp", (0.35, 0.35, 1.4), (0.5, 0.5, 1.75), FABRIC[:5] + (WHITE,), build_lamp,
         on_top_size_m=((0.22, 0.22, 0.35), (0.32, 0.32, 0.55))),
    _cat("plant", "plant", (0.35, 0.35, 0.5), (0.7, 0.7, 1.6), FOLIAGE, build_plant,
         template="a {color} potted plant"),
    _cat("clock", "clock", (0.28, 0.05, 0.28), (0.42, 0.06, 0.42), METAL + WOOD, build_clock,
         mount_m=(1.6, 1.9), template="a wall clock with a {color} rim"),
    _cat("picture", "picture", (0.4, 0.03, 0.3), (1.2, 0.04, 0.9), FABRIC, build_picture,
         mount_m=(1.2, 1.5), template="a mostly {color} picture"),
)}


def sample_object(name: str, rng: np.random.Generator, on_top: bool = False
                  ) -> tuple[Vec3, NamedColor]:
    """A size and a colour for one instance of ``name``."""
    cat = CATEGORIES[name]
    return cat.sample_size(rng, on_top), cat.sample_color(rng)


def build_parts(name: str, size_m: Vec3, color: NamedColor, rng: np.random.Generator
                ) -> tuple[Part, ...]:
    return CATEGORIES[name].build(size_m, color.rgb, rng)


def palette_name(name: str, rgb: Rgb) -> str | None:
    """The name of the first colour of ``name``'s palette whose RGB is exactly ``rgb`` (a
    generated object's ``color_rgb``), or None when none is."""
    rgb = tuple(rgb)
    return next((c.name for c in CATEGORIES[name].palette if c.rgb == rgb), None)


# --- placement rules -------------------------------------------------------------------

@dataclass(frozen=True)
class Rule:
    """``count`` instances of ``category`` with ``probability``, placed by ``mode``.

    Modes: ``wall`` (back against a wall), ``corner``, ``center`` (free-standing),
    ``hung`` (wall-mounted at the category's height), and relative to an ``anchor``
    already placed in the room: ``front`` (coffee table before a sofa), ``facing`` (a chair
    pulled up to a desk), ``around`` (chairs round a table), ``beside`` (nightstands by a
    bed's head), ``on`` (a lamp on a nightstand), ``above`` (a mirror over a sink).
    ``same_look``: all instances share one size and colour (a set of dining chairs).
    ``required``: retried harder and with smaller sizes, because the room type needs it.
    """

    category: str
    probability: float
    count: tuple[int, int] = (1, 1)
    mode: str = "wall"
    anchor: str | None = None
    same_look: bool = False
    required: bool = False


def _r(category: str, probability: float, count: tuple[int, int] = (1, 1), mode: str = "wall",
       **kw) -> Rule:
    return Rule(category, probability, count, mode, **kw)


SUPPORTS = ("counter", "tv_stand", "desk", "dresser", "nightstand", "side_table", "cabinet",
            "kitchen_island")

ROOM_RULES: dict[str, tuple[Rule, ...]] = {
    "living_room": (
        _r("sofa", 0.95, required=True),
        _r("coffee_table", 0.8, mode="front", anchor="sofa"),
        _r("tv_stand", 0.8),
        _r("tv_monitor", 0.92, mode="on", anchor="tv_stand"),
        _r("fireplace", 0.15),
        _r("piano", 0.1),
        _r("armchair", 0.6, (1, 2), mode="corner", same_look=True),
        _r("bookshelf", 0.5),
        _r("side_table", 0.4, mode="beside", anchor="sofa"),
        _r("lamp", 0.5, mode="on", anchor="side_table"),
        _r("lamp", 0.35, mode="corner"),
        _r("plant", 0.65, (1, 2), mode="corner"),
        _r("cabinet", 0.2),
        _r("picture", 0.6, (1, 2), mode="hung"),
        _r("clock", 0.25, mode="hung"),
    ),
    "kitchen": (
        _r("refrigerator", 0.95, mode="corner", required=True),
        _r("sink", 0.9),
        _r("oven", 0.9),
        _r("counter", 1.0, required=True),
        _r("counter", 0.7, (1, 2)),
        _r("dishwasher", 0.6),
        _r("microwave", 0.65, mode="on", anchor="counter"),
        _r("kitchen_island", 0.3, mode="center"),
        _r("stool", 0.8, (2, 3), mode="around", anchor="kitchen_island", same_look=True),
        _r("dining_table", 0.25, mode="center"),
        _r("chair", 1.0, (2, 4), mode="around", anchor="dining_table", same_look=True),
        _r("trash_can", 0.7, mode="corner"),
        _r("plant", 0.15, mode="corner"),
        _r("clock", 0.3, mode="hung"),
    ),
    "dining_room": (
        _r("dining_table", 1.0, mode="center", required=True),
        _r("chair", 1.0, (4, 6), mode="around", anchor="dining_table", same_look=True),
        _r("cabinet", 0.5),
        _r("plant", 0.45, mode="corner"),
        _r("lamp", 0.2, mode="corner"),
        _r("picture", 0.5, (1, 2), mode="hung"),
        _r("clock", 0.2, mode="hung"),
    ),
    "bedroom": (
        _r("bed", 1.0, required=True),
        _r("nightstand", 0.85, (1, 2), mode="beside", anchor="bed", same_look=True),
        _r("lamp", 0.6, (1, 2), mode="on", anchor="nightstand", same_look=True),
        _r("wardrobe", 0.7),
        _r("dresser", 0.5),
        _r("tv_monitor", 0.3, mode="on", anchor="dresser"),
        _r("desk", 0.2),
        _r("chair", 1.0, mode="facing", anchor="desk"),
        _r("armchair", 0.15, mode="corner"),
        _r("mirror", 0.3, mode="hung"),
        _r("plant", 0.25, mode="corner"),
        _r("laundry_basket", 0.2, mode="corner"),
        _r("picture", 0.5, mode="hung"),
    ),
    "bathroom": (
        _r("toilet", 1.0, required=True),
        _r("sink", 0.95),
        _r("bathtub", 0.5, mode="corner"),
        _r("shower", 0.45, mode="corner"),
        _r("mirror", 0.8, mode="above", anchor="sink"),
        _r("towel_rack", 0.7, mode="hung"),
        _r("trash_can", 0.5, mode="corner"),
        _r("cabinet", 0.2),
        _r("laundry_basket", 0.2, mode="corner"),
    ),
    "office": (
        _r("desk", 1.0, required=True),
        _r("chair", 1.0, mode="facing", anchor="desk"),
        _r("tv_monitor", 0.9, mode="on", anchor="desk"),
        _r("bookshelf", 0.8, (1, 2), same_look=True),
        _r("cabinet", 0.4),
        _r("lamp", 0.4, mode="corner"),
        _r("plant", 0.4, mode="corner"),
        _r("armchair", 0.2, mode="corner"),
        _r("sofa", 0.12),
        _r("trash_can", 0.4, mode="corner"),
        _r("picture", 0.4, mode="hung"),
    ),
    "hallway": (
        _r("shoe_rack", 0.6),
        _r("coat_rack", 0.4, mode="corner"),
        _r("bench", 0.3),
        _r("plant", 0.4, mode="corner"),
        _r("cabinet", 0.2),
        _r("mirror", 0.3, mode="hung"),
        _r("picture", 0.5, (1, 2), mode="hung"),
        _r("clock", 0.2, mode="hung"),
    ),
    "laundry": (
        _r("washing_machine", 1.0, required=True),
        _r("dryer", 0.8),
        _r("sink", 0.4),
        _r("laundry_basket", 0.7, (1, 2), mode="corner"),
        _r("cabinet", 0.5),
        _r("trash_can", 0.2, mode="corner"),
    ),
}

ROOM_TYPES = tuple(ROOM_RULES)

# Categories that may turn up in a room whose rules do not list them, and how they stand
# there; the generator adds about one such object per dozen (UNEXPECTED_RATE).
UNEXPECTED: dict[str, str] = {
    "plant": "corner", "chair": "wall", "tv_monitor": "on", "lamp": "corner", "stool": "wall",
    "laundry_basket": "corner", "trash_can": "corner", "bookshelf": "wall",
    "picture": "hung", "clock": "hung", "armchair": "corner", "cabinet": "wall",
}
UNEXPECTED_RATE = 0.08


def expected_categories(room_type: str) -> frozenset[str]:
    """Categories the rules of ``room_type`` list (anything else there is unexpected)."""
    return frozenset(rule.category for rule in ROOM_RULES.get(room_type, ()))
