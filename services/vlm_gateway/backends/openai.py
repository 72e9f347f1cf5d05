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
- **Answers are checked here**, whatever the server claims to enforce. ``prior``, ``verify``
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
- **Circuit breaker.** ``breaker_failures`` consecutive calls ending in ``TIMEOUT``,
  ``BACKEND_UNAVAILABLE`` or ``INVALID_ANSWER`` (after its repair turn) open it: calls then
  fail at once with ``BACKEND_UNAVAILABLE`` for ``breaker_reset_s``; then one trial call is
  let through (``half_open``) and its outcome closes or reopens the breaker. A server that
  answers only garbage is as useless as one that does not answer, and each of its answers
  costs two requests (issue 26: garbage JSON cost one request per step). Other answers
  (a client error, a valid answer) count as a success.
- **Concurrency.** At most ``max_concurrency`` HTTP requests in flight per backend.
- **API key.** Read once from the environment variable ``api_key_env`` and sent as
  ``Authorization: Bearer …`` when not empty; it is never logged nor kept in the settings.
"""

from __future__ import annotations

import asyncio
import base64
import email.utils
import json
import logging
import os
import random
import re
import time
from collections.abc import Awaitable, Callable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

import httpx
import msgspec
import numpy as np

from hsgnav.contracts.messages import (
    CaptionRequest,
    ErrorCode,
    FrameDetection,
    FrameScoreRequest,
    Goal,
    ObjectBrief,
    ParseGoalRequest,
    PriorRequest,
    PriorScore,
    SummarizeRequest,
    VerifyRequest,
)
from services.vlm_gateway.backends.base import PROCEDURES, FrameScore, Verdict, unit_rows
from services.vlm_gateway.backends.goal_prompts import (
    GOAL_SCHEMA,
    GOAL_SCHEMA_NAME,
    GoalAnswerError,
    check_goal,
    goal_user_text,
    observed_lines,
)
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.goal_words import GoalWords, default_words

log = logging.getLogger(__name__)

# Part of the cache fingerprint: bump on prompt edits. (Issue 25's additions change no
# prompt of a request that could be sent before them: no bump.)
PROMPT_VERSION = "openai-prompts/1"
PRIOR_SCHEMA_NAME = "prior_scores"
VERIFY_SCHEMA_NAME = "verify_verdict"
FRAME_SCHEMA_NAME = "frame_score"
RETRY_STATUSES = frozenset({408, 409, 429})       # and every 5xx
SERVER_MESSAGE_CHARS = 300
ANSWER_QUOTE_CHARS = 80
IMAGE_URL_PREFIX = "data:image/jpeg;base64,"

Messages = list[dict[str, Any]]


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


# --- prompts (pure) -----------------------------------------------------------------------

_PLACE_SYSTEM = ("You describe places inside a house for a mobile robot's map. Answer with "
                 "plain text only: no lists, no markdown, no preamble.")
_JSON_SYSTEM = ("You help a mobile robot search a house for objects, using commonsense about "
                "homes. Answer with JSON only: no markdown, no text before or after it.")
PRIOR_SHAPE = ('{"scores": [{"id": "<candidate id>", "score": <number 0..1>, '
               '"reason": "<a few words>"}]}')
VERIFY_SHAPE = '{"match": <true or false>, "confidence": <number 0..1>, "reason": "<a few words>"}'
FRAME_SHAPE = '{"score": <number 0..1>, "reason": "<a few words>"}'


def describe_objects(objects: list[ObjectBrief]) -> str:
    """``"red chair x2, table"``: colour and label, repeated ones counted, in first-seen order."""
    counts: dict[str, int] = {}
    for obj in objects:
        name = f"{obj.color_name} {obj.label}".strip()
        counts[name] = counts.get(name, 0) + 1
    return ", ".join(name if n == 1 else f"{name} x{n}" for name, n in counts.items())


def _user(text: str, image_jpeg: bytes = b"") -> dict[str, Any]:
    """A user message; with an image, as content parts (image first, then the text)."""
    if not image_jpeg:
        return {"role": "user", "content": text}
    url = IMAGE_URL_PREFIX + base64.b64encode(image_jpeg).decode("ascii")
    return {"role": "user", "content": [{"type": "image_url", "image_url": {"url": url}},
                                        {"type": "text", "text": text}]}


def caption_messages(request: CaptionRequest) -> Messages:
    lines = [f"Describe this zone of a house in at most {request.max_words} words: name the "
             "likely room type (for example kitchen, bedroom, bathroom, hallway) and the "
             "salient objects in it."]
    if request.image_jpeg:
        lines.append("The image shows the zone.")
    if request.objects:
        lines.append(f"Objects detected in the zone: {describe_objects(request.objects)}.")
    if request.context:
        lines.append(f"Context: {request.context}")
    return [{"role": "system", "content": _PLACE_SYSTEM},
            _user("\n".join(lines), request.image_jpeg)]


def summarize_messages(request: SummarizeRequest) -> Messages:
    zones = "\n".join(f"{i}. {text}" for i, text in enumerate(request.texts, 1))
    lines = ["These are descriptions of the zones of one region of a house:", zones,
             f"Summarise them into one description of the region in at most "
             f"{request.max_words} words. Name the likely room type first, then the salient "
             "objects."]
    if request.context:
        lines.append(f"Context: {request.context}")
    return [{"role": "system", "content": _PLACE_SYSTEM}, _user("\n".join(lines))]


def prior_messages(request: PriorRequest) -> Messages:
    """The candidates go on one line as a JSON array of ``{"id", "description"}``."""
    candidates = json.dumps([{"id": c.id, "description": c.description}
                             for c in request.candidates], ensure_ascii=False)
    text = "\n".join([
        f"Target object: {request.target}",
        "For each candidate place below, estimate the probability (a number from 0 to 1) that "
        "the target object is located there, using commonsense about where such objects are "
        "usually found in homes. Judge each candidate on its own: the scores need not sum "
        "to 1.",
        "Candidates, as a JSON array of {\"id\", \"description\"}:",
        candidates,
        "Answer with JSON only, in exactly this shape, with every candidate id exactly once:",
        PRIOR_SHAPE,
    ])
    return [{"role": "system", "content": _JSON_SYSTEM}, _user(text)]


def verify_messages(request: VerifyRequest) -> Messages:
    lines = [f"Target instance: {request.target}"]
    if request.description.strip():
        lines.append(f"Found object: {request.description}")
    if request.image_jpeg:
        lines.append("The image shows the found object.")
    lines += observed_lines(request)
    lines += ["Is the found object the target instance? Check the category and every detail "
              "the target states (colour, material, size, nearby objects, room); a different "
              "category or a contradicting detail means no match. Give your confidence in "
              "your answer as a number from 0 to 1.",
              "Answer with JSON only, in exactly this shape:", VERIFY_SHAPE]
    return [{"role": "system", "content": _JSON_SYSTEM},
            _user("\n".join(lines), request.image_jpeg)]


def goal_messages(request: ParseGoalRequest) -> Messages:
    return [{"role": "system", "content": _JSON_SYSTEM}, _user(goal_user_text(request))]


def describe_detections(detections: list[FrameDetection]) -> str:
    """``"bed (0.92), lamp (0.60)"``: label and confidence, in detection order."""
    return ", ".join(f"{d.label} ({d.score:.2f})" for d in detections)


def frame_messages(request: FrameScoreRequest) -> Messages:
    """With the frame's image: the image and the prompt (detections as a hint, if any);
    without: the prompt against the list of what was detected in the frame."""
    seen = describe_detections(request.detections)
    if request.image_jpeg:
        lines = ["The image is the robot's current camera view."]
        if seen:
            lines.append(f"An object detector found in it: {seen}.")
    else:
        lines = ["You cannot see the robot's current camera view; an object detector found "
                 f"in it: {seen or 'nothing'}."]
    lines += [f"Target: {request.target}",
              f'Statement: "{request.prompt_text()}"',
              "How well does the statement describe the view? Give a score from 0 (not at "
              "all) to 1 (certainly): high when the target is in view, in between when what "
              "is in view usually stands near the target or in the rooms where it is found.",
              "Answer with JSON only, in exactly this shape:", FRAME_SHAPE]
    return [{"role": "system", "content": _JSON_SYSTEM},
            _user("\n".join(lines), request.image_jpeg)]


def repair_messages(messages: Messages, answer: str, problem: str) -> Messages:
    """The conversation again, plus the invalid answer and what was wrong with it."""
    return [*messages, {"role": "assistant", "content": answer},
            {"role": "user", "content": f"Your answer is invalid: {problem}. Answer again with "
                                        "the corrected JSON only, in the shape asked for."}]


def _unit_number() -> dict[str, Any]:
    return {"type": "number", "minimum": 0, "maximum": 1}


def prior_schema(ids: list[str]) -> dict[str, Any]:
    """JSON schema of a prior answer; ids limited to the candidates' for constrained decoding."""
    score = {"type": "object",
             "properties": {"id": {"type": "string", "enum": ids}, "score": _unit_number(),
                            "reason": {"type": "string"}},
             "required": ["id", "score", "reason"], "additionalProperties": False}
    return {"type": "object",
            "properties": {"scores": {"type": "array", "items": score,
                                      "minItems": len(ids), "maxItems": len(ids)}},
            "required": ["scores"], "additionalProperties": False}


