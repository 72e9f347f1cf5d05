"""VLFM's value map: the cos² cone confidence, confidence-weighted fusion, value_at, reseat.

The worked geometry: 1 m cells, origin (0, 0), a 9 x 9 grid; the agent stands at (4.5, 4.5),
the centre of cell (row 4, col 4), so a cell (r, c) lies at dx = c - 4, dy = r - 4 from it.
HFOV = 4·atan(1/2) ≈ 106.26°, so HFOV/2 = 2·atan(1/2) = atan(4/3) ≈ 53.13° and the cell two
ahead and one to the side (dx = 2, dy = ±1) is at θ = atan(1/2) = HFOV/4. Range 3.5 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.planner.value_map import (
    ValueMap,
    cone_confidence,
    empty,
    reseat,
    reseat_mask,
    update,
    value_at,
)

HFOV = 4 * math.atan(0.5)
RANGE = 3.5
POSE = (4.5, 4.5)
SHAPE = (9, 9)


def _first_frame(score: float = 0.2, yaw: float = 0.0) -> ValueMap:
    return update(empty((0.0, 0.0), 1.0, SHAPE), score, POSE, yaw, HFOV, RANGE)


def test_one_frame_on_an_empty_map_writes_the_score_with_cos2_confidence():
    vm0 = empty((0.0, 0.0), 1.0, SHAPE)
    vm = update(vm0, 0.2, POSE, 0.0, HFOV, RANGE)
    # On the axis (dx = 3, dy = 0): θ = 0 -> c = cos²(0) = 1.
    assert vm.confidence[4, 7] == pytest.approx(1.0)
    assert vm.value[4, 7] == pytest.approx(0.2)
    # dx = 2, dy = ±1: θ = atan(1/2) = HFOV/4 -> c = cos²((1/2)·π/2) = cos²(π/4) = 0.5.
    for cell in [(5, 6), (3, 6)]:
        assert vm.confidence[cell] == pytest.approx(0.5)
        assert vm.value[cell] == pytest.approx(0.2)
    # dx = dy = 1: θ = 45°, θ/(HFOV/2) = 45/53.130 = 0.84698, times 90° = 76.228°,
    # cos = 0.238059, c = 0.056672.
    assert vm.confidence[5, 5] == pytest.approx(0.056672, abs=1e-6)
    # The agent's own cell counts as on the axis.
    assert vm.confidence[4, 4] == pytest.approx(1.0)
    # Untouched (0): outside the cone (dx = 1, dy = 2: θ = 63.4° > 53.13°), behind the agent
    # (dx = -3), beyond range (dx = 4 > 3.5 m on the axis; dx = dy = 3: 4.24 m).
    for cell in [(6, 5), (4, 1), (4, 8), (7, 7)]:
        assert vm.confidence[cell] == 0.0 and vm.value[cell] == 0.0
    # Immutable update: the input map still has seen nothing.
    assert not vm0.confidence.any() and not vm0.value.any()


def test_cone_confidence_matches_the_formula_everywhere():
    conf = cone_confidence(SHAPE, (0.0, 0.0), 1.0, POSE, 0.0, HFOV, RANGE)
    rows, cols = np.indices(SHAPE)
    dx, dy = cols - 4.0, rows - 4.0
    theta = np.abs(np.arctan2(dy, dx))
    inside = (theta <= HFOV / 2) & (np.hypot(dx, dy) <= RANGE)
    expected = np.where(inside, np.cos(theta / (HFOV / 2) * math.pi / 2) ** 2, 0.0)
    np.testing.assert_allclose(conf, expected, atol=1e-12)
    # The official code's floor m = 0.25: c = 0.25 + 0.75 · 0.5 = 0.625 at θ = HFOV/4.
    floored = cone_confidence(SHAPE, (0.0, 0.0), 1.0, POSE, 0.0, HFOV, RANGE,
                              min_confidence=0.25)
    assert floored[5, 6] == pytest.approx(0.625)
    assert floored[4, 7] == pytest.approx(1.0) and floored[6, 5] == 0.0


def test_a_second_frame_fuses_by_confidence_weighted_average():
    vm1 = _first_frame(0.2)  # (4,7): c = 1, v = 0.2; (5,6): c = 0.5, v = 0.2
    # Second frame, s = 0.8, turned left by atan(1/2): now (5,6) is on the axis (c_new = 1)
    # and (4,7) is at θ = HFOV/4 (c_new = 0.5).
    vm2 = update(vm1, 0.8, POSE, math.atan(0.5), HFOV, RANGE)
    # (4,7): v = (1·0.2 + 0.5·0.8) / 1.5 = 0.6/1.5 = 0.4; c = (1² + 0.5²)/1.5 = 0.8333.
    assert vm2.value[4, 7] == pytest.approx(0.4)
    assert vm2.confidence[4, 7] == pytest.approx(1.25 / 1.5)
    # (5,6): v = (0.5·0.2 + 1·0.8) / 1.5 = 0.9/1.5 = 0.6; c = (0.25 + 1)/1.5 = 0.8333.
    assert vm2.value[5, 6] == pytest.approx(0.6)
    assert vm2.confidence[5, 6] == pytest.approx(1.25 / 1.5)
    # A cell first seen now takes the score: (6,5) (dx = 1, dy = 2) is at bearing 63.43°,
    # θ = 63.43 - 26.57 = 36.87° off the new axis: c = cos²(36.87/53.13 · 90°) = cos²(62.46°).
    assert vm2.value[6, 5] == pytest.approx(0.8)
    assert vm2.confidence[6, 5] == pytest.approx(math.cos(math.radians(62.4562)) ** 2, abs=1e-5)


def test_nothing_outside_the_cone_changes():
    vm1 = _first_frame(0.2)
    vm2 = update(vm1, 0.8, POSE, math.pi / 2, HFOV, RANGE)  # looking along +y
    cone = cone_confidence(SHAPE, (0.0, 0.0), 1.0, POSE, math.pi / 2, HFOV, RANGE) > 0
    assert cone.any() and (~cone).any()
    np.testing.assert_array_equal(vm2.value[~cone], vm1.value[~cone])
    np.testing.assert_array_equal(vm2.confidence[~cone], vm1.confidence[~cone])
    assert vm2.value[4, 7] == pytest.approx(0.2)  # on the first axis, behind the second cone
    assert (vm2.value[cone] > vm1.value[cone]).all()


def test_the_visible_mask_restricts_the_update():
    visible = np.zeros(SHAPE, dtype=bool)
    visible[4, :] = True  # only the axis row was revealed this frame
    vm = update(empty((0.0, 0.0), 1.0, SHAPE), 0.7, POSE, 0.0, HFOV, RANGE, visible=visible)
    seen = vm.confidence > 0
    np.testing.assert_array_equal(seen, np.isin(np.indices(SHAPE)[1], [4, 5, 6, 7]) & visible)
    assert vm.value[4, 7] == pytest.approx(0.7)
    assert vm.value[5, 6] == 0.0 and vm.confidence[5, 6] == 0.0  # in the cone, not visible


def test_value_at_reads_the_cell_and_is_zero_outside_or_unseen():
    vm = _first_frame(0.2)
    assert value_at(vm, (7.5, 4.5)) == pytest.approx(0.2)
    assert value_at(vm, (7.0, 4.0)) == pytest.approx(0.2)  # a corner belongs to cell (4, 7)
    assert value_at(vm, (1.5, 4.5)) == 0.0  # behind the agent: never seen
    assert value_at(vm, (-0.5, 4.5)) == 0.0 and value_at(vm, (4.5, 9.5)) == 0.0


def test_value_at_with_a_radius_takes_the_median_of_seen_cells():
    value = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]])
    confidence = np.ones((3, 3))
    confidence[1, 2] = 0.0  # (row 1, col 2) never seen
    vm = ValueMap((0.0, 0.0), 1.0, value, confidence)
    # Centres within 1 m of (1.5, 1.5): (1,1) 0.5, (0,1) 0.2, (2,1) 0.8, (1,0) 0.4, and the
    # unseen (1,2). Median of 0.2, 0.4, 0.5, 0.8 = (0.4 + 0.5)/2 = 0.45.
    assert value_at(vm, (1.5, 1.5), radius_m=1.0) == pytest.approx(0.45)
    assert value_at(vm, (2.5, 1.5)) == 0.0  # the unseen cell itself
    assert value_at(vm, (10.0, 10.0), radius_m=1.0) == 0.0


def test_reseat_keeps_values_under_the_new_origin():
    vm = _first_frame(0.2)
    # Grow by one row below and two columns to the left: old (r, c) -> new (r + 1, c + 2).
    grown = reseat(vm, (-2.0, -1.0), (11, 12))
    assert grown.shape == (11, 12) and grown.origin_xy_m == (-2.0, -1.0)
    np.testing.assert_array_equal(grown.value[1:10, 2:11], vm.value)
    np.testing.assert_array_equal(grown.confidence[1:10, 2:11], vm.confidence)
    assert grown.confidence.sum() == pytest.approx(vm.confidence.sum())
    for xy in [(7.5, 4.5), (6.5, 5.5), (1.5, 4.5)]:
        assert value_at(grown, xy) == value_at(vm, xy)
    # Shrinking drops cells: new (0, 0) is old (3, 3).
    cut = reseat(vm, (3.0, 3.0), (3, 3))
    np.testing.assert_array_equal(cut.confidence, vm.confidence[3:6, 3:6])


def test_reseat_mask_moves_a_seen_mask_as_reseat_moves_the_map():
    mask = np.zeros(SHAPE, dtype=bool)
    mask[2, 3] = mask[8, 8] = True
    # old (r, c) -> new (r + 1, c + 2), as in the test above
    grown = reseat_mask(mask, (0.0, 0.0), (-2.0, -1.0), (11, 12), 1.0)
    assert grown.shape == (11, 12)
    assert set(zip(*np.nonzero(grown), strict=True)) == {(3, 5), (9, 10)}
    cut = reseat_mask(mask, (0.0, 0.0), (3.0, 3.0), (3, 3), 1.0)
    assert not cut.any()                       # both cells fall outside
    with pytest.raises(ValueError, match="^origin_xy_m:"):
        reseat_mask(mask, (0.0, 0.0), (0.5, 0.0), SHAPE, 1.0)


@pytest.mark.parametrize(("call", "name"), [
    (lambda vm: update(vm, 1.2, POSE, 0.0, HFOV, RANGE), "score"),
    (lambda vm: update(vm, -0.1, POSE, 0.0, HFOV, RANGE), "score"),
    (lambda vm: update(vm, 0.5, POSE, 0.0, 0.0, RANGE), "hfov_rad"),
    (lambda vm: update(vm, 0.5, POSE, 0.0, math.pi, RANGE), "hfov_rad"),
    (lambda vm: update(vm, 0.5, POSE, 0.0, HFOV, 0.0), "max_range_m"),
    (lambda vm: update(vm, 0.5, POSE, 0.0, HFOV, RANGE, visible=np.ones((3, 3), bool)),
     "visible"),
    (lambda vm: empty((0.0, 0.0), 0.0, SHAPE), "cell_m"),
    (lambda vm: empty((0.0, 0.0), 1.0, (0, 3)), "shape"),
    (lambda vm: reseat(vm, (0.5, 0.0), SHAPE), "origin_xy_m"),
    (lambda vm: value_at(vm, POSE, radius_m=-1.0), "radius_m"),
])
def test_bad_inputs_raise_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=f"^{name}:"):
        call(empty((0.0, 0.0), 1.0, SHAPE))
