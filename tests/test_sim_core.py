"""The sim's pure core and the oracle agent, without Zenoh or pybullet rendering."""

from __future__ import annotations

import math

import pytest

from hsgnav.contracts.messages import Action, ErrorCode
from hsgnav.episodes import load_episodes
from hsgnav.nav.motion import Pose2D
from hsgnav.runner import episode_spec
from hsgnav.scene import load_scene
from services.planner.oracle import OracleAgent
from services.sim.camera import CameraProfile
from services.sim.core import SimCore, SimFault
from tests.conftest import DATA

SCENE = load_scene(DATA / "two_rooms.scene.json")
EPISODES = load_episodes(DATA / "two_rooms.episodes.json")


class NoWorld:
    """Stands in for the pybullet world: the core never needs pixels for its logic."""

    def __init__(self, scene, camera) -> None:
        self.closed = False

    def close(self) -> None:
        self.closed = True


def make_core(**kw) -> SimCore:
    def load(scene_id: str):
        if scene_id != SCENE.id:
            raise SimFault(ErrorCode.NOT_FOUND, scene_id, "episode.scene_id")
        return SCENE
    return SimCore(load, CameraProfile(), make_world=NoWorld, **kw)


def drive(core: SimCore, agent: OracleAgent, uid: str, budget: int = 500) -> int:
    step = 0
    while True:
        ep = core.current(uid)
        action = Action(agent.act(ep.pose))
        reply = core.step(uid, step, action)
        step = reply.step
        if reply.done or step >= budget:
            return step


@pytest.mark.parametrize("index", [0, 1])
def test_oracle_on_the_core_succeeds_with_high_spl(index):
    core = make_core()
    info, _ = core.reset(episode_spec(EPISODES[index]), 500)
    ep = core.current(info.episode_uid)
    agent = OracleAgent(ep.assets.grid, ep.goal_field)
    drive(core, agent, info.episode_uid)
    metrics = core.metrics(info.episode_uid)
    assert metrics.success and metrics.stop_called
    assert metrics.spl >= 0.9
    assert metrics.path_length_m >= metrics.d0_m - 0.1  # no shortcut through walls
    assert metrics.collisions == 0


def test_budget_ends_the_episode_without_success():
    core = make_core()
    info, _ = core.reset(episode_spec(EPISODES[0]), 3)
    for t in range(3):
        reply = core.step(info.episode_uid, t, Action.TURN_LEFT)
    assert reply.done and core.current().reason == "max_steps"
    with pytest.raises(SimFault) as err:
        core.step(info.episode_uid, 3, Action.TURN_LEFT)
    assert err.value.code is ErrorCode.CONFLICT
    m = core.metrics(info.episode_uid)
    assert not m.success and not m.stop_called and m.steps == 3 and m.spl == 0.0
    assert m.soft_spl == 0.0 and m.dtg_m == pytest.approx(m.d0_m)


def test_oracle_stops_at_once_inside_the_goal_area():
    core = make_core()
    info, _ = core.reset(episode_spec(EPISODES[0]), 500)
    ep = core.current()
    agent = OracleAgent(ep.assets.grid, ep.goal_field)
    rows, cols = (ep.goal_field == 0).nonzero()
    x, y = ep.assets.grid.cell_to_world(int(rows[0]), int(cols[0]))
    assert agent.act(Pose2D(x, y, 0.0)) == "stop"
    assert agent.act(Pose2D(1.5, 1.5, 0.0)) != "stop"


def test_scene_cache_closes_evicted_worlds():
    core = make_core(settings=None)
    first = core.assets(SCENE.id)
    assert core.assets(SCENE.id) is first
    core.close()
    assert first.world.closed


def test_turns_accumulate_to_a_full_revolution():
    core = make_core()
    info, pose = core.reset(episode_spec(EPISODES[0]), 500)
    for t in range(12):
        reply = core.step(info.episode_uid, t, Action.TURN_RIGHT)
    assert math.isclose(math.cos(reply.pose.yaw_rad), math.cos(pose.yaw_rad), abs_tol=1e-9)
    assert (reply.pose.x_m, reply.pose.y_m) == (pose.x_m, pose.y_m)
