"""The gateway's offline backend and its commonsense knowledge (no network, deterministic)."""

from __future__ import annotations

import asyncio
import copy
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from hsgnav.contracts.messages import (
    CaptionRequest,
    ErrorCode,
    ObjectBrief,
    PriorCandidate,
    PriorRequest,
    SummarizeRequest,
    VerifyRequest,
)
from services.vlm_gateway.backends.base import PROCEDURES
from services.vlm_gateway.backends.offline import NO_OBJECTS, OfflineBackend
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.knowledge import DEFAULT_PATH, Knowledge, ObjectRef, Related

DETECTOR_LABELS = (
    "armchair bathtub bed bench bookshelf cabinet chair clock coat_rack coffee_table counter "
    "desk dining_table dishwasher dresser dryer fireplace kitchen_island lamp laundry_basket "
    "microwave mirror nightstand oven piano picture plant refrigerator shoe_rack shower "
    "side_table sink sofa stool toilet towel_rack trash_can tv_monitor tv_stand wardrobe "
    "washing_machine"
).split()
MAPPER_COLORS = "red orange yellow green teal blue purple pink brown beige white gray black".split()


@pytest.fixture(scope="module")
def kn() -> Knowledge:
    return Knowledge.load()


@pytest.fixture(scope="module")
def backend() -> OfflineBackend:
    return OfflineBackend()


def later() -> float:
    return time.monotonic() + 30.0


def prior(backend: OfflineBackend, target: str, descriptions: dict[str, str]) -> dict[str, float]:
    candidates = [PriorCandidate(id=k, description=v) for k, v in descriptions.items()]
    scores = asyncio.run(backend.prior(PriorRequest(target=target, candidates=candidates), later()))
    return {s.id: s.score for s in scores}


def caption(backend: OfflineBackend, *objects: ObjectBrief, **kwargs: object) -> str:
    return asyncio.run(backend.caption(CaptionRequest(objects=list(objects), **kwargs), later()))


def verify(backend: OfflineBackend, target: str, description: str):
    return asyncio.run(
        backend.verify(VerifyRequest(target=target, description=description), later())
    )


# --- the knowledge file ----------------------------------------------------------------------


def test_knowledge_file_covers_the_vocabularies(kn: Knowledge) -> None:
    data = json.loads(DEFAULT_PATH.read_text(encoding="utf-8"))
    assert data["format"] == "hsgnav-commonsense/1"
    assert "commonsense" in data["source"]
    assert set(DETECTOR_LABELS) <= set(kn.objects)
    assert set(MAPPER_COLORS) <= set(kn.colors)
    for room in ("living_room", "kitchen", "dining_room", "bedroom", "bathroom", "office",
                 "hallway", "laundry", "garage", "closet", "entryway", "staircase"):
        assert room in kn.rooms
    assert 90 <= len(kn.objects) <= 150
    pairs = {frozenset((a, b)) for a in kn.objects for b in kn.neighbours(a)}
    assert len(pairs) >= 80
    assert kn.typicality("toilet", "bathroom") > 0.9
    assert kn.typicality("toilet", "kitchen") == kn.floor
    assert kn.near("toilet", "sink") == kn.near("sink", "toilet") > 0.5


def _raw() -> dict:
    return json.loads(DEFAULT_PATH.read_text(encoding="utf-8"))


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["object_room"]["toilet"].update(bathroom=1.7), "object_room.toilet.bathroom"),
        (lambda d: d["object_room"]["toilet"].update(bathrom=0.5), "object_room.toilet.bathrom"),
        (lambda d: d["object_room"].update(tolet={"bathroom": 0.5}), "object_room.tolet"),
        (lambda d: d["object_room"].pop("sofa"), "object_room.sofa"),
        (lambda d: d["object_object"]["toilet"].update(sink=-0.1), "object_object.toilet.sink"),
        (lambda d: d["object_object"]["toilet"].update(sofaa=0.3), "object_object.toilet.sofaa"),
        (lambda d: d["object_object"].update(towel_rack={"toilet": 0.3}),
         "object_object.towel_rack.toilet"),
        (lambda d: d["objects"]["sofa"]["synonyms"].append("fridge"), "objects.sofa.synonyms"),
        (lambda d: d["objects"]["sofa"].update(kind_of="settee"), "objects.sofa.kind_of"),
        (lambda d: d["colors"]["red"]["near"].append("vermilion"), "colors.red.near"),
        (lambda d: d.update(format="other/2"), "format"),
        (lambda d: d.update(typicality_floor=0), "typicality_floor"),
        (lambda d: d["rooms"].update({"Living Room": {"synonyms": []}}), "rooms.Living Room"),
        (lambda d: d["room_room"]["kitchen"].update(pantry=1.2), "room_room.kitchen.pantry"),
        (lambda d: d["room_room"]["kitchen"].update(pantri=0.5), "room_room.kitchen.pantri"),
        (lambda d: d["room_room"]["kitchen"].update(kitchen=0.5), "room_room.kitchen.kitchen"),
        (lambda d: d["room_room"].update(pantry={"kitchen": 0.5}), "room_room.pantry.kitchen"),
        (lambda d: d["room_room"].update(cellar={"kitchen": 0.5}), "room_room.cellar"),
    ],
)
def test_invalid_knowledge_names_the_field(mutate, field: str) -> None:
    data = copy.deepcopy(_raw())
    mutate(data)
    with pytest.raises(ValueError) as err:
        Knowledge(data)
    assert str(err.value).startswith(field + ":"), str(err.value)


