"""Per-procedure statistics of the gateway (``@rpc/stats``, and counters in ``@rpc/info``)."""

from __future__ import annotations

import collections

import numpy as np

from hsgnav.contracts.messages import ProcedureStats

LATENCY_WINDOW = 2048      # latencies kept per procedure for the percentiles


class Tally:
    """Requests, answers, cache hits, merged requests, errors by code and the latest
    :data:`LATENCY_WINDOW` latencies of one procedure."""

    def __init__(self) -> None:
        self.requests = 0
        self.answered = 0
        self.cache_hits = 0
        self.deduplicated = 0      # requests that waited on an identical one's call
        self.errors: collections.Counter[str] = collections.Counter()
        self.latencies_ms: collections.deque[float] = collections.deque(maxlen=LATENCY_WINDOW)

    def message(self) -> ProcedureStats:
        if self.latencies_ms:
            p50, p90, p99 = np.percentile(np.asarray(self.latencies_ms), [50, 90, 99])
        else:
            p50 = p90 = p99 = 0.0
        return ProcedureStats(requests=self.requests, answered=self.answered,
                              cache_hits=self.cache_hits, errors=dict(self.errors),
                              latency_p50_ms=float(p50), latency_p90_ms=float(p90),
                              latency_p99_ms=float(p99))
