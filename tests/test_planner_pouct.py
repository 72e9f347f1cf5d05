"""The HSG POMDP simulator (Eq. 8) and its POUCT planner (Eq. 9-10, Alg. 1)."""

from __future__ import annotations

import random
import time
from collections.abc import Callable

import numpy as np
import pytest

from services.planner.hsg_sim import (
    GraphSim,
    Observation,
    State,
    add_virtual_node,
    shortest_path_costs,
)
from services.planner.pouct import POUCT, LevelProblem, hierarchical_select


def chain_sim() -> GraphSim:
    """Y alone 20 m west; X 20 m east with Z 8 m beyond it; F far away.

    Greedy (H=0) takes Y (b=0.3); with lookahead X (b=0.25) wins, being on the way to Z.
    """
    nodes = ["A", "X", "Y", "Z", "F"]
    edges = [("A", "X", 20.0), ("X", "Z", 8.0), ("A", "Y", 20.0), ("A", "F", 50.0)]
    return GraphSim(nodes, shortest_path_costs(nodes, edges), agent="A", actions=nodes[1:])


CHAIN_BELIEF = [0.25, 0.3, 0.25, 0.2]


def star_sim(dists: list[float], lam: float = 0.1) -> GraphSim:
    """An agent node with one spoke per action node (no edges between action nodes)."""
    actions = [f"n{i}" for i in range(len(dists))]
    nodes = ["agent", *actions]
    edges = [("agent", a, d) for a, d in zip(actions, dists, strict=True)]
    return GraphSim(
        nodes, shortest_path_costs(nodes, edges), agent="agent", actions=actions, lam=lam
    )


# --- simulator ---------------------------------------------------------------------------


def test_shortest_path_costs() -> None:
    nodes = ["a", "b", "c", "d", "e"]
    edges = [("a", "b", 5.0), ("a", "b", 2.0), ("b", "c", 0.0), ("a", "c", 7.0), ("d", "e", 1.0)]
    cost = shortest_path_costs(nodes, edges)
    assert cost[0, 1] == 2.0 and cost[1, 0] == 2.0  # the shorter parallel edge
    assert cost[0, 2] == 2.0  # a-b-c over the 0 m edge beats the direct 7 m
    assert cost[3, 4] == 1.0
    assert np.isinf(cost[0, 3]) and np.isinf(cost[4, 2])
    assert np.all(np.diag(cost) == 0)
    with pytest.raises(ValueError):
        shortest_path_costs(nodes, [("a", "b", -1.0)])


def test_add_virtual_node() -> None:
    nodes, cost = add_virtual_node(["a", "b"], np.array([[0.0, 3.0], [3.0, 0.0]]), "r_u", [4, 1])
    assert nodes == ["a", "b", "r_u"]
    np.testing.assert_array_equal(cost, [[0, 3, 4], [3, 0, 1], [4, 1, 0]])


def test_step_rewards_eq8_and_termination() -> None:
    sim = star_sim([3.0, 10.0], lam=0.2)
    assert sim.r_succ == 10.0
    start = State(agent=sim.node_index("agent"), target=1, visited=0)
    s1, o1, r1 = sim.step(start, 0)  # not the target: R(not_found) = 0, minus λ·3 m
    assert o1 is Observation.NOT_FOUND and r1 == pytest.approx(-0.6)
    assert s1 == State(sim.node_index("n0"), 1, 0b01, False)
    s2, o2, r2 = sim.step(s1, 1)  # n0 -> n1 runs through the agent node: 13 m
    assert o2 is Observation.FOUND and r2 == pytest.approx(10.0 - 0.2 * 13.0)
    assert s2.done
    with pytest.raises(ValueError):
        sim.step(s2, 0)  # found ends the simulated episode
    # deterministic given the state; revisiting a visited node is allowed but not_found
    assert sim.step(start, 0) == (s1, o1, r1)
    s3, o3, r3 = sim.step(s1, 0)
    assert o3 is Observation.NOT_FOUND and r3 == 0.0 and s3 == s1


