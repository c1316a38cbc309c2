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
"""

from __future__ import annotations

from swarm.grid import BROADCAST, STAY, move_target
from swarm.robot.frontier_ball import nearest_unexplored
from swarm.robot.intent import yields_to
from swarm.robot.knowledge import ORDER_WNES
from swarm.robot.search import GoalField, bfs_flat, flat_bytes, flat_map, nearest_unvisited, random_open_move
from swarm.robot.strategies.dfs import DFS
from swarm.robot.strategy import Outgoing, Param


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
        self._settle3((x, y))
        return STAY, [(BROADCAST, self.announce(x, y, *self.heading))]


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
