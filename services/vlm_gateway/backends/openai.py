"""The ``openai`` backend: any server speaking OpenAI's chat-completions protocol.

Ollama, vLLM and llama.cpp's server all do (``POST {base_url}/chat/completions`` and
``POST {base_url}/embeddings``). The policy, so that a slow, loading or flaky model server
never blocks a caller and never hands it an unchecked answer:

- **Deadlines.** Every call gets an absolute ``time.monotonic()`` deadline. Each HTTP attempt
  runs with ``connect``/``read``/``write``/``pool`` timeouts no longer than the time left,
  inside an overall ``asyncio.timeout`` (httpx's read timeout is per read, not per reply).
  A read timeout, or the deadline passing anywhere (waiting for a slot included), is
  ``TIMEOUT`` at once: the server is busy with the request, so sending it again would only
  add load.
- **Retries.** Only for failures that say nothing about the request: connection errors
  (refused, connect timeout, connection dropped before the reply) and HTTP 408, 409, 429 and
  5xx. At most ``max_retries`` retries, each after ``Retry-After`` when the server sends it
  (seconds or an HTTP date), else after exponential backoff with full jitter,
  ``uniform(0, min(backoff_max_s, backoff_base_s * 2**retry))``. A wait that would end past
  the deadline is not slept: the call gives up at once with ``BACKEND_UNAVAILABLE``. Other
  4xx replies are ``BAD_REQUEST`` (with the server's message), never retried; retries used
  up are ``BACKEND_UNAVAILABLE`` naming the last failure.
- **Answers are checked here** (:mod:`.openai_answers`; the prompts and schemas are
  :mod:`.openai_prompts`), whatever the server claims to enforce. ``prior``, ``verify``
  (with TextInstanceNav's parsed goal and observations as text, when the request has them),
  ``frame_score`` (the frame's image and the prompt, or without an image a list of the
  frame's detections) and ``parse_goal`` (:mod:`.goal_prompts`) ask for JSON by
  ``response_format`` (a JSON schema) *and* in the prompt, so servers without structured
  output still answer; the reply is parsed (bare or in a ```` ```json ```` fence, after any
  ``<think>…</think>`` block) and checked: types, ranges (nothing is clamped), every
  candidate id exactly once. An invalid answer gets one repair turn (the conversation, the
  invalid answer, and a message naming what was wrong); still invalid is ``INVALID_ANSWER``.
  A reply that is not a chat completion at all is ``INVALID_ANSWER`` without repair: the
  server, not the model, is at fault.
- **Circuit breaker** (:mod:`.breaker`). ``breaker_failures`` consecutive calls ending in
  ``TIMEOUT``, ``BACKEND_UNAVAILABLE`` or ``INVALID_ANSWER`` (after its repair turn) open
  it: calls then fail at once with ``BACKEND_UNAVAILABLE`` for ``breaker_reset_s``; then
  one trial call is let through (``half_open``) and its outcome closes or reopens the
  breaker. A server that answers only garbage is as useless as one that does not answer,
  and each of its answers costs two requests (issue 26: garbage JSON cost one request per
  step). Other answers (a client error, a valid answer) count as a success.
- **Concurrency.** At most ``max_concurrency`` HTTP requests in flight per backend.
- **API key.** Read once from the environment variable ``api_key_env`` and sent as
  ``Authorization: Bearer …`` when not empty; it is never logged nor kept in the settings.
"""

from __future__ import annotations

import asyncio
import email.utils
import json
import logging
import os
import random
import time
from collections.abc import Awaitable, Callable
from datetime import UTC, datetime
from typing import Any

import httpx
import msgspec
import numpy as np

