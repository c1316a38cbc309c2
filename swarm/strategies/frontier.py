"""``frontier-v1``: coordinated frontier exploration after Burgard, Moors, Stachniss, Schneider 2005.

W. Burgard, M. Moors, C. Stachniss, F. Schneider, "Coordinated multi-robot exploration", IEEE Transactions on
Robotics 21(3), 2005. The paper does not compare with it; it is the strong classical baseline.

What each robot does every tick, on its own :class:`~swarm.knowledge.KnownMap` only:

1. **Frontier cells**: cells it knows to be reachable but not yet explored by anyone it heard, i.e. every
   unexplored cell that a breadth-first search from its cell reaches over sensed cells (an unsensed cell may be
   entered, never planned through, as in :meth:`KnownMap.bfs`). Teammates' messages carry the walls of their
   cells, so cells a teammate explored are sensed and can be planned through.
2. **Cost** ``V(f)``: the geodesic BFS distance (in moves) from the robot to ``f`` on the known map.
3. **Utility** ``U(f) = 1 - sum_j P(|f - t_j|)`` where ``t_j`` is the target teammate ``j`` last announced,
   ``|.|`` the Manhattan distance and ``P(d) = max(0, 1 - d / DISCOUNT_RADIUS)`` (Burgard's utility reduction by
   the probability that the region around an assigned target gets explored by its robot; beyond the walls it
   has not seen yet a robot cannot know geodesic distances, hence Manhattan). ``U`` may go negative.
4. **Target**: ``argmax_f U(f) - BETA * V(f)`` (Burgard's trade-off of utility against cost), with a small bonus
   ``STICKY`` for the current target so a robot does not flip between equal targets; ties go to the lower
   flat index ``y * W + x``.
5. **Move**: the first move of a shortest known path to the target; stay if no frontier is reachable.

**Coordination** (Burgard's assignment is a sequential greedy loop over the robots; this is its decentralised
form): a teammate's target discounts utilities only if the teammate was heard within the last ``RECENT_TICKS``
ticks (the connected sub-team) and it has the better claim on that target: its announced path cost is lower
than this robot's own BFS distance to that target (ties: lower robot id wins). The robot with the worse claim
re-targets; the other keeps its target, so two robots never keep swapping.

**Refused moves** (another robot holds or wins the cell): the next tick plans with the refused cell blocked, so
the robot takes another route or another frontier if one exists, otherwise it waits; after ``ESCAPE_AFTER``
refusals in a row it makes a random open move (its own seeded stream), which breaks head-on deadlocks in
corridors. It never asks to move through a known wall: moves come from BFS over known-open edges.

**Message** (one broadcast per tick, msgpack list of 6 ints, 7 to 10 bytes on 16x16 mazes, 2-5 bytes more for
coordinates/costs >= 128): ``[x, y, walls of the current cell, target x, target y, path cost to it]``; the target
is ``-1, -1, -1`` when the robot has none. Its size does not grow with the maze or the team.

The module also holds the small grid-search helpers the other strategies share (pure Python over flat lists:
one BFS over a 32x32 map costs well under a millisecond).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from swarm.knowledge import KnownMap
from swarm.strategy import BROADCAST, Outgoing, Strategy
from world.maze import DIRS, EAST, NORTH, SOUTH, STAY, WEST

# Wall bits per move, for the flat-list searches below.
_N, _E, _S, _W = DIRS[NORTH][2], DIRS[EAST][2], DIRS[SOUTH][2], DIRS[WEST][2]

#: Utility discount radius around a teammate's target, in cells (Manhattan).
DISCOUNT_RADIUS = 4
#: Cost weight: one move of path length is worth BETA of utility (utility is in [.., 1]).
BETA = 0.1
#: Bonus for keeping the current target (hysteresis).
STICKY = 0.15
#: A teammate counts as part of the connected sub-team if heard within this many ticks.
RECENT_TICKS = 10
#: Consecutive refused moves after which a random open move is made.
ESCAPE_AFTER = 3


# ---------------------------------------------------------------------------------------------------------
# Grid helpers shared by frontier, commrl and memory-greedy
# ---------------------------------------------------------------------------------------------------------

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


def move_target(x: int, y: int, move: int) -> tuple[int, int]:
    """The cell a move from (x, y) leads to (the cell itself for STAY)."""
    if move == STAY:
        return x, y
    dx, dy, _ = DIRS[move]
    return x + dx, y + dy


def parse_int(v: Any) -> int:
    """A message field that must be a plain int (bool and float are rejected)."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"expected an int, got {type(v).__name__}")
    return v


