"""The statistics of the reports and the ablation: means with 95% intervals, paired differences, censored
times, and the multiplicity correction.

Three interval methods, chosen once per report (``build_report(..., ci=...)``, ``--ci``):

* ``cluster`` (the default): a percentile bootstrap over mazes (a cluster bootstrap: each resample draws as
  many mazes as there are, with replacement, and keeps every episode of each drawn maze; the estimate is the
  pooled mean, sum of values / number of values), via ``scipy.stats.bootstrap`` on the per-maze (sum, count)
  pairs, 10 000 resamples from a fixed seed, so a report is the same bytes every time. It answers "other mazes
  like these, other seeds": the interval that generalises over mazes. One maze gives no interval.
* ``t``: Student's t interval of the mean over the n values as if independent (episodes pooled): *mazes
  fixed*, shown only as such.
* ``bootstrap``: a percentile bootstrap stratified by maze (within every maze its values are resampled with
  replacement): *mazes fixed* ("these mazes, other seeds"); one seed per maze gives a point.

A paired difference is the mean of ``a - b`` over the pairs (the same maze and seed, and level) with its
interval (the same method) and a two-sided Wilcoxon signed-rank test (``scipy.stats.wilcoxon``,
``zero_method="pratt"``: zero differences stay in the ranking, which is conservative when many pairs tie; all
differences zero: p = 1). With ``cluster`` the test is over mazes too: on the per-maze mean differences.
Pratt is the one convention of every Wilcoxon test in experiments/ (the report, the claims, the ablation).

Censoring: an episode that never reaches a coverage level within the horizon H is *censored* at H. Its time is
never averaged as if it were H; :func:`censored_times` gives the count that never reach it, the Kaplan-Meier
median (``scipy.stats.ecdf`` on right-censored data; "> H" when fewer than half reach it) and the restricted
mean time to the horizon, RMST = the area under the Kaplan-Meier survival curve from 0 to H (with censoring
only at H this equals the mean of min(T, H): an estimand of its own, "expected ticks spent below the level
within H", reported under that name and with the censored count beside it).

Multiplicity: :func:`holm` adjusts a family of p-values (Holm's step-down, controlling the family-wise error
rate); the report applies it across the checks of its claims, the ablation across its rows.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats as sps

LEVEL = 0.95
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20230517  # any fixed value: the report must be reproducible
METHODS = ("cluster", "t", "bootstrap")
DEFAULT_METHOD = "cluster"
METHOD_NAMES = {"cluster": "cluster (maze-level) percentile bootstrap",
                "t": "Student t interval (mazes fixed: episodes pooled as independent)",
                "bootstrap": "stratified (by maze) percentile bootstrap (mazes fixed)"}
#: Methods whose intervals are for the mazes of the table only (other seeds), not for other mazes.
MAZES_FIXED = frozenset({"t", "bootstrap"})
ALPHA = 0.05


@dataclass(frozen=True)
class Estimate:
    """A mean and its confidence interval over ``n`` values (``lo``/``hi`` nan when n < 2)."""

    mean: float
    lo: float
    hi: float
    n: int

    @property
    def has_ci(self) -> bool:
        return not (math.isnan(self.lo) or math.isnan(self.hi))

    def fmt(self, digits: int = 1, signed: bool = False) -> str:
        """``12.3 [10.1, 14.5]``; ``-`` without values; no brackets without an interval."""
        if self.n == 0 or math.isnan(self.mean):
            return "-"
        f = f"{{:{'+' if signed else ''}.{digits}f}}"
        text = f.format(self.mean)
        if self.has_ci:
            return text + f" [{f.format(self.lo)}, {f.format(self.hi)}]"
        # n = 1, or one maze under the cluster bootstrap: nothing to generalise from
        return text + (" [n=1: no CI]" if self.n == 1 else " [1 maze: no CI]")

    def scaled(self, k: float) -> "Estimate":
        lo, hi = sorted((self.lo * k, self.hi * k)) if self.has_ci else (self.lo, self.hi)
        return Estimate(self.mean * k, lo, hi, self.n)


@dataclass(frozen=True)
class Paired:
    """The mean paired difference ``a - b`` with its interval and the Wilcoxon signed-rank p-value."""

    diff: Estimate
    p: float  # nan when fewer than 2 pairs

    @property
    def n(self) -> int:
        return self.diff.n

    def fmt_p(self) -> str:
        if math.isnan(self.p):
            return "p = -"
        return f"p = {self.p:.2g}" if self.p >= 0.001 else "p < 0.001"


def _clean(values: Sequence[float]) -> np.ndarray:
    x = np.asarray([v for v in values if v is not None], dtype=float)
    return x[~np.isnan(x)]


def t_interval(values: Sequence[float], level: float = LEVEL) -> Estimate:
    """Mean and Student t interval; None and nan values are left out (and not counted in n)."""
    x = _clean(values)
    n = len(x)
    if n == 0:
        return Estimate(float("nan"), float("nan"), float("nan"), 0)
    m = float(x.mean())
    if n == 1:
        return Estimate(m, float("nan"), float("nan"), 1)
    sd = float(x.std(ddof=1))
    if sd == 0.0:  # scipy returns nan for a zero scale; the interval of identical values is the point
        return Estimate(m, m, m, n)
    half = float(sps.t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)
    return Estimate(m, m - half, m + half, n)


def stratified_bootstrap(values: Sequence[float], strata: Sequence, level: float = LEVEL,
                         resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> Estimate:
    """Mean and percentile interval of a bootstrap that resamples within each stratum (maze).

    ``values[i]`` belongs to stratum ``strata[i]``; None/nan values are left out with their stratum entry.
    scipy's ``bootstrap`` has no strata, so the resampling is numpy's; the percentiles are numpy's too.
    """
    pairs = [(v, s) for v, s in zip(values, strata, strict=True) if v is not None and not math.isnan(v)]
    n = len(pairs)
    if n == 0:
        return Estimate(float("nan"), float("nan"), float("nan"), 0)
    x = np.array([v for v, _ in pairs], dtype=float)
    m = float(x.mean())
    if n == 1:
        return Estimate(m, float("nan"), float("nan"), 1)
    groups: dict = {}
    for i, (_, s) in enumerate(pairs):
        groups.setdefault(s, []).append(i)
    # Fixed orders (strata, then values within each): the same data gives the same draws. A stratum of one
    # value contributes that value to every resample; the others are drawn in one (resamples x k) matrix.
    fixed, pool, start, size = 0.0, [], [], []
    for s in sorted(groups, key=str):
        g = np.sort(x[groups[s]])
        if len(g) == 1:
            fixed += float(g[0])
            continue
        start += [len(pool)] * len(g)
        size += [len(g)] * len(g)
        pool += g.tolist()
    total = np.full(resamples, fixed)
    if pool:
        rng = np.random.default_rng(seed)
        start_a, size_a = np.array(start), np.array(size)
        draws = start_a + (rng.random((resamples, len(start))) * size_a).astype(np.int64)
        total += np.asarray(pool)[draws].sum(axis=1)
    means = total / n
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return Estimate(m, float(lo), float(hi), n)


def cluster_bootstrap(values: Sequence[float], clusters: Sequence, level: float = LEVEL,
                      resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> Estimate:
    """Pooled mean and percentile interval of a bootstrap that resamples whole clusters (mazes).

    ``values[i]`` belongs to cluster ``clusters[i]``; None/nan values are left out. Each resample draws as many
    clusters as there are, with replacement, and its statistic is sum(values) / count over the drawn clusters
    (the pooled mean, so unequal cluster sizes weigh as in the point estimate). This is
    ``scipy.stats.bootstrap((sums, counts), ratio, paired=True, method="percentile")`` on the per-cluster
    (sum, count) pairs (tests/test_stats.py checks the two agree), done here in one numpy draw because a report
    computes about a thousand intervals and scipy's general machinery costs 10-30x as much per call. Fewer
    than 2 clusters: no interval.
    """
    pairs = [(v, c) for v, c in zip(values, clusters, strict=True) if v is not None and not math.isnan(v)]
    n = len(pairs)
    if n == 0:
        return Estimate(float("nan"), float("nan"), float("nan"), 0)
    x = np.array([v for v, _ in pairs], dtype=float)
    m = float(x.mean())
    sums, counts = _cluster_sums(pairs)
    if len(sums) < 2:
        return Estimate(m, float("nan"), float("nan"), n)
    if float(x.min()) == float(x.max()):  # every resample gives the same mean
        return Estimate(m, m, m, n)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(sums), size=(resamples, len(sums)))
    means = sums[draws].sum(axis=1) / counts[draws].sum(axis=1)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return Estimate(m, min(float(lo), m), max(float(hi), m), n)


def _cluster_sums(pairs: list[tuple[float, object]]) -> tuple[np.ndarray, np.ndarray]:
    """Per-cluster sums and counts of (value, cluster) pairs, clusters in a fixed order (the same data gives
    the same draws whatever its order)."""
    groups: dict = {}
    for v, c in pairs:
        groups.setdefault(c, []).append(v)
    keys = sorted(groups, key=str)
    return (np.array([math.fsum(groups[k]) for k in keys]),
            np.array([len(groups[k]) for k in keys], dtype=float))


def estimate(values: Sequence[float], strata: Sequence | None = None, method: str = DEFAULT_METHOD) -> Estimate:
    """The mean with the interval of ``method`` (``cluster``, ``t`` or ``bootstrap``; ``cluster`` and
    ``bootstrap`` need the mazes, ``strata``)."""
    if method == "t":
        return t_interval(values)
    if method in ("bootstrap", "cluster"):
        if strata is None:
            raise ValueError(f"the {method} bootstrap needs the strata (mazes)")
        return stratified_bootstrap(values, strata) if method == "bootstrap" else cluster_bootstrap(values, strata)
    raise ValueError(f"unknown interval method {method!r} (expected one of {', '.join(METHODS)})")


def cluster_means(values: Sequence[float], clusters: Sequence) -> list[float]:
    """The mean of each cluster's values (None/nan left out), clusters in a fixed order."""
    groups: dict = {}
    for v, c in zip(values, clusters, strict=True):
        if v is not None and not math.isnan(v):
            groups.setdefault(c, []).append(float(v))
    return [math.fsum(groups[k]) / len(groups[k]) for k in sorted(groups, key=str)]


