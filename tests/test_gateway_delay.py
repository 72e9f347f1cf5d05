"""The local backends at a model's speed (``vlm_gateway.delay``, backends/delayed.py): the
same answers as undelayed, each ``latency_s`` after its call, ``slots`` at once, a timeout
at the deadline when the answer would come after it."""

from __future__ import annotations

import asyncio
import time

import pytest

from hsgnav.contracts import messages as m
from hsgnav.runtime.config import load_config
from services.vlm_gateway.backends.delayed import Delayed, DelaySettings
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.service import Gateway, GatewayConfig

ROOMS = {"a": "a bedroom with a nightstand and a wardrobe", "b": "a kitchen with an oven",
         "c": "a bathroom with a sink"}


def prior_request(target: str, deadline_ms: int = 10_000) -> m.PriorRequest:
    return m.PriorRequest(target=target, deadline_ms=deadline_ms, candidates=[
        m.PriorCandidate(id=i, description=d) for i, d in ROOMS.items()])


def scores(reply: m.PriorReply) -> list[tuple[str, float, str]]:
    return [(s.id, s.score, s.reason) for s in reply.scores]


def test_delayed_answers_are_the_offline_answers_each_latency_after_its_call(run):
    async def main():
        plain = Gateway(GatewayConfig(cache_path=""))
        slow = Gateway(GatewayConfig(cache_path="", delay=DelaySettings(latency_s=0.3)))
        assert isinstance(slow.backends["offline"], Delayed)
        assert slow.slot_counts == {"offline": 8} and plain.slot_counts == {"offline": 1}
        try:
            for target in ("bed", "oven"):
                start = time.monotonic()
                late = await slow.prior(prior_request(target))
                elapsed = time.monotonic() - start
                now = await plain.prior(prior_request(target))
                assert scores(late) == scores(now) and elapsed >= 0.3
                assert late.meta.backend == now.meta.backend == "offline"
                assert late.meta.model == now.meta.model and not late.meta.cached
            caption = m.CaptionRequest(objects=[m.ObjectBrief(label="toilet"),
                                                m.ObjectBrief(label="sink")])
            assert (await slow.caption(caption)).text == (await plain.caption(caption)).text
            start = time.monotonic()
            again = await slow.prior(prior_request("bed"))   # the cache answers at once
            assert again.meta.cached and time.monotonic() - start < 0.2
        finally:
            await slow.close()
            await plain.close()
    run(main())


def test_delayed_calls_run_slots_at_once(run):
    async def main():
        for slots, least, most in ((8, 0.3, 0.55), (2, 1.2, 2.0)):
            gw = Gateway(GatewayConfig(cache_path="", delay=DelaySettings(latency_s=0.3,
                                                                         slots=slots)))
            try:
                start = time.monotonic()
                replies = await asyncio.gather(*(gw.prior(prior_request(f"thing {i}"))
                                                 for i in range(8)))
                elapsed = time.monotonic() - start
                assert len(replies) == 8 and least <= elapsed < most, (slots, elapsed)
            finally:
                await gw.close()
    run(main())


def test_an_answer_due_after_the_deadline_is_a_timeout_at_the_deadline(run):
    async def main():
        gw = Gateway(GatewayConfig(cache_path="", delay=DelaySettings(latency_s=2.0)))
        try:
            start = time.monotonic()
            with pytest.raises(GatewayError) as err:
                await gw.prior(prior_request("bed", deadline_ms=300))
            elapsed = time.monotonic() - start
            assert err.value.code is m.ErrorCode.TIMEOUT and 0.25 <= elapsed < 1.0
            assert gw.stats["prior"].errors == {"timeout": 1}
        finally:
            await gw.close()
    run(main())


def test_delay_keys_load_from_the_environment_and_bad_values_name_the_key():
    env = {"HSGNAV_VLM_GATEWAY__DELAY__LATENCY_S": "2",
           "HSGNAV_VLM_GATEWAY__DELAY__SLOTS": "4"}
    config = load_config(GatewayConfig, "vlm_gateway", environ=env)
    assert config.delay == DelaySettings(latency_s=2.0, slots=4)
    assert GatewayConfig().delay.latency_s == 0.0          # off by default: nothing wrapped
    assert not isinstance(Gateway(GatewayConfig(cache_path="")).backends["offline"], Delayed)
    for bad, key in (({"latency_s": -1.0}, "delay.latency_s"),
                     ({"latency_s": float("inf")}, "delay.latency_s"),
                     ({"slots": 0}, "delay.slots")):
        with pytest.raises(ValueError, match=key):
            DelaySettings(**bad)
