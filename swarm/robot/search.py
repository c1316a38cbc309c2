"""Grid searches on a robot's own map, shared by the strategies (pure Python over flat lists: one BFS over a
32x32 map costs a fraction of a millisecond, less than numpy's per-call overhead would)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from swarm.grid import EAST, NORTH, SOUTH, STAY, WEST
from swarm.grid import E as _E
from swarm.grid import N as _N
from swarm.grid import S as _S
from swarm.grid import W as _W
from swarm.robot.knowledge import KnownMap

if TYPE_CHECKING:
    from swarm.robot.strategy import Strategy


def flat_map(m: KnownMap) -> tuple[list[int], list[bool]]:
    """The map's walls and sensed flags as flat Python lists (index ``y * W + x``), for fast searches."""
    return m.walls.ravel().tolist(), m.sensed.ravel().tolist()


def bfs_flat(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int, src: int,
             blocked: Iterable[int] = ()) -> tuple[list[int], list[int]]:
    """Geodesic distances from flat cell ``src`` and the first move of a shortest path (as KnownMap.bfs).

    Edges leave only sensed cells and never cross a known wall or the border; ``blocked`` cells are never
    entered. Unreached cells have distance -1. Neighbours are expanded in the order N, E, S, W.
    """
    n = width * height
    dist = [-1] * n
    first = [0] * n
    for b in blocked:
        dist[b] = -2  # never entered
    dist[src] = 0
    queue = [src]
    last_row = n - width
    for c in queue:  # the list grows while we walk it: a FIFO without deque overhead
        if not sensed[c]:
            continue
        w = walls[c]
        d = dist[c] + 1
        f = first[c]
        x = c % width
        root = c == src
        if not w & _N and c >= width:
            nb = c - width
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = NORTH if root else f
                queue.append(nb)
        if not w & _E and x < width - 1:
            nb = c + 1
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = EAST if root else f
                queue.append(nb)
        if not w & _S and c < last_row:
            nb = c + width
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = SOUTH if root else f
                queue.append(nb)
        if not w & _W and x > 0:
            nb = c - 1
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = WEST if root else f
                queue.append(nb)
    for b in blocked:
        if dist[b] == -2:
            dist[b] = -1
    return dist, first


def bfs_to_sources(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int,
                   sources: Iterable[int]) -> list[int]:
    """Geodesic distance from every cell to the nearest of ``sources`` (multi-source BFS on reversed edges).

    The edge p -> c exists when p is sensed and no known wall of p faces c, the same edges :func:`bfs_flat`
    walks forwards, so ``dist[p]`` is the length of a path p can actually try. Unreached cells hold -1.
    """
    n = width * height
    dist = [-1] * n
    queue = []
    for s in sources:
        if dist[s] < 0:
            dist[s] = 0
            queue.append(s)
    last_row = n - width
    for c in queue:
        d = dist[c] + 1
        x = c % width
        if c >= width:  # p north of c moves SOUTH into c
            p = c - width
            if dist[p] < 0 and sensed[p] and not walls[p] & _S:
                dist[p] = d
                queue.append(p)
        if x < width - 1:  # p east of c moves WEST
            p = c + 1
            if dist[p] < 0 and sensed[p] and not walls[p] & _W:
                dist[p] = d
                queue.append(p)
        if c < last_row:  # p south of c moves NORTH
            p = c + width
            if dist[p] < 0 and sensed[p] and not walls[p] & _N:
                dist[p] = d
                queue.append(p)
        if x > 0:  # p west of c moves EAST
            p = c - 1
            if dist[p] < 0 and sensed[p] and not walls[p] & _E:
                dist[p] = d
                queue.append(p)
    return dist


def random_open_move(strategy: Strategy, x: int, y: int, avoid: tuple[int, int] | None = None) -> int:
    """A random move not blocked by a known wall, preferring one that does not lead to ``avoid``."""
    options = strategy.map.open_moves(x, y)
    if not options:
        return STAY
    preferred = [o for o in options if (o[1], o[2]) != avoid] or options
    return preferred[int(strategy.rng.integers(len(preferred)))][0]




class TransitionModel:
    """The deterministic transition model a robot knows from its map, as flat arrays for vectorised sweeps.

    A pair (cell, action) is *legal* when the cell is sensed and neither a known wall nor the border blocks
    the action. Actions are indexed N, E, S, W (0..3); pairs are flat indices ``action * n + cell`` (action
    major, so a sweep's max over actions reads contiguous rows of an ``(4, n)`` table). True walls never
    change, so a cell's row is fixed once sensed; it is recomputed only if the map's walls of a known cell
    change (a teammate's message that contradicts what is known).
    """

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        n = self.n = width * height
        idx = np.arange(n)
        ys, xs = np.divmod(idx, width)
        #: Which of N, E, S, W stay on the grid, per cell.
        self.inside = np.stack([ys > 0, xs < width - 1, ys < height - 1, xs > 0], axis=1)
        #: The cell each action leads to (the cell itself off the grid).
        self.nxt_all = np.where(self.inside, idx[:, None] + np.array([-width, 1, width, -1]), idx[:, None])
        self.legal = np.zeros((n, 4), dtype=bool)
        self.known = np.zeros(n, dtype=bool)  # cells whose legal actions are in `legal`
        self._walls_seen = np.zeros(n, dtype=np.uint8)
        self.li = np.zeros(0, dtype=np.int64)  # flat index (action * n + cell) of every legal pair
        self.src_l = np.zeros(0, dtype=np.int64)  # the cell each legal pair leaves
        self.nxt_l = np.zeros(0, dtype=np.int64)  # the cell each legal pair leads to

    def refresh(self, m: KnownMap) -> tuple[np.ndarray, np.ndarray]:
        """Take in newly sensed (or changed) cells; returns their flat indices and their legal rows."""
        sensed = m.sensed.ravel()
        all_walls = m.walls.ravel()
        new = np.flatnonzero((sensed & ~self.known) | (self.known & (all_walls != self._walls_seen)))
        if not new.size:
            return new, np.zeros((0, 4), dtype=bool)
        walls = all_walls[new]
        self._walls_seen[new] = walls
        rows = np.stack([(walls & b) == 0 for b in (_N, _E, _S, _W)], axis=1) & self.inside[new]
        self.legal[new] = rows
        self.known[new] = True
        li = np.flatnonzero(self.legal.T.ravel())
        self.li = li
        self.src_l = li % self.n
        self.nxt_l = self.nxt_all.T.ravel()[li]
        return new, rows

    def pair(self, cell: int, action: int) -> int:
        """Position of the legal pair (cell, action) in ``li`` (it must be legal)."""
        return int(np.searchsorted(self.li, action * self.n + cell))
