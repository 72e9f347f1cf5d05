"""TextInstanceNav at the gateway (issue 25): ``parse_goal`` (offline grammar, openai
against the fake server), ``verify`` from what the agent observed, the prior of an
instance text, and the cache."""

from __future__ import annotations

import asyncio
import json
import time

import pytest

from hsgnav.contracts import messages as m
from hsgnav.contracts.messages import ErrorCode, Goal, GoalRelation, ObjectBrief
from hsgnav.gateway_client import GatewayClient
from services.vlm_gateway.backends.goal_prompts import GOAL_SCHEMA_NAME, observed_lines
from services.vlm_gateway.backends.offline import OfflineBackend
from services.vlm_gateway.backends.openai import OpenAISettings
from services.vlm_gateway.backends.openai_answers import AnswerError, check_goal_answer
from services.vlm_gateway.backends.openai_prompts import verify_messages
from services.vlm_gateway.errors import GatewayError
from services.vlm_gateway.goal_parse import parse_goal
from services.vlm_gateway.goal_words import GoalWords, default_words
from services.vlm_gateway.knowledge import DEFAULT_PATH, Knowledge
from services.vlm_gateway.service import Gateway, GatewayConfig
from tests.conftest import open_node
from tests.fake_openai import FakeOpenAI, Fault
from tests.test_vlm_gateway import start_gateway

EXAMPLE = "the small blue armchair next to the bookshelf in the study"


@pytest.fixture(scope="module")
def words() -> GoalWords:
    return default_words()


@pytest.fixture(scope="module")
def backend() -> OfflineBackend:
    return OfflineBackend()


def later() -> float:
    return time.monotonic() + 30.0


def near(category: str) -> GoalRelation:
    return GoalRelation(kind="near", category=category)


# --- parse_goal, offline -----------------------------------------------------------------


def test_parse_the_issue_example(words):
    goal = parse_goal(words, EXAMPLE)
    assert goal.category == "armchair"
    assert goal.attributes == {"color": "blue", "size": "small"}
    assert goal.relations == [near("bookshelf")]
    assert goal.room == "office"                  # "study" is the knowledge's office
    assert goal.text == EXAMPLE
    kept = parse_goal(words, EXAMPLE, "chair")    # the request's category wins, verbatim
    assert kept.category == "chair" and kept.attributes == goal.attributes
    assert kept.relations == goal.relations and kept.room == "office"


@pytest.mark.parametrize(("text", "category", "attributes", "relations", "room"), [
    ("the grey couch by the door", "sofa", {"color": "gray"},
     [GoalRelation(kind="beside_door")], ""),
    ("the tall black tv beside the entrance", "tv_monitor", {"color": "black", "size": "tall"},
     [GoalRelation(kind="beside_door")], ""),
    ("a lamp on top of the nightstand to the left of the bed", "lamp", {},
     [GoalRelation(kind="on", category="nightstand"),
      GoalRelation(kind="left_of", category="bed")], ""),
    ("the chair to the right of the desk in the living room", "chair", {},
     [GoalRelation(kind="right_of", category="desk")], "living_room"),
    ("a round glass coffee table in front of the couches", "coffee_table",
     {"material": "glass", "shape": "round"}, [near("sofa")], ""),
    ("the armchair that is blue, near the sofa and the lamp", "armchair", {"color": "blue"},
     [near("sofa"), near("lamp")], ""),
    ("the shoes below the bench in the entryway", "shoe", {},
     [GoalRelation(kind="under", category="bench")], "entryway"),
    ("the bedroom lamp", "lamp", {}, [], "bedroom"),
])
def test_parse_synonyms_relations_doors_and_rooms(words, text, category, attributes,
                                                  relations, room):
    goal = parse_goal(words, text)
    assert (goal.category, goal.attributes, goal.relations, goal.room) == (
        category, attributes, relations, room)


