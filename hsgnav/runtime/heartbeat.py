"""Heartbeats: each service says once a second that it lives and how far it got, and the
runner's :class:`Watchdog` names a service whose beats stopped (issue 26).

The beat is sent from a thread of its own, so a service busy in a long computation (a
scene load, a planning step) keeps beating; it reports how long its event loop has not
run (``loop_lag_ms``) and how many inputs it has received (``handled``). A process that is
dead, SIGSTOPped or hung in native code stops beating:

    stuck(s)  ⇔  now − last_beat(s) > stale_s   or   loop_lag(s) > loop_stuck_s

A liveliness token alone cannot tell that: Zenoh keeps the token of a SIGSTOPped process
until its link's lease expires, and never for a process that is alive but wedged.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

from hsgnav.contracts import encode
from hsgnav.contracts.messages import Heartbeat
from hsgnav.contracts.registry import heartbeat_channel

log = logging.getLogger(__name__)

PERIOD_S = 1.0
STALE_S = 5.0          # no beat for this long: stuck (the runner's default)
LOOP_STUCK_S = 120.0   # an event loop that has not run for this long: stuck


@dataclass(frozen=True)
class Stuck:
    """Why a service is stuck; ``silent``: its beats stopped (dead, SIGSTOPped, or starved
    of CPU on a loaded machine), not a blocked loop or a restart."""

    why: str
    silent: bool = False

    def __str__(self) -> str:
        return self.why


class Beater:
    """Publishes ``service``'s heartbeat every ``period_s`` from a daemon thread; a tick
    on the event loop records when the loop last ran and the inputs received so far."""

    def __init__(self, node, service: str, period_s: float = PERIOD_S) -> None:
        self.node, self.service, self.period_s = node, service, period_s
        self._publisher = node.session.declare_publisher(
            heartbeat_channel(service).key(node.robot))
        self._last_tick = time.monotonic()
        self._handled = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name=f"{service}-heartbeat",
                                        daemon=True)
        self._ticker: asyncio.Task | None = None

    def start(self) -> None:
        self._ticker = self.node.spawn(self._tick())
        self._thread.start()

    async def _tick(self) -> None:
        while True:
            self._last_tick = time.monotonic()
            self._handled = sum(n for k, n in self.node.counters.items()
                                if k.endswith(".received"))
            await asyncio.sleep(self.period_s / 2)

    def _beat(self) -> None:
        import os

        seq = 0
        while not self._stop.wait(0 if seq == 0 else self.period_s):
            lag_ms = (time.monotonic() - self._last_tick) * 1e3
            try:
                self._publisher.put(encode(Heartbeat(
                    service=self.service, pid=os.getpid(), seq=seq, handled=self._handled,
                    loop_lag_ms=round(lag_ms, 1))))
            except Exception as exc:  # noqa: BLE001 - a closed session at shutdown
                log.debug("heartbeat not sent: %s", exc)
            seq += 1

    def stop(self) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.cancel()
        self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):   # the session may be closed already
            self._publisher.undeclare()


class Watchdog:
    """The runner's view of ``services``' heartbeats on its robot."""

    def __init__(self, node, services: Sequence[str], *, stale_s: float = STALE_S,
                 loop_stuck_s: float = LOOP_STUCK_S) -> None:
        self.node, self.services = node, list(services)
        self.stale_s, self.loop_stuck_s = stale_s, loop_stuck_s
        self.started = time.monotonic()
        self.last: dict[str, tuple[float, Heartbeat]] = {}
        # a service whose beats start over (another pid, or seq back to 0: compose's
        # containers have the same pid again) was restarted behind the runner's back; the
        # lockstep message it held is lost, so that counts as a fault until the next watch
        self.restarted: dict[str, str] = {}
        self._subs = [node.subscribe(heartbeat_channel(s)) for s in self.services]
        self._tasks = [node.spawn(self._follow(sub)) for sub in self._subs]

    async def _follow(self, subscription) -> None:
        async for beat in subscription:
            self.note(beat, time.monotonic())

    def note(self, beat: Heartbeat, now: float) -> None:
        """One beat received at ``now``; one from another process than the last (another
        pid, or its seq started over) marks the service restarted."""
        earlier = self.last.get(beat.service)
        if earlier is not None and (beat.pid != earlier[1].pid or beat.seq < earlier[1].seq):
            self.restarted[beat.service] = (f"restarted (pid {earlier[1].pid} seq "
                                            f"{earlier[1].seq}, then pid {beat.pid} seq "
                                            f"{beat.seq})")
        self.last[beat.service] = (now, beat)

    async def ready(self, timeout_s: float = 2 * STALE_S) -> None:
        """Return once every service has beaten (at most ``timeout_s``): the beats a
        restart is told by are compared with these (a service killed and brought back
        before its first beat here would otherwise pass for the one that was there)."""
        deadline = time.monotonic() + timeout_s
        while any(s not in self.last for s in self.services) and time.monotonic() < deadline:
            await asyncio.sleep(0.05)

    def stuck(self, now: float | None = None) -> dict[str, Stuck]:
        """``{service: why}`` for each service that is stuck now."""
        now = time.monotonic() if now is None else now
        out = {service: Stuck(why) for service, why in self.restarted.items()}
        for service in self.services:
            if service in out:
                continue
            seen = self.last.get(service)
            if seen is None:
                if now - self.started > self.stale_s:
                    out[service] = Stuck(f"no heartbeat in {now - self.started:.1f} s",
                                         silent=True)
                continue
            at, beat = seen
            if now - at > self.stale_s:
                out[service] = Stuck(f"no heartbeat for {now - at:.1f} s (last seq "
                                     f"{beat.seq})", silent=True)
            elif beat.loop_lag_ms > self.loop_stuck_s * 1e3:
                out[service] = Stuck(f"event loop blocked for {beat.loop_lag_ms / 1e3:.0f} s")
        return out

    def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for sub in self._subs:
            sub.undeclare()