def test_legal_actions_revisit_and_unreachable() -> None:
    nodes = ["agent", "a", "b", "island"]
    cost = shortest_path_costs(nodes, [("agent", "a", 1.0), ("agent", "b", 2.0)])
    sim = GraphSim(nodes, cost, agent="agent", actions=nodes[1:])
    start = State(0, 0, 0)
    assert sim.legal_actions(start) == (0, 1)  # the island is unreachable
    no_revisit = GraphSim(nodes, cost, agent="agent", actions=nodes[1:], revisit=False)
    after_a = no_revisit.step(State(0, 1, 0), 0)[0]
    assert no_revisit.legal_actions(after_a) == (1,)
    assert sim.legal_actions(sim.step(State(0, 1, 0), 0)[0]) == (0, 1)


def test_sample_state_follows_belief() -> None:
    sim = star_sim([1.0, 2.0, 3.0])
    belief = sim.normalise_belief([2.0, 6.0, 0.0])
    rng = random.Random(3)
    targets = [sim.sample_state(belief, rng).target for _ in range(4000)]
    assert np.bincount(targets, minlength=3)[2] == 0
    assert np.mean(np.array(targets) == 1) == pytest.approx(0.75, abs=0.03)
    assert sim.sample_state(belief, random.Random(1)).agent == sim.node_index("agent")
    with pytest.raises(ValueError):
        sim.normalise_belief([0.5, 0.5])


# --- POUCT ---------------------------------------------------------------------------------


@pytest.mark.parametrize("horizon", [0, 1, 2, 3])
def test_obvious_best_action(horizon: int) -> None:
    sim = star_sim([2.0, 25.0, 30.0, 28.0])
    decision = POUCT(sim, horizon=horizon, num_sims=1000).plan([0.9, 0.04, 0.03, 0.03])
    assert decision.action == "n0"


@pytest.mark.parametrize("horizon", [0, 1])
def test_move_cost_weight_lambda(horizon: int) -> None:
    belief = [0.35, 0.65]  # near medium belief vs far high belief
    near_wins = POUCT(star_sim([3.0, 40.0], lam=0.5), horizon=horizon, num_sims=1000)
    far_wins = POUCT(star_sim([3.0, 40.0], lam=0.01), horizon=horizon, num_sims=1000)
    assert near_wins.plan(belief).action == "n0"
    assert far_wins.plan(belief).action == "n1"


def test_greedy_ablation_is_expected_immediate_reward() -> None:
    sim = chain_sim()
    greedy = POUCT(sim, horizon=0).plan(CHAIN_BELIEF)
    assert greedy.num_sims == 0 and set(greedy.visits.values()) == {0}
    assert greedy.q == pytest.approx({"X": 0.5, "Y": 1.0, "Z": -0.3, "F": -3.0})
    # one-step POUCT estimates the same Q(b, a) by sampling
    one_step = POUCT(sim, horizon=1, num_sims=4000, exploration_c=30.0).plan(CHAIN_BELIEF)
    for action in ("X", "Y", "Z"):
        assert one_step.q[action] == pytest.approx(greedy.q[action], abs=0.6)


@pytest.mark.parametrize("seed", range(5))
def test_lookahead_prefers_node_on_the_way(seed: int) -> None:
    sim = chain_sim()
    assert POUCT(sim, horizon=0).plan(CHAIN_BELIEF).action == "Y"
    decision = POUCT(sim, horizon=2, num_sims=2000, seed=seed).plan(CHAIN_BELIEF)
    assert decision.action == "X"
    assert decision.num_sims == 2000 and sum(decision.visits.values()) == 2000


def test_seeded_determinism() -> None:
    sim = chain_sim()
    a = POUCT(sim, horizon=3, num_sims=300, seed=7).plan(CHAIN_BELIEF)
    b = POUCT(sim, horizon=3, num_sims=300, seed=7).plan(CHAIN_BELIEF)
    assert a == b
    clear = star_sim([2.0, 25.0, 30.0])
    actions = {POUCT(clear, num_sims=300, seed=s).plan([0.8, 0.1, 0.1]).action for s in range(6)}
    assert actions == {"n0"}


