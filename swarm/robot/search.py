"""Grid searches on a robot's own map, shared by the strategies.

The searches run in compiled code. With the C kernels (:mod:`swarm.robot.kernels`, source in
:mod:`swarm.robot.kernels_search_c`) each search is its reference's FIFO in C, statement for statement;
without them (``MAZESWARM_KERNELS=0``, no compiler, or an input a kernel declines) small maps take the
pure-Python references and large ones scipy.sparse.csgraph's breadth-first traversal over the map's
known-open edges (a CSR graph built with numpy, each cell's edges in the order N, E, S, W, so its traversal
order is the plain FIFO's), then distances and first moves from the traversal tree by pointer doubling (a few
numpy passes, as many as the bits of the longest distance). ``*_reference`` are the plain pure-Python
searches, kept as the specification the tests compare both paths with (exact equality, tie orders
included); docs/performance.md gives the measurements behind the choices (a numpy wavefront costs one pass
per distance, hundreds in a maze; csgraph's fixed cost is some 190 us; the C kernels cost what they reach
plus a ctypes call).
"""

from __future__ import annotations

import ctypes
from array import array
from bisect import bisect_left
from heapq import heappop, heappush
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


# -- the compiled kernels' side ------------------------------------------------------------------------------
# The kernels' library is swarm.robot.kernels's. That module imports this one (its fallbacks are these
# searches), so this one cannot import it: it hands itself over when it is imported (attach_kernels), and
# until then every search takes its fallback (the same bits). Agent imports it, so every robot, in its own
# process or in the simulator, searches in C when the kernels are on. The kernels take flat bytes or
# arrays. A robot's tick passes the same lists to several searches (flat_map's walls and sensed, minpos's
# counts); their bytes are kept with a copy of the list, and reused while the same list object still equals
# its copy (a comparison costs ~1 us, a conversion ~4-10 us on 32x32), so a list changed in place is converted
# again.

_kmod = None
_lists: dict[int, tuple] = {}  # id -> (the list, a copy of it, its bytes' address, the buffer holding them)
_old_lists: dict[int, tuple] = {}
# Per map size: the kernels' outputs and scratch, and their addresses. Per process, not per thread: a
# robot's searches run on one thread (as the learners' kernels' buffers in swarm.robot.kernels).
_scratches: dict[int, tuple] = {}
#: Lists kept per generation: a tick's searches reuse a handful (minpos: 4); the two generations hold about
#: 32 * 17 bytes per cell (0.5 MB on 32x32, 2.2 MB on 64x64).
_GENERATION = 16
#: Bounds for counts passed to C (int64): beyond them the comparisons come out the same.
_BIG = 1 << 62


def attach_kernels(module) -> None:
    """Search with the library of ``module`` (swarm.robot.kernels, which calls this when it is imported)."""
    global _kmod
    _kmod = module


def _kernels():
    """The compiled kernels' library, or None when they are off (or swarm.robot.kernels is not imported)."""
    k = _kmod
    if k is None:
        return None
    return k._lib if k._tried else k.load()


def _bytes_of(a, n: int):
    """``a`` (bytes, a list of small ints or bools, or a uint8 / bool array) as something ctypes passes as a
    pointer to ``n`` bytes, or None when it cannot be (the caller runs the reference)."""
    global _lists, _old_lists
    t = type(a)
    if t is bytes:
        return a if len(a) == n else None
    if t is list:
        key = id(a)
        got = _lists.get(key)
        if got is not None and got[0] is a and got[1] == a:
            return got[2]
        if len(a) != n:
            return None
        try:
            b = bytearray(a)  # (a bytearray is made faster than bytes)
        except (TypeError, ValueError):  # not small non-negative ints: the reference's arithmetic
            return None
        if len(_lists) >= _GENERATION:  # a new one; the last one's buffers live on while a call may use them
            _old_lists, _lists = _lists, {}
        view = (ctypes.c_char * n).from_buffer(b) if n else None  # keeps b's buffer in place
        address = ctypes.addressof(view) if n else None
        _lists[key] = (a, a.copy(), address, view)
        return address
    if t is np.ndarray and a.size == n and (a.dtype == np.uint8 or a.dtype == np.bool_):
        return a.tobytes() if not a.flags.c_contiguous else a.__array_interface__["data"][0]
    return None


def _cells_of(cells) -> array | None:
    """Cell indices (any re-iterable of ints) as an int64 array for C, or None (a one-shot iterator, which a
    declined attempt would consume, or values that are not int64s)."""
    if iter(cells) is cells:
        return None
    try:
        return array("q", cells)
    except (TypeError, OverflowError):
        return None


def _blocked_for_c(blocked) -> tuple[array | None, int | None, int] | None:
    """The blocked cells for a kernel: (their int64 array, which the caller must hold until the call returns,
    its address, how many), (None, None, 0) for none, or None when :func:`_cells_of` declines them."""
    if not blocked:
        return None, None, 0
    cells = _cells_of(blocked)
    if cells is None:
        return None
    return (cells, *cells.buffer_info())


