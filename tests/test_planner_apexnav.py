"""The apexnav agent: its adaptive switch between the nearest frontier and a tour of the
high-valued ones, and its target-centric fusion of each instance's views."""

from __future__ import annotations

import math

import msgspec
import pytest

from hsgnav.contracts import messages as m
from services.planner.agent import Task
from services.planner.apexnav import SIMILAR, Apex, ApexSettings, TargetFusion, mode
from services.planner.follower import FollowerSettings, FrontierFollower
from services.planner.map_state import MapState
from tests.test_hsg_service import obj, update
from tests.test_planner_vlfm import _state, run_through_services


def test_flat_values_explore_geometrically_and_spread_ones_semantically():
    # σ of (0.20, 0.21, 0.22) is 0.0082 < 0.030 and max/mean 0.22 / 0.21 = 1.048 < 1.2
    assert mode([0.20, 0.21, 0.22], 0.030, 1.2) == "geometric"
    # σ of (0.1, 0.1, 0.4) is 0.141 and max/mean 0.4 / 0.2 = 2.0
    assert mode([0.1, 0.1, 0.4], 0.030, 1.2) == "semantic"
    # flat but high-spread in ratio alone: (0.01, 0.03) σ 0.01, max/mean 1.5 -> semantic
    assert mode([0.01, 0.03], 0.030, 1.2) == "semantic"
    assert mode([0.0, 0.0], 0.030, 1.2) == "geometric"          # nothing seen yet


def apex_agent(settings: ApexSettings | None = None) -> FrontierFollower:
    agent = FrontierFollower(Apex(settings), FollowerSettings(initial_spin_steps=0),
                             target_rule=TargetFusion(settings))
    agent.reset(Task("bed"))
    return agent


def test_the_switch_takes_the_nearest_before_any_value_and_the_valued_one_after():
    agent = apex_agent()
    state = _state(None)                           # no frame scored: every value 0
    here = agent._from_agent(state)
    nearest = min(state.frontiers, key=lambda f: math.dist(f.viewpoint_xy_m, (4.0, 2.5)))
    assert agent.chooser.choose(state, state.frontiers, here).id == nearest.id == 3
    scored = _state(0.9, yaw=math.pi / 2)          # facing frontier 1, to the north
    agent.chooser.observe(scored)
    assert agent.chooser.values.value(scored.frontiers[0]) > 0.5      # frontier 1
    assert agent.chooser.choose(scored, scored.frontiers, here).id == 1
    assert agent.summary()["choices"] == {"geometric": 1, "semantic": 1, "frames_scored": 1}


def _seen(step: int, scores: dict[str, float], xy=(4.8, 2.5), oid: int = 7) -> MapState:
    """The agent at (4, 2.5) facing +x sees instance ``oid`` at ``xy`` at ``step`` with
    the accumulated ``scores``."""
    o = msgspec.structs.replace(obj(oid, max(scores, key=scores.get), *xy),
                                label_scores=scores, last_seen_step=step)
    msg = msgspec.structs.replace(update("e", step, [o]),
                                  pose=m.Pose(x_m=4.0, y_m=2.5, yaw_rad=0.0))
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    return state


def accepted(fusion: TargetFusion, state: MapState) -> list:
    """What the fusion accepts of every mapped instance (as if the stable-label rule had
    passed them all)."""
    return fusion.targets(state, list(state.objects.values()))


