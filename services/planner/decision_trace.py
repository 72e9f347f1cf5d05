"""hsg's decisions as records (``planner.hsg.trace``): what each level of Alg. 1 weighed.

For every decision the agent keeps a :class:`~hsgnav.contracts.messages.GraphDecision`:
the choice, the frontier it set out for, greedy-semantic's pick from the same frontiers,
map and priors, and per level (region, then zone) every option POUCT had, with the numbers
it decided on: the belief weight w, the find probability q, the travel from the agent and
the search inside the node (the costs of :class:`~.hsg_sim.GraphSim`), and the root's
Q(b, a) and N(b, a). Reading a trace never changes a decision: the records are built from
the problems and search results the decision made anyway (the callback of
:func:`~.pouct.hierarchical_select`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from hsgnav.contracts.messages import GraphLevel, NodeOption
from services.planner.pouct import LevelProblem, SearchResult


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def option_kind(level: str, problem: LevelProblem, action: str) -> str:
    """``rest`` for the level's virtual node (r_u, z_u), ``opening`` for unexplored space
    beyond one region's frontiers, else the level (``region``, ``zone``)."""
    if action == problem.unexplored:
        return "rest"
    if action in problem.openings:
        return "opening"
    return level


def level_record(level: str, problem: LevelProblem, result: SearchResult,
                 describe: Callable[[str], str | None],
                 members: Callable[[str], Iterable[int]]) -> GraphLevel:
    """One level's problem and search (module docstring); ``describe(node id)``: the scene
    graph's description of a node, None for one it does not hold; ``members(action)``: the
    ids of the frontiers a visit of it tours."""
    sim = problem.planner.sim
    agent = sim.node_index(problem.agent_node) if problem.agent_node is not None else None
    options = []
    for k, action in enumerate(sim.actions):
        kind = option_kind(level, problem, action)
        options.append(NodeOption(
            id=action, kind=kind,
            description=describe(action) if kind in ("region", "zone") else None,
            weight=float(problem.belief[k]), find=float(sim.find[k]),
            travel_m=None if agent is None else _finite(sim.move_cost(agent, k)),
            search_m=float(sim.search_cost[k]),
            q_value=_finite(result.q.get(action, -math.inf)),
            visits=int(result.visits.get(action, 0)),
            frontiers=sorted(int(i) for i in members(action))))
    return GraphLevel(level=level, chosen=result.action, options=options)