def test_time_budget_and_agent_node() -> None:
    sim = star_sim([2.0, 25.0, 30.0])
    decision = POUCT(sim, num_sims=None, time_budget_s=0.02).plan([0.2, 0.7, 0.1])
    assert decision.num_sims > 0
    # planning from n2 (30 m out): n1 is 55 m away, n2 is where the agent stands
    from_n2 = POUCT(sim, horizon=1, num_sims=2000, exploration_c=30.0)
    assert from_n2.plan([0.2, 0.4, 0.4], agent_node="n2").action == "n2"


def test_decision_time_printed() -> None:
    rng = np.random.default_rng(0)
    n = 12
    points = rng.uniform(0.0, 30.0, (n + 1, 2))
    cost = np.linalg.norm(points[:, None] - points[None], axis=-1)
    nodes = [f"n{i}" for i in range(n)] + ["agent"]
    sim = GraphSim(nodes, cost, agent="agent", actions=nodes[:-1])
    belief = rng.dirichlet(np.ones(n))
    planner = POUCT(sim, horizon=3, num_sims=500)
    planner.plan(belief)
    repeats = 10
    start = time.perf_counter()
    for _ in range(repeats):
        decision = planner.plan(belief)
    ms = (time.perf_counter() - start) / repeats * 1000
    print(f"POUCT decision: {n} actions, H=3, 500 simulations: {ms:.1f} ms")
    assert decision.num_sims == 500


# --- against pomdp-py's POUCT ---------------------------------------------------------------


def _pomdp_py_q(
    cost: np.ndarray,
    nodes: list[str],
    actions: list[str],
    belief: list[float],
    *,
    horizon: int,
    gamma: float,
    c: float,
    num_sims: int,
    seed: int,
) -> tuple[str, dict[str, float], dict[str, int]]:
    """The same POMDP written with pomdp-py's model classes, planned with its POUCT.

    Its tree can go one step past max_depth, so the state counts steps and every step from
    the H-th on (or after found) is an absorbing zero-reward one.
    """
    pomdp_py = pytest.importorskip("pomdp_py")
    r_succ, lam = 10.0, 0.1
    costs = cost.tolist()

    class S(pomdp_py.State):
        def __init__(self, agent: int, target: int, steps: int, done: bool) -> None:
            self.key = (agent, target, steps, done)

        def __hash__(self) -> int:
            return hash(self.key)

        def __eq__(self, other: object) -> bool:
            return isinstance(other, S) and self.key == other.key

    class A(pomdp_py.Action):
        def __init__(self, node: int) -> None:
            self.node = node

        def __hash__(self) -> int:
            return hash(self.node)

        def __eq__(self, other: object) -> bool:
            return isinstance(other, A) and self.node == other.node

    class Obs(pomdp_py.Observation):
        def __init__(self, found: bool) -> None:
            self.found = found

        def __hash__(self) -> int:
            return hash(self.found)

        def __eq__(self, other: object) -> bool:
            return isinstance(other, Obs) and self.found == other.found

    class Transition(pomdp_py.TransitionModel):
        def sample(self, state: S, action: A) -> S:
            agent, target, steps, done = state.key
            if done or steps >= horizon:
                return S(agent, target, steps + 1, True)
            return S(action.node, target, steps + 1, action.node == target)

    class Observe(pomdp_py.ObservationModel):
        def sample(self, next_state: S, action: A) -> Obs:
            return Obs(next_state.key[1] == action.node)

    class Reward(pomdp_py.RewardModel):
        def sample(self, state: S, action: A, next_state: S) -> float:
            agent, target, steps, done = state.key
            if done or steps >= horizon:
                return 0.0
            found = action.node == target
            return (r_succ if found else 0.0) - lam * costs[agent][action.node]

    index = {node: i for i, node in enumerate(nodes)}
    all_actions = [A(index[a]) for a in actions]

    class Uniform(pomdp_py.RolloutPolicy):
        def get_all_actions(self, state: S | None = None, history: tuple | None = None) -> list:
            return all_actions

        def rollout(self, state: S, history: tuple | None = None) -> A:
            return random.choice(all_actions)

    random.seed(seed)
    start = index["A"]
    particles = [
        S(start, index[a], 0, False)
        for a, w in zip(actions, belief, strict=True)
        for _ in range(round(w * 1000))
    ]
    policy = Uniform()
    agent = pomdp_py.Agent(pomdp_py.Particles(particles), policy, Transition(), Observe(), Reward())
    planner = pomdp_py.POUCT(
        max_depth=horizon,
        discount_factor=gamma,
        num_sims=num_sims,
        exploration_const=c,
        rollout_policy=policy,
    )
    best = planner.plan(agent)
    q = {nodes[a.node]: agent.tree[a].value for a in all_actions}
    n = {nodes[a.node]: agent.tree[a].num_visits for a in all_actions}
    return nodes[best.node], q, n


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(
    ("edges", "belief"),
    [
        ([("A", "X", 20.0), ("X", "Z", 8.0), ("A", "Y", 20.0), ("A", "F", 50.0)], CHAIN_BELIEF),
        (
            [("A", "X", 4.0), ("A", "Y", 8.0), ("Y", "Z", 3.0), ("A", "F", 6.0)],
            [0.3, 0.2, 0.3, 0.2],
        ),
    ],
    ids=["chain", "compact"],
)
def test_matches_pomdp_py_pouct(
    edges: list[tuple[str, str, float]], belief: list[float], seed: int
) -> None:
    pytest.importorskip("pomdp_py")
    nodes = ["A", "X", "Y", "Z", "F"]
    cost = shortest_path_costs(nodes, edges)
    horizon, gamma, c, num_sims = 2, 0.95, 10.0, 3000
    ref_best, ref_q, ref_n = _pomdp_py_q(
        cost,
        nodes,
        nodes[1:],
        belief,
        horizon=horizon,
        gamma=gamma,
        c=c,
        num_sims=num_sims,
        seed=seed,
    )
    sim = GraphSim(nodes, cost, agent="A", actions=nodes[1:])
    ours = POUCT(
        sim, horizon=horizon, gamma=gamma, exploration_c=c, num_sims=num_sims, seed=seed
    ).plan(belief)
    print(f"ours {ours.action} {ours.q} {ours.visits}\npomdp-py {ref_best} {ref_q} {ref_n}")
    assert ours.action == ref_best
    for action, q in ours.q.items():
        if min(ours.visits[action], ref_n[action]) >= 0.05 * num_sims:  # well-estimated ones
            assert q == pytest.approx(ref_q[action], abs=0.15 * sim.r_succ)
    assert ours.q[ours.action] == pytest.approx(ref_q[ref_best], abs=0.05 * sim.r_succ)


