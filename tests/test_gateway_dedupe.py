"""Single flight in the gateway (services/vlm_gateway/flights.py): identical requests in
flight share one backend call, each within its own deadline; errors reach every waiter;
a cancelled caller does not cancel the call under the others; different requests are not
merged."""

from __future__ import annotations

import asyncio
import time

import pytest

from hsgnav.contracts import messages as m
from services.vlm_gateway.backends.base import PROCEDURES
from services.vlm_gateway.backends.openai import OpenAISettings
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.service import Gateway, GatewayConfig
from tests.fake_openai import FakeOpenAI

KITCHEN = "a kitchen area with a refrigerator, an oven and a counter"
BATHROOM = "a bathroom area with a white sink, a bathtub and a towel rack"


class ScriptedBackend:
    """Answers priors after ``delay_s`` (0.5 each), or raises ``error``; counts calls, and
    the calls that were cancelled."""

    name = "offline"
    model = "scripted"
    procedures = frozenset(PROCEDURES)

    def __init__(self, delay_s: float, error: GatewayError | None = None) -> None:
        self.delay_s = delay_s
        self.error = error
        self.calls = 0
        self.cancelled = 0

    async def prior(self, request, deadline):
        self.calls += 1
        try:
            await asyncio.sleep(self.delay_s)
        except asyncio.CancelledError:
            self.cancelled += 1
            raise
        if self.error is not None:
            raise self.error
        return [m.PriorScore(id=c.id, score=0.5) for c in request.candidates]

    async def caption(self, request, deadline):
        self.calls += 1
        await asyncio.sleep(self.delay_s)
        return "a caption"

    def state(self):
        return "closed"

    async def aclose(self):
        pass


def prior(target: str = "toilet", deadline_s: float = 3.0) -> m.PriorRequest:
    return m.PriorRequest(target=target, deadline_ms=int(deadline_s * 1000), candidates=[
        m.PriorCandidate(id="r1", description=KITCHEN),
        m.PriorCandidate(id="r2", description=BATHROOM)])


def gateway(backend, **keys) -> Gateway:
    return Gateway(GatewayConfig(cache_path="", **keys), backends={"offline": backend})


def test_two_identical_priors_in_flight_make_one_backend_call_and_both_get_the_answer(run):
    async def main():
        backend = ScriptedBackend(0.3)
        gw = gateway(backend)
        leader = asyncio.ensure_future(gw.prior(prior()))
        await asyncio.sleep(0.1)
        follower = await gw.prior(prior())
        first = await leader
        assert backend.calls == 1
        assert follower.scores == first.scores == [m.PriorScore(id="r1", score=0.5),
                                                   m.PriorScore(id="r2", score=0.5)]
        assert not first.meta.cached and not follower.meta.cached
        # each its own latency, counted from its own arrival
        assert first.meta.latency_ms >= 290 and 150 <= follower.meta.latency_ms < 280
        counters = gw.counters()
        assert counters["vlm.prior.deduplicated"] == 1
        assert counters["vlm.prior.requests"] == counters["vlm.prior.answered"] == 2
        assert len(gw.flights) == 0
        again = await gw.prior(prior())              # the call stored its answer
        assert again.meta.cached and backend.calls == 1
        await gw.close()
    run(main())


def test_identical_requests_share_one_http_request_to_a_slow_openai_server(run):
    async def main(server):
        gw = Gateway(GatewayConfig(cache_path="", backend="openai", openai=OpenAISettings(
            base_url=server.base_url, max_concurrency=8)))
        replies = await asyncio.gather(*(gw.prior(prior("sink")) for _ in range(5)))
        assert len(server.chat_requests()) == 1
        assert all(r.scores == replies[0].scores for r in replies)
        assert {s.id: s.score for s in replies[0].scores} == {"r1": 0.1, "r2": 0.9}
        assert gw.counters()["vlm.prior.deduplicated"] == 4
        await gw.close()

    with FakeOpenAI(latency_s=0.3) as server:
        run(main(server))


