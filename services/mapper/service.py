"""The mapper service: ``sim/observation`` in, ``mapper/update`` out, one per step.

Each observation is integrated in a worker thread (the loop stays free for ``@rpc/info``
and ``@rpc/keyframe``), in arrival order. ``@rpc/keyframe`` serves the current episode's
keyframes and those of the episode before it (the scene graph may still caption the zones
of an episode that has just ended). A corrupt or mis-shaped observation is counted
(``mapper.rejected``), logged and skipped; the mapper goes on with the next one.
"""

from __future__ import annotations

import asyncio
import logging
import time

from hsgnav.contracts.messages import (
    CompressedArray,
    EpisodeInfoRequest,
    ErrorCode,
    FrameDetection,
    Keyframe,
    KeyframeRequest,
    MapUpdate,
    Observation,
    Pose,
)
from hsgnav.contracts.messages import Frontier as FrontierMsg
from hsgnav.contracts.messages import ObjectInstance as ObjectMsg
from hsgnav.contracts.registry import channel
from hsgnav.geometry import PinholeCamera
from hsgnav.runtime.config import ServiceConfig
from hsgnav.runtime.node import Node, RpcError, ServiceFault
from hsgnav.runtime.service import Service, service_main
from services.mapper.core import DETECTOR_NAMES, MapperCore, MapperOutput, MapperSettings
from services.mapper.frontiers import Frontier
from services.mapper.keyframes import KeyframeStore
from services.mapper.objects import ObjectInstance

log = logging.getLogger(__name__)


class MapperConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """Keys of the mapper service (``HSGNAV_MAPPER__<KEY>`` in the environment)."""

    detector: str = "noisy"      # perfect | noisy | realistic (the simulated detector)
    detector_seed: int = 0
    rpc_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if self.detector not in DETECTOR_NAMES:
            raise ValueError(f"detector: must be one of {', '.join(DETECTOR_NAMES)}, "
                             f"got '{self.detector}'")


def frontier_msg(f: Frontier) -> FrontierMsg:
    return FrontierMsg(id=f.id, centroid_xy_m=f.centroid_xy_m, viewpoint_xy_m=f.viewpoint_xy_m,
                       size_cells=int(len(f.rows)), info_gain_cells=int(f.info_gain_cells))


def object_msg(o: ObjectInstance) -> ObjectMsg:
    return ObjectMsg(
        id=o.id, label=o.stable_label, label_confidence=float(o.label_confidence),
        label_scores={k: float(v) for k, v in o.label_scores.items()},
        n_observations=o.n_observations, first_seen_step=o.first_seen_step,
        last_seen_step=o.last_seen_step,
        centroid_xyz_m=tuple(float(v) for v in o.centroid_xyz_m),
        bbox_min_xyz_m=tuple(float(v) for v in o.bbox_min_xyz_m),
        bbox_max_xyz_m=tuple(float(v) for v in o.bbox_max_xyz_m),
        footprint_xy_m=[(float(x), float(y)) for x, y in o.footprint_xy_m()],
        color_rgb=tuple(float(v) for v in o.color_rgb), color_name=o.color_name,
        keyframe_ids=list(o.keyframe_ids))


