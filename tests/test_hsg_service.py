"""The hsg service over an in-process Zenoh session: map updates in, graph snapshots out;
captions and summaries from the gateway arrive later and never hold the graph back."""

from __future__ import annotations

import asyncio
import time

import msgspec
import numpy as np
import pytest

from hsgnav.contracts import messages as m
from hsgnav.contracts.registry import channel
from hsgnav.nav.occupancy import FREE, OCCUPIED
from hsgnav.runtime.node import RpcError
from hsgnav.runtime.service import start_service
from services.hsg.service import HsgConfig, HsgService
from services.vlm_gateway.service import GatewayConfig, GatewayService
from tests.conftest import open_node

CELL = 0.05


def two_rooms() -> np.ndarray:
    """10 m x 5 m, a wall at x = 5 m with a 1 m door at y in [2, 3] m."""
    grid = np.full((100, 200), FREE, np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = OCCUPIED
    grid[:, 99:101] = OCCUPIED
    grid[40:60, 99:101] = FREE
    return grid


def obj(i: int, label: str, x: float, y: float, color: str = "", kf: tuple = ()):
    s = 0.25
    return m.ObjectInstance(
        id=i, label=label, label_confidence=0.9, label_scores={label: 3.0}, n_observations=3,
        first_seen_step=0, last_seen_step=0, centroid_xyz_m=(x, y, 0.4),
        bbox_min_xyz_m=(x - s, y - s, 0.0), bbox_max_xyz_m=(x + s, y + s, 0.8),
        footprint_xy_m=[(x - s, y - s), (x + s, y - s), (x + s, y + s), (x - s, y + s)],
        color_rgb=(0.5, 0.5, 0.5), color_name=color, keyframe_ids=list(kf))


OBJECTS = [obj(1, "bed", 1.5, 1.5, "blue"), obj(2, "nightstand", 1.0, 3.5),
           obj(3, "wardrobe", 3.5, 4.0), obj(4, "lamp", 3.0, 1.0),
           obj(5, "sofa", 7.0, 1.5, "gray"), obj(6, "tv_monitor", 7.5, 4.0, "black"),
           obj(7, "coffee_table", 6.5, 3.0), obj(8, "plant", 9.0, 1.0, "green")]


def update(uid: str, step: int, objects, *, full: bool = False, done: bool = False):
    return m.MapUpdate(episode_uid=uid, step=step, stamp_ns=time.time_ns(),
                       pose=m.Pose(x_m=2.0, y_m=2.5, yaw_rad=0.0), done=done,
                       origin_xy_m=(0.0, 0.0), cell_m=CELL,
                       occupancy=m.CompressedArray.from_numpy(two_rooms()), frontiers=[],
                       objects=list(objects), full_objects=full)


async def start_hsg(node, tmp_path, **keys):
    """The service, its run task, a subscription to its graphs and a map-update publisher."""
    service = HsgService(HsgConfig(robot=node.robot, state_dir=str(tmp_path / "hsg"), **keys))
    await start_service(service, node)
    task = node.spawn(service.run())
    graphs = node.subscribe(channel("hsg.graph"))
    pub = node.publisher(channel("mapper.update"))
    await asyncio.sleep(0.3)  # let the subscriptions propagate
    return service, task, graphs, pub


async def next_graph(sub, *, step=None, described=False, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while True:
        graph = await sub.get(timeout_s=max(0.1, deadline - time.monotonic()))
        if step is not None and graph.step != step:
            continue
        zones = [n for n in graph.nodes if n.layer == "zone"]
        if not described or all(z.description_source != "composed" for z in zones):
            return graph


async def drawn(path, timeout_s: float = 30.0) -> int:
    """The size of ``path`` once it is written, i.e. there and the same size 0.1 s apart
    (pictures are drawn off the service's loop, later under load): waits up to
    ``timeout_s``, then fails naming the file."""
    loop = asyncio.get_running_loop()
    deadline, size = loop.time() + timeout_s, -1
    while True:
        now = path.stat().st_size if path.exists() else -1
        if now > 0 and now == size:
            return now
        if loop.time() > deadline:
            raise AssertionError(f"{path} not drawn within {timeout_s} s")
        size = now
        await asyncio.sleep(0.1)


def test_the_last_episode_gets_its_picture_when_its_closing_update_comes_too_late(
        run, tmp_path):
    # picture_every 0 (the evaluation's setting) draws at the episode's end only; the runner
    # may stop the service before the closing update of its last episode arrives
    async def main():
        node = await open_node()
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, picture_every=0,
                                              describe=False)
        try:
            await pub.put(update("e1", 0, OBJECTS, full=True))
            await next_graph(graphs, step=0)
            await pub.put(update("e1", 1, [], done=True))
            await next_graph(graphs, step=1)
            first = tmp_path / "hsg" / "e1" / "graph.png"
            assert await drawn(first) > 10_000            # drawn at its end, as before
            await pub.put(update("e2", 0, OBJECTS, full=True))
            await next_graph(graphs, step=0)
            await asyncio.sleep(0.2)
            assert not (tmp_path / "hsg" / "e2" / "graph.png").exists()
        finally:
            await hsg.stop()
            await node.close()
        assert (tmp_path / "hsg" / "e2" / "graph.png").stat().st_size > 10_000
    run(main(), timeout_s=60)


def test_picture_series_writes_one_picture_per_rebuild(run, tmp_path):
    # hsg.picture_series=true: graph_{step}.png at every rebuild, even with the
    # evaluation's picture_every 0; graph.png stays the newest
    async def main():
        node = await open_node()
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, picture_every=0, update_every=2,
                                              picture_series=True, describe=False, embed=False)
        try:
            for step in range(4):
                await pub.put(update("e1", step, OBJECTS if step == 0 else [],
                                     full=step == 0, done=step == 3))
                if step != 1:                     # rebuilds at 0, 2 (every 2) and the end
                    await next_graph(graphs, step=step)
            await asyncio.sleep(0.5)
        finally:
            await hsg.stop()
            await node.close()
        folder = tmp_path / "hsg" / "e1"
        assert sorted(p.name for p in folder.glob("graph*.png")) == [
            "graph.png", "graph_0000.png", "graph_0002.png", "graph_0003.png"]
        assert (folder / "graph.png").read_bytes() == (folder / "graph_0003.png").read_bytes()
    run(main(), timeout_s=60)
    with pytest.raises(ValueError, match="picture_series"):
        HsgConfig(picture=False, picture_series=True)


