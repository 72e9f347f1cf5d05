"""The ``hsgnav-scene/1`` format: loading, validation, generation and pictures."""

from hsgnav.scene.model import (
    SCENE_FORMAT,
    Part,
    Room,
    Scene,
    SceneObject,
    Wall,
    load_scene,
    parse_scene,
    save_scene,
    scene_to_dict,
)

__all__ = [
    "SCENE_FORMAT", "Part", "Room", "Scene", "SceneObject", "Wall",
    "load_scene", "parse_scene", "save_scene", "scene_to_dict",
]
