"""Service lifecycle: open the node, declare liveliness, ``@rpc/info`` and the heartbeat
(:mod:`hsgnav.runtime.heartbeat`), run, stop.

A service is a thin asyncio shell over a synchronous core. It subclasses
:class:`Service`, declares its channels in :meth:`Service.start` and optionally runs a
main loop in :meth:`Service.run`. SIGTERM and SIGINT stop it cleanly well within 5 s.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import signal
import sys
import time
from collections.abc import Sequence
from typing import Generic, TypeVar

import hsgnav
from hsgnav.contracts.messages import InfoRequest, ServiceInfo
from hsgnav.contracts.registry import info_channel
from hsgnav.runtime.config import ConfigError, ServiceConfig, config_digest, load_config
from hsgnav.runtime.heartbeat import Beater
from hsgnav.runtime.node import Node

log = logging.getLogger(__name__)

C = TypeVar("C", bound=ServiceConfig)


class Service(Generic[C]):
    name: str = "service"

    def __init__(self, config: C) -> None:
        self.config = config
        self.started_at_ns = time.time_ns()
        self.node: Node | None = None

    async def start(self, node: Node) -> None:
        """Declare publishers, subscribers and queryables."""
        self.node = node

    async def run(self) -> None:
        """The service's own loop; the default waits to be stopped."""
        await asyncio.Event().wait()

    async def stop(self) -> None:
        """Release what :meth:`start` took (the node closes itself afterwards)."""

    def counters(self) -> dict[str, int]:
        return dict(self.node.counters) if self.node else {}

    async def _info(self, _request: InfoRequest) -> ServiceInfo:
        return ServiceInfo(name=self.name, version=hsgnav.__version__,
                           contract_major=hsgnav.CONTRACT_MAJOR,
                           config_digest=config_digest(self.config),
                           started_at_ns=self.started_at_ns, pid=os.getpid(),
                           robot=self.config.robot, counters=self.counters())


async def start_service(service: Service, node: Node) -> None:
    """Declare the common parts (info, liveliness) and the service's own channels."""
    node.serve(info_channel(service.name), service._info)
    await service.start(node)
    node.declare_alive(service.name)


async def serve_forever(service: Service, *, install_signals: bool = True) -> None:
    """Run ``service`` until SIGTERM/SIGINT or until its :meth:`run` returns."""
    node = await Node.open(service.config.zenoh, service.config.robot)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    if install_signals:
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)
    beater = None
    try:
        await start_service(service, node)
        beater = Beater(node, service.name)
        beater.start()
        log.info("%s started (robot=%s, pid=%d)", service.name, service.config.robot,
                 os.getpid())
        run_task = asyncio.ensure_future(service.run())
        stop_task = asyncio.ensure_future(stop.wait())
        done, _ = await asyncio.wait({run_task, stop_task},
                                     return_when=asyncio.FIRST_COMPLETED)
        for task in (run_task, stop_task):
            task.cancel()
        if run_task in done and not run_task.cancelled() and run_task.exception():
            raise run_task.exception()  # type: ignore[misc]
    finally:
        if beater is not None:
            beater.stop()
        try:
            await asyncio.wait_for(service.stop(), 2.0)
        except TimeoutError:
            log.warning("%s: stop() took longer than 2 s", service.name)
        await node.close(timeout_s=2.0)
        log.info("%s stopped", service.name)


def configure_logging(level: str) -> None:
    logging.basicConfig(level=level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def service_main(service_type: type[Service], config_type: type[C],
                 argv: Sequence[str] | None = None) -> int:
    """The ``main`` of every service command: ``--config FILE`` plus environment."""
    parser = argparse.ArgumentParser(prog=f"hsgnav-{service_type.name}",
                                     description=service_type.__doc__)
    parser.add_argument("--config", help="YAML/JSON config file (environment overrides it)")
    args = parser.parse_args(argv)
    try:
        config = load_config(config_type, service_type.name, args.config)
    except ConfigError as exc:   # one line, no traceback (issue 27)
        print(f"hsgnav {service_type.name}: {exc}", file=sys.stderr)
        return 2
    configure_logging(config.log_level)
    asyncio.run(serve_forever(service_type(config)))
    return 0
