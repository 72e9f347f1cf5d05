"""A local backend at a model's speed: its own answers, each ``latency_s`` after its call.

Latency is measured with answers that carry knowledge (issue 24): the test suite's fake
OpenAI server answers every caption with one fixed sentence and every prior with a keyword
match, so with it a late answer costs nothing because no answer is worth anything. Wrapped
in :class:`Delayed`, the offline backend (or minilm) answers exactly as it does undelayed,
only later: a call that began at t returns its answer at t + ``latency_s``, and the gateway
runs ``slots`` of them at once (its slots, :func:`~services.vlm_gateway.service._slots`),
so what the measurement shows is what arrival time alone costs.

A call whose deadline comes before t + ``latency_s`` fails with ``timeout`` at the
deadline, as a slow server's would. Answers, model and cache fingerprint are the inner
backend's: a delay changes when an answer comes, never what it says, so cached answers
stay valid (a cache hit comes at once, as with any backend).

Keys (``HSGNAV_VLM_GATEWAY__DELAY__<KEY>``): ``latency_s`` (0, the default, wraps nothing)
and ``slots`` (calls at once, like ``openai.max_concurrency``).
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

import msgspec

from hsgnav.contracts.messages import ErrorCode
from services.vlm_gateway.backends.base import Backend
from services.vlm_gateway.errors import GatewayError

T = TypeVar("T")


class DelaySettings(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    latency_s: float = 0.0    # > 0: offline and minilm answer this long after each call
    slots: int = 8            # their calls at once while delayed

    def __post_init__(self) -> None:
        if not (self.latency_s >= 0 and math.isfinite(self.latency_s)):
            raise ValueError(f"delay.latency_s: must be a finite number >= 0, "
                             f"got {self.latency_s}")
        if self.slots < 1:
            raise ValueError(f"delay.slots: must be at least 1, got {self.slots}")


class Delayed:
    """``inner``'s answers, each returned ``latency_s`` after the call began."""

    def __init__(self, inner: Backend, latency_s: float) -> None:
        self.inner = inner
        self.latency_s = latency_s
        self.name = inner.name
        self.model = inner.model
        self.procedures = inner.procedures

    def fingerprint(self) -> str:
        method = getattr(self.inner, "fingerprint", None)
        return method() if callable(method) else ""

    async def load(self) -> None:
        load = getattr(self.inner, "load", None)
        if load is not None:
            await load()

    def state(self) -> str:
        return self.inner.state()

    async def aclose(self) -> None:
        await self.inner.aclose()

    async def _later(self, what: str, deadline: float,
                     call: Callable[[], Awaitable[T]]) -> T:
        due = time.monotonic() + self.latency_s
        value = await call()
        if due > deadline:
            await asyncio.sleep(max(0.0, deadline - time.monotonic()))
            raise GatewayError(ErrorCode.TIMEOUT, f"{self.name} {what}: the answer is due "
                               f"{self.latency_s:g} s after the call (delay.latency_s), "
                               "after the deadline")
        await asyncio.sleep(max(0.0, due - time.monotonic()))
        return value

    async def caption(self, request: Any, deadline: float) -> Any:
        return await self._later("caption", deadline,
                                 lambda: self.inner.caption(request, deadline))

    async def summarize(self, request: Any, deadline: float) -> Any:
        return await self._later("summarize", deadline,
                                 lambda: self.inner.summarize(request, deadline))

    async def prior(self, request: Any, deadline: float) -> Any:
        return await self._later("prior", deadline,
                                 lambda: self.inner.prior(request, deadline))

    async def verify(self, request: Any, deadline: float) -> Any:
        return await self._later("verify", deadline,
                                 lambda: self.inner.verify(request, deadline))

    async def embed(self, texts: list[str], deadline: float) -> Any:
        return await self._later("embed", deadline, lambda: self.inner.embed(texts, deadline))

    async def frame_score(self, request: Any, deadline: float) -> Any:
        return await self._later("frame_score", deadline,
                                 lambda: self.inner.frame_score(request, deadline))

    async def parse_goal(self, request: Any, deadline: float) -> Any:
        return await self._later("parse_goal", deadline,
                                 lambda: self.inner.parse_goal(request, deadline))