def test_load_from_path_and_bad_json(tmp_path) -> None:
    good = tmp_path / "k.json"
    good.write_text(json.dumps(_raw()), encoding="utf-8")
    assert Knowledge.load(good).objects == Knowledge.load().objects
    assert Knowledge.load() is Knowledge.load()
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    with pytest.raises(ValueError, match="not valid JSON"):
        Knowledge.load(bad)


# --- parsing ---------------------------------------------------------------------------------


def test_parse_prefers_the_longest_phrase(kn: Knowledge) -> None:
    assert dict(kn.parse("a coffee table and a table").objects) == {"coffee_table": 1, "table": 1}
    assert dict(kn.parse("the tv stand").objects) == {"tv_stand": 1}
    assert dict(kn.parse("a microwave oven").objects) == {"microwave": 1}
    assert dict(kn.parse("kitchen sink").objects) == {"sink": 1}
    assert kn.parse("kitchen sink").rooms == {}
    p = kn.parse("the living room")
    assert dict(p.rooms) == {"living_room": 1} and not p.objects
    assert dict(kn.parse("toilet room").rooms) == {"bathroom": 1}
    assert dict(kn.parse("a toilet").objects) == {"toilet": 1}


def test_parse_synonyms_plurals_and_underscored_labels(kn: Knowledge) -> None:
    assert dict(kn.parse("a couch, a fridge and a flat-screen TV").objects) == {
        "sofa": 1, "refrigerator": 1, "tv_monitor": 1,
    }
    assert dict(kn.parse("2 chairs").objects) == {"chair": 2}
    assert dict(kn.parse("chairs").objects) == {"chair": 2}
    assert dict(kn.parse("shelves and bookshelves").objects) == {"shelf": 2, "bookshelf": 2}
    assert dict(kn.parse("three benches, two libraries").objects) == {"bench": 3}
    assert dict(kn.parse("two libraries").rooms) == {"office": 1}
    assert dict(kn.parse("potted plants").objects) == {"plant": 2}
    for label in DETECTOR_LABELS:
        assert kn.canonical_object(label) == label
        assert dict(kn.parse(label).objects) == {label: 1}
    assert kn.canonical_object("shower_caddy") is None
    assert kn.canonical_color("grey") == "gray" and kn.canonical_color("cream") == "beige"
    assert dict(kn.parse("the family room, the study and the corridor").rooms) == {
        "living_room": 1, "office": 1, "hallway": 1,
    }
    assert dict(kn.parse("Kid's room").rooms) == {"kids_room": 1}


def test_parse_target_structure(kn: Knowledge) -> None:
    p = kn.parse("the blue armchair next to the bookshelf in the living room")
    assert p.head == ObjectRef("armchair", "blue")
    assert p.related == (Related("near", ObjectRef("bookshelf", None)),)
    assert p.room == "living_room"
    assert kn.parse("a light grey couch").head == ObjectRef("sofa", "gray")
    assert kn.parse("chair").head == ObjectRef("chair", None)
    q = kn.parse("the lamp on the white nightstand near the bed in the bedroom")
    assert q.related == (
        Related("on", ObjectRef("nightstand", "white")),
        Related("near", ObjectRef("bed", None)),
    )
    assert q.room == "bedroom"
    assert kn.parse("a red, the chair").head == ObjectRef("chair", None)


