"""Seeded bootstrap statistics for the benchmark report.

* :func:`bootstrap_ci`: percentile interval of the mean over episodes resampled with replacement.
* :func:`paired_bootstrap`: two methods on the *same* episodes; the per-episode differences d_i are
  resampled and the two-sided p-value of "mean difference = 0" is the fraction of resampled means of the
  centred differences (d_i - mean d) at least as far from 0 as the observed mean (Efron & Tibshirani
  1993, sec. 16.4: bootstrap under the null by centring). p has the resolution 1 / (resamples + 1).
* :func:`cluster_paired_bootstrap`: the paired bootstrap when the pairs come in dependent groups (the
  searches of one multi-day sequence share a house, a robot history and, for an updating method, a prior
  built from the earlier searches): whole groups are resampled with replacement and the statistic is the
  mean difference over the searches drawn (sum of d / count; Davison & Hinkley 1997, sec. 3.8, the
  "resample clusters" scheme), p by centring as above. With one search per group it is the paired
  bootstrap.
* :func:`margin_difference`: whether a paired margin differs between two *independent* sets of
  episodes (the full method's lead over a baseline in small homes against its lead in large ones): each
  set's per-episode differences are resampled on their own and the statistic is the difference of the two
  means; p by centring each set, as above.
* :func:`mcnemar_exact`: the paired test for a binary outcome (success): only the discordant episodes
  count, b (the reference solves, the other does not) and c (the reverse); under "same success rate" b is
  Binomial(b + c, 1/2), and the two-sided exact p is ``scipy.stats.binomtest(b, b + c, 0.5)`` (McNemar
  1947; the exact form of his test). It is valid at any number of pairs.

The bootstrap treats the episodes as a sample of the population; with few pairs its percentile interval
is too narrow (all differences equal give a zero-width interval such as [100, 100]) and its p is not
trustworthy, so comparisons on fewer than :data:`MIN_PAIRS` pairs are flagged (``PairedTest.small``) and
the report shows McNemar's p for them instead of an interval.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

MIN_PAIRS = 30  # fewer paired episodes: the bootstrap's interval and p are not reported


@dataclass(frozen=True)
class Interval:
    mean: float
    lo: float
    hi: float
    n: int

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


@dataclass(frozen=True)
class PairedTest:
    n: int
    mean_diff: float  # mean of (reference - other)
    lo: float  # 95% percentile interval of the mean difference
    hi: float
    p_value: float

    @property
    def small(self) -> bool:
        """Fewer than MIN_PAIRS pairs: the bootstrap interval and p say little (see the module docstring)."""
        return self.n < MIN_PAIRS

    def to_dict(self) -> dict[str, float | int | bool]:
        return asdict(self) | {"small_sample": self.small}


@dataclass(frozen=True)
class McNemarTest:
    n: int  # paired episodes
    b: int  # the reference succeeded and the other did not
    c: int  # the other succeeded and the reference did not
    p_value: float  # exact two-sided; 1.0 without discordant pairs

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _resample_means(values: np.ndarray, resamples: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(values), size=(resamples, len(values)))
    return values[idx].mean(axis=1)


def bootstrap_ci(values, resamples: int = 10000, seed: int = 0, level: float = 0.95) -> Interval:
    """Mean of ``values`` with its percentile bootstrap interval; (nan, nan, nan, 0) when empty."""
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    if resamples < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples}")
    means = _resample_means(v, resamples, seed)
    alpha = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(means, [alpha, 100.0 - alpha])
    return Interval(float(v.mean()), float(lo), float(hi), int(v.size))


def paired_bootstrap(reference, other, resamples: int = 10000, seed: int = 0) -> PairedTest:
    """Paired bootstrap of mean(reference - other) on the same episodes (arrays aligned by episode)."""
    a = np.asarray(reference, dtype=np.float64).ravel()
    b = np.asarray(other, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples must align: reference has {a.size} values, other has {b.size}")
    if a.size == 0:
        return PairedTest(0, float("nan"), float("nan"), float("nan"), float("nan"))
    d = a - b
    observed = float(d.mean())
    means = _resample_means(d, resamples, seed)
    lo, hi = np.percentile(means, [2.5, 97.5])
    centred = means - observed
    # A tiny tolerance so that resampled means equal to the observed one in exact arithmetic count.
    extreme = int(np.count_nonzero(np.abs(centred) >= abs(observed) - 1e-12))
    return PairedTest(int(d.size), observed, float(lo), float(hi), (extreme + 1) / (resamples + 1))


def cluster_paired_bootstrap(reference, other, clusters, resamples: int = 10000, seed: int = 0) -> PairedTest:
    """Paired bootstrap of mean(reference - other) resampling whole ``clusters`` (one label per pair, e.g.
    the sequence id); ``n`` is the number of pairs, the interval and p are those of the cluster scheme."""
    a = np.asarray(reference, dtype=np.float64).ravel()
    b = np.asarray(other, dtype=np.float64).ravel()
    labels = np.asarray(clusters).ravel()
    if a.shape != b.shape or a.shape != labels.shape:
        raise ValueError(
            f"paired samples and clusters must align: {a.size} reference, {b.size} other, "
            f"{labels.size} labels"
        )
    if a.size == 0:
        return PairedTest(0, float("nan"), float("nan"), float("nan"), float("nan"))
    _, group = np.unique(labels, return_inverse=True)
    d = a - b
    sums = np.bincount(group, weights=d)
    counts = np.bincount(group).astype(np.float64)
    observed = float(d.mean())
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, sums.size, size=(resamples, sums.size))
    means = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    # Under the null the differences are centred (d - mean d): a cluster's sum shifts by count * mean.
    centred = (sums - counts * observed)[idx].sum(axis=1) / counts[idx].sum(axis=1)
    extreme = int(np.count_nonzero(np.abs(centred) >= abs(observed) - 1e-12))
    return PairedTest(int(d.size), observed, float(lo), float(hi), (extreme + 1) / (resamples + 1))


@dataclass(frozen=True)
class MarginDifference:
    n_first: int
    n_second: int
    mean_diff: float  # mean of the second set's differences - mean of the first set's
    lo: float  # 95% percentile interval
    hi: float
    p_value: float  # two-sided, "the two margins are equal"

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def margin_difference(first, second, resamples: int = 10000, seed: int = 0) -> MarginDifference:
    """Bootstrap of mean(second) - mean(first) for two independent samples of per-episode differences
    (each resampled on its own, with its own seeded stream); p of "equal means" by centring both."""
    a = np.asarray(first, dtype=np.float64).ravel()
    b = np.asarray(second, dtype=np.float64).ravel()
    if a.size == 0 or b.size == 0:
        raise ValueError(f"margin_difference needs two non-empty samples, got {a.size} and {b.size} values")
    observed = float(b.mean() - a.mean())
    means_a = _resample_means(a - a.mean(), resamples, seed)
    means_b = _resample_means(b - b.mean(), resamples, seed + 1)
    centred = means_b - means_a
    lo, hi = np.percentile(centred + observed, [2.5, 97.5])
    extreme = int(np.count_nonzero(np.abs(centred) >= abs(observed) - 1e-12))
    return MarginDifference(
        int(a.size), int(b.size), observed, float(lo), float(hi), (extreme + 1) / (resamples + 1)
    )


def _binary(values, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64).ravel()
    bad = v[(v != 0.0) & (v != 1.0)]
    if bad.size:
        raise ValueError(f"McNemar's test needs binary outcomes (0/1): {name} has {float(bad[0])!r}")
    return v.astype(bool)


def mcnemar_exact(reference, other) -> McNemarTest:
    """McNemar's exact test of paired binary outcomes (arrays aligned by episode; True/1 = success)."""
    from scipy.stats import binomtest

    a = _binary(reference, "reference")
    o = _binary(other, "other")
    if a.shape != o.shape:
        raise ValueError(f"paired samples must align: reference has {a.size} values, other has {o.size}")
    b = int(np.count_nonzero(a & ~o))
    c = int(np.count_nonzero(~a & o))
    if a.size == 0:
        return McNemarTest(0, 0, 0, float("nan"))
    p = 1.0 if b + c == 0 else float(binomtest(b, b + c, 0.5, alternative="two-sided").pvalue)
    return McNemarTest(int(a.size), b, c, p)


def error_bar_end(entry: dict[str, float], side: str) -> float:
    """The ``side`` ("lo" / "hi") end of an interval entry for a plot's error bar; the mean (no bar) on
    fewer than MIN_PAIRS episodes, where the interval says little."""
    return entry["mean"] if entry["n"] < MIN_PAIRS else entry[side]
