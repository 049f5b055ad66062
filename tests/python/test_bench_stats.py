"""Bootstrap statistics of the benchmark report against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from igv.bench.stats import bootstrap_ci, paired_bootstrap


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
