"""What the scene-graph choosers share: the graph and priors they read, the frontier value
of greedy-semantic's rule, and the commitment to a choice.

- :class:`GraphKnowledge`: the latest ``hsg/graph`` (a :class:`GraphView`) and the
  gateway's prior of each region and zone description (the planner service keeps both
  current); with ``beyond``, also of "a room next to" each region (:func:`beyond`, what
  hsg's nodes of unexplored space ask). A frontier's value is the prior of the zone it
  lies in, else of the zone within ``nearby_m``, else of that zone's region; near no
  node, r_u's prior under the ``reference`` rule, else ``FALLBACK_PRIOR``.
  A node whose description has changed and whose new prior has not landed yet (answers
  come k steps after the asking, issue 24) keeps the prior its last description had
  (:meth:`GraphKnowledge.prior`): the same place, seen less; ``FALLBACK_PRIOR`` only for a
  node never scored. With k = 0 every prior is in before the decision and this never
  applies.
- :class:`Commitment`: a chooser decides which node (or frontiers) to go to at most every
  ``redecide_every`` steps (sooner when it calls :meth:`Commitment.expire` on an event),
  keeps that choice while its frontiers last, and walks them in
  the order of an open ATSP tour from the agent (:mod:`.tour`; first leg geodesic, the
  others straight-line): the paper's Sec. 5.4 local planner.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass

import msgspec
import numpy as np

from hsgnav.contracts.messages import Frontier
from services.planner.belief import (
    FALLBACK_PRIOR,
    UNEXPLORED,
    UNEXPLORED_DESCRIPTION,
    check_unexplored_rule,
)
from services.planner.follower import field_at
from services.planner.graph_view import GraphView
from services.planner.map_state import MapState
from services.planner.tour import open_tour

# frontier values this close count as equal: greedy-semantic takes the nearest of them, and
# hsg's visit(r_u) under "prior" visits all of them (HsgSettings.unexplored_margin)
GREEDY_TIE_MARGIN = 0.02
BEYOND = "a room next to {}"     # the space past a region's frontiers, as the gateway is asked


def beyond(description: str) -> str:
    """What the gateway is asked for the unexplored space past a region's frontiers."""
    return BEYOND.format(description)


def beyond_id(region_id: str) -> str:
    """The id that :func:`beyond`'s question of region ``region_id`` goes by."""
    return f"{region_id}:beyond"


class GraphChoiceSettings(msgspec.Struct, frozen=True, kw_only=True,
                          forbid_unknown_fields=True):
    """``planner.graph.*``: shared by hsg and greedy-semantic."""

    redecide_every: int = 10         # steps between decisions
    nearby_m: float = 2.0            # a frontier outside every zone takes a zone this close
    # r_u's prior (belief.py): "complement" = 1 - the best explored prior; "reference" = the
    # gateway's prior of UNEXPLORED_DESCRIPTION, which also values the frontiers near no node
    unexplored_prior: str = "complement"

    def __post_init__(self) -> None:
        check_unexplored_rule(self.unexplored_prior)
        if self.redecide_every < 1 or self.nearby_m < 0:
            raise ValueError("redecide_every >= 1 and nearby_m >= 0 are required, got "
                             f"{self.redecide_every}, {self.nearby_m}")


