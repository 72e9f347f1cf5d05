"""The sim service over an in-process Zenoh session, with the oracle planner beside it."""

from __future__ import annotations

import asyncio
import json
import os
import shutil

import numpy as np
import pytest

from hsgnav.contracts import messages as m
from hsgnav.contracts.registry import CHANNELS, Kind, channel
from hsgnav.episodes import load_episodes
from hsgnav.runner import Runner, episode_spec
from hsgnav.runtime.node import RpcError
from hsgnav.runtime.service import start_service
from services.planner.service import PlannerConfig, PlannerService
from services.sim.service import SimConfig, SimService
from tests.conftest import DATA, open_node

EPISODES = load_episodes(DATA / "two_rooms.episodes.json")


async def start_sim(node, scenes_dir=DATA, width_px_override: int = 160, **kw) -> SimService:
    sim = SimService(SimConfig(robot=node.robot, scenes_dir=str(scenes_dir),
                               width_px=width_px_override, height_px=width_px_override * 3 // 4,
                               **kw))
    await start_service(sim, node)
    return sim


def reset_request(**changes) -> m.ResetRequest:
    spec = episode_spec(EPISODES[0])
    fields = {f: getattr(spec, f) for f in spec.__struct_fields__}
    fields.update(changes)
    return m.ResetRequest(episode=m.EpisodeSpec(**fields), max_steps=500)


def test_reset_publishes_step_zero_and_steps_are_idempotent(run):
    async def main():
        node = await open_node()
        sim = await start_sim(node)
        try:
            obs_sub = node.subscribe(channel("sim.observation"))
            reply = await node.request(channel("sim.reset"), reset_request(), 30)
            uid = reply.info.episode_uid
            assert reply.info.object_category == "bed"
            assert "goal" not in json.dumps(reply.info.__struct_fields__)  # no ground truth
            obs = await obs_sub.get(timeout_s=10)
            assert (obs.episode_uid, obs.step) == (uid, 0)
            assert obs.rgb.to_numpy().shape == (120, 160, 3)
            depth = obs.depth_m.to_numpy()
            assert depth.dtype == np.float32 and depth.max() <= 5.0
            assert not ((depth > 0) & (depth < 0.5)).any()

            step = m.StepRequest(episode_uid=uid, step=0, action=m.Action.MOVE_FORWARD)
            first = await node.request(channel("sim.step"), step, 30)
            assert first.step == 1 and not first.replayed
            assert first.pose.x_m == pytest.approx(1.75)
            again = await node.request(channel("sim.step"), step, 30)
            assert again.replayed and again.pose == first.pose and again.step == 1
            assert (await obs_sub.get(timeout_s=10)).step == 1
            with pytest.raises(RpcError) as err:  # same step, another action
                await node.request(channel("sim.step"), m.StepRequest(
                    episode_uid=uid, step=0, action=m.Action.TURN_LEFT), 30)
            assert err.value.code is m.ErrorCode.CONFLICT and err.value.field == "action"
            with pytest.raises(RpcError) as err:  # skipping a step
                await node.request(channel("sim.step"), m.StepRequest(
                    episode_uid=uid, step=5, action=m.Action.TURN_LEFT), 30)
            assert err.value.code is m.ErrorCode.CONFLICT and err.value.field == "step"
            with pytest.raises(RpcError) as err:
                await node.request(channel("sim.metrics"), m.MetricsRequest(episode_uid=uid))
            assert err.value.code is m.ErrorCode.UNAVAILABLE
            stop = m.StepRequest(episode_uid=uid, step=1, action=m.Action.STOP)
            assert (await node.request(channel("sim.step"), stop, 30)).done
            metrics = await node.request(channel("sim.metrics"),
                                         m.MetricsRequest(episode_uid=uid))
            assert metrics.steps == 2 and metrics.stop_called and not metrics.success
            assert (metrics.end_reason, metrics.max_steps) == ("stop", 500)
            assert metrics.stalled_steps == 2 and metrics.min_dtg_m <= metrics.d0_m
            assert metrics.path_length_m == pytest.approx(0.25)
            assert sim.node.counters["sim.step.replayed"] == 1
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_walls_stop_the_agent_and_count_collisions(run):
    async def main():
        node = await open_node()
        sim = await start_sim(node)
        try:
            # Facing -y from (1.5, 1.5): the wall at y = 0 is 1.5 m away.
            reply = await node.request(channel("sim.reset"),
                                       reset_request(start_yaw_rad=-np.pi / 2), 30)
            uid = reply.info.episode_uid
            last = None
            for t in range(8):
                last = await node.request(channel("sim.step"), m.StepRequest(
                    episode_uid=uid, step=t, action=m.Action.MOVE_FORWARD), 30)
            assert last.collided
            assert 0.05 + 0.18 <= last.pose.y_m < 0.05 + 0.18 + 0.1
        finally:
            await sim.stop()
            await node.close()
    run(main())


