"""Scene elements as vertical prisms: a 2-D footprint swept between two heights.

Walls are boxes from the floor (z = 0) to ``wall_height_m``; object parts keep their
shape: a box's footprint is a rotated rectangle, a cylinder's (axis along z) and a
sphere's (an ellipsoid of extents ``size``) are ellipses of semi-axes ``size_xy / 2``.
A part's offset is in the object's frame, so it turns with the object's yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hsgnav.scene.model import SceneObject, Wall


@dataclass(frozen=True)
class Footprint:
    """``shape`` ("box" | "ellipse") of half extents ``half_xy_m`` in its own frame,
    centred at ``centre_xy`` and turned by ``yaw_rad``, occupying [z_lo_m, z_hi_m]."""

    shape: str
    centre_xy: tuple[float, float]
    half_xy_m: tuple[float, float]
    yaw_rad: float
    z_lo_m: float
    z_hi_m: float

    def overlaps_band(self, lo_m: float, hi_m: float) -> bool:
        """True when the prism's vertical extent meets the open band (lo_m, hi_m)."""
        return self.z_lo_m < hi_m and self.z_hi_m > lo_m


def wall_footprint(wall: Wall, height_m: float) -> Footprint:
    """The wall slab: a rectangle along a→b (butt ends, so a doorway keeps the full
    width of the gap between wall segments), ``thickness_m`` wide, floor to height."""
    (ax, ay), (bx, by) = wall.a, wall.b
    length_m = math.hypot(bx - ax, by - ay)
    return Footprint("box", ((ax + bx) / 2, (ay + by) / 2),
                     (length_m / 2, wall.thickness_m / 2),
                     math.atan2(by - ay, bx - ax), 0.0, height_m)


def part_footprints(obj: SceneObject) -> tuple[Footprint, ...]:
    """Footprints of the object's effective parts in the world frame."""
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    px, py, pz = obj.position
    out = []
    for part in obj.effective_parts():
        dx, dy, dz = part.offset
        centre = (px + c * dx - s * dy, py + s * dx + c * dy)
        zc = pz + dz
        shape = "box" if part.shape == "box" else "ellipse"
        out.append(Footprint(shape, centre, (part.size[0] / 2, part.size[1] / 2),
                             obj.yaw_rad, zc - part.size[2] / 2, zc + part.size[2] / 2))
    return tuple(out)


def object_top_m(obj: SceneObject) -> float:
    """Highest point of the object's parts above the floor."""
    return max(fp.z_hi_m for fp in part_footprints(obj))