from hsgnav.contracts.messages import (
    CaptionRequest,
    ErrorCode,
    FrameScoreRequest,
    Goal,
    ParseGoalRequest,
    PriorRequest,
    PriorScore,
    SummarizeRequest,
    VerifyRequest,
)
from services.vlm_gateway.backends.base import PROCEDURES, FrameScore, Verdict, unit_rows
from services.vlm_gateway.backends.breaker import CircuitBreaker
from services.vlm_gateway.backends.goal_prompts import (
    GOAL_SCHEMA,
    GOAL_SCHEMA_NAME,
)
from services.vlm_gateway.backends.openai_answers import (
    AnswerError,
    check_frame_score,
    check_goal_answer,
    check_prior,
    check_verdict,
    parse_json_answer,
    strip_thinking,
)
from services.vlm_gateway.backends.openai_prompts import (
    FRAME_SCHEMA,
    FRAME_SCHEMA_NAME,
    PRIOR_SCHEMA_NAME,
    PROMPT_VERSION,
    VERIFY_SCHEMA,
    VERIFY_SCHEMA_NAME,
    Messages,
    caption_messages,
    frame_messages,
    goal_messages,
    prior_messages,
    prior_schema,
    repair_messages,
    summarize_messages,
    verify_messages,
)
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.goal_words import default_words

log = logging.getLogger(__name__)

RETRY_STATUSES = frozenset({408, 409, 429})       # and every 5xx
SERVER_MESSAGE_CHARS = 300


