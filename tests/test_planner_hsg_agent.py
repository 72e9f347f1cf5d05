"""The paper's agent chooses where to explore on the scene graph (Alg. 1): with a prior
that favours the target's room, it heads for that room's frontiers, where the nearest
frontier agent would take the nearest one."""

from __future__ import annotations

import asyncio
import time

import msgspec

from hsgnav.contracts import messages as m
from services.hsg.graph import HsgBuilder
from services.hsg.service import graph_message, object_view
from services.planner.fbe import FbeSettings, FrontierAgent
from services.planner.graph_view import GraphView
from services.planner.greedy_agent import GreedySemanticAgent
from services.planner.hsg_agent import HsgAgent, HsgAgentSettings
from services.planner.map_state import MapState
from services.vlm_gateway.backends.offline import OfflineBackend
from tests.test_hsg_service import OBJECTS, two_rooms, update


def frontier(i: int, x: float, y: float, ig: int = 800) -> m.Frontier:
    return m.Frontier(id=i, centroid_xy_m=(x, y), viewpoint_xy_m=(x, y), size_cells=20,
                      info_gain_cells=ig)


def setup(target: str, pose_x: float = 4.0, **settings):
    # The bedroom objects are left of the wall (x < 5 m), the living room's right of it.
    msg = msgspec.structs.replace(
        update("e", 20, OBJECTS, full=True), pose=m.Pose(x_m=pose_x, y_m=2.5, yaw_rad=0.0),
        frontiers=[frontier(1, 4.5, 4.5), frontier(2, 6.0, 4.5), frontier(3, 9.0, 4.5)])
    state = MapState("e", agent_radius_m=0.18)
    state.apply(msg)
    graph = HsgBuilder().update(two_rooms(), (0.0, 0.0), 0.05,
                                [object_view(o) for o in OBJECTS], step=20)
    view = GraphView(graph_message("e", graph, 1, 0.0, 0))
    agent = HsgAgent(target, HsgAgentSettings(fbe=FbeSettings(initial_spin_steps=0),
                                              **settings))
    agent.set_graph(view)
    missing = agent.descriptions()
    reply = asyncio.run(OfflineBackend().prior(m.PriorRequest(
        target=target, candidates=[m.PriorCandidate(id=k, description=v)
                                   for k, v in missing.items()]), time.monotonic() + 10))
    for s in reply:
        agent.priors[missing[s.id]] = s.score
    return agent, state


def test_the_agent_heads_for_the_room_the_prior_favours():
    agent, state = setup("armchair", pose_x=4.0)   # agent in the bedroom, by the door
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.choice is not None
    kind, node = agent.choice
    assert kind in ("visit_region", "visit_zone")
    chosen = agent.m.frontier_id
    assert chosen in (2, 3)          # a frontier of the living room, where armchairs are
    fbe = FrontierAgent("armchair", FbeSettings(initial_spin_steps=0))
    fbe.act(state)
    assert fbe.m.frontier_id == 1    # the nearest frontier, in the bedroom
    assert agent.decisions == 1 and agent.choice_counts == {kind: 1}


def test_the_reference_rule_asks_the_gateway_for_an_unexplored_room():
    import pytest

    from services.planner.belief import UNEXPLORED_DESCRIPTION

    agent, state = setup("armchair", pose_x=4.0, unexplored_prior="reference")
    # setup() sent every missing description, r_u's among them, to the offline backend,
    # which recognises nothing in it and answers the armchair's mean typicality.
    reference = agent.priors[UNEXPLORED_DESCRIPTION]
    assert 0 < reference < 1 and agent.unexplored_p() == reference
    assert agent.descriptions() == {}
    far = frontier(9, 30.0, 30.0)                 # near no zone: valued as unexplored space
    assert agent.frontier_value(agent.view, far) == reference
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.choice is not None
    plain, _ = setup("armchair", pose_x=4.0)      # the default rule asks for no reference
    assert UNEXPLORED_DESCRIPTION not in plain.priors and plain.unexplored_p() is None
    with pytest.raises(ValueError, match="unexplored_prior: must be one of"):
        HsgAgent("armchair", HsgAgentSettings(unexplored_prior="median"))


def test_the_same_seed_gives_the_same_choice():
    first, state = setup("armchair", pose_x=6.0)
    second, state2 = setup("armchair", pose_x=6.0)
    assert first.act(state).action == second.act(state2).action
    assert first.choice == second.choice and first.m.frontier_id == second.m.frontier_id


def greedy_setup(target: str, pose_x: float):
    agent, state = setup(target, pose_x=pose_x)
    greedy = GreedySemanticAgent(target, HsgAgentSettings(fbe=FbeSettings(initial_spin_steps=0)))
    greedy.set_graph(agent.view)
    greedy.priors = dict(agent.priors)
    return greedy, state


