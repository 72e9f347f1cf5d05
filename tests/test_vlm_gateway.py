"""The gateway service over an in-process Zenoh session: every procedure with the offline
backend, the answer cache (also across processes), deadlines, the bounded queue, typed
errors, statistics."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from hsgnav.contracts import messages as m
from hsgnav.contracts.registry import channel
from hsgnav.gateway_client import GatewayClient
from hsgnav.runtime.node import RpcError
from hsgnav.runtime.service import start_service
from services.vlm_gateway.backends.base import PROCEDURES, FrameScore, Verdict
from services.vlm_gateway.cache import AnswerCache
from services.vlm_gateway.service import Gateway, GatewayConfig, GatewayService
from tests.conftest import open_node

BATHROOM = "a bathroom area with a white sink, a bathtub and a towel rack"
KITCHEN = "a kitchen area with a refrigerator, an oven and a counter"


class SlowBackend:
    """Answers everything after ``delay_s``; counts its calls."""

    name = "offline"
    model = "slow"
    procedures = frozenset(PROCEDURES)

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self.calls = 0

    async def _wait(self) -> None:
        self.calls += 1
        await asyncio.sleep(self.delay_s)

    async def caption(self, request, deadline):
        await self._wait()
        return f"caption {self.calls}"

    async def summarize(self, request, deadline):
        await self._wait()
        return "summary"

    async def prior(self, request, deadline):
        await self._wait()
        return [m.PriorScore(id=c.id, score=0.5) for c in request.candidates]

    async def verify(self, request, deadline):
        await self._wait()
        return Verdict(match=True, confidence=0.5, reason="slow")

    async def embed(self, texts, deadline):
        await self._wait()
        return np.ones((len(texts), 4), np.float32) / 2

    async def frame_score(self, request, deadline):
        await self._wait()
        return FrameScore(score=0.5, reason="slow")

    def state(self):
        return "closed"

    async def aclose(self):
        pass


async def start_gateway(node, tmp_path=None, backends=None, **keys):
    config = GatewayConfig(robot=node.robot,
                           cache_path=str(tmp_path / "cache.sqlite") if tmp_path else "",
                           **keys)
    service = GatewayService(config, backends)
    await start_service(service, node)
    return service


def test_every_procedure_answers_with_the_offline_backend(run, tmp_path):
    async def main():
        node = await open_node()
        service = await start_gateway(node, tmp_path)
        client = GatewayClient(node, deadline_s=5.0)
        try:
            cap = await client.caption(objects=[
                m.ObjectBrief(label="toilet", color_name="white", centroid_xy_m=(1.0, 1.0)),
                m.ObjectBrief(label="sink", centroid_xy_m=(1.5, 1.0))])
            assert "toilet" in cap.text and "sink" in cap.text
            assert cap.meta.backend == "offline" and not cap.meta.cached
            assert cap.meta.latency_ms >= 0

            summary = await client.summarize([cap.text, "a shower and a towel rack"])
            assert "bathroom" in summary.text

            prior = await client.prior("toilet", {"r1": KITCHEN, "r2": BATHROOM, "r3": ""})
            scores = {s.id: s.score for s in prior.scores}
            assert [s.id for s in prior.scores] == ["r1", "r2", "r3"]
            assert scores["r2"] > scores["r1"] and all(0 <= v <= 1 for v in scores.values())
            assert all(s.reason for s in prior.scores)

            yes = await client.verify("the white toilet", "a white toilet next to a sink")
            no = await client.verify("the white toilet", "a black sofa")
            assert yes.match and not no.match and 0 <= no.confidence <= 1

            vectors, meta = await client.embed(["toilet", "bathroom", "kitchen"])
            assert vectors.shape[0] == 3 and meta.backend == "offline"
            assert np.allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-5)
            assert vectors[0] @ vectors[1] > vectors[0] @ vectors[2]

            stats = await client.stats()
            assert stats.routes == {p: "offline" for p in PROCEDURES}
            assert stats.procedures["prior"].answered == 1
            assert stats.backends == {"offline": "closed"}
            info = await node.request(channel("vlm_gateway.info"), m.InfoRequest(), 5)
            assert info.counters["vlm.caption.answered"] == 1
        finally:
            await service.stop()
            await node.close()
    run(main())


def test_a_repeated_request_is_served_from_the_cache_with_the_same_answer(run, tmp_path):
    async def main():
        node = await open_node()
        slow = SlowBackend(0.05)
        service = await start_gateway(node, tmp_path, backends={"offline": slow})
        client = GatewayClient(node, deadline_s=5.0)
        try:
            first = await client.caption(context="zone 1")
            second = await client.caption(context="zone 1")
            assert (first.text, first.meta.cached) == ("caption 1", False)
            assert (second.text, second.meta.cached) == ("caption 1", True)
            assert slow.calls == 1
            # Another deadline is the same request: the deadline is not part of the key.
            third = await client.caption(context="zone 1", deadline_s=2.0)
            assert third.meta.cached and slow.calls == 1
            # Embeddings are cached per text: only the new text goes to the backend.
            await client.embed(["a", "b"])
            vectors, meta = await client.embed(["b", "c"])
            assert slow.calls == 3 and not meta.cached and vectors.shape == (2, 4)
            _, meta = await client.embed(["c", "a"])
            assert meta.cached and slow.calls == 3
            stats = await client.stats()
            assert stats.procedures["caption"].cache_hits == 2
            assert 0 < stats.cache_hit_rate < 1 and stats.cache_entries == 4
        finally:
            await service.stop()
            await node.close()
    run(main())


FRESH_PROCESS = textwrap.dedent("""
    import asyncio, sys
    from hsgnav.contracts import messages as m
    from services.vlm_gateway.service import Gateway, GatewayConfig

    async def main():
        gw = Gateway(GatewayConfig(cache_path=sys.argv[1]))
        reply = await gw.prior(m.PriorRequest(target="bed", candidates=[
            m.PriorCandidate(id="a", description="a bedroom with a nightstand"),
            m.PriorCandidate(id="b", description="a kitchen with an oven")]))
        await gw.close()
        print(reply.meta.cached, *[f"{s.id}={s.score!r}" for s in reply.scores])

    asyncio.run(main())
