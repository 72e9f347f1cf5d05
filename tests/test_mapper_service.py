"""The mapper service over an in-process Zenoh session: observations in, map updates out;
corrupt or mis-shaped observations are counted and skipped."""

from __future__ import annotations

import os

import cv2
import msgspec
import numpy as np
import pytest

from hsgnav.contracts import decode, encode
from hsgnav.contracts import messages as m
from hsgnav.contracts.arrays import NDArray
from hsgnav.contracts.registry import CHANNELS, Kind, channel
from hsgnav.nav.occupancy import FREE, OCCUPIED
from hsgnav.runtime.node import RpcError
from hsgnav.runtime.service import start_service
from services.mapper.service import MapperConfig, MapperService
from tests.conftest import open_node
from tests.test_sim_service import reset_request, start_sim


async def start_pipeline(node, detector: str = "perfect"):
    sim = await start_sim(node, width_px_override=320)
    mapper = MapperService(MapperConfig(robot=node.robot, detector=detector))
    await start_service(mapper, node)
    task = node.spawn(mapper.run())
    return sim, mapper, task


def test_each_observation_gives_one_map_update_with_map_frontiers_and_objects(run):
    async def main():
        node = await open_node()
        sim, mapper, _ = await start_pipeline(node)
        try:
            updates = node.subscribe(channel("mapper.update"))
            # Facing +y from (1.5, 1.5): the blue sofa is ahead.
            reply = await node.request(channel("sim.reset"),
                                       reset_request(start_yaw_rad=np.pi / 2), 30)
            uid = reply.info.episode_uid
            first = await updates.get(timeout_s=30)
            assert (first.episode_uid, first.step, first.full_objects) == (uid, 0, True)
            grid = first.occupancy.to_numpy()
            assert (grid == FREE).sum() > 100 and (grid == OCCUPIED).sum() > 10
            assert first.frontiers and all(f.info_gain_cells >= 0 for f in first.frontiers)
            sofa = [o for o in first.objects if o.label == "sofa"]
            assert len(sofa) == 1 and sofa[0].color_name == "blue"
            assert abs(sofa[0].centroid_xyz_m[0] - 2.0) < 0.5
            await node.request(channel("sim.step"), m.StepRequest(
                episode_uid=uid, step=0, action=m.Action.TURN_LEFT), 30)
            second = await updates.get(timeout_s=30)
            assert second.step == 1 and not second.full_objects
            assert second.pose.yaw_rad > first.pose.yaw_rad

            kf = await node.request(channel("mapper.keyframe"), m.KeyframeRequest(
                episode_uid=uid, keyframe_id=first.keyframe_id), 10)
            image = cv2.imdecode(np.frombuffer(kf.rgb_jpeg, np.uint8), cv2.IMREAD_COLOR)
            assert image.shape == (240, 320, 3) and kf.step == 0
            with pytest.raises(RpcError) as err:
                await node.request(channel("mapper.keyframe"), m.KeyframeRequest(
                    episode_uid=uid, keyframe_id=999), 10)
            assert err.value.code is m.ErrorCode.NOT_FOUND
            assert err.value.field == "keyframe_id"
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_keyframes_of_the_episode_before_are_still_served_and_older_ones_are_not(run):
    """The scene graph captions the zones of an episode's last update while the sim may
    have started the next episode: the mapper keeps one episode's keyframes back."""
    async def main():
        node = await open_node()
        sim, mapper, _ = await start_pipeline(node)
        try:
            updates = node.subscribe(channel("mapper.update"))
            firsts = []
            for _ in range(3):
                reply = await node.request(channel("sim.reset"), reset_request(), 30)
                uid = reply.info.episode_uid
                update = await updates.get(timeout_s=30)
                while update.episode_uid != uid:   # the last updates of the episode before
                    update = await updates.get(timeout_s=30)
                assert update.step == 0 and update.keyframe_id >= 0
                firsts.append((uid, update.keyframe_id))
            assert len({uid for uid, _ in firsts}) == 3
            (old, old_kf), (before, before_kf), (now, now_kf) = firsts
            for uid, kf_id in ((before, before_kf), (now, now_kf)):
                kf = await node.request(channel("mapper.keyframe"), m.KeyframeRequest(
                    episode_uid=uid, keyframe_id=kf_id), 10)
                assert kf.step == 0 and kf.rgb_jpeg
            with pytest.raises(RpcError) as err:
                await node.request(channel("mapper.keyframe"), m.KeyframeRequest(
                    episode_uid=old, keyframe_id=old_kf), 10)
            assert err.value.code is m.ErrorCode.NOT_FOUND
            assert err.value.field == "episode_uid"
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_corrupt_and_misshaped_observations_are_counted_and_the_mapper_goes_on(run):
    async def main():
        node = await open_node()
        sim, mapper, _ = await start_pipeline(node)
        try:
            updates = node.subscribe(channel("mapper.update"))
            obs_key = channel("sim.observation").key(node.robot)
            await node.put_raw(obs_key, os.urandom(500))
            reply = await node.request(channel("sim.reset"), reset_request(), 30)
            uid = reply.info.episode_uid
            assert (await updates.get(timeout_s=30)).step == 0
            # Decodes, but its 16x12 depth does not match the episode's 320x240 camera.
            await node.put_raw(obs_key, encode(msgspec.structs.replace(
                _tiny_observation(), episode_uid=uid, step=1)))
            await node.request(channel("sim.step"), m.StepRequest(
                episode_uid=uid, step=0, action=m.Action.TURN_LEFT), 30)
            update = await updates.get(timeout_s=30)
            assert (update.episode_uid, update.step) == (uid, 1)
            counters = mapper.node.counters
            assert counters["sim.observation.malformed"] == 1
            assert counters["mapper.rejected"] == 1
            info = await node.request(channel("mapper.info"), m.InfoRequest(), 10)
            assert info.counters["mapper.rejected"] == 1
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_random_bytes_to_every_mapper_queryable_get_typed_errors(run):
    async def main():
        node = await open_node()
        sim, mapper, _ = await start_pipeline(node)
        try:
            rpcs = [c for c in CHANNELS.values() if c.service == "mapper" and c.kind is Kind.RPC]
            assert {c.name for c in rpcs} == {"mapper.keyframe", "mapper.info"}
            rng = np.random.default_rng(3)
            for ch in rpcs:
                for _ in range(20):
                    payload = rng.integers(0, 256, int(rng.integers(1, 500)), np.uint8).tobytes()
                    ok, data = await node.request_raw(ch.key(node.robot), payload, 10)
                    assert data is not None
                    if not ok:
                        assert decode(data, m.ErrorReply).code in set(m.ErrorCode)
            assert (await node.request(channel("mapper.info"), m.InfoRequest(), 10)).name == \
                "mapper"
        finally:
            await sim.stop()
            await node.close()
    run(main())


def _tiny_observation() -> m.Observation:
    h, w = 12, 16
    return m.Observation(
        episode_uid="foreign.1", step=0, stamp_ns=0, pose=m.Pose(x_m=0, y_m=0, yaw_rad=0),
        rgb=NDArray.from_numpy(np.zeros((h, w, 3), np.uint8)),
        depth_m=NDArray.from_numpy(np.ones((h, w), np.float32)),
        instance_id=NDArray.from_numpy(np.zeros((h, w), np.uint16)))
