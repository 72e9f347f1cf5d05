"""The ``openai`` backend's circuit breaker: ``failures`` consecutive calls that end in
``TIMEOUT``, ``BACKEND_UNAVAILABLE`` or ``INVALID_ANSWER`` open it; calls then fail at once
with ``BACKEND_UNAVAILABLE`` for ``reset_s``; then one trial call is let through
(``half_open``) and its outcome closes or reopens it. Any other outcome is a success; a
cancelled call says nothing about the server."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from hsgnav.contracts.messages import ErrorCode
from services.vlm_gateway.errors import GatewayError

log = logging.getLogger("services.vlm_gateway.backends.openai")   # the backend's log

_BREAKER_FAILURES = frozenset({ErrorCode.TIMEOUT, ErrorCode.BACKEND_UNAVAILABLE,
                               ErrorCode.INVALID_ANSWER})


class CircuitBreaker:
    """closed -> (``failures`` consecutive failed calls) -> open -> (``reset_s``) ->
    half_open: one trial call; its success closes, its failure reopens."""

    def __init__(self, failures: int, reset_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._needed = failures
        self._reset_s = reset_s
        self._clock = clock
        self._consecutive = 0
        self._opened_at: float | None = None
        self._trial = False
        self.opened = 0                 # times it opened

    def state(self) -> str:
        if self._opened_at is None:
            return "closed"
        return "half_open" if self._clock() - self._opened_at >= self._reset_s else "open"

    @contextmanager
    def call(self) -> Iterator[None]:
        """Admit one call (or fail fast) and record how it ended."""
        state = self.state()
        if state == "open":
            left = self._reset_s - (self._clock() - self._opened_at)
            raise GatewayError(ErrorCode.BACKEND_UNAVAILABLE,
                               f"openai: circuit open, retry in {max(left, 0.0):.1f} s")
        if state == "half_open":
            if self._trial:
                raise GatewayError(ErrorCode.BACKEND_UNAVAILABLE,
                                   "openai: circuit half-open, a trial call is in flight")
            self._trial = True
        trial = state == "half_open"
        try:
            yield
        except GatewayError as exc:
            if exc.code in _BREAKER_FAILURES:
                self._failed(trial)
            else:
                self._succeeded()
            raise
        except BaseException:           # cancelled: says nothing about the server
            if trial:
                self._trial = False
            raise
        else:
            self._succeeded()

    def _succeeded(self) -> None:
        self._consecutive = 0
        self._opened_at = None
        self._trial = False

    def _failed(self, trial: bool) -> None:
        self._consecutive += 1
        if trial or (self._opened_at is None and self._consecutive >= self._needed):
            self._opened_at = self._clock()
            self._trial = False
            self.opened += 1
            log.warning("openai: circuit open after %d failed calls, for %.0f s",
                        self._consecutive, self._reset_s)
