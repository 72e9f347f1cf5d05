"""TextInstanceNav in the planner (issue 25): the instance the text means, the check before
the stop, and the service's parse and verdicts through a fake gateway."""

from __future__ import annotations

import asyncio
import collections
import types

import pytest

from hsgnav.contracts import messages as m
from hsgnav.runtime.node import RpcError
from services.planner.agent import Task
from services.planner.instance import InstanceGoal, InstanceSettings, brief, hue_contradicts, match
from services.planner.map_state import MapState
from services.planner.text_goal import TextGoal
from tests.test_hsg_service import obj

GOAL = m.Goal(category="armchair", attributes={"color": "blue"},
              relations=[m.GoalRelation(kind="near", category="bookshelf")],
              text="the blue armchair next to the bookshelf")


def _state(*objects) -> MapState:
    state = MapState("e")
    state.snapshot = types.SimpleNamespace(objects={o.id: o for o in objects})
    state.pose = types.SimpleNamespace(x=0.0, y=0.0, yaw_rad=0.0)
    return state


def test_match_counts_the_colour_and_near_clauses_the_map_can_show():
    blue = obj(1, "armchair", 2.0, 2.0, "blue")
    red = obj(2, "armchair", 6.0, 2.0, "red")
    shelf = obj(3, "bookshelf", 2.0, 3.0)
    assert match(GOAL, blue, [red, shelf], near_m=1.5) == (2, 0)
    assert match(GOAL, red, [blue, shelf], near_m=1.5) == (0, 1)     # shelf 4.1 m away
    assert match(GOAL, obj(4, "armchair", 6.0, 2.0), [], near_m=1.5) == (0, 0)  # no colour
    grey = m.Goal(category="sofa", attributes={"color": "gray"})
    assert match(grey, obj(5, "sofa", 0, 0, "grey"), [], 1.5) == (1, 0)
    shaded = m.Goal(category="sofa", attributes={"color": "light grey"})   # the shade is
    assert match(shaded, obj(6, "sofa", 0, 0, "gray"), [], 1.5) == (1, 0)  # verify's


def test_the_rule_keeps_the_best_matching_instance_and_never_a_rejected_one():
    rule = InstanceGoal()
    rule.reset(Task("armchair", instance_text=GOAL.text))
    rule.goal = GOAL
    near = obj(1, "armchair", 1.0, 0.0, "red")               # nearer, the wrong colour
    far = obj(2, "armchair", 6.0, 0.0, "blue")
    shelf = obj(3, "bookshelf", 6.0, 1.0)
    state = _state(near, far, shelf)
    assert rule.targets(state, [near, far]) == [far]
    everything = [near, far, shelf]
    rule.set_verdict(far.id, False, rule.around(far, everything))
    assert rule.targets(state, [near, far]) == []          # near is red: a hue away
    assert rule.counts["passed_over"] == 1
    free = InstanceGoal(InstanceSettings(verify=False))    # no-verify: the best as it is
    free.reset(Task("armchair", instance_text=GOAL.text))
    free.goal = GOAL
    free.set_verdict(far.id, False, free.around(far, everything))
    assert free.targets(state, [near, far]) == [near]
    rule.set_verdict(near.id, False, rule.around(near, everything))
    assert rule.targets(state, [near, far]) == []
    objectnav = InstanceGoal()
    objectnav.reset(Task("armchair"))
    assert objectnav.targets(state, [near, far]) == [near, far] and not objectnav.active
    assert objectnav.may_stop(near)


def test_only_a_hue_contradiction_passes_a_candidate_over():
    assert hue_contradicts("blue", "red") and hue_contradicts("light green", "brown")
    assert hue_contradicts("purple", "green") and hue_contradicts("pink", "orange")
    assert not hue_contradicts("blue", "purple") and not hue_contradicts("red", "pink")
    assert not hue_contradicts("red", "brown")                    # a dark orange: a neighbour
    for shade in ("white", "gray", "grey", "black", "beige", "navy"):  # lightness, off-circle
        assert not hue_contradicts("white", shade) and not hue_contradicts(shade, "blue")


