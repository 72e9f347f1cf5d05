"""Triangle meshes for the renderer: unit round shapes, the floor grid and wall slabs.

Each builder returns ``(vertices, normals, indices)`` as plain lists, the form
``p.createVisualShape(p.GEOM_MESH, vertices=..., normals=..., indices=...)`` takes.
Triangles wind counter-clockwise seen from outside: the tiny renderer culls back faces.

Why our own meshes instead of pybullet's boxes: the tiny renderer walks the screen
bounding box of every triangle, so one huge triangle (a floor or a long wall seen in
perspective) costs far more pixels than it covers. Tiling big faces into ~2 m pieces and
dropping faces that are never seen (a wall's bottom) cuts the render time by about a
fifth on house scenes. Round parts get unit meshes that a part's extents scale.
"""

from __future__ import annotations

import math

Mesh = tuple[list, list, list]


def _add_quad(mesh: Mesh, corners: list, normal: tuple[float, float, float]) -> None:
    """Append a quad given counter-clockwise (seen from the side its normal points to)."""
    vertices, normals, indices = mesh
    k = len(vertices)
    vertices.extend(corners)
    normals.extend([normal] * 4)
    indices.extend([k, k + 1, k + 2, k, k + 2, k + 3])


def _splits(start: float, stop: float, tile_m: float) -> list[float]:
    n = max(1, math.ceil((stop - start) / tile_m - 1e-9))
    return [start + (stop - start) * i / n for i in range(n + 1)]


def horizontal_grid(x0: float, y0: float, x1: float, y1: float, z: float, tile_m: float,
                    facing_up: bool = True) -> Mesh:
    """A tiled rectangle at height z, seen from above (floor) or from below (ceiling)."""
    mesh: Mesh = ([], [], [])
    xs, ys = _splits(x0, x1, tile_m), _splits(y0, y1, tile_m)
    normal = (0.0, 0.0, 1.0 if facing_up else -1.0)
    for xa, xb in zip(xs[:-1], xs[1:], strict=True):
        for ya, yb in zip(ys[:-1], ys[1:], strict=True):
            corners = [(xa, ya, z), (xb, ya, z), (xb, yb, z), (xa, yb, z)]
            _add_quad(mesh, corners if facing_up else corners[::-1], normal)
    return mesh


def wall_slab(length_m: float, thickness_m: float, height_m: float, tile_m: float) -> Mesh:
    """A wall in its own frame: x along the wall centred on 0, y across, z from 0 up.

    Both long faces are split into vertical strips of at most ``tile_m``; the end faces
    (seen through doorways) and the top are single quads; the bottom, on the floor, is
    left out.
    """
    mesh: Mesh = ([], [], [])
    hl, ht, h = length_m / 2, thickness_m / 2, height_m
    xs = _splits(-hl, hl, tile_m)
    for xa, xb in zip(xs[:-1], xs[1:], strict=True):
        _add_quad(mesh, [(xa, -ht, 0.0), (xb, -ht, 0.0), (xb, -ht, h), (xa, -ht, h)],
                  (0.0, -1.0, 0.0))
        _add_quad(mesh, [(xb, ht, 0.0), (xa, ht, 0.0), (xa, ht, h), (xb, ht, h)],
                  (0.0, 1.0, 0.0))
    _add_quad(mesh, [(hl, -ht, 0.0), (hl, ht, 0.0), (hl, ht, h), (hl, -ht, h)], (1.0, 0.0, 0.0))
    _add_quad(mesh, [(-hl, ht, 0.0), (-hl, -ht, 0.0), (-hl, -ht, h), (-hl, ht, h)],
              (-1.0, 0.0, 0.0))
    _add_quad(mesh, [(-hl, -ht, h), (hl, -ht, h), (hl, ht, h), (-hl, ht, h)], (0.0, 0.0, 1.0))
    return mesh


_UNIT_CACHE: dict[tuple[str, int], Mesh] = {}


def unit_shape(shape: str, segments: int) -> Mesh:
    """A unit ``cylinder`` (axis z) or ``sphere`` spanning [-1, 1]^3.

    Scaled by half a part's full extents (``meshScale``) it becomes the part: unequal
    diameters give an elliptic cylinder, unequal sphere extents an ellipsoid.
    """
    key = (shape, segments)
    if key not in _UNIT_CACHE:
        if shape == "cylinder":
            _UNIT_CACHE[key] = _unit_cylinder(segments)
        elif shape == "sphere":
            _UNIT_CACHE[key] = _unit_sphere(segments)
        else:
            raise ValueError(f"no unit mesh for shape '{shape}'")
    return _UNIT_CACHE[key]


def _unit_cylinder(segments: int) -> Mesh:
    ring = [(math.cos(2 * math.pi * i / segments), math.sin(2 * math.pi * i / segments))
            for i in range(segments)]
    vertices: list = []
    normals: list = []
    indices: list = []
    # Side: its own vertices so that normals are radial (smooth shading).
    for x, y in ring:
        vertices += [(x, y, -1.0), (x, y, 1.0)]
        normals += [(x, y, 0.0), (x, y, 0.0)]
    for i in range(segments):
        j = (i + 1) % segments
        b0, t0, b1, t1 = 2 * i, 2 * i + 1, 2 * j, 2 * j + 1
        indices += [b0, b1, t1, b0, t1, t0]
    # Caps: a fan around a centre vertex each, normals along the axis.
    for z in (-1.0, 1.0):
        centre = len(vertices)
        vertices.append((0.0, 0.0, z))
        normals.append((0.0, 0.0, z))
        for x, y in ring:
            vertices.append((x, y, z))
            normals.append((0.0, 0.0, z))
        for i in range(segments):
            a, b = centre + 1 + i, centre + 1 + (i + 1) % segments
            indices += [centre, a, b] if z > 0 else [centre, b, a]
    return vertices, normals, indices


def _unit_sphere(segments: int) -> Mesh:
    stacks = max(3, segments // 2)
    vertices: list = []
    for i in range(stacks + 1):
        theta = math.pi * i / stacks  # from +z down to -z
        for j in range(segments):
            phi = 2 * math.pi * j / segments
            vertices.append((math.sin(theta) * math.cos(phi),
                             math.sin(theta) * math.sin(phi), math.cos(theta)))
    indices: list = []
    for i in range(stacks):
        for j in range(segments):
            a = i * segments + j
            b = i * segments + (j + 1) % segments
            c = (i + 1) * segments + j
            d = (i + 1) * segments + (j + 1) % segments
            indices += [a, c, b, b, c, d]
    return vertices, list(vertices), indices
