"""Team size sweep: ticks to 99% coverage against team size per strategy, 16x16 and 32x32 mazes.

    python -m experiments.team_sweep                                    # robots 2,4,8,16; 17 + 4 mazes
    python -m experiments.team_sweep --robots 2,4,8 --mazes 2013japan,japan2019hef --seeds 1-3 --jobs 2
    python -m experiments.team_sweep --team examples/teams/mixed.toml    # mixed teams of every size
    python -m experiments.team_sweep --engine sim --out runs/team_sim   # in-process, the same results

Every maze x strategy x team size x seed is one episode (default: the 17 paper 16x16 mazes and the four
shipped 32x32 mazes, dfs, memory-greedy, commrl and frontier, 2, 4, 8 and 16 robots, at most 4000 ticks), at
loss ``--loss`` (default 0) and range ``--range`` (default 1500 px); every other flag is the other sweeps'
(docs/experiments.md). ``--team FILE`` makes every team heterogeneous: robot i of a team of n gets the
capabilities of the file's robot ``i mod m`` (speed, sensing, depth, range; ``known`` as the file says) and
its default start for n robots, since the file's starts are for its own size (experiments.teams); without it
every team is the default uniform team.

Writes ``--out``/table.parquet, table.csv, curves.parquet, figures/ticks_to_99_vs_robots.png and report.md
(ticks to 99% per maze size, strategy and team size: the mean over mazes and seeds with its 95% confidence
interval; an episode that never reaches 99% counts as ``--max-ticks`` and the report says how many); running
the same command again resumes.
"""

from __future__ import annotations

import sys

from experiments.grids import DEFAULT_LOSS, DEFAULT_RANGE
from experiments.sweep import sweep_main
from swarm.flag_types import non_negative, probability


def grid(p):
    p.add_argument("--loss", type=probability, default=DEFAULT_LOSS,
                   help=f"per-receiver loss probability in [0, 1] (default {DEFAULT_LOSS:g})")
    p.add_argument("--range", type=non_negative, default=DEFAULT_RANGE,
                   help=f"radio range in CORE canvas pixels (default {DEFAULT_RANGE:g})")
    return lambda a: ([a.loss], [a.range])


def main(argv: list[str] | None = None) -> int:
    return sweep_main("team", __doc__, argv, grid)


if __name__ == "__main__":
    sys.exit(main())