class GraphKnowledge:
    """The latest scene graph and the priors of its descriptions (module docstring)."""

    def __init__(self, settings: GraphChoiceSettings, beyond: bool = False) -> None:
        self.s = settings
        self.beyond = beyond
        self.reset()

    def reset(self) -> None:
        self.view: GraphView | None = None
        self.priors: dict[str, float] = {}     # description -> the gateway's prior
        self._last: dict[str, float] = {}      # node id -> the prior last landed for it

    def set_graph(self, view: GraphView) -> None:
        self.view = view

    def land(self, scores: dict[str, tuple[str, float]]) -> None:
        """The gateway's priors: ``{node id (or :func:`beyond_id`): (description, p)}``."""
        for node_id, (description, p) in scores.items():
            self.priors[description] = p
            self._last[node_id] = p

    def prior(self, node_id: str, description: str | None) -> float | None:
        """The prior of ``description``, else (not landed yet) the one last landed for
        ``node_id``'s earlier description; None when neither (module docstring)."""
        value = None if description is None else self.priors.get(description)
        return self._last.get(node_id) if value is None else value

    def descriptions(self) -> dict[str, str]:
        """Region and zone descriptions of the latest graph that have no prior yet (and,
        under the ``reference`` rule, r_u's :data:`UNEXPLORED_DESCRIPTION`; with
        ``beyond``, each region's :func:`beyond`), by an id unique in the request."""
        if self.view is None:
            return {}
        missing = {n.id: n.description for n in self.view.graph.nodes
                   if n.layer in ("region", "zone") and n.description not in self.priors}
        if self.beyond:
            for n in self.view.layer("region"):
                if beyond(n.description) not in self.priors:
                    missing[beyond_id(n.id)] = beyond(n.description)
        if self.s.unexplored_prior == "reference" and UNEXPLORED_DESCRIPTION not in self.priors:
            missing[UNEXPLORED] = UNEXPLORED_DESCRIPTION
        return missing

    def unexplored_p(self) -> float | None:
        """r_u's prior under the ``reference`` rule once the gateway has scored it; None
        otherwise (the belief then uses the ``complement`` rule)."""
        if self.s.unexplored_prior != "reference":
            return None
        return self.priors.get(UNEXPLORED_DESCRIPTION)

    def frontier_value(self, frontier: Frontier) -> float:
        """The prior of the zone ``frontier`` lies in (module docstring)."""
        view = self.view
        assert view is not None
        zone = self.frontier_zone(frontier)
        if zone is not None:
            for node_id in (zone, view.region_of(zone)):
                if node_id is not None and node_id in view.nodes:
                    prior = self.prior(node_id, view.nodes[node_id].description)
                    if prior is not None:
                        return float(prior)
        reference = self.unexplored_p()
        return FALLBACK_PRIOR if reference is None else float(reference)

    def frontier_zone(self, frontier: Frontier) -> str | None:
        """The zone ``frontier`` lies in, else the nearest within ``nearby_m``."""
        view = self.view
        assert view is not None
        zone = view.zone_at(frontier.centroid_xy_m)
        if zone is not None:
            return zone
        best, best_d = None, self.s.nearby_m
        for node in view.layer("zone"):
            d = math.dist(node.centroid_xy_m, frontier.centroid_xy_m)
            if d <= best_d:
                best, best_d = node.id, d
        return best

    def greedy_ties(self, state: MapState, candidates: list[Frontier], from_agent: np.ndarray,
                    tie_margin: float = GREEDY_TIE_MARGIN) -> list[tuple[float, Frontier]]:
        """(geodesic distance on M_t, frontier) of the reachable ``candidates`` whose value
        is within ``tie_margin`` of the best reachable one (VLFM's rule before its
        tie-break); [] if none is reachable."""
        scored = []
        for f in candidates:
            d = field_at(state, from_agent, f.viewpoint_xy_m)
            if math.isfinite(d):
                scored.append((self.frontier_value(f), d, f))
        if not scored:
            return []
        top = max(v for v, _, _ in scored)
        return [(d, f) for v, d, f in scored if v >= top - tie_margin]

    def greedy_pick(self, state: MapState, candidates: list[Frontier], from_agent: np.ndarray,
                    tie_margin: float = GREEDY_TIE_MARGIN) -> Frontier | None:
        """greedy-semantic's choice: of :meth:`greedy_ties`, the nearest (then the lower
        id); None if none is reachable."""
        tied = self.greedy_ties(state, candidates, from_agent, tie_margin)
        return min(tied, key=lambda s: (s[0], s[1].id))[1] if tied else None


@dataclass(frozen=True)
class Choice:
    """A chooser's decision: its kind (visit_region, visit_zone, visit_unexplored,
    visit_frontier), the node (None for r_u or several frontiers) and its frontiers."""

    kind: str
    node: str | None
    frontiers: list[Frontier]


# (state, candidates, from_agent) -> a Choice, or None when nothing reachable was chosen
Pick = Callable[[MapState, list[Frontier], np.ndarray], Choice | None]


class Commitment:
    """Keeps a chooser's last :class:`Choice` for ``redecide_every`` steps while its
    frontiers last, and takes them in tour order (module docstring)."""

    def __init__(self, redecide_every: int, seed: int) -> None:
        self.redecide_every, self.seed = redecide_every, seed
        self.reset()

    def reset(self) -> None:
        self.choice: tuple[str, str | None] | None = None
        self.counts: collections.Counter[str] = collections.Counter()   # choices by kind
        self._chosen: set[int] = set()
        self._decided_step = -math.inf

    def next(self, state: MapState, candidates: list[Frontier], from_agent: np.ndarray,
             pick: Pick) -> tuple[Frontier | None, bool]:
        """The frontier to set out for, and whether ``pick`` decided anew for it."""
        chosen = [f for f in candidates if f.id in self._chosen]
        due = state.step - self._decided_step >= self.redecide_every
        decided = due or not chosen
        if decided:
            chosen = self._decide(state, candidates, from_agent, pick)
        best = self.first_of_tour(state, chosen or candidates, from_agent)
        if best is None and chosen:
            # The kept choice's frontiers went out of reach as the map grew: choose again.
            decided = True
            chosen = self._decide(state, candidates, from_agent, pick)
            best = self.first_of_tour(state, chosen or candidates, from_agent)
        return best, decided

    def expire(self) -> None:
        """Decide anew at the next :meth:`next` (an event: the graph changed, the choice's
        node was searched), whatever ``redecide_every`` says."""
        self._decided_step = -math.inf

    def _decide(self, state: MapState, candidates: list[Frontier], from_agent: np.ndarray,
                pick: Pick) -> list[Frontier]:
        choice = pick(state, candidates, from_agent)
        if choice is None:
            return []
        self.choice = (choice.kind, choice.node)
        self._decided_step = state.step
        self.counts[choice.kind] += 1
        self._chosen = {f.id for f in choice.frontiers}
        return choice.frontiers

    def first_of_tour(self, state: MapState, frontiers: list[Frontier],
                      from_agent: np.ndarray) -> Frontier | None:
        """The first of the open tour from the agent through the reachable ``frontiers``."""
        points = [f for f in frontiers
                  if np.isfinite(field_at(state, from_agent, f.viewpoint_xy_m))]
        if not points:
            return None
        n = len(points) + 1
        cost = np.zeros((n, n))
        for j, f in enumerate(points, start=1):
            cost[0, j] = field_at(state, from_agent, f.viewpoint_xy_m)
            for k, g in enumerate(points, start=1):
                cost[j, k] = math.dist(f.viewpoint_xy_m, g.viewpoint_xy_m)
        order = open_tour(cost, seed=self.seed).order
        return points[order[0] - 1] if order else None