class MapperService(Service[MapperConfig]):
    """Occupancy map, frontiers with information gain, 3-D object instances, keyframes."""

    name = "mapper"

    def __init__(self, config: MapperConfig) -> None:
        super().__init__(config)
        self.core = MapperCore(MapperSettings(detector=config.detector,
                                              detector_seed=config.detector_seed))
        self._episode_uid: str | None = None
        self._last_step = -1
        # The episode before this one and its keyframes: the scene graph captions the zones
        # of an episode's last update while the sim has already started the next one.
        self._previous: tuple[str, KeyframeStore] | None = None

    async def start(self, node: Node) -> None:
        await super().start(node)
        self._observations = node.subscribe(channel("sim.observation"))
        self._updates = node.publisher(channel("mapper.update"))
        node.serve(channel("mapper.keyframe"), self.keyframe)

    async def run(self) -> None:
        async for obs in self._observations:
            try:
                await self._on_observation(obs)
            except (ValueError, RpcError) as exc:
                self.node.count("mapper.rejected")
                log.warning("observation %s step %d rejected: %s", obs.episode_uid, obs.step,
                            exc)
            except Exception as exc:   # no message may stop the service (issue 26)
                self.node.count("mapper.failed")
                log.error("observation %s step %d failed (%s: %s); dropped", obs.episode_uid,
                          obs.step, type(exc).__name__, exc)

    async def _on_observation(self, obs: Observation) -> None:
        if obs.episode_uid != self._episode_uid:
            await self._start_episode(obs)
        elif obs.step <= self._last_step:
            self.node.count("mapper.repeated_observations")
            return
        rgb, depth, inst = obs.rgb.to_numpy(), obs.depth_m.to_numpy(), obs.instance_id.to_numpy()
        out = await asyncio.to_thread(
            self.core.integrate, rgb=rgb, depth_m=depth, instance_id=inst,
            instance_categories=obs.instance_categories, x_m=obs.pose.x_m, y_m=obs.pose.y_m,
            yaw_rad=obs.pose.yaw_rad, step=obs.step)
        self._last_step = obs.step
        await self._updates.put(self._update_msg(obs, out, full=obs.step == 0))
        self.node.count("mapper.updates")

    async def _start_episode(self, obs: Observation) -> None:
        if obs.camera is None:
            raise ValueError("camera: the observation carries no camera info")
        info = await self.node.request(channel("sim.episode_info"),
                                       EpisodeInfoRequest(episode_uid=obs.episode_uid),
                                       self.config.rpc_timeout_s)
        if self._episode_uid is not None:
            self._previous = (self._episode_uid, self.core.keyframes)
        self.core.reset(PinholeCamera.from_info(obs.camera), info.episode_id)
        self._episode_uid = obs.episode_uid
        self._last_step = -1

    def _update_msg(self, obs: Observation, out: MapperOutput, *, full: bool) -> MapUpdate:
        occ = self.core.occupancy
        objects = self.core.objects.objects
        ids = sorted(objects) if full else sorted(out.upserted_ids & set(objects))
        return MapUpdate(
            episode_uid=obs.episode_uid, step=obs.step, stamp_ns=time.time_ns(),
            pose=Pose(x_m=obs.pose.x_m, y_m=obs.pose.y_m, yaw_rad=obs.pose.yaw_rad),
            done=obs.done, origin_xy_m=occ.origin_xy, cell_m=occ.cell_m,
            occupancy=CompressedArray.from_numpy(occ.grid),
            frontiers=[frontier_msg(f) for f in out.frontiers],
            objects=[object_msg(objects[i]) for i in ids],
            removed_object_ids=sorted(out.removed_ids), full_objects=full,
            explored_area_m2=float(occ.explored_area_m2()), keyframe_id=out.keyframe_id,
            processing_ms=out.processing_ms, collided=obs.collided,
            frame_detections=[FrameDetection(label=label, score=min(1.0, max(0.0, score)))
                              for label, score in out.detections])

    async def keyframe(self, request: KeyframeRequest) -> Keyframe:
        if request.episode_uid == self._episode_uid:
            store = self.core.keyframes
        elif self._previous is not None and request.episode_uid == self._previous[0]:
            store = self._previous[1]
        else:
            raise ServiceFault(ErrorCode.NOT_FOUND, f"episode '{request.episode_uid}' is "
                               "neither the current one nor the one before", "episode_uid")
        kf = store.get(request.keyframe_id)
        if kf is None:
            raise ServiceFault(ErrorCode.NOT_FOUND, f"no keyframe {request.keyframe_id}",
                               "keyframe_id")
        return Keyframe(keyframe_id=request.keyframe_id, step=kf.step,
                        pose=Pose(x_m=kf.x_m, y_m=kf.y_m, yaw_rad=kf.yaw_rad),
                        rgb_jpeg=kf.jpeg, object_ids=list(kf.object_ids))


def main(argv=None) -> int:
    return service_main(MapperService, MapperConfig, argv)
