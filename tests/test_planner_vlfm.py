"""The vlfm chooser: the cells a frame sees, the value map it keeps from frame scores, and
VLFM's frontier rule (best value, keep the last unless it fell, skip repeated states)."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from hsgnav.contracts import messages as m
from hsgnav.nav.occupancy import FREE, OCCUPIED, UNKNOWN
from services.planner.agent import Task
from services.planner.follower import FollowerSettings, FrontierFollower
from services.planner.map_state import MapState
from services.planner.vlfm import Vlfm, VlfmSettings, visible_cells
from tests.test_hsg_service import update

CELL = 0.05


def test_a_frame_sees_free_cells_up_to_the_first_wall_within_its_cone():
    states = np.full((40, 80), FREE, np.uint8)            # 4 m x 2 m, origin (0, 0)
    states[:, 60] = OCCUPIED                              # a wall at x = 3.0-3.05 m
    states[:, 70:] = UNKNOWN
    seen = visible_cells(states, (0.0, 0.0), CELL, (1.0, 1.0), 0.0, math.radians(60), 5.0,
                         rays=61)
    assert seen[20, 40]                                   # ahead, 1 m away
    assert seen[20, 60]                                   # the wall itself is seen ...
    assert not seen[20, 61:].any()                        # ... and nothing behind it
    assert not seen[20, :19].any()                        # behind the agent
    assert not seen[39, 21]                               # 45° off the axis, outside 30°
    assert seen[25, 40]                                   # 0.25 m aside at 1 m: 14° off


def _state(score: float | None, yaw: float = 0.0) -> MapState:
    """The two-room map of tests.test_hsg_service, the agent at (4, 2.5), three frontiers."""
    f = [m.Frontier(id=i, centroid_xy_m=xy, viewpoint_xy_m=xy, size_cells=20,
                    info_gain_cells=800)
         for i, xy in ((1, (4.5, 4.5)), (2, (6.0, 4.5)), (3, (4.8, 2.5)))]
    msg = msgspec.structs.replace(update("e", 20, []), frontiers=f,
                                  pose=m.Pose(x_m=4.0, y_m=2.5, yaw_rad=yaw))
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    state.frames = [state.frame(score)]
    return state


def vlfm_agent(settings: VlfmSettings | None = None) -> FrontierFollower:
    agent = FrontierFollower(Vlfm(settings), FollowerSettings(initial_spin_steps=0))
    agent.reset(Task("bed"))
    return agent


def test_a_frame_score_fills_the_seen_cone_and_values_the_frontiers_in_it():
    chooser = vlfm_agent().chooser
    state = _state(0.7)                    # facing +x: frontier 3 is 0.8 m ahead
    chooser.observe(state)
    assert chooser.values.scored == 1
    fronts = {f.id: f for f in state.frontiers}
    assert chooser.value(fronts[3]) == pytest.approx(0.7)
    assert chooser.value(fronts[1]) == 0.0            # 63° off the axis: never seen
    chooser.observe(_state(None))                     # the gateway did not answer
    assert chooser.values.unscored == 1 and chooser.value(fronts[3]) == 0.7


def test_a_late_score_is_spread_over_what_its_own_frame_saw_on_the_grid_of_now():
    """A score landing k steps after its frame (issue 24) fills the cone of that frame's
    pose and occupancy, moved onto today's grid when the map has grown since."""
    chooser = vlfm_agent().chooser
    then = _state(None)                       # facing +x at (4, 2.5): frontier 3 ahead
    old = then.frame(0.7)
    grown = np.full((then.states.shape[0] + 4, then.states.shape[1] + 6), UNKNOWN, np.uint8)
    grown[4:, 6:] = then.states               # the map grew 4 rows below, 6 columns left
    origin = (-6 * CELL, -4 * CELL)
    now = _state(None, yaw=math.pi)           # the agent has turned round since
    msg = msgspec.structs.replace(
        update("e", 22, []), frontiers=now.frontiers, origin_xy_m=origin,
        occupancy=m.CompressedArray.from_numpy(grown),
        pose=m.Pose(x_m=4.0, y_m=2.5, yaw_rad=math.pi))
    now.apply(msg)
    now.frames = [old]
    chooser.observe(now)
    assert chooser.values.scored == 1 and chooser.values.map.shape == grown.shape
    fronts = {f.id: f for f in now.frontiers}
    assert chooser.value(fronts[3]) == pytest.approx(0.7)    # ahead of the old pose
    # the same frame fused on its own grid gives the same map, moved
    same = vlfm_agent().chooser
    then.frames = [old]
    same.observe(then)
    moved = chooser.values.map
    np.testing.assert_array_equal(moved.confidence[4:, 6:] > 0, same.values.map.confidence > 0)
    np.testing.assert_allclose(moved.value[4:, 6:], same.values.map.value, atol=1e-12)
    assert chooser.values.map.confidence[:4, :].sum() == 0