def test_room_posterior(kn: Knowledge) -> None:
    post = kn.room_posterior(["toilet", "sink"])
    assert max(post, key=post.get) == "bathroom"
    assert sum(post.values()) == pytest.approx(1.0)
    kitchen = kn.room_posterior(["oven", "refrigerator"])
    assert max(kitchen, key=kitchen.get) == "kitchen"
    named = kn.room_posterior(["toilet"], ["kitchen"])
    assert max(named, key=named.get) == "kitchen"
    uniform = kn.room_posterior([])
    assert len(set(uniform.values())) == 1


def test_next_room_posterior(kn: Knowledge) -> None:
    """A door of a kitchen opens onto a dining room or a pantry more often than onto a
    bathroom; of a bedroom onto a bathroom more often than of a kitchen; it sums to 1, and
    without room_room every room is as likely next door."""
    kitchen = kn.next_room_posterior(kn.room_posterior([], ["kitchen"]))
    bedroom = kn.next_room_posterior(kn.room_posterior([], ["bedroom"]))
    assert sum(kitchen.values()) == pytest.approx(1.0)
    assert kitchen["dining_room"] > kitchen["pantry"] > kitchen["bathroom"]
    assert bedroom["bathroom"] > kitchen["bathroom"]
    data = copy.deepcopy(_raw())
    del data["room_room"]
    flat = Knowledge(data).next_room_posterior(kn.room_posterior([], ["kitchen"]))
    assert len({round(v, 9) for v in flat.values()}) == 1


# --- caption and summarize -------------------------------------------------------------------


def test_caption_names_room_and_objects_and_parses_back(backend: OfflineBackend) -> None:
    kn = backend.knowledge
    text = caption(
        backend,
        ObjectBrief(label="toilet", color_name="white", centroid_xy_m=(0.0, 0.0)),
        ObjectBrief(label="sink", centroid_xy_m=(0.8, 0.0)),
        ObjectBrief(label="towel_rack", centroid_xy_m=(4.0, 0.0)),
    )
    assert text.startswith("a bathroom area with")
    assert "next to" in text
    p = kn.parse(text)
    assert dict(p.objects) == {"toilet": 1, "sink": 1, "towel_rack": 1}
    assert p.room == "bathroom"
    assert "white toilet" in text
    for label in DETECTOR_LABELS:
        for n in (1, 3):
            t = caption(backend, *[ObjectBrief(label=label, color_name="grey")] * n)
            assert dict(kn.parse(t).objects) == {label: n}, t
            assert dict(kn.parse(t).colors) == {"gray": 1}, t


def test_caption_fallbacks_and_limits(backend: OfflineBackend) -> None:
    text = caption(backend, ObjectBrief(label="chair"), ObjectBrief(label="ukulele"))
    assert text.startswith("an area with") and "ukulele" in text
    assert caption(backend, image_jpeg=b"\xff\xd8") == NO_OBJECTS
    assert caption(backend, context="the kitchen") == "a kitchen area"
    assert caption(backend, context="zone 7") == NO_OBJECTS
    many = [ObjectBrief(label=label) for label in ("sofa", "coffee_table", "tv_monitor",
                                                   "plant", "picture", "lamp", "armchair")]
    short = caption(backend, *many, max_words=9)
    assert len(short.split()) <= 9
    assert backend.knowledge.parse(short).room == "living_room"
    assert caption(backend, *many) == caption(backend, *many)
    assert len(caption(backend, *many, max_words=2).split()) == 2


def test_summary_parses_back_to_its_room(backend: OfflineBackend) -> None:
    texts = [
        "a kitchen area with a refrigerator and an oven",
        "an area with a sink and 2 chairs",
        "a white microwave",
    ]
    text = asyncio.run(backend.summarize(SummarizeRequest(texts=texts), later()))
    p = backend.knowledge.parse(text)
    assert text.startswith("a kitchen with")
    assert p.room == "kitchen"
    assert dict(p.objects) == {"refrigerator": 1, "oven": 1, "sink": 1, "chair": 2,
                               "microwave": 1}
    assert p.colors == {"white": 1}
    bath = asyncio.run(backend.summarize(
        SummarizeRequest(texts=["a toilet and a sink", "a bathtub"], max_words=6), later()
    ))
    assert len(bath.split()) <= 6 and backend.knowledge.parse(bath).room == "bathroom"
    none = asyncio.run(backend.summarize(SummarizeRequest(texts=["blurry"]), later()))
    assert none == NO_OBJECTS


