"""Single-flight: identical gateway requests in flight share one backend call.

A request whose cache key names a call already in flight (same procedure, backend, model,
fingerprint and body, :func:`.cache.cache_key`) is not sent to the backend again; it waits
on that call instead:

- the first request of a key (the *leader*) starts the call as a task of its own, bounded
  by the leader's deadline (the wait for a backend slot included); later requests of the
  key (*followers*) join it while it runs;
- every request, the leader too, waits on the call within its own deadline: one whose
  deadline passes first gets ``TIMEOUT`` and the call goes on for the others;
- the call's answer, or its typed error, reaches every request still waiting (a follower
  whose deadline is later than the leader's gets the leader's ``TIMEOUT``);
- a request whose caller is cancelled stops waiting; the call itself is cancelled only
  when no request waits on it any more, so cancelling the leader's caller never cancels
  the call under its followers;
- the key leaves the table as soon as the call ends or is cancelled: a later identical
  request reads the cache (the call stores its answer there) or starts a new call.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Coroutine
from typing import Any

from hsgnav.contracts.messages import ErrorCode
from services.vlm_gateway.errors import GatewayError


class Flight:
    """One shared call: its task and how many requests wait on it now."""

    def __init__(self, key: str | None, task: asyncio.Task) -> None:
        self.key = key
        self.task = task
        self.waiters = 0


class Flights:
    """The calls in flight by cache key (module docstring)."""

    def __init__(self) -> None:
        self._flights: dict[str, Flight] = {}     # the calls others may join
        self._running: set[Flight] = set()        # every call not yet ended

    def __len__(self) -> int:
        """The number of keys with a call in flight."""
        return len(self._flights)

    def join(self, key: str) -> Flight | None:
        """The call in flight for ``key``, or None when there is none to join (none was
        started, or it has ended or is being cancelled)."""
        flight = self._flights.get(key)
        if flight is None or flight.task.done() or flight.task.cancelling():
            return None
        return flight

    def start(self, key: str | None, call: Coroutine[Any, Any, Any]) -> Flight:
        """Run ``call`` as a task of its own; under ``key`` others may :meth:`join` it
        while it runs (``key=None``: a call nobody joins)."""
        flight = Flight(key, asyncio.ensure_future(call))
        self._running.add(flight)
        if key is not None:
            self._flights[key] = flight
        flight.task.add_done_callback(lambda task: self._ended(flight))
        return flight

    async def wait(self, flight: Flight, deadline: float, timeout_message: str) -> Any:
        """The call's value, waited for until ``deadline`` (``time.monotonic()``); the
        call's own exception if it failed (a :class:`GatewayError` as a fresh copy, one per
        waiter); ``TIMEOUT`` with ``timeout_message`` when the deadline passes first. A
        cancelled waiter that was the last one cancels the call."""
        flight.waiters += 1
        try:
            done, _ = await asyncio.wait({flight.task},
                                         timeout=max(0.0, deadline - time.monotonic()))
        except asyncio.CancelledError:
            flight.waiters -= 1
            if flight.waiters == 0:
                self._abandon(flight)
            raise
        flight.waiters -= 1
        if flight.task not in done:
            raise GatewayError(ErrorCode.TIMEOUT, timeout_message)
        if flight.task.cancelled():
            raise GatewayError(ErrorCode.BACKEND_UNAVAILABLE, "the shared backend call was "
                               "cancelled (the gateway is closing)")
        exc = flight.task.exception()
        if isinstance(exc, GatewayError):
            raise GatewayError(exc.code, exc.message, exc.field) from None
        if exc is not None:
            raise exc
        return flight.task.result()

    def cancel_all(self) -> None:
        """Cancel every call in flight (the gateway is closing)."""
        for flight in list(self._running):
            self._abandon(flight)

    def _abandon(self, flight: Flight) -> None:
        if flight.key is not None and self._flights.get(flight.key) is flight:
            del self._flights[flight.key]
        flight.task.cancel()

    def _ended(self, flight: Flight) -> None:
        self._running.discard(flight)
        if flight.key is not None and self._flights.get(flight.key) is flight:
            del self._flights[flight.key]
        if not flight.task.cancelled():
            flight.task.exception()  # retrieved: a failure nobody waits for is no warning