def test_an_instance_is_the_target_only_after_views_that_agree():
    fusion = TargetFusion(ApexSettings(min_views=2, accept=0.45))
    fusion.reset(Task("bed"))
    # first view on the axis (c = 1): "bed" 0.8 -> V_bed 0.8 after one view: not yet
    state = _seen(10, {"bed": 0.8})
    fusion.observe(state)
    assert fusion.fused(7)["bed"] == pytest.approx(0.8) and accepted(fusion, state) == []
    # second view: the accumulated bed score rose by 0.7; C = 1, c = 1 -> V = 0.75
    state = _seen(11, {"bed": 1.5})
    fusion.observe(state)
    assert fusion.fused(7)["bed"] == pytest.approx(0.75)
    assert [o.id for o in accepted(fusion, state)] == [7]
    # a third view says "sofa" 0.9 (a similar object), not bed. With equal confidences C
    # stays 1 and each view weighs as much as all before it: V_bed = (0.75 + 0) / 2 =
    # 0.375, V_sofa = (0 + 0.9) / 2 = 0.45: no longer the target
    state = _seen(12, {"bed": 1.5, "sofa": 0.9})
    fusion.observe(state)
    assert fusion.fused(7) == pytest.approx({**dict.fromkeys(fusion.labels, 0.0),
                                             "bed": 0.375, "sofa": 0.45})
    assert accepted(fusion, state) == []
    # a fourth view says bed 0.9 again: V_bed = (0.375 + 0.9) / 2 = 0.6375 > V_sofa 0.225
    state = _seen(13, {"bed": 2.4, "sofa": 0.9})
    fusion.observe(state)
    assert fusion.fused(7)["bed"] == pytest.approx(0.6375)
    assert [o.id for o in accepted(fusion, state)] == [7]
    # a view at 30° off the axis (c = cos²(30/39.5 · 90°) = 0.138) weighs little:
    # V_bed = (1 · 0.6375 + 0.138 · 0) / 1.138 = 0.560
    off = _seen(14, {"bed": 2.4, "sofa": 0.9}, xy=(4.0 + math.cos(math.radians(30)),
                                                  2.5 + math.sin(math.radians(30))))
    fusion.observe(off)
    c = math.cos(30 / 39.5 * math.pi / 2) ** 2
    assert fusion.fused(7)["bed"] == pytest.approx(0.6375 / (1 + c))


def test_views_outside_the_field_of_view_do_not_count_and_the_list_can_be_replaced():
    fusion = TargetFusion()
    fusion.reset(Task("bed"))
    fusion.observe(_seen(10, {"bed": 0.9}, xy=(3.0, 2.5)))        # behind the agent
    assert fusion.fused(7) == {}
    assert fusion.labels == ("bed", *SIMILAR["bed"])
    custom = TargetFusion(ApexSettings(similar={"bed": ["cot"]}))
    custom.reset(Task("bed"))
    assert custom.labels == ("bed", "cot")
    with pytest.raises(ValueError, match="min_views"):
        ApexSettings(min_views=0)


def test_apexnav_runs_the_example_episodes_through_the_services(run):
    results, _ = run_through_services(run, "apexnav")
    for r in results:
        assert r.error is None and r.metrics.success, r
        assert r.planner.agent == "apexnav" and r.planner.choices


def test_the_fusion_filters_the_stable_label_rule_and_never_widens_it():
    agent = apex_agent(ApexSettings(min_views=1, accept=0.45))
    weak = _seen(10, {"bed": 0.8})              # fused 0.8, but an accumulated score < 1.0
    agent.target_rule.observe(weak)
    assert agent.target_rule.fused(7)["bed"] == pytest.approx(0.8)
    assert agent.target_objects(weak) == []     # the stable-label rule says not yet
    strong = _seen(11, {"bed": 1.6})            # +0.8: both rules agree
    agent.target_rule.observe(strong)
    assert [o.id for o in agent.target_objects(strong)] == [7]


def test_an_accepted_instance_stays_the_target_down_to_keep():
    """Accepted at V_bed 0.75; a view without a bed label takes V_bed to 0.375, below
    accept (0.45) but above keep (0.3): still the target; with keep = accept (the old
    rule) it is dropped. A fresh instance at 0.375 is not accepted either way."""
    for keep, still in ((0.3, [7]), (0.45, [])):
        fusion = TargetFusion(ApexSettings(min_views=2, accept=0.45, keep=keep))
        fusion.reset(Task("bed"))
        for step, scores in ((10, {"bed": 0.8}), (11, {"bed": 1.5})):
            fusion.observe(_seen(step, scores))
        assert [o.id for o in accepted(fusion, _seen(11, {"bed": 1.5}))] == [7]
        state = _seen(12, {"bed": 1.5})            # in view, no rise: a view without it
        fusion.observe(state)
        assert fusion.fused(7)["bed"] == pytest.approx(0.375)
        assert [o.id for o in accepted(fusion, state)] == still
    with pytest.raises(ValueError, match="keep: must be in"):
        ApexSettings(accept=0.45, keep=0.5)
