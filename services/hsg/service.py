"""The hsg service: ``mapper/update`` in, ``hsg/graph`` out (paper Sec. 4).

Every ``update_every`` map updates (and at step 0 and at the episode's last step) the
graph is rebuilt in a worker thread from the folded map (:class:`HsgBuilder`) and
published, tagged with the step of the map update it reflects. ``hsg/@rpc/graph`` answers
the latest snapshot.

The gateway is never waited on past a bound:
- object embeddings (the e_i of Eq. 5, from the gateway's ``embed`` on each object's
  description) are asked for before a rebuild and waited for at most ``embed_wait_s``
  (so lockstep runs are reproducible when the gateway is up); late ones are folded into
  the next rebuild, missing ones count as no semantic term (a factor of 1);
- zone captions (``caption`` on the keyframe that shows most of the zone's objects, plus
  the objects) and then region summaries (``summarize`` of the zones' descriptions;
  :mod:`services.hsg.describer`) are asked for after each rebuild, and the snapshot waits
  for them at most ``describe_wait_s`` in all (so that, with the gateway up, the same
  episode gives the same graphs). Late ones go on in the background; until they answer, a
  node carries its composed description, and when they answer the snapshot is published
  again with the same step and a higher version. A caption's embedding becomes the zone's
  e_i for the region clustering. ``describe_wait_s: 0`` publishes at once and describes in
  the background only.

With ``answer_latency_steps`` k > 0 (issue 24), nothing waits on the gateway and the graphs
are the same whatever its speed: embeddings, captions and summaries asked for at the
rebuild of step t are folded in at the first rebuild at or after step t + k
(:class:`~hsgnav.runtime.arrivals.Arrivals`; waited for then if they are not in, counted as
``hsg.answer_waits``), before that rebuild, which publishes them. A summary reads the
captions that have landed when it is asked for. No publication goes out between rebuilds.
In real time (``realtime_hz`` > 0) the same path runs, but an answer is folded in at the
first rebuild after it has arrived, and nothing is waited for.

Snapshots persist under ``state_dir/{episode_uid}/`` (the latest graph and the builder's
ids, descriptions and embeddings), so a restarted hsg continues an episode with the same
node ids and descriptions. It resumes only when the first update it sees of an episode is
past step 0: episode uids repeat across runs of the sim, and a run always starts at 0.

Nothing the gateway said outlives its episode: the object embeddings are asked for again
in the next one (the gateway's cache answers them at once). Kept across episodes, they
landed at once in one episode and k steps after the asking in another, so with k > 0 an
episode's graphs depended on the houses its pipeline had run before it (session 26: two
runs dealt to 4 and to 2 pipelines ended 12 of 40 episodes differently).
"""

from __future__ import annotations

import asyncio
import importlib.util
import logging
import time
from pathlib import Path

import msgspec
import numpy as np

from hsgnav.contracts.messages import (
    CompressedArray,
    ErrorCode,
    GraphEdge,
    GraphNode,
    MapUpdate,
    ObjectInstance,
    SceneGraph,
    SceneGraphRequest,
)
from hsgnav.contracts.registry import channel
from hsgnav.gateway_client import GatewayClient
from hsgnav.map_view import MapSnapshot
from hsgnav.paths import child_dir
from hsgnav.runtime.arrivals import Arrivals
from hsgnav.runtime.config import ServiceConfig
from hsgnav.runtime.node import Node, RpcError, ServiceFault
from hsgnav.runtime.service import Service, service_main
from services.hsg.clustering import AffinityParams
from services.hsg.describer import LAYERS, Describer
from services.hsg.graph import HsgBuilder, HsgSettings, HsgState, ObjectView, object_description

log = logging.getLogger(__name__)

REPUBLISH_DELAY_S = 0.2   # descriptions landing this close together share one publication


class HsgConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """Keys of the hsg service (``HSGNAV_HSG__<KEY>`` in the environment)."""

    update_every: int = 10             # N of Sec. 4.3: rebuild every N map updates
    partition_cell_m: float = 0.10
    narrow_m: float = 0.45             # doorway-aware distance (see gvd.py); narrow_cost 1:
    narrow_cost: float = 10.0          # the paper's plain shortest-path distance
    zone_area_m2: float = 3.0          # zones: k = max(area / zone_area_m2, objects / zone_objects)
    zone_objects: float = 3.0
    region_area_m2: float = 20.0       # regions: max(area / region_area_m2, zones / region_zones)
    region_zones: float = 3.0
    boundary_weight: bool = True       # affinities x shared boundary length (see graph.py)
    place_tau: float = 0.25            # region layer: x exp(place similarity / tau); 0 = off
    min_label_score: float = 1.0       # objects join the graph once their label has this
    sigma_d_m: float = 3.0             # Eq. 5
    tau: float = 0.5                   # Eq. 5
    embed: bool = True                 # object embeddings from the gateway
    describe: bool = True              # zone captions and region summaries from the gateway
    embed_wait_s: float = 2.0          # the most a rebuild waits for embeddings
    gateway_deadline_s: float = 20.0   # deadline of caption / summarize requests
    describe_wait_s: float = 2.0       # the most a snapshot waits for its descriptions
    max_description_tasks: int = 8
    state_dir: str = "runs/hsg"        # "" keeps nothing on disk
    picture: bool = True               # state_dir/{episode}/graph.png after every rebuild
    picture_every: int = 1             # ... after every k-th; 0: only at the episode's end
    picture_series: bool = False       # also graph_{step:04d}.png at every rebuild (the
    #                                    graph the planner decides on from that step)
    recording: bool = False            # state_dir/{episode}/graph.rrd (the "viz" extra)

    def __post_init__(self) -> None:
        if self.update_every < 1:
            raise ValueError("update_every: must be at least 1")
        if self.picture_every < 0:
            raise ValueError("picture_every: must be >= 0")
        if self.picture_series and not self.picture:
            raise ValueError("picture_series: needs picture=true")
        if self.embed_wait_s < 0 or self.gateway_deadline_s <= 0:
            raise ValueError("embed_wait_s / gateway_deadline_s: must be >= 0 / > 0")
        if self.recording and importlib.util.find_spec("rerun") is None:
            # refused when the configuration loads (before eval starts anything), not when
            # the first episode opens its recording (issue 27: that killed hsg mid-run)
            raise ValueError("recording: needs the rerun-sdk package (pip install -e "
                             "'.[viz]', or ./dev test installs it)")

    def settings(self) -> HsgSettings:
        return HsgSettings(partition_cell_m=self.partition_cell_m, narrow_m=self.narrow_m,
                           narrow_cost=self.narrow_cost,
                           zone_area_m2=self.zone_area_m2, zone_objects=self.zone_objects,
                           region_area_m2=self.region_area_m2, region_zones=self.region_zones,
                           boundary_weight=self.boundary_weight, place_tau=self.place_tau,
                           min_label_score=self.min_label_score,
                           affinity=AffinityParams(sigma_d_m=self.sigma_d_m, tau=self.tau))


def object_view(obj: ObjectInstance) -> ObjectView:
    return ObjectView(obj.id, obj.label, obj.color_name, obj.label_confidence,
                      (obj.centroid_xyz_m[0], obj.centroid_xyz_m[1]),
                      tuple(tuple(p) for p in obj.footprint_xy_m), obj.first_seen_step,
                      obj.label_scores.get(obj.label, 0.0))


def graph_message(uid: str, state: HsgState, version: int, processing_ms: float,
                  pending: int, answer_waits: int = 0) -> SceneGraph:
    nodes = [GraphNode(id=n.id, layer=n.layer, centroid_xy_m=n.centroid_xy_m,
                       anchor_xy_m=n.anchor_xy_m, area_m2=n.area_m2, children=list(n.children),
                       object_ids=list(n.objects), parent=n.parent, description=n.description,
                       description_source=n.description_source, first_step=n.first_step,
                       changed_step=n.changed_step)
             for n in state.nodes.values()]
    edges = [GraphEdge(a=e.a, b=e.b, kind=e.kind, weight=e.weight) for e in state.edges]
    part = state.partition
    return SceneGraph(episode_uid=uid, step=state.step, version=version, stamp_ns=time.time_ns(),
                      nodes=nodes, edges=edges, origin_xy_m=part.origin_xy_m, cell_m=part.cell_m,
                      zone_raster=CompressedArray.from_numpy(state.zone_raster),
                      zone_ids=list(state.zone_ids), processing_ms=processing_ms,
                      pending_descriptions=pending, answer_waits=answer_waits)


