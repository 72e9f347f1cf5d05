"""The paper's agent (Sec. 5): which frontiers to explore is decided on the scene graph.

It is the frontier agent (:mod:`.fbe`: spin, target approach, FMM following, collision
handling) with the choice of the next frontier replaced by Alg. 1:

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
   The choice is kept until its frontiers are used up or ``redecide_every`` steps passed.

Without a graph yet (the first steps), it explores like the frontier agent.
"""

from __future__ import annotations

import collections
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from hsgnav.contracts.messages import Frontier
from services.planner.belief import (
    FALLBACK_PRIOR,
    UNEXPLORED,
    UNEXPLORED_DESCRIPTION,
    belief,
    check_unexplored_rule,
    exploration_evidence,
    ig_threshold,
)
from services.planner.fbe import FbeSettings, FrontierAgent
from services.planner.graph_view import GraphView
from services.planner.hsg_sim import GraphSim, add_virtual_node
from services.planner.map_state import MapState
from services.planner.pouct import POUCT, LevelProblem, hierarchical_select
from services.planner.tour import open_tour

AGENT = "agent"
# frontier values this close count as equal: greedy-semantic (greedy_agent.py) takes the
# nearest of them, and visit(r_u)'s "prior" tour visits all of them (unexplored_margin)
GREEDY_TIE_MARGIN = 0.02
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class HsgAgentSettings:
    fbe: FbeSettings = field(default_factory=FbeSettings)
    horizon: int = 3
    num_sims: int = 300
    gamma: float = 0.95
    r_succ: float = 10.0
    lam: float = 0.1
    levels: int = 2                  # 1: regions only (no zone level)
    evidence: bool = True            # False: the "no evidence" ablation (belief = prior)
    # visit(r_u): "prior" = the tour of the frontiers of the highest prior (of the zone
    # each lies in, within unexplored_margin of the best), as greedy-semantic ranks them;
    # "tour" = the tour of every frontier, Alg. 1's global frontier tour (docs/BENCHMARKS.md
    # has both on the 240-episode set: prior 85.8 % / 0.440, tour 83.3 % / 0.422);
    # "lookahead" = POUCT once more, over the frontiers grouped by the zone they border
    # (:meth:`HsgAgent._lookahead`; experimental, see docs/BENCHMARKS.md)
    unexplored: str = "prior"
    unexplored_margin: float = GREEDY_TIE_MARGIN  # greedy-semantic's ties, one concept
    # r_u's prior (belief.py): "complement" = 1 - the best explored prior; "reference" = the
    # gateway's prior of UNEXPLORED_DESCRIPTION, which also values the frontiers near no node
    unexplored_prior: str = "complement"
    nearby_m: float = 2.0            # a frontier outside every zone takes a zone this close
    redecide_every: int = 10
    seed: int = 0