def wilcoxon_p(d: Sequence[float], alternative: str = "two-sided") -> float:
    """Wilcoxon signed-rank p-value of the differences ``d`` (Pratt's treatment of zeros; all zero: p = 1).

    ``alternative``: ``two-sided``, or ``greater`` / ``less`` (the differences' location above / below 0).
    """
    x = _clean(d)
    if len(x) < 2:
        return float("nan")
    if not np.any(x):
        return 1.0
    return _wilcoxon_p(tuple(x.tolist()), alternative)


@functools.lru_cache(maxsize=4096)
def _wilcoxon_p(x: tuple[float, ...], alternative: str) -> float:
    """scipy's p for the exact values ``x``, remembered: a report tests the same pairs under several claims,
    and with ties or zeros among at most 13 values scipy enumerates all 2**n sign flips one call at a time
    (seconds per test). The values round-trip exactly (float64 to Python float and back): the same p."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(sps.wilcoxon(np.asarray(x, dtype=float), zero_method="pratt", alternative=alternative).pvalue)


def paired(a: Sequence[float], b: Sequence[float], strata: Sequence | None = None,
           method: str = DEFAULT_METHOD) -> Paired:
    """Mean of ``a[i] - b[i]`` with its interval and the Wilcoxon p; a pair with a None/nan side is left
    out (``a`` and ``b`` must be aligned: the same maze, seed and level at each index). With ``cluster`` the
    Wilcoxon test runs on the per-maze mean differences (the unit that generalises), else on the pairs."""
    if len(a) != len(b):
        raise ValueError(f"paired samples differ in length ({len(a)} and {len(b)})")
    keep = [i for i in range(len(a)) if a[i] is not None and b[i] is not None
            and not math.isnan(a[i]) and not math.isnan(b[i])]
    d = [float(a[i]) - float(b[i]) for i in keep]
    st = [strata[i] for i in keep] if strata is not None else None
    return Paired(estimate(d, st, method), test_p(d, st, method))


def test_p(d: Sequence[float], strata: Sequence | None, method: str = DEFAULT_METHOD,
           alternative: str = "two-sided") -> float:
    """The Wilcoxon p of differences ``d`` the way ``method`` generalises: over per-maze means for
    ``cluster``, over the values themselves otherwise."""
    if method == "cluster" and strata is not None:
        return wilcoxon_p(cluster_means(d, strata), alternative)
    return wilcoxon_p(d, alternative)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment of a family of p-values (nan entries are left nan and not counted).

    The adjusted p of the k-th smallest of m p-values is max over j <= k of min(1, (m - j + 1) p_(j)); a
    hypothesis is rejected at family-wise level alpha iff its adjusted p < alpha.
    """
    idx = [i for i, p in enumerate(pvalues) if p is not None and not math.isnan(p)]
    order = sorted(idx, key=lambda i: pvalues[i])
    m = len(order)
    out = [float("nan")] * len(pvalues)
    running = 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * float(pvalues[i])))
        out[i] = running
    return out