def test_the_best_valued_frontier_is_taken_then_kept_unless_its_value_falls():
    agent = vlfm_agent()
    chooser = agent.chooser
    state = _state(0.7)
    chooser.observe(state)
    here = agent._from_agent(state)
    assert chooser.choose(state, state.frontiers, here).id == 3          # seen at 0.7
    assert chooser.counts["best"] == 1
    # the next frame looks the other way and scores low: 3 keeps its value, kept
    turned = _state(0.1, yaw=math.pi / 2)
    chooser.observe(turned)
    assert chooser.choose(turned, turned.frontiers, here).id == 3
    assert chooser.counts["kept"] == 1
    # a frame facing 3 scores 0.1: its value falls below 0.7 - 0.01, the best is taken
    # again, and that is 3 still only if nothing else is higher: frontier 1, seen now at 0.1
    # too, ties go to the nearer
    low = _state(0.1)
    chooser.observe(low)
    pick = chooser.choose(low, low.frontiers, here)
    assert chooser.counts["kept"] == 1 and pick.id == 3
    assert chooser.value(pick) < 0.7 - 0.01


def test_equal_values_go_to_the_nearest_frontier():
    """Nothing scored yet, every value 0: the nearest (3, 0.8 m ahead), not the lowest id."""
    agent = vlfm_agent()
    state = _state(None)
    agent.chooser.observe(state)
    assert agent.chooser.choose(state, state.frontiers, agent._from_agent(state)).id == 3


def test_a_repeated_state_is_skipped_as_a_cycle():
    agent = vlfm_agent(VlfmSettings(stick_margin=0.0))
    chooser = agent.chooser
    state = _state(0.7)
    chooser.observe(state)
    here = agent._from_agent(state)
    first = chooser.choose(state, state.frontiers, here)
    chooser._last = None                   # as if the last frontier had been used up
    second = chooser.choose(state, state.frontiers, here)
    assert first.id == 3 and second.id != 3 and chooser.counts["cyclic_skipped"] == 1


def test_the_follower_asks_a_replanning_chooser_at_every_step():
    agent = vlfm_agent()
    calls = []
    choose = agent.chooser.choose
    agent.chooser.choose = lambda *a: calls.append(1) or choose(*a)
    for _ in range(3):
        assert agent.act(_state(0.5)).reason in ("explore", "look")
    assert len(calls) >= 3


def test_settings_are_checked():
    with pytest.raises(ValueError, match="rays >= 2"):
        VlfmSettings(rays=1)
    with pytest.raises(ValueError, match="min_confidence"):
        VlfmSettings(min_confidence=1.0)


def run_through_services(run, agent: str, max_steps: int = 200):
    """The example episodes through the sim, the mapper (perfect detector), the gateway
    (offline) and the planner running ``agent``: (results, the planner service)."""
    from hsgnav.runner import Runner
    from hsgnav.runtime.service import start_service
    from services.planner.config import PlannerConfig
    from services.planner.service import PlannerService
    from services.vlm_gateway.service import GatewayConfig, GatewayService
    from tests.conftest import open_node
    from tests.test_mapper_service import start_pipeline
    from tests.test_sim_service import EPISODES

    out = {}

    async def main():
        node = await open_node()
        gateway = GatewayService(GatewayConfig(robot=node.robot, cache_path=""))
        await start_service(gateway, node)
        sim, _, _ = await start_pipeline(node, detector="perfect")
        planner = PlannerService(PlannerConfig(robot=node.robot, agent=agent))
        await start_service(planner, node)
        node.spawn(planner.run())
        try:
            out["results"] = await Runner(node, max_steps=max_steps).run(EPISODES)
        finally:
            await sim.stop()
            await node.close()
        out["planner"] = planner
    run(main(), timeout_s=180)
    return out["results"], out["planner"]


def test_vlfm_runs_the_example_episodes_through_the_services_with_frame_scores(run):
    """Every step's frame is scored from the mapper's detections, and the targets found."""
    results, planner = run_through_services(run, "vlfm")
    for r in results:
        assert r.error is None and r.metrics.success, r
        assert r.planner.agent == "vlfm" and r.planner.act_ms_p50 >= 0
        assert r.planner.act_ms_max >= r.planner.act_ms_p90 >= r.planner.act_ms_p50
    values = planner.agent.chooser.values
    assert values.scored > 0 and values.unscored == 0
    assert not any(k.startswith("planner.frame_score_errors") for k in planner.node.counters)