def test_a_candidate_a_hue_away_is_passed_over_until_its_colour_vote_turns():
    rule = InstanceGoal()
    rule.reset(Task("armchair", instance_text=GOAL.text))
    rule.goal = GOAL
    green = obj(1, "armchair", 1.0, 0.0, "green")
    assert rule.targets(_state(green), [green]) == []
    assert rule.targets(_state(green), [green]) == [] and rule.counts["passed_over"] == 1
    blue = obj(1, "armchair", 1.0, 0.0, "blue")              # its colour vote turned
    assert rule.targets(_state(blue), [blue]) == [blue]
    black = obj(2, "armchair", 1.0, 0.0, "black")            # maybe a blue in shadow
    assert rule.targets(_state(black), [black]) == [black]   # left to the check
    assert rule.summary() == {"passed_over": 1}
    keep = InstanceGoal(InstanceSettings(pass_over_contradicted=False))
    keep.reset(Task("armchair", instance_text=GOAL.text))
    keep.goal = GOAL
    assert keep.targets(_state(green), [green]) == [green]


def test_a_rejected_instance_is_judged_again_once_more_is_mapped_around_it():
    rule = InstanceGoal()
    rule.reset(Task("armchair", instance_text=GOAL.text))
    rule.goal = GOAL
    chair = obj(1, "armchair", 1.0, 0.0, "blue")
    lamp = obj(2, "lamp", 1.5, 0.0)
    state = _state(chair, lamp)
    rule.set_verdict(chair.id, False, rule.around(chair, [chair, lamp]))
    assert rule.around(chair, [chair, lamp]) == {2}
    assert rule.targets(state, [chair]) == []
    far = obj(3, "bookshelf", 9.0, 0.0)                       # outside the radius: no news
    assert rule.targets(_state(chair, lamp, far), [chair]) == []
    shelf = obj(4, "bookshelf", 1.0, 1.0)                     # the related object, mapped
    assert rule.targets(_state(chair, lamp, shelf), [chair]) == [chair]
    assert rule.counts["reopened"] == 1 and not rule.may_stop(chair)   # asked again
    red = obj(5, "armchair", 1.0, 0.0, "red")        # its colour contradicts the goal's
    rule.set_verdict(red.id, False, rule.around(red, [red, lamp]))
    assert rule.targets(_state(red, lamp, shelf), [red]) == []          # never again


def test_a_stop_waits_for_the_verdict_and_no_verify_stops_at_once():
    rule = InstanceGoal()
    rule.reset(Task("armchair", instance_text=GOAL.text))
    chair = obj(1, "armchair", 1.0, 0.0, "blue")
    assert not rule.may_stop(chair) and not rule.may_stop(chair)
    assert rule.take_asked() == [1] and rule.take_asked() == []     # asked once
    rule.set_verdict(1, True)
    assert rule.may_stop(chair)
    assert rule.summary() == {"holds": 2, "verified": 1}
    free = InstanceGoal(InstanceSettings(verify=False))
    free.reset(Task("armchair", instance_text=GOAL.text))
    assert free.may_stop(chair) and free.take_asked() == []


def test_without_a_verdict_the_map_decides_and_a_contradiction_rejects():
    rule = InstanceGoal()
    rule.reset(Task("armchair", instance_text=GOAL.text))
    rule.goal = GOAL
    assert rule.fallback_verdict(obj(1, "armchair", 0, 0, "blue"), []) is True
    assert rule.fallback_verdict(obj(2, "armchair", 0, 0, "red"), []) is False
    assert rule.verdicts == {1: True, 2: False} and rule.counts["verify_failed"] == 2


def test_brief_tells_the_gateway_the_measured_extent_and_base():
    b = brief(obj(1, "armchair", 2.0, 3.0, "blue"))
    assert (b.label, b.color_name, b.centroid_xy_m) == ("armchair", "blue", (2.0, 3.0))
    assert b.size_xyz_m == pytest.approx((0.5, 0.5, 0.8)) and b.base_z_m == 0.0