def test_unknown_words_degrade_gracefully(words):
    wooden = parse_goal(words, "a wooden table under the window")
    assert (wooden.category, wooden.attributes) == ("table", {"material": "wood"})
    assert wooden.relations == [GoalRelation(kind="under", category="window")]
    quaint = parse_goal(words, "the quaint teak desk beneath the ornate skylight")
    assert quaint.category == "desk" and quaint.attributes == {"material": "wood"}
    assert quaint.relations == []                 # a relation to nothing known is dropped
    across = parse_goal(words, "the chair across from the desk")
    assert across.relations == []                 # "opposite" is no goal relation
    iron = parse_goal(words, "a wrought iron bed in the guest room")
    assert (iron.category, iron.attributes, iron.room) == ("bed", {"material": "metal"},
                                                           "bedroom")
    first = parse_goal(words, "the armchair and the red sofa")
    assert first.category == "armchair" and first.attributes == {}


def test_a_garbled_text_is_the_request_category_or_a_bad_request(words, run):
    assert parse_goal(words, "zxq blorp!!", "chair") == Goal(category="chair",
                                                             text="zxq blorp!!")
    assert parse_goal(words, "next to the desk", "chair").relations == [near("desk")]
    with pytest.raises(GatewayError) as err:
        parse_goal(words, "zxq blorp!!")
    assert err.value.code is ErrorCode.BAD_REQUEST and err.value.field == "category"
    with pytest.raises(ValueError, match="text"):
        m.ParseGoalRequest(text="  ").validate()

    async def main():
        gw = Gateway(GatewayConfig(cache_path=""))
        try:
            with pytest.raises(GatewayError) as failed:
                await gw.parse_goal(m.ParseGoalRequest(text="zxq blorp"))
            assert failed.value.code is ErrorCode.BAD_REQUEST
            assert gw.stats["parse_goal"].errors == {"bad_request": 1}
        finally:
            await gw.close()
    run(main())


def test_the_vocabulary_file_is_checked(words):
    assert words.canonical("material", "Wooden") == "wood"
    assert words.canonical("color", "grey") == "gray"
    assert words.typical_size("sofa") == (2.0, 0.9, 0.85) and words.is_flat("rug")
    assert words.typical_size("plant") is None and words.is_flat("plant") is None
    for bad, field in [
        ({"attributes": {"smell": {}}}, "attributes.smell"),
        ({"attributes": {"material": {"iron": {"synonyms": []}}}},
         "attributes.material.iron.synonyms"),
        ({"object_size": {"sofa": [0.5, 0.9, 0.8]}}, "object_size.sofa"),
        ({"object_size": {"spaceship": [1, 1, 1]}}, "object_size.spaceship"),
    ]:
        raw = json.loads(DEFAULT_PATH.read_text(encoding="utf-8"))
        raw.update(bad)
        with pytest.raises(ValueError) as err:
            GoalWords(Knowledge(raw))
        assert str(err.value).startswith(field + ":"), str(err.value)


# --- parse_goal over openai, against the fake server ---------------------------------------


def openai_gateway(srv: FakeOpenAI) -> Gateway:
    return Gateway(GatewayConfig(cache_path="", backend="openai", openai=OpenAISettings(
        base_url=srv.base_url, max_retries=0)))


def test_parse_goal_over_openai(run, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)

    async def main():
        with FakeOpenAI() as srv:
            gw = openai_gateway(srv)
            try:
                reply = await gw.parse_goal(m.ParseGoalRequest(text=EXAMPLE))
                kept = await gw.parse_goal(m.ParseGoalRequest(text="the grey couch",
                                                              category="sofa"))
            finally:
                await gw.close()
            body = srv.chat_requests()[0].body
        assert reply.meta.backend == "openai"
        assert body["response_format"]["json_schema"]["name"] == GOAL_SCHEMA_NAME
        goal = reply.goal         # the fake says "study": read as the knowledge's office
        assert (goal.category, goal.attributes, goal.relations, goal.room) == (
            "armchair", {"color": "blue", "size": "small"}, [near("bookshelf")], "office")
        assert kept.goal.category == "sofa" and kept.goal.attributes == {"color": "gray"}
    run(main())


