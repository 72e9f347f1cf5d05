"""Zone captions and region summaries from the gateway (paper Sec. 4.3's descriptions).

A zone's caption is the gateway's ``caption`` of the keyframe that shows most of the zone's
objects, with the objects as text; its embedding becomes the zone's e_i for the region
clustering. A region's summary is ``summarize`` of its zones' descriptions (captions where
they have landed, composed descriptions otherwise). Either goes into the builder, which
keeps it while the node's membership stays close to what was described.

Two ways to ask, chosen by the service (:mod:`services.hsg.service`'s docstring):

- :meth:`Describer.before_publishing` / :meth:`Describer.in_background` (k = 0): one task
  per stale node (at most ``max_tasks`` at once); an answer that lands while no publication
  is being held calls ``on_described`` (the service republishes);
- :meth:`Describer.fetch` and :meth:`Describer.apply` (k > 0): the service asks, keeps the
  request in its :class:`~hsgnav.runtime.arrivals.Arrivals` and applies the answer when it
  is due.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable

from hsgnav.contracts.messages import KeyframeRequest, ObjectBrief, ObjectInstance
from hsgnav.contracts.registry import channel
from hsgnav.gateway_client import GatewayClient
from hsgnav.map_view import MapSnapshot
from hsgnav.runtime.node import Node, RpcError
from services.hsg.graph import HsgBuilder, HsgState

log = logging.getLogger(__name__)

KEYFRAME_TIMEOUT_S = 5.0
LAYERS = (("caption", "zone"), ("summary", "region"))   # what each layer's nodes get
Answer = tuple[str, str, "list[float] | None"]          # text, backend, embedding


class Describer:
    """Asks for, and applies, the descriptions of one episode's zones and regions."""

    def __init__(self, node: Node, gateway: GatewayClient, max_tasks: int,
                 on_described: Callable[[], Awaitable[None]]) -> None:
        self.node, self.gateway, self.max_tasks = node, gateway, max_tasks
        self.on_described = on_described
        self._tasks: dict[str, asyncio.Task] = {}
        self._holding = False
        self.builder: HsgBuilder | None = None
        self.map: MapSnapshot | None = None

    def reset(self, builder: HsgBuilder, snapshot: MapSnapshot) -> None:
        """A new episode: drop what is in flight; describe into ``builder`` from ``snapshot``."""
        self.cancel()
        self.builder, self.map = builder, snapshot

    def cancel(self) -> None:
        for task in self._tasks.values():
            task.cancel()
        self._tasks.clear()

    @property
    def pending(self) -> int:
        """Descriptions asked for and not landed (k = 0)."""
        return len(self._tasks)

    # --- k = 0: tasks ----------------------------------------------------------------------
    async def before_publishing(self, state: HsgState, wait_s: float) -> None:
        """Captions, then summaries (which read the captions), waited for at most ``wait_s``
        together; what answers in time is in the publication that follows, what does not
        goes on in the background."""
        deadline = asyncio.get_running_loop().time() + wait_s
        self._holding = True
        try:
            for kind, layer in LAYERS:
                for node_id in self.builder.stale(layer):
                    self._spawn(kind, state, node_id)
                pending = set(self._tasks.values())
                remaining = deadline - asyncio.get_running_loop().time()
                if pending and remaining > 0:
                    await asyncio.wait(pending, timeout=remaining)
                if any(not t.done() for t in pending):
                    self.node.count("hsg.descriptions_late")
        finally:
            self._holding = False

    def in_background(self, state: HsgState) -> None:
        for kind, layer in LAYERS:
            for node_id in self.builder.stale(layer):
                self._spawn(kind, state, node_id)

    def _spawn(self, kind: str, state: HsgState, node_id: str) -> None:
        if node_id in self._tasks or len(self._tasks) >= self.max_tasks:
            return
        task = asyncio.ensure_future(self._describe(kind, state, node_id))
        self._tasks[node_id] = task
        task.add_done_callback(lambda _t, n=node_id: self._tasks.pop(n, None))

    async def _describe(self, kind: str, state: HsgState, node_id: str) -> None:
        members = frozenset(state.nodes[node_id].objects)
        try:
            answer = await self.fetch(kind, state, node_id)
        except RpcError as exc:
            self.node.count(f"hsg.gateway_errors.{exc.code.value}")
            return
        self.apply(kind, node_id, members, *answer)
        if not self._holding:   # else a publication is about to go out with it
            await self.on_described()

    # --- the requests and their answers ----------------------------------------------------
    async def fetch(self, kind: str, state: HsgState, node_id: str) -> Answer:
        """The gateway's ``caption`` of a zone or ``summary`` of a region (RpcError if it
        fails)."""
        if kind == "caption":
            return await self._caption(state, node_id)
        if kind == "summary":
            return await self._summary(state, node_id)
        raise ValueError(f"kind: expected 'caption' or 'summary', got {kind!r}")

    async def _caption(self, state: HsgState, zone_id: str) -> Answer:
        """The caption of a zone (the keyframe that shows most of its objects, and the
        objects), its backend, and the caption's embedding."""
        zone = state.nodes[zone_id]
        objects = [self.map.objects[i] for i in zone.objects if i in self.map.objects]
        image = await self._best_keyframe(objects)
        briefs = [ObjectBrief(label=o.label, color_name=o.color_name,
                              confidence=o.label_confidence,
                              centroid_xy_m=(o.centroid_xyz_m[0], o.centroid_xyz_m[1]))
                  for o in objects]
        reply = await self.gateway.caption(image_jpeg=image, objects=briefs,
                                           context=zone.description)
        vectors, _ = await self.gateway.embed([reply.text])
        return reply.text, reply.meta.backend, vectors[0]

    async def _summary(self, state: HsgState, region_id: str) -> Answer:
        """The summary of a region's zone descriptions, and its backend."""
        region = state.nodes[region_id]
        texts = [state.nodes[z].description for z in region.children if z in state.nodes]
        reply = await self.gateway.summarize(texts or [region.description])
        return reply.text, reply.meta.backend, None

    def apply(self, kind: str, node_id: str, members: frozenset[int], text: str,
              backend: str, vector: list[float] | None) -> None:
        """A caption (with its embedding, the zone's e_i) or a summary, into the builder
        (which keeps it while the node's membership stays close to ``members``)."""
        self.builder.describe(node_id, text, backend, members)
        if vector is not None:
            self.builder.set_embedding(node_id, vector)
        self.node.count("hsg.captions" if kind == "caption" else "hsg.summaries")

    async def _best_keyframe(self, objects: list[ObjectInstance]) -> bytes:
        """The keyframe showing most of the zone's objects (ties: the latest); b"" if none
        or the mapper cannot give it. (The paper maximises the zone's area in view; the
        keyframes record which objects they show, not which cells.)"""
        votes: dict[int, int] = {}
        for obj in objects:
            for kf in obj.keyframe_ids:
                votes[kf] = votes.get(kf, 0) + 1
        if not votes:
            return b""
        best = max(votes, key=lambda k: (votes[k], k))
        try:
            keyframe = await self.node.request(channel("mapper.keyframe"), KeyframeRequest(
                episode_uid=self.map.episode_uid, keyframe_id=best), KEYFRAME_TIMEOUT_S)
        except RpcError as exc:
            self.node.count(f"hsg.keyframe_errors.{exc.code.value}")
            return b""
        return keyframe.rgb_jpeg