def _scratch(n: int) -> tuple:
    """(dist, first, queue, queue address, zeroed marks' address, dist address, first address) for maps of
    ``n`` cells: the kernels write into them, the caller copies out what it returns (int64 arrays of the
    standard library: their ``tolist`` is faster than numpy's)."""
    got = _scratches.get(n)
    if got is None:
        dist, first, queue = (array("q", bytes(8 * max(n, 1))) for _ in range(3))
        marks = array("B", bytes(max(n, 1)))
        addr = [x.buffer_info()[0] for x in (queue, marks, dist, first)]
        got = _scratches[n] = (dist, first, queue, addr[0], addr[1], addr[2], addr[3], marks)
    return got


def _bfs_c(lib, walls, sensed, width: int, height: int, src: int, blocked, out: str):
    """The FIFO search in C: ``out`` "lists" (bfs_flat's), "arrays" (bfs's, fresh int64 arrays) or "tree"
    (bfs_tree's distances and int32 parents); None when the kernel declines the input."""
    n = width * height
    w, s = _bytes_of(walls, n), _bytes_of(sensed, n)
    if w is None or s is None or not 0 <= src < n:
        return None
    got = _blocked_for_c(blocked)
    if got is None:
        return None
    cells, b_ptr, nb = got  # (cells: held until the call returns, it owns the address)
    scratch = _scratch(n)
    if out == "lists":
        if lib.search_bfs(w, s, width, height, src, b_ptr, nb, scratch[5], scratch[6], None, scratch[3]):
            return None
        return scratch[0].tolist(), scratch[1].tolist()
    dist = np.empty(n, dtype=np.int64)
    if out == "arrays":
        first = np.empty(n, dtype=np.int64)
        if lib.search_bfs(w, s, width, height, src, b_ptr, nb, dist.ctypes.data, first.ctypes.data, None,
                          scratch[3]):
            return None
        return dist, first
    parent = np.empty(n, dtype=np.int32)
    if lib.search_bfs(w, s, width, height, src, b_ptr, nb, dist.ctypes.data, scratch[6], parent.ctypes.data,
                      scratch[3]):
        return None
    return dist, parent


def _nearest_c(lib, walls, sensed, visited, width: int, height: int, src: int, blocked, keep: int | None):
    """:func:`nearest_unvisited` in C, or None when the kernel declines the input."""
    n = width * height
    if type(visited) is bytes and 0 not in visited:
        return None, -1, 0  # nothing to find: no search (the reference's shortcut)
    w, s, v = _bytes_of(walls, n), _bytes_of(sensed, n), _bytes_of(visited, n)
    if w is None or s is None or v is None or not 0 <= src < n or (keep is not None and not 0 <= keep < n):
        return None
    got = _blocked_for_c(blocked)
    if got is None:
        return None
    cells, b_ptr, nb = got  # (cells: held until the call returns, it owns the address)
    scratch = _scratch(n)
    got = lib.search_nearest(w, s, v, width, height, src, b_ptr, nb, -1 if keep is None else keep, scratch[5],
                             scratch[6], scratch[3])
    if got < 0:
        return (None, -1, 0) if got == -1 else None
    rest, move = divmod(got, 8)
    goal, d = divmod(rest, n + 1)
    return goal, d, move


def flat_map(m: KnownMap) -> tuple[list[int], list[bool]]:
    """The map's walls and sensed flags as flat Python lists (index ``y * W + x``), for fast searches."""
    return m.walls.ravel().tolist(), m.sensed.ravel().tolist()


