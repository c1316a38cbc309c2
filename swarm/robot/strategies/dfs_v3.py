"""``dfs-v3``: the reference code's multi-robot DFS, with backtracking that cannot get stuck.

``dfs-v2`` (swarm.robot.strategies.dfs) can stop before the maze is covered, seen on generated mazes at 5%
loss and more (tests/test_finishes.py): two robots backtracking towards each other in a one-cell-wide
corridor refuse each other's move every tick (the world allows no swaps, and in a dead end the random side step
finds no other open cell), and a robot whose stack is empty stays where it is although it knows unvisited
cells (under loss, cells whose explored marks it never received, or cells reached only through a teammate's
broadcast walls). ``dfs-v3`` keeps the depth-first rule and replaces only the backtracking:

1. **Forward** (as dfs-v2): the first open, unexplored neighbour in the order left, up, right, down (west,
   north, east, south); a forward move refused ``skip_after`` times in a row skips that neighbour for now.
2. **Backtrack**: with no such neighbour, walk the first move of a shortest known path (breadth-first search
   over known-open edges, swarm.robot.search.bfs_flat) to the nearest unexplored cell it knows, ties to the
   lower flat index ``y * W + x``; that goal is kept while it is unexplored and reachable (re-choosing every
   tick lets two neighbours swing back and forth together), and dropped for one random open move after
   ``patience`` ticks without getting closer to it. Alone in a perfect maze this is the walk back along the
   DFS stack to the deepest branching cell with an unexplored neighbour; it also leaves a start whose stack
   is empty, and it takes a shorter way back when the maze has loops.
3. **Traffic**: the search keeps out of the cells of teammates heard this tick next to it (Manhattan 1) and of
   a cell a move into was refused in the last ``avoid_ticks`` ticks; if the nearest unexplored cell lies only
   behind them, it waits; after ``escape_after`` refused or waiting ticks in a row, one random open move from its
   own seeded stream (the side step of dfs-v2; the search then finds the way round or back). A robot with
   nothing left to explore and a teammate next to it steps aside the same way, so it never plugs a corridor.

No stack is kept: the nearest unexplored cell is what the stack's top was a stand-in for.

**Message** (as dfs-v2): ``[x, y, walls]`` each tick, 4 bytes of msgpack (``[x, y]``, 3 bytes, with
``share_walls`` false). The walls now matter: the backtracking search plans through cells teammates
explored.

Parameters (``PARAMS``): ``share_walls`` true, ``skip_after`` 2, ``escape_after`` 3 (dfs-v2's values),
``avoid_ticks`` 3, ``patience`` 8 (frontier-v1's).

``share_intent`` (default false; swarm.robot.intent): the message carries the target, the neighbour a forward
move enters or the backtracking goal (its path cost in ticks), 7 bytes; a receiver's forward move prefers an
unclaimed neighbour, and its backtracking goal is the nearest unexplored cell no teammate of lower id claims
(a held goal so claimed is given up).

**Compiled** (the same bits): with the C kernels on and ``share_intent`` off, a tick is one call of
swarm.robot.kernels_goal_c (settling, forward move, avoided cells, the kept goal's field and search,
progress), its state in a ctx array instead of the attributes; the Python code below is the reference and
the fallback (``MAZESWARM_KERNELS=0``; tests/test_goal_kernels.py compares both).
"""

from __future__ import annotations

import numpy as np

from swarm.grid import BROADCAST, STAY, move_target
from swarm.robot import kernels, kernels_goal_c
from swarm.robot.frontier_ball import nearest_unexplored
from swarm.robot.intent import yields_to
from swarm.robot.knowledge import ORDER_WNES
from swarm.robot.search import GoalField, bfs_flat, flat_bytes, flat_map, nearest_unvisited, random_open_move
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategy import Outgoing, Param, Strategy


