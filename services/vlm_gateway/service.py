"""The gateway service: every language and vision-language call of hsgnav goes through here.

Procedures (``vlm_gateway/@rpc/…``): ``caption``, ``summarize``, ``prior``, ``verify``,
``embed``, ``frame_score`` (VLFM's one score of a whole frame), ``parse_goal`` (an instance
text as a goal, TextInstanceNav) and ``stats``. Each procedure
is routed to a backend by configuration (``backend`` for all, ``routes`` to override one,
e.g. ``{embed: minilm, prior: minilm}``).

Never blocking the caller:
- every request carries ``deadline_ms``, counted from its arrival here; queueing for a
  backend slot counts against it, and the answer is a reply or a typed error within it;
- ``backend`` is the default: a procedure it does not offer goes to ``offline`` (an
  explicit route that names a backend without the procedure is an error at start);
- each backend has a fixed number of slots (offline and minilm: 1, openai: its
  ``max_concurrency``; offline and minilm at a model's speed, ``delay.latency_s`` > 0:
  ``delay.slots``, :mod:`.backends.delayed`); at most ``max_queue`` requests wait for
  slots in all, and one more is refused at once with ``overloaded``;
- failures are typed (``timeout``, ``overloaded``, ``backend_unavailable``,
  ``invalid_answer``, ``bad_request``) so that callers fall back.

Every answer is checked (:mod:`.checks`) and goes through a persistent content-addressed
cache (:mod:`.cache`), so a rerun makes no inference call and answers identically;
``embed`` is cached per text.

Single flight (:mod:`.flights`, ``deduplicate``, on by default): a request identical to one
still in flight (the same cache key: procedure, backend, model, fingerprint and body) is
not sent to the backend again but waits on that call, within its own deadline, and gets
its answer or its typed error; its ``AnswerMeta`` says ``cached=False`` with its own
latency, and it is counted as ``vlm.{procedure}.deduplicated``. The shared call is a task
of its own, bounded by the first request's deadline; a cancelled caller never cancels it
under the others. ``embed`` requests are not merged (their cache is per text).

Queue depth, latency percentiles, cache hit rate and error counts are in ``@rpc/stats``
(and, as counters with the deduplicated requests, in ``@rpc/info``).
"""

from __future__ import annotations

import asyncio
import importlib.util
import logging
import time
from collections.abc import Awaitable, Callable
from typing import Any

import msgspec
import numpy as np

from hsgnav.contracts.arrays import NDArray
from hsgnav.contracts.messages import (
    AnswerMeta,
    CaptionReply,
    CaptionRequest,
    EmbedReply,
    EmbedRequest,
    ErrorCode,
    FrameScoreReply,
    FrameScoreRequest,
    GatewayStats,
    GatewayStatsRequest,
    Goal,
    ParseGoalReply,
    ParseGoalRequest,
    PriorReply,
    PriorRequest,
    PriorScore,
    SummarizeReply,
    SummarizeRequest,
    VerifyReply,
    VerifyRequest,
)
from hsgnav.contracts.registry import channel
from hsgnav.runtime.config import ServiceConfig
from hsgnav.runtime.node import Node, ServiceFault
from hsgnav.runtime.service import Service, service_main
from services.vlm_gateway.backends.base import PROCEDURES, Backend
from services.vlm_gateway.backends.delayed import Delayed, DelaySettings
from services.vlm_gateway.backends.minilm import MiniLMBackend, MiniLMSettings
from services.vlm_gateway.backends.offline import OfflineBackend
from services.vlm_gateway.backends.openai import OpenAIBackend, OpenAISettings
from services.vlm_gateway.cache import AnswerCache, cache_key
from services.vlm_gateway.checks import check_frame_score, check_goal, check_scores, check_verdict
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.flights import Flights
from services.vlm_gateway.stats import Tally

log = logging.getLogger(__name__)

BACKENDS = ("offline", "openai", "minilm")


class GatewayConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """Keys of the gateway (``HSGNAV_VLM_GATEWAY__<KEY>``, nested with ``__``)."""

    backend: str = "offline"                 # offline | openai | minilm (for every procedure)
    routes: dict[str, str] = {}              # procedure -> backend, overriding ``backend``
    openai: OpenAISettings = msgspec.field(default_factory=OpenAISettings)
    minilm: MiniLMSettings = msgspec.field(default_factory=MiniLMSettings)
    delay: DelaySettings = msgspec.field(default_factory=DelaySettings)  # offline, minilm
    cache_path: str = "runs/cache/vlm_gateway.sqlite"   # "" keeps the cache in memory
    cache_enabled: bool = True               # false: no answer is stored or read
    deduplicate: bool = True                 # identical requests in flight share one call
    max_queue: int = 32                      # requests waiting for backend slots, in all

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: must be one of {', '.join(BACKENDS)}, "
                             f"got '{self.backend}'")
        for procedure, backend in self.routes.items():
            if procedure not in PROCEDURES:
                raise ValueError(f"routes: unknown procedure '{procedure}' "
                                 f"(known: {', '.join(PROCEDURES)})")
            if backend not in BACKENDS:
                raise ValueError(f"routes.{procedure}: must be one of {', '.join(BACKENDS)}, "
                                 f"got '{backend}'")
        if self.max_queue < 0:
            raise ValueError("max_queue: must be >= 0")
        if "minilm" in self.route().values() and \
                importlib.util.find_spec("sentence_transformers") is None:
            # refused when the configuration loads (eval checks it before any process
            # starts), not when the first request fails (issue 27)
            raise ValueError("backend minilm needs the minilm extra (sentence-transformers, "
                             "PyTorch CPU): pip install -e '.[minilm]' (./dev test installs "
                             "it)")

    def route(self) -> dict[str, str]:
        return {p: self.routes.get(p, self.backend) for p in PROCEDURES}


def make_backend(name: str, config: GatewayConfig) -> Backend:
    if name == "openai":
        return OpenAIBackend(config.openai)
    if name == "offline":
        local: Backend = OfflineBackend()
    elif name == "minilm":
        local = MiniLMBackend(config.minilm)
    else:
        raise ValueError(f"backend: unknown '{name}'")
    # a model's speed with the local answers (latency measurements, backends/delayed.py)
    return Delayed(local, config.delay.latency_s) if config.delay.latency_s > 0 else local


def _slots(backend: Backend, config: GatewayConfig) -> int:
    if isinstance(backend, Delayed):
        return config.delay.slots
    return config.openai.max_concurrency if backend.name == "openai" else 1


def fingerprint(backend: Backend) -> str:
    """What else, besides backend and model, changes a backend's answers."""
    method = getattr(backend, "fingerprint", None)
    return method() if callable(method) else ""


