"""The sweeps and the paper's grids: names, titles, default strategies, losses, ranges and team sizes.

Only names and numbers, so the command (``experiments.sweep``), the report and the benchmarks share them.
"""

from __future__ import annotations

# The paper's three strategies, then the extra baselines it does not compare with (marked in figures, report):
# frontier and the literature baselines (docs/strategies.md, "Literature baselines").
PAPER_STRATEGIES = ("dfs-v1", "memory-greedy-v1", "commrl-v1")
EXTRA_STRATEGIES = ("frontier-v1", "nearest-v1", "utility-v1", "minpos-v1", "auction-v1")
DEFAULT_STRATEGIES = ("dfs", "memory-greedy", "commrl", "frontier", "nearest", "utility", "minpos", "auction")

# The paper's grids (Experimental Evaluation): loss "from 1 to 10%" at 1500 px; range "from 1500 to 500".
DEFAULT_LOSSES = tuple(k / 100 for k in range(1, 11))
DEFAULT_RANGES = (500.0, 750.0, 1000.0, 1250.0, 1500.0)
# The paper states no loss for its main results or the range ablation. Its setup lists range, delay and
# bandwidth and otherwise "standard CORE wireless network configurations"; the reference scenario
# (shared/core/maze.xml) sets error 0.0, which is also CORE's default. So 0 unless --loss says otherwise.
DEFAULT_LOSS = 0.0
DEFAULT_RANGE = 1500.0

SWEEP_TITLES = {"loss": "Packet loss sweep", "range": "Communication range sweep", "coverage": "Coverage",
                "team": "Team size sweep"}
SWEEP_MODULES = {"loss": "experiments.loss_sweep", "range": "experiments.range_sweep",
                 "coverage": "experiments.coverage", "team": "experiments.team_sweep"}
DEFAULT_OUT = {"loss": "runs/loss_sweep", "range": "runs/range_sweep", "coverage": "runs/coverage",
               "team": "runs/team_sweep"}

# Per-sweep defaults where a sweep differs from the paper's setup (4 robots, 1000 ticks, its 17 mazes).
DEFAULT_ROBOTS = {"team": (2, 4, 8, 16)}
# Two robots on a 32x32 maze (1024 cells) need well over 1000 ticks to reach 99%.
DEFAULT_MAX_TICKS = {"team": 4000}
# Maze sets: "paper" (world.maze.PAPER_MAZES, 16x16), "32x32" (world.maze.MAZES_32X32, shipped).
DEFAULT_MAZE_SETS = {"team": ("paper", "32x32")}
# Sweeps that cycle a team file's capabilities over every team size (experiments.teams); the others use the
# file as it is.
CYCLED_TEAMS = frozenset({"team"})


def default_robots(sweep: str) -> tuple[int, ...]:
    return DEFAULT_ROBOTS.get(sweep, (4,))


def default_max_ticks(sweep: str) -> int:
    return DEFAULT_MAX_TICKS.get(sweep, 1000)


def maze_sets(sweep: str) -> tuple[str, ...]:
    return DEFAULT_MAZE_SETS.get(sweep, ("paper",))


def team_rule(sweep: str) -> str:
    return "cycle" if sweep in CYCLED_TEAMS else "file"
