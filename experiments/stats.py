"""The statistics of the report: means with 95% confidence intervals and paired differences.

Two interval methods, chosen once per report (``build_report(..., ci=...)``, ``--ci``):

* ``t`` (the default): Student's t interval of the mean, ``mean +- t(0.975, n-1) * sd / sqrt(n)``, over the
  n values given (one per episode, i.e. per (maze, seed) pair, or one per pair of episodes for a paired
  difference). Values that are all equal give the point interval [mean, mean]; n = 1 gives no interval.
* ``bootstrap``: a percentile bootstrap stratified by maze (rliable's "stratified bootstrap": each resample
  draws, within every maze, as many of that maze's values as it has, with replacement), 10 000 resamples from
  a fixed seed, so the report is the same bytes every time. It answers "these mazes, other seeds"; with one
  seed per maze the interval has zero width (nothing varies within a maze) and says so by being a point.

A paired difference is the mean of ``a - b`` over the pairs (the same maze and seed, and level) with its
interval and a two-sided Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, ``zero_method="pratt"``: zero
differences stay in the ranking, which is conservative when many pairs tie; all differences zero: p = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats as sps

LEVEL = 0.95
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20230517  # any fixed value: the report must be reproducible
METHODS = ("t", "bootstrap")
METHOD_NAMES = {"t": "Student t interval", "bootstrap": "stratified (by maze) percentile bootstrap"}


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
        return text + (f" [{f.format(self.lo)}, {f.format(self.hi)}]" if self.has_ci else " [n=1: no CI]")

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


def estimate(values: Sequence[float], strata: Sequence | None = None, method: str = "t") -> Estimate:
    """The mean with the interval of ``method`` (``t`` or ``bootstrap``, which needs ``strata``)."""
    if method == "t":
        return t_interval(values)
    if method == "bootstrap":
        if strata is None:
            raise ValueError("the stratified bootstrap needs the strata (mazes)")
        return stratified_bootstrap(values, strata)
    raise ValueError(f"unknown interval method {method!r} (expected one of {', '.join(METHODS)})")


def wilcoxon_p(d: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the differences ``d`` (Pratt's treatment of zeros)."""
    x = _clean(d)
    if len(x) < 2:
        return float("nan")
    if not np.any(x):
        return 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(sps.wilcoxon(x, zero_method="pratt", alternative="two-sided").pvalue)


def paired(a: Sequence[float], b: Sequence[float], strata: Sequence | None = None,
           method: str = "t") -> Paired:
    """Mean of ``a[i] - b[i]`` with its interval and the Wilcoxon p; a pair with a None/nan side is left
    out (``a`` and ``b`` must be aligned: the same maze, seed and level at each index)."""
    if len(a) != len(b):
        raise ValueError(f"paired samples differ in length ({len(a)} and {len(b)})")
    keep = [i for i in range(len(a)) if a[i] is not None and b[i] is not None
            and not math.isnan(a[i]) and not math.isnan(b[i])]
    d = [float(a[i]) - float(b[i]) for i in keep]
    st = [strata[i] for i in keep] if strata is not None else None
    return Paired(estimate(d, st, method), wilcoxon_p(d))


def band(mat: np.ndarray, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column-wise mean and t interval of a (samples x points) matrix, for the figures' bands."""
    mat = np.asarray(mat, dtype=float)
    n = mat.shape[0]
    m = mat.mean(axis=0)
    if n < 2:
        return m, m.copy(), m.copy()
    half = float(sps.t.ppf(0.5 + level / 2, n - 1)) * mat.std(axis=0, ddof=1) / math.sqrt(n)
    return m, m - half, m + half
