r"""Alg. 1's two levels with unexplored space as nodes (issue 23; ``planner.hsg.unexplored``
"nodes"): the problems POUCT solves, for one decision of :class:`~.hsg_agent.Hsg`.

- **The region level**: visit(r) for each region r with reachable frontiers F(r), and
  visit(u) for each opening u (:mod:`.openings`: the frontiers that open from one region,
  clustered). Choosing an opening is Alg. 1's visit(r_u), there.
- **The zone level**, inside a region r*: visit(z) for each of its zones with frontiers
  F(z), and z_u, "the unexplored rest of r*", whose frontiers are all of F(r*) and whose
  prior is r*'s "a room next to" one. z* = z_u is Alg. 1's region-level search, visit(r*).

Belief weights w and find probabilities q per node are :mod:`.openings`'s. Travel costs:
the geodesic distance on M_t from the agent to a node (a region's or zone's anchor, or
its nearest frontier's view point where the anchor is out of reach; an opening's nearest
view point), the graph's shortest paths between regions or zones
(:meth:`GraphView.travel_costs`), and straight lines between anything and an opening's
view points. A node's search cost is the nearest-neighbour chain through its frontiers'
view points, from the one nearest the agent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hsgnav.contracts.messages import Frontier
from services.planner.belief import FALLBACK_PRIOR, UNEXPLORED, ig_threshold
from services.planner.follower import field_at
from services.planner.graph_choice import GraphKnowledge, beyond, beyond_id
from services.planner.graph_view import GraphView
from services.planner.hsg_sim import GraphSim
from services.planner.map_state import MapState
from services.planner.openings import (
    chain_length,
    find_probability,
    not_found_yet,
    opening_evidence,
    openings,
    unobserved_share,
)
from services.planner.pouct import POUCT, LevelProblem

if TYPE_CHECKING:
    from services.planner.hsg_agent import HsgSettings

AGENT = "agent"


@dataclass(frozen=True)
class _Node:
    """One action of a level: its frontiers, belief weight, q, and where it is."""

    id: str
    frontiers: list[Frontier]
    weight: float
    find: float
    point: tuple[float, float] | None     # a graph node's anchor; None for unexplored space


class Levels:
    """The problems of one decision (module docstring); :attr:`frontiers` maps every
    action id of either level to the frontiers its visit tours."""

    def __init__(self, state: MapState, view: GraphView, knowledge: GraphKnowledge,
                 candidates: list[Frontier], from_agent: np.ndarray, target: str,
                 settings: HsgSettings, seed: int) -> None:
        self.state, self.view, self.knowledge = state, view, knowledge
        self.from_agent, self.s, self.seed = from_agent, settings, seed
        self.tau_g = ig_threshold(target)
        self._reach = {f.id: field_at(state, from_agent, f.viewpoint_xy_m) for f in candidates}
        self._zone = {f.id: knowledge.frontier_zone(f) for f in candidates}
        self._region = {f.id: view.region_of(self._zone[f.id]) for f in candidates}
        self.by_region: dict[str, list[Frontier]] = {}
        for f in candidates:
            if self._region[f.id] is not None:
                self.by_region.setdefault(self._region[f.id], []).append(f)
        self.openings = openings(candidates, lambda f: self._region[f.id],
                                 settings.opening_link_m)
        self.frontiers: dict[str, list[Frontier]] = {}

    # --- the two levels --------------------------------------------------------------
    def region_level(self) -> LevelProblem | None:
        nodes = [self._explored(r, self.by_region[r]) for r in sorted(self.by_region)]
        for u in self.openings:
            prior = (self.knowledge.unexplored_p() if u.region is None
                     else self._prior(beyond_id(u.region),
                                      beyond(self.view.nodes[u.region].description)))
            nodes.append(self._unexplored(u.id, list(u.frontiers), prior))
        return self._problem(nodes, unexplored=None,
                             openings=tuple(u.id for u in self.openings), seed_offset=0)

    def zone_level(self, region_id: str) -> LevelProblem | None:
        """r*'s zones with frontiers, and z_u (module docstring); None without zones."""
        in_region = self.by_region.get(region_id, [])
        zones = [z for z in self.view.nodes[region_id].children if z in self.view.nodes]
        grouped = {z: [f for f in in_region if self._zone[f.id] == z] for z in zones}
        nodes = [self._explored(z, fs) for z, fs in grouped.items() if fs]
        if not nodes:
            return None
        prior = self._prior(beyond_id(region_id), beyond(self.view.nodes[region_id].description))
        nodes.append(self._unexplored(UNEXPLORED, in_region, prior))
        self.frontiers[UNEXPLORED] = in_region      # z* = z_u: visit(r*)
        return self._problem(nodes, unexplored=UNEXPLORED, openings=(), seed_offset=1)

    # --- nodes -----------------------------------------------------------------------
    def _prior(self, node_id: str, description: str | None) -> float:
        value = self.knowledge.prior(node_id, description)
        return FALLBACK_PRIOR if value is None else float(value)

    def _explored(self, node_id: str, frontiers: list[Frontier]) -> _Node:
        node = self.view.nodes[node_id]
        prior = self._prior(node_id, node.description)
        if not self.s.evidence:
            return _Node(node_id, frontiers, prior, self.s.recall, self.view.point(node_id))
        gain = float(sum(f.info_gain_cells for f in frontiers))
        share = unobserved_share(gain, node.area_m2, self.state.grid.cell_m)
        if self.s.seen == "dropped":
            return _Node(node_id, frontiers, prior * share, self.s.recall,
                         self.view.point(node_id))
        return _Node(node_id, frontiers, prior * not_found_yet(share, self.s.recall),
                     find_probability(share, self.s.recall, self.s.relook),
                     self.view.point(node_id))

    def _unexplored(self, node_id: str, frontiers: list[Frontier],
                    prior: float | None) -> _Node:
        prior = FALLBACK_PRIOR if prior is None else prior
        gain = float(sum(f.info_gain_cells for f in frontiers))
        weight = prior * opening_evidence(gain, self.tau_g) if self.s.evidence else prior
        return _Node(node_id, frontiers, weight, self.s.recall, None)

    # --- the simulator ---------------------------------------------------------------
    def _problem(self, nodes: list[_Node], unexplored: str | None, openings: tuple[str, ...],
                 seed_offset: int) -> LevelProblem | None:
        nodes = [n for n in nodes if n.frontiers]
        if not nodes:
            return None
        if self.s.twins == "merge":
            nodes = merge_twins(nodes)
        for n in nodes:
            self.frontiers.setdefault(n.id, n.frontiers)
        ids = [n.id for n in nodes]
        cost = self._costs(nodes)
        if not np.isfinite(cost[0, 1:]).any():
            return None
        search = [self._search_cost(n.frontiers) for n in nodes]
        sim = GraphSim([AGENT, *ids], cost, agent=AGENT, actions=ids, r_succ=self.s.r_succ,
                       lam=self.s.lam, find=[n.find for n in nodes], search_cost=search)
        weights = [n.weight for n in nodes]
        if sum(weights) <= 0:
            weights = [1.0] * len(nodes)
        planner = POUCT(sim, horizon=self.s.horizon, gamma=self.s.gamma,
                        num_sims=self.s.num_sims, rollout=self.s.rollout,
                        end_plans=self.s.end_plans,
                        seed=self.seed + 7919 * self.state.step + seed_offset)
        openings = tuple(o for o in openings if o in ids)
        unexplored = unexplored if unexplored in ids else None
        return LevelProblem(planner, weights, unexplored, AGENT, openings)

    def _costs(self, nodes: list[_Node]) -> np.ndarray:
        """The symmetric travel costs of [agent, *nodes] (module docstring)."""
        n = len(nodes) + 1
        cost = np.full((n, n), np.inf)
        graph_nodes = [k for k, node in enumerate(nodes) if node.point is not None]
        graph_ids = [nodes[k].id for k in graph_nodes]
        between = self.view.travel_costs(graph_ids) if graph_ids else np.zeros((0, 0))
        for a, k in enumerate(graph_nodes):
            for b, j in enumerate(graph_nodes):
                cost[k + 1, j + 1] = between[a, b]
        for k, node in enumerate(nodes):
            cost[0, k + 1] = cost[k + 1, 0] = self._to_agent(node)
            for j in range(k + 1, len(nodes)):
                other = nodes[j]
                if node.point is None or other.point is None:
                    cost[k + 1, j + 1] = cost[j + 1, k + 1] = _straight(node, other)
        np.fill_diagonal(cost, 0.0)
        return cost

    def _to_agent(self, node: _Node) -> float:
        """To a graph node's anchor, or, where the anchor is out of reach on M_t (inside
        an obstacle's inflation), to its nearest frontier; to unexplored space's nearest
        view point."""
        nearest = min(self._reach[f.id] for f in node.frontiers)
        if node.point is None:
            return nearest
        anchor = field_at(self.state, self.from_agent, node.point)
        return anchor if math.isfinite(anchor) else nearest

    def _search_cost(self, frontiers: list[Frontier]) -> float:
        ordered = sorted(frontiers, key=lambda f: (self._reach[f.id], f.id))
        return chain_length([f.viewpoint_xy_m for f in ordered])