def test_an_invalid_goal_answer_is_invalid_answer_and_counted(run, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)

    async def main():
        with FakeOpenAI() as srv:
            srv.script(Fault.content("a blue armchair, I think"),
                       Fault.content('{"category": "armchair", "attributes": {"smell": "x"}}'))
            gw = openai_gateway(srv)
            try:
                with pytest.raises(GatewayError) as err:
                    await gw.parse_goal(m.ParseGoalRequest(text=EXAMPLE))
                assert err.value.code is ErrorCode.INVALID_ANSWER
                assert "smell" in err.value.message
                assert gw.stats_message().procedures["parse_goal"].errors == {
                    "invalid_answer": 1}
                assert len(srv.chat_requests()) == 2          # the answer and one repair
                again = await gw.parse_goal(m.ParseGoalRequest(text=EXAMPLE))
                assert again.goal.category == "armchair"      # errors are never cached
            finally:
                await gw.close()
    run(main())


def test_goal_answers_are_checked_and_read_through_the_vocabulary(words):
    request = m.ParseGoalRequest(text="t")
    goal = check_goal_answer({"category": "couch", "attributes": {"color": "Grey",
                              "material": "wooden", "size": ""},
                              "relations": [{"kind": "near", "category": "TV"},
                                            {"kind": "beside_door", "category": ""}],
                              "room": "the study"}, request, words)
    assert goal == Goal(category="sofa", attributes={"color": "gray", "material": "wood"},
                        relations=[near("tv_monitor"), GoalRelation(kind="beside_door")],
                        room="office", text="t")
    bare = check_goal_answer({"category": "ukulele"}, request, words)    # keys left out
    assert bare == Goal(category="ukulele", text="t")
    kept = check_goal_answer({"category": "x"}, m.ParseGoalRequest(text="t", category="chair"),
                             words)
    assert kept.category == "chair"
    for bad in ([], {"category": ""}, {"category": "bed", "relations": [{"kind": "above",
                                                                         "category": "rug"}]},
                {"category": "bed", "relations": [{"kind": "near", "category": ""}]},
                {"category": "bed", "attributes": {"color": 3}}, {"category": "bed", "room": 1}):
        with pytest.raises(AnswerError):
            check_goal_answer(bad, request, words)


def test_verify_over_openai_reads_the_parsed_goal(run, monkeypatch):
    """The fake accepts a candidate of the parsed goal's category (so that a TextNav
    evaluation against it can stop), whatever the text's last word."""
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    goal = Goal(category="tv_monitor", relations=[near("sofa")], text="the tv by the sofa")

    async def main():
        with FakeOpenAI() as srv:
            gw = openai_gateway(srv)
            try:
                replies = [await gw.verify(m.VerifyRequest(
                    target=goal.text, description=f"a black {label}", goal=goal,
                    candidate=ObjectBrief(label=label, color_name="black")))
                    for label in ("tv_monitor", "sofa")]
            finally:
                await gw.close()
        assert [r.match for r in replies] == [True, False]
        assert replies[0].meta.backend == "openai"
    run(main())


def test_the_verify_prompt_carries_the_goal_and_the_observations():
    plain = m.VerifyRequest(target="the blue sofa", description="a blue sofa")
    assert observed_lines(plain) == []
    full = m.VerifyRequest(
        target="the blue sofa", description="a blue sofa",
        goal=Goal(category="sofa", attributes={"color": "blue"}, relations=[near("lamp")],
                  room="living_room"),
        candidate=ObjectBrief(label="sofa", color_name="blue", centroid_xy_m=(2.0, 1.0),
                              size_xyz_m=(2.0, 0.9, 0.8), base_z_m=0.0),
        neighbours=[ObjectBrief(label="lamp", centroid_xy_m=(3.0, 1.0))],
        room="a living room with a sofa", viewpoint_xy_m=(0.0, 0.0))
    text = verify_messages(full)[-1]["content"]
    for fragment in ("Target instance: the blue sofa",
                     "Parsed target: category sofa; color blue; near lamp; room living_room",
                     "Observed candidate: blue sofa, 2.00 x 0.90 x 0.80 m",
                     "lamp, at (3.00, 1.00) m (1.0 m away)",
                     "as the robot described it: a living room with a sofa",
                     "sees it from (0.00, 0.00) m"):
        assert fragment in text, text


