"""The bridge bound (experiments.optimum.bounds.bridge_bound): never above the brute-force optimum on small
generated mazes, tighter than the other combinatorial bounds where a robot must walk back out of a side with a
cycle in it, and its end-cell saving (max_chain_union) equal to an exhaustive search."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from experiments.optimum import bounds
from experiments.optimum.graph import CellGraph
from swarm.grid import start_cells
from tests.test_reference import brute_force
from world.generate import generate_maze
from world.maze import Maze

N, E, S, W = 1, 2, 4, 8


def open_maze(width: int, height: int, edges: list[tuple[tuple[int, int], tuple[int, int]]]) -> Maze:
    """A maze with every wall up except between the cells of ``edges``."""
    walls = np.full((height, width), N | E | S | W, dtype=np.uint8)
    for (x, y), (u, v) in edges:
        if (u, v) == (x + 1, y):
            walls[y, x] &= 15 ^ E
            walls[v, u] &= 15 ^ W
        elif (u, v) == (x, y + 1):
            walls[y, x] &= 15 ^ S
            walls[v, u] &= 15 ^ N
        else:
            raise ValueError((x, y), (u, v))
    return Maze("hand", walls, "<hand>", "0" * 64)


def two_loops() -> Maze:
    """A corridor (1,0)..(5,0) with a 2x2 loop at each end; the robot starts in the middle, (3,0)."""
    loop = lambda x: [((x, 0), (x + 1, 0)), ((x, 1), (x + 1, 1)), ((x, 0), (x, 1)), ((x + 1, 0), (x + 1, 1))]
    corridor = [((x, 0), (x + 1, 0)) for x in range(1, 5)]
    return open_maze(7, 2, loop(0) + loop(5) + corridor)


def test_the_bridge_bound_charges_the_walk_back_out_of_a_loop():
    """One loop is covered first and the robot must come back through the corridor: the simple and dead-end
    bounds say 10 ticks (10 cells to enter, no dead end), the bridge bound 12, the optimum is 13."""
    g = CellGraph.of(two_loops(), [(3, 0)])
    lb = bounds.lower_bound(g)
    assert (lb["workload"], lb["branch"]) == (10, 10) and lb["distance"] == 4
    assert lb["bridge"] == 12
    assert brute_force(g) == 13


CASES = [(w, h, seed, loops, robots) for w, h in ((3, 3), (4, 3)) for seed in range(8)
         for loops in (0.0, 0.3, 0.6) for robots in (1, 2)] + \
        [(4, 4, seed, loops, 1) for seed in range(6) for loops in (0.0, 0.3)]


@pytest.mark.parametrize("w,h,seed,loops,robots", CASES)
def test_the_bridge_bound_is_at_most_the_brute_force_optimum(w, h, seed, loops, robots):
    g = CellGraph.of(generate_maze(w, h, seed=seed, loops=loops), start_cells(w, h, robots))
    assert bounds.bridge_bound(g) <= brute_force(g)


def chain_union_by_search(g: CellGraph, ends: int) -> int:
    sides = [side for _, _, side in bounds.start_free_bridges(g)]
    best = 0
    for cells in itertools.combinations_with_replacement(range(g.n), ends):
        best = max(best, sum(1 for side in sides if any(c in side for c in cells)))
    return best


@pytest.mark.parametrize("seed,loops,robots", [(s, l, r) for s in range(6) for l in (0.0, 0.3) for r in (1, 2, 3)])
def test_the_end_cells_saving_is_the_exhaustive_maximum(seed, loops, robots):
    g = CellGraph.of(generate_maze(4, 4, seed=seed, loops=loops), start_cells(4, 4, 1))
    sides = [side for _, _, side in bounds.start_free_bridges(g)]
    assert bounds.max_chain_union(sides, robots) == chain_union_by_search(g, robots)
