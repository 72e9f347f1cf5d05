"""POUCT over the HSG macro-action POMDP (paper Sec. 5.3, Eq. 9-10, Alg. 1).

Partially Observable UCT (Silver & Veness 2010, "Monte-Carlo Planning in Large POMDPs")
searched on the generative model of ``services.planner.hsg_sim`` (rewards per Eq. 8):

* The search tree alternates history nodes (:class:`_VNode`, one child per legal action)
  and action nodes (:class:`_QNode`, one child per observation). Only not_found has a
  child: found ends the simulated episode.
* Each simulation samples s ~ b at the root (the target hypothesis from the belief; the
  agent's node is known), descends with UCB1, Q(h, a) + c·sqrt(log N(h) / N(h, a)),
  trying untried actions first (in action order), expands one history node, then runs the
  rollout policy until found or depth H, and backs the discounted return Σ_k γ^k u_k up the
  visited path as running means. The rollout policy (``rollout``) is ``uniform``: a
  uniformly random legal action, revisits included (the paper's); or ``belief``: an
  unvisited action a with probability ∝ b(a)·q(a) / max(c_move(a) + c_search(a), 1 m), no
  revisits (issue 23, "rollouts that follow the belief"; q and c_search as the simulator
  has them, 1 and 0 by default). The simulator draws its observations from the planner's
  RNG.
* ``end_plans`` (default False): a plan may end after its first action, with return 0
  from there. Every history node below the root gets an action :data:`END`, and a
  rollout ends where no legal action's expected reward b'(a)·q(a)·R_succ − λ·(c_move(a) +
  c_search(a)) is positive, b' the belief after not_found at the nodes visited so far
  (b'(a) ∝ b(a)·(1 − q(a)) for those). Without it every simulated plan takes H visits
  (or finds the target): where every visit costs more than it is expected to win, a plan's
  value is mostly the travel its forced later visits cost, which favours a first visit
  among cheap neighbours over one far away (session 28's reading of session 27's traces;
  where revisits are legal, the tree can already end cheaply by staying, the rollouts
  cannot). Measured: it does not lift H = 3 on the far set (56.7 % against 53.3 %) and is
  below the default on the dev set (``benchmarks/results/plan_ends_s28``): off by default.
* Q(b, a) is the mean return of the root's child a (Eq. 9); the decision is
  argmax_a Q(b, a) (Eq. 10).

``exploration_c`` defaults to R_succ, the scale of the returns (as POMCP sets c to the
range of returns). ``horizon=0`` is the greedy ablation: no lookahead, the action with the
largest expected immediate reward b(a)·q(a)·R_succ − λ·(c_move(a) + c_search(a)) (Eq. 8 in
expectation over b and the observation).

:func:`hierarchical_select` is Alg. 1: POUCT at the region level over the regions plus r_u,
then, for a region r*, at the zone level over r*'s zones plus z_u.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

from services.planner.hsg_sim import GraphSim, Observation, State

ROLLOUTS = ("uniform", "belief")
END = -1    # ``end_plans``: the action that ends a simulated plan (below the root only)


@dataclass(frozen=True)
class SearchResult:
    action: str  # argmax_a Q(b, a)
    q: dict[str, float]  # Q(b, a) per legal root action (-inf: never simulated)
    visits: dict[str, int]  # N(b, a) per legal root action (0 for the greedy ablation)
    num_sims: int  # simulations run (0 for the greedy ablation)


class _QNode:
    __slots__ = ("n", "value", "children")

    def __init__(self) -> None:
        self.n = 0
        self.value = 0.0  # running mean of the returns through this action
        self.children: dict[Observation, _VNode] = {}


class _VNode:
    __slots__ = ("n", "actions", "children")

    def __init__(self, actions: tuple[int, ...]) -> None:
        self.n = 0
        self.actions = actions
        self.children = {a: _QNode() for a in actions}


class POUCT:
    """One POUCT decision per :meth:`plan` call on a fixed :class:`GraphSim`.

    Stops after ``num_sims`` simulations or ``time_budget_s`` seconds, whichever comes first
    (``num_sims=None``: time budget only). The RNG is ``random.Random(seed)``, owned by the
    planner: two planners with the same seed and inputs make identical decisions.
    """

    def __init__(
        self,
        sim: GraphSim,
        *,
        horizon: int = 3,
        gamma: float = 0.95,
        exploration_c: float | None = None,
        num_sims: int | None = 500,
        time_budget_s: float | None = None,
        seed: int = 0,
        rollout: str = "uniform",
        end_plans: bool = False,
    ) -> None:
        if horizon < 0 or not 0 < gamma <= 1:
            raise ValueError("need horizon >= 0 and 0 < gamma <= 1")
        if rollout not in ROLLOUTS:
            raise ValueError(f"rollout: must be one of {', '.join(ROLLOUTS)}, got '{rollout}'")
        if num_sims is None and time_budget_s is None:
            raise ValueError("give num_sims, time_budget_s or both")
        if (num_sims is not None and num_sims < 1) or (
            time_budget_s is not None and time_budget_s <= 0
        ):
            raise ValueError("num_sims and time_budget_s must be positive")
        self.sim = sim
        self.horizon = horizon
        self.gamma = gamma
        self.c = sim.r_succ if exploration_c is None else exploration_c
        self.num_sims = num_sims
        self.time_budget_s = time_budget_s
        self.rollout = rollout
        self.end_plans = end_plans
        self._rng = random.Random(seed)
        self._weights: list[float] = []

    def plan(self, belief: Sequence[float], agent_node: str | None = None) -> SearchResult:
        """Choose the next macro-action for ``belief`` (one weight per ``sim.actions``)."""
        weights = self.sim.normalise_belief(belief)
        self._weights = weights
        agent = self.sim.node_index(self.sim.agent if agent_node is None else agent_node)
        root_actions = self.sim.legal_actions(State(agent, 0, 0))
        if not root_actions:
            raise ValueError(f"no action node is reachable from {self.sim.nodes[agent]!r}")
        if self.horizon == 0:
            return self._greedy(weights, agent, root_actions)

        root = _VNode(root_actions)
        deadline = None if self.time_budget_s is None else time.perf_counter() + self.time_budget_s
        sims = 0
        while (self.num_sims is None or sims < self.num_sims) and (
            deadline is None or time.perf_counter() < deadline
        ):
            state = self.sim.sample_state(weights, self._rng, self.sim.nodes[agent])
            self._simulate(state, root, 0)
            sims += 1

        names = self.sim.actions
        q = {names[a]: (node.value if node.n else -math.inf) for a, node in root.children.items()}
        visits = {names[a]: node.n for a, node in root.children.items()}
        return SearchResult(max(q, key=q.__getitem__), q, visits, sims)

    def _greedy(self, weights: list[float], agent: int, actions: tuple[int, ...]) -> SearchResult:
        sim = self.sim
        q = {
            sim.actions[a]: weights[a] * sim.find[a] * sim.r_succ
            - sim.lam * sim.visit_cost(agent, a)
            for a in actions
        }
        return SearchResult(max(q, key=q.__getitem__), q, dict.fromkeys(q, 0), 0)

    def _select(self, vnode: _VNode) -> int:
        """UCB1 over the node's actions; an untried action first."""
        log_n = math.log(vnode.n) if vnode.n else 0.0
        best, best_value = vnode.actions[0], -math.inf
        for a in vnode.actions:
            child = vnode.children[a]
            if child.n == 0:
                return a
            value = child.value + self.c * math.sqrt(log_n / child.n)
            if value > best_value:
                best, best_value = a, value
        return best

    def _simulate(self, state: State, vnode: _VNode, depth: int) -> float:
        """One descent from ``vnode`` (``depth`` actions taken); returns the discounted return."""
        if not vnode.actions:
            return 0.0
        action = self._select(vnode)
        qnode = vnode.children[action]
        if action == END:
            vnode.n += 1
            qnode.n += 1      # its value, the mean of returns of 0, stays 0
            return 0.0
        next_state, obs, reward = self.sim.step(state, action, self._rng)
        future = 0.0
        if not next_state.done and depth + 1 < self.horizon:
            child = qnode.children.get(obs)
            if child is None:  # expand one node per simulation, then roll out from it
                actions = self.sim.legal_actions(next_state)
                qnode.children[obs] = _VNode((*actions, END) if self.end_plans and actions
                                             else actions)
                future = self._rollout(next_state, depth + 1)
            else:
                future = self._simulate(next_state, child, depth + 1)
        ret = reward + self.gamma * future
        vnode.n += 1
        qnode.n += 1
        qnode.value += (ret - qnode.value) / qnode.n
        return ret

    def _rollout(self, state: State, depth: int) -> float:
        """The rollout policy's actions until found or depth H: Σ_k γ^k u_k."""
        total, discount = 0.0, 1.0
        while not state.done and depth < self.horizon:
            action = self._rollout_action(state)
            if action is None or (self.end_plans and not self._worth_a_visit(state)):
                break
            state, _, reward = self.sim.step(state, action, self._rng)
            total += discount * reward
            discount *= self.gamma
            depth += 1
        return total

    def _worth_a_visit(self, state: State) -> bool:
        """``end_plans``: whether some legal action's expected reward is positive under
        the belief after not_found at the nodes ``state`` has visited (module docstring)."""
        sim = self.sim
        post = [w * (1.0 - sim.find[a]) if state.visited >> a & 1 else w
                for a, w in enumerate(self._weights)]
        total = sum(post)
        if total <= 0:
            return False
        return any(post[a] / total * sim.find[a] * sim.r_succ
                   > sim.lam * sim.visit_cost(state.agent, a)
                   for a in sim.legal_actions(state))

    def _rollout_action(self, state: State) -> int | None:
        actions = self.sim.legal_actions(state)
        if self.rollout == "uniform":
            return self._rng.choice(actions) if actions else None
        fresh = [a for a in actions if not state.visited >> a & 1]
        if not fresh:
            return None
        weights = [self._weights[a] * self.sim.find[a]
                   / max(self.sim.visit_cost(state.agent, a), 1.0) for a in fresh]
        if sum(weights) <= 0:
            return self._rng.choice(fresh)
        return self._rng.choices(fresh, weights=weights)[0]