class HsgAgent(FrontierAgent):
    compare_with_greedy = True       # count :attr:`as_greedy` (off for greedy-semantic itself)

    def __init__(self, target_category: str, settings: HsgAgentSettings | None = None) -> None:
        self.hs = settings or HsgAgentSettings()
        check_unexplored_rule(self.hs.unexplored_prior)
        super().__init__(target_category, self.hs.fbe)
        self.view: GraphView | None = None
        self.priors: dict[str, float] = {}     # description -> the gateway's prior
        self.choice: tuple[str, str | None] | None = None
        self._chosen: set[int] = set()
        self._decided_step = -math.inf
        self.choice_counts: collections.Counter[str] = collections.Counter()  # by kind
        # per decision, "KIND/same" or "KIND/different" (KIND: the choice's kind): was the
        # frontier it set out for the one greedy-semantic's rule picks from the same
        # frontiers, map and priors
        self.as_greedy: collections.Counter[str] = collections.Counter()

    @property
    def decisions(self) -> int:
        """How many choices this episode made."""
        return sum(self.choice_counts.values())

    def set_graph(self, view: GraphView) -> None:
        self.view = view

    def descriptions(self) -> dict[str, str]:
        """Region and zone descriptions of the latest graph that have no prior yet (and,
        under the ``reference`` rule, r_u's :data:`UNEXPLORED_DESCRIPTION`)."""
        if self.view is None:
            return {}
        missing = {n.id: n.description for n in self.view.graph.nodes
                   if n.layer in ("region", "zone") and n.description not in self.priors}
        if self.hs.unexplored_prior == "reference" and UNEXPLORED_DESCRIPTION not in self.priors:
            missing[UNEXPLORED] = UNEXPLORED_DESCRIPTION
        return missing

    def unexplored_p(self) -> float | None:
        """r_u's prior under the ``reference`` rule once the gateway has scored it; None
        otherwise (the belief then uses the ``complement`` rule)."""
        if self.hs.unexplored_prior != "reference":
            return None
        return self.priors.get(UNEXPLORED_DESCRIPTION)

    # --- the frontier choice ---------------------------------------------------------
    def _nearest(self, state: MapState, candidates: list):
        if self.view is None:
            return super()._nearest(state, candidates)
        from_agent = self._from_agent(state)
        chosen = [f for f in candidates if f.id in self._chosen]
        due = state.step - self._decided_step >= self.hs.redecide_every
        decided = due or not chosen
        if decided:
            chosen = self._choose(state, candidates, from_agent)
        best = self._first_of_tour(state, chosen or candidates, from_agent)
        if best is None and chosen:
            # The kept choice's frontiers went out of reach as the map grew: choose again.
            decided = True
            chosen = self._choose(state, candidates, from_agent)
            best = self._first_of_tour(state, chosen or candidates, from_agent)
        if best is not None:
            self.m.frontier_id = best.id
            if decided and self.compare_with_greedy:
                greedy = self._greedy_pick(state, candidates, from_agent)
                same = greedy is not None and greedy.id == best.id
                kind = self.choice[0] if self.choice else "none"
                self.as_greedy[f"{kind}/{'same' if same else 'different'}"] += 1
        return best

    def _greedy_ties(self, state: MapState, candidates: list[Frontier],
                     from_agent: np.ndarray, tie_margin: float = GREEDY_TIE_MARGIN
                     ) -> list[tuple[float, Frontier]]:
        """(geodesic distance on M_t, frontier) of the reachable ``candidates`` whose
        :meth:`frontier_value` is within ``tie_margin`` of the best reachable one (VLFM's
        rule, :mod:`.greedy_agent`, before its tie-break); [] if none is reachable."""
        assert self.view is not None
        scored = []
        for f in candidates:
            d = self._at(state, from_agent, f.viewpoint_xy_m)
            if math.isfinite(d):
                scored.append((self.frontier_value(self.view, f), d, f))
        if not scored:
            return []
        top = max(v for v, _, _ in scored)
        return [(d, f) for v, d, f in scored if v >= top - tie_margin]

    def _greedy_pick(self, state: MapState, candidates: list[Frontier],
                     from_agent: np.ndarray, tie_margin: float = GREEDY_TIE_MARGIN
                     ) -> Frontier | None:
        """greedy-semantic's choice: of :meth:`_greedy_ties`, the nearest (then the lower
        id); None if none is reachable."""
        tied = self._greedy_ties(state, candidates, from_agent, tie_margin)
        return min(tied, key=lambda s: (s[0], s[1].id))[1] if tied else None

    def _choose(self, state: MapState, candidates: list[Frontier],
                from_agent: np.ndarray) -> list[Frontier]:
        view = self.view
        assert view is not None
        # Only the frontiers the agent can reach on M_t count. A node whose frontiers are
        # all out of reach (behind a false obstacle, at the map's edge) would otherwise keep
        # its evidence and its belief, be chosen every time, and leave the agent waiting
        # with nothing to walk to (seen on the 240-episode set: 259 steps of turning in
        # place in house_0009_ep005).
        candidates = [f for f in candidates
                      if math.isfinite(self._at(state, from_agent, f.viewpoint_xy_m))]
        if not candidates:
            return []
        by_region, _ = view.frontiers_by_node(candidates, "region")
        outside = list(candidates)    # r_u: the global frontier tour (module docstring)
        level = self._level(state, view, [n.id for n in view.layer("region")], by_region,
                            outside, from_agent, seed_offset=0)
        if level is None:
            return []

        def zone_level(region_id: str) -> LevelProblem | None:
            if self.hs.levels < 2:
                return None
            zones = [z for z in view.nodes[region_id].children if z in view.nodes]
            in_region = by_region.get(region_id, [])
            by_zone, _ = view.frontiers_by_node(in_region, "zone")
            return self._level(state, view, zones, by_zone, [], from_agent, seed_offset=1)

        kind, node = hierarchical_select(level, zone_level)
        if kind == "visit_unexplored" and self.hs.unexplored == "prior":
            outside = self._most_promising(view, candidates)
        elif kind == "visit_unexplored" and self.hs.unexplored == "lookahead":
            outside = self._lookahead(state, view, candidates, from_agent)
        log.debug("step %d: %s %s (region belief %s; %d frontiers)", state.step, kind, node,
                  {a: round(b, 3) for a, b in zip(level.planner.sim.actions, level.belief,
                                                  strict=True)}, len(candidates))
        self.choice = (kind, node)
        self._decided_step = state.step
        self.choice_counts[kind] += 1
        if kind == "visit_unexplored":
            chosen = outside
        elif kind == "visit_region":
            chosen = by_region.get(node, [])
        else:
            chosen = view.frontiers_by_node(candidates, "zone")[0].get(node, [])
        self._chosen = {f.id for f in chosen}
        return chosen

    # --- frontier values (the zone priors) ---------------------------------------------
    def frontier_value(self, view: GraphView, frontier: Frontier) -> float:
        """The prior of the zone ``frontier`` lies in (else of the zone within
        ``nearby_m``, else of that zone's region); near no node (or before the gateway has
        answered), r_u's prior under the ``reference`` rule, else FALLBACK_PRIOR."""
        zone = self._frontier_zone(view, frontier)
        if zone is not None:
            for node_id in (zone, view.region_of(zone)):
                if node_id is not None and node_id in view.nodes:
                    prior = self.priors.get(view.nodes[node_id].description)
                    if prior is not None:
                        return float(prior)
        reference = self.unexplored_p()
        return FALLBACK_PRIOR if reference is None else float(reference)

    def _frontier_zone(self, view: GraphView, frontier: Frontier) -> str | None:
        """The zone ``frontier`` lies in, else the nearest within ``nearby_m``."""
        return view.zone_at(frontier.centroid_xy_m) or self._nearby_zone(view, frontier)

    def _nearby_zone(self, view: GraphView, frontier: Frontier) -> str | None:
        best, best_d = None, self.hs.nearby_m
        for zone in view.layer("zone"):
            d = math.dist(zone.centroid_xy_m, frontier.centroid_xy_m)
            if d <= best_d:
                best, best_d = zone.id, d
        return best

    def _most_promising(self, view: GraphView, candidates: list[Frontier]) -> list[Frontier]:
        """The frontiers whose value is within ``unexplored_margin`` of the best: where
        unexplored space is entered from the zones that look most like the target's
        surroundings (r_u's prior is high exactly when no explored region scores well, and
        then the zones still order the frontiers). ``candidates``: the reachable frontiers,
        not empty (:meth:`_choose` keeps only those)."""
        scored = [(self.frontier_value(view, f), f) for f in candidates]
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
        for f in candidates:     # reachable ones (:meth:`_choose` keeps only those)
            zone = self._frontier_zone(view, f)
            groups.setdefault(zone or f"frontier:{f.id}", []).append(f)
        if len(groups) <= 1:
            return list(candidates)
        reach = {f.id: self._at(state, from_agent, f.viewpoint_xy_m) for f in candidates}
        ids = sorted(groups)
        tau_g = ig_threshold(self.target)
        p = [self.frontier_value(view, groups[g][0]) for g in ids]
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
                        num_sims=self.hs.num_sims,
                        seed=self.hs.seed + 7919 * state.step + 2)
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
        priors = {i: self.priors.get(view.nodes[i].description) for i in ids}
        gains = ({i: [float(f.info_gain_cells) for f in grouped.get(i, [])] for i in ids}
                 if self.hs.evidence else {i: [1.0 + tau_g] for i in ids})
        outside_gains = ([float(f.info_gain_cells) for f in outside] if self.hs.evidence
                         else [1.0 + tau_g] * bool(outside))
        b = belief(priors, gains, outside_gains, tau_g, self.unexplored_p())
        nodes = [AGENT, *ids]
        cost = np.full((len(nodes), len(nodes)), np.inf)
        cost[1:, 1:] = view.travel_costs(ids)
        for k, i in enumerate(ids, start=1):
            cost[0, k] = cost[k, 0] = self._at(state, from_agent, view.point(i))
        np.fill_diagonal(cost, 0.0)
        to_u = [min((self._at(state, from_agent, f.viewpoint_xy_m) for f in outside),
                    default=math.inf)]
        to_u += [min((math.dist(view.point(i), f.viewpoint_xy_m) for f in outside),
                     default=math.inf) for i in ids]
        if not (np.isfinite(cost[0, 1:]).any() or math.isfinite(to_u[0])):
            return None   # nothing reachable from here on M_t: the caller falls back
        nodes, cost = add_virtual_node(nodes, cost, UNEXPLORED, to_u)
        sim = GraphSim(nodes, cost, agent=AGENT, actions=[*ids, UNEXPLORED],
                       r_succ=self.hs.r_succ, lam=self.hs.lam)
        planner = POUCT(sim, horizon=self.hs.horizon, gamma=self.hs.gamma,
                        num_sims=self.hs.num_sims, seed=self.hs.seed + 7919 * state.step
                        + seed_offset)
        return LevelProblem(planner, [b[a] for a in sim.actions], UNEXPLORED, AGENT)

    def _first_of_tour(self, state: MapState, frontiers: list[Frontier],
                       from_agent: np.ndarray) -> Frontier | None:
        points = [f for f in frontiers if np.isfinite(self._at(state, from_agent,
                                                                f.viewpoint_xy_m))]
        if not points:
            return None
        n = len(points) + 1
        cost = np.zeros((n, n))
        for j, f in enumerate(points, start=1):
            cost[0, j] = self._at(state, from_agent, f.viewpoint_xy_m)
            for k, g in enumerate(points, start=1):
                cost[j, k] = math.dist(f.viewpoint_xy_m, g.viewpoint_xy_m)
        order = open_tour(cost, seed=self.hs.seed).order
        return points[order[0] - 1] if order else None
