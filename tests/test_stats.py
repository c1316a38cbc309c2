"""experiments/stats.py on constructed data whose right answer is known: the cluster (maze-level) bootstrap
with and without maze effects, the Kaplan-Meier median by hand, Holm by hand, one Wilcoxon convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from experiments import stats as S


def dataset(rng, mazes: int, seeds: int, maze_sd: float, noise_sd: float, mu: float = 50.0):
    effects = rng.normal(0.0, maze_sd, mazes)
    values = [mu + effects[m] + rng.normal(0.0, noise_sd) for m in range(mazes) for _ in range(seeds)]
    strata = [f"m{m}" for m in range(mazes) for _ in range(seeds)]
    return values, strata


def test_with_strong_maze_effects_the_cluster_interval_covers_the_population_mean_and_is_wider():
    """20 mazes drawn from a population (maze effect sd 10), 5 seeds each (noise sd 1): the population mean
    is 50. Over 200 data sets the cluster interval covers it at about the nominal 95% (stated tolerance:
    88-99%); the within-maze intervals (stratified bootstrap, t over episodes) answer "these mazes" and
    cover it far less often (the stratified bootstrap < 20%, the t interval over 100 episodes < 75%), being
    narrower (the cluster interval > 3x the first and > 1.5x the second, in median width)."""
    rng = np.random.default_rng(1)
    hits = {"cluster": 0, "bootstrap": 0, "t": 0}
    widths = {k: [] for k in hits}
    reps = 200
    for r in range(reps):
        v, s = dataset(rng, 20, 5, 10.0, 1.0)
        for method in hits:
            e = (S.cluster_bootstrap(v, s, resamples=2000, seed=r) if method == "cluster" else
                 S.stratified_bootstrap(v, s, resamples=2000, seed=r) if method == "bootstrap" else
                 S.t_interval(v))
            hits[method] += e.lo <= 50.0 <= e.hi
            widths[method].append(e.hi - e.lo)
    assert 0.88 <= hits["cluster"] / reps <= 0.99, hits
    assert hits["bootstrap"] / reps < 0.2 and hits["t"] / reps < 0.75, hits
    assert np.median(widths["cluster"]) > 3 * np.median(widths["bootstrap"])
    assert np.median(widths["cluster"]) > 1.5 * np.median(widths["t"])


def test_without_maze_effects_the_cluster_and_the_episode_intervals_agree():
    """No maze effect (every value iid): the cluster interval and the t interval over episodes estimate the
    same thing; their widths agree within 20% (median ratio over 100 data sets) and both cover at 88-99%."""
    rng = np.random.default_rng(2)
    ratios, cover_c, cover_t = [], 0, 0
    for r in range(100):
        v, s = dataset(rng, 20, 5, 0.0, 3.0)
        c, t = S.cluster_bootstrap(v, s, resamples=2000, seed=r), S.t_interval(v)
        ratios.append((c.hi - c.lo) / (t.hi - t.lo))
        cover_c += c.lo <= 50.0 <= c.hi
        cover_t += t.lo <= 50.0 <= t.hi
    assert 0.8 <= float(np.median(ratios)) <= 1.2, np.median(ratios)
    assert 0.88 <= cover_c / 100 <= 0.99 and 0.88 <= cover_t / 100 <= 1.0


def test_the_cluster_bootstrap_is_reproducible_and_degenerate_cases():
    v, s = [1.0, 2.0, 3.0, 10.0, 11.0, 12.0, 5.0, 6.0, 7.0], list("aaabbbccc")
    e = S.cluster_bootstrap(v, s)
    assert e == S.cluster_bootstrap(v, s) == S.cluster_bootstrap(v[::-1], s[::-1])
    assert e.mean == pytest.approx(57 / 9) and e.n == 9
    # the interval lies within the range of the maze means (2, 11, 6): no resample can leave it
    assert 2.0 <= e.lo < e.mean < e.hi <= 11.0
    one = S.cluster_bootstrap([1.0, 5.0], ["a", "a"])
    assert one.mean == 3.0 and not one.has_ci  # one maze: nothing to generalise from
    assert S.cluster_bootstrap([4.0, 4.0, 4.0], list("abc")) == S.Estimate(4.0, 4.0, 4.0, 3)
    assert S.cluster_bootstrap([None, float("nan")], ["a", "b"]).n == 0
    assert S.estimate(v, s) == e  # cluster is the default
    with pytest.raises(ValueError, match="needs the strata"):
        S.estimate(v, None, "cluster")


def test_the_paired_test_generalises_over_mazes_with_the_cluster_method():
    # maze a: 3 seeds all +1; maze b: 3 seeds all -0.5; maze c: +2: the per-maze means are (1, -0.5, 2)
    a = [1.0, 1.0, 1.0, -0.5, -0.5, -0.5, 2.0, 2.0, 2.0]
    s = list("aaabbbccc")
    p = S.paired(a, [0.0] * 9, s, "cluster")
    assert p.p == pytest.approx(sps.wilcoxon([1.0, -0.5, 2.0], zero_method="pratt").pvalue)
    assert S.paired(a, [0.0] * 9, s, "t").p == pytest.approx(sps.wilcoxon(a, zero_method="pratt").pvalue)


def test_kaplan_meier_median_by_hand():
    """Times 1, 2, 3+, 4, 5+ (+: censored). S(1) = 4/5, S(2) = 4/5 * 3/4 = 0.6, 3 is censored (3 at risk
    after it... 2 at risk at 4), S(4) = 0.6 * 1/2 = 0.3 <= 0.5: the median is 4. (The naive median of the
    values, 3, would treat a censored time as observed.)"""
    assert S.km_median([1, 2, 3, 4, 5], [True, True, False, True, False]) == 4.0
    assert S.km_median([5, 1, 4, 3, 2], [False, True, True, False, True]) == 4.0  # order does not matter
    # no censoring: the KM median is the smallest t with F(t) >= 1/2
    assert S.km_median([10, 20, 30, 40], [True] * 4) == 20.0
    # fewer than half reach the level: no median (reported as "> horizon")
    assert S.km_median([7, 100, 100, 100], [True, False, False, False]) is None
    assert S.km_median([], []) is None


def test_censored_times_count_the_censored_and_never_average_them_as_times():
    c = S.censored_times([30, None, 50, None, None], 100, list("ababa"), "t")
    assert (c.n, c.never, c.horizon) == (5, 3, 100.0)
    assert c.median is None and c.fmt_median() == "> 100"
    # the restricted mean to the horizon: the area under the KM survival curve from 0 to 100
    km = sps.ecdf(sps.CensoredData(uncensored=[30, 50], right=[100, 100, 100])).sf
    grid = np.arange(0, 100)
    area = float(np.sum(km.evaluate(grid)))  # unit steps: the integral of a step function on integers
    assert c.rmst.mean == pytest.approx(area) == pytest.approx((30 + 50 + 300) / 5)
    d = S.censored_times([30, 40, 50, None], 100, list("abab"), "t")
    assert d.never == 1 and d.median == 40.0 and d.fmt_median() == "40"


def test_holm_by_hand():
    # sorted 0.01, 0.03, 0.04 (m = 3): 0.03, max(0.03, 0.06), max(0.06, 0.04)
    assert S.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert S.holm([0.5, 0.001]) == pytest.approx([0.5, 0.002])
    out = S.holm([0.2, float("nan"), 0.9])
    assert out[0] == pytest.approx(0.4) and math.isnan(out[1]) and out[2] == pytest.approx(0.9)
    assert S.holm([]) == []


def test_one_wilcoxon_convention_pratt_keeps_zero_differences():
    d = [0.0, 0.0, 1.0, 2.0, 3.0, -2.5, 4.0, 5.0, 6.0]
    assert S.wilcoxon_p(d) == pytest.approx(sps.wilcoxon(d, zero_method="pratt").pvalue)
    assert S.wilcoxon_p(d) != pytest.approx(sps.wilcoxon(d).pvalue)  # scipy's default (wilcox) drops zeros
    assert S.wilcoxon_p([0.0, 0.0, 0.0]) == 1.0 and math.isnan(S.wilcoxon_p([1.0]))
    assert S.wilcoxon_p([1.0, 2.0, 3.0, 4.0, 5.0], "greater") < S.wilcoxon_p([1.0, 2.0, 3.0, 4.0, 5.0])


def test_the_cluster_bootstrap_is_scipys_percentile_bootstrap_of_the_per_maze_ratio():
    rng = np.random.default_rng(5)
    v, s = dataset(rng, 12, 3, 5.0, 2.0)
    v, s = v[:-2], s[:-2]  # unequal cluster sizes: the ratio, not the mean of maze means
    mine = S.cluster_bootstrap(v, s, resamples=20000)
    keys = sorted(set(s))
    sums = np.array([sum(x for x, c in zip(v, s) if c == k) for k in keys])
    counts = np.array([float(s.count(k)) for k in keys])
    ref = sps.bootstrap((sums, counts), lambda a, b, axis=-1: a.sum(axis=axis) / b.sum(axis=axis),
                        paired=True, vectorized=True, n_resamples=20000, method="percentile",
                        rng=np.random.default_rng(0)).confidence_interval
    assert mine.mean == pytest.approx(sums.sum() / counts.sum())
    width = ref.high - ref.low
    assert abs(mine.lo - ref.low) < 0.05 * width and abs(mine.hi - ref.high) < 0.05 * width
