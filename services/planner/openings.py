r"""Unexplored space as nodes of HSG_t, and what a look finds (issue 23; paper Sec. 5.1-5.2).

The paper's one virtual node r_u stands for all unexplored space at once. Here it is a set
of nodes, one per **opening**: the reachable frontiers that border one region, grouped by
single linkage of their view points within ``link_m`` (a doorway, the open side of a
room), attached to that region; frontiers that border no region make openings attached to
none. r_u and z_u remain the paper's names for the set.

Each node n of a level, explored (a region, a zone) or an opening, gets a belief weight and
a probability that a visit finds the target if it is there:

- **an opening** u, with G(u) the summed IG of its frontiers (cells):

      w(u) = p(u) · G(u) / (G(u) + τ_G),     q(u) = ρ

  p(u) is the gateway's prior of "a room next to" the region it opens from (for one
  attached to none, the ``reference`` rule's prior of an unexplored room, else
  FALLBACK_PRIOR); the evidence grows with how much unknown space lies
  beyond, with the paper's τ_G (the target's size) as its scale, rather than Eq. 6's share
  of IG above τ_G, which is near-binary. A visit looks at what is beyond, where the
  detector finds the target with its recall ρ.
- **an explored node** n (area A(n) in cells, its frontiers' IG G(n)): the share of n
  still unobserved is s(n) = G(n) / (G(n) + A(n)), and the target, if in n, was not found
  in the observed rest with probability 1 − ρ. Bayes' rule with not_found so far (the
  paper's Eq. 7 as an update, not a decay):

      w(n) = p(n) · (s + (1 − s)(1 − ρ)),    q(n) = ρ · s / (s + (1 − s)(1 − ρ))

  A node the agent has looked through has s → 0, so w(n) → p(n)(1 − ρ): it is not ruled
  out (the detector errs), and a visit there rarely finds what the first look missed.
  With ``relook`` ℓ, a visit also looks again at a share ℓ of the seen part, where a
  target the first look missed is found with ρ (independent looks):

      q(n) = ρ · (s + ℓ (1 − s)(1 − ρ)) / (s + (1 − s)(1 − ρ))

  ℓ = 0 (the default) is the formula above; ℓ = 1 makes every visit a full look, q = ρ.
  Session 27 traced what ℓ = 0 does at H ≥ 3: nodes looked through keep 0.3 of their prior
  but a visit can find nothing there, so the rollouts that sample the target in them only
  pay travel, and the search lingers on cheap nearby options. ℓ = 1 did not lift H = 3 on
  the far set (53.3 % either way, ``benchmarks/results/relook_far_s27``): not adopted.

  With ``seen`` = "dropped", the belief keeps nothing of the seen part (the detector is
  trusted where it looked), and n is its unobserved part alone:

      w(n) = p(n) · s,    q(n) = ρ

  The mass a visit can find, w·q = p·s·ρ, is the default's; what changes is the mass no
  visit can find, which the default normalises in and every rollout that samples it
  spends on travel alone. Measured on the dev set: 67.5 % against the default's 77.5 %
  (``benchmarks/results/plan_ends_s28``): not adopted.

``evidence=False`` (the "no evidence" ablation) sets w(n) = p(n), and s = 1 (q = ρ).
The belief is Norm(w) over a level's actions; :class:`~services.planner.hsg_sim.GraphSim`
draws found with q on a visit of the hypothesised node. Pure functions, no IO.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from hsgnav.contracts.messages import Frontier

OPENING_PREFIX = "u:"


@dataclass(frozen=True)
class Opening:
    """One node of unexplored space: frontiers that open from ``region`` (None: none)."""

    id: str
    region: str | None
    frontiers: tuple[Frontier, ...]

    @property
    def gain_cells(self) -> float:
        return float(sum(f.info_gain_cells for f in self.frontiers))


def openings(frontiers: Iterable[Frontier], region_of: Callable[[Frontier], str | None],
             link_m: float) -> list[Opening]:
    """The openings of ``frontiers`` (each with a view point): grouped by ``region_of``,
    then by single linkage of view points within ``link_m``. Ids ``u:REGION:K`` (``u:K``
    for no region), K in the order of each group's lowest frontier id; deterministic."""
    by_region: dict[str | None, list[Frontier]] = {}
    for f in frontiers:
        by_region.setdefault(region_of(f), []).append(f)
    out = []
    for region in sorted(by_region, key=lambda r: (r is not None, r or "")):
        group = sorted(by_region[region], key=lambda f: f.id)
        clusters = _single_linkage([f.viewpoint_xy_m for f in group], link_m)
        prefix = OPENING_PREFIX + (f"{region}:" if region is not None else "")
        for k, members in enumerate(clusters):
            out.append(Opening(f"{prefix}{k}", region, tuple(group[i] for i in members)))
    return out


def _single_linkage(points: Sequence[tuple[float, float]], link_m: float) -> list[list[int]]:
    """Connected components of "within ``link_m``", each sorted, ordered by first index."""
    parent = list(range(len(points)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            if math.dist(points[i], points[j]) <= link_m:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(points)):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def opening_evidence(gain_cells: float, tau_g: float) -> float:
    """G / (G + τ_G): how much unknown space lies beyond, on the target's scale."""
    return gain_cells / (gain_cells + tau_g) if gain_cells > 0 else 0.0


def unobserved_share(gain_cells: float, area_m2: float, cell_m: float) -> float:
    """s(n) = G / (G + A): the share of a node not yet observed (A its area in cells)."""
    area_cells = max(area_m2, 0.0) / (cell_m * cell_m)
    total = gain_cells + area_cells
    return gain_cells / total if total > 0 else 1.0


def not_found_yet(share: float, recall: float) -> float:
    """P(not found so far | target in the node) = s + (1 − s)(1 − ρ)."""
    return share + (1.0 - share) * (1.0 - recall)


def find_probability(share: float, recall: float, relook: float = 0.0) -> float:
    """q(n) = ρ · (s + ℓ (1 − s)(1 − ρ)) / (s + (1 − s)(1 − ρ)): a visit finds the target
    it holds (ℓ = ``relook``, the share of the seen part looked at again)."""
    missed = not_found_yet(share, recall)
    if missed <= 0:
        return 0.0
    return recall * (share + relook * (1.0 - share) * (1.0 - recall)) / missed


def chain_length(points: Sequence[tuple[float, float]]) -> float:
    """The length of the nearest-neighbour chain through ``points`` from the first: the
    search cost of a node whose frontiers have these view points (the first the nearest)."""
    if len(points) < 2:
        return 0.0
    left = list(points[1:])
    here, total = points[0], 0.0
    while left:
        k = min(range(len(left)), key=lambda i: math.dist(here, left[i]))
        total += math.dist(here, left[k])
        here = left.pop(k)
    return total
