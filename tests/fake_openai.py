"""A fake OpenAI-compatible server for tests and benchmarks: real HTTP on 127.0.0.1.

``with FakeOpenAI() as srv:`` serves ``POST /v1/chat/completions`` and ``POST /v1/embeddings``
on a free port of 127.0.0.1 only (``srv.base_url`` is ``http://127.0.0.1:PORT/v1``), from a
daemon thread, one handler thread per connection. It records every request in
``srv.requests`` (:class:`RecordedRequest`) and tracks ``srv.max_in_flight``, the most
requests it was answering at once.

Behaviour is scripted: ``srv.script(*faults)`` queues :class:`Fault` s, consumed one per
request in arrival order; with the script empty, ``otherwise`` (a :class:`Fault` given to the
constructor: every other request, e.g. a server that refuses all) or a default handler that
answers sensibly:

- chat whose ``response_format`` schema (or, without one, whose prompt) asks for prior
  scores: one score per candidate, the candidates read from the first line that is a JSON
  array of ``{"id", ...}`` in the last user message holding one; 0.9 when a word of the
  ``Target object:`` line occurs in the description, else 0.1;
- chat asking for a verdict: ``match`` when the last word of the ``Target instance:`` line
  occurs in the ``Found object:`` line, confidence 0.8; with a ``Parsed target:`` line
  (TextInstanceNav), when its category occurs in the ``Found object:`` or the
  ``Observed candidate:`` line;
- chat asking for a frame score: 0.8 when the last word of the ``Target:`` line occurs in
  the line naming what the detector found, else 0.2;
- chat asking for an instance goal (``parse_goal``): a plausible goal read from the
  ``Instance text:`` line by :func:`fake_goal` (the ``Known category`` line, when there is
  one, as its category);
- any other chat: ``srv.caption`` (a fixed text);
- embeddings: deterministic vectors of dimension :data:`EMBED_DIM` from a hash of each text.

``srv.latency_s`` adds a constant delay to every answer (for latency benchmarks). Delays
wait on an event that :meth:`FakeOpenAI.close` sets, so shutting down never waits for them.
"""

from __future__ import annotations

import hashlib
import json
import socket
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

EMBED_DIM = 8
DEFAULT_CAPTION = "A kitchen with a wooden table, two chairs and a fridge."
MAX_BODY_BYTES = 32 * 1024 * 1024
IDLE_CONNECTION_S = 5.0       # a keep-alive connection idle this long is closed


@dataclass(frozen=True)
class Fault:
    """One scripted behaviour; build it with the class methods."""

    kind: str                              # status | delay | invalid_json | content | drop
    code: int = 200
    headers: tuple[tuple[str, str], ...] = ()
    body: Any = None                       # for status: JSON-able value or raw text
    seconds: float = 0.0
    text: str = ""

    @classmethod
    def status(cls, code: int, *, retry_after: str | None = None, body: Any = None) -> Fault:
        """Answer ``code`` with ``body`` (default: an OpenAI-style error object) and an
        optional ``Retry-After`` header; ``status(200, body=...)`` sends any JSON reply."""
        headers = (("Retry-After", retry_after),) if retry_after is not None else ()
        if body is None:
            body = {"error": {"message": HTTPStatus(code).phrase, "type": "fake", "code": code}}
        return cls("status", code=code, headers=headers, body=body)

    @classmethod
    def delay(cls, seconds: float) -> Fault:
        """Wait ``seconds`` (on top of ``latency_s``), then answer as by default."""
        return cls("delay", seconds=seconds)

    @classmethod
    def invalid_json(cls) -> Fault:
        """A 200 reply whose body is not JSON."""
        return cls("invalid_json")

    @classmethod
    def content(cls, text: str) -> Fault:
        """A valid chat completion whose assistant message content is ``text``."""
        return cls("content", text=text)

    @classmethod
    def drop(cls) -> Fault:
        """Close the connection without answering."""
        return cls("drop")