# --- verify offline from observations ------------------------------------------------------


ARMCHAIR = ObjectBrief(label="armchair", color_name="blue", centroid_xy_m=(2.0, 1.0),
                       size_xyz_m=(0.8, 0.8, 0.9), base_z_m=0.0)
SHELF_NEAR = ObjectBrief(label="bookshelf", centroid_xy_m=(2.9, 1.0),
                         size_xyz_m=(0.3, 0.8, 1.8), base_z_m=0.0)
SHELF_FAR = ObjectBrief(label="bookshelf", centroid_xy_m=(4.6, 1.0),
                        size_xyz_m=(0.3, 0.8, 1.8), base_z_m=0.0)
LAMP = ObjectBrief(label="lamp", centroid_xy_m=(2.0, 2.0))


def verify(backend: OfflineBackend, goal: Goal, candidate: ObjectBrief | None, *,
           neighbours=(), room: str = "", viewpoint=None, description: str = "an object"):
    request = m.VerifyRequest(target=goal.text or goal.category, description=description,
                              goal=goal, candidate=candidate, neighbours=list(neighbours),
                              room=room, viewpoint_xy_m=viewpoint)
    return asyncio.run(backend.verify(request, later()))


def test_verify_colour_agrees_with_near_synonyms_and_a_contradiction_rejects(backend):
    blue = Goal(category="armchair", attributes={"color": "blue"})
    assert verify(backend, blue, ARMCHAIR).match
    grey = verify(backend, Goal(category="armchair", attributes={"color": "grey"}),
                  ObjectBrief(label="armchair", color_name="gray"))
    assert grey.match and "color gray: seen gray (confirmed)" in grey.reason
    red = verify(backend, blue, ObjectBrief(label="armchair", color_name="red"),
                 neighbours=[SHELF_NEAR])
    assert not red.match and red.confidence == 0.85 and "seen red" in red.reason
    teal = verify(backend, blue, ObjectBrief(label="armchair", color_name="teal"))
    assert teal.match and "similar colour (neutral)" in teal.reason
    sofa = verify(backend, blue, ObjectBrief(label="sofa", color_name="blue"))
    assert not sofa.match and sofa.confidence == 0.9
    kind = verify(backend, Goal(category="chair"), ARMCHAIR)
    assert kind.match and "a kind of chair" in kind.reason


def test_verify_a_near_relation_satisfied_or_not(backend):
    goal = Goal(category="armchair", relations=[near("bookshelf")])
    yes = verify(backend, goal, ARMCHAIR, neighbours=[LAMP, SHELF_NEAR])
    assert yes.match and "near bookshelf: 0.4 m (confirmed)" in yes.reason
    far = verify(backend, goal, ARMCHAIR, neighbours=[LAMP, SHELF_FAR])
    assert not far.match and "(elsewhere)" in far.reason
    missing = verify(backend, goal, ARMCHAIR, neighbours=[LAMP])
    assert not missing.match and "(missing)" in missing.reason
    assert missing.confidence < far.confidence          # not seen is weaker evidence
    coloured = verify(backend, Goal(category="armchair", attributes={"color": "blue"},
                                    relations=[near("bookshelf")]), ARMCHAIR, neighbours=[LAMP])
    assert coloured.match                               # a confirmed clause outweighs it
    # ... unless the agent looks at the candidate from up close and no bookshelf is mapped
    close = verify(backend, Goal(category="armchair", attributes={"color": "blue"},
                                 relations=[near("bookshelf")]), ARMCHAIR, neighbours=[LAMP],
                   viewpoint=(3.0, 1.0))
    assert not close.match and "(absent)" in close.reason
    afar = verify(backend, Goal(category="armchair", attributes={"color": "blue"},
                                relations=[near("bookshelf")]), ARMCHAIR, neighbours=[LAMP],
                  viewpoint=(6.0, 1.0))
    assert afar.match and "(missing)" in afar.reason


