"""The ``openai`` gateway backend against a real HTTP fake (:mod:`tests.fake_openai`).

Retry waits go through an injected ``sleep`` that records them and returns at once, so the
fault tests are fast and see exactly what the backend asked for; the breaker gets an
injected clock. Timeouts and concurrency use small real timings.
"""

from __future__ import annotations

import asyncio
import base64
import email.utils
import json
import random
import socket
import time
from collections.abc import Awaitable, Callable
from datetime import UTC, datetime, timedelta
from typing import Any

import msgspec
import numpy as np
import pytest

from hsgnav.contracts.messages import (
    CaptionRequest,
    ErrorCode,
    ObjectBrief,
    PriorCandidate,
    PriorRequest,
    SummarizeRequest,
    VerifyRequest,
)
from services.vlm_gateway.backends.base import unit_rows
from services.vlm_gateway.backends.openai import (
    OpenAIBackend,
    OpenAISettings,
    parse_retry_after,
    server_message,
)
from services.vlm_gateway.backends.openai_answers import (
    AnswerError,
    check_prior,
    check_verdict,
    parse_json_answer,
    strip_thinking,
)
from services.vlm_gateway.backends.openai_prompts import (
    IMAGE_URL_PREFIX,
    PRIOR_SCHEMA_NAME,
    VERIFY_SCHEMA_NAME,
    describe_objects,
    prior_messages,
)
from services.vlm_gateway.errors import GatewayError
from tests.fake_openai import FakeOpenAI, Fault, chat_completion, hash_vector

JPEG = b"\xff\xd8\xff\xe0 not really a jpeg \x00\x01\x02\xff\xd9"
CAPTION = CaptionRequest(objects=[ObjectBrief(label="sink")], context="upstairs")
PRIOR = PriorRequest(target="coffee mug", candidates=[
    PriorCandidate(id="k1", description="kitchen with a counter and a coffee machine"),
    PriorCandidate(id="b1", description="bedroom with a bed and a wardrobe")])
PRIOR_IDS = ["k1", "b1"]
VERIFY = VerifyRequest(target="the red mug", description="a red mug on the counter")


class Sleeps:
    """A ``sleep`` that records the waits asked for and returns at once."""

    def __init__(self) -> None:
        self.waits: list[float] = []

    async def __call__(self, seconds: float) -> None:
        self.waits.append(seconds)
        await asyncio.sleep(0)


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def within(seconds: float) -> float:
    return time.monotonic() + seconds


async def attempt(call: Awaitable[Any]) -> Any:
    """The call's result, or the GatewayError it raised."""
    try:
        return await call
    except GatewayError as exc:
        return exc


def go(run, url: str, job: Callable[[OpenAIBackend], Awaitable[Any]], *,
       sleep: Callable[[float], Awaitable[None]] | None = None,
       clock: Callable[[], float] = time.monotonic,
       **settings: Any) -> tuple[Any, OpenAIBackend]:
    """Run ``job`` with a fresh backend on ``url`` (made inside the loop, closed after)."""
    config = {"backoff_base_s": 0.05, "backoff_max_s": 0.2, **settings}

    async def main() -> tuple[Any, OpenAIBackend]:
        backend = OpenAIBackend(OpenAISettings(base_url=url, **config),
                                sleep=sleep or Sleeps(), rng=random.Random(7), clock=clock)
        try:
            return await job(backend), backend
        finally:
            await backend.aclose()

    return run(main(), timeout_s=20.0)


def assert_error(value: Any, code: ErrorCode, *fragments: str) -> None:
    assert isinstance(value, GatewayError), f"expected {code}, got {value!r}"
    assert value.code == code, value.message
    for fragment in fragments:
        assert fragment in value.message, value.message


def closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def srv():
    with FakeOpenAI() as server:
        yield server


@pytest.fixture(autouse=True)
def no_api_key(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)


# --- requests -------------------------------------------------------------------------