# --- prior -----------------------------------------------------------------------------------


DESCRIPTIONS = {
    "bath": "a bathroom area with a sink, a mirror and a towel rack",
    "kitchen": "a kitchen area with a sink, an oven and a refrigerator",
    "bed": "a bedroom area with a nightstand and a lamp",
    "empty": "",
    "living": "a sofa, a coffee table and a tv",
    "mentions": "a white toilet next to a sink",
}


def test_prior_prefers_the_typical_room(backend: OfflineBackend) -> None:
    toilet = prior(backend, "toilet", DESCRIPTIONS)
    assert toilet["bath"] > toilet["kitchen"]
    assert toilet["bath"] > toilet["bed"] and toilet["bath"] > toilet["living"]
    assert toilet["mentions"] >= 0.9
    bed = prior(backend, "bed", DESCRIPTIONS)
    assert bed["bed"] == max(v for k, v in bed.items() if k != "mentions")
    assert bed["bed"] > bed["kitchen"] and bed["bed"] > bed["bath"]
    fridge = prior(backend, "the fridge", DESCRIPTIONS)
    assert fridge["kitchen"] >= 0.9  # mentions the refrigerator under its own name
    for scores in (toilet, bed, fridge):
        assert all(0.0 <= s <= 1.0 for s in scores.values())


def test_prior_order_neutral_and_reasons(backend: OfflineBackend) -> None:
    candidates = [PriorCandidate(id=k, description=v) for k, v in DESCRIPTIONS.items()]
    scores = asyncio.run(
        backend.prior(PriorRequest(target="toilet", candidates=candidates[::-1]), later())
    )
    assert [s.id for s in scores] == list(DESCRIPTIONS)[::-1]
    by_id = {s.id: s for s in scores}
    assert "bathroom" in by_id["bath"].reason and "toilet" in by_id["bath"].reason
    kn = backend.knowledge
    assert by_id["empty"].score == pytest.approx(kn.mean_typicality("toilet"), abs=1e-4)
    unknown = prior(backend, "a ukulele", DESCRIPTIONS)
    assert set(unknown.values()) == {0.5}


def test_prior_uses_colour_and_stated_room(backend: OfflineBackend) -> None:
    white = prior(backend, "the white toilet", {"w": "a white toilet", "b": "a black toilet"})
    assert white["w"] > white["b"] >= 0.9
    towel = prior(backend, "the towel in the kitchen", DESCRIPTIONS)
    assert towel["kitchen"] > towel["bath"]
    room = prior(backend, "the kitchen", DESCRIPTIONS)
    assert room["kitchen"] >= 0.9 and room["bath"] < 0.5
    generic = prior(backend, "dining table", {"t": "a table and 4 chairs", "x": "a bathtub"})
    assert 0.5 < generic["t"] < 0.9 and generic["t"] > generic["x"]


def test_prior_of_a_room_next_to_a_region(backend: OfflineBackend) -> None:
    """What the planner asks for the space past a region's frontiers: a toilet is likelier
    next to a bedroom (an en-suite) than next to a kitchen, and likelier there than in the
    bedroom itself; what the region holds is not next door (no mention score)."""
    got = prior(backend, "toilet", {
        "bedroom": "a bedroom with a bed and a wardrobe",
        "next_bedroom": "a room next to a bedroom with a bed and a wardrobe",
        "next_kitchen": "a room next to a kitchen with a stove and a refrigerator",
        "next_bathroom": "a room next to a bathroom with a toilet and a sink",
    })
    assert got["next_bedroom"] > got["next_kitchen"]
    assert got["next_bedroom"] > got["bedroom"]
    assert got["next_bathroom"] < 0.5


def test_prior_is_fast(backend: OfflineBackend) -> None:
    kn = backend.knowledge
    names = list(kn.objects)
    candidates = [
        PriorCandidate(
            id=str(i),
            description="a room with " + ", ".join(
                f"a {kn.display(names[(i * 7 + j) % len(names)])}" for j in range(5)
            ),
        )
        for i in range(50)
    ]
    request = PriorRequest(target="the white toilet next to the sink", candidates=candidates)
    asyncio.run(backend.prior(request, later()))
    loop = asyncio.new_event_loop()
    try:
        start = time.perf_counter()
        for _ in range(10):
            loop.run_until_complete(backend.prior(request, later()))
        elapsed_ms = (time.perf_counter() - start) * 100
    finally:
        loop.close()
    assert elapsed_ms < 20  # typically ~1.5 ms; generous for loaded CI machines


