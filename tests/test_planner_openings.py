"""Unexplored space as nodes (issue 23): openings, their weights, and Alg. 1's levels over
them (services/planner/openings.py, node_levels.py)."""

from __future__ import annotations

import msgspec
import pytest

from services.planner.belief import UNEXPLORED
from services.planner.graph_view import GraphView
from services.planner.hsg_agent import HsgSettings
from services.planner.node_levels import Levels
from services.planner.openings import (
    chain_length,
    find_probability,
    not_found_yet,
    opening_evidence,
    openings,
    unobserved_share,
)
from tests.test_planner_hsg_agent import frontier, setup


def test_openings_group_a_regions_frontiers_by_single_linkage():
    fs = [frontier(1, 0.0, 0.0), frontier(2, 1.5, 0.0), frontier(3, 3.0, 0.0),   # a chain
          frontier(4, 9.0, 0.0), frontier(5, 0.5, 0.5), frontier(6, 20.0, 0.0)]
    region = {1: "r1", 2: "r1", 3: "r1", 4: "r1", 5: "r2", 6: None}
    ops = openings(fs, lambda f: region[f.id], link_m=2.0)
    assert [(o.id, o.region, [f.id for f in o.frontiers]) for o in ops] == [
        ("u:0", None, [6]), ("u:r1:0", "r1", [1, 2, 3]), ("u:r1:1", "r1", [4]),
        ("u:r2:0", "r2", [5])]
    assert ops[1].gain_cells == 3 * 800.0
    assert openings(list(reversed(fs)), lambda f: region[f.id], 2.0) == ops


def test_the_weights_of_explored_and_unexplored_nodes_by_hand():
    assert opening_evidence(300.0, 300.0) == pytest.approx(0.5)
    assert opening_evidence(0.0, 300.0) == 0.0
    # 400 cells of IG beside 1 m² = 400 cells of 5 cm: half the node is unobserved
    assert unobserved_share(400.0, 1.0, 0.05) == pytest.approx(0.5)
    assert not_found_yet(0.5, 0.8) == pytest.approx(0.5 + 0.5 * 0.2)
    assert find_probability(0.5, 0.8) == pytest.approx(0.8 * 0.5 / 0.6)
    assert find_probability(1.0, 0.8) == pytest.approx(0.8)        # nothing seen yet: ρ
    assert find_probability(0.0, 0.8) == 0.0                       # all seen: no new look
    # relook ℓ: a visit looks again at a share ℓ of the seen part (independent looks)
    assert find_probability(0.0, 0.8, relook=1.0) == pytest.approx(0.8)   # a full look: ρ
    assert find_probability(0.5, 0.8, relook=0.5) == pytest.approx(0.8 * 0.55 / 0.6)
    assert find_probability(1.0, 0.8, relook=0.5) == pytest.approx(0.8)
    assert chain_length([(0.0, 0.0), (3.0, 0.0), (1.0, 0.0)]) == pytest.approx(3.0)
    assert chain_length([(0.0, 0.0)]) == 0.0


NODES = HsgSettings(unexplored="nodes")


def test_a_toilet_is_sought_past_the_bedrooms_door_not_in_the_bedroom():
    """Two rooms: a bedroom (the agent in it) and a living room. A toilet is in neither
    (priors ~0.02), but the offline prior of "a room next to" the bedroom is an
    en-suite's: the opening out of the bedroom is chosen."""
    agent, state = setup("toilet", pose_x=4.0, hsg=NODES)
    agent.act(state)
    kind, node = agent.chooser.choice
    assert kind == "visit_unexplored" and node.startswith("u:")
    view = agent.knowledge.view
    region = node.split(":")[1]
    assert "bed" in view.nodes[region].description
    assert agent.m.frontier_id == 1                       # the bedroom's frontier


