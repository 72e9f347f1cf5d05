"""The paper's agent (Sec. 5): which frontiers to explore is decided on the scene graph.

It is the shared follower (:mod:`.follower`: spin, target approach, FMM following,
collision handling) with this chooser of the next frontier, Alg. 1:

1. Group the frontiers by region (and zone) of the latest ``SceneGraph`` snapshot. The
   virtual node r_u ("unexplored space") is reached through *every* frontier: a frontier
   lies in the region at whose edge it is (the zone raster covers all known free space),
   but what lies beyond it, typically past a doorway, is another, unseen room. So r_u's
   evidence is Eq. 6 over all frontiers and visit(r_u) is Alg. 1's global frontier tour,
   while a region's own frontiers stand for the unseen parts of that region. (With only
   the frontiers in no region, r_u would have no evidence in practice and a house whose
   explored rooms all score low would be explored room by room in prior order, never
   through the door of the low-scoring room next to the target.)
2. The region belief b^R = Norm(p · e) (Eq. 6-7, :mod:`.belief`), with priors p from the
   gateway's ``prior`` on the region descriptions (the service fills :attr:`priors`;
   missing ones use the documented fallback).
3. POUCT on the HSG simulator (Eq. 8-10) over visit(r) and visit(r_u); travel costs are the
   geodesic distance from the agent to each node's anchor point on M_t, shortest paths over
   the graph between nodes, and, to r_u, the distance to its nearest frontier. If r* is a
   region, the same at the zone level inside r* (with ``levels=2``).
4. The chosen node's frontiers are ordered as an open ATSP tour from the agent
   (:mod:`.tour`; first leg geodesic, the others straight-line), and the first is explored.
   The choice is kept until its frontiers are used up or ``redecide_every`` steps passed
   (:class:`~services.planner.graph_choice.Commitment`, shared with greedy-semantic).

By default (``unexplored="nodes"``, issue 23, since session 18) steps 1-3 are instead
:mod:`.node_levels`': r_u
is one node per opening out of each region (:mod:`.openings`), with the gateway's prior of
"a room next to" that region; explored regions and zones weigh their prior by the chance
the target is there unseen; a visit finds the target with a probability, not surely
(:class:`~services.planner.hsg_sim.GraphSim`'s ``find``) and pays for searching the node;
the zone level has a reachable z_u (Alg. 1's visit(r*)). With ``replan="events"`` (the
default) a decision is made when the choice's frontiers are used up or the graph's regions or zones
change, at most ``replan_cap_steps`` apart; ``replan="commit"`` (an experiment) counts a
change of the graph only when the chosen region or zone left it.

Without a graph yet (the first steps), it explores like the frontier agent.
"""

from __future__ import annotations

import collections
import logging
import math
from typing import Any

import msgspec
import numpy as np

from hsgnav.contracts.messages import Frontier, GraphDecision, GraphLevel
from services.planner.agent import Task
from services.planner.belief import UNEXPLORED, belief, exploration_evidence, ig_threshold
from services.planner.decision_trace import level_record
from services.planner.follower import field_at, nearest_frontier, reachable
from services.planner.graph_choice import (
    GREEDY_TIE_MARGIN,
    Choice,
    Commitment,
    GraphChoiceSettings,
    GraphKnowledge,
)
from services.planner.graph_view import GraphView
from services.planner.hsg_sim import GraphSim, add_virtual_node
from services.planner.map_state import MapState
from services.planner.node_levels import Levels
from services.planner.pouct import POUCT, ROLLOUTS, LevelProblem, hierarchical_select

AGENT = "agent"
UNEXPLORED_RULES = ("prior", "tour", "lookahead", "nodes")
REPLAN_RULES = ("steps", "events", "commit")
TWIN_RULES = ("separate", "merge")
SEEN_RULES = ("kept", "dropped")
log = logging.getLogger(__name__)


class HsgSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``planner.hsg.*``: Alg. 1's search (the graph's own keys are ``planner.graph.*``)."""

    horizon: int = 3                 # H of POUCT (0: the greedy ablation)
    num_sims: int = 300
    gamma: float = 0.95              # POUCT discount
    r_succ: float = 10.0             # Eq. 8: reward of finding the target ...
    lam: float = 0.1                 # ... and the cost per metre travelled (lambda)
    levels: int = 2                  # 1: regions only (no zone level)
    evidence: bool = True            # False: the "no evidence" ablation (belief = prior)
    # visit(r_u): "prior" = the tour of the frontiers of the highest prior (of the zone
    # each lies in, within unexplored_margin of the best), as greedy-semantic ranks them;
    # "tour" = the tour of every frontier, Alg. 1's global frontier tour (both measured in
    # docs/journal/2026-12-14-s04-issue6-eval240.md); "lookahead" = POUCT once more, over
    # the frontiers grouped by the zone they border (:meth:`Hsg._lookahead`, experimental,
    # docs/journal/2026-12-17-s06-lookahead-seeds-300-400.md); "nodes" (the default since
    # session 18) = issue 23's model: unexplored space as nodes, one per opening, a
    # simulator that can be surprised (:mod:`.openings`, :mod:`.node_levels`); the model
    # before it is unexplored="prior", rollout="uniform", replan="steps"
    unexplored: str = "nodes"
    unexplored_margin: float = GREEDY_TIE_MARGIN  # greedy-semantic's ties, one concept
    rollout: str = "belief"          # POUCT's rollout policy: "belief" (∝ b·q / cost, no
    #                                  revisits; pouct.py) | "uniform" (the paper's)
    # "nodes": a simulated plan may end after its first visit, worth 0 from there (POUCT's
    # ``end_plans``; session 28); False: every plan takes H visits or finds the target
    end_plans: bool = False
    recall: float = 0.7              # "nodes": the detector's recall ρ on a look
    # "nodes": the share ℓ of a node's seen part a visit looks at again (openings.py;
    # 0 = a visit searches only what is unobserved)
    relook: float = 0.0
    # "nodes": the belief on a node's seen part: "kept" = what the detector may have missed
    # there, p·(1 − s)(1 − ρ); "dropped" = none, w = p·s, q = ρ (openings.py; session 28)
    seen: str = "kept"
    opening_link_m: float = 2.0      # "nodes": frontiers this close are one opening
    # "nodes": options of a level that tour the very same frontiers (a region whose
    # frontiers all open onto one opening): "separate" = two options, two beliefs (issue
    # 23's model as built); "merge" = one option, the region's (or zone's), weighing both
    # (:func:`.node_levels.merge_twins`; session 22's dev-set experiment)
    twins: str = "separate"
    # when to decide again: "steps" = every planner.graph.redecide_every steps (or when the
    # choice's frontiers are used up); "events" = when they are used up or the graph's
    # regions or zones change, at least every replan_cap_steps; "commit" = as "events", but
    # a change of the graph counts only when the chosen region or zone left it (session 23's
    # experiment: the traces saw choices left half way, a walk swinging between two ends)
    replan: str = "events"
    replan_cap_steps: int = 50
    # record every decision's options in the episode's PlannerSummary (``trace``;
    # :mod:`.decision_trace`, benchmarks/decision_trace.py); changes no decision
    trace: bool = False

    def __post_init__(self) -> None:
        if self.horizon < 0 or self.levels not in (1, 2) or self.num_sims < 1:
            raise ValueError("horizon >= 0, levels 1 or 2 and num_sims >= 1 are required, "
                             f"got {self.horizon}, {self.levels}, {self.num_sims}")
        if self.unexplored not in UNEXPLORED_RULES:
            raise ValueError(f"unexplored: must be {', '.join(UNEXPLORED_RULES)}, got "
                             f"'{self.unexplored}'")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout: must be one of {', '.join(ROLLOUTS)}, got "
                             f"'{self.rollout}'")
        if not 0 < self.gamma <= 1 or self.lam < 0:
            raise ValueError("0 < gamma <= 1 and lam >= 0 are required, "
                             f"got {self.gamma}, {self.lam}")
        if self.seen not in SEEN_RULES:
            raise ValueError(f"seen: must be one of {', '.join(SEEN_RULES)}, got "
                             f"'{self.seen}'")
        if self.twins not in TWIN_RULES:
            raise ValueError(f"twins: must be one of {', '.join(TWIN_RULES)}, got "
                             f"'{self.twins}'")
        if not 0 < self.recall <= 1 or self.opening_link_m < 0 or not 0 <= self.relook <= 1:
            raise ValueError("0 < recall <= 1, opening_link_m >= 0 and 0 <= relook <= 1 are "
                             f"required, got {self.recall}, {self.opening_link_m}, "
                             f"{self.relook}")
        if self.replan not in REPLAN_RULES or self.replan_cap_steps < 1:
            raise ValueError(f"replan: must be {', '.join(REPLAN_RULES)} with "
                             f"replan_cap_steps >= 1, got '{self.replan}', "
                             f"{self.replan_cap_steps}")


class Hsg:
    """A :class:`~services.planner.agent.FrontierChooser`: Alg. 1 on the scene graph."""

    def __init__(self, settings: HsgSettings | None = None,
                 graph: GraphChoiceSettings | None = None, seed: int = 0) -> None:
        self.hs = settings or HsgSettings()
        graph = graph or GraphChoiceSettings()
        self.seed = seed
        self.knowledge = GraphKnowledge(graph, beyond=self.hs.unexplored == "nodes")
        events = self.hs.replan in ("events", "commit")
        self.commitment = Commitment(self.hs.replan_cap_steps if events else
                                     graph.redecide_every, seed)
        # Under "events" the follower asks at every step, so that an event is seen when it
        # happens; the commitment keeps the choice until one (its frontiers in tour order).
        # Under "steps" it asks when the frontier it walks to is done, as before.
        self.replans_every_step = events
        self.reset(Task(""))

    def observe(self, state: MapState) -> None:
        """Nothing to keep per step: the graph and priors come through :attr:`knowledge`."""

    def reset(self, task: Task) -> None:
        self.target = task.target
        self.knowledge.reset()
        self.commitment.reset()
        # per decision, "KIND/same" or "KIND/different" (KIND: the choice's kind): was the
        # frontier it set out for the one greedy-semantic's rule picks from the same
        # frontiers, map and priors
        self.as_greedy: collections.Counter[str] = collections.Counter()
        self._decided_graph: tuple | None = None   # the graph's nodes at the last decision
        self.trace: list[GraphDecision] = []       # with hs.trace: every decision
        self._levels: list[GraphLevel] = []        # the levels of the decision being made

    @property
    def choice(self) -> tuple[str, str | None] | None:
        """The last decision's (kind, node)."""
        return self.commitment.choice

    def summary(self) -> dict[str, Any]:
        out = {"choices": dict(self.commitment.counts), "as_greedy": dict(self.as_greedy)}
        if self.hs.trace:
            out["trace"] = list(self.trace)
        return out

    def choose(self, state: MapState, candidates: list[Frontier],
               from_agent: np.ndarray) -> Frontier | None:
        view = self.knowledge.view
        if view is None:   # no graph yet (the first steps)
            return nearest_frontier(state, candidates, from_agent)
        nodes = tuple(sorted(n.id for n in view.graph.nodes if n.layer != "object"))
        if self.hs.replan == "events" and nodes != self._decided_graph:
            self.commitment.expire()      # regions or zones came or went: decide again
        elif self.hs.replan == "commit" and self._chosen_node_left(nodes):
            self.commitment.expire()      # the region or zone being visited is gone
        best, decided = self.commitment.next(state, candidates, from_agent, self.pick)
        if decided:
            self._decided_graph = nodes
        if best is not None and decided:
            greedy = self.knowledge.greedy_pick(state, candidates, from_agent)
            same = greedy is not None and greedy.id == best.id
            kind = self.choice[0] if self.choice else "none"
            self.as_greedy[f"{kind}/{'same' if same else 'different'}"] += 1
            if self.hs.trace:
                self.trace.append(GraphDecision(
                    step=state.step, kind=kind, node=self.choice[1] if self.choice else None,
                    frontier=best.id, greedy_frontier=None if greedy is None else greedy.id,
                    levels=list(self._levels), frontier_xy_m=best.viewpoint_xy_m,
                    greedy_xy_m=None if greedy is None else greedy.viewpoint_xy_m))
        return best

    def _chosen_node_left(self, nodes: tuple[str, ...]) -> bool:
        """The choice was a region or zone of the graph (not the space beyond one, which
        the graph does not hold) and it is no longer among ``nodes``."""
        if self.choice is None or self.choice[0] not in ("visit_region", "visit_zone"):
            return False
        return self.choice[1] not in nodes

    def _on_decide(self, view: GraphView, members):
        """The callback of :func:`hierarchical_select` that records each level's search
        (``hs.trace``), None without a trace. ``members(level, action)``: the frontiers a
        visit of the action tours."""
        if not self.hs.trace:
            return None

        def describe(node_id: str) -> str | None:
            node = view.nodes.get(node_id)
            return None if node is None else node.description

        return lambda level, problem, result: self._levels.append(level_record(
            level, problem, result, describe, lambda a: (f.id for f in members(level, a))))

    def pick(self, state: MapState, candidates: list[Frontier],
             from_agent: np.ndarray) -> Choice | None:
        """Alg. 1's choice (module docstring); None when nothing reachable was chosen."""
        view = self.knowledge.view
        assert view is not None
        # Only the frontiers the agent can reach on M_t count. A node whose frontiers are
        # all out of reach (behind a false obstacle, at the map's edge) would otherwise keep
        # its evidence and its belief, be chosen every time, and leave the agent waiting
        # with nothing to walk to (seen on the 240-episode set: 259 steps of turning in
        # place in house_0009_ep005).
        candidates = reachable(state, candidates, from_agent)
        self._levels = []
        if not candidates:
            return None
        if self.hs.unexplored == "nodes":
            return self._pick_nodes(state, view, candidates, from_agent)
        by_region, _ = view.frontiers_by_node(candidates, "region")
        outside = list(candidates)    # r_u: the global frontier tour (module docstring)
        level = self._level(state, view, [n.id for n in view.layer("region")], by_region,
                            outside, from_agent, seed_offset=0)
        if level is None:
            return None

        def zone_level(region_id: str) -> LevelProblem | None:
            if self.hs.levels < 2:
                return None
            zones = [z for z in view.nodes[region_id].children if z in view.nodes]
            in_region = by_region.get(region_id, [])
            by_zone, _ = view.frontiers_by_node(in_region, "zone")
            return self._level(state, view, zones, by_zone, [], from_agent, seed_offset=1)

        def members(level_name: str, action: str) -> list[Frontier]:
            if action == UNEXPLORED:
                return outside
            if level_name == "region":
                return by_region.get(action, [])
            return view.frontiers_by_node(candidates, "zone")[0].get(action, [])

        kind, node = hierarchical_select(level, zone_level, self._on_decide(view, members))
        if kind == "visit_unexplored" and self.hs.unexplored == "prior":
            outside = self._most_promising(view, candidates)
        elif kind == "visit_unexplored" and self.hs.unexplored == "lookahead":
            outside = self._lookahead(state, view, candidates, from_agent)
        log.debug("step %d: %s %s (region belief %s; %d frontiers)", state.step, kind, node,
                  {a: round(b, 3) for a, b in zip(level.planner.sim.actions, level.belief,
                                                  strict=True)}, len(candidates))
        if kind == "visit_unexplored":
            chosen = outside
        elif kind == "visit_region":
            chosen = by_region.get(node, [])
        else:
            chosen = view.frontiers_by_node(candidates, "zone")[0].get(node, [])
        return Choice(kind, node, chosen)

    def _pick_nodes(self, state: MapState, view: GraphView, candidates: list[Frontier],
                    from_agent: np.ndarray) -> Choice | None:
        """Alg. 1 with unexplored space as nodes (:mod:`.node_levels`)."""
        levels = Levels(state, view, self.knowledge, candidates, from_agent, self.target,
                        self.hs, self.seed)
        region = levels.region_level()
        if region is None:
            return None
        kind, node = hierarchical_select(
            region, levels.zone_level if self.hs.levels == 2 else lambda _: None,
            self._on_decide(view, lambda _, action: levels.frontiers.get(action, [])))
        return Choice(kind, node, levels.frontiers[node if node is not None else UNEXPLORED])

    def _most_promising(self, view: GraphView, candidates: list[Frontier]) -> list[Frontier]:
        """The frontiers whose value is within ``unexplored_margin`` of the best: where
        unexplored space is entered from the zones that look most like the target's
        surroundings (r_u's prior is high exactly when no explored region scores well, and
        then the zones still order the frontiers). ``candidates``: the reachable frontiers,
        not empty (:meth:`pick` keeps only those)."""
        scored = [(self.knowledge.frontier_value(f), f) for f in candidates]
        top = max(v for v, _ in scored)
        return [f for v, f in scored if v >= top - self.hs.unexplored_margin]

    def _lookahead(self, state: MapState, view: GraphView, candidates: list[Frontier],
                   from_agent: np.ndarray) -> list[Frontier]:
        """visit(r_u) decided like a level of Alg. 1, one level down: the reachable
        frontiers grouped by the zone they border (``frontier_value``'s zone; a frontier
        near no zone is a group of its own), each group's belief Norm(p · e) with p the
        zone's prior and e Eq. 6 over the group's frontiers, and POUCT on the HSG
        simulator with the geodesic distance from the agent to a group's nearest
        viewpoint and the straight-line distance between the groups' nearest viewpoints.
        The same H, γ, R_succ, λ and simulation count as the graph levels. Unlike
        ``prior`` it weighs a zone's prior against the way there and against how much is
        left to see beyond its frontiers."""
        groups: dict[str, list[Frontier]] = {}
        for f in candidates:     # reachable ones (:meth:`pick` keeps only those)
            zone = self.knowledge.frontier_zone(f)
            groups.setdefault(zone or f"frontier:{f.id}", []).append(f)
        if len(groups) <= 1:
            return list(candidates)
        reach = {f.id: field_at(state, from_agent, f.viewpoint_xy_m) for f in candidates}
        ids = sorted(groups)
        tau_g = ig_threshold(self.target)
        p = [self.knowledge.frontier_value(groups[g][0]) for g in ids]
        e = [exploration_evidence([float(f.info_gain_cells) for f in groups[g]], tau_g)
             if self.hs.evidence else 1.0 for g in ids]
        b = [pi * ei for pi, ei in zip(p, e, strict=True)]
        if sum(b) <= 0:
            b = p if sum(p) > 0 else [1.0] * len(ids)
        n = len(ids) + 1
        cost = np.zeros((n, n))
        for j, g in enumerate(ids, start=1):
            cost[0, j] = cost[j, 0] = min(reach[f.id] for f in groups[g])
            for k in range(j + 1, n):
                cost[j, k] = cost[k, j] = min(
                    math.dist(f.viewpoint_xy_m, h.viewpoint_xy_m)
                    for f in groups[g] for h in groups[ids[k - 1]])
        sim = GraphSim([AGENT, *ids], cost, agent=AGENT, actions=ids,
                       r_succ=self.hs.r_succ, lam=self.hs.lam)
        planner = POUCT(sim, horizon=self.hs.horizon, gamma=self.hs.gamma,
                        num_sims=self.hs.num_sims, rollout=self.hs.rollout,
                        seed=self.seed + 7919 * state.step + 2)
        best = planner.plan(b).action
        log.debug("step %d: visit(r_u) lookahead chose %s of %d groups (belief %s)",
                  state.step, best, len(ids),
                  {g: round(x / sum(b), 3) for g, x in zip(ids, b, strict=True)})
        return groups[best]

    def _level(self, state: MapState, view: GraphView, ids: list[str],
               grouped: dict[str, list[Frontier]], outside: list[Frontier],
               from_agent: np.ndarray, seed_offset: int) -> LevelProblem | None:
        """One level of Alg. 1: the nodes ``ids`` plus the virtual node (frontiers in no
        node), their belief and the HSG simulator with geodesic travel costs."""
        if not ids:
            return None
        tau_g = ig_threshold(self.target)
        priors = {i: self.knowledge.prior(i, view.nodes[i].description) for i in ids}
        gains = ({i: [float(f.info_gain_cells) for f in grouped.get(i, [])] for i in ids}
                 if self.hs.evidence else {i: [1.0 + tau_g] for i in ids})
        outside_gains = ([float(f.info_gain_cells) for f in outside] if self.hs.evidence
                         else [1.0 + tau_g] * bool(outside))
        b = belief(priors, gains, outside_gains, tau_g, self.knowledge.unexplored_p())
        nodes = [AGENT, *ids]
        cost = np.full((len(nodes), len(nodes)), np.inf)
        cost[1:, 1:] = view.travel_costs(ids)
        for k, i in enumerate(ids, start=1):
            cost[0, k] = cost[k, 0] = field_at(state, from_agent, view.point(i))
        np.fill_diagonal(cost, 0.0)
        to_u = [min((field_at(state, from_agent, f.viewpoint_xy_m) for f in outside),
                    default=math.inf)]
        to_u += [min((math.dist(view.point(i), f.viewpoint_xy_m) for f in outside),
                     default=math.inf) for i in ids]
        if not (np.isfinite(cost[0, 1:]).any() or math.isfinite(to_u[0])):
            return None   # nothing reachable from here on M_t: the caller falls back
        nodes, cost = add_virtual_node(nodes, cost, UNEXPLORED, to_u)
        sim = GraphSim(nodes, cost, agent=AGENT, actions=[*ids, UNEXPLORED],
                       r_succ=self.hs.r_succ, lam=self.hs.lam)
        planner = POUCT(sim, horizon=self.hs.horizon, gamma=self.hs.gamma,
                        num_sims=self.hs.num_sims, rollout=self.hs.rollout,
                        seed=self.seed + 7919 * state.step + seed_offset)
        return LevelProblem(planner, [b[a] for a in sim.actions], UNEXPLORED, AGENT)
