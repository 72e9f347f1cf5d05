"""A receiver's copy of the mapper's state, folded from ``MapUpdate`` messages.

Occupancy, frontiers and the pose come whole with every update; object instances come as
upserts and removals (``full_objects`` resets the table), so a receiver keeps O_t over the
steps of an episode. Used by the planner and by the runner's episode pictures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hsgnav.contracts.messages import MapUpdate, ObjectInstance


@dataclass
class MapSnapshot:
    episode_uid: str
    latest: MapUpdate | None = None
    objects: dict[int, ObjectInstance] = field(default_factory=dict)

    def apply(self, update: MapUpdate) -> None:
        if update.episode_uid != self.episode_uid:
            raise ValueError(f"episode_uid: update for '{update.episode_uid}' folded into "
                             f"the map of '{self.episode_uid}'")
        if update.full_objects:
            self.objects.clear()
        for obj in update.objects:
            self.objects[obj.id] = obj
        for removed in update.removed_object_ids:
            self.objects.pop(removed, None)
        self.latest = update

    def occupancy(self) -> np.ndarray:
        if self.latest is None:
            raise ValueError("no update folded in yet")
        return self.latest.occupancy.to_numpy()