def test_unobservable_clauses_neither_confirm_nor_reject(backend):
    bare = verify(backend, Goal(category="armchair"), ARMCHAIR)
    goal = Goal(category="armchair", attributes={"material": "leather", "shape": "l_shaped"},
                relations=[GoalRelation(kind="beside_door")], room="study")
    unseen = verify(backend, goal, ObjectBrief(label="armchair"))
    assert unseen.match and unseen.confidence == bare.confidence == 0.65
    assert unseen.reason.count("(neutral)") == 4
    plant = verify(backend, Goal(category="plant", attributes={"size": "small"}),
                   ObjectBrief(label="plant", size_xyz_m=(0.3, 0.3, 0.4)))
    assert plant.confidence == 0.65 and "no typical size" in plant.reason


@pytest.mark.parametrize(("attributes", "extent", "expected"), [
    ({"size": "small"}, (0.6, 0.65, 0.75), "confirmed"),
    ({"size": "small"}, (1.2, 1.1, 1.2), "contradicted"),
    ({"size": "large"}, (1.1, 1.0, 1.1), "confirmed"),
    ({"size": "large"}, (0.5, 0.5, 0.6), "contradicted"),
    ({"size": "tall"}, (0.8, 0.8, 0.9), "neutral"),
    ({"shape": "square"}, (0.8, 0.8, 0.9), "suggested"),
    ({"shape": "rectangular"}, (0.8, 0.8, 0.9), "contradicted"),
])
def test_verify_size_and_shape_from_the_measured_extent(backend, attributes, extent, expected):
    candidate = ObjectBrief(label="armchair", centroid_xy_m=(0.0, 0.0), size_xyz_m=extent)
    verdict = verify(backend, Goal(category="armchair", attributes=attributes), candidate)
    if expected == "contradicted":
        assert not verdict.match and verdict.confidence == 0.85
    else:
        assert verdict.match and f"({expected})" in verdict.reason


def test_verify_on_under_and_sides(backend):
    lamp = ObjectBrief(label="lamp", centroid_xy_m=(1.0, 1.0), size_xyz_m=(0.3, 0.3, 0.5),
                       base_z_m=0.58)
    stand = ObjectBrief(label="nightstand", centroid_xy_m=(1.0, 1.05),
                        size_xyz_m=(0.5, 0.4, 0.58), base_z_m=0.0)
    on = Goal(category="lamp", relations=[GoalRelation(kind="on", category="nightstand")])
    assert verify(backend, on, lamp, neighbours=[stand]).match
    floor = ObjectBrief(label="lamp", centroid_xy_m=(1.0, 1.0), size_xyz_m=(0.4, 0.4, 1.6),
                        base_z_m=0.0)
    standing = verify(backend, on, floor, neighbours=[stand])
    assert not standing.match and "stands on the floor" in standing.reason
    under = Goal(category="lamp", relations=[GoalRelation(kind="under", category="nightstand")])
    assert not verify(backend, under, lamp, neighbours=[stand]).match    # it rests on it
    chair = ObjectBrief(label="chair", centroid_xy_m=(2.0, 1.0))
    sofa = ObjectBrief(label="sofa", centroid_xy_m=(2.0, -0.5))
    left = Goal(category="chair", relations=[GoalRelation(kind="left_of", category="sofa")])
    right = Goal(category="chair", relations=[GoalRelation(kind="right_of", category="sofa")])
    assert verify(backend, left, chair, neighbours=[sofa], viewpoint=(0.0, 0.0)).match
    assert not verify(backend, right, chair, neighbours=[sofa], viewpoint=(0.0, 0.0)).match
    behind = verify(backend, right, chair, neighbours=[sofa], viewpoint=(4.0, 2.0))
    assert behind.match                                 # seen from the other side
    no_view = verify(backend, right, chair, neighbours=[sofa])
    assert no_view.match and "no viewpoint (neutral)" in no_view.reason