VERIFY_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"match": {"type": "boolean"}, "confidence": _unit_number(),
                   "reason": {"type": "string"}},
    "required": ["match", "confidence", "reason"], "additionalProperties": False}


FRAME_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"score": _unit_number(), "reason": {"type": "string"}},
    "required": ["score", "reason"], "additionalProperties": False}


# --- answers (pure) -----------------------------------------------------------------------


class AnswerError(ValueError):
    """A model answer that failed validation; the message says what was wrong."""


_FENCE = re.compile(r"```(?:json)?\s*(.*?)\s*```", re.DOTALL | re.IGNORECASE)


def strip_thinking(text: str) -> str:
    """The answer without a reasoning block: text after the last ``</think>``; an
    unterminated ``<think>`` (cut off while reasoning) leaves nothing."""
    if "</think>" in text:
        text = text.rsplit("</think>", 1)[1]
    elif text.lstrip().startswith("<think>"):
        return ""
    return text.strip()


def _clip(text: str) -> str:
    return text if len(text) <= ANSWER_QUOTE_CHARS else text[:ANSWER_QUOTE_CHARS] + "…"


def parse_json_answer(text: str) -> Any:
    """The JSON value of an answer, bare or inside a ```json fence."""
    body = strip_thinking(text)
    if not body:
        raise AnswerError("the answer is empty")
    try:
        return json.loads(body)
    except json.JSONDecodeError:
        fenced = _FENCE.search(body)
        if fenced:
            try:
                return json.loads(fenced.group(1))
            except json.JSONDecodeError:
                pass
    raise AnswerError(f"the answer is not JSON: {_clip(body)!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_unit(value: Any, where: str, problems: list[str]) -> None:
    if not _is_number(value):
        problems.append(f"{where} must be a number, got {_clip(json.dumps(value))}")
    elif not 0.0 <= value <= 1.0:       # False for NaN too
        problems.append(f"{where} = {value} is not in [0, 1]")


def _check_reason(value: Any, where: str, problems: list[str]) -> None:
    if not isinstance(value, str):
        problems.append(f"{where} must be a string")


def _raise_if(problems: list[str]) -> None:
    if problems:
        shown = problems[:5] + ([f"and {len(problems) - 5} more"] if len(problems) > 5 else [])
        raise AnswerError("; ".join(shown))


def check_prior(answer: Any, ids: list[str]) -> list[PriorScore]:
    """One score per candidate id, in ``ids`` order; keys beyond the schema are ignored."""
    if not isinstance(answer, dict) or not isinstance(answer.get("scores"), list):
        raise AnswerError('expected an object {"scores": [...]}')
    problems: list[str] = []
    known = set(ids)
    seen: set[str] = set()
    found: dict[str, PriorScore] = {}
    for i, entry in enumerate(answer["scores"]):
        cid = entry.get("id") if isinstance(entry, dict) else None
        if not isinstance(cid, str):
            problems.append(f"scores[{i}] must be an object with a string id")
            continue
        if cid not in known:
            problems.append(f"'{cid}' is not a candidate id")
        elif cid in seen:
            problems.append(f"'{cid}' appears more than once")
        seen.add(cid)
        score, reason = entry.get("score"), entry.get("reason", "")
        before = len(problems)
        _check_unit(score, f"score of '{cid}'", problems)
        _check_reason(reason, f"reason of '{cid}'", problems)
        if len(problems) == before and cid in known:
            found.setdefault(cid, PriorScore(id=cid, score=float(score), reason=reason))
    missing = [cid for cid in ids if cid not in seen]
    if missing:
        problems.append(f"missing candidate ids: {', '.join(repr(c) for c in missing)}")
    _raise_if(problems)
    return [found[cid] for cid in ids]


def check_verdict(answer: Any) -> Verdict:
    if not isinstance(answer, dict):
        raise AnswerError('expected an object {"match", "confidence", "reason"}')
    problems: list[str] = []
    match = answer.get("match")
    if not isinstance(match, bool):
        problems.append(f"match must be true or false, got {_clip(json.dumps(match))}")
    _check_unit(answer.get("confidence"), "confidence", problems)
    reason = answer.get("reason", "")
    _check_reason(reason, "reason", problems)
    _raise_if(problems)
    return Verdict(match=match, confidence=float(answer["confidence"]), reason=reason)


def check_goal_answer(answer: Any, request: ParseGoalRequest,
                      words: GoalWords | None = None) -> Goal:
    """:func:`.goal_prompts.check_goal`, its failures as :class:`AnswerError`."""
    try:
        return check_goal(answer, request, words or default_words())
    except GoalAnswerError as exc:
        raise AnswerError(str(exc)) from None


def check_frame_score(answer: Any) -> FrameScore:
    if not isinstance(answer, dict):
        raise AnswerError('expected an object {"score", "reason"}')
    problems: list[str] = []
    _check_unit(answer.get("score"), "score", problems)
    reason = answer.get("reason", "")
    _check_reason(reason, "reason", problems)
    _raise_if(problems)
    return FrameScore(score=float(answer["score"]), reason=reason)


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


# --- circuit breaker ------------------------------------------------------------------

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