@dataclass(frozen=True)
class RecordedRequest:
    method: str
    path: str                   # e.g. "/v1/chat/completions"
    headers: dict[str, str]     # names lower-cased
    body: Any                   # parsed JSON; None when the body was not JSON
    fault: Fault | None         # the scripted behaviour it got; None: the default answer

    def user_text(self) -> str:
        """The text of the last user message (text parts joined)."""
        users = [m for m in self.body.get("messages", []) if m.get("role") == "user"]
        return message_text(users[-1]) if users else ""


def message_text(message: dict[str, Any]) -> str:
    content = message.get("content") or ""
    if isinstance(content, str):
        return content
    return "\n".join(p.get("text", "") for p in content if p.get("type") == "text")


def chat_completion(content: str, model: str = "fake", finish_reason: str = "stop") -> dict:
    """A chat-completion reply with one choice."""
    return {"id": "chatcmpl-fake", "object": "chat.completion", "created": int(time.time()),
            "model": model,
            "choices": [{"index": 0, "finish_reason": finish_reason,
                         "message": {"role": "assistant", "content": content}}],
            "usage": {"prompt_tokens": 0, "completion_tokens": 0, "total_tokens": 0}}


def hash_vector(text: str) -> list[float]:
    """The fake's embedding of ``text``: bytes of its SHA-256 mapped to [-1, 1]."""
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    return [b / 127.5 - 1.0 for b in digest[:EMBED_DIM]]


def _line_value(text: str, prefix: str) -> str:
    for line in text.splitlines():
        if line.startswith(prefix):
            return line[len(prefix):].strip()
    return ""


def _candidates(messages: list[dict[str, Any]]) -> list[dict[str, Any]]:
    for message in reversed(messages):
        if message.get("role") != "user":
            continue
        for line in message_text(message).splitlines():
            if line.startswith("["):
                try:
                    value = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(value, list) and all(isinstance(c, dict) and "id" in c
                                                   for c in value):
                    return value
    return []


FAKE_COLOURS = frozenset("red orange yellow green blue purple pink brown beige white gray grey "
                         "black".split())
FAKE_SIZES = {"small": "small", "little": "small", "large": "large", "big": "large",
              "tall": "tall"}
FAKE_RELATIONS = (("next to", "near"), ("beside", "near"), ("near", "near"),
                  ("on top of", "on"), ("under", "under"), ("on", "on"))
_ARTICLES = frozenset({"the", "a", "an"})


def fake_goal(text: str, category: str = "") -> dict[str, Any]:
    """The fake's parse of an instance text: the words before the first relation phrase
    (:data:`FAKE_RELATIONS`) hold the category (their last word, unless ``category``) with
    a colour and a size word; the first word after the phrase (articles skipped) is the
    related object; the words after the last " in the " are the room."""
    lowered = " ".join(text.lower().replace(",", " ").replace(".", " ").split())
    room = ""
    if " in the " in f" {lowered} ":
        lowered, _, room = f" {lowered} ".rpartition(" in the ")
        lowered, room = lowered.strip(), room.strip()
    head, relations = lowered, []
    padded = f" {lowered} "
    found = [(padded.find(f" {phrase} "), phrase, kind) for phrase, kind in FAKE_RELATIONS
             if f" {phrase} " in padded]
    if found:
        at, phrase, kind = min(found)
        head = padded[:at].strip()
        rest = [w for w in padded[at + len(phrase) + 2:].split() if w not in _ARTICLES]
        if rest:
            relations.append({"kind": kind, "category": rest[0]})
    words = [w for w in head.split() if w not in _ARTICLES]
    attributes = {"color": next((w for w in words if w in FAKE_COLOURS), ""),
                  "size": next((FAKE_SIZES[w] for w in words if w in FAKE_SIZES), ""),
                  "material": "", "shape": ""}
    name = category or (words[-1] if words else "object")
    return {"category": name, "attributes": attributes, "relations": relations, "room": room}