def test_map_updates_in_a_graph_out_then_captions_and_summaries(run, tmp_path):
    async def main():
        node = await open_node()
        gateway = GatewayService(GatewayConfig(robot=node.robot, cache_path=""))
        await start_service(gateway, node)
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, update_every=5, recording=True)
        try:
            await pub.put(update("e1", 0, OBJECTS, full=True))
            graph = await next_graph(graphs, step=0)
            layers = {layer: [n for n in graph.nodes if n.layer == layer]
                      for layer in ("object", "zone", "region")}
            assert len(layers["object"]) == 8 and layers["zone"] and layers["region"]
            # The wall splits the house: no zone holds objects of both rooms.
            for zone in layers["zone"]:
                xs = {OBJECTS[i - 1].centroid_xyz_m[0] < 5.0 for i in zone.object_ids}
                assert len(xs) == 1, zone
            assert {e.kind for e in graph.edges} == {"intra", "inter"}
            raster = graph.zone_raster.to_numpy()
            assert raster.shape == (50, 100) and (raster >= 0).sum() > 1000
            # The snapshot waited for its captions and summaries (describe_wait_s): the
            # first publication already carries them.
            described = graph
            zones = [n for n in described.nodes if n.layer == "zone"]
            assert all(z.description_source == "offline" for z in zones)
            assert described.version == 1 and described.step == 0
            regions = [n for n in described.nodes if n.layer == "region"]
            assert any("bed" in r.description for r in regions)
            snap = await node.request(channel("hsg.snapshot"), m.SceneGraphRequest(), 5)
            assert snap.version >= described.version
            # Steps 1-4 fold in; step 5 rebuilds.
            for step in range(1, 6):
                await pub.put(update("e1", step, []))
            later = await next_graph(graphs, step=5)
            assert {n.id for n in later.nodes if n.layer == "zone"} == {z.id for z in zones}
            await asyncio.sleep(0.5)
            assert (tmp_path / "hsg" / "e1" / "graph.png").stat().st_size > 10_000
            assert (tmp_path / "hsg" / "e1" / "graph.rrd").stat().st_size > 1_000
        finally:
            await hsg.stop()
            await gateway.stop()
            await node.close()
    run(main())


