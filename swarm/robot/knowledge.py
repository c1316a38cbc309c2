"""What one robot knows of the maze: walls it sensed, cells marked explored, where teammates were.

Only the robot's own sensing and received messages feed it; strategies plan on it, never on the true maze.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from swarm.grid import DIRS, EAST, NORTH, OPPOSITE_BIT, SOUTH, WEST

#: Neighbour orders strategies use; the reference DFS order is left, up, right, down.
ORDER_WNES = (WEST, NORTH, EAST, SOUTH)
ORDER_NESW = (NORTH, EAST, SOUTH, WEST)


class KnownMap:
    """A robot's map. ``walls[y, x]`` holds known walls; ``sensed[y, x]`` whether all four are known."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.walls = np.zeros((height, width), dtype=np.uint8)
        self.sensed = np.zeros((height, width), dtype=bool)
        self.visited = np.zeros((height, width), dtype=bool)  # explored by this robot or a teammate it heard
        self.own = np.zeros((height, width), dtype=bool)  # explored by this robot itself

    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    def sense(self, x: int, y: int, walls: int) -> None:
        """Record the four walls of (x, y); the neighbours' facing walls follow."""
        self.walls[y, x] = walls
        self.sensed[y, x] = True
        for move, (dx, dy, bit) in DIRS.items():
            nx, ny = x + dx, y + dy
            if walls & bit and self.inside(nx, ny):
                self.walls[ny, nx] |= OPPOSITE_BIT[bit]

    def mark(self, x: int, y: int, own: bool = False) -> None:
        if self.inside(x, y):
            self.visited[y, x] = True
            if own:
                self.own[y, x] = True

    def can_move(self, x: int, y: int, move: int) -> bool:
        """True unless a known wall (or the border) blocks ``move`` from (x, y)."""
        dx, dy, bit = DIRS[move]
        return self.inside(x + dx, y + dy) and not self.walls[y, x] & bit

    def open_moves(self, x: int, y: int, order=ORDER_NESW) -> list[tuple[int, int, int]]:
        """(move, nx, ny) for every move not blocked by a known wall, in ``order``."""
        out = []
        for move in order:
            if self.can_move(x, y, move):
                dx, dy, _ = DIRS[move]
                out.append((move, x + dx, y + dy))
        return out

    def bfs(self, x: int, y: int, order=ORDER_NESW) -> tuple[np.ndarray, np.ndarray]:
        """Geodesic distances from (x, y) over the known map, and the first move of a shortest path.

        Edges leave only sensed cells (an unsensed cell may be entered, never planned through), so every
        path is one the robot can actually try. Unreached cells have distance -1.
        """
        dist = np.full((self.height, self.width), -1, dtype=np.int64)
        first = np.zeros((self.height, self.width), dtype=np.int64)
        dist[y, x] = 0
        q = deque([(x, y)])
        while q:
            cx, cy = q.popleft()
            if not self.sensed[cy, cx]:
                continue
            d = dist[cy, cx] + 1
            for move, nx, ny in self.open_moves(cx, cy, order):
                if dist[ny, nx] < 0:
                    dist[ny, nx] = d
                    first[ny, nx] = move if (cx, cy) == (x, y) else first[cy, cx]
                    q.append((nx, ny))
        return dist, first
