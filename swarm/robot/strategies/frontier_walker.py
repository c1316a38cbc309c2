"""What the four literature baselines (nearest, utility, minpos, auction) share: walking to a chosen frontier
cell of the robot's own known map, and getting out of teammates' way.

A subclass says only which frontier cell it wants (:meth:`FrontierWalker.choose`), what it broadcasts
(:meth:`FrontierWalker.message`) and what it reads from teammates (:meth:`FrontierWalker.receive`). The rest is
the same for all four, so they differ only in the rule their paper gives:

* **Frontier cells**: the unexplored cells (explored = by itself or by a teammate it heard) that a breadth-first
  search from its cell reaches over known-open edges (:func:`swarm.robot.search.bfs_flat`: edges leave only
  sensed cells, so an unsensed cell may be entered, never planned through).
* **Move**: the first move of a shortest known path to the chosen cell; stay if no frontier is reachable.
* **Traffic** (the world refuses a move into a cell another robot holds or wins; none of the four papers has
  this problem in the same form, since their robots plan around each other with a local planner): the search
  keeps out of the cells of teammates heard this tick within ``near`` (Manhattan) and of every cell a move into
  was refused in the last ``avoid_ticks`` ticks; if that leaves no frontier, the robot aims past them but waits
  rather than walk into them. After more than ``escape_after`` ticks in a row without a successful move, or
  ``patience`` ticks without getting closer to its target (two robots taking turns to block each other), it
  drops the target and makes one random open move from its own seeded stream; a robot with nothing to do and a
  teammate next to it steps aside the same way, so an idle robot never plugs a corridor. These are the rules of
  ``frontier-v1`` (swarm.robot.strategies.frontier), with its defaults, so traffic handling is not what tells
  the baselines apart.
* **Heterogeneous teams** (swarm.team): on a tick its speed period does not let it move the robot only settles
  its last move and broadcasts (:meth:`FrontierWalker.hold`); announced path costs are in ticks (moves times the
  speed period, :meth:`FrontierWalker.eta`).

Moves come only from the search over known-open edges or :meth:`KnownMap.open_moves`, so a robot never asks to
move through a known wall.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm.grid import BROADCAST, STAY, move_target
from swarm.robot.frontier_ball import CompiledBall, FrontierBall, compiled
from swarm.robot.frontier_ball import ball as search_ball
from swarm.robot.frontier_ball import distances
from swarm.robot import search
from swarm.robot.intent import IntentMixin, share_intent_param, yields_to
from swarm.robot.search import FifoSearch, bfs_flat, flat_map, random_open_move
from swarm.robot.strategy import COMM, SHARE_WALLS, Outgoing, Param, Strategy

#: The traffic parameters every baseline declares (frontier-v1's names, bounds and defaults).
TRAFFIC = {
    "share_walls": SHARE_WALLS,
    "near": Param(int, 1, "teammates heard this tick within this Manhattan distance are planning obstacles",
                  lo=0, hi=1000),
    "avoid_ticks": Param(int, 3, "a cell a move into was refused is avoided for this many ticks",
                         lo=1, hi=1000),
    "escape_after": Param(int, 3, "ticks without a successful move after which a random open move is made",
                          lo=1, hi=1000),
    "patience": Param(int, 8, "ticks without getting closer to the target after which it is dropped",
                      lo=1, hi=100000),
    **COMM,
    # Off for the walkers whose papers send no target (nearest, minpos); utility and auction turn it on.
    "share_intent": share_intent_param(False),
}


class FrontierWalker(IntentMixin, Strategy):
    """Walks to the frontier cell :meth:`choose` picks; not a built-in by itself (no id of its own)."""

    #: Whether :meth:`choose` returns ``current`` whenever it is given one (the search then stops at it).
    keeps_current = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.params
        self._near, self._avoid_ticks = p["near"], p["avoid_ticks"]
        self._escape_after, self._patience = p["escape_after"], p["patience"]
        self.target: tuple[int, int] | None = None
        self._pending: tuple[tuple[int, int], tuple[int, int]] | None = None  # (from, to) of last move
        self._stuck = 0  # consecutive ticks with a target but no successful move
        self._refused_until: dict[int, int] = {}  # flat cell -> last tick it is avoided after a refusal
        self._best: tuple[int | None, int, int] = (None, 0, 0)  # (target, lowest cost seen, tick seen)
        self._flat: tuple[list[int], list[bool]] | None = ([], [])  # None: not made yet this tick
        self._dist_cache: dict[tuple[int, int], np.ndarray] = {}
        self._visited: list[bool] | None = []  # this tick's explored flags, flat (None: not made yet)

    # -- what a subclass provides -----------------------------------------------------------------------------
    def choose(self, dist: np.ndarray, frontier: np.ndarray, current: int | None) -> int | None:
        """The flat index of the frontier cell to head for, or None to stay.

        Args:
            dist: Geodesic distance (moves) from the robot to every flat cell on its known map, -1 unreached.
            frontier: Flat indices of the reachable unexplored cells (never empty), ascending.
            current: The current target if it is still an unexplored reachable cell, else None.
        """
        raise NotImplementedError

    def message(self, x: int, y: int, cost: int) -> Any:
        """The broadcast of this tick; ``cost`` is the path cost in moves to ``self.target`` (-1: none). The
        mark, with ``share_intent`` the target and its cost in ticks too (swarm.robot.intent)."""
        return self.announce(x, y, self.target, self.eta(cost) if cost >= 0 else -1)

    # -- helpers for subclasses ------------------------------------------------------------------------------
    @property
    def flat(self) -> tuple[list[int], list[bool]]:
        """The flat walls and sensed lists of this tick's map (for subclasses that search from teammates),
        made on first use in a tick (the compiled searches read the map's arrays instead)."""
        if self._flat is None:
            self._flat = flat_map(self.map)
        return self._flat

    @flat.setter
    def flat(self, value: tuple[list[int], list[bool]]) -> None:
        self._flat = value

    def _ball(self, src: int, blocked=()) -> FrontierBall | CompiledBall:
        """This tick's search from ``src`` around ``blocked`` (:func:`swarm.robot.frontier_ball.ball`)."""
        if not compiled():  # the Python search: this tick's lists, made once
            if self._visited is None:
                self._visited = self.map.visited.ravel().tolist()
            return search_ball(self.map, src, blocked, self.flat, self._visited)
        return search_ball(self.map, src, blocked)

    def recent_teammates(self, ticks: int) -> dict[int, int]:
        """Teammates heard within the last ``ticks`` ticks -> the flat index of the cell they were heard in."""
        W = self.map.width
        return {j: ty * W + tx for j, (tx, ty, heard) in sorted(self.teammates.items())
                if self.t - heard <= ticks}

    def distances_from(self, cell: int) -> np.ndarray:
        """Geodesic distances (moves) from flat ``cell`` to every cell on this robot's known map (-1: not
        reached), for a teammate standing there: the paths it could try if it knew what this robot knows.
        Cached for the tick (a decide may search twice)."""
        key = (self.t, cell)
        cache = self._dist_cache
        if key not in cache:
            if cache and next(iter(cache))[0] != self.t:
                cache.clear()
            m = self.map
            got = distances(m, cell)  # in C (breadth-first distances are unique: any search's)
            if got is not None:
                cache[key] = got
            elif np.count_nonzero(m.sensed) < search.PYTHON_BELOW:
                walls, sensed = self.flat
                cache[key] = np.asarray(bfs_flat(walls, sensed, m.width, m.height, cell)[0], dtype=np.int64)
            else:  # csgraph on the map's own arrays (bfs_flat would convert this tick's lists back)
                cache[key] = search.bfs(*search.flat_arrays(m), m.width, m.height, cell)[0]
        return cache[key]

    # -- the shared walk --------------------------------------------------------------------------------------
    def eta(self, cost: int) -> int:
        """Ticks to walk ``cost`` moves at its speed period (the cost itself for the default robot)."""
        return cost * self.me.speed

    def _settle(self, here: tuple[int, int]) -> None:
        if self._pending is None:
            return
        src, dst = self._pending
        self._pending = None
        if here == dst:
            self._stuck = 0
        elif here == src:
            self._refused_until[dst[1] * self.map.width + dst[0]] = self.t + self._avoid_ticks - 1

    def _pick(self, dist: list[int]) -> int | None:
        d = np.asarray(dist, dtype=np.int64)
        frontier = np.flatnonzero((d > 0) & ~self.map.visited.ravel())
        if frontier.size == 0:
            return None
        current = None
        if self.target is not None:
            c = self.target[1] * self.map.width + self.target[0]
            if d[c] > 0 and not self.map.visited[self.target[1], self.target[0]]:
                current = c
        return self.choose(d, frontier, current)

    def choose_in(self, ball: FrontierBall, current: int | None) -> int | None:
        """:meth:`choose` on the search ``ball`` from the robot's cell, which it may grow only as far as the
        answer needs (a subclass whose rule is fixed by the nearer layers overrides it; the tests hold each
        one to :meth:`choose` on the full search). Default: the full search."""
        dist, _ = ball.complete()
        d = np.asarray(dist, dtype=np.int64)
        frontier = np.flatnonzero((d > 0) & ~self.map.visited.ravel())
        if frontier.size == 0:
            return None
        return self.choose(d, frontier, current)

    def _pick_in(self, ball: FrontierBall) -> int | None:
        """:meth:`_pick` on the search ``ball``: the current target if it is still an unexplored cell the
        search reaches, then :meth:`choose_in`."""
        current = None
        if self.target is not None:
            c = self.target[1] * self.map.width + self.target[0]
            if not self.map.visited[self.target[1], self.target[0]] and ball.reach(c) > 0:
                current = c
        return self.choose_in(ball, current)

    def _search(self, src: int, avoid: set[int]) -> tuple[int | None, list[int], list[int]]:
        """The choice, the distances and the first moves of this tick's search from ``src`` around
        ``avoid`` (the lists are the full search's wherever the choice needed them, its cell included). A
        strategy that keeps a reachable unexplored target (``keeps_current``) needs only that target's
        distance and first move: the search stops there."""
        m = self.map
        W, H = m.width, m.height
        ball = self._ball(src, avoid)
        reached = False
        if self.keeps_current and self.target is not None and not m.visited[self.target[1], self.target[0]]:
            c = self.target[1] * W + self.target[0]
            # A kept target a teammate now claims (share_intent) may be given up by choose(): the rule runs.
            if ball.reach(c) > 0 and not yields_to(self, self.claims(), c):
                return c, ball.dist, ball.first
            reached = True
        if type(self).choose_in is FrontierWalker.choose_in:  # the rule needs the full search
            if isinstance(ball, CompiledBall) or reached and np.count_nonzero(m.sensed) < search.PYTHON_BELOW:
                dist, first = ball.complete()  # in C, or on small maps to finish what the stop began
            else:
                walls, sensed = self.flat
                dist, first = bfs_flat(walls, sensed, W, H, src, avoid)  # csgraph on large maps
            return self._pick(dist), dist, first
        return self._pick_in(ball), ball.dist, ball.first

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        m = self.map
        W, H = m.width, m.height
        here = (x, y)
        self._settle(here)
        self._flat = self._visited = None  # made on first use (the compiled searches need neither)
        src = y * W + x
        near = self._near
        x0, x1, y0, y1 = x - near, x + near, y - near, y + near  # the box first: most teammates are far
        occupied = {ty * W + tx for tx, ty, heard in self.teammates.values()
                    if x0 <= tx <= x1 and y0 <= ty <= y1 and heard == t and abs(tx - x) + abs(ty - y) <= near}
        self._refused_until = {c: u for c, u in self._refused_until.items() if u >= t}
        avoid = occupied | set(self._refused_until)
        avoid.discard(src)
        choice, dist, first = self._search(src, avoid)
        move = STAY
        if choice is None and avoid:
            # Everything left lies behind a teammate or the refused cell: aim there, but wait for the way.
            choice, dist, first = self._search(src, set())
            if choice is not None:
                nx, ny = move_target(x, y, int(first[choice]))
                if ny * W + nx not in avoid:
                    move = int(first[choice])
        elif choice is not None:
            move = int(first[choice])
        if choice is not None:
            self.target = (choice % W, choice // W)
            cost = int(dist[choice])
            self._stuck += 1  # reset by _settle next tick if the move happens
            target, best, since = self._best
            if target != choice or cost < best:
                self._best = (choice, cost, t)
            elif t - since >= self._patience:
                # No step closer for `patience` ticks (two robots taking turns to block each other): give the
                # target up and step aside.
                self._best = (None, 0, t)
                self.target = None
                cost = -1
                self._stuck = self._escape_after + 1
        else:
            self.target, cost = None, -1
            self._stuck = 0
            if occupied:  # nothing to do here: get out of a teammate's way
                move = random_open_move(self, x, y)
        if self._stuck > self._escape_after:
            self._stuck = 0
            move = random_open_move(self, x, y)
        if move != STAY:
            self._pending = (here, move_target(x, y, move))
        return move, [(BROADCAST, self.message(x, y, cost))]

    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: settle last tick's move, broadcast with the current
        target's cost from here, stay. No target is chosen and no stuck or patience count advances."""
        self._settle((x, y))
        cost = -1
        if self.target is not None:
            m = self.map
            W = m.width
            walls, sensed = self.flat = flat_map(m)
            c = self.target[1] * W + self.target[0]
            if not m.visited[self.target[1], self.target[0]]:
                d = FifoSearch(walls, sensed, W, m.height, y * W + x).reach(c)  # only as far as the target
                if d > 0:
                    cost = d
        return STAY, [(BROADCAST, self.message(x, y, cost))]


class TargetAnnouncer(FrontierWalker):
    """A walker whose method announces its target (utility, auction): ``share_intent`` on by default, so the
    broadcast is ``[x, y, walls, target x, target y, cost]`` (``-1, -1, -1`` without a target; no walls with
    ``share_walls`` false), the message of frontier-v1, and teammates' announcements land in ``self.targets``
    (swarm.robot.intent). ``share_intent=false`` is the ablation: the mark only, no teammate's target known."""

    PARAMS = {**TRAFFIC, "share_intent": share_intent_param(True)}
