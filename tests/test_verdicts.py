"""The decision rules apart from the rendering (experiments/verdicts.py), Holm across a report's checks, and
claims read on first use rather than at import."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from experiments import verdicts as V
from experiments.claims import Frame, claims, evaluate, judge, judge_all
from experiments.stats import Estimate
from tests.conftest import REPO
from tests.test_report import NOISE, claim, grid


def test_outcome_rules_from_intervals():
    assert V.direction(Estimate(5, 1, 9, 10)) == V.YES
    assert V.direction(Estimate(5, 1, 9, 10), target=20, tol=5) == V.DIRECTION
    assert V.direction(Estimate(1, -2, 4, 10)) == V.UNCLEAR
    assert V.direction(Estimate(-3, -5, -1, 10)) == V.NO
    assert V.direction(Estimate(1, -2, 4, 10), target=20, tol=5) == V.NO  # the band is excluded
    assert V.direction(Estimate(5, math.nan, math.nan, 1)) == V.UNCLEAR
    assert V.level(Estimate(82, 80, 84, 10), 82, 5) == V.YES
    assert V.level(Estimate(82, 75, 89, 10), 82, 5) == V.UNCLEAR  # the mean alone is not enough
    assert V.level(Estimate(95, 90, 99, 10), 82, 5) == V.NO
    assert V.non_inferior(Estimate(0, 0, 0, 10), 0) == V.YES and V.non_inferior(Estimate(-5, -8, -2, 9), 1) == V.NO
    assert V.equivalent(Estimate(1, -2, 3, 10), 5) == V.YES and V.equivalent(Estimate(9, 6, 12, 10), 5) == V.NO


def test_holm_takes_back_findings_that_do_not_survive():
    outcomes = [V.YES, V.NO, V.DIRECTION, V.UNCLEAR, V.YES]
    p = [0.01, 0.03, 0.001, 0.5, math.nan]  # the last has no test (within: an exact count)
    out, q = V.correct(outcomes, p)
    # family: 0.01, 0.03, 0.001 (m = 3): adjusted 0.02, 0.03, 0.003; unclear and untested stay out
    assert q[:3] == pytest.approx([0.02, 0.03, 0.003]) and math.isnan(q[3]) and math.isnan(q[4])
    assert out == [V.YES, V.NO, V.DIRECTION, V.UNCLEAR, V.YES]
    out, q = V.correct([V.YES] * 3, [0.02, 0.03, 0.04])  # each would pass alone
    assert out == [V.UNCLEAR] * 3 and q == pytest.approx([0.06, 0.06, 0.06])
    with pytest.raises(ValueError):
        V.correct([V.YES], [])


def test_verdicts_are_strict():
    y, d, u, n, na = V.YES, V.DIRECTION, V.UNCLEAR, V.NO, V.NA
    assert V.combine([y, y, y]) == V.HOLDS
    assert V.combine([y, u]) == V.PARTLY
    assert V.combine([y, n]) == V.NOT  # partly only if none contradicts it
    assert V.combine([d]) == V.DIRECTION_ONLY and V.combine([d, u]) == V.DIRECTION_ONLY
    assert V.combine([u]) == V.INCONCLUSIVE and V.combine([na, y]) == V.UNTESTABLE


def test_a_report_corrects_across_all_its_claims():
    """One seed per maze on 6 mazes: dfs is faster on every one, but six same-signed pairs give p >= 1/32 and
    the claim has two such checks: after Holm neither survives (inconclusive, the text says what they were).
    With 12 pairs both survive, also when judged in one family with another claim's checks."""
    rows = grid(lambda s, i: {"ticks_to_33": 20 + NOISE[i] if s == "dfs" else 40 - NOISE[i]}, seeds=(1,))
    frame = Frame(rows, None, "t")
    one = claim("first-third")
    assert len(evaluate(one, frame).readings[0][1]) == 2
    alone = judge(one, frame)
    assert alone.verdict == V.INCONCLUSIVE
    assert [p.outcome for p in alone.parts] == [V.UNCLEAR] * 2 and all(p.q >= 0.05 > p.p for p in alone.parts)
    assert alone.text.count("[unclear after Holm; yes before]") == 2
    rows12 = grid(lambda s, i: {"ticks_to_33": 20 + NOISE[i] if s == "dfs" else 40 - NOISE[i],
                                "ticks_to_99": {"dfs": 300, "memory-greedy": 275, "commrl": 200}[s] + NOISE[i]})
    assert judge(one, Frame(rows12, None, "t")).verdict == V.HOLDS  # 12 pairs: p = 1/2048 survives
    family = judge_all([one, claim("full-coverage-100-25")], Frame(rows12, None, "t"))
    assert family[0].verdict == V.HOLDS and family[1].verdict == V.HOLDS
    assert all(p.q <= 4 * p.p + 1e-12 for j in family for p in j.parts)  # a family of four findings


def test_claims_are_read_on_first_use_not_at_import():
    code = ("import pathlib, sys\n"
            "reads = []\n"
            "orig = pathlib.Path.read_text\n"
            "def spy(self, *a, **k):\n"
            "    reads.append(self.name)\n"
            "    return orig(self, *a, **k)\n"
            "pathlib.Path.read_text = spy\n"
            "import experiments.claims, experiments.report, experiments.verdicts\n"
            "assert 'claims.toml' not in reads, reads\n"
            "n = len(experiments.claims.claims())\n"
            "assert reads.count('claims.toml') == 1 and n > 20, reads\n"
            "experiments.claims.claims(); experiments.claims.CLAIMS\n"
            "assert reads.count('claims.toml') == 1, reads\n"
            "print('ok')\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr
    assert claims() is claims()
