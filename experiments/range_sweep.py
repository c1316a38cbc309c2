"""Communication range sweep (the paper's Fig. "Impact of the communication range parameter"): real episodes.

    python -m experiments.range_sweep                         # 17 paper mazes x 4 strategies x 500..1500 px
    python -m experiments.range_sweep --loss 0.05 --ranges 500,1000,1500

Every maze x strategy x range x seed is one real run (world + netem + robot processes over Zenoh) at loss
``--loss``. The paper gives no loss for this ablation; the default is 0, the error of the reference CORE
scenario (shared/core/maze.xml) and CORE's default. Writes ``--out``/table.parquet, table.csv,
figures/range_results.png and report.md; running the same command again resumes. See docs/experiments.md.
"""

from __future__ import annotations

import sys

from experiments.grids import DEFAULT_LOSS, DEFAULT_RANGES
from experiments.sweep import sweep_main
from swarm.flag_types import add_list, non_negative, probability


def grid(p):
    add_list(p, "--ranges", non_negative, default=list(DEFAULT_RANGES), metavar="PX",
             help="radio ranges in CORE canvas pixels, comma- or space-separated "
                  "(default 500,750,1000,1250,1500)")
    p.add_argument("--loss", type=probability, default=DEFAULT_LOSS,
                   help=f"per-receiver loss probability in [0, 1] (default {DEFAULT_LOSS:g}; the paper "
                        f"states none)")
    return lambda a: ([a.loss], a.ranges)


def main(argv: list[str] | None = None) -> int:
    return sweep_main("range", __doc__, argv, grid)


if __name__ == "__main__":
    sys.exit(main())