# ---------------------------------------------------------------------------------------------- censoring

@dataclass(frozen=True)
class Censored:
    """Times to a level over episodes, some censored at the horizon: how many never reached it, the
    Kaplan-Meier median (None: not reached, fewer than half reached the level), the restricted mean to the
    horizon with its interval (:class:`Estimate`)."""

    n: int
    never: int
    horizon: float
    median: float | None
    rmst: Estimate

    def fmt_median(self) -> str:
        if self.n == 0:
            return "-"
        return f"{self.median:g}" if self.median is not None else f"> {self.horizon:g}"


def km_median(times: Sequence[float], reached: Sequence[bool]) -> float | None:
    """The Kaplan-Meier median of right-censored times (``reached[i]`` False: censored at ``times[i]``):
    the smallest time at which the estimated survival is at most 0.5, None if it never falls that far."""
    t = np.asarray(times, dtype=float)
    r = np.asarray(reached, dtype=bool)
    if t.size == 0 or not r.any():
        return None
    sf = sps.ecdf(sps.CensoredData(uncensored=t[r], right=t[~r])).sf
    below = np.nonzero(sf.probabilities <= 0.5)[0]
    return float(sf.quantiles[below[0]]) if below.size else None


def censored_times(times: Sequence[float | None], horizon: float, strata: Sequence | None = None,
                   method: str = DEFAULT_METHOD) -> Censored:
    """Times to a level (None: never reached within ``horizon``, censored there) summarised without
    averaging capped values as times: the count never reached, the KM median and the restricted mean time to
    the horizon (mean of min(T, horizon), the area under the KM curve to the horizon when censoring is at the
    horizon only) with ``method``'s interval."""
    reached = [t is not None for t in times]
    capped = [min(float(t), horizon) if t is not None else float(horizon) for t in times]
    return Censored(len(capped), reached.count(False), float(horizon), km_median(capped, reached),
                    estimate(capped, strata, method))


def band(mat: np.ndarray, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column-wise mean and t interval of a (samples x points) matrix, for the figures' bands."""
    mat = np.asarray(mat, dtype=float)
    n = mat.shape[0]
    m = mat.mean(axis=0)
    if n < 2:
        return m, m.copy(), m.copy()
    half = float(sps.t.ppf(0.5 + level / 2, n - 1)) * mat.std(axis=0, ddof=1) / math.sqrt(n)
    return m, m - half, m + half
