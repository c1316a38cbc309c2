"""The decision rules of the claims: a check's outcome from its interval, the multiplicity correction across
a report's checks, and a claim's verdict from its checks. Numbers in, words out; no table, no text.

Outcomes of one check (experiments/claims.py computes the numbers):

* ``yes``: the paper's direction is supported (the 95% interval of the difference lies wholly on its side of
  zero, beyond the margin) and, where the paper gives a number, the mean is within the tolerance of it;
* ``direction``: the direction is supported, the magnitude is not (42% faster where the paper says 20%);
* ``unclear``: the interval straddles zero (or there are too few pairs for one);
* ``no``: the interval lies wholly on the other side (or within the margin), or excludes the whole tolerance
  band around the paper's number;
* ``untestable``: the table cannot answer.

Multiplicity (:func:`correct`): every check with a finding (``yes``, ``direction``, ``no``) carries the p-value
of the test behind it (Wilcoxon signed-rank, Pratt; for levels, equivalence and non-inferiority the one-sided
tests against the tolerance bounds, the larger of the two for an equivalence); Holm's adjustment runs over
every such p of a report, and a finding whose adjusted p is not below 0.05 becomes ``unclear``. A check with
no test (``within``: a count over every maze and seed, no inference) keeps its outcome.

A claim's verdict (:func:`combine`): *holds* when every check is ``yes``; *partly holds* when some are ``yes``
and none is ``no``; *direction only* when none is ``yes`` or ``no`` and some are ``direction``; *does not hold*
when any is ``no``; *inconclusive* when all are ``unclear``; *not testable* when one is ``untestable``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from experiments.stats import ALPHA, Estimate, holm

YES, DIRECTION, UNCLEAR, NO, NA = "yes", "direction", "unclear", "no", "untestable"
HOLDS, PARTLY, DIRECTION_ONLY, NOT, INCONCLUSIVE, UNTESTABLE = (
    "holds", "partly holds", "direction only", "does not hold", "inconclusive", "not testable")
VERDICTS = (HOLDS, PARTLY, DIRECTION_ONLY, NOT, INCONCLUSIVE, UNTESTABLE)
FINDINGS = frozenset({YES, DIRECTION, NO})


def direction(e: Estimate, margin: float = 0.0, target: float | None = None, tol: float | None = None) -> str:
    """The outcome of "the difference is positive (by more than ``margin``)" from its interval."""
    if not e.has_ci:
        return UNCLEAR
    if e.hi <= margin:
        return NO
    if e.lo > 0 and e.mean > margin:
        return YES if target is None or abs(e.mean - target) <= tol else DIRECTION
    # No sign shown, but the paper's number is: an interval that excludes the whole tolerance band refutes the
    # claim ("300 more iterations" against a rise of +0.4 [-1.1, +2.0]) rather than leaving it unclear.
    if target is not None and tol is not None and (e.hi < target - tol or e.lo > target + tol):
        return NO
    return UNCLEAR


def level(e: Estimate, target: float, tol: float) -> str:
    """"The mean is ``target`` +- ``tol``": yes when the interval lies within the band (an equivalence test),
    no when it lies wholly outside."""
    if e.has_ci and target - tol <= e.lo and e.hi <= target + tol:
        return YES
    if e.has_ci and (e.hi < target - tol or e.lo > target + tol):
        return NO
    return UNCLEAR


def non_inferior(d: Estimate, margin: float) -> str:
    """"At least as good, within ``margin``": yes when the interval does not reach below -margin (a tie
    counts), no when it lies wholly below."""
    if d.has_ci and d.lo >= -margin:
        return YES
    if d.has_ci and d.hi < -margin:
        return NO
    return UNCLEAR


def equivalent(d: Estimate, tol: float) -> str:
    """"Comparable within +-``tol``": yes when the interval lies within the band, no when wholly outside."""
    if d.has_ci and -tol <= d.lo and d.hi <= tol:
        return YES
    if d.has_ci and (d.lo > tol or d.hi < -tol):
        return NO
    return UNCLEAR


def correct(outcomes: Sequence[str], pvalues: Sequence[float], alpha: float = ALPHA
            ) -> tuple[list[str], list[float]]:
    """Holm across a family: (outcomes after the correction, adjusted p-values, nan where no test).

    Only findings (yes, direction, no) with a p-value enter the family; a finding whose adjusted p is not
    below ``alpha`` becomes ``unclear``.
    """
    if len(outcomes) != len(pvalues):
        raise ValueError("one p-value per outcome")
    family = [p if o in FINDINGS and p is not None and not math.isnan(p) else float("nan")
              for o, p in zip(outcomes, pvalues)]
    adjusted = holm(family)
    out = [UNCLEAR if o in FINDINGS and not math.isnan(q) and q >= alpha else o
           for o, q in zip(outcomes, adjusted)]
    return out, adjusted


def combine(outcomes: Sequence[str]) -> str:
    """A claim's verdict from its checks' outcomes (after the correction)."""
    if not outcomes or NA in outcomes:
        return UNTESTABLE
    if all(o == YES for o in outcomes):
        return HOLDS
    if NO in outcomes:
        return NOT
    if YES in outcomes:
        return PARTLY
    if DIRECTION in outcomes:
        return DIRECTION_ONLY
    return INCONCLUSIVE
