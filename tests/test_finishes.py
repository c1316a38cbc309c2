"""Every built-in strategy finishes: 99% of the reachable cells within max(1000, 20 x cells) ticks, on 200
generated mazes, from random starts, with 2-8 robots and losses 0 to 0.5, in the simulator.

The plan (:func:`plan`) spreads the (strategy, loss, robots) combinations over the mazes instead of running
their full product: maze ``i`` (``i`` = 0..199; size W x H with W, H drawn from 8..16; perfect when ``i // 4`` is
even, else with loops, the loop probability drawn from 0.05..0.3; the generator's seed ``i``) is explored
by two strategies, ``STRATEGIES[2i mod 8]`` and ``STRATEGIES[2i + 1 mod 8]``, so each strategy meets 50 mazes,
half of them perfect. A strategy's ``n``-th episode runs at loss ``LOSSES[n mod 5]`` with
``2 + (n // 5 + s) mod 7`` robots (``s`` the strategy's index), so each strategy meets every loss 10 times and
every team size from 2 to 8 about 7 times, on mazes of every size. Starts are distinct random cells and the
run's seed is drawn from a generator seeded with the maze's index, so the plan is the same on every machine.
400 episodes; about a minute of CPU on a loaded 2-core machine.

Short names resolve to each strategy's newest id, which is what a new user runs: ``dfs`` is ``dfs-v3``, the
version that cannot deadlock (swarm/robot/strategies/dfs_v3.py); ``dfs-v2`` keeps its known deadlock and its
exact trajectories (tests/test_golden.py), and a test below shows the deadlock still there.

``python -m tests.test_finishes`` runs the plan and prints one line per failing episode (for diagnosis).
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from swarm.sim import simulate
from world.generate import generate_maze

#: Every built-in short name except idle (which stays put).
STRATEGIES = ("dfs", "frontier", "commrl", "memory-greedy", "nearest", "utility", "minpos", "auction")
LOSSES = (0.0, 0.05, 0.1, 0.3, 0.5)
MAZES = 200


def horizon(cells: int) -> int:
    return max(1000, 20 * cells)


def looped(i: int) -> bool:
    """Whether maze ``i`` has loops (strategies cycle every four mazes, so each meets both kinds)."""
    return (i // 4) % 2 == 1


def plan(mazes: int = MAZES) -> list[tuple[int, str, float, int]]:
    """(maze index, strategy, loss, robots) of every episode, as the module docstring says."""
    count = {s: 0 for s in STRATEGIES}
    out = []
    for i in range(mazes):
        for k in range(2):
            s = (2 * i + k) % len(STRATEGIES)
            name = STRATEGIES[s]
            n = count[name]
            count[name] += 1
            out.append((i, name, LOSSES[n % len(LOSSES)], 2 + (n // len(LOSSES) + s) % 7))
    return out


def episode(i: int, strategy: str, loss: float, robots: int):
    """The simulated episode of one plan entry: (summary, maze)."""
    rng = np.random.default_rng([2026, i])
    w, h = (int(v) for v in rng.integers(8, 17, size=2))
    p_loop = round(float(rng.uniform(0.05, 0.3)), 3)
    loops = p_loop if looped(i) else 0.0
    maze = generate_maze(w, h, seed=i, loops=loops)
    cells = rng.choice(w * h, size=robots, replace=False)
    starts = [(int(c) % w, int(c) // w) for c in cells]
    seed = int(rng.integers(1, 2**31))
    res = simulate(maze, strategy, robots=robots, loss=loss, seed=seed, max_ticks=horizon(w * h),
                   starts=starts)
    return res.summary, maze


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_every_strategy_reaches_99_percent_on_generated_mazes(strategy):
    failed = []
    runs = [e for e in plan() if e[1] == strategy]
    assert len(runs) == MAZES * 2 // len(STRATEGIES)
    for i, name, loss, robots in runs:
        summary, maze = episode(i, name, loss, robots)
        if summary["ticks_to_99"] is None:
            failed.append(f"{maze.name} loss={loss} robots={robots}: coverage {summary['coverage']:.3f} "
                          f"after {summary['ticks']} ticks")
    assert not failed, f"{strategy} did not finish:\n" + "\n".join(failed)


def test_the_plan_covers_every_loss_and_team_size_for_every_strategy_and_every_maze():
    p = plan()
    assert {i for i, *_ in p} == set(range(MAZES))
    for s in STRATEGIES:
        mine = [e for e in p if e[1] == s]
        assert {loss for _, _, loss, _ in mine} == set(LOSSES)
        assert {r for *_, r in mine} == set(range(2, 9))
        assert {looped(i) for i, *_ in mine} == {False, True}  # perfect mazes and mazes with loops


def main() -> int:
    bad = 0
    only = set(sys.argv[1].split(",")) if len(sys.argv) > 1 else set(STRATEGIES)
    for i, name, loss, robots in plan():
        if name not in only:
            continue
        summary, maze = episode(i, name, loss, robots)
        if summary["ticks_to_99"] is None:
            bad += 1
            print(f"{name} maze {i} {maze.name} loss={loss} robots={robots}: coverage "
                  f"{summary['coverage']:.3f} after {summary['ticks']} ticks", flush=True)
    print(f"{bad} episodes did not finish")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())


def test_dfs_v2_still_stops_short_where_dfs_v3_finishes():
    """The known deadlock of dfs-v2 stays (its trajectories are pinned); dfs-v3 finishes the same episode."""
    i, loss, robots = 80, 0.0, 6  # a perfect 13x9 maze: without loss dfs-v2 stays below 99% for its horizon
    old, maze = episode(i, "dfs-v2", loss, robots)
    new, _ = episode(i, "dfs-v3", loss, robots)
    assert old["ticks_to_99"] is None and old["ticks"] == horizon(maze.width * maze.height)
    assert new["ticks_to_99"] is not None
