"""The one Zenoh↔asyncio bridge.

zenoh-python has no asyncio API on purpose: its callbacks run on Zenoh's threads and must
neither block nor call Zenoh. So every callback here only copies the payload bytes and
hands them to the event loop with ``loop.call_soon_threadsafe``; decoding, validation,
handlers and replies run on the loop, and Zenoh calls that may block (sending a query or a
reply, ``put`` of large frames, ``close``) run in worker threads via ``asyncio.to_thread``.
Query replies come back through a callback, so no thread waits for an answer.

Nothing is dropped silently: receive queues are bounded with a declared overflow policy
and every drop, oversized payload or malformed message is counted in ``Node.counters``
and logged.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import time
from collections.abc import Awaitable, Callable
from typing import Any, Generic, TypeVar

import zenoh

from hsgnav.contracts.codec import ContractError, decode, encode
from hsgnav.contracts.messages import ErrorCode, ErrorReply, Message
from hsgnav.contracts.registry import Channel, Kind, Overflow, alive_key
from hsgnav.runtime.config import ZenohSettings

log = logging.getLogger(__name__)

M = TypeVar("M", bound=Message)
Handler = Callable[[Any], Awaitable[Message]]


class RpcError(Exception):
    """A typed error reply (or the absence of any reply) for a request."""

    def __init__(self, code: ErrorCode, message: str, field: str | None = None,
                 key: str = "") -> None:
        self.code = ErrorCode(code)
        self.message = message
        self.field = field
        self.key = key
        where = f" ({field})" if field else ""
        super().__init__(f"{self.code.value}{where}: {message} [{key}]")


class ServiceFault(Exception):
    """Raised by a handler to answer with a typed error instead of a reply."""

    def __init__(self, code: ErrorCode, message: str, field: str | None = None) -> None:
        self.code = code
        self.message = message
        self.field = field
        super().__init__(message)


class _HandOff:
    """A bounded deque fed from Zenoh threads, drained on the loop."""

    def __init__(self, node: Node, channel: Channel, what: str) -> None:
        self.node = node
        self.channel = channel
        self.what = what
        self.items: collections.deque = collections.deque()
        self.ready = asyncio.Event()

    def push(self, item: Any) -> None:  # runs on the loop
        self.node.count(f"{self.channel.name}.received")   # every input, before any check
        if len(self.items) >= self.channel.queue_size:
            self.node.count(f"{self.channel.name}.{self.what}_overflow")
            if self.channel.overflow is Overflow.DROP_OLDEST:
                self.items.popleft()
                log.warning("%s: receive queue full (%d), dropped the oldest item",
                            self.channel.name, self.channel.queue_size)
            else:
                log.warning("%s: receive queue full (%d), rejected the new item",
                            self.channel.name, self.channel.queue_size)
                if self.what == "query":
                    self.node.spawn(self.node.reply_error(
                        item[0], ErrorCode.OVERLOADED, "overloaded: request queue full",
                        self.channel))
                return
        self.items.append(item)
        self.ready.set()

    async def pop(self) -> Any:
        while not self.items:
            self.ready.clear()
            await self.ready.wait()
        return self.items.popleft()


class Subscription(Generic[M]):
    """Decoded messages of one pub channel, in arrival order."""

    def __init__(self, node: Node, channel: Channel) -> None:
        self.channel = channel
        self._node = node
        self._queue = _HandOff(node, channel, "sample")
        self._zenoh_sub: Any = None

    def __aiter__(self) -> Subscription[M]:
        return self

    async def __anext__(self) -> M:
        return await self.get()

    async def get(self, timeout_s: float | None = None) -> M:
        """The next valid message; malformed ones are counted, logged and skipped."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            payload = await asyncio.wait_for(self._queue.pop(), remaining)
            message = self._node.decode_or_count(payload, self.channel)
            if message is not None:
                return message  # type: ignore[return-value]

    def pending(self) -> int:
        return len(self._queue.items)

    def undeclare(self) -> None:
        if self._zenoh_sub is not None:
            self._zenoh_sub.undeclare()
            self._zenoh_sub = None


class Publisher(Generic[M]):
    def __init__(self, node: Node, channel: Channel, zenoh_pub: Any) -> None:
        self.channel = channel
        self._node = node
        self._pub = zenoh_pub

    async def put(self, message: M) -> None:
        payload = encode(message)
        if len(payload) > self.channel.max_payload_bytes:
            raise ValueError(f"{self.channel.name}: payload of {len(payload)} bytes exceeds "
                             f"the channel limit {self.channel.max_payload_bytes}")
        # With congestion control BLOCK a put may wait for the network: off the loop.
        await asyncio.to_thread(self._pub.put, payload)
        self._node.count(f"{self.channel.name}.published")