@dataclass(frozen=True)
class LevelProblem:
    """One level of Alg. 1: a planner whose ``sim.actions`` include the virtual node
    ``unexplored`` (r_u or z_u; None where a level has openings instead), the belief over
    those actions, and the agent's node. ``openings``: actions that are nodes of unexplored
    space of their own (:mod:`.openings`); choosing one is visit(r_u) there."""

    planner: POUCT
    belief: Sequence[float]
    unexplored: str | None
    agent_node: str | None = None
    openings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for virtual in (self.unexplored, *self.openings):
            if virtual is not None and virtual not in self.planner.sim.actions:
                raise ValueError(f"{virtual!r} is not an action of the level's simulator")

    def decide(self) -> SearchResult:
        return self.planner.plan(self.belief, self.agent_node)


HierarchicalChoice = (
    tuple[Literal["visit_unexplored"], str | None]
    | tuple[Literal["visit_region"], str]
    | tuple[Literal["visit_zone"], str]
)


def hierarchical_select(
    region: LevelProblem, zone_problem: Callable[[str], LevelProblem | None],
    on_decide: Callable[[str, LevelProblem, SearchResult], None] | None = None,
) -> HierarchicalChoice:
    """Alg. 1: r* = POUCT over regions + r_u; r* = r_u -> go to the global frontier tour
    (("visit_unexplored", None)); r* one of the level's openings -> visit it
    (("visit_unexplored", r*)).

    Otherwise z* = POUCT over r*'s zones + z_u (``zone_problem(r*)``; ``None`` when r* has
    no zones yet); z* = z_u (or no zones) -> region-level search of r*, else visit z*.
    ``on_decide(level, problem, result)``, "region" then "zone", sees each level's search
    (a decision trace); it changes nothing.
    """
    def decide(level: str, problem: LevelProblem) -> str:
        result = problem.decide()
        if on_decide is not None:
            on_decide(level, problem, result)
        return result.action

    r_star = decide("region", region)
    if r_star == region.unexplored:
        return ("visit_unexplored", None)
    if r_star in region.openings:
        return ("visit_unexplored", r_star)
    zones = zone_problem(r_star)
    if zones is None:
        return ("visit_region", r_star)
    z_star = decide("zone", zones)
    if z_star == zones.unexplored:
        return ("visit_region", r_star)
    return ("visit_zone", z_star)
