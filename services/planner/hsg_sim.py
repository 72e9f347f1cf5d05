"""A small, pure simulator of the HSG macro-action POMDP (paper Sec. 5.2, Eq. 8).

The model that the POUCT planner (``services.planner.pouct``) searches:

* **State** s = (HSG_t, agent node, target hypothesis). HSG_t is held fixed during a search,
  so it lives in the simulator as a travel-cost matrix (shortest-path lengths in metres on
  the weighted node graph, :func:`shortest_path_costs`). A :class:`State` then only holds the
  agent's node, the hypothesised target (an action index, sampled from the belief b by
  :meth:`GraphSim.sample_state`), the nodes visited in this simulation and whether the
  target has been found.
* **Action** a = visit(node) for one of the action nodes: the agent moves to that node.
* **Observation** o ∈ {found, not_found}. A visit of the hypothesised target node finds it
  with probability q(a) (``find``; issue 23's "a simulator that can be surprised": how much
  of the node is unobserved and the detector's recall, :mod:`.openings`), a visit of any
  other node never does. The target does not move: a node visited without finding it may
  be visited again, and finds it with q(a) again (the detector's errors are its own).
  With every q = 1 (the default) found is "the visited node is the target", deterministic,
  as in the paper's simulator; the RNG is only drawn for q < 1.
* **Reward** (Eq. 8): u(o, s, a) = R(o) − λ·(c_move(s, a) + c_search(a)) with
  R(found) = R_succ, R(not_found) = 0, c_move the shortest-path length from the agent's
  node to the goal, and c_search(a) (``search_cost``, default 0) what searching inside the
  node costs (the tour through its frontiers). A simulated episode ends on found (or at
  the planner's horizon H).

Virtual nodes (the hierarchy's r_u "unexplored space" and z_u, paper Alg. 1) are ordinary
nodes of the cost matrix: :func:`add_virtual_node` appends one, with the travel cost from
every node being the distance from that node to the nearest frontier not covered by the
known nodes (the caller computes it, e.g. on the occupancy map). Paths are never routed
through a virtual node: its costs are direct entries, not edges.

The agent may stand at a node that is no action target (an extra "agent" node); pass
``actions`` to name the nodes that may be visited.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path


class Observation(IntEnum):
    NOT_FOUND = 0
    FOUND = 1


class State(NamedTuple):
    agent: int  # index into GraphSim.nodes of the node the agent is at
    target: int  # index into GraphSim.actions of the hypothesised target node
    visited: int  # bitmask over action indices visited in this simulation
    done: bool = False  # the target was found: the simulated episode is over


def shortest_path_costs(
    nodes: Sequence[str], edges: Sequence[tuple[str, str, float]]
) -> np.ndarray:
    """All-pairs shortest-path lengths (metres) on the undirected graph ``edges``.

    Each edge is (a, b, length_m); of parallel edges the shortest counts. Unreachable pairs
    are ``inf``; the diagonal is 0.
    """
    index = {node: i for i, node in enumerate(nodes)}
    if len(index) != len(nodes):
        raise ValueError("node ids must be unique")
    best: dict[tuple[int, int], float] = {}
    for a, b, length in edges:
        if length < 0 or not np.isfinite(length):
            raise ValueError(f"edge {a}-{b}: length must be finite and >= 0, got {length}")
        i, j = sorted((index[a], index[b]))
        if i != j:
            best[i, j] = min(length, best.get((i, j), np.inf))
    n = len(nodes)
    rows = np.fromiter((i for i, _ in best), dtype=np.int64, count=len(best))
    cols = np.fromiter((j for _, j in best), dtype=np.int64, count=len(best))
    lengths = np.fromiter(best.values(), dtype=float, count=len(best))
    # Explicit zeros in a sparse matrix are edges for csgraph, so 0 m edges survive.
    graph = csr_matrix((lengths, (rows, cols)), shape=(n, n))
    return shortest_path(graph, method="D", directed=False)


def add_virtual_node(
    nodes: Sequence[str], cost: np.ndarray, node_id: str, cost_to: Sequence[float]
) -> tuple[list[str], np.ndarray]:
    """Append a virtual node (r_u or z_u) to a node list and its cost matrix.

    ``cost_to[i]`` is the travel cost from ``nodes[i]`` to the virtual node: the distance
    from that node to the nearest frontier not covered by the known nodes (``inf`` when
    there is none). The cost is symmetric; the virtual node's own diagonal entry is 0.
    """
    to = np.asarray(cost_to, dtype=float)
    if to.shape != (len(nodes),):
        raise ValueError(f"cost_to needs {len(nodes)} entries, got shape {to.shape}")
    n = len(nodes)
    out = np.zeros((n + 1, n + 1))
    out[:n, :n] = cost
    out[n, :n] = to
    out[:n, n] = to
    return [*nodes, node_id], out


class GraphSim:
    """Generative model G(s, a) -> (s', o, r) of the macro-action POMDP (Eq. 8).

    ``nodes``: ids of all nodes, ``cost``: their symmetric travel-cost matrix (metres,
    ``inf`` = unreachable), ``agent``: the node the agent is at, ``actions``: the nodes that
    may be visited (default: all), ``r_succ``: R_succ, ``lam``: λ per metre, ``revisit``:
    whether an action node already visited in the simulation stays a legal action; with
    ``False`` it is dropped from the legal actions. ``find`` (q per action, in [0, 1]; 0: a
    visit cannot find it there) and ``search_cost`` (metres per action, >= 0): the module
    docstring; None: 1 and 0.
    """

    def __init__(
        self,
        nodes: Sequence[str],
        cost: np.ndarray,
        *,
        agent: str,
        actions: Sequence[str] | None = None,
        r_succ: float = 10.0,
        lam: float = 0.1,
        revisit: bool = True,
        find: Sequence[float] | None = None,
        search_cost: Sequence[float] | None = None,
    ) -> None:
        self.nodes = list(nodes)
        self._index = {node: i for i, node in enumerate(self.nodes)}
        if len(self._index) != len(self.nodes):
            raise ValueError("node ids must be unique")
        matrix = np.asarray(cost, dtype=float)
        n = len(self.nodes)
        if matrix.shape != (n, n):
            raise ValueError(f"cost must be {n}x{n}, got {matrix.shape}")
        if np.isnan(matrix).any() or (matrix < 0).any() or not np.allclose(matrix, matrix.T):
            raise ValueError("cost must be symmetric, without NaN, and >= 0")
        if r_succ <= 0 or lam < 0:
            raise ValueError("need r_succ > 0 and lam >= 0")
        self.actions = list(self.nodes if actions is None else actions)
        if not self.actions or len(set(self.actions)) != len(self.actions):
            raise ValueError("actions must be non-empty and unique")
        self._action_node = [self.node_index(a) for a in self.actions]
        self.agent = agent
        self.node_index(agent)
        self.r_succ = float(r_succ)
        self.lam = float(lam)
        self.revisit = revisit
        self.find = self._per_action("find", find, 1.0)
        if not all(0.0 <= q <= 1.0 for q in self.find):
            raise ValueError(f"find: each must be in [0, 1], got {self.find}")
        self.search_cost = self._per_action("search_cost", search_cost, 0.0)
        if not all(0.0 <= c < np.inf for c in self.search_cost):
            raise ValueError(f"search_cost: each must be finite and >= 0, got {self.search_cost}")
        self._certain = all(q >= 1.0 for q in self.find)
        self._cost = matrix.tolist()  # nested lists: fast scalar access in step()
        self._reachable = [
            tuple(a for a, node in enumerate(self._action_node) if np.isfinite(matrix[i, node]))
            for i in range(n)
        ]

    def _per_action(self, name: str, values: Sequence[float] | None, default: float
                    ) -> list[float]:
        if values is None:
            return [default] * len(self.actions)
        out = [float(v) for v in values]
        if len(out) != len(self.actions):
            raise ValueError(f"{name}: needs {len(self.actions)} entries, got {len(out)}")
        return out

    @property
    def num_actions(self) -> int:
        return len(self.actions)

    def node_index(self, node: str) -> int:
        try:
            return self._index[node]
        except KeyError:
            raise ValueError(f"unknown node {node!r}") from None

    def move_cost(self, agent: int, action: int) -> float:
        """c_move: the shortest-path length from node ``agent`` to action ``action``'s node."""
        return self._cost[agent][self._action_node[action]]

    def visit_cost(self, agent: int, action: int) -> float:
        """c_move + c_search: what a visit of ``action`` from node ``agent`` costs (m)."""
        return self._cost[agent][self._action_node[action]] + self.search_cost[action]

    def normalise_belief(self, belief: Sequence[float]) -> list[float]:
        """Check a belief (one weight per action, >= 0, positive sum); return it summing to 1."""
        b = np.asarray(belief, dtype=float)
        if b.shape != (self.num_actions,):
            raise ValueError(f"belief needs {self.num_actions} entries, got shape {b.shape}")
        if not np.isfinite(b).all() or (b < 0).any() or b.sum() <= 0:
            raise ValueError("belief must be finite, >= 0 and have a positive sum")
        return (b / b.sum()).tolist()

    def sample_state(
        self, belief: Sequence[float], rng: random.Random, agent: str | None = None
    ) -> State:
        """s ~ b: the target hypothesis drawn from ``belief``; the agent node is known."""
        start = self.node_index(self.agent if agent is None else agent)
        target = rng.choices(range(self.num_actions), weights=belief)[0]
        return State(start, target, 0)

    def legal_actions(self, state: State) -> tuple[int, ...]:
        """Action indices reachable from the agent's node (not yet visited unless revisit)."""
        reachable = self._reachable[state.agent]
        if self.revisit:
            return reachable
        return tuple(a for a in reachable if not state.visited >> a & 1)

    def step(self, state: State, action: int, rng: random.Random | None = None
             ) -> tuple[State, Observation, float]:
        """One macro-action visit(node): (s', o, u(o, s, a)) per Eq. 8. Deterministic when
        every q is 1; otherwise found is drawn from ``rng`` (required then)."""
        if state.done:
            raise ValueError("the simulated episode is over (target found)")
        node = self._action_node[action]
        found = action == state.target
        if found and not self._certain:
            if rng is None:
                raise ValueError("step: an rng is needed where find < 1")
            found = rng.random() < self.find[action]
        reward = ((self.r_succ if found else 0.0)
                  - self.lam * (self._cost[state.agent][node] + self.search_cost[action]))
        next_state = State(node, state.target, state.visited | 1 << action, found)
        return next_state, Observation.FOUND if found else Observation.NOT_FOUND, reward
