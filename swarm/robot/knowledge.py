"""What one robot knows of the maze: walls it sensed, cells marked explored, where teammates were.

Only the robot's own sensing and received messages feed it; strategies plan on it, never on the true maze.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from swarm.grid import DIRS, EAST, NORTH, OPPOSITE_BIT, SOUTH, WEST

_STEPS = tuple(DIRS.values())  # (dx, dy, wall bit) of each move
#: Per walls value 0..15: (dx, dy, the neighbour's facing bit) of each side it has a wall on (_STEPS' order).
_WALL_SIDES = [tuple((dx, dy, OPPOSITE_BIT[bit]) for dx, dy, bit in _STEPS if w & bit) for w in range(16)]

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
        self._nb: tuple[np.ndarray, np.ndarray] | None = None
        self._side_list: list[list[tuple[int, int, int]]] | None = None
        self.shape_xy = np.array([width, height], dtype=np.uint64)  # bounds of x, y (vectorised checks)
        #: How many times :meth:`sense` changed the walls of a cell already sensed (only a false mark, or the
        #: robot's own sensing correcting one, does that): whoever remembers marks as merged starts again.
        self.resensed = 0
        #: The merge kernels' context of this map (swarm.robot.batch_merge._map_ctx).
        self._kernel_ptrs: tuple | None = None

    def __getstate__(self) -> dict:
        # A copy or a pickle has arrays of its own: the addresses taken for the kernels are not its.
        state = self.__dict__.copy()
        state["_kernel_ptrs"] = None
        return state

    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    def sense(self, x: int, y: int, walls: int) -> None:
        """Record the four walls of (x, y); the neighbours' facing walls follow."""
        known, sensed = self.walls, self.sensed
        if sensed.item(y, x) and known.item(y, x) != walls:
            self.resensed += 1
        known[y, x] = walls
        sensed[y, x] = True
        width, height = self.width, self.height
        # The walls' sides, N, E, S, W, with the facing bit of each (a table per value: no test per side).
        sides = _WALL_SIDES[walls] if 0 <= walls < 16 else \
            [(dx, dy, OPPOSITE_BIT[bit]) for dx, dy, bit in _STEPS if walls & bit]
        for dx, dy, back in sides:
            nx, ny = x + dx, y + dy
            if 0 <= nx < width and 0 <= ny < height:
                facing = known.item(ny, nx)
                if not facing & back:  # (already there: nothing changes)
                    if sensed.item(ny, nx):
                        self.resensed += 1
                    known[ny, nx] = facing | back

    def mark(self, x: int, y: int, own: bool = False) -> None:
        if 0 <= x < self.width and 0 <= y < self.height:  # (inside, inlined: every tick marks)
            self.visited[y, x] = True
            if own:
                self.own[y, x] = True

    def can_move(self, x: int, y: int, move: int) -> bool:
        """True unless a known wall (or the border) blocks ``move`` from (x, y)."""
        dx, dy, bit = DIRS[move]
        # (inside, inlined, and the wall read as an int: the agent checks every move)
        return 0 <= x + dx < self.width and 0 <= y + dy < self.height and not self.walls.item(y, x) & bit

    def open_moves(self, x: int, y: int, order=ORDER_NESW) -> list[tuple[int, int, int]]:
        """(move, nx, ny) for every move not blocked by a known wall, in ``order`` (:meth:`can_move` of
        each, with the cell's walls read once)."""
        width, height = self.width, self.height
        if not (0 <= x < width and 0 <= y < height):  # (no caller asks; kept as can_move answers it)
            return [(m, x + DIRS[m][0], y + DIRS[m][1]) for m in order if self.can_move(x, y, m)]
        out = []
        walls = self.walls.item(y, x)
        for move in order:
            dx, dy, bit = DIRS[move]
            nx, ny = x + dx, y + dy
            if 0 <= nx < width and 0 <= ny < height and not walls & bit:
                out.append((move, nx, ny))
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

    def merge_marks(self, cells: np.ndarray, walls: np.ndarray) -> bool:
        """Teammates' explored marks of one tick in one vectorised step: flat cells (``y * W + x``, inside the
        map) and the walls each message gives (0..15, or -1: the mark carries no walls).

        Exactly what :meth:`sense` and :meth:`mark`, message by message in order, would leave, when the batch
        is consistent: no mark's walls differ from a cell this robot already sensed, two marks of one new cell
        agree, and every side a new cell's mark gives agrees with its sensed or newly marked neighbour's.
        Otherwise (only garbage or impostors' messages do that) it changes nothing and returns False: the
        caller merges one by one, where the order decides which message is rejected.
        """
        flat_walls, flat_sensed = self.walls.reshape(-1), self.sensed.reshape(-1)
        given = walls >= 0
        if given.all():
            c, w = cells, walls
        else:
            c, w = cells[given], walls[given]
        before = flat_sensed[c]
        if before.all():
            if (flat_walls[c] != w).any():
                return False  # contradicts what it sensed: one message of these is rejected
        else:
            if (flat_walls[c[before]] != w[before]).any():
                return False
            u, wu = c[~before], w[~before].astype(np.uint8)
            if u.size <= FEW_NEW:  # the usual tick: a few new cells, cheaper one by one than in numpy
                if not self._merge_few_new(u.tolist(), wu.tolist()):
                    return False
                self.visited.reshape(-1)[cells] = True
                return True
            after = flat_walls.copy()
            after[u] = wu
            if (after[u] != wu).any():
                return False  # two marks of one new cell disagree (the last one written shows it)
            known = flat_sensed.copy()
            known[u] = True
            nb, ins = self._neighbours()
            nb, ins = nb[u], ins[u]
            side = (wu[:, None] & _BITS) != 0  # a wall towards each neighbour
            facing = (after[nb] & _OPPOSITE) != 0  # the neighbour's wall towards the cell
            if (ins & known[nb] & (side != facing)).any():
                return False  # a side the neighbour's walls (sensed or newly marked) contradict
            # What sense() does: the walls, then the facing walls of the neighbours not sensed (an OR: its
            # order does not matter; known neighbours already show them, checked above).
            out = ins & side & ~known[nb]
            np.bitwise_or.at(flat_walls, nb[out], np.broadcast_to(_OPPOSITE, out.shape)[out])
            flat_walls[u] = wu
            flat_sensed[u] = True
        self.visited.reshape(-1)[cells] = True
        return True

    def merge_mark_list(self, cells: list[int], walls: list[int]) -> bool:
        """:meth:`merge_marks` of marks given as lists (a tick's few marks of cells not merged before): the
        same checks and changes, in Python unless more than ``FEW_NEW`` are of cells not sensed yet."""
        flat_walls, flat_sensed = self.walls.reshape(-1), self.sensed.reshape(-1)
        new_c: list[int] = []
        new_w: list[int] = []
        for c, w in zip(cells, walls):
            if w >= 0:
                if flat_sensed.item(c):
                    if flat_walls.item(c) != w:
                        return False  # contradicts what it sensed: one message of these is rejected
                else:
                    new_c.append(c)
                    new_w.append(w)
        if len(new_c) > FEW_NEW:
            return self.merge_marks(np.array(cells, dtype=np.int64), np.array(walls, dtype=np.int64))
        if new_c and not self._merge_few_new(new_c, new_w):
            return False
        flat_visited = self.visited.reshape(-1)
        for c in cells:
            flat_visited[c] = True
        return True

    def _merge_few_new(self, cells: list[int], walls: list[int]) -> bool:
        """:meth:`merge_marks`' step for the marks of cells not sensed yet, one cell at a time in Python. The
        same checks, all made before anything changes, and the same changes: marks of one new cell agree,
        every side of a new cell agrees with a sensed or newly marked neighbour; then the walls, and the
        facing walls of the neighbours not known."""
        new: dict[int, int] = {}
        for c, w in zip(cells, walls):
            if new.setdefault(c, w) != w:
                return False  # two marks of one new cell disagree
        flat_walls, flat_sensed = self.walls.reshape(-1), self.sensed.reshape(-1)
        sides = self._sides()
        out: list[tuple[int, int]] = []  # (neighbour not known, its wall facing a new cell's wall)
        for c, w in new.items():
            for p, bit, back in sides[c]:
                side = w & bit
                if p in new:
                    if (new[p] & back != 0) != (side != 0):
                        return False
                elif flat_sensed.item(p):
                    if (flat_walls.item(p) & back != 0) != (side != 0):
                        return False
                elif side:
                    out.append((p, back))
        for p, back in out:
            flat_walls[p] = flat_walls.item(p) | back
        for c, w in new.items():
            flat_walls[c] = w
            flat_sensed[c] = True
        return True

    def _sides(self) -> list[list[tuple[int, int, int]]]:
        """Per flat cell, (neighbour, the wall bit towards it, the neighbour's bit facing back) for each
        neighbour on the map, N, E, S, W (cached per map size and shared, read only: the simulator's robots
        would each spend tens of ms building the same lists on a 64 x 64 map)."""
        if self._side_list is None:
            key = (self.width, self.height)
            if key not in _SIDES:
                nb, ins = self._neighbours()
                bits, back = _BITS.tolist(), _OPPOSITE.tolist()
                _SIDES[key] = [[(p, bits[a], back[a]) for a, (p, i) in enumerate(zip(row, inside)) if i]
                               for row, inside in zip(nb.tolist(), ins.tolist())]
            self._side_list = _SIDES[key]
        return self._side_list

    def _neighbours(self) -> tuple[np.ndarray, np.ndarray]:
        """Per flat cell, the flat cell to its N, E, S, W and whether that one is on the map (cached per map
        size and shared: read-only arrays)."""
        if self._nb is None:
            W, H = self.width, self.height
            if (W, H) not in _NEIGHBOURS:
                idx = np.arange(W * H)
                ys, xs = np.divmod(idx, W)
                ins = np.stack([ys > 0, xs < W - 1, ys < H - 1, xs > 0], axis=1)
                nb = np.where(ins, idx[:, None] + np.array([-W, 1, W, -1]), idx[:, None])
                nb.flags.writeable = ins.flags.writeable = False
                _NEIGHBOURS[(W, H)] = (nb, ins)
            self._nb = _NEIGHBOURS[(W, H)]
        return self._nb


_SIDES: dict[tuple[int, int], list[list[tuple[int, int, int]]]] = {}
_NEIGHBOURS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


#: Up to this many marks of new cells in one tick are merged one by one in Python (KnownMap._merge_few_new):
#: 63 marks of which 3 are new took 69 us in numpy and 35 one by one; 10 new, 73 and 49 (docs/performance.md).
FEW_NEW = 16
_BITS = np.array([1, 2, 4, 8], dtype=np.uint8)  # N, E, S, W
_OPPOSITE = np.array([4, 8, 1, 2], dtype=np.uint8)  # the neighbour's wall facing back