def test_a_follower_with_a_short_deadline_times_out_while_the_leader_succeeds(run):
    async def main():
        backend = ScriptedBackend(0.5)
        gw = gateway(backend)
        leader = asyncio.ensure_future(gw.prior(prior(deadline_s=3.0)))
        await asyncio.sleep(0.05)
        start = time.monotonic()
        with pytest.raises(GatewayError) as err:
            await gw.prior(prior(deadline_s=0.1))
        assert err.value.code is m.ErrorCode.TIMEOUT
        assert time.monotonic() - start < 0.3
        assert not leader.done()
        reply = await leader
        assert len(reply.scores) == 2 and backend.calls == 1 and backend.cancelled == 0
        stats = gw.stats_message().procedures["prior"]
        assert stats.errors == {"timeout": 1} and stats.answered == 1
        assert gw.counters()["vlm.prior.deduplicated"] == 1
        await gw.close()
    run(main())


def test_a_failing_leader_s_typed_error_reaches_its_followers(run):
    async def main():
        backend = ScriptedBackend(0.2, GatewayError(m.ErrorCode.INVALID_ANSWER,
                                                    "offline: no JSON", field="scores"))
        gw = gateway(backend)
        results = await asyncio.gather(*(gw.prior(prior()) for _ in range(3)),
                                       return_exceptions=True)
        assert backend.calls == 1
        assert all(isinstance(r, GatewayError) for r in results)
        assert [(r.code, r.message, r.field) for r in results] == \
            [(m.ErrorCode.INVALID_ANSWER, "offline: no JSON", "scores")] * 3
        assert len({id(r) for r in results}) == 3         # one error object per caller
        assert gw.stats_message().procedures["prior"].errors == {"invalid_answer": 3}
        assert gw.counters()["vlm.prior.deduplicated"] == 2
        backend.error = None                              # errors are never cached
        assert len((await gw.prior(prior())).scores) == 2 and backend.calls == 2
        await gw.close()
    run(main())


def test_cancelling_the_leader_s_caller_leaves_the_shared_call_to_its_followers(run):
    async def main():
        backend = ScriptedBackend(0.3)
        gw = gateway(backend)
        leader = asyncio.ensure_future(gw.prior(prior()))
        await asyncio.sleep(0.05)
        follower = asyncio.ensure_future(gw.prior(prior()))
        await asyncio.sleep(0.05)
        leader.cancel()
        reply = await follower
        assert leader.cancelled() and len(reply.scores) == 2
        assert backend.calls == 1 and backend.cancelled == 0
        assert (await gw.prior(prior())).meta.cached     # the answer reached the cache
        await gw.close()
    run(main())


def test_cancelling_the_only_caller_cancels_the_call_and_frees_its_slot(run):
    async def main():
        backend = ScriptedBackend(5.0)
        gw = gateway(backend)
        caller = asyncio.ensure_future(gw.prior(prior()))
        await asyncio.sleep(0.05)
        assert gw.in_flight == 1
        caller.cancel()
        await asyncio.sleep(0.05)
        assert backend.cancelled == 1 and gw.in_flight == 0 and len(gw.flights) == 0
        backend.delay_s = 0.0
        assert not (await gw.prior(prior())).meta.cached
        await gw.close()
    run(main())


def test_different_requests_are_not_merged(run):
    async def main():
        backend = ScriptedBackend(0.2)
        gw = Gateway(GatewayConfig(cache_path=""), backends={"offline": backend})
        await asyncio.gather(gw.prior(prior("toilet")), gw.prior(prior("sink")),
                             gw.caption(m.CaptionRequest(context="toilet")))
        assert backend.calls == 3
        # a deadline is not part of the request's identity: these two are merged
        await asyncio.gather(gw.prior(prior("bed", 2.0)), gw.prior(prior("bed", 3.0)))
        assert backend.calls == 4
        assert gw.counters()["vlm.prior.deduplicated"] == 1
        assert gw.counters()["vlm.caption.deduplicated"] == 0
        await gw.close()
    run(main())


def test_deduplicate_false_sends_every_request_to_the_backend(run):
    async def main():
        backend = ScriptedBackend(0.1)
        gw = gateway(backend, deduplicate=False)
        await asyncio.gather(gw.prior(prior()), gw.prior(prior()))
        assert backend.calls == 2 and gw.counters()["vlm.prior.deduplicated"] == 0
        await gw.close()
    run(main())