def merge_twins(nodes: list[_Node]) -> list[_Node]:
    """Options that tour the very same frontiers are one walk: one option, whose belief
    weight is the sum of theirs and whose find probability keeps the expected find mass,
    q = Σ w·q / Σ w. The one kept is the graph node (a region or zone: a choice of it goes
    on to the zone level, or is visit(r*)), else the first; the order is kept."""
    groups: dict[frozenset[int], list[_Node]] = {}
    for n in nodes:
        groups.setdefault(frozenset(f.id for f in n.frontiers), []).append(n)
    out = []
    for n in nodes:
        group = groups[frozenset(f.id for f in n.frontiers)]
        if len(group) == 1:
            out.append(n)
            continue
        keep = next((g for g in group if g.point is not None), group[0])
        if n is not keep:
            continue
        weight = sum(g.weight for g in group)
        find = (sum(g.weight * g.find for g in group) / weight if weight > 0
                else max(g.find for g in group))
        out.append(_Node(keep.id, keep.frontiers, weight, find, keep.point))
    return out


def _straight(a: _Node, b: _Node) -> float:
    """The straight line between two nodes, where one of them is unexplored space: from
    the other's point (or any of its view points) to its nearest view point."""
    ends_a = [a.point] if a.point is not None else [f.viewpoint_xy_m for f in a.frontiers]
    ends_b = [b.point] if b.point is not None else [f.viewpoint_xy_m for f in b.frontiers]
    return min(math.dist(p, q) for p in ends_a for q in ends_b)