# --- Alg. 1 ----------------------------------------------------------------------------------


def _level(
    labels: list[str], dists: list[float], belief: list[float], unexplored: str
) -> LevelProblem:
    nodes = ["agent", *labels]
    edges = [("agent", a, d) for a, d in zip(labels, dists, strict=True)]
    sim = GraphSim(nodes, shortest_path_costs(nodes, edges), agent="agent", actions=labels)
    return LevelProblem(POUCT(sim, horizon=2, num_sims=800), belief, unexplored)


def test_hierarchical_select() -> None:
    regions = ["kitchen", "bedroom", "r_u"]
    asked: list[str] = []

    def zones(low: bool) -> Callable[[str], LevelProblem]:
        def problem(region: str) -> LevelProblem:
            asked.append(region)
            belief = [0.05, 0.05, 0.9] if low else [0.8, 0.1, 0.1]
            return _level(["counter", "fridge", "z_u"], [2.0, 3.0, 6.0], belief, "z_u")

        return problem

    unexplored = _level(regions, [5.0, 8.0, 6.0], [0.05, 0.05, 0.9], "r_u")
    assert hierarchical_select(unexplored, zones(False)) == ("visit_unexplored", None)
    assert asked == []  # Alg. 1 stops at the region level
    known = _level(regions, [5.0, 8.0, 6.0], [0.8, 0.1, 0.1], "r_u")
    assert hierarchical_select(known, zones(True)) == ("visit_region", "kitchen")
    assert hierarchical_select(known, zones(False)) == ("visit_zone", "counter")
    assert asked == ["kitchen", "kitchen"]
    assert hierarchical_select(known, lambda region: None) == ("visit_region", "kitchen")
    with pytest.raises(ValueError):
        _level(regions, [5.0, 8.0, 6.0], [0.8, 0.1, 0.1], "z_u")