def test_the_levels_hold_regions_openings_and_the_zone_levels_z_u():
    agent, state = setup("armchair", pose_x=4.0, hsg=NODES)
    knowledge, view = agent.knowledge, agent.knowledge.view
    levels = Levels(state, view, knowledge, state.frontiers, agent._from_agent(state),
                    "armchair", NODES, seed=0)
    region = levels.region_level()
    actions = region.planner.sim.actions
    regions = [a for a in actions if not a.startswith("u:")]
    assert region.unexplored is None and set(region.openings) == set(actions) - set(regions)
    assert sum(len(levels.frontiers[r]) for r in regions) == len(state.frontiers)
    assert all(0 < q <= NODES.recall for q in region.planner.sim.find)
    zones = levels.zone_level(regions[0])
    assert zones.unexplored == UNEXPLORED and UNEXPLORED in zones.planner.sim.actions
    assert levels.frontiers[UNEXPLORED] == levels.frontiers[regions[0]]   # visit(r*)


def test_replanning_on_events_decides_again_when_the_graphs_nodes_change():
    agent, state = setup("armchair", pose_x=4.0,
                         hsg=HsgSettings(unexplored="nodes", replan="events"))
    chooser = agent.chooser
    agent.act(state)
    assert sum(chooser.commitment.counts.values()) == 1
    state.step += 1
    agent.act(state)
    assert sum(chooser.commitment.counts.values()) == 1      # nothing changed: kept
    graph = agent.knowledge.view.graph
    region = next(n for n in graph.nodes if n.layer == "region")
    new = msgspec.structs.replace(region, id="r99", children=[])
    agent.knowledge.set_graph(GraphView(msgspec.structs.replace(
        graph, nodes=[*graph.nodes, new])))
    state.step += 1
    agent.act(state)
    assert sum(chooser.commitment.counts.values()) == 2      # a region came: decided again
    with pytest.raises(ValueError, match="replan: must be steps, events, commit"):
        HsgSettings(replan="often")


def test_replanning_on_commit_ignores_a_new_region_but_not_the_chosen_ones_leaving():
    agent, state = setup("armchair", pose_x=4.0,
                         hsg=HsgSettings(unexplored="nodes", replan="commit"))
    chooser = agent.chooser
    agent.act(state)
    kind, chosen = chooser.choice
    assert kind in ("visit_region", "visit_zone")
    graph = agent.knowledge.view.graph
    region = next(n for n in graph.nodes if n.layer == "region")
    grown = msgspec.structs.replace(graph, nodes=[
        *graph.nodes, msgspec.structs.replace(region, id="r99", children=[])])
    agent.knowledge.set_graph(GraphView(grown))
    state.step += 1
    agent.act(state)
    assert sum(chooser.commitment.counts.values()) == 1      # a region came: kept
    gone = [msgspec.structs.replace(n, children=[c for c in n.children if c != chosen])
            for n in grown.nodes if n.id != chosen]
    agent.knowledge.set_graph(GraphView(msgspec.structs.replace(grown, nodes=gone)))
    state.step += 1
    agent.act(state)
    assert sum(chooser.commitment.counts.values()) == 2      # the chosen one went: decided


def test_the_nodes_model_is_deterministic():
    first, state = setup("toilet", pose_x=6.0, hsg=NODES)
    second, state2 = setup("toilet", pose_x=6.0, hsg=NODES)
    assert first.act(state) == second.act(state2)
    assert first.chooser.choice == second.chooser.choice


def test_frontiers_that_see_nothing_new_make_nodes_a_visit_cannot_find_anything_in():
    """Zero IG (wings houses): an explored node's unobserved share is 0, so q = 0 (its
    weight p·(1 − ρ) stays), and an opening's evidence is 0; the levels still decide."""
    agent, state = setup("toilet", pose_x=4.0, hsg=NODES)
    state.frontiers = [msgspec.structs.replace(f, info_gain_cells=0) for f in state.frontiers]
    levels = Levels(state, agent.knowledge.view, agent.knowledge, state.frontiers,
                    agent._from_agent(state), "toilet", NODES, seed=0)
    region = levels.region_level()
    finds = dict(zip(region.planner.sim.actions, region.planner.sim.find, strict=True))
    assert all(q == 0.0 for a, q in finds.items() if not a.startswith("u:"))
    assert region.decide().action in finds
    assert agent.act(state).reason == "explore"
    relook = msgspec.structs.replace(NODES, relook=1.0)    # a visit looks again: q = ρ
    levels = Levels(state, agent.knowledge.view, agent.knowledge, state.frontiers,
                    agent._from_agent(state), "toilet", relook, seed=0)
    region = levels.region_level()
    assert all(q == pytest.approx(NODES.recall) for q in region.planner.sim.find)
    with pytest.raises(ValueError, match="relook"):
        msgspec.structs.replace(NODES, relook=1.5)


