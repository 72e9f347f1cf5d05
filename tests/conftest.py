"""Shared fixtures: an in-process Zenoh node scoped to a fresh robot key chunk."""

from __future__ import annotations

import asyncio
import itertools
import os
from pathlib import Path

import pytest

from hsgnav.runtime.config import ZenohSettings
from hsgnav.runtime.node import Node

DATA = Path(__file__).parent / "data"
_robots = itertools.count()


def fresh_robot() -> str:
    """A robot chunk no other test uses, so tests never see each other's messages."""
    return f"test{os.getpid()}x{next(_robots)}"


@pytest.fixture
def run():
    """Run a coroutine to completion on a fresh event loop (no plugin needed)."""
    def runner(coro, timeout_s: float = 60.0):
        return asyncio.run(asyncio.wait_for(coro, timeout_s))
    return runner


async def open_node(robot: str | None = None) -> Node:
    return await Node.open(ZenohSettings(), robot or fresh_robot())
