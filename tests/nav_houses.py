"""Small hand-built scenes for the navigation tests (no dependency on the generator)."""

from __future__ import annotations

from pathlib import Path

from hsgnav.scene.model import Part, Room, Scene, SceneObject, Wall, load_scene

DATA = Path(__file__).parent / "data"
GREY = (0.5, 0.5, 0.5)


def two_rooms() -> Scene:
    return load_scene(DATA / "two_rooms.scene.json")


def box_object(oid: str, category: str, room: str, xy, size, *, yaw_rad: float = 0.0,
               z_lo_m: float = 0.0, parts: tuple[Part, ...] = ()) -> SceneObject:
    """An object whose box sits at xy with its bottom at z_lo_m."""
    position = (xy[0], xy[1], z_lo_m + size[2] / 2)
    return SceneObject(oid, category, room, position, yaw_rad, tuple(size), GREY, parts)


def empty_room(width_m: float = 10.0, depth_m: float = 6.0, objects=()) -> Scene:
    """One rectangular room [0, w] × [0, d] closed by 0.1 m walls."""
    corners = [(0.0, 0.0), (width_m, 0.0), (width_m, depth_m), (0.0, depth_m)]
    walls = tuple(Wall(a, b, 0.1) for a, b in zip(corners, corners[1:] + corners[:1],
                                                   strict=True))
    return Scene("empty", 2.5, (Room("r0", "living_room", tuple(corners)),), walls,
                 tuple(objects))


def room_row(n_rooms: int = 5, room_m: float = 4.0, door_m: float = 1.0,
             objects=()) -> Scene:
    """Square rooms in a row along +x; the doorway between rooms i and i+1 is near the
    top for even i and near the bottom for odd i, so geodesics zigzag and grow long."""
    length = n_rooms * room_m
    rooms = tuple(Room(f"r{i}", "bedroom", ((i * room_m, 0.0), ((i + 1) * room_m, 0.0),
                                             ((i + 1) * room_m, room_m), (i * room_m, room_m)))
                  for i in range(n_rooms))
    walls = [Wall((0.0, 0.0), (length, 0.0), 0.1), Wall((length, 0.0), (length, room_m), 0.1),
             Wall((length, room_m), (0.0, room_m), 0.1), Wall((0.0, room_m), (0.0, 0.0), 0.1)]
    for i in range(1, n_rooms):
        x = i * room_m
        lo = room_m - 0.3 - door_m if i % 2 else 0.3
        walls += [Wall((x, 0.0), (x, lo), 0.1), Wall((x, lo + door_m), (x, room_m), 0.1)]
    return Scene("row", 2.5, rooms, tuple(walls), tuple(objects))
