"""The paper's agent chooses where to explore on the scene graph (Alg. 1): with a prior
that favours the target's room, it heads for that room's frontiers, where the nearest
frontier agent would take the nearest one."""

from __future__ import annotations

import asyncio
import time

import msgspec
import pytest

from hsgnav.contracts import messages as m
from services.hsg.graph import HsgBuilder
from services.hsg.service import graph_message, object_view
from services.planner import graph_choice
from services.planner.agent import Task
from services.planner.follower import FollowerSettings, FrontierFollower
from services.planner.graph_choice import GraphChoiceSettings
from services.planner.graph_view import GraphView
from services.planner.greedy_agent import GraphGreedy, GreedySettings
from services.planner.hsg_agent import Hsg, HsgSettings
from services.planner.map_state import MapState
from services.vlm_gateway.backends.offline import OfflineBackend
from tests.test_hsg_service import OBJECTS, two_rooms, update
from tests.test_planner_fbe import fbe_agent


def frontier(i: int, x: float, y: float, ig: int = 800) -> m.Frontier:
    return m.Frontier(id=i, centroid_xy_m=(x, y), viewpoint_xy_m=(x, y), size_cells=20,
                      info_gain_cells=ig)


SETTLED = FollowerSettings(initial_spin_steps=0)


def hsg_agent(target: str, hsg: HsgSettings | None = None,
              graph: GraphChoiceSettings | None = None) -> FrontierFollower:
    agent = FrontierFollower(Hsg(hsg, graph), SETTLED)
    agent.reset(Task(target))
    return agent


def greedy_agent(target: str, greedy: GreedySettings | None = None) -> FrontierFollower:
    agent = FrontierFollower(GraphGreedy(greedy), SETTLED)
    agent.reset(Task(target))
    return agent


def setup(target: str, pose_x: float = 4.0, hsg: HsgSettings | None = None,
          choice: GraphChoiceSettings | None = None):
    # The bedroom objects are left of the wall (x < 5 m), the living room's right of it.
    msg = msgspec.structs.replace(
        update("e", 20, OBJECTS, full=True), pose=m.Pose(x_m=pose_x, y_m=2.5, yaw_rad=0.0),
        frontiers=[frontier(1, 4.5, 4.5), frontier(2, 6.0, 4.5), frontier(3, 9.0, 4.5)])
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    graph = HsgBuilder().update(two_rooms(), (0.0, 0.0), 0.05,
                                [object_view(o) for o in OBJECTS], step=20)
    view = GraphView(graph_message("e", graph, 1, 0.0, 0))
    agent = hsg_agent(target, hsg, choice)
    agent.knowledge.set_graph(view)
    missing = agent.knowledge.descriptions()
    reply = asyncio.run(OfflineBackend().prior(m.PriorRequest(
        target=target, candidates=[m.PriorCandidate(id=k, description=v)
                                   for k, v in missing.items()]), time.monotonic() + 10))
    agent.knowledge.land({s.id: (missing[s.id], s.score) for s in reply})
    return agent, state


def test_the_agent_heads_for_the_room_the_prior_favours():
    agent, state = setup("armchair", pose_x=4.0)   # agent in the bedroom, by the door
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.chooser.choice is not None
    kind, node = agent.chooser.choice
    assert kind in ("visit_region", "visit_zone")
    chosen = agent.m.frontier_id
    assert chosen in (2, 3)          # a frontier of the living room, where armchairs are
    fbe = fbe_agent("armchair", SETTLED)
    fbe.act(state)
    assert fbe.m.frontier_id == 1    # the nearest frontier, in the bedroom
    assert agent.summary()["choices"] == {kind: 1}


