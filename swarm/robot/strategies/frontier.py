"""``frontier-v1``: coordinated frontier exploration after Burgard, Moors, Stachniss, Schneider 2005.

W. Burgard, M. Moors, C. Stachniss, F. Schneider, "Coordinated multi-robot exploration", IEEE Transactions on
Robotics 21(3), 2005. The paper under study does not compare with it; it is the strong classical baseline.

What each robot does every tick, on its own :class:`~swarm.robot.knowledge.KnownMap` only:

1. **Frontier cells**: the unexplored cells (explored = by itself or by a teammate it heard) that a
   breadth-first search from its cell reaches over known-open edges; edges leave only sensed cells, so an
   unsensed cell may be entered, never planned through (as :meth:`KnownMap.bfs`). Teammates' messages carry
   the walls of their cells, so cells a teammate explored can be planned through.
2. **Cost** ``V(f)``: the geodesic BFS distance (moves) from the robot to ``f`` on its known map.
3. **Utility** ``U(f) = 1 - sum_j P(|f - t_j|)`` over the targets ``t_j`` announced by the teammates heard
   within the last ``recent_ticks`` ticks (Burgard's coordination "only within a connected sub-team"), with
   ``|.|`` the Manhattan distance and ``P(d) = max(0, 1 - d / discount_radius)``: Burgard et al. lower a
   target's utility by the probability that it gets explored by the robot assigned nearby; with micromouse
   sensing (one cell) that is the chance the teammate's further exploration reaches it, taken as linear in the
   distance; beyond walls not yet seen a robot cannot know geodesic distances, hence Manhattan. ``U`` may go
   negative.
4. **Target**: ``argmax_f U(f) - beta * V(f)`` (Burgard's utility-minus-cost rule; ties to the lower flat
   index ``y * W + x``). Like Burgard et al., who assign a new target when a robot has reached its target, a
   robot keeps its target while it is still unexplored and reachable, unless it **yields**: a teammate heard
   within ``recent_ticks`` announces a target closer than ``conflict_radius`` (Manhattan) to its own and has
   priority, priority being the total order (announced path cost, robot id). Exactly one of two robots aiming
   at the same area gives way, so a pair cannot keep swapping targets (Burgard's sequential assignment is
   centralised; this is a decentralised stand-in).
5. **Move**: the first move of a shortest known path to the target; stay if no frontier is reachable.

**Traffic** (arbitration refuses moves into a cell another robot holds or wins): the BFS keeps out of the
cells of teammates heard this tick within ``near`` (Manhattan) and of every cell a move into was refused in
the last ``avoid_ticks`` ticks; if that leaves no frontier, the robot aims past them but waits rather than
walk into them. After more than ``escape_after`` ticks in a row without a successful move, or ``patience``
ticks without getting closer to its target (two robots taking turns to block each other), it drops the target
and makes one random open move from its own seeded stream. A robot with nothing to do that has a teammate next
to it steps aside the same way, so an idle robot never plugs a corridor. Moves come only from BFS over
known-open edges or :meth:`KnownMap.open_moves`, so it never asks to move through a known wall.

**Message** (one broadcast per tick): the msgpack list ``[x, y, walls of the current cell, target x, target y,
path cost to the target]`` (``-1, -1, -1`` when it has no target): 1 byte of list header plus 1 byte per
number below 128, 2 below 256, 3 below 65536, i.e. 7 bytes on 16x16 mazes unless a path cost reaches 128. It
does not grow with the team, and only logarithmically with the maze (through the numbers' width). With
``share_walls`` false the walls are left out: ``[x, y, target x, target y, cost]``, 6 bytes; cells teammates
explored are then marked but not sensed, so the BFS can enter them but not plan through them.

**Heterogeneous teams** (swarm.team): the announced cost, and the robot's own side of the priority order, are
in ticks, the path cost times the robot's speed period (``_eta``), so a slow robot gives way to a fast one
aiming at the same area; teammates need not know its speed, the message says it. On a tick its period does
not let it move it only settles and broadcasts (:meth:`Frontier.hold`). With every period 1 nothing changes.

``share_intent`` (default true, recorded only when false): false is the ablation of the announced targets,
the message is the mark ``[x, y, walls]`` (4 bytes) and no teammate's target is known, so no utility is
discounted and no robot yields.

Parameters (``PARAMS``, defaults as in the first version, so the id stays ``frontier-v1``): ``share_walls``
true, ``discount_radius`` 4, ``beta`` 0.1, ``conflict_radius`` 2, ``recent_ticks`` 10, ``near`` 1,
``avoid_ticks`` 3, ``escape_after`` 3, ``patience`` 8.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm.grid import BROADCAST, STAY, move_target
from swarm.robot import intent
from swarm.robot.frontier_ball import FrontierBall, ball as search_ball
from swarm.robot.search import bfs, flat_arrays, random_open_move
from swarm.robot.strategy import COMM, SHARE_WALLS, Outgoing, Param, Strategy

#: Declared parameters (``--param NAME=VALUE``); the defaults are the values of frontier-v1.
PARAMS = {
    "share_walls": SHARE_WALLS,
    "discount_radius": Param(float, 4.0, "utility discount radius around a teammate's target, cells "
                                         "(Manhattan)", lo=0.5, hi=1000),
    "beta": Param(float, 0.1, "cost weight: one move of path length is worth beta of utility",
                  lo=0.0, hi=100),
    "conflict_radius": Param(int, 2, "give the target up to a teammate with priority aiming closer than this",
                             lo=0, hi=1000),
    "recent_ticks": Param(int, 10, "a teammate heard within this many ticks counts as part of the sub-team",
                          lo=0, hi=100000),
    "escape_after": Param(int, 3, "ticks without progress after which a random open move is made",
                          lo=1, hi=1000),
    "near": Param(int, 1, "teammates heard this tick within this Manhattan distance are planning obstacles",
                  lo=0, hi=1000),
    "avoid_ticks": Param(int, 3, "a cell a move into was refused is avoided for this many ticks",
                         lo=1, hi=1000),
    "patience": Param(int, 8, "ticks without getting closer to the target after which it is dropped",
                      lo=1, hi=100000),
    **COMM,
    # Burgard's robots announce their targets: on by default, false is the ablation (the mark only).
    "share_intent": intent.share_intent_param(True),
}


#: The message frontier-v1 and the frontier walkers share, read and written by swarm.robot.intent.
read_target_message = intent.read
target_of = intent.target_of


class Frontier(Strategy):
    """Coordinated frontier exploration (Burgard et al. 2005) on the robot's own known map."""

    id = "frontier-v1"
    PARAMS = PARAMS

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        p = self.params
        self._discount_radius, self._beta = p["discount_radius"], p["beta"]
        self._conflict_radius, self._recent, self._near = p["conflict_radius"], p["recent_ticks"], p["near"]
        self._escape_after, self._avoid_ticks = p["escape_after"], p["avoid_ticks"]
        self._patience = p["patience"]
        self.targets: dict[int, tuple[int, int, int, int]] = {}  # robot -> (tx, ty, cost, tick heard)
        self.target: tuple[int, int] | None = None
        self._pending: tuple[tuple[int, int], tuple[int, int]] | None = None  # (from, to) of last move
        self._stuck = 0  # consecutive ticks with a target but no successful move
        self._refused_until: dict[int, int] = {}  # flat cell -> last tick it is avoided after a refusal
        self._best = (None, 0, 0)  # (target, lowest cost seen, tick it was seen)
        self.share_intent = bool(p["share_intent"])

    def receive(self, src: int, msg: Any) -> None:
        if not self.share_intent:  # the marks only: no teammate's target is ever known
            Strategy.receive(self, src, msg)
            return
        x, y, walls, tx, ty, cost = read_target_message(self.map, msg)
        has_target = (tx, ty) != (-1, -1)
        self.merge_cell(src, x, y, walls)
        if has_target:
            self.targets[src] = (tx, ty, cost, self.t)
        else:
            self.targets.pop(src, None)

    def receive_packed(self, msgs: list[tuple[int, bytes]]) -> bool:
        """The tick's messages in one vectorised step, as :meth:`receive` one by one (see
        Strategy.receive_packed)."""
        if type(self).receive is not Frontier.receive:
            return False
        if not self.share_intent:
            return intent.merge_marks_packed(self, msgs)
        return intent.merge_packed(self, self.targets, msgs)

    def comm_intent(self, out: Outgoing) -> tuple[int, int] | None:
        """The announced target (``comm=event``: a new target is news; its cost is not)."""
        return target_of(out)

    def _settle(self, here: tuple[int, int]) -> None:
        if self._pending is None:
            return
        src, dst = self._pending
        self._pending = None
        if here == dst:
            self._stuck = 0
        elif here == src:
            self._refused_until[dst[1] * self.map.width + dst[0]] = self.t + self._avoid_ticks - 1

    def _yields(self, target: int, cost: int) -> bool:
        """Whether a recently heard teammate with priority aims near ``target`` (then this robot re-targets).

        Priority is the total order (announced path cost to the own target, robot id), so of two robots
        aiming at the same area exactly one gives way and the pair cannot keep swapping targets.
        """
        W = self.map.width
        tx, ty = target % W, target // W
        eta, me, radius, oldest = self._eta(cost), self.robot_id, self._conflict_radius, self.t - self._recent
        for j, (jx, jy, jcost, heard) in self.targets.items():
            # (jcost, j) < (eta, me), the priority order, written out
            if heard >= oldest and abs(jx - tx) + abs(jy - ty) < radius and (jcost < eta or jcost == eta
                                                                               and j < me):
                return True
        return False

    def _choose(self, dist: np.ndarray) -> int | None:
        """The flat index of the target frontier cell, or None.

        The current target is kept while it is still an unexplored, reachable cell and no teammate with
        priority aims near it (Burgard et al. re-assign a robot once it has reached its target); otherwise
        the best frontier by utility minus cost.
        """
        m = self.map
        W = m.width
        visited = m.visited.ravel()
        if self.target is not None:
            cur = self.target[1] * W + self.target[0]
            if dist[cur] > 0 and not visited[cur] and not self._yields(cur, int(dist[cur])):
                return cur
        d = dist
        frontier = np.flatnonzero((d > 0) & ~visited)
        if frontier.size == 0:
            return None
        utility = np.ones(frontier.size)
        recent = [(tx, ty) for tx, ty, _, heard in self.targets.values() if self.t - heard <= self._recent]
        if recent:
            T = np.asarray(recent)
            manhattan = np.abs((frontier % W)[:, None] - T[:, 0]) + np.abs((frontier // W)[:, None] - T[:, 1])
            utility -= np.maximum(0.0, 1.0 - manhattan / self._discount_radius).sum(axis=1)
        score = utility - self._beta * d[frontier]
        return int(frontier[int(np.argmax(score))])  # argmax: first maximum, i.e. lowest flat index

    def _choose_in(self, ball: FrontierBall) -> int | None:
        """:meth:`_choose` on the search ``ball``, grown only as far as the answer needs: the kept target's
        distance, then layer after layer while a deeper frontier cell could still score at least the best so
        far (its utility is at most 1, so its score at most ``1 - beta * d``). The scores are computed by the
        very array operations of :meth:`_choose`, row by row the same numbers."""
        m = self.map
        W = m.width
        if self.target is not None:
            cur = self.target[1] * W + self.target[0]
            if not m.visited[self.target[1], self.target[0]]:
                d = ball.reach(cur)
                if d > 0 and not self._yields(cur, d):
                    return cur
        first = ball.first_layer()  # the layers before it hold no frontier cell
        if first is None:
            return None
        d1, cells = first
        oldest = self.t - self._recent
        recent = [(tx, ty) for tx, ty, _, heard in self.targets.values() if heard >= oldest]
        if recent:
            T = np.asarray(recent)
            Tx, Ty = T[:, 0], T[:, 1]
        beta = self._beta

        def scores(frontier: np.ndarray, d: np.ndarray) -> list[float]:
            """Each cell's utility minus cost (``d``: its distance), as in :meth:`_choose`."""
            utility = np.ones(frontier.size)
            if recent:
                manhattan = np.abs((frontier % W)[:, None] - Tx) + np.abs((frontier // W)[:, None] - Ty)
                utility -= np.maximum(0.0, 1.0 - manhattan / self._discount_radius).sum(axis=1)
            return (utility - beta * d).tolist()

        best_score, best = 0.0, None
        for c, sc in zip(cells, scores(np.asarray(cells, dtype=np.int64), np.full(len(cells), d1,
                                                                                 dtype=np.int64))):
            if best is None or sc > best_score or (sc == best_score and c < best):
                best_score, best = sc, c
        # The deepest layer that could still hold a cell scoring at least this (the best score only grows,
        # so the bound only shrinks): those layers at once, then the same walk as layer by layer, with its
        # stop at the first layer that cannot reach the best score. 1 - beta * d falls as d grows.
        n = len(ball.dist)
        if beta > 0:
            last = min(n, int((1.0 - best_score) / beta) + 2)
            while last > d1 and 1.0 - beta * last < best_score:
                last -= 1
        else:
            last = n  # every layer (no distance is ever below n)
        if last <= d1:
            return best
        ball.grow(last)
        rest = np.asarray(ball.frontier[len(cells):], dtype=np.int64)  # by distance, from layer d1 + 1
        if rest.size == 0:
            return best
        dist = np.asarray(ball.dist, dtype=np.int64)[rest]
        keep = dist <= last  # a stop inside a deeper layer (the kept target's) may have reached a few more
        rest, dist = rest[keep], dist[keep]
        layer = d1
        for c, d, sc in zip(rest.tolist(), dist.tolist(), scores(rest, dist)):
            if d != layer:
                if 1.0 - beta * d < best_score:
                    break  # no cell at this distance or beyond can reach the best score
                layer = d
            if sc > best_score or (sc == best_score and c < best):
                best_score, best = sc, c
        return best

    def _search(self, walls: np.ndarray, sensed: np.ndarray, src: int, avoid: set[int]) -> tuple[
            int | None, list[int], list[int]]:
        """:meth:`_choose` on this tick's search from ``src`` around ``avoid``, with its distances and first
        moves (the full search's wherever the choice needed them, its cell included). ``walls`` and
        ``sensed`` are the map's flat arrays; the search reads this tick's lists of them."""
        ball = search_ball(self.map, src, avoid)
        return self._choose_in(ball), ball.dist, ball.first

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        m = self.map
        W, H = m.width, m.height
        here = (x, y)
        self._settle(here)
        walls, sensed = flat_arrays(m)
        src = y * W + x
        # Cells to keep out of this tick: the one just refused and teammates heard this tick close by (their
        # last cells). A false frontier behind a teammate (its explored mark lost) then stops pulling the
        # robot into it head-on.
        near = self._near
        x0, x1, y0, y1 = x - near, x + near, y - near, y + near  # the box first: most teammates are far
        occupied = {ty * W + tx for tx, ty, heard in self.teammates.values()
                    if x0 <= tx <= x1 and y0 <= ty <= y1 and heard == t and abs(tx - x) + abs(ty - y) <= near}
        self._refused_until = {c: u for c, u in self._refused_until.items() if u >= t}
        avoid = occupied | set(self._refused_until)
        avoid.discard(src)
        choice, dist, first = self._search(walls, sensed, src, avoid)
        move = STAY
        if choice is None and avoid:
            # Everything left lies behind a teammate or the refused cell: aim there, but wait for the way.
            ball = search_ball(m, src)
            choice = self._choose_in(ball)
            dist, first = ball.dist, ball.first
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
        return move, [(BROADCAST, self._message(x, y, cost))]

    def _message(self, x: int, y: int, cost: int) -> list[int]:
        if not self.share_intent:
            return self.cell_message(x, y)
        if self.target is None or cost < 0:
            target = [-1, -1, -1]
        else:
            target = [self.target[0], self.target[1], int(self._eta(cost))]
        return [*self.cell_message(x, y), *target]

    # -- heterogeneous teams (swarm.team) -------------------------------------------------------------------
    def _eta(self, cost: int) -> int:
        """Ticks to walk ``cost`` moves at its speed period (the cost itself for the default robot)."""
        return cost * self.me.speed

    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: settle last tick's move, announce the current target
        and its cost from here, stay. No target is chosen and no stuck or patience count advances, so those
        see only the ticks it may move on."""
        self._settle((x, y))
        cost = -1
        if self.target is not None:
            m = self.map
            W = m.width
            walls, sensed = flat_arrays(m)
            dist, _ = bfs(walls, sensed, W, m.height, y * W + x)
            c = self.target[1] * W + self.target[0]
            if dist[c] > 0 and not m.visited[self.target[1], self.target[0]]:
                cost = int(dist[c])
        return STAY, [(BROADCAST, self._message(x, y, cost))]
