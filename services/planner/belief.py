"""The hierarchical belief over HSG_t (paper Sec. 5.1, Eq. 6-7), without IO.

- Semantic prior p(r): the gateway's ``prior`` score of each region description, in [0, 1].
  The virtual region r_u ("unexplored space") gets its prior by one of two rules (the
  paper's "up-weight r_u when all explored regions receive low scores", made explicit):

  - ``complement`` (the default): ``p(r_u) = clip(1 - max_r p(r), lo, hi)``, high when every
    explored region scores low, low when one scores high. It reads the scores as
    probabilities: a backend whose scores are all small (MiniLM's cosines, an LLM that
    answers 0.3 everywhere) makes r_u win almost every decision.
  - ``reference``: ``p(r_u)`` is the gateway's prior of :data:`UNEXPLORED_DESCRIPTION`, a
    room the agent knows nothing about, scored by the same backend as the regions. r_u then
    gains belief exactly when the explored regions score below what an unknown room would,
    on the backend's own scale: ``Norm(p · e)`` is unchanged when every score (the
    reference's too) is multiplied by the same factor.

  Until the gateway has answered, a region's prior is :data:`FALLBACK_PRIOR` (uniform;
  documented fallback, so that the belief never waits), and r_u's under ``reference`` is the
  ``complement`` rule's.
- Exploration evidence (Eq. 6): ``e(r) = sum of IG(f) over f in F(r) with IG(f) > tau_G /
  (sum of IG(f) over F(r) + eps)``; a region with no frontier has e = 0 (nothing left to
  see there), and r_u's frontiers are those in no region. ``tau_G`` grows with the target's
  size (:func:`ig_threshold`): a small target (a plant) needs a close look, so even small
  openings count; a large one (a bed) is seen from afar, so only large openings do.
- Belief (Eq. 7): ``b(r) = Norm(p(r) * e(r))`` over the regions and r_u. The zone level
  ``b(z | r*)`` is the same construction over the zones of r* and z_u.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

UNEXPLORED = "unexplored"     # the id of the virtual node r_u / z_u
FALLBACK_PRIOR = 0.5          # a node's prior until the gateway answers
# What the ``reference`` rule asks the gateway to score for r_u: a room nobody has seen. The
# offline backend recognises nothing in it and answers the target's mean typicality over
# room types; a language model answers how likely the target is in an arbitrary room.
UNEXPLORED_DESCRIPTION = "an unexplored room of the house"
UNEXPLORED_RULES = ("complement", "reference")
UNEXPLORED_FLOOR = 0.01       # the ``reference`` rule's least p(r_u): never ruled out


def check_unexplored_rule(rule: str) -> None:
    """Raise ValueError naming the allowed rules unless ``rule`` is one of them."""
    if rule not in UNEXPLORED_RULES:
        raise ValueError(f"unexplored_prior: must be one of {', '.join(UNEXPLORED_RULES)}, "
                         f"got '{rule}'")

EPS = 1e-6

# Information gain is in map cells (5 cm): unknown cells visible from a frontier's viewpoint.
IG_THRESHOLD_CELLS = {"small": 100.0, "medium": 300.0, "large": 600.0}
# Typical size classes of ObjectNav targets, from general knowledge of furniture.
TARGET_SIZE = {"plant": "small", "tv_monitor": "medium", "toilet": "medium",
               "chair": "medium", "sofa": "large", "bed": "large"}


def ig_threshold(target: str) -> float:
    """tau_G of Eq. 6 for ``target`` (a category; unknown targets count as medium)."""
    return IG_THRESHOLD_CELLS[TARGET_SIZE.get(target, "medium")]


def exploration_evidence(info_gains: Iterable[float], tau_g: float) -> float:
    """Eq. 6: the share of a node's frontier information gain held by frontiers above
    ``tau_g``; 0 for a node with no frontier."""
    gains = [float(g) for g in info_gains]
    if not gains:
        return 0.0
    high = sum(g for g in gains if g > tau_g)
    return high / (sum(gains) + EPS)


def unexplored_prior(priors: Iterable[float], lo: float = 0.05, hi: float = 0.95) -> float:
    """p(r_u): 1 minus the best explored prior, clipped to [lo, hi]; ``hi`` when nothing is
    explored yet."""
    values = list(priors)
    best = max(values) if values else 0.0
    return min(max(1.0 - best, lo), hi)


def belief(priors: Mapping[str, float | None], gains: Mapping[str, list[float]],
           unexplored_gains: list[float], tau_g: float,
           unexplored_p: float | None = None) -> dict[str, float]:
    """Eq. 7 over the nodes of one layer plus the virtual node :data:`UNEXPLORED`.

    ``priors[node]`` is the gateway's score or None while it has not answered
    (:data:`FALLBACK_PRIOR` is used); ``gains[node]`` the IG of the node's frontiers;
    ``unexplored_gains`` those of frontiers in no node; ``unexplored_p`` r_u's prior (the
    ``reference`` rule), None for the ``complement`` rule. Returns a distribution; when every
    product is 0 (no frontier anywhere), the normalised priors.
    """
    p = {n: FALLBACK_PRIOR if v is None else float(v) for n, v in priors.items()}
    p[UNEXPLORED] = (unexplored_prior(list(p.values())) if unexplored_p is None
                     else max(float(unexplored_p), UNEXPLORED_FLOOR))
    e = {n: exploration_evidence(gains.get(n, []), tau_g) for n in priors}
    e[UNEXPLORED] = exploration_evidence(unexplored_gains, tau_g)
    raw = {n: p[n] * e[n] for n in p}
    total = sum(raw.values())
    if total <= 0:
        total_p = sum(p.values()) or 1.0
        return {n: v / total_p for n, v in p.items()}
    return {n: v / total for n, v in raw.items()}
