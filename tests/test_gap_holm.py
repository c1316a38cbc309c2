"""The gap table's multiplicity correction (experiments.optimum.gap.gap_table): family-wise intervals at the
Bonferroni level over every interval of the table, and the Holm-adjusted p of "ratio over the plan = 1",
each checked against experiments.stats computed by hand."""

from __future__ import annotations

import pytest

from experiments.optimum import gap
from experiments.stats import cluster_bootstrap, cluster_means, holm, wilcoxon_p

PLANS = {m: {"ticks": 100, "lower_bound": 80, "robots": 4} for m in "abcdefghij"}
MAZES = list("abcdefghij") * 2
H = [1000] * 20
SLOW = [130 + 7 * i % 40 for i in range(20)]  # well above the plan on every maze
EVEN = [100 + (-1) ** i * (3 + i % 4) for i in range(20)]  # about the plan


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip("|").split("|")]


def test_family_level_is_bonferroni():
    assert gap.family_level(1) == pytest.approx(0.95)
    assert gap.family_level(10) == pytest.approx(0.995)


def test_the_family_wise_intervals_and_holm_p_are_the_stats_helpers():
    groups = [("slow", 0.0, SLOW, MAZES, H), ("even", 0.0, EVEN, MAZES, H)]
    lines = gap.gap_table(groups, PLANS, 4)
    head = cells(lines[0])
    assert head[-3:] == ["/ plan [family-wise CI]", "/ bound [family-wise CI]", "Holm p (/ plan = 1)"]
    level = gap.family_level(4)  # 2 rows x 2 intervals
    pvals = []
    for (label, _, times, mazes, _), line in zip(groups, lines[2:]):
        row = cells(line)
        plan = [t / 100 for t in times]
        wide = cluster_bootstrap(plan, mazes, level)
        narrow = cluster_bootstrap(plan, mazes)
        assert row[7] == wide.fmt(2) and row[4] == narrow.fmt(2)
        assert wide.lo <= narrow.lo and narrow.hi <= wide.hi
        assert row[8] == cluster_bootstrap([t / 80 for t in times], mazes, level).fmt(2)
        pvals.append(wilcoxon_p(cluster_means([v - 1 for v in plan], mazes)))
    adjusted = holm(pvals)
    assert cells(lines[2])[9] == f"{adjusted[0]:.2g}" and cells(lines[3])[9] == f"{adjusted[1]:.2g}"
    assert adjusted[0] < 0.05 < adjusted[1]  # slower than the plan on every maze; the other not shown so


def test_a_row_without_a_test_has_no_holm_p():
    lines = gap.gap_table([("x", 0.1, [150], ["a"], [1000])], PLANS, 4)
    assert cells(lines[2])[-1] == "-" and "[n=1: no CI]" in cells(lines[2])[7]