def test_greedy_semantic_takes_the_frontier_of_the_highest_prior_not_the_nearest():
    greedy, state = greedy_setup("armchair", pose_x=4.0)   # in the bedroom, by the door
    view = greedy.view
    values = {f.id: greedy.frontier_value(view, f) for f in state.frontiers}
    assert values[2] > values[1] and values[3] > values[1]   # living room above bedroom
    decision = greedy.act(state)
    assert decision.reason == "explore" and greedy.choice[0] == "visit_frontier"
    best = max(values.values())
    assert values[greedy.m.frontier_id] >= best - greedy.gs.tie_margin
    assert greedy.m.frontier_id in (2, 3)
    assert greedy.choice_counts == {"visit_frontier": 1}


def test_greedy_semantic_without_priors_is_the_nearest_frontier():
    greedy, state = greedy_setup("armchair", pose_x=4.0)
    greedy.priors.clear()                     # the gateway has not answered: all fallback
    greedy.act(state)
    assert greedy.m.frontier_id == 1


def test_greedy_semantic_with_the_tour_order_takes_the_tours_first_not_the_nearest(
        monkeypatch):
    import pytest

    from services.planner.greedy_agent import GreedySettings

    # Tied frontiers on a line through the agent (x = 4 m): 1 m and 10 m to its right,
    # 2 m to its left. The nearest is the 1 m one; the open tour goes left first
    # (2·2 + 10 = 14 m against 2·10 + 2 = 22 m), as hsg's local planner would.
    monkeypatch.setattr(HsgAgent, "_at", lambda self, state, field, xy: abs(xy[0] - 4.0))
    line = [frontier(1, 5.0, 2.5), frontier(2, 14.0, 2.5), frontier(3, 2.0, 2.5)]
    nearest, state = greedy_setup("armchair", pose_x=4.0)
    nearest.priors.clear()                    # all valued alike: all tied
    here = nearest._from_agent(state)
    assert [f.id for f in nearest._choose(state, line, here)] == [1]
    tour = GreedySemanticAgent("armchair", HsgAgentSettings(
        fbe=FbeSettings(initial_spin_steps=0)), GreedySettings(order="tour"))
    tour.set_graph(nearest.view)
    chosen = tour._choose(state, line, here)
    assert sorted(f.id for f in chosen) == [1, 2, 3] and tour.choice == ("visit_frontier", None)
    assert tour._first_of_tour(state, chosen, here).id == 3
    assert tour.choice_counts == {"visit_frontier": 1}
    with pytest.raises(ValueError, match="order: must be one of nearest, tour"):
        GreedySettings(order="farthest")


def test_greedy_semantic_with_the_tour_order_acts_like_hsg_on_the_unexplored_node():
    from services.planner.greedy_agent import GreedySettings

    agent, state = setup("armchair", pose_x=4.0)
    tour = GreedySemanticAgent("armchair", HsgAgentSettings(
        fbe=FbeSettings(initial_spin_steps=0)), GreedySettings(order="tour"))
    tour.set_graph(agent.view)
    tour.priors = dict(agent.priors)
    here = tour._from_agent(state)
    # its set is hsg's visit(r_u) set under unexplored=prior, and it goes where hsg would
    assert ({f.id for f in tour._choose(state, state.frontiers, here)}
            == {f.id for f in agent._most_promising(agent.view, state.frontiers)} == {2, 3})
    assert tour.act(state).reason == "explore" and tour.m.frontier_id == 2


def test_with_nothing_reachable_the_agent_falls_back_instead_of_failing():
    import numpy as np

    agent, state = setup("armchair", pose_x=4.0)
    boxed_in = np.full(state.grid.shape, np.inf)     # e.g. a false obstacle all round
    assert agent._choose(state, list(state.frontiers), boxed_in) == []
    assert agent._first_of_tour(state, list(state.frontiers), boxed_in) is None


def test_the_agent_never_stops_while_a_frontier_is_left(monkeypatch):
    """Seen in the 240-episode run: the chosen node had no reachable frontier, the tour
    came back empty and the agent called stop at step 17 with frontiers all round."""
    agent, state = setup("armchair", pose_x=4.0)
    monkeypatch.setattr(HsgAgent, "_nearest", lambda self, state, candidates: None)
    decision = agent.act(state)
    assert decision.action != "stop" and decision.reason == "explore"


