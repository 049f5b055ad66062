"""Bootstrap and McNemar statistics of the benchmark report against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from igv.bench.stats import MIN_PAIRS, bootstrap_ci, margin_difference, mcnemar_exact, paired_bootstrap


def test_ci_contains_the_mean_and_is_seeded():
    rng = np.random.default_rng(3)
    values = rng.random(40) < 0.6
    ci = bootstrap_ci(values, resamples=4000, seed=1)
    assert ci.n == 40
    assert ci.mean == pytest.approx(values.mean())
    assert ci.lo <= ci.mean <= ci.hi
    assert ci.lo < ci.hi
    assert bootstrap_ci(values, resamples=4000, seed=1) == ci
    # Normal approximation of a proportion's interval: half-width 1.96 * sqrt(p (1 - p) / n).
    half = 1.96 * np.sqrt(ci.mean * (1 - ci.mean) / 40)
    assert (ci.hi - ci.lo) / 2 == pytest.approx(half, rel=0.2)


def test_ci_of_two_values_matches_the_enumerated_bootstrap():
    # Resamples of [0, 1]: means 0 (p 1/4), 0.5 (p 1/2), 1 (p 1/4) -> 2.5% / 97.5% percentiles 0 and 1.
    ci = bootstrap_ci([0.0, 1.0], resamples=20000, seed=0)
    assert (ci.mean, ci.lo, ci.hi) == (0.5, 0.0, 1.0)


def test_ci_of_a_constant_is_degenerate_and_empty_is_nan():
    ci = bootstrap_ci([0.25] * 7)
    assert (ci.lo, ci.mean, ci.hi) == pytest.approx((0.25, 0.25, 0.25))
    empty = bootstrap_ci([])
    assert empty.n == 0 and np.isnan(empty.mean)


def test_paired_constant_improvement_has_the_smallest_p():
    ref = np.array([1, 1, 0, 1, 1, 0, 1, 1], dtype=float)
    other = ref - 0.5
    test = paired_bootstrap(ref, other, resamples=999, seed=0)
    assert test.mean_diff == pytest.approx(0.5)
    assert (test.lo, test.hi) == pytest.approx((0.5, 0.5))
    assert test.p_value == pytest.approx(1 / 1000)


def test_paired_identical_methods_have_p_one():
    values = [1.0, 0.0, 1.0, 0.3]
    test = paired_bootstrap(values, values, resamples=500, seed=0)
    assert test.mean_diff == 0.0
    assert test.p_value == 1.0


def test_paired_p_of_two_differences_matches_enumeration():
    # d = [0, 4]: resampled means 0, 2, 2, 4 (each 1/4); centred -2, 0, 0, 2; |.| >= 2 with probability 1/2.
    test = paired_bootstrap([0.0, 4.0], [0.0, 0.0], resamples=20000, seed=0)
    assert test.mean_diff == 2.0
    assert test.p_value == pytest.approx(0.5, abs=0.015)


def test_paired_detects_a_real_difference_but_not_noise():
    rng = np.random.default_rng(0)
    base = (rng.random(200) < 0.5).astype(float)
    better = np.maximum(base, (rng.random(200) < 0.3).astype(float))  # strictly more successes
    assert paired_bootstrap(better, base, resamples=2000).p_value < 0.01
    shuffled = rng.permutation(base)  # same SR, unrelated episodes
    assert paired_bootstrap(shuffled, base, resamples=2000).p_value > 0.05


def test_paired_rejects_misaligned_samples():
    with pytest.raises(ValueError, match="reference has 3 values, other has 2"):
        paired_bootstrap([1, 0, 1], [1, 0])


def _pairs(b: int, c: int, both: int = 0, neither: int = 0) -> tuple[list[int], list[int]]:
    """Aligned success lists with b (reference only), c (other only) and concordant episodes."""
    reference = [1] * b + [0] * c + [1] * both + [0] * neither
    other = [0] * b + [1] * c + [1] * both + [0] * neither
    return reference, other


def _exact_two_sided(b: int, c: int) -> float:
    """Two-sided exact McNemar p by hand: twice the smaller binomial tail of Binomial(b + c, 1/2)."""
    n = b + c
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2**n
    return min(1.0, 2.0 * tail)


def test_mcnemar_b8_c2_is_the_two_sided_binomial_p():
    # 2 * (C(10,0) + C(10,1) + C(10,2)) / 2^10 = 2 * 56 / 1024; the 9 concordant episodes do not count.
    test = mcnemar_exact(*_pairs(8, 2, both=5, neither=4))
    assert (test.n, test.b, test.c) == (19, 8, 2)
    assert test.p_value == pytest.approx(112 / 1024, rel=1e-12)
    assert mcnemar_exact(*_pairs(2, 8)).p_value == pytest.approx(112 / 1024, rel=1e-12)  # symmetric


@pytest.mark.parametrize(("b", "c"), [(5, 0), (10, 0), (44, 21), (20, 18), (3, 3), (1, 0), (0, 7)])
def test_mcnemar_matches_the_binomial_tails_by_hand(b, c):
    reference, other = _pairs(b, c, both=3, neither=2)
    assert mcnemar_exact(reference, other).p_value == pytest.approx(_exact_two_sided(b, c), rel=1e-9)


def test_mcnemar_without_discordant_pairs_is_p_one_and_empty_is_nan():
    assert mcnemar_exact(*_pairs(0, 0, both=6, neither=6)).p_value == 1.0
    empty = mcnemar_exact([], [])
    assert empty.n == 0 and math.isnan(empty.p_value)


def test_mcnemar_takes_booleans_and_rejects_non_binary_or_misaligned_input():
    assert mcnemar_exact([True, True, False], [False, False, False]).b == 2
    with pytest.raises(ValueError, match="binary outcomes.*other has 0.5"):
        mcnemar_exact([1, 0, 1], [1, 0.5, 1])
    with pytest.raises(ValueError, match="reference has 3 values, other has 2"):
        mcnemar_exact([1, 0, 1], [1, 0])


def test_few_pairs_are_flagged_where_the_bootstrap_claims_certainty():
    # Five episodes that only the reference solves: every bootstrap resample has mean 1, so the interval is
    # [1, 1] and p its smallest value, while the exact test says p = 2 / 2^5 = 0.0625 (not significant).
    reference, other = _pairs(5, 0)
    boot = paired_bootstrap(reference, other, resamples=999)
    assert (boot.lo, boot.hi) == (1.0, 1.0) and boot.p_value == pytest.approx(1 / 1000)
    assert boot.small and boot.to_dict()["small_sample"] is True
    assert mcnemar_exact(reference, other).p_value == pytest.approx(0.0625)
    assert paired_bootstrap(*_pairs(MIN_PAIRS - 1, 0), resamples=100).small
    assert not paired_bootstrap(*_pairs(MIN_PAIRS, 0), resamples=100).small


def test_margin_difference_of_constant_margins_is_exact_with_the_smallest_p():
    # Every small-home episode gains 0.1, every large-home one 0.3: the margins differ by 0.2 exactly.
    test = margin_difference(np.full(40, 0.1), np.full(25, 0.3), resamples=999)
    assert (test.n_first, test.n_second) == (40, 25)
    assert test.mean_diff == pytest.approx(0.2)
    assert test.lo == pytest.approx(0.2) and test.hi == pytest.approx(0.2)
    assert test.p_value == pytest.approx(1 / 1000)


def test_margin_difference_of_the_same_sample_is_zero_with_p_one():
    d = np.array([1.0, 0.0, -1.0, 1.0, 0.0])
    test = margin_difference(d, d, resamples=500)
    assert test.mean_diff == 0.0
    assert test.p_value == 1.0
    assert test.lo < 0.0 < test.hi


def test_margin_difference_matches_a_loop_reference():
    rng = np.random.default_rng(3)
    first = rng.choice([-1.0, 0.0, 1.0], size=30, p=[0.1, 0.6, 0.3])
    second = rng.choice([-1.0, 0.0, 1.0], size=20, p=[0.2, 0.6, 0.2])
    test = margin_difference(first, second, resamples=400, seed=7)
    # The reference: each set resampled with its own generator (seed, seed + 1), one resample at a time.
    ga, gb = np.random.default_rng(7), np.random.default_rng(8)
    ia = ga.integers(0, first.size, size=(400, first.size))
    ib = gb.integers(0, second.size, size=(400, second.size))
    diffs = np.array([second[ib[r]].mean() - first[ia[r]].mean() for r in range(400)])
    observed = second.mean() - first.mean()
    assert test.mean_diff == pytest.approx(observed)
    assert test.lo == pytest.approx(np.percentile(diffs, 2.5))
    assert test.hi == pytest.approx(np.percentile(diffs, 97.5))
    extreme = np.sum(np.abs(diffs - observed) >= abs(observed) - 1e-12)
    assert test.p_value == pytest.approx((extreme + 1) / 401)


def test_margin_difference_detects_a_real_gap_but_not_noise():
    def sample(ones: int, n: int) -> np.ndarray:
        return np.random.default_rng(n).permutation(np.r_[np.ones(ones), np.zeros(n - ones)])

    small = sample(90, 300)  # a margin of 0.30
    # 0.80 against 0.30 is far beyond the standard error of the difference (~0.04); 0.32 is within it.
    assert margin_difference(small, sample(160, 200)).p_value < 0.01
    assert margin_difference(small, sample(64, 200)).p_value > 0.3


def test_margin_difference_refuses_an_empty_sample():
    with pytest.raises(ValueError, match="non-empty"):
        margin_difference([], [1.0])
