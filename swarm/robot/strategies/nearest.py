"""``nearest-v1``: frontier-based exploration, each robot to its nearest frontier, no coordination.

After Yamauchi 1998, "Frontier-based exploration using multiple robots" (Proc. Autonomous Agents '98; the
single-robot method: Yamauchi 1997, CIRA): robots share one map, and each one independently drives to the
nearest frontier of it, with no attempt to keep robots apart ("each robot ... moves to the closest frontier";
robots may pick the same one). The walk and its traffic rules are those of
swarm.robot.strategies.frontier_walker.

What a robot does, on its own known map:

1. **Frontier cells**: unexplored cells (by itself or a teammate it heard) reachable over known-open edges.
2. **Target**: the frontier cell of least geodesic distance (BFS moves); ties broken at random from the robot's
   own seeded stream. It keeps the target until the target is explored (by anyone it heard) or unreachable,
   as Yamauchi's robot drives to its frontier and only then picks the next.
3. **Move**: the first move of a shortest known path to it.

**Message** (one broadcast per tick): ``[x, y, walls of the current cell]``, 4 bytes of msgpack on 16x16
mazes (1 byte list header, 1 per number below 128), what Yamauchi's robots share of their map: the cell it
senses. With ``share_walls`` false ``[x, y]``, 3 bytes.

**Deviations from Yamauchi 1998**: a grid of one-cell micromouse sensing instead of sonar and laser evidence
grids, so a frontier is a single unexplored cell next to an explored one, not a region of a minimum size; the
"shared global map" is each robot's own map built from the broadcasts it received (lost messages leave it
incomplete: a lost explored mark is a frontier that is not one); path costs are BFS moves over known-open
edges, not a path planner on an occupancy grid; ties at random (Yamauchi does not say); and the traffic rules
of the walker (the world refuses a move into an occupied cell; Yamauchi's robots avoid each other with a
reactive obstacle avoider).

``share_intent`` (default false; swarm.robot.intent): the message carries its target (7 bytes); a receiver
picks its nearest frontier among the cells no teammate of lower id claims (all of them if every one is), and
gives up a held target once it is claimed.

Parameters (``PARAMS``): ``share_walls`` true and the walker's traffic parameters ``near`` 1,
``avoid_ticks`` 3, ``escape_after`` 3, ``patience`` 8 (frontier-v1's values, not tuned for this strategy).
"""

from __future__ import annotations

import numpy as np

from swarm.robot.frontier_ball import FrontierBall
from swarm.robot.intent import prefer_unclaimed, yields_to
from swarm.robot.strategies.frontier_walker import TRAFFIC, FrontierWalker


class Nearest(FrontierWalker):
    """Yamauchi 1998: every robot to its own nearest frontier cell, no coordination."""

    id = "nearest-v1"
    PARAMS = {**TRAFFIC}
    keeps_current = True

    def choose(self, dist: np.ndarray, frontier: np.ndarray, current: int | None) -> int | None:
        claims = self.claims()  # share_intent: teammates' announced targets (empty without it)
        if current is not None and not yields_to(self, claims, current):
            return current
        frontier = prefer_unclaimed(frontier, claims)
        d = dist[frontier]
        nearest = frontier[d == d.min()]
        if nearest.size == 1:
            return int(nearest[0])
        return int(nearest[int(self.rng.integers(nearest.size))])

    def choose_in(self, ball: FrontierBall, current: int | None) -> int | None:
        """:meth:`choose`, searching only to the first layer that holds an unclaimed frontier cell (every
        layer when all are claimed: then the first layer with any)."""
        claims = self.claims()
        if current is not None and not yields_to(self, claims, current):
            return current
        if not claims:  # the first layer with a frontier cell
            first = ball.first_layer()
            if first is None:
                return None
            nearest = sorted(first[1])
            if len(nearest) == 1:
                return nearest[0]
            return nearest[int(self.rng.integers(len(nearest)))]
        nearest = None
        for _, cells in ball.layers():
            if not cells:
                continue
            free = [c for c in cells if c not in claims] if claims else cells
            if free:
                nearest = free
                break
            if nearest is None:
                nearest = cells  # all claimed so far: the fallback if every frontier cell is
        if nearest is None:
            return None
        nearest = sorted(nearest)
        if len(nearest) == 1:
            return nearest[0]
        return nearest[int(self.rng.integers(len(nearest)))]
