"""Statistics with uncertainty: order-statistic percentile intervals, paired comparisons, given-data
sensitivity, angle wrapping; checked against closed forms and simulation."""

import math

import numpy as np
import pytest

from auvcosim.campaign.stats import given_data_sensitivity, paired_comparison, quantile_interval, wilson, wrap_angle


def test_median_interval_of_n_11_is_the_textbook_ranks():
    # n = 11, q = 0.5: P(B <= 1) = 12/2048 <= 0.025 < P(B <= 2) = 67/2048, so [X_(2), X_(10)], coverage 1 - 24/2048
    qi = quantile_interval(np.arange(1.0, 12.0), 0.5)
    assert (qi.value, qi.low, qi.high) == (6.0, 2.0, 10.0)
    assert qi.coverage == pytest.approx(1 - 24 / 2048, abs=1e-12)


def test_p95_of_96_runs_reaches_the_maximum_and_of_50_is_not_bounded_above():
    qi = quantile_interval(np.arange(96.0), 0.95)
    assert qi.high == 95.0 and np.isfinite(qi.low) and qi.low < qi.value  # the largest run bounds it
    assert qi.coverage >= 0.95
    qi = quantile_interval(np.arange(50.0), 0.95)  # P(all 50 below p95) = 0.95**50 = 0.077 > 0.025
    assert qi.high == math.inf and qi.coverage >= 0.95


def test_percentile_intervals_cover_the_true_quantile_at_their_level():
    rng = np.random.default_rng(7)
    q, n, hits, trials = 0.9, 200, 0, 400
    truth = -math.log(1 - q)  # exponential(1)
    for _ in range(trials):
        qi = quantile_interval(rng.exponential(size=n), q)
        assert qi.coverage >= 0.95
        hits += qi.low <= truth <= qi.high
    assert hits / trials >= 0.93  # 95 % nominal; 400 trials: 3 sigma below is about 0.917


def test_quantile_interval_refuses_bad_levels_and_drops_nan():
    with pytest.raises(ValueError, match="not in"):
        quantile_interval([1.0], 1.0)
    assert quantile_interval([np.nan, 1.0, 2.0], 0.5).n == 2
    assert quantile_interval([], 0.5).n == 0


def test_paired_comparison_counts_wins_on_common_samples():
    a = np.array([1.0, 2.0, 3.0, 4.0, np.nan])
    b = np.array([2.0, 2.0, 1.0, 5.0, 0.0])
    pc = paired_comparison(a, b)
    assert (pc.wins, pc.ties, pc.n) == (2, 1, 4)
    assert (pc.low, pc.high) == wilson(2, 4)
    assert pc.median_difference.value == pytest.approx(0.5)


def test_wilson_ends_are_exact():
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    low, high = wilson(5, 10)
    assert low == pytest.approx(0.2365931, abs=1e-6) and high == pytest.approx(0.7634069, abs=1e-6)


@pytest.mark.parametrize("method", ["delta", "rbd_fast", "pawn"])
def test_given_data_sensitivity_ranks_a_known_function(method):
    rng = np.random.default_rng(3)
    x = rng.uniform(-1.0, 1.0, size=(400, 3))
    y = 4.0 * x[:, 0] + 1.0 * x[:, 1] + 0.0 * x[:, 2] + 0.01 * rng.standard_normal(400)
    rows = given_data_sensitivity(x, y, ["a", "b", "c"], [(-1, 1)] * 3, method=method, seed=1, resamples=10)
    main = {r["parameter"]: r["value"] for r in rows if r["index"] in ("delta", "PAWN median", "S1")}
    assert main["a"] > main["b"] > main["c"]
    again = given_data_sensitivity(x, y, ["a", "b", "c"], [(-1, 1)] * 3, method=method, seed=1, resamples=10)
    assert rows == again  # seeded


@pytest.mark.parametrize("method", ["delta", "pawn"])
def test_given_data_sensitivity_with_seed_zero_is_seeded(method):
    # SALib's delta and PAWN skip their seeding for a seed of 0 ("if seed:"): the bootstrap must not
    # then depend on the global generator's state
    rng = np.random.default_rng(4)
    x = rng.uniform(-1.0, 1.0, size=(300, 3))
    y = 2.0 * x[:, 0] + np.sin(3.0 * x[:, 1]) + 0.05 * rng.standard_normal(300)
    np.random.seed(11)
    first = given_data_sensitivity(x, y, ["a", "b", "c"], [(-1, 1)] * 3, method=method, seed=0, resamples=10)
    np.random.seed(12)
    second = given_data_sensitivity(x, y, ["a", "b", "c"], [(-1, 1)] * 3, method=method, seed=0, resamples=10)
    assert first == second


def test_given_data_sensitivity_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match="n x 2"):
        given_data_sensitivity(np.zeros((5, 3)), np.zeros(5), ["a", "b"], [(0, 1)] * 2)
    with pytest.raises(ValueError, match="not one of"):
        given_data_sensitivity(np.zeros((5, 2)), np.zeros(5), ["a", "b"], [(0, 1)] * 2, method="sobol")


def test_wrap_angle_maps_to_the_half_open_interval():
    assert wrap_angle(0.3) == 0.3 and wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi
    assert wrap_angle(2 * math.pi + 0.25) == pytest.approx(0.25, abs=1e-15)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2, abs=1e-15)
    out = wrap_angle(np.array([7.0, -7.0, 1.0]))
    assert np.all((out > -math.pi) & (out <= math.pi)) and out[2] == 1.0
