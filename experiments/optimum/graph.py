"""The cell graph of a maze, as the optimum's bounds and planner use it.

Cells are (x, y), x east and y south from the north-west corner; two cells are adjacent when no wall lies
between them (the moves of world.core.arbitrate). Only the cells reachable from the starts matter: the world
counts coverage over them (world.maze.reachable), and the same threshold rule is used here:
:func:`cells_needed` is the least number of covered cells for which world.core.World.complete holds.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from swarm.grid import DIRS, EAST, NORTH, SOUTH, WEST
from world.maze import Maze, reachable

Cell = tuple[int, int]


def cells_needed(reach_count: int) -> int:
    """The least covered count c with ``c * 100 >= 99 * reach_count`` (world.core.World.complete)."""
    return -(-99 * reach_count // 100)


@dataclass
class CellGraph:
    """The reachable cells of a maze from a set of starts, with adjacency and BFS distances.

    Attributes:
        cells: Every reachable cell, in row-major order (y, then x); ``index[cell]`` its position there.
        adj: ``adj[i]``: the indices of the cells adjacent to cell i.
        starts: Each robot's start cell index (robot order).
    """

    cells: list[Cell]
    index: dict[Cell, int]
    adj: list[list[int]]
    starts: list[int]
    _dist: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, maze: Maze, starts: Sequence[Cell]) -> CellGraph:
        reach = reachable(maze, [tuple(s) for s in starts])
        H, W = maze.walls.shape
        cells = [(x, y) for y in range(H) for x in range(W) if reach[y, x]]
        index = {c: i for i, c in enumerate(cells)}
        adj: list[list[int]] = []
        for x, y in cells:
            out = []
            for move in (NORTH, EAST, SOUTH, WEST):
                dx, dy, bit = DIRS[move]
                if not maze.walls[y, x] & bit and (x + dx, y + dy) in index:
                    out.append(index[(x + dx, y + dy)])
            adj.append(out)
        return cls(cells, index, adj, [index[tuple(s)] for s in starts])

    @property
    def n(self) -> int:
        return len(self.cells)

    @property
    def needed(self) -> int:
        """Cells the team must cover (the 99% rule over the reachable cells)."""
        return cells_needed(self.n)

    def dist(self, src: int) -> np.ndarray:
        """BFS distances (moves) from cell ``src`` to every cell; -1 where unreachable from it."""
        d = self._dist.get(src)
        if d is None:
            d = np.full(self.n, -1, dtype=np.int64)
            d[src] = 0
            queue = deque([src])
            while queue:
                i = queue.popleft()
                for j in self.adj[i]:
                    if d[j] < 0:
                        d[j] = d[i] + 1
                        queue.append(j)
            self._dist[src] = d
        return d

    def path(self, a: int, b: int) -> list[int]:
        """A shortest path of cell indices from a to b (both included), by the BFS distances to b."""
        db = self.dist(b)
        if db[a] < 0:
            raise ValueError(f"{self.cells[b]} is not reachable from {self.cells[a]}")
        out = [a]
        while out[-1] != b:
            i = out[-1]
            out.append(min(j for j in self.adj[i] if db[j] == db[i] - 1))
        return out

    def nearest_start_dist(self) -> np.ndarray:
        """Each cell's distance to the nearest start that reaches it."""
        ds = np.stack([self.dist(s) for s in self.starts]).astype(float)
        ds[ds < 0] = np.inf
        return ds.min(axis=0)