# --- verify ----------------------------------------------------------------------------------


def test_verify_category_and_colour(backend: OfflineBackend) -> None:
    ok = verify(backend, "the blue armchair", "a blue armchair")
    assert ok.match and ok.confidence > 0.8
    assert verify(backend, "chair", "a chair").match
    assert verify(backend, "couch", "a sofa").match
    wrong_colour = verify(backend, "the blue armchair", "a red armchair")
    assert not wrong_colour.match and "red" in wrong_colour.reason
    wrong_kind = verify(backend, "toilet", "a white sink")
    assert not wrong_kind.match and wrong_kind.confidence >= 0.8
    unstated = verify(backend, "the blue armchair", "an armchair")
    assert unstated.match and unstated.confidence < ok.confidence
    assert verify(backend, "table", "a dining table").match
    assert not verify(backend, "coffee table", "a side table").match


def test_verify_relations_and_room(backend: OfflineBackend) -> None:
    target = "the chair next to the desk"
    with_desk = verify(backend, target, "a chair next to a desk")
    alone = verify(backend, target, "a chair")
    assert with_desk.match and alone.match
    assert with_desk.confidence > alone.confidence
    full = "the blue armchair next to the bookshelf in the living room"
    best = verify(backend, full, "a blue armchair beside a bookshelf in the lounge")
    other_room = verify(backend, full, "a blue armchair in the bedroom")
    assert best.match and other_room.match
    assert best.confidence > other_room.confidence
    nothing = verify(backend, "chair", "something blurry")
    assert not nothing.match and "image" in nothing.reason
    for v in (with_desk, alone, best, other_room, nothing):
        assert 0.0 <= v.confidence <= 1.0


# --- embed -----------------------------------------------------------------------------------


def test_embed_geometry_and_determinism(backend: OfflineBackend) -> None:
    texts = ["toilet", "bathroom", "kitchen", "fridge", "bedroom", "toilet", "", "ukulele"]
    vectors = asyncio.run(backend.embed(texts, later()))
    assert vectors.dtype == np.float32 and vectors.shape == (len(texts), backend.dim)
    norms = np.linalg.norm(vectors, axis=1)
    assert np.allclose(norms[[0, 1, 2, 3, 4, 5, 7]], 1.0, atol=1e-5) and norms[6] == 0
    toilet, bathroom, kitchen, fridge, bedroom = vectors[:5]
    assert toilet @ bathroom > toilet @ kitchen
    assert fridge @ kitchen > fridge @ bedroom
    assert np.array_equal(vectors[0], vectors[5])
    assert vectors[7] @ vectors[0] == pytest.approx(0.0)
    again = asyncio.run(backend.embed(texts, later()))
    assert np.array_equal(vectors, again)


def test_embed_is_the_same_in_another_process(backend: OfflineBackend) -> None:
    code = (
        "import asyncio, time, sys\n"
        "from services.vlm_gateway.backends.offline import OfflineBackend\n"
        "v = asyncio.run(OfflineBackend().embed(['a red ukulele near the sofa'], "
        "time.monotonic() + 30))\n"
        "sys.stdout.write(v.tobytes().hex())\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        env={"PYTHONHASHSEED": "123", "PATH": ""},
        cwd=str(DEFAULT_PATH.parents[3]),
    ).stdout
    here = asyncio.run(backend.embed(["a red ukulele near the sofa"], later()))
    assert out == here.tobytes().hex()


# --- backend contract ------------------------------------------------------------------------


def test_backend_identity_and_deadline(backend: OfflineBackend) -> None:
    assert backend.name == "offline" and backend.model == "commonsense-v3"
    assert backend.procedures == frozenset(PROCEDURES)
    assert backend.state() == "closed"
    asyncio.run(backend.aclose())
    past = time.monotonic() - 1.0
    calls = [
        backend.caption(CaptionRequest(context="kitchen"), past),
        backend.summarize(SummarizeRequest(texts=["a sink"]), past),
        backend.prior(PriorRequest(target="sink", candidates=[]), past),
        backend.verify(VerifyRequest(target="sink", description="a sink"), past),
        backend.embed(["sink"], past),
    ]
    for call in calls:
        with pytest.raises(GatewayError) as err:
            asyncio.run(call)
        assert err.value.code == ErrorCode.TIMEOUT
