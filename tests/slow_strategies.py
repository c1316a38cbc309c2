"""Plug-in strategies that are slow to start, loaded by spec (``tests/slow_strategies.py:Class``) by the robot
processes: what a robot of a large team on 2 cores looks like while tick 0 builds every agent."""

from __future__ import annotations

import time

from swarm.robot.strategies.dfs import DFS

START_S = 3.0  # longer than the idle timeout the tests give the robot


class SlowStart(DFS):
    """DFS whose agent takes ``START_S`` seconds to build (bounded, so a test that goes wrong still ends)."""

    id = "slow-start-v1"

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        time.sleep(START_S)