def _asked_for(body: dict[str, Any]) -> str:
    """``prior``, ``verify``, ``frame``, ``goal`` or ``text``: from the response_format
    schema, else the prompt."""
    schema = ((body.get("response_format") or {}).get("json_schema") or {}).get("schema") or {}
    keys = set(schema.get("properties") or {})
    if not keys:
        users = [m for m in body.get("messages", []) if m.get("role") == "user"]
        text = "\n".join(message_text(m) for m in users)
        keys = {k for k in ("scores", "match", "score") if f'{{"{k}":' in text}
        if '"relations":' in text:
            keys.add("relations")
    if "relations" in keys:
        return "goal"
    if "scores" in keys:
        return "prior"
    if "match" in keys:
        return "verify"
    return "frame" if "score" in keys else "text"


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    fake: FakeOpenAI

    def __init__(self, fake: FakeOpenAI) -> None:
        self.fake = fake
        self.open_sockets: set[socket.socket] = set()
        self.sockets_lock = threading.Lock()
        super().__init__(("127.0.0.1", 0), _Handler)

    def process_request(self, request, client_address) -> None:
        with self.sockets_lock:
            self.open_sockets.add(request)
        super().process_request(request, client_address)

    def shutdown_request(self, request) -> None:
        with self.sockets_lock:
            self.open_sockets.discard(request)
        super().shutdown_request(request)

    def handle_error(self, request, client_address) -> None:
        if not isinstance(sys.exc_info()[1], ConnectionError | TimeoutError):
            super().handle_error(request, client_address)   # a bug in the fake: show it

    def drop_connections(self) -> None:
        with self.sockets_lock:
            sockets = list(self.open_sockets)
        for sock in sockets:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    # Headers and body go out in separate writes: with Nagle's algorithm on, the body then
    # waits for the client's delayed ACK (about 40 ms a reply on Linux).
    disable_nagle_algorithm = True
    timeout = IDLE_CONNECTION_S
    server: _Server

    def log_message(self, fmt: str, *args: Any) -> None:
        pass                           # quiet: tests read ``requests`` instead

    def do_POST(self) -> None:
        self.server.fake._handle(self)

    do_GET = do_POST