def test_verify_the_room_hint_against_the_room_description(backend):
    goal = Goal(category="armchair", room="office")
    named = verify(backend, goal, ARMCHAIR, room="an office with a desk and a bookshelf")
    other = verify(backend, goal, ARMCHAIR, room="a bedroom with a bed and a wardrobe")
    objects = verify(backend, goal, ARMCHAIR, room="an area with a desk and a bookshelf")
    assert named.match and objects.match and not other.match
    assert named.confidence > objects.confidence > 0.65
    assert "described as bedroom" in other.reason


def test_without_goal_or_candidate_verify_behaves_as_before(backend):
    old = m.VerifyRequest(target="the blue armchair", description="a red armchair")
    goal = Goal(category="armchair", attributes={"color": "blue"})
    for request in (m.VerifyRequest(target=old.target, description=old.description, goal=goal),
                    m.VerifyRequest(target=old.target, description=old.description,
                                    candidate=ARMCHAIR)):
        assert asyncio.run(backend.verify(request, later())) == asyncio.run(
            backend.verify(old, later()))


# --- the prior of an instance text ---------------------------------------------------------

DESCRIPTIONS = {
    "bath": "a bathroom area with a sink, a mirror and a towel rack",
    "kitchen": "a kitchen area with a sink, an oven and a refrigerator",
    "study": "an office area with a desk, a bookshelf and a chair",
    "living": "a living room with a sofa, a coffee table and a tv",
    "mention": "a blue armchair next to a bookshelf",
    "empty": "",
    "next": "a room next to a bedroom with a bed and a wardrobe",
}
# scores of the offline prior recorded before issue 25's instance prior (commit fa012ae)
RECORDED = {
    "armchair": [0.02, 0.02, 0.8, 0.8108, 0.94, 0.1056, 0.0894],
    "toilet": [0.85, 0.079, 0.02, 0.02, 0.0205, 0.0717, 0.1796],
    "tv_monitor": [0.0202, 0.1, 0.6887, 0.94, 0.6356, 0.1667, 0.1135],
    "a bed": [0.0201, 0.02, 0.0666, 0.0207, 0.1957, 0.1183, 0.0597],
    "couch": [0.02, 0.02, 0.1546, 0.94, 0.6312, 0.1067, 0.097],
    "potted plant": [0.2499, 0.3499, 0.3968, 0.6976, 0.4772, 0.225, 0.2581],
    "chair": [0.0204, 0.4998, 0.94, 0.3995, 0.94, 0.2194, 0.1561],
}


def prior(backend: OfflineBackend, target: str, descriptions: dict[str, str]
          ) -> dict[str, m.PriorScore]:
    candidates = [m.PriorCandidate(id=k, description=v) for k, v in descriptions.items()]
    scores = asyncio.run(backend.prior(m.PriorRequest(target=target, candidates=candidates),
                                       later()))
    return {s.id: s for s in scores}


@pytest.mark.parametrize("target", list(RECORDED))
def test_a_bare_category_prior_is_unchanged(backend, target):
    got = prior(backend, target, DESCRIPTIONS)
    assert [got[k].score for k in DESCRIPTIONS] == RECORDED[target]


