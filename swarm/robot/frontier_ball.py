"""A robot's breadth-first search that grows one distance layer at a time and lists the frontier it reaches
(pure), for planners whose answer is fixed by the first few layers.

A frontier walker (nearest, auction, frontier-v1, ...) picks among the unexplored cells its search reaches,
by a rule in which the distance comes first or bounds the score: the nearest one, the nearest open one, the
best utility minus cost. Such a rule is decided once the layers up to some distance are complete, usually a
few cells away, while a full search costs the whole known map (4,096 cells on 64x64 mazes, every tick).

:class:`FrontierBall` runs the FIFO of :func:`swarm.robot.search.bfs_flat_reference` (neighbours in the order
N, E, S, W; edges leave only sensed cells; blocked cells never entered), so every cell it reaches has the
distance and first move of the full search, however early it stops: a cell's values are fixed when the FIFO
first reaches it, and the FIFO reaches cells in the order of their distance.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from swarm.grid import E as _E
from swarm.grid import EAST, NORTH, SOUTH, WEST
from swarm.grid import N as _N
from swarm.grid import S as _S
from swarm.grid import W as _W


class FrontierBall:
    """The FIFO search from flat cell ``src``, expanded only as far as it is asked to go.

    ``dist`` and ``first`` are the reference's lists for every cell reached so far (-1: not reached yet, -2: a
    blocked cell, until :meth:`complete`); ``frontier`` lists the unvisited cells reached at a distance above
    0, in the order reached, so by distance.
    """

    def __init__(self, walls: Sequence[int], sensed: Sequence[bool], visited: Sequence[bool], width: int,
                 height: int, src: int, blocked: Iterable[int] = ()) -> None:
        self.walls, self.sensed, self.visited, self.width, self.src = walls, sensed, visited, width, src
        n = width * height
        self.dist = [-1] * n
        self.first = [0] * n
        self.blocked = list(blocked)
        for b in self.blocked:
            self.dist[b] = -2  # never entered
        self.dist[src] = 0
        self.frontier: list[int] = []
        self._queue = [src]
        self._next = 0  # position in the queue of the next cell to expand
        self.done = False

    def reach(self, cell: int) -> int:
        """The distance of ``cell`` (-1: not reached), searching only until it is reached."""
        if self.dist[cell] == -1 and not self.done:
            self._expand(cell, -1)
        d = self.dist[cell]
        return d if d >= 0 else -1

    def grow(self, depth: int) -> None:
        """Search until every cell at a distance of at most ``depth`` is reached."""
        if not self.done:
            self._expand(-1, depth)

    def layers(self) -> Iterator[tuple[int, list[int]]]:
        """``(d, the frontier cells at distance d, in the order reached)`` for d = 1, 2, ... while any cell
        is left to reach (layers without frontier cells give empty lists); each layer is complete when it is
        given."""
        frontier, dist = self.frontier, self.dist
        pos, d = 0, 0
        while True:
            d += 1
            self.grow(d)
            end = pos
            while end < len(frontier) and dist[frontier[end]] == d:
                end += 1
            yield d, frontier[pos:end]
            pos = end
            if self.done and pos >= len(frontier):
                return

    def complete(self) -> tuple[list[int], list[int]]:
        """Every distance and first move, as :func:`swarm.robot.search.bfs_flat_reference` returns them."""
        if not self.done:
            self._expand(-1, -1)
        for b in self.blocked:
            if self.dist[b] == -2:
                self.dist[b] = -1
        self.blocked = []
        return self.dist, self.first

    def _expand(self, stop: int, depth: int) -> None:
        """Expand queued cells until ``stop`` is reached, or (``depth`` >= 0) the next cell to expand lies at
        ``depth`` or beyond, or the queue is exhausted."""
        walls, sensed, visited, width, src = self.walls, self.sensed, self.visited, self.width, self.src
        dist, first, queue, frontier = self.dist, self.first, self._queue, self.frontier
        last_row = len(dist) - width
        i = self._next
        while i < len(queue):
            c = queue[i]
            d = dist[c] + 1
            if 0 <= depth < d:
                break
            i += 1
            if not sensed[c]:
                continue
            w = walls[c]
            f = first[c]
            x = c % width
            root = c == src
            if not w & _N and c >= width:
                nb = c - width
                if dist[nb] == -1:
                    dist[nb] = d
                    first[nb] = NORTH if root else f
                    queue.append(nb)
                    if not visited[nb]:
                        frontier.append(nb)
            if not w & _E and x < width - 1:
                nb = c + 1
                if dist[nb] == -1:
                    dist[nb] = d
                    first[nb] = EAST if root else f
                    queue.append(nb)
                    if not visited[nb]:
                        frontier.append(nb)
            if not w & _S and c < last_row:
                nb = c + width
                if dist[nb] == -1:
                    dist[nb] = d
                    first[nb] = SOUTH if root else f
                    queue.append(nb)
                    if not visited[nb]:
                        frontier.append(nb)
            if not w & _W and x > 0:
                nb = c - 1
                if dist[nb] == -1:
                    dist[nb] = d
                    first[nb] = WEST if root else f
                    queue.append(nb)
                    if not visited[nb]:
                        frontier.append(nb)
            if stop >= 0 and dist[stop] != -1:
                break
        self._next = i
        self.done = i >= len(queue)


class CompiledBall:
    """:class:`FrontierBall` in C (swarm.robot.kernels_ball_c), on the known map's own arrays: the same FIFO,
    so the same lists at every stop (the tests compare both at every layer and after stops within one).

    ``dist`` and ``first`` are int64 arrays (views of one block: they stay valid after the search is gone);
    ``frontier`` is the list of the frontier cells reached so far. Build it with :func:`ball`.
    """

    def __init__(self, lib, m, src: int, blocked: Iterable[int] = ()) -> None:
        from swarm.robot.kernels import _addr  # the map's arrays keep their address: taken once

        width, height = m.width, m.height
        n = width * height
        block = np.empty(4 * n, dtype=np.int64)
        base = block.__array_interface__["data"][0]
        self.dist = dist = block[:n]
        self.first = first = block[n:2 * n]
        self._frontier = block[3 * n:]
        dist.fill(-1)
        first.fill(0)
        self.blocked = list(blocked)
        if self.blocked:
            dist[self.blocked] = -2  # never entered
        dist[src] = 0
        block[2 * n] = src  # the queue
        self._ctx = ctx = np.array([_addr(m.walls), _addr(m.sensed), _addr(m.visited), width, n, src,
                                    0, 1, 0, 0, base, base + 8 * n, base + 16 * n, base + 24 * n],
                                   dtype=np.int64)
        self._addr = ctx.__array_interface__["data"][0]
        self._expand_c, self._layer_c = lib.ball_expand, lib.ball_layer

    @property
    def done(self) -> bool:
        return bool(self._ctx[9])

    @property
    def frontier(self) -> list[int]:
        return self._frontier[:int(self._ctx[8])].tolist()

    def reach(self, cell: int) -> int:
        """As :meth:`FrontierBall.reach`."""
        dist = self.dist
        if dist[cell] == -1 and not self._ctx[9]:
            self._expand_c(self._addr, cell, -1)
        d = int(dist[cell])
        return d if d >= 0 else -1

    def grow(self, depth: int) -> None:
        """As :meth:`FrontierBall.grow`."""
        if not self._ctx[9]:
            self._expand_c(self._addr, -1, depth)

    def layers(self) -> Iterator[tuple[int, list[int]]]:
        """As :meth:`FrontierBall.layers`."""
        ctx, frontier, layer, addr = self._ctx, self._frontier, self._layer_c, self._addr
        pos, d = 0, 0
        while True:
            d += 1
            end = layer(addr, d, pos)
            yield d, frontier[pos:end].tolist()
            pos = end
            if ctx[9] and pos >= ctx[8]:
                return

    def complete(self) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`FrontierBall.complete`, as arrays."""
        if not self._ctx[9]:
            self._expand_c(self._addr, -1, -1)
        if self.blocked:
            dist = self.dist
            for b in self.blocked:
                if dist[b] == -2:
                    dist[b] = -1
            self.blocked = []
        return self.dist, self.first