""")


def test_a_fresh_process_reading_the_cache_file_answers_identically(tmp_path):
    path = str(tmp_path / "shared.sqlite")
    runs = [subprocess.run([sys.executable, "-c", FRESH_PROCESS, path], capture_output=True,
                           text=True, timeout=60, check=True).stdout.split()
            for _ in range(2)]
    assert runs[0][0] == "False" and runs[1][0] == "True"
    assert runs[0][1:] == runs[1][1:] and len(runs[0]) == 3


def test_a_slow_backend_ends_in_a_timeout_within_the_deadline_and_serving_goes_on(run):
    async def main():
        node = await open_node()
        slow = SlowBackend(5.0)
        service = await start_gateway(node, backends={"offline": slow})
        client = GatewayClient(node)
        try:
            start = time.monotonic()
            with pytest.raises(RpcError) as err:
                await client.summarize(["x"], deadline_s=0.3)
            elapsed = time.monotonic() - start
            assert err.value.code is m.ErrorCode.TIMEOUT and elapsed < 1.0
            slow.delay_s = 0.0
            assert (await client.summarize(["y"], deadline_s=2.0)).text == "summary"
            stats = await client.stats()
            assert stats.procedures["summarize"].errors == {"timeout": 1}
        finally:
            await service.stop()
            await node.close()
    run(main())


def test_a_full_queue_answers_overloaded_at_once_and_queued_requests_meet_deadlines(run):
    async def main():
        node = await open_node()
        slow = SlowBackend(0.4)
        service = await start_gateway(node, backends={"offline": slow}, max_queue=2)
        client = GatewayClient(node)
        try:
            async def one(i):
                start = time.monotonic()
                try:
                    await client.caption(context=f"zone {i}", deadline_s=3.0)
                    return "ok", time.monotonic() - start
                except RpcError as exc:
                    return exc.code.value, time.monotonic() - start

            results = await asyncio.gather(*(one(i) for i in range(6)))
            outcomes = sorted(r for r, _ in results)
            # One in flight and two queued are answered; three are refused at once.
            assert outcomes == ["ok"] * 3 + ["overloaded"] * 3
            assert all(t < 0.35 for r, t in results if r == "overloaded")
            assert all(t < 3.0 for r, t in results if r == "ok")
            stats = await client.stats()
            assert stats.procedures["caption"].errors == {"overloaded": 3}
            assert stats.queue_depth == 0 and stats.in_flight == 0
        finally:
            await service.stop()
            await node.close()
    run(main())


def test_queued_requests_past_their_deadline_time_out_rather_than_wait(run):
    async def main():
        node = await open_node()
        slow = SlowBackend(1.0)
        service = await start_gateway(node, backends={"offline": slow})
        client = GatewayClient(node)
        try:
            first = asyncio.ensure_future(client.caption(context="a", deadline_s=3.0))
            await asyncio.sleep(0.05)
            start = time.monotonic()
            with pytest.raises(RpcError) as err:
                await client.caption(context="b", deadline_s=0.3)  # waits behind "a"
            assert err.value.code is m.ErrorCode.TIMEOUT
            assert time.monotonic() - start < 0.8
            assert (await first).text == "caption 1"
        finally:
            await service.stop()
            await node.close()
    run(main())


def test_malformed_and_invalid_requests_get_typed_errors(run):
    async def main():
        node = await open_node()
        service = await start_gateway(node)
        try:
            for procedure in PROCEDURES:
                key = channel(f"vlm_gateway.{procedure}").key(node.robot)
                ok, data = await node.request_raw(key, b"\xc1\x00garbage", 5.0)
                assert not ok and b"bad_request" in data
            with pytest.raises(RpcError) as err:
                await node.request(channel("vlm_gateway.embed"), m.EmbedRequest(texts=[]), 5)
            assert err.value.code is m.ErrorCode.BAD_REQUEST and err.value.field == "texts"
            with pytest.raises(RpcError) as err:
                await node.request(channel("vlm_gateway.prior"), m.PriorRequest(
                    target="bed", candidates=[m.PriorCandidate(id="a", description=""),
                                              m.PriorCandidate(id="a", description="")]), 5)
            assert err.value.code is m.ErrorCode.BAD_REQUEST
            assert err.value.field == "candidates"
            reply = await GatewayClient(node).prior("bed", {"a": "a bedroom"})
            assert reply.scores[0].id == "a"  # still serving
        finally:
            await service.stop()
            await node.close()
    run(main())


def test_routes_are_checked_against_what_backends_offer():
    with pytest.raises(ValueError, match="routes: unknown procedure 'chat'"):
        GatewayConfig(routes={"chat": "offline"})
    with pytest.raises(ValueError, match="routes.embed: must be one of"):
        GatewayConfig(routes={"embed": "clip"})
    with pytest.raises(ValueError, match="routes.caption: backend 'minilm' does not offer"):
        Gateway(GatewayConfig(cache_path="", routes={"caption": "minilm"}))


def test_a_corrupt_cache_entry_is_a_counted_miss(tmp_path):
    cache = AnswerCache(tmp_path / "c.sqlite")
    cache.put("k", "caption", "offline", "m", "text")
    assert cache.get("k", str) == "text"
    cache.put("k", "caption", "offline", "m", 12)  # the wrong type for a caption
    assert cache.get("k", str) is None and cache.corrupt == 1
    cache.close()
    reopened = AnswerCache(tmp_path / "c.sqlite")
    assert len(reopened) == 1
    reopened.close()


def test_a_cache_file_that_is_no_database_is_moved_aside_and_a_fresh_one_starts(tmp_path):
    """issue 26: a corrupt SQLite file stopped the gateway at start."""
    path = tmp_path / "c.sqlite"
    path.write_bytes(b"SQLite format 3\x00" + b"\x13" * 4000)     # a header, then garbage
    cache = AnswerCache(path)
    assert cache.moved_aside is not None and cache.moved_aside.read_bytes().startswith(
        b"SQLite format 3")
    assert cache.get("k", str) is None
    cache.put("k", "caption", "offline", "m", "text")
    assert cache.get("k", str) == "text" and len(cache) == 1
    cache.close()
    again = AnswerCache(path)                                        # sound now: kept
    assert again.moved_aside is None and again.get("k", str) == "text"
    again.close()
    text = tmp_path / "t.sqlite"
    text.write_text("not a database at all")
    assert AnswerCache(text).moved_aside is not None


NO_ORACLE = textwrap.dedent("""
    import asyncio, sys
    from hsgnav.contracts import messages as m
    from services.vlm_gateway.service import Gateway, GatewayConfig

    async def main():
        gw = Gateway(GatewayConfig(cache_path=""))
        await gw.prior(m.PriorRequest(target="bed", candidates=[
            m.PriorCandidate(id="a", description="a bedroom")]))
        await gw.caption(m.CaptionRequest(objects=[m.ObjectBrief(label="sofa")]))
        await gw.close()

    asyncio.run(main())
    leaked = sorted(n for n in sys.modules if n.startswith(("hsgnav.scene", "services.sim")))
    print(leaked)
