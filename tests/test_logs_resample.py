"""Causal zero-order hold, timestamp cleaning and gap finding (airspeed_fdi.logs.resample)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airspeed_fdi.logs.resample import (
    clean_timestamps,
    find_gaps,
    increasing_mask,
    resample_zoh,
)


def test_zoh_holds_last_sample_at_or_before_each_time():
    t_src = np.array([0.0, 0.25, 1.0])
    x_src = np.array([10.0, 20.0, 30.0])
    x, age = resample_zoh(t_src, x_src, np.array([-0.1, 0.0, 0.2, 0.25, 0.9, 1.0, 1.5]))
    np.testing.assert_array_equal(x, [np.nan, 10.0, 10.0, 20.0, 20.0, 30.0, 30.0])
    np.testing.assert_allclose(age, [np.inf, 0.0, 0.2, 0.0, 0.65, 0.0, 0.5], atol=1e-12)


def test_zoh_drops_values_older_than_the_hold_limit():
    x, age = resample_zoh(np.array([0.0, 2.0]), np.array([1.0, 2.0]),
                          np.array([0.0, 0.4, 0.6, 2.0]), max_age=0.5)
    np.testing.assert_array_equal(x, [1.0, 1.0, np.nan, 2.0])
    np.testing.assert_allclose(age, [0.0, 0.4, 0.6, 0.0], atol=1e-12)


def test_zoh_rounding_slack_keeps_decimal_times_aligned():
    # 0.1 + 0.2 != 0.3 in binary; a sample logged at "0.3" must be used at grid time 0.3
    grid = 0.1 + np.arange(4) * 0.1
    x, _ = resample_zoh(np.array([0.1, 0.2, 0.3, 0.4]), np.arange(4.0), grid)
    np.testing.assert_array_equal(x, [0.0, 1.0, 2.0, 3.0])


def test_zoh_rejects_unsorted_source():
    with pytest.raises(ValueError, match="strictly increasing"):
        resample_zoh(np.array([0.0, 0.0]), np.array([1.0, 2.0]), np.array([0.0]))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 100, allow_nan=False), min_size=1, max_size=40, unique=True),
       st.floats(0, 100, allow_nan=False), st.integers(0, 2**32 - 1))
def test_zoh_is_causal(times, cut, seed):
    """Changing every source sample after ``cut`` never changes the output up to ``cut``."""
    t_src = np.sort(np.array(times))
    rng = np.random.default_rng(seed)
    x_src = rng.normal(size=t_src.size)
    grid = np.linspace(0, 100, 201)
    x1, _ = resample_zoh(t_src, x_src, grid)
    future = t_src > cut + 1e-6
    x_changed = np.where(future, x_src + 1000.0, x_src)
    x2, _ = resample_zoh(t_src, x_changed, grid)
    past = grid <= cut
    np.testing.assert_array_equal(x1[past], x2[past])
    # and each held value is the last source sample not after the grid time
    for g, v in zip(grid, x1, strict=True):
        before = t_src <= g + 1e-6
        assert (np.isnan(v) and not before.any()) or v == x_src[before][-1]


def test_increasing_mask_drops_duplicates_and_backward_jumps():
    t = np.array([0.0, 1.0, 1.0, 0.5, 2.0, np.nan, 3.0, 2.5, 4.0])
    np.testing.assert_array_equal(increasing_mask(t),
                                  [1, 1, 0, 0, 1, 0, 1, 0, 1])


def test_one_corrupt_far_future_stamp_costs_one_sample():
    t = np.array([0.0, 0.1, 0.2, 1e9, 0.3, 0.4])
    np.testing.assert_array_equal(increasing_mask(t), [1, 1, 1, 0, 1, 1])


def test_clock_reset_keeps_the_longer_increasing_run():
    t = np.concatenate([np.arange(5.0), np.arange(10.0) * 0.5])
    keep = increasing_mask(t)
    assert keep.sum() == 10
    assert np.all(np.diff(t[keep]) > 0)


def test_clean_timestamps_describes_the_dropped_samples():
    keep, issue = clean_timestamps(np.array([0.0, 0.1, 0.1, 0.05, 0.2]))
    assert keep.tolist() == [True, True, False, False, True]
    assert (issue.n_dropped, issue.first_index, issue.n_duplicates) == (2, 2, 1)
    assert issue.first_time_s == pytest.approx(0.1)
    assert clean_timestamps(np.array([0.0, 1.0]))[1] is None


def test_find_gaps_reports_leading_inner_and_trailing_gaps():
    t = np.array([1.0, 1.1, 1.2, 3.0, 3.1])
    gaps = find_gaps(t, max_age=0.5, t_start=0.0, t_stop=5.0)
    np.testing.assert_allclose(gaps, [(0.0, 1.0), (1.7, 1.3), (3.6, 1.4)], atol=1e-12)
    assert find_gaps(np.array([]), 0.5, 0.0, 2.0) == [(0.0, 2.0)]