def test_a_node_whose_new_description_is_not_scored_yet_keeps_its_last_prior():
    """Issue 24: answers land k steps after the asking; a zone whose description has just
    changed keeps the prior of its last one meanwhile (not FALLBACK_PRIOR), and is asked
    again. The hsg agent decides as it would with the new priors in."""
    from services.planner.belief import FALLBACK_PRIOR

    agent, state = setup("armchair", pose_x=4.0)
    knowledge = agent.knowledge
    living = frontier(2, 6.0, 4.5)
    value = knowledge.frontier_value(living)
    assert value != FALLBACK_PRIOR
    decision = agent.act(state)
    choice, frontier_id = agent.chooser.choice, agent.m.frontier_id
    # every description changed: none scored, each node's last prior stands in
    knowledge.priors.clear()
    assert knowledge.frontier_value(living) == value
    assert set(knowledge.descriptions().values()) >= {
        n.description for n in knowledge.view.graph.nodes if n.layer in ("region", "zone")}
    again, _ = setup("armchair", pose_x=4.0)
    again.knowledge.priors.clear()
    assert again.act(state).reason == decision.reason
    assert (again.chooser.choice, again.m.frontier_id) == (choice, frontier_id)
    # a node never scored has the stated fallback
    assert knowledge.prior("z-never", "a zone nobody described") is None


def test_the_reference_rule_asks_the_gateway_for_an_unexplored_room():
    import pytest

    from services.planner.belief import UNEXPLORED_DESCRIPTION

    agent, state = setup("armchair", pose_x=4.0,
                         choice=GraphChoiceSettings(unexplored_prior="reference"))
    knowledge = agent.knowledge
    # setup() sent every missing description, r_u's among them, to the offline backend,
    # which recognises nothing in it and answers the armchair's mean typicality.
    reference = knowledge.priors[UNEXPLORED_DESCRIPTION]
    assert 0 < reference < 1 and knowledge.unexplored_p() == reference
    assert knowledge.descriptions() == {}
    far = frontier(9, 30.0, 30.0)                 # near no zone: valued as unexplored space
    assert knowledge.frontier_value(far) == reference
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.chooser.choice is not None
    plain, _ = setup("armchair", pose_x=4.0)      # the default rule asks for no reference
    assert (UNEXPLORED_DESCRIPTION not in plain.knowledge.priors
            and plain.knowledge.unexplored_p() is None)
    with pytest.raises(ValueError, match="unexplored_prior: must be one of"):
        GraphChoiceSettings(unexplored_prior="median")


def test_the_same_seed_gives_the_same_choice():
    first, state = setup("armchair", pose_x=6.0)
    second, state2 = setup("armchair", pose_x=6.0)
    assert first.act(state).action == second.act(state2).action
    assert (first.chooser.choice == second.chooser.choice
            and first.m.frontier_id == second.m.frontier_id)


def greedy_setup(target: str, pose_x: float, greedy: GreedySettings | None = None):
    agent, state = setup(target, pose_x=pose_x)
    other = greedy_agent(target, greedy)
    other.knowledge.set_graph(agent.knowledge.view)
    other.knowledge.priors = dict(agent.knowledge.priors)
    return other, state


def test_greedy_semantic_takes_the_frontier_of_the_highest_prior_not_the_nearest():
    greedy, state = greedy_setup("armchair", pose_x=4.0)   # in the bedroom, by the door
    values = {f.id: greedy.knowledge.frontier_value(f) for f in state.frontiers}
    assert values[2] > values[1] and values[3] > values[1]   # living room above bedroom
    decision = greedy.act(state)
    assert decision.reason == "explore"
    assert greedy.chooser.commitment.choice[0] == "visit_frontier"
    best = max(values.values())
    assert values[greedy.m.frontier_id] >= best - greedy.chooser.s.tie_margin
    assert greedy.m.frontier_id in (2, 3)
    assert greedy.summary() == {"choices": {"visit_frontier": 1}}


def test_greedy_semantic_without_priors_is_the_nearest_frontier():
    greedy, state = greedy_setup("armchair", pose_x=4.0)
    greedy.knowledge.priors.clear()           # the gateway has not answered: all fallback
    greedy.act(state)
    assert greedy.m.frontier_id == 1