@pytest.mark.parametrize("changes, code, field", [
    ({"scene_id": "nowhere"}, m.ErrorCode.NOT_FOUND, "episode.scene_id"),
    ({"scene_id": "../two_rooms"}, m.ErrorCode.BAD_REQUEST, "episode.scene_id"),
    ({"scene_id": "a" * 100_000}, m.ErrorCode.BAD_REQUEST, "episode.scene_id"),  # fuzz
    ({"goal_object_ids": ["o99"]}, m.ErrorCode.NOT_FOUND, "episode.goal_object_ids[0]"),
    ({"start_position": (5.0, 0.5)}, m.ErrorCode.BAD_REQUEST, "episode.start_position"),
    ({"task": "pointnav"}, m.ErrorCode.BAD_REQUEST, "episode.task"),
])
def test_bad_resets_get_typed_errors_naming_the_field(run, changes, code, field):
    async def main():
        node = await open_node()
        sim = await start_sim(node)
        try:
            with pytest.raises(RpcError) as err:
                await node.request(channel("sim.reset"), reset_request(**changes), 30)
            assert err.value.code is code and err.value.field == field
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_invalid_scene_file_is_refused_naming_the_field(run, tmp_path):
    raw = json.loads((DATA / "two_rooms.scene.json").read_text())
    raw["objects"][2]["size"] = [2.0, -1.0, 0.6]
    (tmp_path / "two_rooms.scene.json").write_text(json.dumps(raw))

    async def main():
        node = await open_node()
        sim = await start_sim(node, scenes_dir=tmp_path)
        try:
            with pytest.raises(RpcError) as err:
                await node.request(channel("sim.reset"), reset_request(), 30)
            assert err.value.code is m.ErrorCode.BAD_REQUEST
            assert err.value.field == "scene.objects[2].size[1]"
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_random_bytes_to_every_sim_queryable_get_typed_errors_and_sim_lives(run):
    async def main():
        node = await open_node()
        sim = await start_sim(node)
        try:
            rpcs = [c for c in CHANNELS.values() if c.service == "sim" and c.kind is Kind.RPC]
            rng = np.random.default_rng(7)
            for ch in rpcs:
                for _ in range(20):
                    payload = rng.integers(0, 256, int(rng.integers(1, 2000)),
                                           np.uint8).tobytes()
                    ok, data = await node.request_raw(ch.key(node.robot), payload, 10)
                    assert data is not None, f"{ch.name} stayed silent"
                    if not ok:
                        err = m.ErrorReply  # decodes as a typed error
                        from hsgnav.contracts import decode
                        assert decode(data, err).code in set(m.ErrorCode)
                await node.put_raw(ch.key(node.robot), os.urandom(64))
            await node.put_raw(channel("sim.observation").key(node.robot), os.urandom(64))
            info = await node.request(channel("sim.info"), m.InfoRequest(), 10)
            assert info.name == "sim"
            reply = await node.request(channel("sim.reset"), reset_request(), 30)
            assert reply.info.scene_id == "two_rooms"
        finally:
            await sim.stop()
            await node.close()
    run(main())


async def _oracle_run(robot_episodes):
    node = await open_node()
    sim = await start_sim(node)
    planner = PlannerService(PlannerConfig(robot=node.robot))
    await start_service(planner, node)
    task = asyncio.ensure_future(planner.run())
    try:
        return await Runner(node).run(robot_episodes)
    finally:
        task.cancel()
        await sim.stop()
        await node.close()


def test_oracle_completes_the_shared_example_episodes_deterministically(run):
    first = run(_oracle_run(EPISODES))
    second = run(_oracle_run(EPISODES))
    for result in first:
        assert result.error is None
        assert result.metrics.success and result.metrics.spl >= 0.9
    strip = [(r.metrics.steps, r.metrics.path_length_m, r.metrics.spl) for r in first]
    assert strip == [(r.metrics.steps, r.metrics.path_length_m, r.metrics.spl) for r in second]


def test_copied_scene_dir_is_all_the_sim_needs(tmp_path, run):
    shutil.copy(DATA / "two_rooms.scene.json", tmp_path / "two_rooms.json")

    async def main():
        node = await open_node()
        sim = await start_sim(node, scenes_dir=tmp_path)
        try:
            reply = await node.request(channel("sim.reset"), reset_request(), 30)
            assert reply.pose.x_m == 1.5
        finally:
            await sim.stop()
            await node.close()
    run(main())


def test_in_real_time_the_clock_steps_the_robot_and_a_missing_action_is_a_still_tick(run):
    """realtime_hz 5: the action of the current step is queued and applied at the next
    tick; a tick with none keeps the robot where it is (idle_steps), a late action is
    dropped, and the step budget runs on without any request."""
    async def main():
        node = await open_node()
        sim = await start_sim(node, realtime_hz=5.0)
        try:
            obs_sub = node.subscribe(channel("sim.observation"))
            status = node.subscribe(channel("sim.episode_status"))
            req = reset_request()
            reply = await node.request(channel("sim.reset"), m.ResetRequest(
                episode=req.episode, max_steps=4), 30)
            uid = reply.info.episode_uid
            assert (await obs_sub.get(timeout_s=10)).step == 0
            taken = await node.request(channel("sim.step"), m.StepRequest(
                episode_uid=uid, step=0, action=m.Action.MOVE_FORWARD), 30)
            assert taken.queued and taken.step == 0 and not taken.done
            first = await obs_sub.get(timeout_s=10)          # the tick applied it
            assert first.step == 1 and first.pose.x_m == pytest.approx(1.75)
            late = await node.request(channel("sim.step"), m.StepRequest(
                episode_uid=uid, step=0, action=m.Action.TURN_LEFT), 30)
            assert not late.queued
            # no more actions: ticks 2, 3 and 4 are idle; the budget of 4 ends the episode
            steps = [(await obs_sub.get(timeout_s=10)) for _ in range(3)]
            assert [o.step for o in steps] == [2, 3, 4] and steps[-1].done
            assert all(o.pose == first.pose for o in steps)
            while not (await status.get(timeout_s=10)).done:
                pass
            metrics = await node.request(channel("sim.metrics"),
                                         m.MetricsRequest(episode_uid=uid))
            assert (metrics.steps, metrics.idle_steps, metrics.end_reason) == (4, 3, "max_steps")
            counters = sim.node.counters
            assert counters["sim.realtime.idle_ticks"] == 3
            assert counters["sim.realtime.late_actions"] == 1
        finally:
            await sim.stop()
            await node.close()
    run(main(), timeout_s=60)