def test_an_instance_prior_is_raised_by_its_room_and_relations(backend):
    rooms = {
        "study_shelf": "an office area with a desk and a bookshelf",
        "study": "an office area with a desk",
        "living_shelf": "a living room with a sofa and a bookshelf",
        "living": "a living room with a sofa",
        "seen_study": "an office with a blue armchair",
        "seen_bedroom": "a bedroom with a blue armchair",
        "next": "a room next to a living room with a sofa and a bookshelf",
    }
    full = prior(backend, EXAMPLE, rooms)
    no_relation = prior(backend, "the blue armchair in the study", rooms)
    # p = 1 - (1 - p0)(1 - b_rel) where the room is not named: b_rel = 0.4 for the bookshelf
    p0 = no_relation["living_shelf"].score
    assert full["living_shelf"].score == pytest.approx(1 - (1 - p0) * 0.6, abs=1e-4)
    assert "bookshelf here (+0.4)" in full["living_shelf"].reason
    assert full["living"].score == no_relation["living"].score          # nothing to raise
    assert full["next"].score == no_relation["next"].score              # not that room's
    assert full["study_shelf"].score >= full["study"].score > full["living_shelf"].score
    assert full["study_shelf"].score <= 0.85                            # inferred stays below
    assert full["seen_study"].score > full["seen_bedroom"].score >= 0.94
    bare = prior(backend, "armchair", rooms)
    assert full["study"].score > bare["study"].score


# --- the cache -----------------------------------------------------------------------------


def test_a_second_identical_parse_goal_is_a_cache_hit(run, tmp_path):
    async def main():
        node = await open_node()
        service = await start_gateway(node, tmp_path)
        client = GatewayClient(node, deadline_s=5.0)
        try:
            first = await client.parse_goal(EXAMPLE)
            second = await client.parse_goal(EXAMPLE)
            other = await client.parse_goal(EXAMPLE, "armchair")
            assert not first.meta.cached and second.meta.cached and not other.meta.cached
            assert second.goal == first.goal and first.goal.room == "office"
            stats = (await client.stats()).procedures["parse_goal"]
            assert (stats.requests, stats.answered, stats.cache_hits) == (3, 3, 1)
        finally:
            await service.stop()
            await node.close()
    run(main())


def test_the_viewpoint_of_left_and_right_is_no_relation_to_a_door(words):
    goal = parse_goal(words, "the white toilet to the right of the bookshelf as seen from "
                      "the door")
    assert goal.category == "toilet" and goal.attributes == {"color": "white"}
    assert [(r.kind, r.category) for r in goal.relations] == [("right_of", "bookshelf")]
    assert goal.text.endswith("as seen from the door")


def test_a_shade_is_kept_and_checked_against_the_measured_lightness(words, backend):
    goal = parse_goal(words, "the dark green plant next to the lamp")
    assert goal.attributes == {"color": "dark green"}
    assert parse_goal(words, "the pale blue bed").attributes == {"color": "light blue"}
    from services.vlm_gateway.backends.observed import lightness
    assert lightness((1.0, 1.0, 1.0)) == pytest.approx(100.0, abs=0.01)
    assert lightness((0.0, 0.0, 0.0)) == pytest.approx(0.0, abs=0.01)
    plant = Goal(category="plant", attributes={"color": "light green"})
    pale = ObjectBrief(label="plant", color_name="green", color_rgb=(0.6, 0.85, 0.6))
    deep = ObjectBrief(label="plant", color_name="green", color_rgb=(0.1, 0.3, 0.1))
    unmeasured = ObjectBrief(label="plant", color_name="green")
    assert verify(backend, plant, pale).match and "(confirmed)" in verify(
        backend, plant, pale).reason
    dark = verify(backend, plant, deep)
    assert not dark.match and "L* " in dark.reason                # green, but dark
    assert verify(backend, plant, unmeasured).match                # hue only: suggested
    red = ObjectBrief(label="plant", color_name="red", color_rgb=(0.9, 0.6, 0.6))
    assert not verify(backend, plant, red).match                   # the hue decides first