def test_a_gateway_that_never_answers_does_not_delay_the_graph(run, tmp_path):
    class Silent:
        async def __call__(self, _request):
            await asyncio.sleep(60)

    async def main():
        node = await open_node()
        silent = Silent()
        for name in ("embed", "caption", "summarize"):
            node.serve(channel(f"vlm_gateway.{name}"), silent, concurrency=8)
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, embed_wait_s=0.5,
                                              describe_wait_s=0.5)
        try:
            start = time.monotonic()
            await pub.put(update("e2", 0, OBJECTS, full=True))
            graph = await next_graph(graphs, step=0)
            # 0.5 s of embedding wait and 0.5 s of description wait at most
            assert time.monotonic() - start < 2.5
            assert hsg.node.counters.get("hsg.descriptions_late", 0) >= 1
            assert hsg.node.counters.get("hsg.embeddings_late", 0) == 1  # irregular events
            zones = [n for n in graph.nodes if n.layer == "zone"]
            assert zones and all(z.description_source == "composed" for z in zones)
            assert all(z.description.startswith("zone with") for z in zones)
            assert hsg.describer.pending  # captions asked for, still waiting on the gateway
        finally:
            await hsg.stop()
            await node.close()
    run(main())


def test_a_restarted_service_resumes_the_episode_with_the_same_ids(run, tmp_path):
    async def main():
        node = await open_node()
        hsg, task, graphs, pub = await start_hsg(node, tmp_path, embed=False, describe=False)
        try:
            await pub.put(update("e3", 0, OBJECTS, full=True))
            first = await next_graph(graphs, step=0)
            task.cancel()
            await hsg.stop()
            again = HsgService(HsgConfig(robot=node.robot, state_dir=str(tmp_path / "hsg"),
                                         embed=False, describe=False, update_every=1))
            again._start_episode("e3")
            assert again.latest is not None and again.latest.version == first.version
            state = again.builder
            assert state.matchers["zone"].previous  # ids of the last update are known
            assert set(state.matchers["zone"].previous) == {
                n.id for n in first.nodes if n.layer == "zone"}
        finally:
            await node.close()
    run(main())


def test_corrupt_map_updates_are_counted_and_skipped_and_the_rpc_answers_typed_errors(run,
                                                                                    tmp_path):
    async def main():
        node = await open_node()
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, embed=False, describe=False,
                                              picture=False)
        try:
            with pytest.raises(RpcError) as err:
                await node.request(channel("hsg.snapshot"), m.SceneGraphRequest(), 5)
            assert err.value.code is m.ErrorCode.NOT_FOUND
            key = channel("hsg.snapshot").key(node.robot)
            ok, data = await node.request_raw(key, b"\x93garbage", 5.0)
            assert not ok and b"bad_request" in data
            bad = msgspec.structs.replace(update("e4", 0, OBJECTS, full=True), occupancy=(
                m.CompressedArray(dtype="uint8", shape=[100, 200], codec="zlib",
                                  data=b"not zlib")))
            await pub.put(bad)
            await node.put_raw(channel("mapper.update").key(node.robot), b"\x00\x01junk")
            await pub.put(update("e4", 1, OBJECTS, full=True, done=True))
            graph = await next_graph(graphs, step=1)
            assert graph.episode_uid == "e4" and graph.nodes
            info = await node.request(channel("hsg.info"), m.InfoRequest(), 5)
            assert info.counters["hsg.rejected"] == 1
            assert info.counters["mapper.update.malformed"] == 1
        finally:
            await hsg.stop()
            await node.close()
    run(main())


def test_an_unreadable_state_file_starts_the_episode_afresh(tmp_path):
    folder = tmp_path / "hsg" / "e5"
    folder.mkdir(parents=True)
    (folder / "state.msgpack").write_bytes(b"\x81\xa5graph\x07 not a state")
    service = HsgService(HsgConfig(state_dir=str(tmp_path / "hsg")))
    service._start_episode("e5")
    assert service.latest is None and service.builder.version == 0


def test_a_new_run_of_an_episode_uid_does_not_resume_an_old_state(run, tmp_path):
    """Episode uids repeat across sim runs; step 0 starts afresh, step > 0 resumes."""
    async def main():
        node = await open_node()
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, embed=False, describe=False,
                                              picture=False)
        try:
            await pub.put(update("e6", 0, OBJECTS, full=True))
            first = await next_graph(graphs, step=0)
            fresh = HsgService(HsgConfig(robot=node.robot, state_dir=str(tmp_path / "hsg")))
            fresh._start_episode("e6", resume=False)
            assert fresh.latest is None
            fresh._start_episode("e6", resume=True)
            assert fresh.latest is not None and fresh.latest.version == first.version
        finally:
            await hsg.stop()
            await node.close()
    run(main())