def test_greedy_semantic_with_the_tour_order_takes_the_tours_first_not_the_nearest(
        monkeypatch):
    import pytest

    # Tied frontiers on a line through the agent (x = 4 m): 1 m and 10 m to its right,
    # 2 m to its left. The nearest is the 1 m one; the open tour goes left first
    # (2·2 + 10 = 14 m against 2·10 + 2 = 22 m), as hsg's local planner would.
    monkeypatch.setattr(graph_choice, "field_at", lambda state, field, xy: abs(xy[0] - 4.0))
    line = [frontier(1, 5.0, 2.5), frontier(2, 14.0, 2.5), frontier(3, 2.0, 2.5)]
    nearest, state = greedy_setup("armchair", pose_x=4.0)
    nearest.knowledge.priors.clear()          # all valued alike: all tied
    here = nearest._from_agent(state)
    assert [f.id for f in nearest.chooser.pick(state, line, here).frontiers] == [1]
    tour, _ = greedy_setup("armchair", pose_x=4.0, greedy=GreedySettings(order="tour"))
    tour.knowledge.priors.clear()
    choice = tour.chooser.pick(state, line, here)
    assert sorted(f.id for f in choice.frontiers) == [1, 2, 3]
    assert (choice.kind, choice.node) == ("visit_frontier", None)
    commitment = tour.chooser.commitment
    best, decided = commitment.next(state, line, here, tour.chooser.pick)
    assert best.id == 3 and decided and commitment.choice == ("visit_frontier", None)
    assert tour.summary() == {"choices": {"visit_frontier": 1}}
    with pytest.raises(ValueError, match="order: must be one of nearest, tour"):
        GreedySettings(order="farthest")


def test_greedy_semantic_with_the_tour_order_acts_like_hsg_on_the_unexplored_node():
    agent, state = setup("armchair", pose_x=4.0)
    tour, _ = greedy_setup("armchair", pose_x=4.0, greedy=GreedySettings(order="tour"))
    here = tour._from_agent(state)
    # its set is hsg's visit(r_u) set under unexplored=prior, and it goes where hsg would
    view = agent.knowledge.view
    assert ({f.id for f in tour.chooser.pick(state, state.frontiers, here).frontiers}
            == {f.id for f in agent.chooser._most_promising(view, state.frontiers)}
            == {2, 3})
    assert tour.act(state).reason == "explore" and tour.m.frontier_id == 2


def test_with_nothing_reachable_the_agent_falls_back_instead_of_failing():
    import numpy as np

    agent, state = setup("armchair", pose_x=4.0)
    boxed_in = np.full(state.grid.shape, np.inf)     # e.g. a false obstacle all round
    assert agent.chooser.pick(state, list(state.frontiers), boxed_in) is None
    assert agent.chooser.commitment.first_of_tour(state, list(state.frontiers),
                                                  boxed_in) is None


def test_the_agent_never_stops_while_a_frontier_is_left(monkeypatch):
    """Seen in the 240-episode run: the chosen node had no reachable frontier, the tour
    came back empty and the agent called stop at step 17 with frontiers all round."""
    agent, state = setup("armchair", pose_x=4.0)
    monkeypatch.setattr(Hsg, "choose", lambda self, state, candidates, from_agent: None)
    decision = agent.act(state)
    assert decision.action != "stop" and decision.reason == "explore"


def test_unexplored_prior_keeps_the_frontiers_of_the_best_zone_prior():
    agent, state = setup("armchair", pose_x=4.0)
    best = agent.chooser._most_promising(agent.knowledge.view, list(state.frontiers))
    values = {f.id: agent.knowledge.frontier_value(f) for f in state.frontiers}
    assert best and all(values[f.id] >= max(values.values()) - 0.02 for f in best)
    assert 1 not in {f.id for f in best}          # the bedroom's frontier scores lowest


def _field(state, far_right_m: float):
    """A distance field from the agent: 0 left of x = 5 m (the bedroom), ``far_right_m``
    right of it (the living room), as if the way round were that long."""
    import numpy as np

    xs, ys = np.broadcast_arrays(*state.grid.cell_centres())
    return np.where(xs < 5.0, 0.0, far_right_m)


