"""A Zenoh router in a Python process, for machines without the ``zenohd`` binary.

``compose.yaml`` runs the official ``eclipse/zenoh`` router image; the local launcher runs
this instead (same protocol version, pinned through the ``eclipse-zenoh`` package).
"""

from __future__ import annotations

import json
import logging
import signal
import threading

import zenoh

log = logging.getLogger(__name__)


def router_config(listen: list[str]) -> zenoh.Config:
    conf = {"mode": "router", "listen": {"endpoints": listen},
            "scouting": {"multicast": {"enabled": False}}}
    return zenoh.Config.from_json5(json.dumps(conf))


def run_router(listen: list[str]) -> int:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    session = zenoh.open(router_config(listen))
    log.info("zenoh router listening on %s", ", ".join(listen))
    try:
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
        log.info("zenoh router stopped")
    return 0