class Frontier(Strategy):
    """Coordinated frontier exploration (Burgard et al. 2005) on the robot's own known map."""

    id = "frontier-v1"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.targets: dict[int, tuple[int, int, int, int]] = {}  # robot -> (tx, ty, cost, tick heard)
        self.target: tuple[int, int] | None = None
        self._pending: tuple[tuple[int, int], tuple[int, int]] | None = None  # (from, to) of last move
        self._refused = 0
        self._blocked: int | None = None  # flat cell refused last tick

    def receive(self, src: int, msg: Any) -> None:
        if not isinstance(msg, list | tuple) or len(msg) != 6:
            raise ValueError("frontier message must be a list of 6 ints")
        x, y, walls, tx, ty, cost = (parse_int(v) for v in msg)
        if not self.map.inside(x, y) or not 0 <= walls <= 15:
            raise ValueError("bad cell or walls")
        has_target = (tx, ty) != (-1, -1)
        if has_target and (not self.map.inside(tx, ty) or cost < 0):
            raise ValueError("bad target")
        self.map.mark(x, y)
        self.map.sense(x, y, walls)
        self.teammates[src] = (x, y, self.t)
        if has_target:
            self.targets[src] = (tx, ty, cost, self.t)
        else:
            self.targets.pop(src, None)

    def _settle(self, here: tuple[int, int]) -> None:
        self._blocked = None
        if self._pending is None:
            return
        src, dst = self._pending
        self._pending = None
        if here == dst:
            self._refused = 0
        elif here == src:
            self._refused += 1
            self._blocked = dst[1] * self.map.width + dst[0]

    def _choose(self, x: int, y: int, dist: list[int]) -> int | None:
        """The flat index of the chosen frontier cell, or None."""
        m = self.map
        W, H = m.width, m.height
        d = np.asarray(dist, dtype=np.int64)
        frontier = np.flatnonzero((d > 0) & ~m.visited.ravel())
        if frontier.size == 0:
            return None
        fx, fy = frontier % W, frontier // W
        utility = np.ones(frontier.size)
        me = self.robot_id
        for j, (tx, ty, cost, heard) in self.targets.items():
            if self.t - heard > RECENT_TICKS:
                continue
            mine = dist[ty * W + tx]
            if mine >= 0 and (mine < cost or (mine == cost and me < j)):
                continue  # this robot has the better claim on that target: ignore the teammate's
            manhattan = np.abs(fx - tx) + np.abs(fy - ty)
            utility -= np.maximum(0.0, 1.0 - manhattan / DISCOUNT_RADIUS)
        score = utility - BETA * d[frontier]
        if self.target is not None:
            tflat = self.target[1] * W + self.target[0]
            score = score + np.where(frontier == tflat, STICKY, 0.0)
        return int(frontier[int(np.argmax(score))])  # argmax: first maximum, i.e. lowest flat index

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        m = self.map
        W, H = m.width, m.height
        here = (x, y)
        self._settle(here)
        walls, sensed = flat_map(m)
        src = y * W + x
        move = STAY
        choice = None
        if self._refused >= ESCAPE_AFTER:
            self._refused = 0
            avoid = None if self._blocked is None else (self._blocked % W, self._blocked // W)
            move = random_open_move(self, x, y, avoid)
        else:
            blocked = () if self._blocked is None else (self._blocked,)
            dist, first = bfs_flat(walls, sensed, W, H, src, blocked)
            choice = self._choose(x, y, dist)
            if choice is None and blocked:
                dist, first = bfs_flat(walls, sensed, W, H, src)
                choice = self._choose(x, y, dist)
                if choice is not None and first[choice] == _move_to(here, self._blocked, W):
                    choice_move = STAY  # the only way on is the refused cell: wait a tick for it to clear
                    self.target = (choice % W, choice // W)
                    return choice_move, [(BROADCAST, self._message(x, y, dist[choice]))]
            if choice is not None:
                move = first[choice]
        if choice is not None:
            self.target = (choice % W, choice // W)
            cost = dist[choice]
        else:
            self.target = None
            cost = -1
        if move != STAY:
            self._pending = (here, move_target(x, y, move))
        return move, [(BROADCAST, self._message(x, y, cost))]

    def _message(self, x: int, y: int, cost: int) -> list[int]:
        walls = int(self.map.walls[y, x])
        if self.target is None or cost < 0:
            return [x, y, walls, -1, -1, -1]
        return [x, y, walls, self.target[0], self.target[1], int(cost)]


def _move_to(here: tuple[int, int], flat: int | None, width: int) -> int:
    if flat is None:
        return -1
    tx, ty = flat % width, flat // width
    return {(0, -1): NORTH, (1, 0): EAST, (0, 1): SOUTH, (-1, 0): WEST}.get((tx - here[0], ty - here[1]), -1)
