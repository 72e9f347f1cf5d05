"""The ``greedy-semantic`` baseline: VLFM's frontier choice on our scene graph.

VLFM (Yokoyama et al., 2024) keeps a value map of image-text similarity and walks to the
frontier whose value is highest, with no lookahead and no travel cost. Here the value of a
frontier is the gateway's prior of the scene-graph node it lies in: its zone, else the zone
nearest to it within ``HsgAgentSettings.nearby_m`` (a frontier is at the edge of the
known map, often just outside every zone), else the region of that zone; frontiers near no
node get ``FALLBACK_PRIOR``, or with ``unexplored_prior=reference`` the gateway's prior of an
unexplored room (``HsgAgent.frontier_value``). Ties (values within
``tie_margin``) go to the geodesically nearest frontier. Same services, same priors, same
motion as ``hsg``: the only difference is the decision rule, which is what the comparison
is for.

``order="tour"`` breaks the ties as hsg's local planner does instead (Sec. 5.4): the first
frontier of the open tour through all the tied ones, from the agent. That is hsg with every
decision visit(r_u) under ``unexplored=prior``, so the pair hsg and greedy-semantic with
``order="tour"`` isolates what POUCT's region and zone choices add, and greedy-semantic
against its ``tour`` variant what the tour adds to VLFM's rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsgnav.contracts.messages import Frontier
from services.planner.hsg_agent import GREEDY_TIE_MARGIN, HsgAgent, HsgAgentSettings
from services.planner.map_state import MapState

GREEDY_ORDERS = ("nearest", "tour")


@dataclass(frozen=True)
class GreedySettings:
    tie_margin: float = GREEDY_TIE_MARGIN   # values this close count as equal ...
    order: str = "nearest"                  # ... then: the nearest, or the tour's first

    def __post_init__(self) -> None:
        if self.order not in GREEDY_ORDERS:
            raise ValueError(f"order: must be one of {', '.join(GREEDY_ORDERS)}, "
                             f"got '{self.order}'")


class GreedySemanticAgent(HsgAgent):
    compare_with_greedy = False

    def __init__(self, target_category: str, settings: HsgAgentSettings | None = None,
                 greedy: GreedySettings | None = None) -> None:
        super().__init__(target_category, settings)
        self.gs = greedy or GreedySettings()

    def _choose(self, state: MapState, candidates: list[Frontier],
                from_agent: np.ndarray) -> list[Frontier]:
        """The frontier to set out for (``nearest``), or the tied frontiers whose tour
        :meth:`HsgAgent._first_of_tour` starts (``tour``); [] if none is reachable."""
        if self.gs.order == "tour":
            tied = self._greedy_ties(state, candidates, from_agent, self.gs.tie_margin)
            chosen = [f for _, f in tied]
        else:
            best = self._greedy_pick(state, candidates, from_agent, self.gs.tie_margin)
            chosen = [] if best is None else [best]
        if not chosen:
            return []
        self.choice = ("visit_frontier", str(chosen[0].id) if len(chosen) == 1 else None)
        self._decided_step = state.step
        self.choice_counts["visit_frontier"] += 1
        self._chosen = {f.id for f in chosen}
        return chosen