class Gateway:
    """The gateway without Zenoh: routing, slots, deadlines, cache and statistics.

    The service wraps each procedure in an RPC; tests and benchmarks may call it directly.
    """

    def __init__(self, config: GatewayConfig,
                 backends: dict[str, Backend] | None = None) -> None:
        self.config = config
        self.routes = config.route()
        self.backends = dict(backends or {})
        for name in sorted(set(self.routes.values())):
            if name not in self.backends:
                self.backends[name] = make_backend(name, config)
        # ``backend`` names the default; a procedure it does not offer (minilm has no
        # captions, openai no embeddings without ``embed_model``) goes to offline. An
        # explicit route is never redirected: there a missing procedure is an error.
        for procedure, name in self.routes.items():
            if procedure not in config.routes and procedure not in self.backends[name].procedures:
                log.info("%s: backend '%s' does not offer it; using offline", procedure, name)
                self.routes[procedure] = "offline"
                self.backends.setdefault("offline", make_backend("offline", config))
        for procedure, name in self.routes.items():
            if procedure not in self.backends[name].procedures:
                offered = ", ".join(sorted(self.backends[name].procedures))
                raise ValueError(f"routes.{procedure}: backend '{name}' does not offer "
                                 f"'{procedure}' (it offers {offered})")
        self.slot_counts = {name: _slots(b, config) for name, b in self.backends.items()}
        self.slots = {name: asyncio.Semaphore(n) for name, n in self.slot_counts.items()}
        self.cache = AnswerCache(config.cache_path or None, enabled=config.cache_enabled)
        self.flights = Flights()
        self.waiting = 0
        self.in_flight = 0
        self.stats = {p: Tally() for p in PROCEDURES}

    async def start(self) -> None:
        for backend in self.backends.values():
            load = getattr(backend, "load", None)
            if load is not None:
                await load()

    async def close(self) -> None:
        self.flights.cancel_all()
        for backend in self.backends.values():
            await backend.aclose()
        self.cache.close()

    # --- the procedures --------------------------------------------------------------
    async def caption(self, request: CaptionRequest) -> CaptionReply:
        text, meta = await self._answer("caption", request, str,
                                        lambda b, d: b.caption(request, d))
        return CaptionReply(text=text, meta=meta)

    async def summarize(self, request: SummarizeRequest) -> SummarizeReply:
        text, meta = await self._answer("summarize", request, str,
                                        lambda b, d: b.summarize(request, d))
        return SummarizeReply(text=text, meta=meta)

    async def prior(self, request: PriorRequest) -> PriorReply:
        async def call(backend: Backend, deadline: float) -> list[PriorScore]:
            scores = await backend.prior(request, deadline)
            check_scores(request, scores, backend.name)
            return scores

        scores, meta = await self._answer("prior", request, list[PriorScore], call)
        return PriorReply(scores=scores, meta=meta)

    async def verify(self, request: VerifyRequest) -> VerifyReply:
        async def call(backend: Backend, deadline: float) -> list[Any]:
            v = await backend.verify(request, deadline)
            check_verdict(v, backend.name)
            return [bool(v.match), float(v.confidence), str(v.reason)]

        (match, confidence, reason), meta = await self._answer(
            "verify", request, tuple[bool, float, str], call)
        return VerifyReply(match=match, confidence=confidence, reason=reason, meta=meta)

    async def embed(self, request: EmbedRequest) -> EmbedReply:
        """Embeddings cached per text: only the texts never seen go to the backend."""
        start = time.monotonic()
        stats = self.stats["embed"]
        stats.requests += 1
        backend = self.backends[self.routes["embed"]]
        fp = fingerprint(backend)
        keys = [cache_key("embed", backend.name, backend.model, fp, t) for t in request.texts]
        rows: list[np.ndarray | None] = []
        for key in keys:
            blob = self.cache.get(key, bytes)
            rows.append(None if blob is None else np.frombuffer(blob, dtype="<f4"))
        missing = [i for i, r in enumerate(rows) if r is None]
        try:
            if missing:
                texts = [request.texts[i] for i in missing]
                vectors = await self._call(backend, start, request.deadline_ms,
                                           lambda b, d: b.embed(texts, d))
                vectors = np.asarray(vectors, dtype=np.float32)
                if vectors.shape[0] != len(texts) or vectors.ndim != 2:
                    raise GatewayError(ErrorCode.INVALID_ANSWER,
                                       f"{backend.name}: {vectors.shape} vectors for "
                                       f"{len(texts)} texts")
                for i, vector in zip(missing, vectors, strict=True):
                    rows[i] = vector
                    self.cache.put(keys[i], "embed", backend.name, backend.model,
                                   vector.astype("<f4").tobytes())
            dims = {r.shape[0] for r in rows}
            if len(dims) != 1:
                raise GatewayError(ErrorCode.INVALID_ANSWER,
                                   f"embedding dimensions disagree: {sorted(dims)}")
        except GatewayError as exc:
            self._failed(stats, exc)
            raise
        cached = not missing
        if cached:
            stats.cache_hits += 1
        meta = self._done(stats, backend, start, cached)
        return EmbedReply(vectors=NDArray.from_numpy(np.stack(rows).astype(np.float32)),
                          meta=meta)

    async def frame_score(self, request: FrameScoreRequest) -> FrameScoreReply:
        async def call(backend: Backend, deadline: float) -> list[Any]:
            answer = await backend.frame_score(request, deadline)
            check_frame_score(answer, backend.name)
            return [float(answer.score), answer.reason]

        (score, reason), meta = await self._answer("frame_score", request, tuple[float, str],
                                                   call)
        return FrameScoreReply(score=score, reason=reason, meta=meta)

    async def parse_goal(self, request: ParseGoalRequest) -> ParseGoalReply:
        async def call(backend: Backend, deadline: float) -> Goal:
            goal = await backend.parse_goal(request, deadline)
            check_goal(request, goal, backend.name)
            return goal

        goal, meta = await self._answer("parse_goal", request, Goal, call)
        return ParseGoalReply(goal=goal, meta=meta)

    def stats_message(self, _request: GatewayStatsRequest | None = None) -> GatewayStats:
        hits = self.cache.hits
        total = hits + self.cache.misses
        return GatewayStats(
            queue_depth=self.waiting, in_flight=self.in_flight, max_queue=self.config.max_queue,
            cache_hit_rate=hits / total if total else 0.0, cache_entries=len(self.cache),
            procedures={p: s.message() for p, s in self.stats.items()},
            backends={name: b.state() for name, b in self.backends.items()},
            routes=dict(self.routes))

    def counters(self) -> dict[str, int]:
        out = {"vlm.queue_depth": self.waiting, "vlm.in_flight": self.in_flight,
               "vlm.cache_hits": self.cache.hits, "vlm.cache_misses": self.cache.misses,
               "vlm.cache_corrupt": self.cache.corrupt}
        for p, s in self.stats.items():
            out[f"vlm.{p}.requests"] = s.requests
            out[f"vlm.{p}.answered"] = s.answered
            out[f"vlm.{p}.deduplicated"] = s.deduplicated
            for code, n in s.errors.items():
                out[f"vlm.{p}.errors.{code}"] = n
        return out

    # --- machinery -------------------------------------------------------------------
    async def _answer(self, procedure: str, request: Any, value_type: Any,
                      call: Callable[[Backend, float], Awaitable[Any]]) -> tuple[Any, AnswerMeta]:
        """``request`` answered from the cache, else by the call in flight for the same key
        (a follower, counted), else by a new call of its backend that others may join; the
        value and its meta, or the typed error counted in the procedure's stats."""
        start = time.monotonic()
        stats = self.stats[procedure]
        stats.requests += 1
        backend = self.backends[self.routes[procedure]]
        body = msgspec.structs.replace(request, deadline_ms=0)
        key = cache_key(procedure, backend.name, backend.model, fingerprint(backend), body)
        value = self.cache.get(key, value_type)
        if value is not None:
            stats.cache_hits += 1
            return value, self._done(stats, backend, start, cached=True)
        flight = self.flights.join(key) if self.config.deduplicate else None
        if flight is not None:
            stats.deduplicated += 1
        else:
            flight = self.flights.start(key if self.config.deduplicate else None,
                                        self._fetch(procedure, key, backend, start,
                                                    request.deadline_ms, call))
        try:
            value = await self.flights.wait(
                flight, start + request.deadline_ms / 1000.0,
                f"{backend.name} did not answer within {request.deadline_ms} ms")
        except GatewayError as exc:
            self._failed(stats, exc)
            raise
        return value, self._done(stats, backend, start, cached=False)

    async def _fetch(self, procedure: str, key: str, backend: Backend, start: float,
                     deadline_ms: int, call: Callable[[Backend, float], Awaitable[Any]]
                     ) -> Any:
        """The backend's answer under the leader's deadline, stored in the cache."""
        value = await self._call(backend, start, deadline_ms, call)
        self.cache.put(key, procedure, backend.name, backend.model, value)
        return value

    async def _call(self, backend: Backend, start: float, deadline_ms: int,
                    call: Callable[[Backend, float], Awaitable[Any]]) -> Any:
        """Wait for a slot of ``backend`` and call it, all within the deadline."""
        deadline = start + deadline_ms / 1000.0
        slots = self.slots[backend.name]
        if not slots.locked():
            await slots.acquire()  # a free slot: taken at once, without yielding
        elif self.waiting >= self.config.max_queue:
            raise GatewayError(ErrorCode.OVERLOADED, f"{self.waiting} requests already wait "
                               f"for the {backend.name} backend (max_queue "
                               f"{self.config.max_queue})")
        else:
            self.waiting += 1
            try:
                await asyncio.wait_for(slots.acquire(), max(0.0, deadline - time.monotonic()))
            except TimeoutError:
                raise GatewayError(ErrorCode.TIMEOUT, f"waited {deadline_ms} ms for a "
                                   f"{backend.name} slot; deadline passed") from None
            finally:
                self.waiting -= 1
        # The slot is held until the backend call has really ended (a cancelled HTTP call
        # may take a moment to unwind), but the caller is answered at the deadline.
        self.in_flight += 1
        task = asyncio.ensure_future(call(backend, deadline))

        def release(done: asyncio.Future) -> None:
            self.in_flight -= 1
            slots.release()
            if not done.cancelled():
                done.exception()  # retrieved: a late failure is not an unhandled error

        task.add_done_callback(release)
        try:
            finished, _ = await asyncio.wait({task}, timeout=max(0.0, deadline - time.monotonic()))
        except asyncio.CancelledError:
            task.cancel()
            raise
        if task in finished:
            return task.result()
        task.cancel()
        raise GatewayError(ErrorCode.TIMEOUT, f"{backend.name} did not answer within "
                           f"{deadline_ms} ms")

    def _done(self, stats: Tally, backend: Backend, start: float,
              cached: bool) -> AnswerMeta:
        latency_ms = (time.monotonic() - start) * 1000.0
        stats.answered += 1
        stats.latencies_ms.append(latency_ms)
        return AnswerMeta(backend=backend.name, model=backend.model, latency_ms=latency_ms,
                          cached=cached)

    @staticmethod
    def _failed(stats: Tally, exc: GatewayError) -> None:
        stats.errors[exc.code.value] += 1
        log.info("%s", exc.message)