class _Gateway:
    """parse_goal and verify answering after ``delay_s`` (verify: ``verdict``, or a
    timeout when None)."""

    def __init__(self, delay_s: float, verdict: bool | None) -> None:
        self.delay_s, self.verdict, self.verified = delay_s, verdict, []

    async def parse_goal(self, text, category="", deadline_s=None):
        await asyncio.sleep(self.delay_s)
        return m.ParseGoalReply(goal=m.Goal(category="chair", attributes={"color": "blue"},
                                            relations=list(GOAL.relations), room="study"),
                                meta=m.AnswerMeta(backend="fake", model="fake",
                                                  latency_ms=0.0, cached=False))

    async def verify(self, target, description, **kw):
        self.verified.append((target, description, kw))
        await asyncio.sleep(self.delay_s)
        if self.verdict is None:
            raise RpcError(m.ErrorCode.TIMEOUT, "no answer in time")
        return m.VerifyReply(match=self.verdict, confidence=0.9, reason="fake",
                             meta=m.AnswerMeta(backend="fake", model="fake", latency_ms=0.0,
                                               cached=False))


def _text_goal(latency_steps: int, delay_s: float, verdict: bool | None):
    counts = collections.Counter()
    node = types.SimpleNamespace(count=lambda name: counts.update([name]))
    gateway = _Gateway(delay_s, verdict)
    return TextGoal(node, gateway, latency_steps, False, on_wait=lambda: None), gateway, counts


def test_the_parse_and_the_verdict_land_latency_steps_later(run):
    async def main():
        text, gateway, counts = _text_goal(2, 0.05, verdict=False)
        rule = InstanceGoal()
        rule.reset(Task("armchair", instance_text=GOAL.text))
        chair, shelf = obj(1, "armchair", 1.0, 0.0, "blue"), obj(2, "bookshelf", 1.5, 0.5)
        state = _state(chair, shelf)
        text.start(0, rule, "armchair")
        await text.land(1, rule, state)
        assert rule.goal.attributes == {}                    # not yet: due at step 2
        await text.land(2, rule, state)
        assert rule.goal.category == "armchair"              # the episode's category stays
        assert rule.goal.attributes == {"color": "blue"} and rule.goal.room == "study"
        assert not rule.may_stop(chair)
        assert text.ask(3, rule, state, None)
        await text.land(4, rule, state)
        assert rule.verdicts == {}
        await text.land(5, rule, state)
        assert rule.verdicts == {1: False} and not rule.may_stop(chair)
        (target, description, kw), = gateway.verified
        assert target == GOAL.text and description == "a blue armchair"
        assert kw["candidate"].label == "armchair"
        assert [n.label for n in kw["neighbours"]] == ["bookshelf"]
        assert kw["goal"].attributes == {"color": "blue"} and kw["viewpoint_xy_m"] == (0, 0)
    run(main(), timeout_s=30)


def test_a_verify_that_fails_falls_back_to_the_map_and_is_counted(run):
    async def main():
        text, _, counts = _text_goal(0, 0.0, verdict=None)
        rule = InstanceGoal()
        rule.reset(Task("armchair", instance_text=GOAL.text))
        chair = obj(1, "armchair", 1.0, 0.0, "blue")
        state = _state(chair)
        assert not rule.may_stop(chair)
        text.ask(0, rule, state, None)
        await text.land(0, rule, state)
        assert rule.verdicts == {1: True} and counts["planner.verify_errors.timeout"] == 1
        assert rule.may_stop(chair)
        offline = TextGoal(types.SimpleNamespace(count=lambda n: None), None, 0, False,
                           on_wait=None)
        other = InstanceGoal()
        other.reset(Task("armchair", instance_text=GOAL.text))
        other.may_stop(chair)
        offline.ask(0, other, state, None)                   # no gateway: the map decides
        assert other.verdicts == {1: True} and other.counts["verify_failed"] == 1
    run(main(), timeout_s=30)
