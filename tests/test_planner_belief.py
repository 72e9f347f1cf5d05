"""The belief of Sec. 5.1: Eq. 6 evidence, the r_u prior rule, Eq. 7."""

from __future__ import annotations

import pytest

from services.planner.belief import (
    FALLBACK_PRIOR,
    UNEXPLORED,
    UNEXPLORED_FLOOR,
    belief,
    exploration_evidence,
    ig_threshold,
    unexplored_prior,
)


def test_evidence_is_the_share_of_gain_above_the_threshold():
    assert exploration_evidence([], 100) == 0.0
    assert exploration_evidence([50, 50], 100) == 0.0
    assert exploration_evidence([300, 100], 100) == pytest.approx(0.75, abs=1e-6)
    assert exploration_evidence([500], 100) == pytest.approx(1.0, abs=1e-6)
    assert ig_threshold("plant") < ig_threshold("chair") < ig_threshold("bed")
    assert ig_threshold("unknown thing") == ig_threshold("chair")


def test_the_unexplored_prior_rises_when_every_region_scores_low():
    assert unexplored_prior([0.1, 0.2]) == pytest.approx(0.8)
    assert unexplored_prior([0.1, 0.97]) == pytest.approx(0.05)
    assert unexplored_prior([]) == pytest.approx(0.95)


def test_belief_is_the_normalised_product_of_prior_and_evidence():
    b = belief({"r0": 0.9, "r1": 0.3}, {"r0": [400.0], "r1": [400.0, 50.0]},
               unexplored_gains=[500.0], tau_g=100.0)
    assert sum(b.values()) == pytest.approx(1.0)
    assert b["r0"] > b["r1"] > 0 and b[UNEXPLORED] > 0
    ratio = (0.9 * 1.0) / (0.3 * 400 / 450)
    assert b["r0"] / b["r1"] == pytest.approx(ratio, rel=1e-4)
    # A region with nothing left to explore gets no belief, whatever its prior.
    done = belief({"r0": 0.99, "r1": 0.2}, {"r1": [400.0]}, [], 100.0)
    assert done["r0"] == 0.0 and done["r1"] == pytest.approx(1.0)


def test_missing_priors_fall_back_and_no_frontiers_leave_the_priors():
    b = belief({"r0": None, "r1": 0.5}, {"r0": [400.0], "r1": [400.0]}, [], 100.0)
    assert b["r0"] == pytest.approx(b["r1"]) and FALLBACK_PRIOR == 0.5
    flat = belief({"r0": 0.8, "r1": 0.2}, {}, [], 100.0)
    assert sum(flat.values()) == pytest.approx(1.0) and flat["r0"] > flat["r1"]


def test_the_reference_rule_weighs_r_u_on_the_backends_own_scale():
    gains = {"r0": [400.0], "r1": [400.0]}
    # Scores on a probability scale and the same scores as a small-valued backend (MiniLM's
    # cosines) gives: the complement rule reads the small ones as "nothing fits" ...
    calibrated = {"r0": 0.6, "r1": 0.1}
    small = {n: v / 4 for n, v in calibrated.items()}
    c_cal = belief(calibrated, gains, [400.0], 100.0)
    c_small = belief(small, gains, [400.0], 100.0)
    assert c_small[UNEXPLORED] > c_cal[UNEXPLORED] + 0.3
    # ... while with r_u's prior scored by the same backend, the belief does not change.
    r_cal = belief(calibrated, gains, [400.0], 100.0, unexplored_p=0.2)
    r_small = belief(small, gains, [400.0], 100.0, unexplored_p=0.2 / 4)
    for n in r_cal:
        assert r_small[n] == pytest.approx(r_cal[n], rel=1e-4)
    # r_u leads exactly when every explored region scores below an unknown room.
    low = belief({"r0": 0.05, "r1": 0.1}, gains, [400.0], 100.0, unexplored_p=0.2)
    assert max(low, key=low.get) == UNEXPLORED
    assert max(r_cal, key=r_cal.get) == "r0"


def test_a_reference_prior_of_zero_does_not_rule_r_u_out():
    b = belief({"r0": 0.3}, {"r0": [400.0]}, [400.0], 100.0, unexplored_p=0.0)
    assert b[UNEXPLORED] == pytest.approx(UNEXPLORED_FLOOR / (0.3 + UNEXPLORED_FLOOR), rel=1e-4)