class GatewayService(Service[GatewayConfig]):
    """Captions, summaries, semantic priors, target verification, embeddings, frame scores
    and instance goals."""

    name = "vlm_gateway"

    def __init__(self, config: GatewayConfig, backends: dict[str, Backend] | None = None
                 ) -> None:
        super().__init__(config)
        self.gateway = Gateway(config, backends)

    async def start(self, node: Node) -> None:
        await super().start(node)
        await self.gateway.start()
        # Handlers run concurrently up to the queue bound plus every backend's slots; the
        # gateway's own queue answers ``overloaded`` before the channel's queue fills.
        concurrency = self.config.max_queue + sum(self.gateway.slot_counts.values()) + 1
        for procedure in PROCEDURES:
            node.serve(channel(f"vlm_gateway.{procedure}"),
                       self._typed(getattr(self.gateway, procedure)), concurrency=concurrency)
        node.serve(channel("vlm_gateway.stats"), self._stats)

    async def stop(self) -> None:
        await self.gateway.close()

    def counters(self) -> dict[str, int]:
        return {**super().counters(), **self.gateway.counters()}

    async def _stats(self, request: GatewayStatsRequest) -> GatewayStats:
        return self.gateway.stats_message(request)

    @staticmethod
    def _typed(method: Callable[[Any], Awaitable[Any]]) -> Callable[[Any], Awaitable[Any]]:
        async def handler(request: Any) -> Any:
            try:
                return await method(request)
            except GatewayError as exc:
                raise ServiceFault(exc.code, exc.message, exc.field) from None
        return handler


def main(argv=None) -> int:
    return service_main(GatewayService, GatewayConfig, argv)