class OpenAISettings(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Keys of the ``openai`` backend (``openai.<key>`` in the gateway's configuration)."""

    base_url: str = "http://localhost:11434/v1"   # Ollama's OpenAI-compatible endpoint
    model: str = "qwen3-vl:8b"
    embed_model: str = ""            # "" -> this backend offers no embeddings
    api_key_env: str = "OPENAI_API_KEY"   # variable holding the key; unset/empty -> no header
    connect_timeout_s: float = 3.0
    read_timeout_s: float = 60.0
    max_retries: int = 3
    backoff_base_s: float = 0.5
    backoff_max_s: float = 8.0
    max_concurrency: int = 4
    breaker_failures: int = 5
    breaker_reset_s: float = 30.0
    temperature: float = 0.0
    max_tokens: int = 256
    seed: int | None = 0
    structured_output: bool = True   # response_format json_schema for JSON answers

    def __post_init__(self) -> None:
        if not self.base_url.startswith(("http://", "https://")):
            raise ValueError(f"openai.base_url: must start with http:// or https://, "
                             f"got '{self.base_url}'")
        if not self.model.strip():
            raise ValueError("openai.model: must not be empty")
        positive = {"connect_timeout_s": self.connect_timeout_s,
                    "read_timeout_s": self.read_timeout_s,
                    "breaker_reset_s": self.breaker_reset_s}
        for name, value in positive.items():
            if not value > 0:
                raise ValueError(f"openai.{name}: must be > 0, got {value}")
        if self.max_retries < 0:
            raise ValueError(f"openai.max_retries: must be >= 0, got {self.max_retries}")
        if not self.backoff_base_s >= 0:
            raise ValueError(f"openai.backoff_base_s: must be >= 0, got {self.backoff_base_s}")
        if not self.backoff_max_s >= self.backoff_base_s:
            raise ValueError(f"openai.backoff_max_s: must be >= backoff_base_s "
                             f"({self.backoff_base_s}), got {self.backoff_max_s}")
        at_least_one = {"max_concurrency": self.max_concurrency,
                        "breaker_failures": self.breaker_failures,
                        "max_tokens": self.max_tokens}
        for name, value in at_least_one.items():
            if value < 1:
                raise ValueError(f"openai.{name}: must be at least 1, got {value}")
        if not 0.0 <= self.temperature <= 2.0:
            raise ValueError(f"openai.temperature: must be in [0, 2], got {self.temperature}")


def server_message(content: bytes) -> str:
    """The error text of a server reply (``{"error": {"message"}}``, ``{"error": "..."}``,
    ``{"detail"}`` or the raw body), truncated."""
    text = content.decode("utf-8", errors="replace").strip()
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        data = None
    if isinstance(data, dict):
        error = data.get("error", data.get("detail", data.get("message")))
        if isinstance(error, dict):
            error = error.get("message", error)
        if error is not None:
            text = error if isinstance(error, str) else json.dumps(error)
    text = " ".join(text.split())
    return text if len(text) <= SERVER_MESSAGE_CHARS else text[:SERVER_MESSAGE_CHARS] + "…"


def parse_retry_after(value: str | None, now: datetime | None = None) -> float | None:
    """Seconds to wait from a ``Retry-After`` header (delta-seconds or an HTTP date)."""
    if value is None or not value.strip():
        return None
    value = value.strip()
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = email.utils.parsedate_to_datetime(value)
        except (TypeError, ValueError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=UTC)
        seconds = (when - (now or datetime.now(UTC))).total_seconds()
    return max(seconds, 0.0) if seconds == seconds else None   # NaN -> None


# --- wire replies ---------------------------------------------------------------------


class _ChatMessage(msgspec.Struct):
    content: str | None = None


class _Choice(msgspec.Struct):
    message: _ChatMessage
    finish_reason: str | None = None


class _ChatCompletion(msgspec.Struct):
    choices: list[_Choice]


class _EmbeddingRow(msgspec.Struct):
    index: int
    embedding: list[float]


class _EmbeddingList(msgspec.Struct):
    data: list[_EmbeddingRow]


# --- the backend ----------------------------------------------------------------------


class OpenAIBackend:
    """The Backend protocol over an OpenAI-compatible HTTP server (see the module doc).

    ``transport`` or ``client`` replace the HTTP layer in tests (an injected ``client`` is
    not closed by :meth:`aclose`); ``sleep`` and ``rng`` drive the retry waits and their
    jitter; ``clock`` drives the circuit breaker. Deadlines are always ``time.monotonic()``.
    """

    name = "openai"

    def __init__(self, settings: OpenAISettings | None = None, *,
                 transport: httpx.AsyncBaseTransport | None = None,
                 client: httpx.AsyncClient | None = None,
                 sleep: Callable[[float], Awaitable[None]] = asyncio.sleep,
                 rng: random.Random | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings or OpenAISettings()
        s = self.settings
        self.model = s.model
        self.procedures = frozenset(p for p in PROCEDURES if p != "embed" or s.embed_model)
        self._base_url = s.base_url.rstrip("/")
        key = os.environ.get(s.api_key_env, "") if s.api_key_env else ""
        self._headers = {"Authorization": f"Bearer {key}"} if key else {}
        self._own_client = client is None
        if client is None:
            client = httpx.AsyncClient(
                transport=transport,
                limits=httpx.Limits(max_connections=s.max_concurrency,
                                    max_keepalive_connections=s.max_concurrency))
        self._client = client
        self._slots = asyncio.Semaphore(s.max_concurrency)
        self._sleep = sleep
        self._rng = rng or random.Random()
        self._breaker = CircuitBreaker(s.breaker_failures, s.breaker_reset_s, clock)
        self._counters = {"http_requests": 0, "retries": 0, "repairs": 0}

    # --- the protocol ---------------------------------------------------------------
    async def caption(self, request: CaptionRequest, deadline: float) -> str:
        with self._breaker.call():
            return await self._text(caption_messages(request), deadline)

    async def summarize(self, request: SummarizeRequest, deadline: float) -> str:
        with self._breaker.call():
            return await self._text(summarize_messages(request), deadline)

    async def prior(self, request: PriorRequest, deadline: float) -> list[PriorScore]:
        if not request.candidates:
            return []
        ids = [c.id for c in request.candidates]
        with self._breaker.call():
            return await self._structured(prior_messages(request), PRIOR_SCHEMA_NAME,
                                          prior_schema(ids), lambda a: check_prior(a, ids),
                                          deadline)

    async def verify(self, request: VerifyRequest, deadline: float) -> Verdict:
        with self._breaker.call():
            return await self._structured(verify_messages(request), VERIFY_SCHEMA_NAME,
                                          VERIFY_SCHEMA, check_verdict, deadline)

    async def frame_score(self, request: FrameScoreRequest, deadline: float) -> FrameScore:
        with self._breaker.call():
            return await self._structured(frame_messages(request), FRAME_SCHEMA_NAME,
                                          FRAME_SCHEMA, check_frame_score, deadline)

    async def parse_goal(self, request: ParseGoalRequest, deadline: float) -> Goal:
        with self._breaker.call():
            return await self._structured(goal_messages(request), GOAL_SCHEMA_NAME,
                                          GOAL_SCHEMA, lambda a: check_goal_answer(a, request),
                                          deadline)

    async def embed(self, texts: list[str], deadline: float) -> np.ndarray:
        if not self.settings.embed_model:
            raise GatewayError(ErrorCode.BAD_REQUEST,
                               "openai: no embeddings, openai.embed_model is empty")
        if not texts:
            return np.zeros((0, 0), dtype=np.float32)
        with self._breaker.call():
            content = await self._post("/embeddings", {"model": self.settings.embed_model,
                                                       "input": texts}, deadline)
        try:
            rows = sorted(msgspec.json.decode(content, type=_EmbeddingList).data,
                          key=lambda r: r.index)
        except msgspec.DecodeError as exc:
            raise GatewayError(ErrorCode.INVALID_ANSWER,
                               f"openai: reply is not an embedding list: {exc}") from None
        if [r.index for r in rows] != list(range(len(texts))):
            raise GatewayError(ErrorCode.INVALID_ANSWER, f"openai: {len(rows)} embeddings "
                               f"(indices {[r.index for r in rows]}) for {len(texts)} texts")
        dims = {len(r.embedding) for r in rows}
        if len(dims) != 1 or 0 in dims:
            raise GatewayError(ErrorCode.INVALID_ANSWER,
                               f"openai: embedding dimensions {sorted(dims)}")
        return unit_rows(np.array([r.embedding for r in rows], dtype=np.float32))

    def state(self) -> str:
        return self._breaker.state()

    def counters(self) -> dict[str, int]:
        """``http_requests`` (attempts sent), ``retries``, ``repairs``, ``breaker_opened``."""
        return {**self._counters, "breaker_opened": self._breaker.opened}

    def fingerprint(self) -> str:
        """What changes answers besides ``model``: prompts, sampling, the embedding model,
        and the knowledge file that ``parse_goal`` answers are read through."""
        s = self.settings
        return (f"{PROMPT_VERSION};temperature={s.temperature};max_tokens={s.max_tokens};"
                f"seed={s.seed};structured={int(s.structured_output)};"
                f"embed_model={s.embed_model};words={default_words().knowledge.digest}")

    async def aclose(self) -> None:
        if self._own_client:
            await self._client.aclose()

    # --- chat -----------------------------------------------------------------------
    def _chat_body(self, messages: Messages, schema: tuple[str, dict] | None) -> dict:
        s = self.settings
        body: dict[str, Any] = {"model": s.model, "messages": messages,
                                "temperature": s.temperature, "max_tokens": s.max_tokens}
        if s.seed is not None:
            body["seed"] = s.seed
        if schema is not None and s.structured_output:
            name, json_schema = schema
            body["response_format"] = {"type": "json_schema", "json_schema": {
                "name": name, "schema": json_schema, "strict": True}}
        return body

    async def _chat(self, messages: Messages, schema: tuple[str, dict] | None,
                    deadline: float) -> tuple[str, str]:
        """The assistant's content and the finish reason."""
        content = await self._post("/chat/completions", self._chat_body(messages, schema),
                                   deadline)
        try:
            reply = msgspec.json.decode(content, type=_ChatCompletion)
        except msgspec.DecodeError as exc:
            raise GatewayError(ErrorCode.INVALID_ANSWER,
                               f"openai: reply is not a chat completion: {exc}") from None
        if not reply.choices:
            raise GatewayError(ErrorCode.INVALID_ANSWER, "openai: chat completion without "
                               "choices")
        choice = reply.choices[0]
        return choice.message.content or "", choice.finish_reason or ""

    async def _text(self, messages: Messages, deadline: float) -> str:
        answer, finish = await self._chat(messages, None, deadline)
        text = strip_thinking(answer)
        if not text:
            cut = " (cut off at max_tokens)" if finish == "length" else ""
            raise GatewayError(ErrorCode.INVALID_ANSWER, f"openai: empty answer{cut}")
        return text

    async def _structured(self, messages: Messages, name: str, schema: dict,
                          check: Callable[[Any], Any], deadline: float) -> Any:
        """A checked JSON answer, after at most one repair turn."""
        answer, _ = await self._chat(messages, (name, schema), deadline)
        try:
            return check(parse_json_answer(answer))
        except AnswerError as exc:
            problem = str(exc)
        self._counters["repairs"] += 1
        answer, finish = await self._chat(repair_messages(messages, answer, problem),
                                          (name, schema), deadline)
        try:
            return check(parse_json_answer(answer))
        except AnswerError as exc:
            cut = " (cut off at max_tokens)" if finish == "length" else ""
            raise GatewayError(ErrorCode.INVALID_ANSWER, f"openai: {name} answer invalid "
                               f"after a repair turn: {exc}{cut}") from None

    # --- HTTP -----------------------------------------------------------------------
    async def _post(self, path: str, body: dict, deadline: float) -> bytes:
        """POST ``body`` as JSON and return the 2xx reply's bytes, retrying per the policy."""
        s = self.settings
        url = self._base_url + path
        attempts = 0
        while True:
            retry_after: float | None = None
            try:
                response = await self._attempt(url, body, deadline)
            except (httpx.ConnectError, httpx.ConnectTimeout, httpx.RemoteProtocolError,
                    httpx.ReadError, httpx.WriteError) as exc:
                failure = f"connection failed ({type(exc).__name__}: {exc or 'no detail'})"
            except httpx.TimeoutException as exc:
                raise GatewayError(ErrorCode.TIMEOUT, f"openai: no reply in time "
                                   f"({type(exc).__name__})") from None
            else:
                status = response.status_code
                if status < 300:
                    return response.content
                message = server_message(response.content)
                if status not in RETRY_STATUSES and status < 500:
                    raise GatewayError(ErrorCode.BAD_REQUEST,
                                       f"openai: server refused the request ({status}: "
                                       f"{message})")
                failure = f"{status} ({message})"
                retry_after = parse_retry_after(response.headers.get("retry-after"))
            attempts += 1
            if attempts > s.max_retries:
                raise GatewayError(ErrorCode.BACKEND_UNAVAILABLE,
                                   f"openai: {failure} after {attempts} attempts")
            if retry_after is not None:
                wait = retry_after
            else:
                cap = min(s.backoff_max_s, s.backoff_base_s * 2 ** (attempts - 1))
                wait = self._rng.uniform(0.0, cap)
            left = deadline - time.monotonic()
            if wait >= left:
                raise GatewayError(ErrorCode.BACKEND_UNAVAILABLE,
                                   f"openai: {failure}; the next try in {wait:.2f} s would "
                                   f"be past the deadline ({max(left, 0.0):.2f} s left)")
            log.info("openai: %s, retry %d in %.2f s", failure, attempts, wait)
            self._counters["retries"] += 1
            await self._sleep(wait)

    async def _attempt(self, url: str, body: dict, deadline: float) -> httpx.Response:
        """One request within a concurrency slot, none of it past the deadline."""
        left = deadline - time.monotonic()
        if left <= 0:
            raise GatewayError(ErrorCode.TIMEOUT, "openai: deadline passed")
        s = self.settings
        try:
            async with asyncio.timeout(left):
                async with self._slots:
                    left = max(deadline - time.monotonic(), 1e-3)
                    timeout = httpx.Timeout(connect=min(s.connect_timeout_s, left),
                                            read=min(s.read_timeout_s, left),
                                            write=min(s.read_timeout_s, left),
                                            pool=min(s.connect_timeout_s, left))
                    self._counters["http_requests"] += 1
                    return await self._client.post(url, json=body, headers=self._headers,
                                                   timeout=timeout)
        except TimeoutError:
            raise GatewayError(ErrorCode.TIMEOUT, "openai: deadline passed (waiting for a "
                               "connection slot or the reply)") from None