def test_seen_dropped_keeps_only_the_unobserved_part_of_a_node():
    """planner.hsg.seen=dropped: an explored node's weight is p·s and q = ρ, so the mass a
    visit can find (w·q = p·s·ρ) is the default's and the seen part's is gone."""
    agent, state = setup("toilet", pose_x=4.0, hsg=NODES)
    dropped = msgspec.structs.replace(NODES, seen="dropped")
    problems = [Levels(state, agent.knowledge.view, agent.knowledge, state.frontiers,
                       agent._from_agent(state), "toilet", s, seed=0).region_level()
                for s in (NODES, dropped)]
    kept, gone = ({a: (w, q) for a, w, q in zip(p.planner.sim.actions, p.belief,
                                                   p.planner.sim.find, strict=True)}
                  for p in problems)
    explored = [a for a in kept if not a.startswith("u:")]
    assert explored and kept.keys() == gone.keys()
    for a in explored:
        (w_k, q_k), (w_d, q_d) = kept[a], gone[a]
        assert q_d == pytest.approx(NODES.recall) and w_d < w_k
        assert w_d * q_d == pytest.approx(w_k * q_k)
    assert all(kept[a] == gone[a] for a in kept if a.startswith("u:"))   # openings as before
    with pytest.raises(ValueError, match="seen"):
        msgspec.structs.replace(NODES, seen="forgotten")


def test_end_plans_reaches_both_levels_searches():
    agent, state = setup("toilet", pose_x=4.0, hsg=NODES)
    for setting in (False, True):
        hsg = msgspec.structs.replace(NODES, end_plans=setting)
        levels = Levels(state, agent.knowledge.view, agent.knowledge, state.frontiers,
                        agent._from_agent(state), "toilet", hsg, seed=0)
        region = levels.region_level()
        assert region.planner.end_plans is setting
        zones = [z for z in map(levels.zone_level, levels.by_region) if z is not None]
        assert zones and all(z.planner.end_plans is setting for z in zones)


def test_twins_merge_into_the_graph_node_keeping_the_expected_find_mass():
    """planner.hsg.twins=merge: a region and an opening that tour the same frontiers 1, 2
    become the region, weight 0.2 + 0.6 and q = (0.2·0.3 + 0.6·0.7) / 0.8 = 0.6; an
    opening of its own stays as it was, in order."""
    from services.planner.node_levels import _Node, merge_twins

    f1, f2, f3 = frontier(1, 1.0, 1.0), frontier(2, 2.0, 1.0), frontier(3, 5.0, 5.0)
    merged = merge_twins([_Node("u:r0:0", [f2, f1], 0.6, 0.7, None),
                          _Node("r0", [f1, f2], 0.2, 0.3, (1.5, 1.0)),
                          _Node("u:1", [f3], 0.2, 0.7, None)])
    assert [(n.id, n.point) for n in merged] == [("r0", (1.5, 1.0)), ("u:1", None)]
    assert merged[0].weight == pytest.approx(0.8) and merged[0].find == pytest.approx(0.6)
    assert merged[1] == _Node("u:1", [f3], 0.2, 0.7, None)


def test_with_twins_merged_no_two_options_of_a_level_tour_the_same_frontiers():
    merge = msgspec.structs.replace(NODES, twins="merge", trace=True)
    for target in ("toilet", "armchair"):
        agent, state = setup(target, pose_x=4.0, hsg=merge)
        agent.act(state)
        for level in agent.chooser.summary()["trace"][0].levels:
            tours = [tuple(o.frontiers) for o in level.options]
            assert len(set(tours)) == len(tours), (target, level.level, tours)
    with pytest.raises(ValueError, match="twins: must be one of separate, merge"):
        HsgSettings(twins="join")