def test_with_no_describe_wait_the_graph_goes_out_first_and_again_once_described(run, tmp_path):
    async def main():
        node = await open_node()
        gateway = GatewayService(GatewayConfig(robot=node.robot, cache_path=""))
        await start_service(gateway, node)
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, update_every=5,
                                              describe_wait_s=0.0)
        try:
            await pub.put(update("e1", 0, OBJECTS, full=True))
            graph = await next_graph(graphs, step=0)
            assert graph.version == 1
            assert any(n.description_source == "composed" for n in graph.nodes
                       if n.layer == "zone")
            described = await next_graph(graphs, described=True)
            assert described.version > graph.version and described.step == 0
        finally:
            await hsg.stop()
            await gateway.stop()
            await node.close()
    run(main())


class _SlowGateway:
    """caption, summarize and embed, each answering after ``delay_s`` with fixed texts."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s

    def serve(self, node) -> None:
        for name, handler in (("caption", self.caption), ("summarize", self.summarize),
                              ("embed", self.embed)):
            node.serve(channel(f"vlm_gateway.{name}"), handler, concurrency=8)

    @staticmethod
    def meta() -> m.AnswerMeta:
        return m.AnswerMeta(backend="slow", model="slow", latency_ms=0.0, cached=False)

    async def caption(self, request: m.CaptionRequest) -> m.CaptionReply:
        await asyncio.sleep(self.delay_s)
        return m.CaptionReply(text="a slow zone", meta=self.meta())

    async def summarize(self, request: m.SummarizeRequest) -> m.SummarizeReply:
        await asyncio.sleep(self.delay_s)
        return m.SummarizeReply(text="a slow region", meta=self.meta())

    async def embed(self, request: m.EmbedRequest) -> m.EmbedReply:
        from hsgnav.contracts.arrays import NDArray
        await asyncio.sleep(self.delay_s)
        vectors = np.ones((len(request.texts), 8), np.float32) / np.sqrt(8)
        return m.EmbedReply(vectors=NDArray.from_numpy(vectors), meta=self.meta())


def test_with_an_answer_latency_nothing_waits_and_answers_land_k_steps_later(run, tmp_path):
    """answer_latency_steps 10, a rebuild every 5 steps, a gateway that takes 1 s: the
    step-0 graph goes out at once with composed descriptions, the step-5 one has none of
    the answers yet, and the step-10 one has them all (the rebuild waits for them there,
    counted), with one publication per rebuild."""
    async def main():
        node = await open_node()
        _SlowGateway(1.0).serve(node)
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, update_every=5,
                                              answer_latency_steps=10)
        try:
            start = time.monotonic()
            await pub.put(update("e3", 0, OBJECTS, full=True))
            first = await next_graph(graphs, step=0)
            assert time.monotonic() - start < 0.9 and first.version == 1
            for step in range(1, 6):
                await pub.put(update("e3", step, []))
            fifth = await next_graph(graphs, step=5)
            for step in range(6, 11):
                await pub.put(update("e3", step, []))
            tenth = await next_graph(graphs, step=10, timeout_s=15)
            for graph in (first, fifth):
                assert all(n.description_source == "composed" for n in graph.nodes
                           if n.layer in ("zone", "region"))
            assert [fifth.version, tenth.version] == [2, 3]
            zones = [n for n in tenth.nodes if n.layer == "zone"]
            assert zones and all(z.description == "a slow zone" for z in zones)
            assert hsg.node.counters["hsg.answer_waits"] >= 1
            # the episode's waits go out with its graphs (the planner reports them)
            assert (first.answer_waits, tenth.answer_waits) == (
                0, hsg.node.counters["hsg.answer_waits"])
            assert hsg.node.counters.get("hsg.descriptions_late", 0) == 0
        finally:
            await hsg.stop()
            await node.close()
    run(main())


class _CountingGateway(_SlowGateway):
    """A :class:`_SlowGateway` that records the texts of every ``embed`` it answers."""

    def __init__(self, delay_s: float) -> None:
        super().__init__(delay_s)
        self.embedded: list[str] = []

    async def embed(self, request: m.EmbedRequest) -> m.EmbedReply:
        self.embedded.extend(request.texts)
        return await super().embed(request)


def test_what_the_gateway_said_is_asked_again_in_the_next_episode(run, tmp_path):
    """Session 26: object embeddings kept from an earlier episode landed at once in the
    next, where a fresh service waited k steps for them, so an episode's graphs depended on
    the episodes its pipeline ran before. The second episode asks for them again."""
    async def main():
        node = await open_node()
        gateway = _CountingGateway(0.05)
        gateway.serve(node)
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, update_every=2,
                                              answer_latency_steps=2, describe=False)
        try:
            for step in range(3):
                await pub.put(update("e1", step, OBJECTS if step == 0 else [],
                                     full=step == 0))
            await next_graph(graphs, step=2)
            first = sorted(gateway.embedded)
            assert first and len(first) == len(set(first))
            await pub.put(update("e2", 0, OBJECTS, full=True))
            await next_graph(graphs, step=0)
            deadline = time.monotonic() + 5.0
            while len(gateway.embedded) < 2 * len(first) and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            assert sorted(gateway.embedded[len(first):]) == first
        finally:
            await hsg.stop()
            await node.close()
    run(main())


def test_an_episode_uid_that_is_not_a_plain_name_never_becomes_a_path(run, tmp_path):
    """issue 26: a crafted uid ("../x") is rejected and counted, nothing is written outside
    state_dir, and the running episode goes on."""
    from hsgnav.paths import child_dir

    for bad in ("../evil", "a/b", ".hidden", "", "x" * 200, "a..b"):
        with pytest.raises(ValueError, match="episode_uid"):
            child_dir(tmp_path, bad)
    assert child_dir(tmp_path, "hallway_0000_ep001.3") == tmp_path / "hallway_0000_ep001.3"

    async def main():
        node = await open_node()
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, describe=False, embed=False)
        try:
            await pub.put(update("e7", 0, OBJECTS, full=True))
            await next_graph(graphs, step=0)
            await pub.put(update("../../evil", 0, OBJECTS, full=True))
            for _ in range(100):
                if hsg.node.counters.get("hsg.rejected"):
                    break
                await asyncio.sleep(0.05)
            assert hsg.node.counters["hsg.rejected"] == 1
            assert hsg.map.episode_uid == "e7"
            assert not (tmp_path.parent / "evil").exists()
            assert sorted(p.name for p in (tmp_path / "hsg").iterdir()) == ["e7"]
        finally:
            await hsg.stop()
            await node.close()
    run(main())


def test_a_map_update_that_breaks_the_builder_is_dropped_and_the_service_goes_on(run,
                                                                                 tmp_path):
    """issue 26: a 0 x 0 grid raised a TypeError deep in the GVD and killed the service;
    now the contract refuses it on arrival (counted as malformed), and whatever else
    breaks the builder is caught per message (``hsg.failed``)."""
    async def main():
        node = await open_node()
        hsg, _, graphs, pub = await start_hsg(node, tmp_path, describe=False, embed=False)
        try:
            empty = msgspec.structs.replace(
                update("e8", 0, OBJECTS, full=True),
                occupancy=m.CompressedArray.from_numpy(np.zeros((0, 0), np.uint8)))
            await pub.put(empty)
            for _ in range(100):
                if hsg.node.counters.get("mapper.update.malformed"):
                    break
                await asyncio.sleep(0.05)
            assert hsg.node.counters["mapper.update.malformed"] == 1
            await pub.put(update("e9", 0, OBJECTS, full=True))
            assert (await next_graph(graphs, step=0)).episode_uid == "e9"
        finally:
            await hsg.stop()
            await node.close()
    run(main())


def test_recording_without_rerun_is_refused_when_the_configuration_loads(monkeypatch):
    """issue 27: hsg.recording=true without rerun-sdk killed hsg at its first episode."""
    import importlib.util

    import pytest

    from hsgnav.runtime.config import ConfigError, load_config
    from services.hsg.service import HsgConfig

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rerun" else real(name, *a))
    with pytest.raises(ConfigError, match="recording: needs the rerun-sdk package"):
        load_config(HsgConfig, "hsg", environ={"HSGNAV_HSG__RECORDING": "true"})
    assert load_config(HsgConfig, "hsg", environ={}).recording is False