""")


def test_the_gateway_never_loads_the_house_generator_or_the_sim():
    """The offline knowledge is written from general knowledge, not from the generator's
    catalogue (that would make every prior an oracle)."""
    out = subprocess.run([sys.executable, "-c", NO_ORACLE], capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert out == "[]"
    root = Path(__file__).resolve().parents[1] / "services" / "vlm_gateway"
    for path in root.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "hsgnav.scene" not in text and "catalogue" not in text, path


def test_the_default_backend_falls_back_to_offline_for_what_it_lacks(run):
    async def main():
        gw = Gateway(GatewayConfig(cache_path="", backend="openai"))
        assert gw.routes["embed"] == "offline" and gw.routes["prior"] == "openai"
        reply = await gw.embed(m.EmbedRequest(texts=["sofa"]))
        assert reply.meta.backend == "offline"
        await gw.close()
    run(main())


def test_server_faults_reach_callers_as_typed_errors_within_deadlines_over_zenoh(run):
    """The openai backend behind the service, against the fake server on 127.0.0.1: every
    fault ends in a typed error before the caller's deadline, and the next request works."""
    from services.vlm_gateway.backends.openai import OpenAISettings
    from tests.fake_openai import FakeOpenAI, Fault

    async def main():
        with FakeOpenAI() as server:
            node = await open_node()
            settings = OpenAISettings(base_url=server.base_url, model="fake-vl", max_retries=2,
                                      backoff_base_s=0.05, backoff_max_s=0.1,
                                      read_timeout_s=5.0, breaker_failures=50)
            service = await start_gateway(node, backend="openai", openai=settings)
            client = GatewayClient(node, deadline_s=2.0)

            async def fails_with(code, *faults, deadline_s=2.0):
                server.script(*faults)
                start = time.monotonic()
                with pytest.raises(RpcError) as err:
                    await client.summarize([f"zone {time.monotonic()}"], deadline_s=deadline_s)
                assert err.value.code is code, err.value
                assert time.monotonic() - start < deadline_s + 0.3
                reply = await client.summarize([f"after {time.monotonic()}"])  # still serving
                assert reply.text and reply.meta.backend == "openai"

            try:
                loading = Fault.status(503, body={"error": "model is loading"})
                await fails_with(m.ErrorCode.BACKEND_UNAVAILABLE, loading, loading, loading)
                await fails_with(m.ErrorCode.TIMEOUT, Fault.delay(3.0), deadline_s=0.5)
                await fails_with(m.ErrorCode.INVALID_ANSWER, Fault.invalid_json())
                await fails_with(m.ErrorCode.BAD_REQUEST, Fault.status(400))
                server.script(Fault.status(429, retry_after="0.2"))
                ok = await client.summarize(["after a 429"])
                assert ok.meta.backend == "openai" and not ok.meta.cached
                server.script(Fault.content('{"scores": [{"id": "a", "score": 1.7}]}'))
                prior = await client.prior("bed", {"a": "a bedroom"})  # repaired once
                assert 0 <= prior.scores[0].score <= 1
                stats = await client.stats()
                errors = stats.procedures["summarize"].errors
                assert errors == {"backend_unavailable": 1, "timeout": 1,
                                  "invalid_answer": 1, "bad_request": 1}
                assert stats.backends["openai"] == "closed"
            finally:
                await service.stop()
                await node.close()
    run(main())