class Node:
    """One Zenoh session used from asyncio, scoped to one ``robot`` key chunk."""

    def __init__(self, session: zenoh.Session, robot: str,
                 loop: asyncio.AbstractEventLoop) -> None:
        self.session = session
        self.robot = robot
        self.loop = loop
        self.counters: collections.Counter[str] = collections.Counter()
        self._declared: list[Any] = []
        self._tasks: set[asyncio.Task] = set()
        self._closed = False

    # --- lifecycle -------------------------------------------------------------------
    @classmethod
    async def open(cls, settings: ZenohSettings, robot: str) -> Node:
        conf = zenoh.Config.from_json5(settings.to_json5())
        session = await asyncio.to_thread(zenoh.open, conf)
        return cls(session, robot, asyncio.get_running_loop())

    async def close(self, timeout_s: float = 3.0) -> None:
        if self._closed:
            return
        self._closed = True
        for task in list(self._tasks):
            task.cancel()
        if self._tasks:
            await asyncio.wait(self._tasks, timeout=timeout_s)
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001 - already gone with the session is fine
                pass
        try:
            await asyncio.wait_for(asyncio.to_thread(self.session.close), timeout_s)
        except TimeoutError:
            log.warning("zenoh session did not close within %.1f s", timeout_s)

    def spawn(self, coro: Awaitable[Any]) -> asyncio.Task:
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._task_done)
        return task

    def _task_done(self, task: asyncio.Task) -> None:
        self._tasks.discard(task)
        if not task.cancelled() and task.exception() is not None:
            log.error("background task failed", exc_info=task.exception())

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] += n

    def _hand_off(self, queue: _HandOff, item: Any) -> None:
        """Called on a Zenoh thread: schedule the push on the loop, never block."""
        try:
            self.loop.call_soon_threadsafe(queue.push, item)
        except RuntimeError:  # loop closed while shutting down
            pass

    # --- pub/sub ---------------------------------------------------------------------
    def publisher(self, channel: Channel) -> Publisher:
        self._check(channel, Kind.PUB)
        cc = zenoh.CongestionControl.BLOCK if channel.block else zenoh.CongestionControl.DROP
        pub = self.session.declare_publisher(channel.key(self.robot), congestion_control=cc)
        self._declared.append(pub)
        return Publisher(self, channel, pub)

    def subscribe(self, channel: Channel) -> Subscription:
        self._check(channel, Kind.PUB)
        sub: Subscription = Subscription(self, channel)

        def on_sample(sample: zenoh.Sample) -> None:
            self._hand_off(sub._queue, sample.payload.to_bytes())

        sub._zenoh_sub = self.session.declare_subscriber(channel.key(self.robot), on_sample)
        self._declared.append(sub._zenoh_sub)
        return sub

    def decode_or_count(self, payload: bytes, channel: Channel) -> Message | None:
        if len(payload) > channel.max_payload_bytes:
            self.count(f"{channel.name}.oversized")
            log.warning("%s: dropped an oversized payload of %d bytes (limit %d)",
                        channel.name, len(payload), channel.max_payload_bytes)
            return None
        try:
            return decode(payload, channel.message_type)
        except ContractError as exc:
            self.count(f"{channel.name}.malformed")
            log.warning("%s: dropped a malformed message: %s", channel.name, exc)
            return None

    # --- request/reply ---------------------------------------------------------------
    def serve(self, channel: Channel, handler: Handler, *, concurrency: int = 1) -> None:
        """Answer ``channel`` with ``handler(request)``: a reply or a typed error, always.

        ``concurrency`` handlers run at once (requests are taken in arrival order); beyond
        them requests wait in the channel's bounded queue, and a full queue answers
        ``overloaded``.
        """
        self._check(channel, Kind.RPC)
        if concurrency < 1:
            raise ValueError(f"concurrency: must be at least 1, got {concurrency}")
        queue = _HandOff(self, channel, "query")

        def on_query(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            self._hand_off(queue, (query, payload))

        queryable = self.session.declare_queryable(channel.key(self.robot), on_query)
        self._declared.append(queryable)
        for _ in range(concurrency):
            self.spawn(self._serve_loop(channel, queue, handler))

    async def _serve_loop(self, channel: Channel, queue: _HandOff, handler: Handler) -> None:
        while True:
            query, payload = await queue.pop()
            await self._answer(channel, handler, query, payload)

    async def _answer(self, channel: Channel, handler: Handler, query: Any,
                      payload: bytes) -> None:
        self.count(f"{channel.name}.requests")
        if len(payload) > channel.max_payload_bytes:
            await self.reply_error(query, ErrorCode.TOO_LARGE,
                                   f"payload of {len(payload)} bytes exceeds the limit "
                                   f"{channel.max_payload_bytes}", channel)
            return
        try:
            request = decode(payload, channel.message_type)
        except ContractError as exc:
            await self.reply_error(query, ErrorCode.BAD_REQUEST, str(exc), channel, exc.field)
            return
        try:
            reply = await handler(request)
        except ServiceFault as fault:
            await self.reply_error(query, fault.code, fault.message, channel, fault.field)
            return
        except Exception as exc:  # noqa: BLE001 - a bug must still end in a reply
            log.exception("%s: handler failed", channel.name)
            await self.reply_error(query, ErrorCode.INTERNAL, f"{type(exc).__name__}: {exc}",
                                   channel)
            return
        data = encode(reply)
        await asyncio.to_thread(_reply_ok, query, data)
        self.count(f"{channel.name}.replies")

    async def reply_error(self, query: Any, code: ErrorCode, message: str, channel: Channel,
                          field: str | None = None) -> None:
        self.count(f"{channel.name}.errors.{code.value}")
        if code is not ErrorCode.INTERNAL:
            log.info("%s: answering %s: %s", channel.name, code.value, message)
        error = ErrorReply(code=code, message=message, field=field,
                           key=channel.key(self.robot))
        await asyncio.to_thread(_reply_err, query, encode(error))

    async def request(self, channel: Channel, message: Message, timeout_s: float = 10.0,
                      *, robot: str | None = None) -> Any:
        """Send ``message`` and return the decoded reply, or raise :class:`RpcError`."""
        self._check(channel, Kind.RPC)
        key = channel.key(robot or self.robot)
        ok, data, elapsed_s = await self._get(key, encode(message), timeout_s)
        if data is None:
            if elapsed_s < timeout_s * 0.9:
                raise RpcError(ErrorCode.UNAVAILABLE, "no queryable answered", key=key)
            raise RpcError(ErrorCode.TIMEOUT, f"no reply within {timeout_s:.1f} s", key=key)
        if not ok:
            try:
                err = decode(data, ErrorReply)
            except ContractError:
                if elapsed_s >= timeout_s * 0.9:  # Zenoh's own "Timeout" error reply
                    raise RpcError(ErrorCode.TIMEOUT, f"no reply within {timeout_s:.1f} s",
                                   key=key) from None
                raise RpcError(ErrorCode.INTERNAL, f"undecodable error reply ({len(data)} B)",
                               key=key) from None
            raise RpcError(err.code, err.message, err.field, key)
        assert channel.reply_type is not None
        try:
            return decode(data, channel.reply_type)
        except ContractError as exc:
            raise RpcError(ErrorCode.INTERNAL, f"invalid reply: {exc}", exc.field, key) from None

    async def _get(self, key: str, payload: bytes, timeout_s: float
                   ) -> tuple[bool, bytes | None, float]:
        """One query; the first reply (ok or error) or ``None`` when the query ended.

        Replies arrive in a Zenoh callback and are handed to the loop, so no thread waits
        for an answer: any number of requests can be outstanding at once (a thread per
        waiting request would exhaust the default executor and stall replies).
        """
        loop = self.loop
        future: asyncio.Future = loop.create_future()
        start = time.monotonic()

        def settle(result: tuple[bool, bytes | None]) -> None:  # on the loop
            if not future.done():
                future.set_result((*result, time.monotonic() - start))

        def on_reply(reply: zenoh.Reply) -> None:  # a Zenoh thread
            if reply.ok is not None:
                result = (True, reply.ok.payload.to_bytes())
            else:
                result = (False, reply.err.payload.to_bytes())
            loop.call_soon_threadsafe(settle, result)

        def on_done() -> None:  # the query is finished (answered or timed out)
            loop.call_soon_threadsafe(settle, (False, None))

        await asyncio.to_thread(self.session.get, key, zenoh.handlers.Callback(on_reply, on_done),
                                payload=payload, timeout=timeout_s)
        return await future

    async def request_raw(self, key: str, payload: bytes, timeout_s: float = 5.0
                          ) -> tuple[bool, bytes | None]:
        """Send raw bytes to any key (for robustness tests and tools)."""
        ok, data, _ = await self._get(key, payload, timeout_s)
        return ok, data

    async def put_raw(self, key: str, payload: bytes) -> None:
        await asyncio.to_thread(self.session.put, key, payload,
                                congestion_control=zenoh.CongestionControl.BLOCK)

    # --- liveliness ------------------------------------------------------------------
    def declare_alive(self, service: str) -> None:
        token = self.session.liveliness().declare_token(alive_key(self.robot, service))
        self._declared.append(token)

    async def alive_services(self, timeout_s: float = 1.0) -> list[str]:
        """Names of the services whose liveliness token is present for this robot."""
        key = alive_key(self.robot, "*")

        def query() -> list[str]:
            names = []
            for reply in self.session.liveliness().get(key, timeout=timeout_s):
                if reply.ok is not None:
                    names.append(str(reply.ok.key_expr).split("/")[-2])
            return sorted(names)

        return await asyncio.to_thread(query)

    @staticmethod
    def _check(channel: Channel, kind: Kind) -> None:
        if channel.kind is not kind:
            raise TypeError(f"channel {channel.name} is {channel.kind.value}, not {kind.value}")


def _reply_ok(query: Any, data: bytes) -> None:
    try:
        query.reply(query.key_expr, data)
    finally:
        query.drop()


def _reply_err(query: Any, data: bytes) -> None:
    try:
        query.reply_err(data)
    finally:
        query.drop()