def ball(m, src: int, blocked: Iterable[int] = (), flat: tuple[list[int], list[bool]] | None = None,
         visited: list[bool] | None = None) -> FrontierBall | CompiledBall:
    """The search from flat cell ``src`` of the known map ``m`` (explored flags: ``m.visited``) around
    ``blocked``: in C when the kernels are on, else :class:`FrontierBall` on ``flat`` (``flat_map(m)``) and
    ``visited`` (``m.visited`` flat), made here when not given."""
    from swarm.robot import kernels  # lazily: kernels imports the searches

    lib = kernels._lib if kernels._tried else kernels.load()
    if lib is not None and m.walls.flags.c_contiguous and m.sensed.flags.c_contiguous \
            and m.visited.flags.c_contiguous and m.walls.dtype == np.uint8:
        return CompiledBall(lib, m, src, blocked)
    if flat is None:
        flat = (m.walls.ravel().tolist(), m.sensed.ravel().tolist())
    if visited is None:
        visited = m.visited.ravel().tolist()
    return FrontierBall(*flat, visited, m.width, m.height, src, blocked)


def nearest_sources(m, cells: list[int], ids: list[int]) -> tuple[np.ndarray, np.ndarray] | None:
    """For every cell of the known map ``m``: the least distance to it from any of ``cells`` (the FIFO's
    edges; -1: none reaches it) and the least of ``ids`` (``ids[j]`` belongs to ``cells[j]``) among the cells
    at that distance; None when the kernels are off. What minpos-v1 needs to see which frontier cells no
    teammate is closer to, in one search instead of one per frontier cell."""
    from swarm.robot import kernels  # lazily: kernels imports the searches

    lib = kernels._lib if kernels._tried else kernels.load()
    if lib is None or not (m.walls.flags.c_contiguous and m.sensed.flags.c_contiguous
                           and m.walls.dtype == np.uint8):
        return None
    n = m.width * m.height
    out = np.empty(3 * n, dtype=np.int64)
    src = np.array([cells, ids], dtype=np.int64)
    base, sp = out.__array_interface__["data"][0], src.__array_interface__["data"][0]
    if lib.nearest_sources(kernels._addr(m.walls), kernels._addr(m.sensed), m.width, m.height, sp,
                           sp + 8 * len(cells), len(cells), base, base + 8 * n, base + 16 * n) != 0:
        return None
    return out[:n], out[n:2 * n]


