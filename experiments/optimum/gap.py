"""The optimality gap: each strategy's ticks to 99% divided by the reference plan's and by the lower bound.

Pure functions over episodes' ticks to 99% (None where an episode never reached 99% within its horizon), their
mazes and horizons, and a plans.json (experiments.reference, checked by experiments.optimum.plans), used by
the strategy table, the ablation, the sweep reports and experiments.gap alike (the statistic is below).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from statistics import mean

from experiments.stats import (ALPHA, Estimate, cluster_bootstrap, estimate, holm, stratified_bootstrap,
                               t_interval, test_p)

# The reports (strategy table, ablation, sweep reports) treat ticks to 99% as censored at the horizon H and
# summarise them by the restricted mean time to the horizon (RMST, the mean of min(T, H)) with a cluster
# bootstrap over mazes (experiments/stats.py). Their gap is the same statistic divided by the maze's plan (or
# bound): per episode min(T, H) / plan_ticks, pooled over the episodes and bootstrapped over mazes. An episode
# that never reached 99% enters at H / plan_ticks, less than its true (unknown) ratio, so with censored
# episodes the ratio is a lower bound on the mean ratio, and the count is shown beside it.


@dataclass(frozen=True)
class RestrictedGap:
    """The restricted ratios of a group of episodes: over the plan and over the bound, with intervals
    (experiments.stats.Estimate); ``never``: episodes censored at the horizon among the ``episodes`` with a
    plan; ``no_plan``: episodes whose maze (or team) has no plan, left out."""

    episodes: int
    never: int
    no_plan: int
    over_plan: Estimate
    over_bound: Estimate


def plan_for(plans: Mapping[str, Mapping], maze: str, robots: int | None = None,
             team: str | None = None) -> Mapping | None:
    """The plan of ``maze`` when it is for this team: the same robot count (when the plan says) and the
    default starts (an episode with a team file, ``team``, has its own starts and no plan)."""
    p = plans.get(maze)
    if p is None or team:
        return None
    if robots is not None and p.get("robots") is not None and int(p["robots"]) != int(robots):
        return None
    return p


def restricted_gap(times: Sequence[float | None], mazes: Sequence[str], horizons: Sequence[float],
                   plans: Mapping[str, Mapping], robots: Sequence[int | None] | None = None,
                   teams: Sequence[str | None] | None = None, method: str = "cluster") -> RestrictedGap:
    """The censoring-aware gap of episodes: ``times[i]`` ticks to 99% (None: never within ``horizons[i]``)
    on maze ``mazes[i]``; intervals by ``method`` (experiments.stats.estimate: the cluster bootstrap over
    mazes by default)."""
    robots = robots if robots is not None else [None] * len(times)
    teams = teams if teams is not None else [None] * len(times)
    over_plan, over_bound, strata, never, no_plan = [], [], [], 0, 0
    for t, maze, h, r, team in zip(times, mazes, horizons, robots, teams, strict=True):
        p = plan_for(plans, maze, r, team)
        if p is None:
            no_plan += 1
            continue
        capped = float(h) if t is None else min(float(t), float(h))
        never += t is None
        over_plan.append(capped / max(1, int(p["ticks"])))
        over_bound.append(capped / max(1, int(p["lower_bound"])))
        strata.append(maze)
    return RestrictedGap(len(strata), never, no_plan, estimate(over_plan, strata, method),
                         estimate(over_bound, strata, method))


GAP_HEAD = ("| strategy | {level} | episodes | not 99% | t99 RMST / plan [95% CI] | t99 RMST / bound [95% CI] "
            "| mazes | / plan [family-wise CI] | / bound [family-wise CI] | Holm p (/ plan = 1) |")
GAP_NOTE = ("Optimality gap: per episode min(ticks to 99%, horizon) divided by the maze's offline plan "
            "(an achievable team, `python -m experiments.reference`) and by its proven lower bound, pooled over "
            "the episodes, 95% interval of a cluster bootstrap over mazes (experiments/stats.py). An episode "
            "that never reaches 99% enters at horizon / plan (below its true ratio) and is counted in `not "
            "99%`: with any such episode the ratio is a lower bound. Episodes on mazes without a plan (or with "
            "another team) are left out and counted in `mazes`. Family-wise: the same intervals corrected for "
            "every interval of the table at once (2 per row; Bonferroni, each at 1 - 0.05 / that count, so all "
            "of them cover together with probability >= 95%); Holm p: the Wilcoxon signed-rank p (per-maze "
            "mean ratios against 1) that the strategy's ratio over the plan is 1, Holm-adjusted across the rows.")


def family_level(intervals: int, alpha: float = ALPHA) -> float:
    """The level of each of ``intervals`` intervals that cover together with probability >= 1 - alpha
    (Bonferroni: the union bound over their misses; the intervals of Holm's first step)."""
    return 1 - alpha / max(1, intervals)


def estimate_at(values: Sequence[float], strata: Sequence, method: str, level: float) -> Estimate:
    """experiments.stats.estimate at another ``level`` than 95%."""
    if method == "t":
        return t_interval(values, level)
    if method == "bootstrap":
        return stratified_bootstrap(values, strata, level)
    if method == "cluster":
        return cluster_bootstrap(values, strata, level)
    return estimate(values, strata, method)  # its error for an unknown method


def gap_table(groups: Iterable[tuple[str, object, Sequence, Sequence[str], Sequence[float]]],
              plans: Mapping[str, Mapping], robots: int | None = None, method: str = "cluster",
              level: str = "loss") -> list[str]:
    """Markdown lines, one row per (label, level value, times, mazes, horizons) group (see
    :func:`restricted_gap`); ``level`` names the second column (loss, range, ...). Beside each row's 95%
    intervals, the family-wise ones (:func:`family_level` over the table's 2 x rows intervals) and the Holm
    p of "ratio over the plan = 1" (Wilcoxon over per-maze means under ``cluster``, experiments.stats.test_p)."""
    groups = list(groups)
    head = GAP_HEAD.format(level=level)
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    fw = family_level(2 * len(groups))
    rows, pvals = [], []
    for label, value, times, mazes, horizons in groups:
        g = restricted_gap(times, mazes, horizons, plans, [robots] * len(times), None, method)
        ratios, strata = _ratios(times, mazes, horizons, plans, robots)
        with_plan = len({m for m in mazes if plan_for(plans, m, robots) is not None})
        left = len(set(mazes)) - with_plan
        fw_plan = estimate_at([r for r, _ in ratios], strata, method, fw)
        fw_bound = estimate_at([b for _, b in ratios], strata, method, fw)
        pvals.append(test_p([r - 1.0 for r, _ in ratios], strata, method))
        rows.append(f"| {label} | {value:g} | {g.episodes} | {g.never} | {g.over_plan.fmt(2)} | "
                    f"{g.over_bound.fmt(2)} | {with_plan}" + (f" (+{left} without a plan)" if left else "")
                    + f" | {fw_plan.fmt(2)} | {fw_bound.fmt(2)} | ")
    for row, q in zip(rows, holm(pvals)):
        lines.append(row + ("-" if q != q else f"{q:.2g}" if q >= 0.001 else "< 0.001") + " |")
    return lines


def _ratios(times, mazes, horizons, plans, robots) -> tuple[list[tuple[float, float]], list[str]]:
    """Per episode with a plan (min(T, H) / plan, min(T, H) / bound), and its maze."""
    out, strata = [], []
    for t, maze, h in zip(times, mazes, horizons, strict=True):
        p = plan_for(plans, maze, robots)
        if p is None:
            continue
        capped = float(h) if t is None else min(float(t), float(h))
        out.append((capped / max(1, int(p["ticks"])), capped / max(1, int(p["lower_bound"]))))
        strata.append(maze)
    return out, strata


def per_maze_gaps(times: Sequence[float | None], mazes: Sequence[str], horizons: Sequence[float],
                  plans: Mapping[str, Mapping], robots: int | None = None) -> list[dict]:
    """One dict per maze with a plan: episodes, never, the restricted mean ticks, plan, bound and the two
    ratios (mean over the maze's episodes of min(T, H) / plan, and / bound)."""
    by: dict[str, list[float]] = {}
    nev: dict[str, int] = {}
    for t, maze, h in zip(times, mazes, horizons, strict=True):
        if plan_for(plans, maze, robots) is None:
            continue
        by.setdefault(maze, []).append(float(h) if t is None else min(float(t), float(h)))
        nev[maze] = nev.get(maze, 0) + (t is None)
    out = []
    for maze in sorted(by):
        p = plans[maze]
        rm = mean(by[maze])
        out.append({"maze": maze, "episodes": len(by[maze]), "never": nev[maze], "rmst_99": rm,
                    "plan_ticks": int(p["ticks"]), "lower_bound": int(p["lower_bound"]),
                    "over_plan": rm / max(1, int(p["ticks"])), "over_bound": rm / max(1, int(p["lower_bound"]))})
    return out


def per_maze_table(groups: Iterable[tuple[str, Sequence, Sequence[str], Sequence[float]]],
                   plans: Mapping[str, Mapping], robots: int | None = None) -> list[str]:
    """Markdown lines: one row per maze with a plan (its plan's ticks and bound), one column per (label,
    times, mazes, horizons) group, each cell that group's restricted ratio over the plan on the maze (mean
    of min(T, H) / plan ticks over its episodes), ``(k never)`` when k of them never reached 99%."""
    groups = list(groups)
    cells: dict[str, dict[str, str]] = {}
    for label, times, mazes, horizons in groups:
        for m in per_maze_gaps(times, mazes, horizons, plans, robots):
            cells.setdefault(m["maze"], {})[label] = f"{m['over_plan']:.2f}" + (
                f" ({m['never']} never)" if m["never"] else "")
    head = ["maze", "plan", "bound"] + [label for label, *_ in groups]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for maze in sorted(cells):
        p = plans[maze]
        lines.append("| " + " | ".join([maze, str(p["ticks"]), str(p["lower_bound"])]
                                       + [cells[maze].get(label, "-") for label, *_ in groups]) + " |")
    return lines
