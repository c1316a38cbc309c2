"""Tuned presets: built-ins with the constants ``python -m experiments.tune`` chose, frozen as new ids.

Every strategy with free numeric constants was tuned the same way (experiments/tune.py: one optimiser, the same
episode budget, the training mazes and seeds >= 1000 only); where the winner differed from the defaults and
scored better on its training episodes it is frozen here as ``NAME-tuned-v1``, the base class with other
defaults and nothing else. The base ids keep their defaults and their trajectories. The tuning records
(every trial, the mazes and seeds) are committed as ``experiments/tuning/BASE.json`` and ``BASE.md``, and
tests/test_tune.py checks that each preset's defaults are its record's winner. Whether a preset is better
than its base on mazes and seeds never used in tuning is in docs/strategies.md, "Equal tuning".
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from swarm.robot.strategies.auction import Auction
from swarm.robot.strategies.dfs_v3 import DFSv3
from swarm.robot.strategies.frontier import Frontier
from swarm.robot.strategies.memory_greedy import MemoryGreedy
from swarm.robot.strategies.minpos import MinPos
from swarm.robot.strategies.nearest import Nearest
from swarm.robot.strategy import Param, Strategy


def preset(base: type[Strategy], values: dict[str, Any]) -> dict[str, Param]:
    """``base.PARAMS`` with the defaults of ``values`` (each checked against its parameter's bounds)."""
    out = dict(base.PARAMS)
    for name, v in values.items():
        p = out[name]  # KeyError: not a parameter of base
        p.parse(name, v)
        out[name] = replace(p, default=v)
    return out


class DFSTuned(DFSv3):
    """dfs-v3 with the constants tuning chose (experiments/tuning/dfs-v3.md)."""

    id = "dfs-tuned-v1"
    BASE = "dfs-v3"
    PARAMS = preset(DFSv3, {"skip_after": 3, "escape_after": 9, "avoid_ticks": 8, "patience": 7})


class NearestTuned(Nearest):
    """nearest-v1 with the constants tuning chose (experiments/tuning/nearest-v1.md)."""

    id = "nearest-tuned-v1"
    BASE = "nearest-v1"
    PARAMS = preset(Nearest, {"avoid_ticks": 2, "escape_after": 2, "patience": 22})


class FrontierTuned(Frontier):
    """frontier-v1 with the constants tuning chose (experiments/tuning/frontier-v1.md)."""

    id = "frontier-tuned-v1"
    BASE = "frontier-v1"
    PARAMS = preset(Frontier, {"discount_radius": 4.5543, "beta": 0.1937, "conflict_radius": 6,
                               "escape_after": 1, "near": 2, "avoid_ticks": 2, "patience": 7})


class AuctionTuned(Auction):
    """auction-v1 with the constants tuning chose (experiments/tuning/auction-v1.md)."""

    id = "auction-tuned-v1"
    BASE = "auction-v1"
    PARAMS = preset(Auction, {"near": 3, "escape_after": 2, "patience": 3, "claim_radius": 3, "bid_ticks": 4})


class MinPosTuned(MinPos):
    """minpos-v1 with the constants tuning chose (experiments/tuning/minpos-v1.md)."""

    id = "minpos-tuned-v1"
    BASE = "minpos-v1"
    PARAMS = preset(MinPos, {"near": 4, "avoid_ticks": 6, "escape_after": 5, "recent_ticks": 3})


class MemoryGreedyTuned(MemoryGreedy):
    """memory-greedy-v2 with the constants tuning chose (experiments/tuning/memory-greedy-v2.md)."""

    id = "memory-greedy-tuned-v1"
    BASE = "memory-greedy-v2"
    PARAMS = preset(MemoryGreedy, {"alpha": 0.5196, "gamma": 0.8036, "new": 3.4129, "revisit": -0.1368,
                                   "refused": -1.4369, "replay": 66, "block_ticks": 10, "escape_after": 4,
                                   "repel": 0.3735, "mate_land": 0.0635})
