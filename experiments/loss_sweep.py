"""Packet loss sweep (the paper's Fig. "Impact of the packet loss parameter"): real multi-process episodes.

    python -m experiments.loss_sweep                          # 17 paper mazes x 4 strategies x loss 1..10%
    python -m experiments.loss_sweep --strategies dfs,memory-greedy,commrl --jobs 2
    python -m experiments.loss_sweep --mazes 2013japan --losses 0,0.1 --max-ticks 200 --out runs/tiny

Every maze x strategy x loss x seed is one real run (world + netem + robot processes over Zenoh) at range
``--range`` (default 1500 px, the paper's). Writes ``--out``/table.parquet, table.csv,
figures/loss_results.png and report.md; running the same command again resumes. See docs/experiments.md.
"""

from __future__ import annotations

import sys

from experiments.grids import DEFAULT_LOSSES, DEFAULT_RANGE
from experiments.sweep import sweep_main
from swarm.flag_types import add_list, non_negative, probability


def grid(p):
    add_list(p, "--losses", probability, default=list(DEFAULT_LOSSES), metavar="LOSS",
             help="per-receiver loss probabilities in [0, 1], comma- or space-separated "
                  "(default 0.01,0.02,...,0.1)")
    p.add_argument("--range", type=non_negative, default=DEFAULT_RANGE,
                   help=f"radio range in CORE canvas pixels (default {DEFAULT_RANGE:g})")
    return lambda a: (a.losses, [a.range])


def main(argv: list[str] | None = None) -> int:
    return sweep_main("loss", __doc__, argv, grid)


if __name__ == "__main__":
    sys.exit(main())