def test_unexplored_lookahead_weighs_the_zone_prior_against_the_way_there():
    agent, state = setup("armchair", pose_x=4.0)
    frontiers = list(state.frontiers)
    # Everything as near: the living room's frontiers, where armchairs are.
    chosen = agent.chooser._lookahead(state, agent.knowledge.view, frontiers, _field(state, 0.0))
    assert {f.id for f in chosen} <= {2, 3}
    # The living room 100 m away (λ·c = 10 = R_succ): the bedroom's frontier first, which
    # is also on the way (the groups are 1.5 m apart).
    chosen = agent.chooser._lookahead(state, agent.knowledge.view, frontiers, _field(state, 100.0))
    assert [f.id for f in chosen] == [1]
    # The same seed, the same choice.
    again = agent.chooser._lookahead(state, agent.knowledge.view, frontiers, _field(state, 100.0))
    assert [f.id for f in again] == [1]


def test_unexplored_lookahead_skips_zones_with_little_left_to_see():
    import msgspec

    agent, state = setup("armchair", pose_x=4.0)
    small = [msgspec.structs.replace(f, info_gain_cells=10) if f.id != 1 else f
             for f in state.frontiers]      # the living room's frontiers show 10 cells
    chosen = agent.chooser._lookahead(state, agent.knowledge.view, small, _field(state, 0.0))
    assert [f.id for f in chosen] == [1]
    no_evidence = hsg_agent("armchair", HsgSettings(evidence=False))
    no_evidence.knowledge.set_graph(agent.knowledge.view)
    no_evidence.knowledge.priors = dict(agent.knowledge.priors)
    chosen = no_evidence.chooser._lookahead(state, agent.knowledge.view, small,
                                            _field(state, 0.0))
    assert {f.id for f in chosen} <= {2, 3}


def test_unexplored_lookahead_runs_through_act(monkeypatch):
    # A toilet: no explored room looks like its room, so visit(r_u) is chosen.
    agent, state = setup("toilet", pose_x=4.0, hsg=HsgSettings(unexplored="lookahead"))
    picked = []
    original = Hsg._lookahead
    monkeypatch.setattr(Hsg, "_lookahead",
                        lambda self, *a: picked.append(original(self, *a)) or picked[-1])
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.m.frontier_id in {1, 2, 3}
    assert agent.chooser.choice == ("visit_unexplored", None) and len(picked) == 1
    assert agent.m.frontier_id in {f.id for f in picked[0]}


def test_frontiers_out_of_reach_do_not_draw_the_choice(monkeypatch):
    """Seen on the 240-episode set: the region of the best prior had only frontiers the
    agent could not reach; it kept being chosen and the agent turned in place for 259
    steps. Now only reachable frontiers are grouped, weighed and chosen."""
    import numpy as np

    agent, state = setup("armchair", pose_x=4.0)
    frontiers = list(state.frontiers)
    living_room_cut_off = _field(state, np.inf)   # frontiers 2 and 3 out of reach
    chosen = agent.chooser.pick(state, frontiers, living_room_cut_off).frontiers
    assert [f.id for f in chosen] == [1]
    commitment = agent.chooser.commitment
    commitment._chosen, commitment._decided_step = {2, 3}, state.step   # kept from before
    best = agent.chooser.choose(state, frontiers, living_room_cut_off)
    assert best.id == 1                                         # chosen again, not None


def test_each_decision_is_compared_with_greedy_semantics_pick(monkeypatch):
    # armchair from the bedroom door: the prior favours the living room, the agent takes
    # its zone's frontier 2, the nearer of the living room's two, as greedy-semantic does
    agent, state = setup("armchair", pose_x=4.0)
    agent.act(state)
    assert agent.chooser.choice[0] == "visit_zone" and agent.m.frontier_id == 2
    here = agent._from_agent(state)
    assert agent.knowledge.greedy_pick(state, state.frontiers, here).id == 2
    assert agent.summary()["as_greedy"] == {"visit_zone/same": 1}
    agent.act(state)                       # the choice is kept: no decision, nothing counted
    assert agent.summary()["as_greedy"] == {"visit_zone/same": 1}
    other, state = setup("armchair", pose_x=4.0)
    far = next(f for f in state.frontiers if f.id == 3)
    monkeypatch.setattr(other.knowledge, "greedy_pick", lambda *a, **k: far)  # as if 3
    other.act(state)
    assert other.m.frontier_id == 2
    assert other.summary()["as_greedy"] == {"visit_zone/different": 1}
    greedy, gstate = greedy_setup("armchair", pose_x=4.0)
    greedy.act(gstate)                     # greedy-semantic does not compare with itself
    assert greedy.m.frontier_id == 2 and "as_greedy" not in greedy.summary()


