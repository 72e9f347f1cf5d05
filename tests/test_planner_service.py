"""The planner service over an in-process Zenoh session, with the frontier agent."""

from __future__ import annotations

import asyncio
import logging

from hsgnav.contracts.registry import channel
from hsgnav.runner import Runner
from hsgnav.runtime.service import start_service
from services.planner.service import PlannerConfig, PlannerService
from tests.conftest import open_node
from tests.test_mapper_service import start_pipeline
from tests.test_sim_service import EPISODES, reset_request


async def _with_fbe(node):
    sim, mapper, _ = await start_pipeline(node, detector="perfect")
    planner = PlannerService(PlannerConfig(robot=node.robot, agent="fbe"))
    await start_service(planner, node)
    node.spawn(planner.run())
    return sim, mapper, planner


def test_frontier_agent_finds_the_example_targets_without_ground_truth(run, caplog):
    caplog.set_level(logging.INFO, logger="services.planner.service")

    async def main():
        node = await open_node()
        sim, _, planner = await _with_fbe(node)
        try:
            results = await Runner(node, collect_maps=True).run(EPISODES)
            for r in results:
                assert r.error is None, r.error
                assert r.metrics.success, r.metrics
                assert r.map is not None and r.map.objects
                # the planner's typed account of the episode, one decision a step
                assert r.planner.agent == "fbe" and r.planner.steps == r.metrics.steps
                assert r.planner.decisions["stop_at_target"] == 1 and not r.planner.choices
            from hsgnav.contracts.messages import ErrorCode, PlannerSummaryRequest
            from hsgnav.runtime.node import RpcError
            try:
                await node.request(channel("planner.summary"),
                                   PlannerSummaryRequest(episode_uid="nope.1"), 10)
                raise AssertionError("an unknown episode got a summary")
            except RpcError as exc:
                assert exc.code == ErrorCode.NOT_FOUND and "nope.1" in str(exc)
            assert sim.node.counters["sim.ground_truth.requests"] == 0
            assert planner.node.counters["planner.reason.stop_at_target"] == 2
            await planner.stop()    # the last episode's line, if its final update is late
        finally:
            await sim.stop()
            await node.close()
    run(main(), timeout_s=120)
    # one summary line per episode (eval_stats.py reads them), the last one included
    lines = [r.getMessage() for r in caplog.records if "steps; decisions" in r.getMessage()]
    assert sorted(line.split(":")[0] for line in lines) == sorted(
        f"episode {e.episode_id}.{i}" for i, e in enumerate(EPISODES, start=1)), lines


def test_a_repeated_map_update_is_not_decided_twice(run):
    async def main():
        node = await open_node()
        sim, _, planner = await _with_fbe(node)
        try:
            updates = node.subscribe(channel("mapper.update"))
            await node.request(channel("sim.reset"), reset_request(), 30)
            first = await updates.get(timeout_s=30)
            second = await updates.get(timeout_s=30)  # the planner stepped once
            assert second.step == 1
            pub = node.publisher(channel("mapper.update"))
            await pub.put(first)  # a stale duplicate of step 0
            third = await updates.get(timeout_s=30)
            while third.step == 0:  # our own duplicate comes back to us too
                third = await updates.get(timeout_s=30)
            assert third.step == 2
            # The duplicate may be read after step 1's reply came back (a loaded machine).
            for _ in range(100):
                if planner.node.counters["planner.repeated_inputs"] >= 1:
                    break
                await asyncio.sleep(0.05)
            assert planner.node.counters["planner.repeated_inputs"] >= 1
            assert sim.node.counters.get("sim.step.errors.conflict", 0) == 0
        finally:
            await sim.stop()
            await node.close()
    run(main(), timeout_s=120)


def test_an_agent_that_fails_does_not_stop_the_service_or_the_episode(run, monkeypatch):
    from services.planner.follower import FrontierFollower

    calls = {"n": 0}
    real_act = FrontierFollower.act

    def flaky(self, state):
        calls["n"] += 1
        if calls["n"] in (3, 4):
            raise RuntimeError("a bug in the agent")
        return real_act(self, state)

    monkeypatch.setattr(FrontierFollower, "act", flaky)

    async def main():
        node = await open_node()
        sim, _, planner = await _with_fbe(node)
        try:
            results = await Runner(node, max_steps=30).run(EPISODES[:1])
            assert results[0].error is None and results[0].metrics.steps > 4
            assert planner.node.counters["planner.decision_errors"] == 2
        finally:
            await sim.stop()
            await node.close()
    run(main(), timeout_s=120)


class _PriorGateway:
    """The gateway's ``prior`` procedure, answering after ``delay_s`` with 0.5 for all."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s, self.asked = delay_s, []

    async def prior(self, target, candidates):
        from hsgnav.contracts import messages as m
        self.asked.append(dict(candidates))
        await asyncio.sleep(self.delay_s)
        return m.PriorReply(scores=[m.PriorScore(id=k, score=0.5) for k in candidates],
                            meta=m.AnswerMeta(backend="fake", model="fake", latency_ms=0.0,
                                              cached=False))


def _graph_planner(latency_steps: int, delay_s: float):
    """A planner service of the hsg agent, not started: a stub node for its counters, a
    fake gateway, and the two-room house's graph as the newest."""
    import collections
    import types

    from services.hsg.graph import HsgBuilder
    from services.hsg.service import graph_message, object_view
    from tests.test_hsg_service import OBJECTS, two_rooms

    planner = PlannerService(PlannerConfig(agent="hsg", answer_latency_steps=latency_steps))
    counts = collections.Counter()
    planner.node = types.SimpleNamespace(count=lambda name: counts.update([name]))
    planner._gateway = _PriorGateway(delay_s)
    built = HsgBuilder().update(two_rooms(), (0.0, 0.0), 0.05,
                                [object_view(o) for o in OBJECTS], step=10)
    planner._graph = graph_message("e", built, 1, 0.0, 0)
    planner._target_text = "armchair"
    return planner, counts


def test_priors_land_latency_steps_after_they_were_asked_for(run):
    """k = 2: the priors asked for at step 10 are folded in at step 12 (waited for then,
    counted, since the server takes longer than the steps do), never asked twice; k = 0:
    at step 10, not counted as a wait."""
    async def main():
        planner, counts = _graph_planner(latency_steps=2, delay_s=0.2)
        knowledge = planner.agent.knowledge
        for step in (10, 11):
            planner._ask_priors(step)
            await planner._land_priors(step)
            assert knowledge.priors == {}
        planner._ask_priors(12)
        await planner._land_priors(12)
        assert len(planner._gateway.asked) == 1 and knowledge.descriptions() == {}
        assert set(knowledge.priors.values()) == {0.5} and counts["planner.prior_waits"] == 1
        now, counts = _graph_planner(latency_steps=0, delay_s=0.05)
        now._ask_priors(10)
        await now._land_priors(10)
        assert now.agent.knowledge.descriptions() == {} and not counts
    run(main(), timeout_s=30)