class HsgService(Service[HsgConfig]):
    """The hierarchical scene graph: GVD object partition, spectral zones and regions."""

    name = "hsg"

    def __init__(self, config: HsgConfig) -> None:
        super().__init__(config)
        self.map: MapSnapshot | None = None
        self.builder = HsgBuilder(config.settings())
        self.latest: SceneGraph | None = None
        self.version = 0
        self._updates_since = 0
        self._rebuilds = 0
        # the newest rebuild of the episode when its picture is not drawn yet (picture_every
        # 0 draws at the episode's end only): drawn at shutdown, since the closing update of
        # a pipeline's last episode can arrive after the runner has stopped the service
        self._undrawn: tuple[MapUpdate, HsgState] | None = None
        self._text_vectors: dict[str, np.ndarray] = {}
        self._embedding_task: asyncio.Task | None = None
        self._recording = None
        self._republish_task: asyncio.Task | None = None
        self.describer: Describer | None = None
        self._episode_waits = 0
        # k > 0 (module docstring): the answers in flight, by (kind, node id or texts,
        # members), and each landing's (text, backend, vector) or vectors
        self._answers: Arrivals | None = (
            Arrivals(config.answer_latency_steps, on_wait=self._waited,
                     as_they_come=config.realtime_hz > 0)
            if config.answer_latency_steps > 0 or config.realtime_hz > 0 else None)

    def _waited(self) -> None:
        self._episode_waits += 1
        self.node.count("hsg.answer_waits")

    async def start(self, node: Node) -> None:
        await super().start(node)
        self.gateway = GatewayClient(node, deadline_s=self.config.gateway_deadline_s)
        self.describer = Describer(node, self.gateway, self.config.max_description_tasks,
                                   on_described=self._republish)
        self._map_updates = node.subscribe(channel("mapper.update"))
        self._graphs = node.publisher(channel("hsg.graph"))
        node.serve(channel("hsg.snapshot"), self.snapshot)

    async def stop(self) -> None:
        if self.describer is not None:
            self.describer.cancel()
        for task in [self._embedding_task, self._republish_task]:
            if task is not None:
                task.cancel()
        if self._answers is not None:
            self._answers.clear()
        if self._undrawn is not None:
            update, state = self._undrawn
            await self._draw(update, state, final=True)
        self._close_recording()

    def _close_recording(self) -> None:
        if self._recording is not None:
            self._recording.close()
            self._recording = None

    async def run(self) -> None:
        async for update in self._map_updates:
            try:
                await self._on_update(update)
            except ValueError as exc:
                self.node.count("hsg.rejected")
                log.warning("map update %s step %d rejected: %s", update.episode_uid,
                            update.step, exc)
            except Exception as exc:   # no message may stop the service (issue 26)
                self.node.count("hsg.failed")
                log.error("map update %s step %d failed (%s: %s); dropped", update.episode_uid,
                          update.step, type(exc).__name__, exc)

    async def snapshot(self, request: SceneGraphRequest) -> SceneGraph:
        if self.latest is None or (request.episode_uid and
                                   request.episode_uid != self.latest.episode_uid):
            raise ServiceFault(ErrorCode.NOT_FOUND, "no graph for episode "
                               f"'{request.episode_uid or '(current)'}' yet", "episode_uid")
        return self.latest

    # --- the update loop -----------------------------------------------------------------
    async def _on_update(self, update: MapUpdate) -> None:
        if self.map is None or update.episode_uid != self.map.episode_uid:
            self._episode_dir(update.episode_uid)   # a uid that is no plain name: rejected
            # before it can end the running episode
            # A restarted hsg joins an episode midway (step > 0) and resumes it; step 0 is a
            # new episode, even if a state with the same uid is on disk from an earlier run.
            self._start_episode(update.episode_uid, resume=update.step > 0)
        self.map.apply(update)
        self._updates_since += 1
        due = update.step == 0 or update.done or self._updates_since >= self.config.update_every
        if due:
            self._updates_since = 0
            await self._rebuild(update)

    def _start_episode(self, uid: str, resume: bool = True) -> None:
        self._close_recording()
        if self._republish_task is not None:
            self._republish_task.cancel()
        if self._answers is not None:
            self._answers.clear()
        # what the gateway said is the episode's (module docstring): asked again, its cache
        # answers at once, and the episode does not depend on the episodes before it
        if self._embedding_task is not None:
            self._embedding_task.cancel()
            self._embedding_task = None
        self._text_vectors.clear()
        self.map = MapSnapshot(uid)
        self.builder = HsgBuilder(self.config.settings())
        self.latest = None
        self.version = 0
        self._updates_since = 0
        self._rebuilds = 0
        self._undrawn = None
        self._episode_waits = 0
        restored = self._restore(uid) if resume else None
        if self.describer is not None:    # None before start (a test restoring a state)
            self.describer.reset(self.builder, self.map)
        if restored:
            log.info("episode %s: resumed from %s (version %d)", uid, restored,
                     self.builder.version)

    async def _rebuild(self, update: MapUpdate) -> None:
        grid = update.occupancy.to_numpy()  # ValueError if corrupt: the update is rejected
        if grid.ndim != 2 or grid.dtype != np.uint8:
            raise ValueError(f"occupancy: expected a 2-D uint8 grid, got {grid.dtype} "
                             f"{list(grid.shape)}")
        if not update.cell_m > 0:
            raise ValueError(f"cell_m: must be positive, got {update.cell_m}")
        objects = [object_view(o) for o in self.map.objects.values()]
        if self._answers is not None:
            await self._rebuild_later_answers(update, grid, objects)
            return
        if self.config.embed:
            await self._embed_objects(objects)
        start = time.perf_counter()
        state = await asyncio.to_thread(self.builder.update, grid, update.origin_xy_m,
                                        update.cell_m, objects, update.step)
        processing_ms = (time.perf_counter() - start) * 1000.0
        self.node.count("hsg.updates")
        if self.config.describe and self.config.describe_wait_s > 0:
            await self.describer.before_publishing(state, self.config.describe_wait_s)
        await self._publish(state, processing_ms)
        if self.config.describe and self.config.describe_wait_s <= 0:
            self.describer.in_background(state)
        await self._draw(update, state)

    async def _rebuild_later_answers(self, update: MapUpdate, grid: np.ndarray,
                                     objects: list[ObjectView]) -> None:
        """A rebuild with k > 0 (module docstring): the answers due land, the graph is
        rebuilt and published, and what it still lacks is asked for."""
        step = update.step
        await self._land_answers(step)
        in_flight = self._answers.in_flight()
        if self.config.embed:
            for o in objects:
                vector = self._text_vectors.get(object_description(o))
                if vector is not None:
                    self.builder.set_embedding(f"o{o.id}", vector)
            asked = {t for kind, texts, _ in in_flight if kind == "embed" for t in texts}
            missing = tuple(sorted({object_description(o) for o in objects}
                                   - set(self._text_vectors) - asked))
            if missing:
                self._answers.ask(step, ("embed", missing, frozenset()),
                                  self.gateway.embed(list(missing),
                                                     deadline_s=self.config.gateway_deadline_s))
        start = time.perf_counter()
        state = await asyncio.to_thread(self.builder.update, grid, update.origin_xy_m,
                                        update.cell_m, objects, step)
        processing_ms = (time.perf_counter() - start) * 1000.0
        self.node.count("hsg.updates")
        if self.config.describe:
            asked = {(kind, node) for kind, node, _ in in_flight}
            for kind, layer in LAYERS:
                for node_id in self.builder.stale(layer):
                    if (kind, node_id) not in asked:
                        members = frozenset(state.nodes[node_id].objects)
                        self._answers.ask(step, (kind, node_id, members),
                                          self.describer.fetch(kind, state, node_id))
        await self._publish(state, processing_ms)
        await self._draw(update, state)

    async def _land_answers(self, step: int) -> None:
        """Fold in the answers due at ``step`` (waiting for those not in yet)."""
        for landed in await self._answers.land(step):
            kind, subject, members = landed.key
            try:
                answer = landed.result()
            except RpcError as exc:
                self.node.count(f"hsg.gateway_errors.{exc.code.value}")
                continue
            if kind == "embed":
                vectors, _ = answer
                for text, vector in zip(subject, vectors, strict=True):
                    self._text_vectors[text] = np.array(vector, np.float32)
            else:
                self.describer.apply(kind, subject, members, *answer)

    async def _draw(self, update: MapUpdate, state: HsgState, final: bool = False) -> None:
        """The PNG and the .rrd of this rebuild, in a worker thread (never before the
        snapshot is out); ``final``: the picture only, of a rebuild drawn at shutdown."""
        folder = self._episode_dir(update.episode_uid)
        if folder is None or not (self.config.picture or self.config.recording):
            return
        if not final:
            self._rebuilds += 1
        every = self.config.picture_every
        series = self.config.picture_series and not final
        picture = self.config.picture and (
            final or update.done or series or (every > 0 and (self._rebuilds - 1) % every == 0))
        self._undrawn = None if picture or not self.config.picture else (update, state)
        if not picture and not self.config.recording:
            return
        grid = update.occupancy.to_numpy()
        if self.config.recording and self._recording is None:
            from services.hsg.recording import HsgRecording

            self._recording = HsgRecording(folder / "graph.rrd")

        def draw() -> None:
            if picture:
                from services.hsg.pictures import render_hsg, write_png

                image = render_hsg(grid, update.origin_xy_m, update.cell_m, state, by="both")
                write_png(folder / "graph.png", image)
                if series:
                    write_png(folder / f"graph_{state.step:04d}.png", image)
            if self._recording is not None and not final:
                self._recording.log(grid, update.origin_xy_m, update.cell_m, state)

        await asyncio.to_thread(draw)

    async def _publish(self, state: HsgState, processing_ms: float) -> None:
        self.version += 1
        message = graph_message(self.map.episode_uid, state, self.version, processing_ms,
                                self.describer.pending if self.describer else 0,
                                self._episode_waits)
        self.latest = message
        self._persist(message)  # first: whatever was published survives a restart
        await self._graphs.put(message)

    # --- embeddings ----------------------------------------------------------------------
    async def _embed_objects(self, objects: list[ObjectView]) -> None:
        """Ask for the embeddings of descriptions never embedded; wait at most
        ``embed_wait_s`` (a late answer is folded in at the next rebuild)."""
        for obj in objects:
            vector = self._text_vectors.get(object_description(obj))
            if vector is not None:
                self.builder.set_embedding(f"o{obj.id}", vector)
        missing = sorted({object_description(o) for o in objects} - set(self._text_vectors))
        if missing and (self._embedding_task is None or self._embedding_task.done()):
            self._embedding_task = asyncio.ensure_future(self._fetch_embeddings(missing))
        if self._embedding_task is not None and not self._embedding_task.done():
            await asyncio.wait({self._embedding_task}, timeout=self.config.embed_wait_s)
            if not self._embedding_task.done():  # this rebuild goes on without them
                self.node.count("hsg.embeddings_late")
        for obj in objects:
            vector = self._text_vectors.get(object_description(obj))
            if vector is not None:
                self.builder.set_embedding(f"o{obj.id}", vector)

    async def _fetch_embeddings(self, texts: list[str]) -> None:
        try:
            vectors, _ = await self.gateway.embed(texts, deadline_s=self.config.gateway_deadline_s)
        except RpcError as exc:
            self.node.count(f"hsg.gateway_errors.{exc.code.value}")
            log.info("embeddings of %d descriptions failed: %s", len(texts), exc)
            return
        for text, vector in zip(texts, vectors, strict=True):
            self._text_vectors[text] = np.array(vector, np.float32)

    async def _republish(self) -> None:
        """Publish the current graph again with the descriptions that came in; answers that
        land within ``REPUBLISH_DELAY_S`` of each other share one publication. (The
        describer does not call it while a publication is held for descriptions.)"""
        if self._republish_task is not None and not self._republish_task.done():
            return
        self._republish_task = asyncio.ensure_future(self._republish_later())

    async def _republish_later(self) -> None:
        await asyncio.sleep(REPUBLISH_DELAY_S)
        state = self.builder.state
        if state is None or self.latest is None:
            return
        await self._publish(state, self.latest.processing_ms)

    # --- persistence ---------------------------------------------------------------------
    def _episode_dir(self, uid: str) -> Path | None:
        """``state_dir/uid``; ValueError (the update is rejected, counted) for a uid that
        is not a plain name (it comes from the wire: :func:`hsgnav.paths.child_dir`)."""
        if not self.config.state_dir:
            return None
        return child_dir(self.config.state_dir, uid)

    def _persist(self, message: SceneGraph) -> None:
        folder = self._episode_dir(message.episode_uid)
        if folder is None:
            return
        folder.mkdir(parents=True, exist_ok=True)
        blob = msgspec.msgpack.encode({"graph": message, "builder": self.builder.export_state(),
                                       "version": self.version})
        tmp = folder / "state.msgpack.tmp"
        tmp.write_bytes(blob)
        tmp.replace(folder / "state.msgpack")

    def _restore(self, uid: str) -> Path | None:
        folder = self._episode_dir(uid)
        path = folder / "state.msgpack" if folder else None
        if path is None or not path.is_file():
            return None
        try:
            data = msgspec.msgpack.decode(path.read_bytes())
            self.builder.restore_state(data["builder"])
            self.version = int(data["version"])
            self.latest = msgspec.convert(data["graph"], SceneGraph)
        except (msgspec.DecodeError, msgspec.ValidationError, KeyError, TypeError,
                ValueError) as exc:
            if self.node is not None:
                self.node.count("hsg.corrupt_state")
            log.warning("state of episode %s in %s is unreadable (%s); starting afresh",
                        uid, path, exc)
            self.builder = HsgBuilder(self.config.settings())
            self.latest = None
            return None
        return path


def main(argv=None) -> int:
    return service_main(HsgService, HsgConfig, argv)