def test_unexplored_prior_keeps_the_frontiers_of_the_best_zone_prior():
    agent, state = setup("armchair", pose_x=4.0)
    best = agent._most_promising(agent.view, list(state.frontiers))
    values = {f.id: agent.frontier_value(agent.view, f) for f in state.frontiers}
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
    chosen = agent._lookahead(state, agent.view, frontiers, _field(state, 0.0))
    assert {f.id for f in chosen} <= {2, 3}
    # The living room 100 m away (λ·c = 10 = R_succ): the bedroom's frontier first, which
    # is also on the way (the groups are 1.5 m apart).
    chosen = agent._lookahead(state, agent.view, frontiers, _field(state, 100.0))
    assert [f.id for f in chosen] == [1]
    # The same seed, the same choice.
    again = agent._lookahead(state, agent.view, frontiers, _field(state, 100.0))
    assert [f.id for f in again] == [1]


def test_unexplored_lookahead_skips_zones_with_little_left_to_see():
    import msgspec

    agent, state = setup("armchair", pose_x=4.0)
    small = [msgspec.structs.replace(f, info_gain_cells=10) if f.id != 1 else f
             for f in state.frontiers]      # the living room's frontiers show 10 cells
    chosen = agent._lookahead(state, agent.view, small, _field(state, 0.0))
    assert [f.id for f in chosen] == [1]
    no_evidence = HsgAgent("armchair", HsgAgentSettings(
        fbe=FbeSettings(initial_spin_steps=0), evidence=False))
    no_evidence.set_graph(agent.view)
    no_evidence.priors = dict(agent.priors)
    chosen = no_evidence._lookahead(state, agent.view, small, _field(state, 0.0))
    assert {f.id for f in chosen} <= {2, 3}


def test_unexplored_lookahead_runs_through_act(monkeypatch):
    # A toilet: no explored room looks like its room, so visit(r_u) is chosen.
    agent = HsgAgent("toilet", HsgAgentSettings(fbe=FbeSettings(initial_spin_steps=0),
                                                unexplored="lookahead"))
    first, state = setup("toilet", pose_x=4.0)
    agent.set_graph(first.view)
    agent.priors = dict(first.priors)
    picked = []
    original = HsgAgent._lookahead
    monkeypatch.setattr(HsgAgent, "_lookahead",
                        lambda self, *a: picked.append(original(self, *a)) or picked[-1])
    decision = agent.act(state)
    assert decision.reason == "explore" and agent.m.frontier_id in {1, 2, 3}
    assert agent.choice == ("visit_unexplored", None) and len(picked) == 1
    assert agent.m.frontier_id in {f.id for f in picked[0]}


def test_frontiers_out_of_reach_do_not_draw_the_choice(monkeypatch):
    """Seen on the 240-episode set: the region of the best prior had only frontiers the
    agent could not reach; it kept being chosen and the agent turned in place for 259
    steps. Now only reachable frontiers are grouped, weighed and chosen."""
    import numpy as np

    agent, state = setup("armchair", pose_x=4.0)
    frontiers = list(state.frontiers)
    living_room_cut_off = _field(state, np.inf)   # frontiers 2 and 3 out of reach
    chosen = agent._choose(state, frontiers, living_room_cut_off)
    assert [f.id for f in chosen] == [1]
    monkeypatch.setattr(HsgAgent, "_from_agent", lambda self, state: living_room_cut_off)
    agent._chosen, agent._decided_step = {2, 3}, state.step   # a choice kept from before
    assert agent._nearest(state, frontiers).id == 1            # chosen again, not None


def test_each_decision_is_compared_with_greedy_semantics_pick(monkeypatch):
    # armchair from the bedroom door: the prior favours the living room, the agent takes
    # its zone's frontier 2, the nearer of the living room's two, as greedy-semantic does
    agent, state = setup("armchair", pose_x=4.0)
    agent.act(state)
    assert agent.choice[0] == "visit_zone" and agent.m.frontier_id == 2
    assert agent._greedy_pick(state, state.frontiers, agent._from_agent(state)).id == 2
    assert agent.as_greedy == {"visit_zone/same": 1}
    agent.act(state)                       # the choice is kept: no decision, nothing counted
    assert agent.as_greedy == {"visit_zone/same": 1}
    other, state = setup("armchair", pose_x=4.0)
    far = next(f for f in state.frontiers if f.id == 3)
    monkeypatch.setattr(other, "_greedy_pick", lambda *a, **k: far)   # as if greedy took 3
    other.act(state)
    assert other.m.frontier_id == 2 and other.as_greedy == {"visit_zone/different": 1}
    greedy, gstate = greedy_setup("armchair", pose_x=4.0)
    greedy.act(gstate)                     # greedy-semantic does not compare with itself
    assert greedy.m.frontier_id == 2 and not greedy.as_greedy
