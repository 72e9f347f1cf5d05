"""Answers that land at a deterministic step (issue 24: language-model latency off the
control loop).

A service asks the gateway at step t and goes on; the answer is handed out at step t + k
(``latency_steps``), whatever the server's real speed: sooner, it waits in the queue; later,
:meth:`Arrivals.land` waits for it then (counted), so the same seed gives the same
episode with a fast server and a slow one. k = 0 hands an answer out at the step that asked
for it, which is to wait for it there, as the services did before.

In real time (``as_they_come``) nothing is due at a step and nothing is waited for: each
answer is handed out at the first :meth:`Arrivals.land` after it has arrived (the robot
does not wait for the model; which step that is depends on the server's speed).

Answers come out in the order they were asked for, each a :class:`Landed`; a failed
request comes with its exception, for the caller to count. Everything in flight is dropped
on :meth:`clear` (a new episode). The tasks run on the service's event loop; nothing here
blocks it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

K = TypeVar("K")
T = TypeVar("T")


@dataclass(frozen=True)
class Landed(Generic[K, T]):
    """One answer handed out: its key, and its value or the exception its request raised."""

    key: K
    value: T | None = None
    error: Exception | None = None

    def result(self) -> T:
        """The value, or the request's exception raised."""
        if self.error is not None:
            raise self.error
        return self.value


@dataclass
class _Asked(Generic[K, T]):
    key: K
    due: int
    task: asyncio.Task[T]


class Arrivals(Generic[K, T]):
    """The answers a service has asked for and not yet used (module docstring)."""

    def __init__(self, latency_steps: int, on_wait: Callable[[], None] | None = None,
                 as_they_come: bool = False) -> None:
        if latency_steps < 0:
            raise ValueError(f"latency_steps: must be >= 0, got {latency_steps}")
        self.latency_steps = latency_steps
        self.as_they_come = as_they_come
        self._on_wait = on_wait
        self._asked: list[_Asked[K, T]] = []

    def ask(self, step: int, key: K, answer: Awaitable[T]) -> None:
        """Start ``answer`` now; it lands at ``step + latency_steps``."""
        task = asyncio.ensure_future(answer)
        self._asked.append(_Asked(key, step + self.latency_steps, task))

    def in_flight(self) -> list[K]:
        """The keys asked for and not yet landed, in asking order."""
        return [a.key for a in self._asked]

    async def land(self, step: int) -> list[Landed[K, T]]:
        """The answers due by ``step``, in asking order; waits for those due that have not
        arrived (``on_wait`` once per such answer). ``as_they_come``: those that have
        arrived, whatever ``step``; no wait."""
        if self.as_they_come:
            due = [a for a in self._asked if a.task.done()]
        else:
            due = [a for a in self._asked if a.due <= step]
        if not due:
            return []
        landing = {id(a) for a in due}
        self._asked = [a for a in self._asked if id(a) not in landing]
        out: list[Landed[K, T]] = []
        for a in due:
            if not a.task.done() and self._on_wait is not None and self.latency_steps > 0:
                self._on_wait()
            try:
                out.append(Landed(a.key, await a.task))
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # the caller counts what failed
                out.append(Landed(a.key, error=exc))
        return out

    def clear(self) -> None:
        """Drop everything in flight (a new episode)."""
        for a in self._asked:
            a.task.cancel()
        self._asked.clear()