class DFSv3(DFS):
    """Depth-first forward moves; backtracking by shortest path to the nearest unexplored cell."""

    id = "dfs-v3"
    PARAMS = {
        **DFS.PARAMS,
        "avoid_ticks": Param(int, 3, "a cell a move into was refused is avoided for this many ticks",
                             lo=1, hi=1000),
        "patience": Param(int, 8, "ticks without getting closer to the backtracking goal before it is dropped",
                          lo=1, hi=100000),
    }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._move: tuple[tuple[int, int], tuple[int, int], bool] | None = None  # (from, to, forward)
        self._blocked = 0  # ticks in a row it wanted to move and did not (refused or waiting)
        self._refused_until: dict[int, int] = {}  # flat cell -> last tick it is avoided after a refusal
        self._goal: int | None = None  # the unexplored cell it backtracks to (flat index)
        self._progress = (0, 0)  # (least distance to the goal seen, tick it was seen)
        self._field: GoalField | None = None  # distances to the kept goal, kept while the map grows
        #: The compiled decision's state (_Compiled; False: this strategy takes the Python path; None: not
        #: chosen yet, on its first tick). While it is on, the attributes above are not kept: it holds them.
        self._c: _Compiled | bool | None = None

    def _settle3(self, here: tuple[int, int]) -> None:
        if self._move is None:
            return
        src, dst, forward = self._move
        self._move = None
        if here == dst:
            self._blocked = 0
            self._refused = 0
            self._avoid.clear()
            return
        self._blocked += 1
        if here == src:
            W = self.map.width
            self._refused_until[dst[1] * W + dst[0]] = self.t + self.params["avoid_ticks"] - 1
            if forward:
                self._refused += 1
                if self._refused >= self.params["skip_after"]:
                    self._avoid.add(dst)

    def _go(self, here: tuple[int, int], move: int, forward: bool = False) -> int:
        if move != STAY:
            self._move = (here, move_target(here[0], here[1], move), forward)
        return move

    def _compiled(self) -> _Compiled | bool:
        """The compiled decision's state, made on the first tick if it can run here: the kernels on, its own
        search (``goal_fields``), no claims (``share_intent`` off), and the methods it stands in for not
        overridden; else False (the Python path, for good)."""
        if self._c is None:
            cls = type(self)
            lib = kernels._lib if kernels._tried else kernels.load()
            ok = (lib is not None and self.goal_fields and not self.share_intent
                  and cls._backtrack is DFSv3._backtrack and cls._settle3 is DFSv3._settle3
                  and cls._go is DFSv3._go and cls._decide is DFSv3._decide and cls.decide is DFSv3.decide
                  and cls.claims is DFS.claims)
            self._c = _Compiled(lib, self) if ok else False
            if self._c is not False and not self._c.ok:
                self._c = False
        return self._c

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        c = self._c if self._c is not None else self._compiled()
        if c is not False:
            got = c.decide(self, t, x, y)
            if got is not None:
                return got
            self._c = False  # (a cell off the map: the Python path, which fails or wraps as before)
        return DFS.decide(self, t, x, y)

    def _decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        here = (x, y)
        self._settle3(here)
        out: Outgoing = [(BROADCAST, self.cell_message(x, y))]
        m = self.map
        if self._blocked > self.params["escape_after"]:
            self._blocked = 0
            return self._go(here, random_open_move(self, x, y)), out
        W, H = m.width, m.height
        visited = m.visited.tobytes()
        forward = [(move, nx, ny) for move, nx, ny in m.open_moves(x, y, ORDER_WNES)
                   if not visited[ny * W + nx] and (nx, ny) not in self._avoid]
        if forward:
            # share_intent: the first neighbour no teammate claims (the first in the order without it).
            move, nx, ny = self.first_unclaimed(forward)
            self._goal = None
            self.heading = ((nx, ny), self.me.speed)
            return self._go(here, move, forward=True), out
        walls, sensed = flat_bytes(m)
        src = y * W + x
        # Teammates heard this tick next to it (on one of the four neighbours; the box first: most are far).
        x0, x1, y0, y1 = x - 1, x + 1, y - 1, y + 1
        near = {ty * W + tx for tx, ty, heard in self.teammates.values()
                if x0 <= tx <= x1 and y0 <= ty <= y1 and heard == t and abs(tx - x) + abs(ty - y) == 1}
        if self._refused_until:
            self._refused_until = {c: u for c, u in self._refused_until.items() if u >= t}
        avoid = (near | set(self._refused_until)) - {src}
        claims = self.claims()  # share_intent: teammates' targets (empty without it)
        if claims and not self.goal_fields:  # the rule as first written: one full search
            dist, first = bfs_flat(*flat_map(m), W, H, src, avoid)
            goal = self._goal
            if goal is None or visited[goal] or dist[goal] <= 0 or yields_to(self, claims, goal):
                goal = _nearest_unexplored(dist, visited, claims)
            to_goal, move = (dist[goal], first[goal]) if goal is not None else (-1, 0)
        elif claims:
            # The same rule without the full search: claimed cells count as explored (a claimed kept goal is
            # given up, and the nearest unexplored cell is the nearest unclaimed one), and with no unclaimed
            # one reachable, the nearest unexplored cell.
            free = bytearray(visited)
            for c in claims:
                if 0 <= c < len(free):
                    free[c] = 1
            goal, to_goal, move = self._backtrack(walls, sensed, bytes(free), src, avoid)
            if goal is None:
                goal, to_goal, move = nearest_unvisited(walls, sensed, visited, W, H, src, avoid)
        else:
            # The goal kept if it is still unexplored and reachable, else the nearest unexplored cell: a search
            # that stops there (the same distances and first moves as the full bfs_flat of the rule above).
            goal, to_goal, move = self._backtrack(walls, sensed, visited, src, avoid, own=True)
        if goal is not None:
            best, since = self._progress if self._goal == goal else (to_goal, t)
            if to_goal < best:
                best, since = to_goal, t
            if t - since >= self.params["patience"]:
                # No step closer for `patience` ticks (two robots taking turns to block each other): drop the
                # goal and step aside.
                self._goal = None
                return self._go(here, random_open_move(self, x, y)), out
            self._goal, self._progress = goal, (best, since)
            self.heading = ((goal % W, goal // W), to_goal * self.me.speed)
            return self._go(here, move), out
        self._goal = None
        if avoid:
            if nearest_unvisited(walls, sensed, visited, W, H, src)[0] is not None:
                self._blocked += 1  # the way is behind a teammate or a refused cell: wait, count it
                return STAY, out
        self._blocked = 0
        self._avoid.clear()
        if near:  # nothing left to explore: get out of a teammate's way
            return self._go(here, random_open_move(self, x, y)), out
        return STAY, out

    #: Whether a kept goal's distances are kept from tick to tick (search.GoalField) instead of searched
    #: every tick; the same answers either way (tests/test_fast_walk.py plays episodes both ways).
    goal_fields = True

    def _backtrack(self, walls: bytes, sensed: bytes, visited: bytes, src: int, avoid: set[int],
                   own: bool = False) -> tuple[int | None, int, int]:
        """``nearest_unvisited(..., keep=self._goal)``: the kept goal's distance and first move from its
        GoalField while it is unexplored and the field can vouch for them, else the search (the compiled
        one when ``visited`` is the map's own explored flags, ``own``, and the kernels are on)."""
        m, keep = self.map, self._goal
        if keep is None or keep == src or visited[keep] or keep in avoid or not self.goal_fields:
            self._field = None  # a goal to choose (or none to keep): the search does it
        else:
            field = self._field
            if field is None or field.goal != keep or not field.update(walls, sensed) or field.dist[src] < 0:
                field = self._field = GoalField(walls, sensed, m.width, m.height, keep, src)
            got = field.answer(src, avoid)
            if got is not None:
                if got[0] > 0:
                    return keep, got[0], got[1]
                keep = None  # not reached while avoiding `avoid`: the search's nearest unexplored cell
        if own:
            got = nearest_unexplored(m, src, avoid, keep)
            if got is not None:
                return got
        return nearest_unvisited(walls, sensed, visited, m.width, m.height, src, avoid, keep=keep)

    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: settle last tick's move, say where it is, stay."""
        c = self._c if self._c is not None else self._compiled()
        if c is False or not c.settle(self, x, y):
            self._c = False
            self._settle3((x, y))
        return STAY, [(BROADCAST, self.announce(x, y, *self.heading))]

    def __getstate__(self) -> dict:
        # A copy or a pickle takes the Python path with the state the compiled one holds (its ctx holds the
        # addresses of this strategy's arrays, not the copy's).
        state = self.__dict__.copy()
        c = state.get("_c")
        if c is not None:
            if c is not False:
                state.update(c.export(self))
            state["_c"] = None
        return state


def _nearest_unexplored(dist: list[int], visited: list[bool], claims: dict[int, int] | None = None) -> int | None:
    """The flat index of the nearest reached unexplored cell (ties: lowest index), or None; with ``claims``
    (share_intent) the nearest no teammate claims, if there is one."""
    best, where = None, None
    for c, d in enumerate(dist):
        if d > 0 and not visited[c] and (best is None or d < best) and not (claims and c in claims):
            best, where = d, c
    if where is None and claims:
        return _nearest_unexplored(dist, visited)
    return where


class _Compiled:
    """dfs-v3's decision in C (swarm.robot.kernels_goal_c): its state in one ctx array, taken from the
    strategy's attributes when it is made and given back by :meth:`export`."""

    def __init__(self, lib, s: DFSv3) -> None:
        m = s.map
        W, H = m.width, m.height
        n = W * H
        self.ok = (m.walls.dtype == np.uint8 and m.sensed.dtype == np.bool_ and m.visited.dtype == np.bool_
                   and all(a.flags.c_contiguous and a.shape == (H, W)
                           for a in (m.walls, m.sensed, m.visited)))
        if not self.ok:
            return
        g = kernels_goal_c
        ctx = self.ctx = np.zeros(g.size(n), dtype=np.int64)
        self.arrays = (m, m.walls, m.sensed, m.visited)
        dist, first, queue = _scratch_of(n)
        p = s.params
        slot = g.SLOT
        for name, value in (("walls", kernels._ptr(m.walls)), ("sensed", kernels._ptr(m.sensed)),
                            ("visited", kernels._ptr(m.visited)), ("width", W), ("height", H), ("n", n),
                            ("skip_after", p["skip_after"]), ("escape_after", p["escape_after"]),
                            ("avoid_ticks", p["avoid_ticks"]), ("patience", p["patience"]),
                            ("dist", kernels._ptr(dist)), ("first", kernels._ptr(first)),
                            ("queue", kernels._ptr(queue))):
            ctx[slot[name]] = value
        self._scratch = (dist, first, queue)  # (held: the ctx has their addresses)
        self.n, self.width, self.height = n, W, H
        self.plain_message = type(s).cell_message is Strategy.cell_message
        self.share_walls = bool(s.params.get("share_walls", False))
        self._import(s)
        self.addr = kernels._ptr(ctx)
        self._decide, self._settle = lib.dfs3_decide, lib.dfs3_settle

    def _lists(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(until, refused list, avoid list, avoid flags) of the ctx: views."""
        n, base, ctx = self.n, kernels_goal_c.HEAD, self.ctx
        flags = ctx[base + 9 * n + 8:].view(np.uint8)[:n]
        return ctx[base:base + n], ctx[base + n:base + 2 * n], ctx[base + 2 * n:base + 3 * n], flags

    def _import(self, s: DFSv3) -> None:
        """The strategy's attributes into the ctx."""
        ctx, slot, W = self.ctx, kernels_goal_c.SLOT, self.width
        until, ref, avoid, flags = self._lists()
        until[:] = kernels_goal_c.NONE
        ctx[kernels_goal_c.detour_g(self.n)] = -1
        if s._move is not None:
            (sx, sy), (dx, dy), forward = s._move
            ctx[slot["has_move"]], ctx[slot["move_src"]] = 1, sy * W + sx
            ctx[slot["move_dst"]], ctx[slot["move_forward"]] = dy * W + dx, int(bool(forward))
        ctx[slot["blocked"]], ctx[slot["refused"]] = s._blocked, s._refused
        ctx[slot["goal"]] = -1 if s._goal is None else s._goal
        ctx[slot["field_goal"]] = -1  # (the field is made again when needed: the same answers)
        ctx[slot["best"]], ctx[slot["since"]] = s._progress
        cells = list(s._refused_until)
        ref[:len(cells)] = cells
        until[cells] = list(s._refused_until.values())
        ctx[slot["n_refused"]] = len(cells)
        marked = [y * W + x for x, y in s._avoid]
        avoid[:len(marked)] = marked
        flags[marked] = 1
        ctx[slot["n_avoid"]] = len(marked)

    def export(self, s: DFSv3) -> dict:
        """The state the ctx holds, as the strategy's attributes."""
        ctx, slot, W = self.ctx.tolist(), kernels_goal_c.SLOT, self.width
        until, ref, avoid, _ = self._lists()
        move = None
        if ctx[slot["has_move"]]:
            src, dst = ctx[slot["move_src"]], ctx[slot["move_dst"]]
            move = ((src % W, src // W), (dst % W, dst // W), bool(ctx[slot["move_forward"]]))
        cells = ref[:ctx[slot["n_refused"]]].tolist()
        goal = ctx[slot["goal"]]
        return {"_move": move, "_blocked": ctx[slot["blocked"]], "_refused": ctx[slot["refused"]],
                "_goal": None if goal < 0 else goal, "_progress": (ctx[slot["best"]], ctx[slot["since"]]),
                "_refused_until": dict(zip(cells, until[cells].tolist())),
                "_avoid": {(c % W, c // W) for c in avoid[:ctx[slot["n_avoid"]]].tolist()}, "_field": None}

    def settle(self, s: DFSv3, x: int, y: int) -> bool:
        """DFSv3._settle3 in C; False (nothing done, the state given back to the strategy) when it cannot."""
        m, walls, sensed, visited = self.arrays
        if not (0 <= x < self.width and 0 <= y < self.height and s.map is m and m.walls is walls
                and m.sensed is sensed and m.visited is visited):
            s.__dict__.update(self.export(s))
            return False
        self._settle(self.addr, y * self.width + x, s.t)
        return True

    def decide(self, s: DFSv3, t: int, x: int, y: int) -> tuple[int, Outgoing] | None:
        """DFSv3.decide in C (a random step in Python, from the strategy's stream); None (nothing done, the
        state given back to the strategy) when it cannot."""
        m, walls, sensed, visited = self.arrays
        W = self.width
        if not (s.map is m and m.walls is walls and m.sensed is sensed and m.visited is visited
                and 0 <= x < W and 0 <= y < self.height):
            s.__dict__.update(self.export(s))
            return None
        # Teammates heard this tick next to it (on one of the four neighbours; the box first: most are far),
        # as bits of their offsets (kernels_goal_c's dfs3_decide).
        x0, x1, y0, y1 = x - 1, x + 1, y - 1, y + 1
        near = sum({1 << (tx - x0 + 3 * (ty - y0)) for tx, ty, heard in s.teammates.values()
                    if x0 <= tx <= x1 and y0 <= ty <= y1 and heard == t and abs(tx - x) + abs(ty - y) == 1})
        if s.t == t:
            code = self._decide(self.addr, t, ((y * W + x) * 256 + near) * 2)
        else:
            self.ctx[_TNOW] = s.t
            code = self._decide(self.addr, t, ((y * W + x) * 256 + near) * 2 + 1)
        if code >= 0:
            if code & 384:
                cell, d = divmod(code >> 9, self.n + 1)
                s.heading = ((cell % W, cell // W), d * s.me.speed)
            else:
                s.heading = (None, -1)
            if self.plain_message:  # Strategy.cell_message, with the walls of its cell the call read
                return code & 7, [(BROADCAST, [x, y, (code >> 3) & 15] if self.share_walls else [x, y])]
            return code & 7, [(BROADCAST, s.cell_message(x, y))]
        s.heading = (None, -1)
        out: Outgoing = [(BROADCAST, s.cell_message(x, y))]
        if code == kernels_goal_c.RANDOM:
            move = random_open_move(s, x, y)
            if move != STAY:
                tx, ty = move_target(x, y, move)
                ctx = self.ctx
                ctx[_HAS_MOVE], ctx[_MOVE_SRC], ctx[_MOVE_DST], ctx[_MOVE_FWD] = 1, y * W + x, ty * W + tx, 0
            return move, out
        s.__dict__.update(self.export(s))
        return None


_TNOW = kernels_goal_c.SLOT["tnow"]
_HAS_MOVE, _MOVE_SRC = kernels_goal_c.SLOT["has_move"], kernels_goal_c.SLOT["move_src"]
_MOVE_DST, _MOVE_FWD = kernels_goal_c.SLOT["move_dst"], kernels_goal_c.SLOT["move_forward"]
_SCRATCH: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _scratch_of(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The searches' dist, first and queue (n int64 each), shared by the process's robots of one map size
    (a robot's searches run on one thread and finish within the call)."""
    got = _SCRATCH.get(n)
    if got is None:
        got = _SCRATCH[n] = tuple(np.empty(max(n, 1), dtype=np.int64) for _ in range(3))
    return got
