"""An episode's set-up at large sizes: the reachable cells (world.maze.reachable, read on plain lists now)
are the cells Maze.neighbours reaches, on generated mazes and on arbitrary wall masks (one-sided walls, open
grid edges)."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from world.generate import generate_maze
from world.maze import Maze, reachable


def _by_neighbours(maze: Maze, starts) -> np.ndarray:
    seen = np.zeros((maze.height, maze.width), dtype=bool)
    queue = deque()
    for x, y in starts:
        if not seen[y, x]:
            seen[y, x] = True
            queue.append((x, y))
    while queue:
        for nx, ny in maze.neighbours(*queue.popleft()):
            if not seen[ny, nx]:
                seen[ny, nx] = True
                queue.append((nx, ny))
    return seen


@pytest.mark.parametrize("seed", range(12))
def test_the_reachable_cells_are_those_the_neighbours_reach(seed):
    rng = np.random.default_rng(seed)
    if seed % 2:
        maze = generate_maze(int(rng.integers(4, 40)), seed=seed, loops=float(rng.random() * 0.3))
    else:  # any bits at all: walls on one side only, open edges, closed-off pockets
        H, W = (int(v) for v in rng.integers(1, 30, 2))
        maze = Maze("random", rng.integers(0, 16, (H, W)).astype(np.uint8), "test", "0" * 64)
    starts = [(int(rng.integers(maze.width)), int(rng.integers(maze.height)))
              for _ in range(int(rng.integers(1, 5)))]
    got = reachable(maze, starts)
    assert got.dtype == bool and got.shape == (maze.height, maze.width)
    assert np.array_equal(got, _by_neighbours(maze, starts))


def test_a_start_outside_the_grid_is_refused():
    with pytest.raises(ValueError, match="outside"):
        reachable(generate_maze(8, seed=1), [(0, 0), (8, 0)])
