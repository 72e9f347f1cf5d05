"""Answers that land at a deterministic step (hsgnav/runtime/arrivals.py, issue 24)."""

from __future__ import annotations

import asyncio

import pytest

from hsgnav.runtime.arrivals import Arrivals


async def answer(value, delay_s: float = 0.0, fail: bool = False):
    await asyncio.sleep(delay_s)
    if fail:
        raise RuntimeError(f"{value} failed")
    return value


def test_an_answer_lands_k_steps_after_it_was_asked_for_whatever_its_speed(run):
    async def main():
        waits = []
        arrivals = Arrivals(2, on_wait=lambda: waits.append(1))
        arrivals.ask(10, "fast", answer("a"))
        arrivals.ask(10, "slow", answer("b", delay_s=0.2))
        arrivals.ask(11, "next", answer("c"))
        await asyncio.sleep(0.05)                  # "fast" is in, "slow" is not
        assert await arrivals.land(11) == []       # nothing is due before step 12
        assert arrivals.in_flight() == ["fast", "slow", "next"]
        assert [(x.key, x.value) for x in await arrivals.land(12)] == [("fast", "a"),
                                                                     ("slow", "b")]
        assert waits == [1]                        # "slow" was waited for at its step
        assert [x.value for x in await arrivals.land(13)] == ["c"]
        assert arrivals.in_flight() == []
    run(main(), timeout_s=10)


def test_with_no_latency_an_answer_lands_at_the_step_that_asked_and_is_not_a_wait(run):
    async def main():
        waits = []
        arrivals = Arrivals(0, on_wait=lambda: waits.append(1))
        arrivals.ask(5, "x", answer("a", delay_s=0.05))
        assert [(x.key, x.value) for x in await arrivals.land(5)] == [("x", "a")]
        assert waits == []
    run(main(), timeout_s=10)


def test_a_failed_answer_lands_as_its_exception_and_clear_drops_what_is_in_flight(run):
    async def main():
        arrivals = Arrivals(1)
        arrivals.ask(0, "bad", answer("a", fail=True))
        [landed] = await arrivals.land(1)
        assert landed.key == "bad" and isinstance(landed.error, RuntimeError)
        arrivals.ask(1, "old episode", answer("b", delay_s=10))
        arrivals.clear()
        assert arrivals.in_flight() == [] and await arrivals.land(100) == []
    run(main(), timeout_s=10)
    with pytest.raises(ValueError, match="latency_steps: must be >= 0"):
        Arrivals(-1)


def test_in_real_time_answers_land_when_they_have_arrived_and_nothing_is_waited_for(run):
    async def main():
        waits = []
        arrivals = Arrivals(3, on_wait=lambda: waits.append(1), as_they_come=True)
        arrivals.ask(10, "slow", answer("a", delay_s=0.2))
        arrivals.ask(10, "fast", answer("b"))
        await asyncio.sleep(0.05)
        assert [x.key for x in await arrivals.land(10)] == ["fast"]   # before its k
        assert await arrivals.land(20) == [] and arrivals.in_flight() == ["slow"]
        await asyncio.sleep(0.3)
        assert [x.value for x in await arrivals.land(21)] == ["a"]
        assert waits == []
    run(main(), timeout_s=10)