def bfs_flat_reference(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int, src: int,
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


def bfs_to_sources_reference(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int,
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


def nearest_unvisited(walls: Sequence[int], sensed: Sequence[bool], visited: Sequence[bool], width: int,
                      height: int, src: int, blocked: Iterable[int] = (), keep: int | None = None,
                      ) -> tuple[int | None, int, int]:
    """What a :func:`bfs_flat_reference` search from ``src`` says about one unvisited goal, without searching
    further than that goal needs (the FIFO stops early, so the cells it reaches get the same distances and
    first moves as in the full search).

    Returns ``(goal, distance, first move)``: ``keep`` if it is unvisited and reached at a distance above 0,
    else the nearest reached unvisited cell at a distance above 0 (ties: the lowest flat index), else
    ``(None, -1, 0)``. The search ends once ``keep`` is reached or, without ``keep``, once the layer of the
    nearest unvisited cell is complete: its cost is the ball it explores, not the map.
    """
    lib = _kernels()
    if lib is not None:
        got = _nearest_c(lib, walls, sensed, visited, width, height, src, blocked, keep)
        if got is not None:
            return got
    return nearest_unvisited_reference(walls, sensed, visited, width, height, src, blocked, keep)


def nearest_unvisited_reference(walls: Sequence[int], sensed: Sequence[bool], visited: Sequence[bool],
                                width: int, height: int, src: int, blocked: Iterable[int] = (),
                                keep: int | None = None) -> tuple[int | None, int, int]:
    """:func:`nearest_unvisited` in pure Python: the specification its kernel is held to."""
    if (0 not in visited) if type(visited) is bytes else all(visited):  # nothing to find: no search
        return None, -1, 0
    n = width * height
    dist = [-1] * n
    first = [0] * n
    for b in blocked:
        dist[b] = -2  # never entered
    want = keep is not None and keep != src and not visited[keep] and dist[keep] != -2
    dist[src] = 0
    queue = [src]
    found = -1  # depth of the first unvisited cell reached
    candidates: list[int] = []  # the unvisited cells reached at that depth
    last_row = n - width
    for c in queue:  # N, E, S, W, as the reference (unrolled: this loop is the hot path of dfs-v3)
        d = dist[c] + 1
        if found >= 0 and d > found and not want:
            break  # every cell at depth `found` is reached: they are all children of earlier cells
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
                first[nb] = mv = NORTH if root else f
                queue.append(nb)
                if not visited[nb]:
                    if want and nb == keep:
                        return keep, d, mv
                    if found < 0:
                        found = d
                    if d == found:
                        candidates.append(nb)
        if not w & _E and x < width - 1:
            nb = c + 1
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = mv = EAST if root else f
                queue.append(nb)
                if not visited[nb]:
                    if want and nb == keep:
                        return keep, d, mv
                    if found < 0:
                        found = d
                    if d == found:
                        candidates.append(nb)
        if not w & _S and c < last_row:
            nb = c + width
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = mv = SOUTH if root else f
                queue.append(nb)
                if not visited[nb]:
                    if want and nb == keep:
                        return keep, d, mv
                    if found < 0:
                        found = d
                    if d == found:
                        candidates.append(nb)
        if not w & _W and x > 0:
            nb = c - 1
            if dist[nb] == -1:
                dist[nb] = d
                first[nb] = mv = WEST if root else f
                queue.append(nb)
                if not visited[nb]:
                    if want and nb == keep:
                        return keep, d, mv
                    if found < 0:
                        found = d
                    if d == found:
                        candidates.append(nb)
    if candidates:
        goal = min(candidates)
        return goal, found, first[goal]
    return None, -1, 0


class FifoSearch:
    """:func:`bfs_flat_reference` one step at a time: a planner asks for one cell's distance (:meth:`reach`),
    and the search goes only as far as that cell; :meth:`complete` then finishes it when the planner needs
    every distance after all. The FIFO is the reference's, so every cell gets the same distance and first
    move whenever the search stops (a cell's are fixed when it is first reached).
    """

    def __init__(self, walls: Sequence[int], sensed: Sequence[bool], width: int, height: int, src: int,
                 blocked: Iterable[int] = ()) -> None:
        self.walls, self.sensed, self.width, self.src = walls, sensed, width, src
        n = width * height
        self.dist = [-1] * n
        self.first = [0] * n
        self.blocked = list(blocked)
        for b in self.blocked:
            self.dist[b] = -2  # never entered
        self.dist[src] = 0
        self._queue = [src]
        self._next = 0  # position in the queue of the next cell to expand
        self._done = False

    def reach(self, cell: int) -> int:
        """The distance of ``cell`` (-1: not reached), searching only until it is reached."""
        dist = self.dist
        if dist[cell] == -1 and not self._done:
            self._expand(cell)
        return dist[cell] if dist[cell] >= 0 else -1

    def complete(self) -> tuple[list[int], list[int]]:
        """Every distance and first move, as :func:`bfs_flat_reference` returns them."""
        if not self._done:
            self._expand(-1)
        for b in self.blocked:
            if self.dist[b] == -2:
                self.dist[b] = -1
        self.blocked = []
        return self.dist, self.first

    def _expand(self, stop: int) -> None:
        walls, sensed, width, src = self.walls, self.sensed, self.width, self.src
        dist, first, queue = self.dist, self.first, self._queue
        last_row = len(dist) - width
        i = self._next
        while i < len(queue):
            c = queue[i]
            i += 1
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
            if stop >= 0 and dist[stop] != -1:
                break
        self._next = i
        self._done = i >= len(queue)


#: Cells GoalField's search round blocked cells takes before it leaves the question to the plain search.
DETOUR_BUDGET = 24


class GoalField:
    """Every cell's distance to one goal cell, as far as a robot walking to that goal needs them, kept from
    tick to tick while the robot's map grows: :func:`nearest_unvisited`'s answer for a kept goal (``keep``)
    without a search on most ticks.

    The distances come from a breadth-first search backwards from the goal over the known-open edges (the
    edges :func:`bfs_flat_reference` walks forwards, reversed, as in :func:`bfs_to_sources_reference`), as far
    as the source's layer when it is built (``limit``); farther cells are not stored (-1). The first move
    follows from them: the reference's FIFO gives a cell the first move of the lexicographically least
    shortest path to it (moves ordered N, E, S, W), which is the first move, in that order, to a neighbour one
    step nearer the goal. A growing map only adds edges (edges leave sensed cells, and a sensed cell's walls
    never change in an honest run), which only shortens distances: :meth:`update` takes newly sensed cells in
    with a few relaxations, and refuses any other change (the caller builds a new field).

    Blocked cells (teammates next to the robot, refused moves) change tick by tick and are not in the field.
    :meth:`answer` gives the blocked search's answer only when no blocked cell can lie on a shortest path to
    the goal (its distance to the goal plus its Manhattan distance from the source, a lower bound of the way
    to it, exceeds the source's distance): the shortest paths, and so the answer, are then the unblocked
    ones. Otherwise it returns None and the caller searches.

    ``walls`` and ``sensed`` are the map's flat bytes (:func:`flat_bytes`).
    """

    def __init__(self, walls: bytes, sensed: bytes, width: int, height: int, goal: int, src: int) -> None:
        self.goal, self.width = goal, width
        self.walls, self.sensed = walls, sensed  # the map the distances are for
        n = width * height
        lib = _kernels()
        if lib is not None and type(walls) is type(sensed) is bytes and len(walls) == len(sensed) == n:
            scratch = _scratch(n)
            limit = lib.search_goal_field(walls, sensed, width, height, goal, src, scratch[5], scratch[3])
            if limit >= 0:
                self.dist = scratch[0].tolist()
                #: The greatest distance stored: every cell at most this far from the goal has its distance.
                self.limit = limit
                return
        dist = self.dist = [-1] * n
        dist[goal] = 0
        layer = [goal]
        last_row = n - width
        d = 0
        while layer and dist[src] < 0:  # whole layers: every cell as near as the source is stored
            d += 1
            nxt: list[int] = []
            for c in layer:
                x = c % width
                if c >= width:  # p north of c moves SOUTH into c
                    p = c - width
                    if dist[p] < 0 and sensed[p] and not walls[p] & _S:
                        dist[p] = d
                        nxt.append(p)
                if x < width - 1:  # p east of c moves WEST
                    p = c + 1
                    if dist[p] < 0 and sensed[p] and not walls[p] & _W:
                        dist[p] = d
                        nxt.append(p)
                if c < last_row:  # p south of c moves NORTH
                    p = c + width
                    if dist[p] < 0 and sensed[p] and not walls[p] & _N:
                        dist[p] = d
                        nxt.append(p)
                if x > 0:  # p west of c moves EAST
                    p = c - 1
                    if dist[p] < 0 and sensed[p] and not walls[p] & _E:
                        dist[p] = d
                        nxt.append(p)
            layer = nxt
        #: The greatest distance stored: every cell at most this far from the goal has its distance.
        self.limit = d

    def update(self, walls: bytes, sensed: bytes) -> bool:
        """Bring the distances up to date with the map now (``walls``, ``sensed``); False if it changed in
        another way than newly sensed cells (the field is then stale: build a new one)."""
        if walls == self.walls and sensed == self.sensed:
            return True
        old_sensed = self.sensed
        u8 = np.uint8
        changed = np.flatnonzero((np.frombuffer(walls, dtype=u8) != np.frombuffer(self.walls, dtype=u8))
                                 | (np.frombuffer(sensed, dtype=u8) != np.frombuffer(old_sensed, dtype=u8)))
        new = []
        for c in changed.tolist():
            if old_sensed[c]:
                return False  # a sensed cell's walls changed: edges may have gone
            if sensed[c]:
                new.append(c)
            # (the walls of a cell still not sensed: no edge leaves it, nothing changes)
        self.walls, self.sensed = walls, sensed
        if new:
            self._relax(new)
        return True

    def _relax(self, new: list[int]) -> None:
        """Shorten the distances through the edges leaving the newly sensed cells ``new`` (in order of
        distance, as Dijkstra: every stored distance is then the new map's, up to ``limit``)."""
        dist, walls, sensed, width = self.dist, self.walls, self.sensed, self.width
        limit, goal = self.limit, self.goal
        last_row = len(dist) - width
        heap: list[tuple[int, int]] = []
        for u in new:
            if u == goal:
                continue
            w, x, best = walls[u], u % width, -1
            for ok, nb in ((not w & _N and u >= width, u - width), (not w & _E and x < width - 1, u + 1),
                           (not w & _S and u < last_row, u + width), (not w & _W and x > 0, u - 1)):
                if ok and dist[nb] >= 0 and (best < 0 or dist[nb] < best):
                    best = dist[nb]
            if 0 <= best < limit and (dist[u] < 0 or best + 1 < dist[u]):
                dist[u] = best + 1
                heappush(heap, (best + 1, u))
        while heap:
            d, c = heappop(heap)
            if d != dist[c] or d >= limit:
                continue
            d += 1
            x = c % width
            if c >= width:
                p = c - width
                if sensed[p] and not walls[p] & _S and not 0 <= dist[p] <= d:
                    dist[p] = d
                    heappush(heap, (d, p))
            if x < width - 1:
                p = c + 1
                if sensed[p] and not walls[p] & _W and not 0 <= dist[p] <= d:
                    dist[p] = d
                    heappush(heap, (d, p))
            if c < last_row:
                p = c + width
                if sensed[p] and not walls[p] & _N and not 0 <= dist[p] <= d:
                    dist[p] = d
                    heappush(heap, (d, p))
            if x > 0:
                p = c - 1
                if sensed[p] and not walls[p] & _E and not 0 <= dist[p] <= d:
                    dist[p] = d
                    heappush(heap, (d, p))

    def answer(self, src: int, blocked: Iterable[int] = ()) -> tuple[int, int] | None:
        """``(distance, first move)`` of the goal from ``src`` as :func:`nearest_unvisited` with ``keep`` the
        goal finds them (the field must be up to date: :meth:`update`); ``(-1, 0)`` if that search does not
        reach the goal (blocked, or only behind blocked cells: it then answers for the nearest unvisited cell,
        which a search without ``keep`` finds as well); None where the field cannot say (``src`` farther than
        ``limit`` or unreached, or the goal itself, or not sensed): the caller then searches."""
        dist = self.dist
        D = dist[src]
        if D <= 0 or not self.sensed[src]:
            return None
        width = self.width
        sx, sy = src % width, src // width
        blocked = list(blocked)
        for b in blocked:
            if b == self.goal:
                return -1, 0
            db = dist[b]
            if db >= 0 and db + abs(b % width - sx) + abs(b // width - sy) <= D:
                return self._detour(src, blocked)
        w, d1 = self.walls[src], D - 1
        if not w & _N and src >= width and dist[src - width] == d1:
            return D, NORTH
        if not w & _E and sx < width - 1 and dist[src + 1] == d1:
            return D, EAST
        if not w & _S and src < len(dist) - width and dist[src + width] == d1:
            return D, SOUTH
        if not w & _W and sx > 0 and dist[src - 1] == d1:
            return D, WEST
        return None  # pragma: no cover - a stored distance always has a neighbour one step nearer

    def _detour(self, src: int, blocked: list[int]) -> tuple[int, int] | None:
        """:meth:`answer` when a blocked cell may lie on a shortest path: an A* search from ``src`` to the goal
        that enters no blocked cell, guided by the field (its distances are exact where stored, and every
        cell not stored is farther than ``limit``: a consistent lower bound). Each cell collects the first
        moves of all its shortest paths (a bit per move); with the heap ordered by (estimate, distance), a
        cell's shortest-path parents are all expanded before it, so the goal's bits are complete when it is
        taken, and the least of them (N, E, S, W) is the first move of the lexicographically least shortest
        path: the reference FIFO's. ``(-1, 0)`` when the goal is not reached; None after ``DETOUR_BUDGET``
        cells (a search per cell costs some four times the FIFO's: the caller's FIFO is cheaper then)."""
        dist, walls, sensed, width, goal = self.dist, self.walls, self.sensed, self.width, self.goal
        far = self.limit + 1
        n = len(dist)
        last_row = n - width
        g = [-1] * n
        for b in blocked:
            g[b] = -2  # never entered
        bits = [0] * n
        g[src] = 0
        closed = bytearray(n)
        heap = [(0, 0, src)]
        budget = DETOUR_BUDGET
        while heap:
            _, d, c = heappop(heap)
            if closed[c]:
                continue
            closed[c] = 1
            budget -= 1
            if budget < 0:
                return None  # a long way round: the plain search costs less than this one's heap
            if c == goal:
                b = bits[c]
                return d, NORTH if b & 1 else EAST if b & 2 else SOUTH if b & 4 else WEST
            if not sensed[c]:
                continue
            w, x, d1 = walls[c], c % width, d + 1
            root = c == src
            for ok, nb, bit in ((not w & _N and c >= width, c - width, 1), (not w & _E and x < width - 1, c + 1, 2),
                                (not w & _S and c < last_row, c + width, 4), (not w & _W and x > 0, c - 1, 8)):
                if not ok:
                    continue
                gn = g[nb]
                if gn == -1 or d1 < gn:
                    g[nb] = d1
                    bits[nb] = bit if root else bits[c]
                    h = dist[nb]
                    heappush(heap, (d1 + (h if h >= 0 else far), d1, nb))
                elif gn == d1:
                    bits[nb] |= bit if root else bits[c]
        return -1, 0


def flat_bytes(m: KnownMap) -> tuple[bytes, bytes]:
    """The map's walls and sensed flags as flat bytes (index ``y * W + x``; a byte is an int, as in
    :func:`flat_map`'s lists, and taking them costs a copy, not a list of a thousand ints)."""
    return m.walls.tobytes(), m.sensed.tobytes()


def closer_count(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int, target: int,
                 depth: int, before: Sequence[int], at: Sequence[int], limit: int,
                 seen: list[int], stamp: int) -> int:
    """``sum(before[p] for cells p whose distance to target is below depth) + sum(at[p] at distance
    depth)``, distances as :func:`bfs_flat_reference` measures them from p (one search backwards from
    ``target``, over the same edges reversed, as :func:`bfs_to_sources_reference`), no deeper than ``depth``.

    Stops as soon as the sum reaches ``limit`` (it then returns a value of at least ``limit``). ``seen`` is a
    scratch list of ``width * height`` ints that never holds ``stamp`` on entry (a caller counting many
    targets passes a fresh stamp each time instead of a fresh list); the kernel keeps marks of its own and
    leaves it as it is.
    """
    if depth <= 0:
        return at[target] if depth == 0 else 0
    lib = _kernels()
    if lib is not None:
        n = width * height
        w, s, b, a = _bytes_of(walls, n), _bytes_of(sensed, n), _bytes_of(before, n), _bytes_of(at, n)
        if w is not None and s is not None and b is not None and a is not None and 0 <= target < n:
            scratch = _scratch(n)
            return lib.search_closer(w, s, width, height, target, min(depth, _BIG), b, a,
                                     max(-_BIG, min(limit, _BIG)), scratch[4], scratch[3])
    return closer_count_reference(walls, sensed, width, height, target, depth, before, at, limit, seen, stamp)


def closer_count_reference(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int,
                           target: int, depth: int, before: Sequence[int], at: Sequence[int], limit: int,
                           seen: list[int], stamp: int) -> int:
    """:func:`closer_count` in pure Python: the specification its kernel is held to."""
    if depth <= 0:
        return at[target] if depth == 0 else 0
    count = before[target]
    if count >= limit:
        return count
    seen[target] = stamp
    layer = [target]
    last_row = width * height - width
    d = 0
    while layer and d < depth:
        d += 1
        add = before if d < depth else at
        nxt: list[int] = []
        for c in layer:
            x = c % width
            if c >= width:  # p north of c moves SOUTH into c
                p = c - width
                if seen[p] != stamp and sensed[p] and not walls[p] & _S:
                    seen[p] = stamp
                    nxt.append(p)
                    count += add[p]
            if x < width - 1:  # p east of c moves WEST
                p = c + 1
                if seen[p] != stamp and sensed[p] and not walls[p] & _W:
                    seen[p] = stamp
                    nxt.append(p)
                    count += add[p]
            if c < last_row:  # p south of c moves NORTH
                p = c + width
                if seen[p] != stamp and sensed[p] and not walls[p] & _N:
                    seen[p] = stamp
                    nxt.append(p)
                    count += add[p]
            if x > 0:  # p west of c moves EAST
                p = c - 1
                if seen[p] != stamp and sensed[p] and not walls[p] & _E:
                    seen[p] = stamp
                    nxt.append(p)
                    count += add[p]
        if count >= limit:
            return count
        layer = nxt
    return count


def flat_arrays(m: KnownMap) -> tuple[np.ndarray, np.ndarray]:
    """The map's walls and sensed flags as flat arrays (views, index ``y * W + x``), for the fast searches."""
    return m.walls.reshape(-1), m.sensed.reshape(-1)


def bfs_flat(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int, src: int,
             blocked: Iterable[int] = ()) -> tuple[list[int], list[int]]:
    """Geodesic distances from flat cell ``src`` and the first move of a shortest path (as KnownMap.bfs).

    Edges leave only sensed cells and never cross a known wall or the border; ``blocked`` cells are never
    entered. Unreached cells have distance -1 (first move 0). Of several shortest paths the first move is the
    one a FIFO search expanding neighbours in the order N, E, S, W finds: the first move of the
    lexicographically least path. Lists, as :func:`bfs_flat_reference`; :func:`bfs` gives arrays.
    """
    lib = _kernels()
    if lib is not None:
        got = _bfs_c(lib, walls, sensed, width, height, src, blocked, "lists")
        if got is not None:
            return got
    if sum(map(bool, sensed)) < PYTHON_BELOW:
        return bfs_flat_reference(walls, sensed, width, height, src, blocked)
    dist, first = bfs(_array_of(walls, np.uint8), _array_of(sensed, bool), width, height, src, blocked)
    return dist.tolist(), first.tolist()


def bfs_to_sources(walls: Sequence[int], sensed: Sequence[bool], width: int, height: int,
                   sources: Iterable[int]) -> list[int]:
    """Geodesic distance from every cell to the nearest of ``sources`` (multi-source BFS on reversed edges).

    The edge p -> c exists when p is sensed and no known wall of p faces c, the same edges :func:`bfs_flat`
    walks forwards, so ``dist[p]`` is the length of a path p can actually try. Unreached cells hold -1.
    A list, as :func:`bfs_to_sources_reference`; :func:`distances_to_sources` gives an array.
    """
    lib = _kernels()
    if lib is not None:
        n = width * height
        w, s, cells = _bytes_of(walls, n), _bytes_of(sensed, n), _cells_of(sources)
        if w is not None and s is not None and cells is not None:
            scratch = _scratch(n)
            ptr, k = cells.buffer_info()
            if not lib.to_sources(w, s, width, height, ptr, k, scratch[5], scratch[3]):
                return scratch[0].tolist()
    if sum(map(bool, sensed)) < PYTHON_BELOW:
        return bfs_to_sources_reference(walls, sensed, width, height, sources)
    return distances_to_sources(_array_of(walls, np.uint8), _array_of(sensed, bool), width, height,
                                sources).tolist()


def _array_of(a: Sequence[int], dtype) -> np.ndarray:
    """A flat sequence (a list, or bytes as :func:`flat_bytes` gives) as an array for the csgraph path."""
    return np.frombuffer(a, dtype=np.uint8).astype(dtype) if type(a) is bytes else np.asarray(a, dtype=dtype)


_BITS = np.array([_N, _E, _S, _W], dtype=np.uint8)  # the wall that blocks N, E, S, W
_FACING = np.array([_S, _W, _N, _E], dtype=np.uint8)  # the neighbour's wall on the same side
_MOVES = np.array([NORTH, EAST, SOUTH, WEST], dtype=np.int64)
_GRIDS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

_SCIPY: tuple | None = None


def load_csgraph() -> tuple:
    """``(csr_matrix, breadth_first_order, the private traversal loop or None)``, imported on first use: most
    robots on maps under PYTHON_BELOW never need scipy, and importing it costs each robot process about 24 MB
    of RSS (docs/performance.md, capacity and memory)."""
    global _SCIPY
    if _SCIPY is None:
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import breadth_first_order
        try:  # csgraph's traversal loop itself, without the validation that re-sorts each node's edges
            from scipy.sparse.csgraph._traversal import _breadth_first_directed as fifo
        except ImportError:  # pragma: no cover - another scipy: the public traversal gives the same bits
            fifo = None
        _SCIPY = (csr_matrix, breadth_first_order, fifo)
    return _SCIPY


#: Known maps with fewer sensed cells than this are searched by the pure-Python references, which cost what
#: they reach: on 32x32 maps in real runs (frontier's searches keep out of teammates' cells) they were
#: faster up to about 1,000 sensed cells; csgraph's fixed cost (about 190 us under load) wins beyond, 2.7
#: times on a known 64x64 maze (docs/performance.md). Both give the same bits.
PYTHON_BELOW = 1000
#: Whether the searches call csgraph's private traversal loop directly. Off: the public function (each move a
#: node of its own so that its re-sorting keeps the N, E, S, W order) gives the same bits through scipy's
#: supported API, and a private function's signature may change in any scipy release; tests run both.
USE_FIFO = False


def _grid(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(neighbour, on the grid) per cell and direction N, E, S, W, ``(n, 4)`` each (cached per size)."""
    key = (width, height)
    if key not in _GRIDS:
        idx = np.arange(width * height)
        ys, xs = np.divmod(idx, width)
        ins = np.stack([ys > 0, xs < width - 1, ys < height - 1, xs > 0], axis=1)
        nb = np.where(ins, idx[:, None] + np.array([-width, 1, width, -1]), idx[:, None]).astype(np.int32)
        _GRIDS[key] = nb, ins
    return _GRIDS[key]


def _traverse(edge: np.ndarray, nb: np.ndarray, root: int, extra: np.ndarray | None = None) -> np.ndarray:
    """Breadth-first search over the cells' edges ``edge[c, a]`` (to ``nb[c, a]``, expanded in the order
    a = N, E, S, W), from ``root`` (or, with ``extra``, from a virtual node ``n`` whose edges lead to
    ``extra``).

    Returns the nodes reached, in the FIFO's order (the root first), and every node's parent in the search
    tree as the plain FIFO finds it (-1: the root, unreached).
    """
    csr_matrix, breadth_first_order, _fifo = load_csgraph()
    n = edge.shape[0]
    flat = edge.reshape(-1)
    counts = np.cumsum(flat, dtype=np.int32)
    if USE_FIFO:
        size = n + (extra is not None)
        indptr = np.zeros(size + 1, dtype=np.int32)
        indptr[1:n + 1] = counts[3::4]
        indices = nb.reshape(-1)[flat]
        if extra is not None:
            indices = np.concatenate([indices, extra.astype(np.int32)])
            indptr[-1] = indices.size
        order = np.full(size, -9999, dtype=np.int32)
        parent = np.full(size, -9999, dtype=np.int32)
        reached = _fifo(root, indices, indptr, order, parent)
        parent[parent < 0] = -1
        return order[:reached], parent
    # Each move (c, a) a node of its own, n' + 4 c + a: the traversal sorts each node's edges by node number,
    # which then is the order N, E, S, W. A cell's parent is its parent move's cell.
    base = n + (extra is not None)
    moves = np.flatnonzero(flat)
    indptr = np.zeros(base + 4 * n + 1, dtype=np.int32)
    indptr[1:n + 1] = counts[3::4]
    cols = [moves + base]
    if extra is not None:
        cols.append(np.asarray(extra, dtype=np.int64))
    indptr[n + 1] = indptr[n] + (0 if extra is None else len(extra))
    indptr[base + 1:] = indptr[base] + counts
    cols.append(nb.reshape(-1)[moves])
    indices = np.concatenate(cols).astype(np.int32)
    size = base + 4 * n
    graph = csr_matrix((np.ones(indices.size, dtype=np.int8), indices, indptr), shape=(size, size))
    order, pred = breadth_first_order(graph, root, directed=True, return_predecessors=True)
    parent = np.full(base, -1, dtype=np.int32)
    cell = pred[:base] >= base  # cells reached through a move node (the virtual source's edges lead straight)
    parent[:base][cell] = (pred[:base][cell] - base) >> 2
    direct = pred[:base] >= 0
    parent[:base][direct & ~cell] = pred[:base][direct & ~cell]
    return order[order < base], parent


def _depths(order: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """Every node's depth in the breadth-first tree (-1: unreached). In the FIFO's order depths never fall and
    parents' positions never fall, so each layer ends where the next one's parents begin: one bisection per
    layer (a Python loop as long as the greatest depth, each step a bisection of a list)."""
    m = order.size
    pos = np.empty(parent.size, dtype=np.int64)
    pos[order] = np.arange(m)
    parents = pos[parent[order[1:]]].tolist()  # non-decreasing
    ends = [1]
    while ends[-1] < m:
        ends.append(1 + bisect_left(parents, ends[-1]))
    depth = np.full(parent.size, -1, dtype=np.int64)
    depth[order] = np.repeat(np.arange(len(ends)), np.diff(ends, prepend=0))
    return depth


def _branches(parent: np.ndarray, root: int) -> np.ndarray:
    """Each node's ancestor just below the root (the root's and unreached nodes': themselves), by pointer
    doubling: as many numpy passes as the bits of the greatest depth."""
    own = np.arange(parent.size)
    top = np.where((parent == root) | (parent < 0), own, parent)
    while True:
        nxt = top[top]
        if np.array_equal(nxt, top):
            return top
        top = nxt


def first_move(parent: np.ndarray, src: int, cell: int, width: int) -> int:
    """The first move of the search tree's path from ``src`` to ``cell`` (0 if it is ``src`` or unreached):
    the move :func:`bfs` gives ``cell``, walked up the tree in Python (for a strategy that needs one)."""
    if cell == src or parent[cell] < 0:
        return 0
    up = parent.tolist()
    while up[cell] != src:
        cell = up[cell]
    step = cell - src
    return NORTH if step == -width else SOUTH if step == width else EAST if step == 1 else WEST


def bfs_tree(walls: np.ndarray, sensed: np.ndarray, width: int, height: int, src: int,
             blocked: Iterable[int] = ()) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bfs`'s distances, and the search tree itself (each cell's parent, -1 for ``src`` and unreached
    cells) instead of every first move: :func:`first_move` then gives the one a strategy needs."""
    lib = _kernels()
    if lib is not None:
        got = _bfs_c(lib, walls, sensed, width, height, src, blocked, "tree")
        if got is not None:
            return got
    n = width * height
    nb, ins = _grid(width, height)
    edge = ins & ((walls[:, None] & _BITS) == 0) & sensed[:, None]
    blocked = list(blocked)
    if blocked:
        stop = np.zeros(n, dtype=bool)
        stop[blocked] = True
        stop[src] = False  # the reference enters the source before it looks at what is blocked
        edge &= ~stop[nb]
    order, parent = _traverse(edge, nb, src)
    return _depths(order, parent), parent


def bfs(walls: np.ndarray, sensed: np.ndarray, width: int, height: int, src: int,
        blocked: Iterable[int] = ()) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bfs_flat` on flat arrays (``walls`` uint8, ``sensed`` bool), returning int64 arrays."""
    lib = _kernels()
    if lib is not None:
        got = _bfs_c(lib, walls, sensed, width, height, src, blocked, "arrays")
        if got is not None:
            return got
    if np.count_nonzero(sensed) < PYTHON_BELOW:
        dist, first = bfs_flat_reference(walls.tolist(), sensed.tolist(), width, height, src, blocked)
        return np.array(dist, dtype=np.int64), np.array(first, dtype=np.int64)
    dist, parent = bfs_tree(walls, sensed, width, height, src, blocked)
    nb, ins = _grid(width, height)
    top = _branches(parent, src)
    move = np.zeros(width * height, dtype=np.int64)
    own = nb[src][ins[src]]
    move[own] = _MOVES[ins[src]]
    first = np.where((dist > 0) & (parent >= 0), move[top], 0)
    return dist, first


def distances_to_sources(walls: np.ndarray, sensed: np.ndarray, width: int, height: int,
                         sources: Iterable[int]) -> np.ndarray:
    """:func:`bfs_to_sources` on flat arrays (``walls`` uint8, ``sensed`` bool), returning an int64 array: a
    breadth-first search from a virtual cell whose edges lead to every source, over the reversed edges."""
    n = width * height
    lib = _kernels()
    if lib is not None:
        w, s = _bytes_of(walls, n), _bytes_of(sensed, n)
        if isinstance(sources, np.ndarray):
            cells = sources if sources.dtype == np.int64 and sources.flags.c_contiguous else \
                np.ascontiguousarray(sources, dtype=np.int64) if sources.dtype.kind in "iu" else None
            ptr, k = (cells.ctypes.data, cells.size) if cells is not None and cells.ndim == 1 else (None, -1)
        else:
            cells = _cells_of(sources)
            ptr, k = cells.buffer_info() if cells is not None else (None, -1)
        if w is not None and s is not None and k >= 0:
            dist = np.empty(n, dtype=np.int64)
            if not lib.to_sources(w, s, width, height, ptr, k, dist.ctypes.data, _scratch(n)[3]):
                return dist
    if np.count_nonzero(sensed) < PYTHON_BELOW:
        got = bfs_to_sources_reference(walls.tolist(), sensed.tolist(), width, height, np.asarray(
            list(sources) if not isinstance(sources, np.ndarray) else sources, dtype=np.int64).tolist())
        return np.array(got, dtype=np.int64)
    nb, ins = _grid(width, height)
    src = np.asarray(list(sources) if not isinstance(sources, np.ndarray) else sources, dtype=np.int64)
    if not src.size:
        return np.full(n, -1, dtype=np.int64)
    # Row c of the reversed graph: the neighbours p that may move into c (p sensed, no wall of p towards c).
    edge = ins & sensed[nb] & ((walls[nb] & _FACING) == 0)
    order, parent = _traverse(edge, nb, n, src)
    depth = _depths(order, parent)[:n]
    return np.where(depth > 0, depth - 1, -1)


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
        self._legal_a = np.zeros((4, n), dtype=bool)  # action-major: the legal pairs' list needs no copy
        self.legal = self._legal_a.T
        self._nxt_a = self.nxt_all.T.ravel()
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
        li = np.flatnonzero(self._legal_a)
        self.li = li
        self.src_l = li % self.n
        self.nxt_l = self._nxt_a[li]
        return new, rows

    def pair(self, cell: int, action: int) -> int:
        """Position of the legal pair (cell, action) in ``li`` (it must be legal)."""
        return int(np.searchsorted(self.li, action * self.n + cell))
