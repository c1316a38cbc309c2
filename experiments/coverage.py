"""Coverage experiment (the paper's Results: time to 33/66/99% coverage, coverage and overlap at 100 and 400).

    python -m experiments.coverage                            # 17 paper mazes x 4 strategies, loss 0, 1500 px
    python -m experiments.coverage --seeds 5 --loss 0.05

Every maze x strategy x seed is one real run (world + netem + robot processes over Zenoh) at ``--loss``
(default 0: the paper states none for its main results; the reference CORE scenario's error is 0) and
``--range`` (default 1500 px). Writes ``--out``/table.parquet, table.csv, curves.parquet,
figures/time_per_coverage.png, coverage_results.png, overlap_results.png and report.md; running the same
command again resumes. See docs/experiments.md.
"""

from __future__ import annotations

import sys

from experiments.grids import DEFAULT_LOSS, DEFAULT_RANGE
from experiments.sweep import sweep_main
from swarm.flag_types import non_negative, probability


def grid(p):
    p.add_argument("--loss", type=probability, default=DEFAULT_LOSS,
                   help=f"per-receiver loss probability in [0, 1] (default {DEFAULT_LOSS:g}; the paper "
                        f"states none)")
    p.add_argument("--range", type=non_negative, default=DEFAULT_RANGE,
                   help=f"radio range in CORE canvas pixels (default {DEFAULT_RANGE:g})")
    return lambda a: ([a.loss], [a.range])


def main(argv: list[str] | None = None) -> int:
    return sweep_main("coverage", __doc__, argv, grid)


if __name__ == "__main__":
    sys.exit(main())