def minpos_pick(m, fs: np.ndarray, ds: np.ndarray, cells: list[int], ids: list[int], me: int, least: int
                ) -> int | None:
    """minpos-v1's loop over the frontier cells ``fs`` at the robot's distances ``ds`` (in the order
    (distance, flat index)), ranked against the teammates ``ids[j]`` at ``cells[j]``, in C (the loop and
    :func:`swarm.robot.search.closer_count` as in ``MinPos.choose``; ``least``: no rank is below it); None
    when the kernels are off."""
    from swarm.robot import kernels  # lazily: kernels imports the searches

    lib = kernels._lib if kernels._tried else kernels.load()
    if lib is None or not (m.walls.flags.c_contiguous and m.sensed.flags.c_contiguous
                           and m.walls.dtype == np.uint8):
        return None
    n = m.width * m.height
    c, i = np.asarray(cells, dtype=np.int64), np.asarray(ids, dtype=np.int64)
    counts = np.zeros((4, n), dtype=np.int64)  # before, at, seen, queue
    counts[0] = np.bincount(c, minlength=n)  # teammates per cell: closer at a smaller distance
    counts[1] = np.bincount(c[i < me], minlength=n)  # ... with a lower id: closer at the same distance
    fs = np.ascontiguousarray(fs, dtype=np.int64)
    ds = np.ascontiguousarray(ds, dtype=np.int64)
    base = counts.__array_interface__["data"][0]
    return lib.minpos_pick(kernels._addr(m.walls), kernels._addr(m.sensed), m.width, m.height,
                           fs.__array_interface__["data"][0], ds.__array_interface__["data"][0], fs.size,
                           base, base + 8 * n, len(cells) + 1, least, base + 16 * n, base + 24 * n)


_queues: dict[int, np.ndarray] = {}  # per map size: a FIFO's scratch


def distances(m, src: int) -> np.ndarray | None:
    """The distances of :func:`swarm.robot.search.bfs_flat_reference` from flat cell ``src`` of the known
    map ``m`` (nothing blocked), as a new int64 array, in C; None when the kernels are off."""
    from swarm.robot import kernels  # lazily: kernels imports the searches

    lib = kernels._lib if kernels._tried else kernels.load()
    if lib is None or not (m.walls.flags.c_contiguous and m.sensed.flags.c_contiguous
                           and m.walls.dtype == np.uint8):
        return None
    n = m.width * m.height
    queue = _queues.get(n)
    if queue is None:
        queue = _queues[n] = np.empty(n, dtype=np.int64)
    dist = np.empty(n, dtype=np.int64)
    lib.ball_distances(kernels._addr(m.walls), kernels._addr(m.sensed), m.width, m.height, src,
                       dist.__array_interface__["data"][0], kernels._addr(queue))
    return dist