def test_caption_request_carries_image_prompt_and_key(srv, run, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-123")
    request = CaptionRequest(image_jpeg=JPEG, context="ground floor", max_words=25, objects=[
        ObjectBrief(label="chair", color_name="red"), ObjectBrief(label="chair", color_name="red"),
        ObjectBrief(label="table")])
    text, _ = go(run, srv.base_url, lambda b: b.caption(request, within(5)),
                 max_tokens=100, temperature=0.2, seed=None)
    assert text == srv.caption
    [req] = srv.requests
    assert req.path == "/v1/chat/completions"
    assert req.headers["authorization"] == "Bearer sk-test-123"
    body = req.body
    assert body["model"] == "qwen3-vl:8b"
    assert (body["temperature"], body["max_tokens"]) == (0.2, 100)
    assert "seed" not in body and "response_format" not in body
    system, user = body["messages"]
    assert (system["role"], user["role"]) == ("system", "user")
    [image] = [p for p in user["content"] if p["type"] == "image_url"]
    url = image["image_url"]["url"]
    assert url.startswith("data:image/jpeg;base64,")
    assert base64.b64decode(url[len(IMAGE_URL_PREFIX):]) == JPEG
    prompt = req.user_text()
    assert "at most 25 words" in prompt and "room type" in prompt
    assert "red chair x2, table" in prompt and "ground floor" in prompt


def test_api_key_from_the_named_variable_only(srv, run, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-ignored")
    monkeypatch.setenv("HSG_TEST_KEY", "")
    go(run, srv.base_url, lambda b: b.caption(CAPTION, within(5)), api_key_env="HSG_TEST_KEY")
    monkeypatch.setenv("HSG_TEST_KEY", "k-2")
    go(run, srv.base_url, lambda b: b.caption(CAPTION, within(5)), api_key_env="HSG_TEST_KEY")
    first, second = srv.requests
    assert "authorization" not in first.headers
    assert second.headers["authorization"] == "Bearer k-2"
    assert "k-2" not in repr(OpenAISettings(api_key_env="HSG_TEST_KEY"))


def test_summarize_request_numbers_the_zones(srv, run):
    request = SummarizeRequest(texts=["a sink and a stove", "a fridge"], max_words=12)
    text, _ = go(run, srv.base_url, lambda b: b.summarize(request, within(5)), seed=42)
    assert text == srv.caption
    body = srv.requests[0].body
    assert body["seed"] == 42 and isinstance(body["messages"][1]["content"], str)
    prompt = srv.requests[0].user_text()
    assert "1. a sink and a stove\n2. a fridge" in prompt and "at most 12 words" in prompt


def test_prior_request_asks_for_the_schema_and_answers_in_order(srv, run):
    scores, _ = go(run, srv.base_url, lambda b: b.prior(PRIOR, within(5)))
    assert [s.id for s in scores] == PRIOR_IDS
    assert [s.score for s in scores] == [0.9, 0.1]       # the fake's "coffee" in k1
    body = srv.requests[0].body
    rf = body["response_format"]
    assert rf["type"] == "json_schema" and rf["json_schema"]["name"] == PRIOR_SCHEMA_NAME
    assert rf["json_schema"]["strict"] is True
    item = rf["json_schema"]["schema"]["properties"]["scores"]["items"]
    assert item["properties"]["id"]["enum"] == PRIOR_IDS
    assert item["properties"]["score"] == {"type": "number", "minimum": 0, "maximum": 1}
    prompt = srv.requests[0].user_text()
    assert '{"scores": [{"id"' in prompt and "coffee mug" in prompt


def test_prior_without_structured_output_states_the_shape_in_the_prompt(srv, run):
    scores, _ = go(run, srv.base_url, lambda b: b.prior(PRIOR, within(5)),
                   structured_output=False)
    assert [s.id for s in scores] == PRIOR_IDS
    assert "response_format" not in srv.requests[0].body


def test_prior_answer_order_fence_and_thinking(srv, run):
    answer = {"scores": [{"id": "b1", "score": 0.2, "reason": "beds"},
                         {"id": "k1", "score": 1, "reason": "mugs live here"}]}
    srv.script(Fault.content(f"<think>kitchens...</think>\n```json\n{json.dumps(answer)}\n```"))
    scores, backend = go(run, srv.base_url, lambda b: b.prior(PRIOR, within(5)))
    assert [(s.id, s.score, s.reason) for s in scores] == [("k1", 1.0, "mugs live here"),
                                                          ("b1", 0.2, "beds")]
    assert backend.counters()["repairs"] == 0 and len(srv.requests) == 1


def test_prior_without_candidates_sends_nothing(srv, run):
    scores, _ = go(run, srv.base_url,
                   lambda b: b.prior(PriorRequest(target="mug", candidates=[]), within(5)))
    assert scores == [] and srv.requests == []


def test_verify_request_with_image(srv, run):
    request = VerifyRequest(target="the red mug", description="", image_jpeg=JPEG)
    srv.script(Fault.content('{"match": false, "confidence": 0.65, "reason": "blue"}'))
    verdict, _ = go(run, srv.base_url, lambda b: b.verify(request, within(5)))
    assert (verdict.match, verdict.confidence, verdict.reason) == (False, 0.65, "blue")
    body = srv.requests[0].body
    assert body["response_format"]["json_schema"]["name"] == VERIFY_SCHEMA_NAME
    schema = body["response_format"]["json_schema"]["schema"]
    assert schema["properties"]["match"] == {"type": "boolean"}
    url = body["messages"][1]["content"][0]["image_url"]["url"]
    assert base64.b64decode(url.removeprefix(IMAGE_URL_PREFIX)) == JPEG
    assert '{"match":' in srv.requests[0].user_text()


def test_verify_default_answer(srv, run):
    verdict, _ = go(run, srv.base_url, lambda b: b.verify(VERIFY, within(5)))
    assert verdict.match is True and verdict.confidence == 0.8


def test_embeddings_request_and_unit_rows(srv, run):
    texts = ["a kitchen", "a bedroom", "a hall"]
    vectors, backend = go(run, srv.base_url, lambda b: b.embed(texts, within(5)),
                          embed_model="nomic-embed-text")
    assert "embed" in backend.procedures
    req = srv.requests[0]
    assert req.path == "/v1/embeddings"
    assert req.body == {"model": "nomic-embed-text", "input": texts}
    assert vectors.dtype == np.float32 and vectors.shape == (3, 8)
    np.testing.assert_allclose(vectors, unit_rows(np.array([hash_vector(t) for t in texts])),
                               rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(vectors, axis=1), 1.0, rtol=1e-6)


def test_embedding_rows_sorted_by_index_and_checked(srv, run):
    texts = ["x", "y"]
    rows = [{"index": i, "embedding": hash_vector(t)} for i, t in enumerate(texts)]
    srv.script(Fault.status(200, body={"data": rows[::-1]}),
               Fault.status(200, body={"data": rows[:1]}),
               Fault.status(200, body={"data": [rows[0], {"index": 1, "embedding": [1.0]}]}))

    async def job(b: OpenAIBackend) -> list[Any]:
        return [await attempt(b.embed(texts, within(5))) for _ in range(3)]

    (shuffled, short, ragged), _ = go(run, srv.base_url, job, embed_model="e")
    np.testing.assert_allclose(shuffled, unit_rows(np.array([hash_vector(t) for t in texts])))
    assert_error(short, ErrorCode.INVALID_ANSWER, "1 embeddings", "2 texts")
    assert_error(ragged, ErrorCode.INVALID_ANSWER, "dimensions [1, 8]")


def test_no_embed_model_no_embed_procedure(srv, run):
    error, backend = go(run, srv.base_url, lambda b: attempt(b.embed(["x"], within(5))))
    assert backend.procedures == frozenset({"caption", "summarize", "prior", "verify",
                                            "frame_score", "parse_goal"})
    assert_error(error, ErrorCode.BAD_REQUEST, "embed_model")
    assert srv.requests == []


# --- text answers ---------------------------------------------------------------------


def test_text_answers_lose_thinking_and_empty_ones_are_invalid(srv, run):
    srv.script(Fault.content("<think>a sink, so...</think>\n  A bathroom with a sink. "),
               Fault.content("   "),
               Fault.status(200, body=chat_completion("<think>hmm, a sink",
                                                      finish_reason="length")))

    async def job(b: OpenAIBackend) -> list[Any]:
        return [await attempt(b.caption(CAPTION, within(5))) for _ in range(3)]

    (text, empty, cut), backend = go(run, srv.base_url, job)
    assert text == "A bathroom with a sink."
    assert_error(empty, ErrorCode.INVALID_ANSWER, "empty answer")
    assert_error(cut, ErrorCode.INVALID_ANSWER, "cut off at max_tokens")
    assert len(srv.requests) == 3 and backend.counters()["repairs"] == 0


# --- faults ---------------------------------------------------------------------------


def test_429_retry_after_is_the_wait(srv, run):
    srv.script(Fault.status(429, retry_after="1"))
    sleeps = Sleeps()
    text, backend = go(run, srv.base_url, lambda b: b.caption(CAPTION, within(5)), sleep=sleeps)
    assert text == srv.caption and sleeps.waits == [1.0]
    assert len(srv.requests) == 2
    assert backend.counters() == {"http_requests": 2, "retries": 1, "repairs": 0,
                                  "breaker_opened": 0}


def test_retry_after_http_date(srv, run):
    when = email.utils.format_datetime(datetime.now(UTC) + timedelta(seconds=3), usegmt=True)
    srv.script(Fault.status(503, retry_after=when))
    sleeps = Sleeps()
    go(run, srv.base_url, lambda b: b.caption(CAPTION, within(10)), sleep=sleeps)
    [wait] = sleeps.waits
    assert 1.0 < wait <= 3.0


def test_500_then_success_with_jittered_backoff(srv, run):
    srv.script(Fault.status(500))
    sleeps = Sleeps()
    text, _ = go(run, srv.base_url, lambda b: b.caption(CAPTION, within(5)), sleep=sleeps,
                 backoff_base_s=0.4, backoff_max_s=1.0)
    assert text == srv.caption and len(srv.requests) == 2
    [wait] = sleeps.waits
    assert 0.0 <= wait <= 0.4


def test_dropped_connection_is_retried(srv, run):
    srv.script(Fault.drop())
    text, backend = go(run, srv.base_url, lambda b: b.caption(CAPTION, within(5)))
    assert text == srv.caption and backend.counters()["retries"] == 1


def test_loading_model_exhausts_retries_within_the_deadline(srv, run):
    srv.script(*[Fault.status(503, body={"error": "model is loading"})] * 10)

    async def job(b: OpenAIBackend) -> tuple[Any, float, Any]:
        start = time.monotonic()
        error = await attempt(b.caption(CAPTION, start + 3.0))
        elapsed = time.monotonic() - start
        return error, elapsed, b.counters()

    (error, elapsed, counters), _ = go(run, srv.base_url, job, sleep=asyncio.sleep,
                                       max_retries=2)
    assert_error(error, ErrorCode.BACKEND_UNAVAILABLE, "503 (model is loading) after 3 attempts")
    assert len(srv.requests) == 3 and counters["retries"] == 2
    assert elapsed < 3.0


def test_backoff_caps_grow_exponentially(srv, run):
    srv.script(*[Fault.status(502)] * 4)
    sleeps = Sleeps()
    error, _ = go(run, srv.base_url, lambda b: attempt(b.caption(CAPTION, within(5))),
                  sleep=sleeps, max_retries=3, backoff_base_s=0.1, backoff_max_s=0.25)
    assert_error(error, ErrorCode.BACKEND_UNAVAILABLE, "after 4 attempts")
    assert len(sleeps.waits) == 3
    for wait, cap in zip(sleeps.waits, [0.1, 0.2, 0.25], strict=True):
        assert 0.0 <= wait <= cap


def test_read_timeout_is_not_retried(srv, run):
    srv.script(Fault.delay(3.0))

    async def job(b: OpenAIBackend) -> tuple[Any, float, str]:
        start = time.monotonic()
        error = await attempt(b.caption(CAPTION, start + 10.0))
        elapsed = time.monotonic() - start
        return error, elapsed, await b.caption(CAPTION, within(5))

    (error, elapsed, after), backend = go(run, srv.base_url, job, read_timeout_s=0.3)
    assert_error(error, ErrorCode.TIMEOUT)
    assert 0.25 < elapsed < 0.8
    assert after == srv.caption
    assert len(srv.requests) == 2 and backend.counters()["retries"] == 0


def test_deadline_bounds_the_read(srv, run):
    srv.script(Fault.delay(3.0))

    async def job(b: OpenAIBackend) -> tuple[Any, float]:
        start = time.monotonic()
        error = await attempt(b.prior(PRIOR, start + 0.3))
        return error, time.monotonic() - start

    (error, elapsed), _ = go(run, srv.base_url, job, read_timeout_s=60.0)
    assert_error(error, ErrorCode.TIMEOUT)
    assert elapsed < 0.3 + 0.25


def test_past_deadline_sends_nothing(srv, run):
    error, _ = go(run, srv.base_url, lambda b: attempt(b.caption(CAPTION, within(-1))))
    assert_error(error, ErrorCode.TIMEOUT)
    assert srv.requests == []


def test_retry_after_beyond_the_deadline_gives_up_at_once(srv, run):
    srv.script(Fault.status(429, retry_after="30"))
    sleeps = Sleeps()

    async def job(b: OpenAIBackend) -> tuple[Any, float, str]:
        start = time.monotonic()
        error = await attempt(b.caption(CAPTION, start + 2.0))
        elapsed = time.monotonic() - start
        return error, elapsed, await b.caption(CAPTION, within(5))

    (error, elapsed, after), _ = go(run, srv.base_url, job, sleep=sleeps)
    assert_error(error, ErrorCode.BACKEND_UNAVAILABLE, "429", "past the deadline")
    assert sleeps.waits == [] and elapsed < 1.0
    assert after == srv.caption


def test_invalid_json_body_is_invalid_answer_without_repair(srv, run):
    srv.script(Fault.invalid_json())

    async def job(b: OpenAIBackend) -> tuple[Any, Any]:
        return await attempt(b.prior(PRIOR, within(5))), await b.prior(PRIOR, within(5))

    (error, after), backend = go(run, srv.base_url, job)
    assert_error(error, ErrorCode.INVALID_ANSWER, "not a chat completion")
    assert [s.id for s in after] == PRIOR_IDS
    assert len(srv.requests) == 2 and backend.counters()["repairs"] == 0


BAD_PRIORS = [
    ({"scores": [{"id": "k1", "score": 0.5, "reason": ""}]}, "missing candidate ids: 'b1'"),
    ({"scores": [{"id": "k1", "score": 1.7, "reason": ""},
                 {"id": "b1", "score": 0.1, "reason": ""}]}, "score of 'k1' = 1.7 is not in"),
    ({"scores": [{"id": "k1", "score": "high", "reason": ""},
                 {"id": "b1", "score": 0.1, "reason": ""}]}, "score of 'k1' must be a number"),
    ({"scores": [{"id": "k1", "score": 0.5}, {"id": "b1", "score": 0.1},
                 {"id": "x9", "score": 0.3}]}, "'x9' is not a candidate id"),
    ({"scores": [{"id": "k1", "score": 0.5}, {"id": "k1", "score": 0.6},
                 {"id": "b1", "score": 0.1}]}, "'k1' appears more than once"),
    ({"scores": {"k1": 0.5}}, 'expected an object {"scores"'),
    ("The kitchen, surely.", "not JSON"),
]


@pytest.mark.parametrize(("bad", "problem"), BAD_PRIORS)
def test_invalid_prior_gets_one_repair(srv, run, bad, problem):
    content = bad if isinstance(bad, str) else json.dumps(bad)
    srv.script(Fault.content(content))
    scores, backend = go(run, srv.base_url, lambda b: b.prior(PRIOR, within(5)))
    assert [s.id for s in scores] == PRIOR_IDS
    first, repair = srv.requests
    sent = repair.body["messages"]
    assert sent[:2] == first.body["messages"]
    assert sent[2] == {"role": "assistant", "content": content}
    assert sent[3]["role"] == "user" and problem in sent[3]["content"]
    assert repair.body["response_format"] == first.body["response_format"]
    assert backend.counters()["repairs"] == 1


def test_invalid_prior_after_repair_is_invalid_answer(srv, run):
    bad = json.dumps({"scores": [{"id": "k1", "score": 1.7}, {"id": "b1", "score": 0.1}]})
    srv.script(Fault.content(bad), Fault.content(bad))

    async def job(b: OpenAIBackend) -> tuple[Any, Any]:
        return await attempt(b.prior(PRIOR, within(5))), await b.prior(PRIOR, within(5))

    (error, after), backend = go(run, srv.base_url, job)
    assert_error(error, ErrorCode.INVALID_ANSWER, "after a repair turn", "1.7 is not in [0, 1]")
    assert len(srv.requests) == 3 and [s.id for s in after] == PRIOR_IDS
    assert backend.state() == "closed"


@pytest.mark.parametrize(("bad", "problem"), [
    ({"match": "yes", "confidence": 0.9, "reason": ""}, "match must be true or false"),
    ({"match": True, "confidence": -0.1, "reason": ""}, "confidence = -0.1 is not in"),
    ({"match": True, "confidence": 0.9, "reason": 3}, "reason must be a string"),
])
def test_invalid_verdict_gets_one_repair(srv, run, bad, problem):
    srv.script(Fault.content(json.dumps(bad)))
    verdict, _ = go(run, srv.base_url, lambda b: b.verify(VERIFY, within(5)))
    assert verdict.match is True
    assert problem in srv.requests[1].body["messages"][-1]["content"]


def test_400_is_bad_request_not_retried(srv, run):
    srv.script(Fault.status(400, body={"error": {"message": "image too large"}}))
    sleeps = Sleeps()

    async def job(b: OpenAIBackend) -> tuple[Any, str]:
        return await attempt(b.caption(CAPTION, within(5))), await b.caption(CAPTION, within(5))

    (error, after), backend = go(run, srv.base_url, job, sleep=sleeps)
    assert_error(error, ErrorCode.BAD_REQUEST, "400", "image too large")
    assert sleeps.waits == [] and len(srv.requests) == 2 and after == srv.caption
    assert backend.state() == "closed"


def test_connection_refused_is_retried_then_unavailable(run):
    sleeps = Sleeps()
    url = f"http://127.0.0.1:{closed_port()}/v1"

    async def job(b: OpenAIBackend) -> tuple[Any, dict]:
        return await attempt(b.caption(CAPTION, within(5))), b.counters()

    (error, counters), _ = go(run, url, job, sleep=sleeps, max_retries=2)
    assert_error(error, ErrorCode.BACKEND_UNAVAILABLE, "connection failed", "after 3 attempts")
    assert counters["http_requests"] == 3 and counters["retries"] == 2
    assert len(sleeps.waits) == 2


# --- circuit breaker ------------------------------------------------------------------


def test_breaker_opens_fails_fast_and_half_opens(srv, run):
    clock = Clock()
    srv.script(Fault.status(503), Fault.status(503))

    async def job(b: OpenAIBackend) -> list[Any]:
        seen = []
        for _ in range(2):
            seen += [await attempt(b.caption(CAPTION, within(5))), b.state()]
        seen += [await attempt(b.caption(CAPTION, within(5))), len(srv.requests)]
        clock.now += 10.0
        seen.append(b.state())
        srv.script(Fault.status(503))                       # the trial fails: reopen
        seen += [await attempt(b.caption(CAPTION, within(5))), b.state()]
        clock.now += 10.0
        seen += [b.state(), await b.caption(CAPTION, within(5)), b.state(), b.counters()]
        return seen

    seen, _ = go(run, srv.base_url, job, clock=clock, max_retries=0, breaker_failures=2,
                 breaker_reset_s=10.0)
    (e1, s1, e2, s2, fast, n_requests, s3, trial, s4, s5, text, s6, counters) = seen
    assert_error(e1, ErrorCode.BACKEND_UNAVAILABLE, "503")
    assert_error(e2, ErrorCode.BACKEND_UNAVAILABLE, "503")
    assert (s1, s2) == ("closed", "open")
    assert_error(fast, ErrorCode.BACKEND_UNAVAILABLE, "circuit open, retry in 10.0 s")
    assert n_requests == 2                                  # failing fast sent nothing
    assert s3 == "half_open"
    assert_error(trial, ErrorCode.BACKEND_UNAVAILABLE, "503")
    assert (s4, s5, text, s6) == ("open", "half_open", srv.caption, "closed")
    assert counters["breaker_opened"] == 2


def test_half_open_lets_one_trial_through(srv, run):
    clock = Clock()
    srv.script(Fault.status(503), Fault.delay(0.3))

    async def job(b: OpenAIBackend) -> list[Any]:
        await attempt(b.caption(CAPTION, within(5)))
        clock.now += 5.0
        trial = asyncio.create_task(b.caption(CAPTION, within(5)))
        await asyncio.sleep(0.1)
        other = await attempt(b.caption(CAPTION, within(5)))
        return [other, await trial, b.state()]

    (other, text, state), _ = go(run, srv.base_url, job, clock=clock, max_retries=0,
                                 breaker_failures=1, breaker_reset_s=5.0)
    assert_error(other, ErrorCode.BACKEND_UNAVAILABLE, "trial call is in flight")
    assert (text, state) == (srv.caption, "closed")


def test_timeouts_and_invalid_answers_count_for_the_breaker_a_client_error_does_not(srv,
                                                                                   run):
    """issue 26: a server answering garbage cost a request (and its repair) per step."""
    srv.script(Fault.status(404), Fault.delay(2.0))

    async def job(b: OpenAIBackend) -> list[str]:
        states = []
        for _ in range(2):
            await attempt(b.caption(CAPTION, within(5)))
            states.append(b.state())
        return states

    states, _ = go(run, srv.base_url, job, breaker_failures=1, read_timeout_s=0.2)
    assert states == ["closed", "open"]
    srv.script(*[Fault.invalid_json()] * 4)

    async def garbage(b: OpenAIBackend) -> list[str]:
        states = []
        for _ in range(3):
            await attempt(b.prior(PRIOR, within(5)))
            states.append(b.state())
        return states

    states, _ = go(run, srv.base_url, garbage, breaker_failures=2)
    assert states == ["closed", "open", "open"]


# --- concurrency ----------------------------------------------------------------------


def test_concurrency_limit_is_honoured(srv, run):
    srv.latency_s = 0.2

    async def job(b: OpenAIBackend) -> tuple[list[str], float]:
        start = time.monotonic()
        texts = await asyncio.gather(*[b.caption(CAPTION, within(5)) for _ in range(6)])
        return texts, time.monotonic() - start

    (texts, elapsed), _ = go(run, srv.base_url, job, max_concurrency=2)
    assert texts == [srv.caption] * 6
    assert srv.max_in_flight == 2
    assert elapsed >= 0.55


def test_waiting_for_a_slot_counts_against_the_deadline(srv, run):
    srv.script(Fault.delay(0.6))

    async def job(b: OpenAIBackend) -> tuple[Any, float, int, str]:
        first = asyncio.create_task(b.caption(CAPTION, within(5)))
        await asyncio.sleep(0.05)
        start = time.monotonic()
        error = await attempt(b.caption(CAPTION, start + 0.2))
        elapsed = time.monotonic() - start
        return error, elapsed, len(srv.requests), await first

    (error, elapsed, n_requests, text), _ = go(run, srv.base_url, job, max_concurrency=1)
    assert_error(error, ErrorCode.TIMEOUT)
    assert elapsed < 0.45 and n_requests == 1 and text == srv.caption


# --- settings and pure helpers --------------------------------------------------------


@pytest.mark.parametrize(("change", "field"), [
    ({"base_url": "localhost:11434/v1"}, "base_url"),
    ({"model": " "}, "model"),
    ({"connect_timeout_s": 0}, "connect_timeout_s"),
    ({"read_timeout_s": -1}, "read_timeout_s"),
    ({"max_retries": -1}, "max_retries"),
    ({"backoff_base_s": -0.1}, "backoff_base_s"),
    ({"backoff_base_s": 2.0, "backoff_max_s": 1.0}, "backoff_max_s"),
    ({"max_concurrency": 0}, "max_concurrency"),
    ({"breaker_failures": 0}, "breaker_failures"),
    ({"breaker_reset_s": 0}, "breaker_reset_s"),
    ({"temperature": 2.5}, "temperature"),
    ({"max_tokens": 0}, "max_tokens"),
])
def test_settings_validation_names_the_field(change, field):
    with pytest.raises(ValueError, match=f"openai.{field}"):
        OpenAISettings(**change)


def test_settings_refuse_unknown_keys():
    with pytest.raises(msgspec.ValidationError, match="bogus"):
        msgspec.convert({"bogus": 1}, OpenAISettings)


def test_fingerprint_follows_what_changes_answers():
    base = OpenAIBackend(OpenAISettings())
    assert base.fingerprint() != OpenAIBackend(OpenAISettings(embed_model="e")).fingerprint()
    assert base.fingerprint() != OpenAIBackend(OpenAISettings(temperature=0.5)).fingerprint()


def test_strip_thinking():
    assert strip_thinking("<think>x</think> A hall. ") == "A hall."
    assert strip_thinking("reasoning without the opening tag</think>A hall.") == "A hall."
    assert strip_thinking("<think>cut off while thinking") == ""
    assert strip_thinking("  plain  ") == "plain"


def test_parse_json_answer_and_checks():
    assert parse_json_answer('```json\n{"a": 1}\n```') == {"a": 1}
    assert parse_json_answer('Sure:\n```\n[1]\n```') == [1]
    with pytest.raises(AnswerError, match="empty"):
        parse_json_answer("<think>...</think>")
    with pytest.raises(AnswerError, match="not in"):
        check_prior(parse_json_answer('{"scores": [{"id": "a", "score": NaN}]}'), ["a"])
    with pytest.raises(AnswerError, match="must be a number"):
        check_prior({"scores": [{"id": "a", "score": True}]}, ["a"])
    with pytest.raises(AnswerError, match="must be a number"):
        check_verdict({"match": True, "confidence": None})
    assert check_verdict({"match": False, "confidence": 0, "extra": 1}).reason == ""


def test_prompt_candidates_are_one_json_line():
    text = prior_messages(PriorRequest(target="mug", candidates=[
        PriorCandidate(id="a", description='the "blue"\nroom')]))[1]["content"]
    [line] = [ln for ln in text.splitlines() if ln.startswith("[")]
    assert json.loads(line) == [{"id": "a", "description": 'the "blue"\nroom'}]
    assert describe_objects([ObjectBrief(label="cup"), ObjectBrief(label="cup"),
                             ObjectBrief(label="mug", color_name="red")]) == "cup x2, red mug"


def test_retry_after_and_server_message_parsing():
    now = datetime(2026, 1, 1, 12, 0, 0, tzinfo=UTC)
    assert parse_retry_after("2") == 2.0 and parse_retry_after("-3") == 0.0
    assert parse_retry_after("Thu, 01 Jan 2026 12:00:05 GMT", now) == 5.0
    assert parse_retry_after("soon") is None and parse_retry_after(None) is None
    assert server_message(b'{"error": {"message": "bad  image"}}') == "bad image"
    assert server_message(b'{"error": "model is loading"}') == "model is loading"
    assert server_message(b'{"detail": [{"msg": "x"}]}') == '[{"msg": "x"}]'
    assert server_message(b"<html>oops</html>") == "<html>oops</html>"
    assert len(server_message(b"x" * 1000)) < 400
