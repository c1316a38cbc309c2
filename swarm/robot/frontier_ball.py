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

import ctypes
import weakref
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from swarm.grid import E as _E
from swarm.grid import EAST, NORTH, SOUTH, WEST
from swarm.grid import N as _N
from swarm.grid import S as _S
from swarm.grid import W as _W
from swarm.robot import kernels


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

    def first_layer(self) -> tuple[int, list[int]] | None:
        """The first of :meth:`layers` that holds a frontier cell, ``(d, cells)``, or None when none does."""
        for d, cells in self.layers():
            if cells:
                return d, cells
        return None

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

    ``dist`` and ``first`` are int64 arrays (views of one block the search owns: they stay valid after it is
    gone); ``frontier`` is the list of the frontier cells reached so far. Build it with :func:`ball`.
    """

    def __init__(self, lib, m, src: int, blocked: Iterable[int] = ()) -> None:
        width, height = m.width, m.height
        n = width * height
        # One block: the state, then dist, first, the FIFO and the frontier list (kernels_ball_c.CTX); the
        # kernel sets it up.
        self._addr, block = _block(_HEAD + 4 * n)
        block[:5] = _header(m)
        self.blocked = list(blocked)
        k = len(self.blocked)
        lib.ball_init(self._addr, src, (ctypes.c_int64 * k)(*self.blocked) if k else None, k)
        self._block, self._n = block, n
        self._ctx = block[:_HEAD]
        self.dist = block[_HEAD:_HEAD + n]
        self.first = block[_HEAD + n:_HEAD + 2 * n]
        self._expand_c, self._layer_c, self._first_c = lib.ball_expand, lib.ball_layer, lib.ball_first_layer

    @property
    def _frontier(self) -> np.ndarray:
        return self._block[_HEAD + 3 * self._n:]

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

    def first_layer(self) -> tuple[int, list[int]] | None:
        """As :meth:`FrontierBall.first_layer` (in one call)."""
        d = self._first_c(self._addr)
        if d < 0:
            return None
        return d, self._frontier[:int(self._ctx[14])].tolist()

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


#: int64 slots of a compiled search's state before its lists (kernels_ball_c.CTX, rounded up).
_HEAD = 16


def _kernels():
    """The loaded kernels library, or None when they are off."""
    return kernels._lib if kernels._tried else kernels.load()


#: KnownMap -> (its walls, sensed and visited arrays, the first five slots of a search's state on it).
_headers: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _header(m) -> np.ndarray:
    """The map's part of a compiled search's state (kernels_ball_c.CTX): its arrays' addresses and sizes,
    made once per map (a map keeps its arrays for its life; the check is for one that would not)."""
    got = _headers.get(m)
    if got is None or got[0] is not m.walls or got[1] is not m.sensed or got[2] is not m.visited:
        head = np.array([kernels._addr(m.walls), kernels._addr(m.sensed), kernels._addr(m.visited), m.width,
                         m.width * m.height], dtype=np.int64)
        got = _headers[m] = (m.walls, m.sensed, m.visited, head)
    return got[3]


def _block(size: int) -> tuple[int, np.ndarray]:
    """A new int64 block (not initialised: the kernels write what they read) and its address (through
    ctypes: a numpy array's own interface to it costs a few times more)."""
    block = np.empty(size, dtype=np.int64)
    return ctypes.addressof(ctypes.c_char.from_buffer(block)), block


def compiled() -> bool:
    """Whether the compiled searches are on in this process."""
    return _kernels() is not None


def _compiled_map(m) -> bool:
    """Whether the kernels can read the map's arrays in place."""
    return m.walls.flags.c_contiguous and m.sensed.flags.c_contiguous and m.visited.flags.c_contiguous \
        and m.walls.dtype == np.uint8


def ball(m, src: int, blocked: Iterable[int] = (), flat: tuple[list[int], list[bool]] | None = None,
         visited: list[bool] | None = None) -> FrontierBall | CompiledBall:
    """The search from flat cell ``src`` of the known map ``m`` (explored flags: ``m.visited``) around
    ``blocked``: in C when the kernels are on, else :class:`FrontierBall` on ``flat`` (``flat_map(m)``) and
    ``visited`` (``m.visited`` flat), made here when not given."""
    lib = _kernels()
    if lib is not None and _compiled_map(m):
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
    lib = _kernels()
    if lib is None or not _compiled_map(m):
        return None
    n, k = m.width * m.height, len(cells)
    base, out = _block(3 * n + 2 * k)  # dist, low, queue, the cells, the ids
    out[3 * n:3 * n + k] = cells
    out[3 * n + k:] = ids
    if lib.nearest_sources(kernels._addr(m.walls), kernels._addr(m.sensed), m.width, m.height,
                           base + 24 * n, base + 8 * (3 * n + k), k, base, base + 8 * n, base + 16 * n) != 0:
        return None
    return out[:n], out[n:2 * n]


def minpos_pick(m, fs: np.ndarray, ds: np.ndarray, cells: list[int], ids: list[int], me: int, least: int
                ) -> int | None:
    """minpos-v1's loop over the frontier cells ``fs`` at the robot's distances ``ds`` (in the order
    (distance, flat index)), ranked against the teammates ``ids[j]`` at ``cells[j]``, in C (the loop and
    :func:`swarm.robot.search.closer_count` as in ``MinPos.choose``; ``least``: no rank is below it); None
    when the kernels are off."""
    lib = _kernels()
    if lib is None or not _compiled_map(m):
        return None
    n, nf = m.width * m.height, len(fs)
    c, i = np.asarray(cells, dtype=np.int64), np.asarray(ids, dtype=np.int64)
    base, block = _block(4 * n + 2 * nf)  # before, at, seen (the kernel zeroes it), the FIFO, the cells, ds
    block[:n] = np.bincount(c, minlength=n)  # teammates per cell: closer at a smaller distance
    block[n:2 * n] = np.bincount(c[i < me], minlength=n)  # ... with a lower id: closer at the same distance
    block[4 * n:4 * n + nf] = fs
    block[4 * n + nf:] = ds
    return lib.minpos_pick(kernels._addr(m.walls), kernels._addr(m.sensed), m.width, m.height,
                           base + 32 * n, base + 8 * (4 * n + nf), nf, base, base + 8 * n, len(cells) + 1,
                           least, base + 16 * n, base + 24 * n)


_queues: dict[int, np.ndarray] = {}  # per map size: a FIFO's scratch, then first moves nobody reads (2 n)


def distances(m, src: int) -> np.ndarray | None:
    """The distances of :func:`swarm.robot.search.bfs_flat_reference` from flat cell ``src`` of the known
    map ``m`` (nothing blocked), as a new int64 array, in C; None when the kernels are off (or
    ``src`` is off the map)."""
    lib = _kernels()
    if lib is None or not _compiled_map(m):
        return None
    n = m.width * m.height
    queue = _queues.get(n)
    if queue is None:
        queue = _queues[n] = np.empty(2 * n, dtype=np.int64)
    base, dist = _block(n)
    q = kernels._addr(queue)
    # The searches' own FIFO kernel (swarm.robot.search's), nothing blocked; it declines a src off the map.
    if lib.search_bfs(kernels._addr(m.walls), kernels._addr(m.sensed), m.width, m.height, src, None, 0, base,
                      q + 8 * n, None, q):
        return None
    return dist


def nearest_unexplored(m, src: int, blocked: Iterable[int] = (), keep: int | None = None,
                       ) -> tuple[int | None, int, int] | None:
    """:func:`swarm.robot.search.nearest_unvisited` on the known map ``m`` (explored: ``m.visited``), by the
    compiled search (the same FIFO: ``keep``'s distance and first move if it is unexplored and reached at a
    distance above 0, else those of the lowest flat index in the first layer holding an unexplored cell);
    None when the kernels are off."""
    lib = _kernels()
    if lib is None or not _compiled_map(m):
        return None
    b = CompiledBall(lib, m, src, blocked)
    if keep is not None and not m.visited[keep // m.width, keep % m.width]:
        d = b.reach(keep)  # -1 when blocked or not reached, 0 at src
        if d > 0:
            return keep, d, int(b.first[keep])
    got = b.first_layer()
    if got is None:
        return None, -1, 0
    d, cells = got
    goal = min(cells)
    return goal, d, int(b.first[goal])
