"""The three sweeps and the paper's grids: names, titles, default strategies, losses and ranges.

Only names and numbers, so the command (``experiments.sweep``), the report and the benchmarks share them.
"""

from __future__ import annotations

# The paper's three strategies, then the extra baseline it does not compare with (marked in figures, report).
PAPER_STRATEGIES = ("dfs-v1", "memory-greedy-v1", "commrl-v1")
EXTRA_STRATEGIES = ("frontier-v1",)
DEFAULT_STRATEGIES = ("dfs", "memory-greedy", "commrl", "frontier")

# The paper's grids (Experimental Evaluation): loss "from 1 to 10%" at 1500 px; range "from 1500 to 500".
DEFAULT_LOSSES = tuple(k / 100 for k in range(1, 11))
DEFAULT_RANGES = (500.0, 750.0, 1000.0, 1250.0, 1500.0)
# The paper states no loss for its main results or the range ablation. Its setup lists range, delay and
# bandwidth and otherwise "standard CORE wireless network configurations"; the reference scenario
# (shared/core/maze.xml) sets error 0.0, which is also CORE's default. So 0 unless --loss says otherwise.
DEFAULT_LOSS = 0.0
DEFAULT_RANGE = 1500.0

SWEEP_TITLES = {"loss": "Packet loss sweep", "range": "Communication range sweep", "coverage": "Coverage"}
SWEEP_MODULES = {"loss": "experiments.loss_sweep", "range": "experiments.range_sweep",
                 "coverage": "experiments.coverage"}
DEFAULT_OUT = {"loss": "runs/loss_sweep", "range": "runs/range_sweep", "coverage": "runs/coverage"}