def test_belief_rollouts_follow_the_belief_over_the_cost_and_never_revisit() -> None:
    sim = star_sim([2.0, 2.0, 8.0])           # three nodes, the last four times as far
    planner = POUCT(sim, horizon=3, num_sims=10, rollout="belief", seed=1)
    planner._weights = [0.6, 0.2, 0.2]
    start = sim.sample_state(planner._weights, random.Random(0))
    picks = [planner._rollout_action(start) for _ in range(6000)]
    # weights b / max(cost, 1 m): 0.6 / 2, 0.2 / 2, 0.2 / 8 = 0.3, 0.1, 0.025 of 0.425
    shares = np.bincount(picks, minlength=3) / len(picks)
    assert shares == pytest.approx([0.3 / 0.425, 0.1 / 0.425, 0.025 / 0.425], abs=0.02)
    after, _, _ = sim.step(start._replace(target=2), 0)       # n0 visited, not found
    assert all(planner._rollout_action(after) != 0 for _ in range(200))
    with pytest.raises(ValueError, match="rollout: must be one of uniform, belief"):
        POUCT(sim, rollout="greedy")


@pytest.mark.parametrize("seed", range(3))
def test_belief_rollouts_keep_the_search_s_answers(seed: int) -> None:
    assert POUCT(chain_sim(), horizon=2, num_sims=2000, seed=seed,
                 rollout="belief").plan(CHAIN_BELIEF).action == "X"
    sim = star_sim([2.0, 25.0, 30.0, 28.0])
    assert POUCT(sim, horizon=3, num_sims=1000, seed=seed,
                 rollout="belief").plan([0.9, 0.04, 0.03, 0.03]).action == "n0"


# --- a simulator that can be surprised (issue 23) -------------------------------------------


def test_a_visit_finds_the_target_with_its_find_probability_and_pays_its_search() -> None:
    nodes = ["agent", "n0", "n1"]
    cost = shortest_path_costs(nodes, [("agent", "n0", 2.0), ("agent", "n1", 4.0)])
    sim = GraphSim(nodes, cost, agent="agent", actions=["n0", "n1"], lam=0.1,
                   find=[0.25, 1.0], search_cost=[3.0, 0.0])
    start = sim.sample_state([1.0, 0.0], random.Random(0))          # the target is n0
    rng = random.Random(7)
    outcomes = [sim.step(start, 0, rng) for _ in range(4000)]
    found = [o for _, o, _ in outcomes if o == Observation.FOUND]
    assert len(found) / len(outcomes) == pytest.approx(0.25, abs=0.02)
    rewards = {round(r, 9) for _, _, r in outcomes}
    assert rewards == {round(10.0 - 0.1 * (2.0 + 3.0), 9), round(-0.1 * (2.0 + 3.0), 9)}
    missed = next(s for s, o, _ in outcomes if o == Observation.NOT_FOUND)
    assert not missed.done and missed.target == 0 and missed.visited == 1   # still there
    with pytest.raises(ValueError, match="an rng is needed"):
        sim.step(start, 0)
    assert sim.step(start, 1)[1] == Observation.NOT_FOUND                   # not n1
    with pytest.raises(ValueError, match="find: each must be in"):
        GraphSim(nodes, cost, agent="agent", actions=["n0", "n1"], find=[1.5, 1.0])
    never = GraphSim(nodes, cost, agent="agent", actions=["n0", "n1"], find=[0.0, 1.0])
    assert all(never.step(start, 0, rng)[1] == Observation.NOT_FOUND for _ in range(50))
    with pytest.raises(ValueError, match="search_cost: needs 2 entries"):
        GraphSim(nodes, cost, agent="agent", actions=["n0", "n1"], search_cost=[1.0])


