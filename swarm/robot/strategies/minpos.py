"""``minpos-v1``: MinPos, each robot to the frontier for which it ranks best among its teammates.

After Bautin, Simonin, Charpillet 2012, "MinPos: a novel frontier allocation algorithm for multi-robot
exploration" (ICIRA 2012, LNCS 7507): the rank of robot i for frontier f is the number of robots closer to f
than i (path distances, computed by a wavefront from each frontier); each robot goes to the frontier where its
rank is lowest, among those the closest. No negotiation: every robot computes the ranks from the shared map and
the teammates' positions, so a robot is not drawn to a frontier a teammate is closer to while another
frontier has it first (with the same knowledge, at most one robot ranks first for a frontier).

What a robot does every tick, on its own known map:

1. **Frontier cells**: unexplored cells (by itself or a teammate it heard) reachable over known-open edges.
2. **Distances**: ``d_i(f)``, its BFS distance; ``d_j(f)`` for every teammate j heard within ``recent_ticks``
   ticks, the BFS distance on this robot's map from the cell j was last heard in (a teammate whose distance is
   unknown, no known path, is not closer). As in Bautin's wavefront, a search backwards from each frontier
   finds the teammates closer to it than the robot (at the distances a search from their cells gives); each
   search goes no deeper than the robot's own distance and stops once the frontier cannot beat the best one
   so far, and the first frontier of rank 0 ends the computation (point 4's order).
3. **Rank** ``r_i(f) = |{j : d_j(f) < d_i(f)}|``, a teammate at the same distance counting as closer when its
   id is lower, so of two robots at equal distance exactly one ranks first.
4. **Target**: the frontier of least ``(r_i(f), d_i(f), y * W + x)``, recomputed every tick as in MinPos
   (ranks change as robots move).

**Message** (one broadcast per tick): ``[x, y, walls of the current cell]``, 4 bytes of msgpack on 16x16 mazes
(3 bytes, ``[x, y]``, without ``share_walls``): MinPos needs the shared map and the robots' positions and
nothing else.

**Deviations from Bautin et al. 2012**: frontier cells of one-cell micromouse sensing, not frontier segments
of a laser's occupancy grid (their targets are cluster centres); each robot computes from its own map and the
positions it last heard, which may be a few ticks old or, under loss, disagree with its teammates' (then two
robots can pick the same frontier); the tie rule by id (Bautin does not say); distances in moves (teammates'
speed periods are not known without a team file); the traffic rules of swarm.robot.strategies.frontier_walker.

``share_intent`` (default false; swarm.robot.intent): the message carries its target (7 bytes); the ranks are
computed over the frontier cells no teammate of lower id claims (all of them if every one is).

Parameters (``PARAMS``): ``share_walls`` true, ``recent_ticks`` 10 (frontier-v1's sub-team window), and the
walker's ``near`` 1, ``avoid_ticks`` 3, ``escape_after`` 3, ``patience`` 8; none tuned for this strategy.
"""

from __future__ import annotations

import numpy as np

from swarm.robot.frontier_ball import minpos_pick, nearest_sources
from swarm.robot.intent import prefer_unclaimed
from swarm.robot.search import closer_count
from swarm.robot.strategies.frontier_walker import TRAFFIC, FrontierWalker
from swarm.robot.strategy import Param

PARAMS = {
    **TRAFFIC,
    "recent_ticks": Param(int, 10, "teammates heard within this many ticks are ranked against",
                          lo=0, hi=100000),
}


class MinPos(FrontierWalker):
    """Bautin et al. 2012: the frontier with the lowest rank (teammates closer to it), then the closest."""

    id = "minpos-v1"
    PARAMS = PARAMS

    def choose(self, dist: np.ndarray, frontier: np.ndarray, current: int | None) -> int | None:
        frontier = prefer_unclaimed(frontier, self.claims())  # share_intent: unclaimed cells first
        # The frontier of least (rank, own distance, flat index). Frontiers are taken in the order (own
        # distance, flat index), so one only wins with a lower rank than the best so far, and the first one of
        # rank 0 is the answer. A frontier's rank is counted by one search backwards from it, no deeper than
        # the robot's own distance, that stops once the count reaches the best rank so far: the teammates
        # closer to it than the robot are the ones that search meets (the distances are the same as a search
        # from each teammate's cell, so the ranks are too).
        teammates = self.recent_teammates(self.params["recent_ticks"])
        mine = dist[frontier]
        order = np.lexsort((frontier, mine))
        if not teammates:
            return int(frontier[order[0]])
        me = self.robot_id
        least = 0  # no frontier's rank is below this
        near = nearest_sources(self.map, list(teammates.values()), list(teammates))
        if near is not None:
            # Rank 0 means no teammate closer (nor as close with a lower id): one search from all teammates
            # at once gives each cell its least teammate distance and the least id at that distance. The
            # first rank-0 frontier in the order is the answer; when there is none, every rank is at least
            # 1, and the first frontier of rank 1 is.
            near_d, near_id = near[0][frontier[order]], near[1][frontier[order]]
            mo = mine[order]
            free = (near_d < 0) | (near_d > mo) | ((near_d == mo) & (near_id >= me))
            k = int(np.argmax(free))
            if free[k]:
                return int(frontier[order[k]])
            least = 1
            best = minpos_pick(self.map, frontier[order], mo, list(teammates.values()), list(teammates), me,
                               least)
            if best is not None:
                return best
        walls, sensed = self.flat
        W, H = self.map.width, self.map.height
        n = W * H
        before = [0] * n  # teammates per cell: closer at a smaller distance
        at = [0] * n  # teammates per cell with a lower id: closer at the same distance
        for j, cell in teammates.items():
            before[cell] += 1
            if j < me:
                at[cell] += 1
        seen = [0] * n
        best_rank, best = len(teammates) + 1, -1
        for stamp, (f, d) in enumerate(zip(frontier[order].tolist(), mine[order].tolist()), start=1):
            rank = closer_count(walls, sensed, W, H, f, d, before, at, best_rank, seen, stamp)
            if rank < best_rank:
                best_rank, best = rank, f
                if rank <= least:
                    break
        return best