class FakeOpenAI:
    """The fake server; see the module doc. Use as a context manager."""

    def __init__(self, *, latency_s: float = 0.0, caption: str = DEFAULT_CAPTION,
                 otherwise: Fault | None = None) -> None:
        self.latency_s = latency_s
        self.caption = caption
        self.otherwise = otherwise
        self.requests: list[RecordedRequest] = []
        self.in_flight = 0
        self.max_in_flight = 0
        self._script: deque[Fault] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None

    # --- lifecycle ------------------------------------------------------------------
    def __enter__(self) -> FakeOpenAI:
        self._server = _Server(self)
        self._thread = threading.Thread(target=self._server.serve_forever,
                                        kwargs={"poll_interval": 0.05},
                                        name="fake-openai", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._server is None:
            return
        self._stop.set()
        self._server.shutdown()
        self._server.drop_connections()
        self._server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._server = None

    @property
    def port(self) -> int:
        assert self._server is not None, "the fake server is not running"
        return self._server.server_address[1]

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    # --- script ---------------------------------------------------------------------
    def script(self, *faults: Fault) -> None:
        """Queue behaviours for the next requests, one per request."""
        with self._lock:
            self._script.extend(faults)

    @property
    def pending(self) -> int:
        """Scripted behaviours not yet consumed."""
        with self._lock:
            return len(self._script)

    def chat_requests(self) -> list[RecordedRequest]:
        return [r for r in self.requests if r.path.endswith("/chat/completions")]

    # --- serving --------------------------------------------------------------------
    def _handle(self, handler: _Handler) -> None:
        length = int(handler.headers.get("Content-Length") or 0)
        if length > MAX_BODY_BYTES:            # not read to the end: the connection is unusable
            handler.close_connection = True
        raw = handler.rfile.read(min(length, MAX_BODY_BYTES)) if length else b""
        try:
            body = json.loads(raw) if raw else None
        except (json.JSONDecodeError, UnicodeDecodeError):
            body = None
        with self._lock:
            fault = self._script.popleft() if self._script else self.otherwise
            self.requests.append(RecordedRequest(
                method=handler.command, path=handler.path,
                headers={k.lower(): v for k, v in handler.headers.items()},
                body=body, fault=fault))
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
        try:
            delay = self.latency_s + (fault.seconds if fault and fault.kind == "delay" else 0.0)
            if delay > 0:
                self._stop.wait(delay)
            answer = None if fault and fault.kind == "drop" else self._answer(handler, body,
                                                                              fault)
        finally:
            with self._lock:
                self.in_flight -= 1        # before replying: the count never lags the client
        if answer is None:
            handler.close_connection = True
            return
        code, payload, headers = answer
        try:
            handler.send_response(code)
            for name, value in headers:
                handler.send_header(name, value)
            handler.send_header("Content-Length", str(len(payload)))
            handler.end_headers()
            handler.wfile.write(payload)
        except ConnectionError:            # the client gave up (a read timeout): fine
            handler.close_connection = True

    def _answer(self, handler: _Handler, body: Any,
                fault: Fault | None) -> tuple[int, bytes, list[tuple[str, str]]]:
        json_type = [("Content-Type", "application/json")]
        if fault and fault.kind == "status":
            if isinstance(fault.body, str):
                payload = fault.body.encode()
                kind = [("Content-Type", "text/plain; charset=utf-8")]
            else:
                payload, kind = json.dumps(fault.body).encode(), json_type
            return fault.code, payload, kind + list(fault.headers)
        if fault and fault.kind == "invalid_json":
            return 200, b"<html>this is not json {", json_type
        if fault and fault.kind == "content":
            model = body.get("model", "fake") if isinstance(body, dict) else "fake"
            return 200, json.dumps(chat_completion(fault.text, model)).encode(), json_type
        if handler.command != "POST" or handler.path not in ("/v1/chat/completions",
                                                             "/v1/embeddings"):
            error = {"error": {"message": f"unknown route {handler.command} {handler.path}"}}
            return 404, json.dumps(error).encode(), json_type
        if not isinstance(body, dict):
            error = {"error": {"message": "body is not a JSON object"}}
            return 400, json.dumps(error).encode(), json_type
        if handler.path == "/v1/embeddings":
            reply = self._embeddings(body)
        else:
            reply = chat_completion(self._chat_content(body), body.get("model", "fake"))
        return 200, json.dumps(reply).encode(), json_type

    def _chat_content(self, body: dict[str, Any]) -> str:
        messages = body.get("messages", [])
        users = [m for m in messages if m.get("role") == "user"]
        text = "\n".join(message_text(m) for m in users)
        asked = _asked_for(body)
        if asked == "prior":
            words = [w for w in _line_value(text, "Target object:").lower().split()
                     if len(w) > 2]
            scores = [{"id": c["id"],
                       "score": 0.9 if any(w in str(c.get("description", "")).lower()
                                           for w in words) else 0.1,
                       "reason": "fake commonsense"} for c in _candidates(messages)]
            return json.dumps({"scores": scores})
        if asked == "verify":
            target = _line_value(text, "Target instance:").lower().split()
            found = _line_value(text, "Found object:").lower()
            match = bool(target) and target[-1] in found
            parsed = _line_value(text, "Parsed target: category").split(";")[0].strip()
            if parsed:
                seen = f"{found} {_line_value(text, 'Observed candidate:').lower()}"
                match = parsed.lower() in seen or parsed.lower().replace("_", " ") in seen
            return json.dumps({"match": match, "confidence": 0.8, "reason": "fake check"})
        if asked == "frame":
            target = _line_value(text, "Target:").lower().split()
            found = next((line.lower() for line in text.splitlines()
                          if "detector found" in line), "")
            seen = bool(target) and target[-1] in found
            return json.dumps({"score": 0.8 if seen else 0.2, "reason": "fake frame score"})
        if asked == "goal":
            return json.dumps(fake_goal(_line_value(text, "Instance text:"),
                                        _line_value(text, "Known category (keep it):")))
        return self.caption

    def _embeddings(self, body: dict[str, Any]) -> dict[str, Any]:
        texts = body.get("input", [])
        texts = [texts] if isinstance(texts, str) else list(texts)
        data = [{"object": "embedding", "index": i, "embedding": hash_vector(str(t))}
                for i, t in enumerate(texts)]
        return {"object": "list", "data": data, "model": body.get("model", "fake"),
                "usage": {"prompt_tokens": 0, "total_tokens": 0}}