def test_with_beyond_the_knowledge_asks_for_a_room_next_to_each_region():
    agent, _ = setup("armchair", pose_x=4.0, hsg=HsgSettings(unexplored="prior"))
    plain = agent.knowledge
    assert plain.descriptions() == {}            # setup() sent every one, none "beyond"
    knowledge = graph_choice.GraphKnowledge(GraphChoiceSettings(), beyond=True)
    knowledge.set_graph(plain.view)
    knowledge.priors.update(plain.priors)
    regions = plain.view.layer("region")
    assert regions and knowledge.descriptions() == {
        f"{r.id}:beyond": f"a room next to {r.description}" for r in regions}


def test_an_expired_commitment_decides_at_the_next_step():
    agent, state = setup("armchair", pose_x=4.0)
    commitment = graph_choice.Commitment(redecide_every=10, seed=0)
    picks = []

    def pick(state, candidates, from_agent):
        picks.append(state.step)
        return graph_choice.Choice("visit_frontier", None, candidates)

    from_agent = agent._from_agent(state)
    for _ in range(2):
        commitment.next(state, state.frontiers, from_agent, pick)
    assert picks == [20]                         # kept: not due for 10 steps
    commitment.expire()
    _, decided = commitment.next(state, state.frontiers, from_agent, pick)
    assert decided and picks == [20, 20]


@pytest.mark.parametrize("model", [{}, {"unexplored": "prior", "rollout": "uniform",
                                        "replan": "steps"}])
def test_the_decision_trace_records_each_levels_options_and_changes_nothing(model):
    """planner.hsg.trace: each decision's levels as POUCT saw them (weights, find
    probabilities, costs, Q and visits), the frontier taken and greedy-semantic's; the same
    actions and choices as without it, for issue 23's model and the one before."""
    plain, state = setup("armchair", pose_x=4.0, hsg=HsgSettings(**model))
    traced, tstate = setup("armchair", pose_x=4.0, hsg=HsgSettings(**model, trace=True))
    for _ in range(3):
        assert plain.act(state) == traced.act(tstate)
    assert plain.chooser.choice == traced.chooser.choice
    assert "trace" not in plain.summary()
    trace = traced.summary()["trace"]
    assert [d.step for d in trace] == [20]                       # one decision, kept since
    decision = trace[0]
    assert (decision.kind, decision.node) == traced.chooser.choice
    assert decision.frontier == traced.m.frontier_id == 2 and decision.greedy_frontier == 2
    assert decision.frontier_xy_m == decision.greedy_xy_m == (6.0, 4.5)   # frontier 2's
    region = decision.levels[0]
    assert region.level == "region"
    kinds = {o.id: o.kind for o in region.options}
    assert set(kinds.values()) <= {"region", "opening", "rest"} and "region" in kinds.values()
    chosen = next(o for o in region.options if o.id == region.chosen)
    assert chosen.visits > 0 and chosen.q_value is not None
    assert chosen.q_value == max(o.q_value for o in region.options if o.q_value is not None)
    for o in region.options:
        assert o.weight >= 0 and 0 <= o.find <= 1 and o.search_m >= 0
        assert (o.description is not None) == (o.kind == "region")
    last = decision.levels[-1]                         # the frontier taken is the choice's
    assert decision.frontier in next(o for o in last.options if o.id == last.chosen).frontiers
    if decision.kind == "visit_zone":                  # the zone level ran inside r*
        assert [lv.level for lv in decision.levels] == ["region", "zone"]
        assert decision.levels[1].chosen == decision.node
    msgspec.msgpack.decode(msgspec.msgpack.encode(decision), type=m.GraphDecision)
