"""The optimality gap: each strategy's ticks to 99% divided by the reference plan's and by the lower bound.

Pure functions over episode records (``{"strategy", "loss", "maze", "seed", "ticks_to_99"}``, None where the
episode never reached 99%) and a plans.json (experiments.reference). Per maze, a strategy's ratio is the mean
of its episodes' ticks to 99% over the plan's ticks (and over the bound), among the episodes that reached 99%;
an episode that did not is counted as not reaching it, never averaged at the horizon. The average over mazes
is the mean of the maze ratios, with a 95% percentile interval from a maze-level bootstrap (mazes resampled
with replacement: the interval speaks of mazes like these, not of these mazes' seeds). Mazes where no episode
reached 99% carry no ratio and are counted.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from statistics import mean

import numpy as np


@dataclass(frozen=True)
class MazeGap:
    strategy: str
    loss: float
    maze: str
    episodes: int
    not_99: int
    mean_ticks: float | None  # over the episodes that reached 99%
    plan_ticks: int
    lower_bound: int

    @property
    def over_plan(self) -> float | None:
        return None if self.mean_ticks is None else self.mean_ticks / self.plan_ticks

    @property
    def over_bound(self) -> float | None:
        return None if self.mean_ticks is None else self.mean_ticks / max(1, self.lower_bound)


@dataclass(frozen=True)
class Gap:
    """A strategy's gap at one loss, averaged over mazes: the mean ratio and its bootstrap interval."""

    strategy: str
    loss: float
    mazes: int
    mazes_without_ratio: int
    episodes: int
    not_99: int
    over_plan: float | None
    over_plan_ci: tuple[float, float] | None
    over_bound: float | None
    over_bound_ci: tuple[float, float] | None


def maze_gaps(episodes: Iterable[Mapping], plans: Mapping[str, Mapping]) -> list[MazeGap]:
    """One MazeGap per (strategy, loss, maze) of the episodes whose maze has a plan."""
    groups: dict[tuple[str, float, str], list] = {}
    for e in episodes:
        if e["maze"] in plans:
            groups.setdefault((e["strategy"], float(e["loss"]), e["maze"]), []).append(e["ticks_to_99"])
    out = []
    for (s, loss, maze), ticks in sorted(groups.items()):
        reached = [t for t in ticks if t is not None]
        out.append(MazeGap(s, loss, maze, len(ticks), len(ticks) - len(reached),
                           mean(reached) if reached else None, int(plans[maze]["ticks"]),
                           int(plans[maze]["lower_bound"])))
    return out


def bootstrap_ci(values: list[float], reps: int = 2000, seed: int = 0) -> tuple[float, float] | None:
    """95% percentile interval of the mean of ``values`` resampled with replacement (None for < 2 values)."""
    if len(values) < 2:
        return None
    v = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(reps, len(v)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def summarise(gaps: Iterable[MazeGap], reps: int = 2000, seed: int = 0) -> list[Gap]:
    """The average over mazes per (strategy, loss), with maze-bootstrap intervals."""
    groups: dict[tuple[str, float], list[MazeGap]] = {}
    for g in gaps:
        groups.setdefault((g.strategy, g.loss), []).append(g)
    out = []
    for (s, loss), gs in groups.items():
        plan = [g.over_plan for g in gs if g.over_plan is not None]
        bound = [g.over_bound for g in gs if g.over_bound is not None]
        out.append(Gap(s, loss, len(gs), len(gs) - len(plan), sum(g.episodes for g in gs),
                       sum(g.not_99 for g in gs), mean(plan) if plan else None, bootstrap_ci(plan, reps, seed),
                       mean(bound) if bound else None, bootstrap_ci(bound, reps, seed)))
    return out


def _ratio(v: float | None, ci: tuple[float, float] | None) -> str:
    if v is None:
        return "-"
    return f"{v:.2f}" + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")


def markdown(summary: Iterable[Gap]) -> str:
    """The gap table, one row per strategy and loss."""
    lines = ["| strategy | loss | ticks / plan [95% CI] | ticks / bound [95% CI] | mazes | not 99% (episodes) |",
             "|---|---|---|---|---|---|"]
    for g in summary:
        mazes = f"{g.mazes}" + (f" ({g.mazes_without_ratio} without a ratio)" if g.mazes_without_ratio else "")
        lines.append(f"| {g.strategy} | {g.loss:g} | {_ratio(g.over_plan, g.over_plan_ci)} | "
                     f"{_ratio(g.over_bound, g.over_bound_ci)} | {mazes} | {g.not_99} of {g.episodes} |")
    return "\n".join(lines)