def test_the_greedy_ablation_weighs_the_find_probability_and_the_search() -> None:
    nodes = ["agent", "n0", "n1"]
    cost = shortest_path_costs(nodes, [("agent", "n0", 2.0), ("agent", "n1", 4.0)])
    sim = GraphSim(nodes, cost, agent="agent", actions=["n0", "n1"], lam=0.1,
                   find=[0.25, 0.8], search_cost=[3.0, 1.0])
    q = POUCT(sim, horizon=0).plan([0.6, 0.4]).q
    # b·q·R_succ − λ(c_move + c_search): 0.6·0.25·10 − 0.5 = 1.0; 0.4·0.8·10 − 0.5 = 2.7
    assert q == pytest.approx({"n0": 1.0, "n1": 2.7})


def test_the_search_learns_that_a_node_may_have_to_be_searched_twice() -> None:
    """The target is surely at n0, which a look finds only a third of the time: with the
    search on, POUCT values looking at n0 by the chance of finding it there, and a second
    look (revisits allowed) is worth more than going to n1, where nothing is."""
    nodes = ["agent", "n0", "n1"]
    cost = shortest_path_costs(nodes, [("agent", "n0", 1.0), ("agent", "n1", 1.0),
                                       ("n0", "n1", 1.0)])
    sim = GraphSim(nodes, cost, agent="agent", actions=["n0", "n1"], find=[1 / 3, 1.0])
    result = POUCT(sim, horizon=2, num_sims=3000, seed=3).plan([1.0, 0.0])
    assert result.action == "n0"
    # Q(n0) ≈ −0.1 + 10/3 + γ·(2/3)·(10/3 − 0.0) ≈ 3.23 + 2.11: far from the certain 9.9
    assert 4.0 < result.q["n0"] < 6.5


@pytest.mark.parametrize("rollout", ["belief", "uniform"])
def test_a_plan_that_may_end_is_not_charged_for_visits_that_cannot_pay(rollout: str) -> None:
    """n0 1 m away, n1 150 m away (151 m from n0), half the belief each, q = 1, no
    revisits (a revisit of the node the agent is at would be a free end). After n0 draws
    not_found, n1 holds the target surely, but 10 − 0.1·151 < 0: a forced second visit
    costs Q(n0) = 4.9 + 0.5·γ·(10 − 15.1) ≈ 2.5; a plan that may end keeps ≈ 4.9, the
    expected immediate reward (less UCB's few tries of n1)."""
    nodes = ["agent", "n0", "n1"]
    sim = GraphSim(nodes, shortest_path_costs(nodes, [("agent", "n0", 1.0),
                                                      ("agent", "n1", 150.0)]),
                   agent="agent", actions=nodes[1:], revisit=False)
    forced = POUCT(sim, horizon=2, num_sims=2000, seed=2, rollout=rollout).plan([0.5, 0.5])
    ended = POUCT(sim, horizon=2, num_sims=2000, seed=2, rollout=rollout,
                  end_plans=True).plan([0.5, 0.5])
    assert forced.q["n0"] == pytest.approx(4.9 + 0.5 * 0.95 * (10 - 15.1), abs=0.15)
    assert 4.6 < ended.q["n0"] <= 4.9 + 1e-9
    assert set(ended.q) == {"n0", "n1"} and ended.action == forced.action == "n0"
    again = POUCT(sim, horizon=2, num_sims=2000, seed=2, rollout=rollout, end_plans=True)
    assert again.plan([0.5, 0.5]) == ended                       # seeded: the same answer


def test_a_rollout_ends_where_no_visit_is_expected_to_pay() -> None:
    sim = star_sim([1.0, 150.0])
    planner = POUCT(sim, horizon=3, num_sims=1, end_plans=True)
    planner._weights = [0.5, 0.5]
    start = State(sim.node_index("agent"), 1, 0)
    assert planner._worth_a_visit(start)                 # n0: 0.5·10 − 0.1 > 0
    after, _, _ = sim.step(start, 0)                     # n0 visited, not found
    assert not planner._worth_a_visit(after)             # n1: 1.0·10 − 15.1 < 0
    assert planner._rollout(after, 1) == 0.0
