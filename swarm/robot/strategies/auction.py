"""``auction-v1``: market-based frontier allocation, bids over the emulated radio.

After Simmons, Apfelbaum, Burgard, Fox, Moors, Thrun, Younes 2000, "Coordination for multi-robot exploration
and mapping" (AAAI 2000: robots bid their path costs for frontier cells, the cheapest bid wins) and Zlot,
Stentz, Dias, Thayer 2002, "Multi-robot exploration controlled by a market economy" (ICRA 2002: peer-to-peer
auctions of frontier goals, no central executive, a robot keeps a goal unless another bids lower for it). The
auction is run as a consensus-based auction (Choi, Brunet, How 2009, "Consensus-based decentralized auctions for
robust task allocation", IEEE T-RO 25(4)): each robot broadcasts its standing bid every tick; the lowest bid
heard for a frontier wins it; a robot outbid on its frontier bids again elsewhere. Only what the radio
delivered is known: a lost or out-of-range bid is a bid not placed, so under loss and at short range two
robots win the same area, as in a real auction.

What a robot does every tick, on its own known map:

1. **Frontier cells**: unexplored cells (by itself or a teammate it heard) reachable over known-open edges.
2. **Its bid** for frontier ``f``: its path cost in ticks, BFS moves times its speed period.
3. **Standing bids**: the last bid (target cell, cost) each teammate broadcast, if heard within ``bid_ticks``
   ticks and the target is still unexplored on this robot's map. A standing bid on ``t`` claims the frontier
   cells within Manhattan distance ``claim_radius`` of ``t``.
4. **Award**: ``f`` is open to this robot if its own (bid, id) is below every standing bid that claims ``f``
   (lower cost wins, ties to the lower id). It bids on (and heads for) the open frontier of least cost, ties
   to the lower flat index ``y * W + x``; its current target stays while it is still open (a teammate that
   bids lower for it takes it: the robot is outbid and re-bids). If no frontier is open (more robots than
   unclaimed frontiers), it heads for its nearest frontier anyway rather than idle.

**Message** (one broadcast per tick: the bid, plus the explored mark): ``[x, y, walls, target x, target y,
bid]`` (``-1, -1, -1``: no bid), 7 bytes of msgpack on 16x16 mazes while bids stay below 128 ticks (1 byte of
list header, 1 per number below 128, 2 below 256); without ``share_walls`` ``[x, y, target x, target y, bid]``,
6 bytes.

**Deviations**: no auctioneer round (call for bids, bids, award: three one-tick radio latencies per item);
instead every robot's standing bid is re-broadcast every tick and every robot resolves the award itself, as in
consensus-based auctions; single items (one frontier per robot), no bundles or re-auctions of a robot's task
list as Zlot's; the items are frontier cells of one-cell micromouse sensing with a claim radius, not frontier
regions or goal points of a laser map; a bid on one cell is compared with a bid on a nearby cell as if for the
same item; bids are path costs only (Simmons' bids also weigh the expected information gain; Zlot's revenue is
information minus cost); the traffic rules of swarm.robot.strategies.frontier_walker.

``share_intent`` (default true, recorded only when false): false is the ablation, the mark ``[x, y, walls]``
only (4 bytes), so no teammate's target is known.

Parameters (``PARAMS``): ``share_walls`` true, ``claim_radius`` 1, ``bid_ticks`` 3 (a bid not re-heard for 3
ticks lapses; one tick of radio latency plus two lost re-broadcasts), and the walker's ``near`` 1,
``avoid_ticks`` 3, ``escape_after`` 3, ``patience`` 8; none tuned for this strategy.
"""

from __future__ import annotations

import numpy as np

from swarm.robot.frontier_ball import FrontierBall
from swarm.robot.strategies.frontier_walker import TargetAnnouncer
from swarm.robot.strategy import Param

PARAMS = {
    **TargetAnnouncer.PARAMS,
    "claim_radius": Param(int, 1, "a standing bid claims the frontier cells within this Manhattan distance of "
                                  "its target", lo=0, hi=1000),
    "bid_ticks": Param(int, 3, "a teammate's bid not heard again for this many ticks lapses",
                       lo=1, hi=100000),
}


class Auction(TargetAnnouncer):
    """Market-based allocation: lowest path-cost bid heard wins a frontier (Simmons 2000; Zlot 2002)."""

    id = "auction-v1"
    PARAMS = PARAMS

    def choose(self, dist: np.ndarray, frontier: np.ndarray, current: int | None) -> int | None:
        W = self.map.width
        visited = self.map.visited
        radius, lapse = self.params["claim_radius"], self.params["bid_ticks"]
        mine = dist[frontier] * self.me.speed  # bids in ticks, as teammates announce theirs
        fx, fy = frontier % W, frontier // W
        open_ = np.ones(frontier.size, dtype=bool)
        for j, (tx, ty, bid, heard) in sorted(self.targets.items()):
            if self.t - heard > lapse or visited[ty, tx]:
                continue
            claims = np.abs(fx - tx) + np.abs(fy - ty) <= radius
            outbid = (bid < mine) | ((bid == mine) & (j < self.robot_id))
            open_ &= ~(claims & outbid)
        if current is not None:
            k = int(np.searchsorted(frontier, current))
            if open_[k]:
                return current
        candidates = np.flatnonzero(open_) if open_.any() else np.arange(frontier.size)
        return int(frontier[candidates[int(np.argmin(mine[candidates]))]])

    def choose_in(self, ball: FrontierBall, current: int | None) -> int | None:
        """:meth:`choose`, searching only to the first layer that holds an open frontier cell: bids are path
        costs, so the open cell of least cost lies in the first such layer (the lowest flat index of it); the
        nearest frontier cell when none is open (every layer searched)."""
        W = self.map.width
        visited = self.map.visited.tobytes()  # flat; a byte is read faster than an array element
        radius, lapse, me, speed = self.params["claim_radius"], self.params["bid_ticks"], self.robot_id, \
            self.me.speed
        oldest = self.t - lapse
        standing = [(j, tx, ty, bid) for j, (tx, ty, bid, heard) in self.targets.items()
                    if heard >= oldest and not visited[ty * W + tx]]
        if standing:
            ids, bx, by, bids = (np.array(v, dtype=np.int64) for v in zip(*standing))
            lower = ids < me

        def open_cells(cells: list[int], d: int) -> list[int]:
            """The cells of ``cells`` (all at distance ``d``) that no standing bid below its own claims."""
            if not standing:
                return cells
            mine = d * speed
            outbid = (bids < mine) | ((bids == mine) & lower)
            if not outbid.any():
                return cells
            c = np.asarray(cells, dtype=np.int64)
            near = (np.abs((c % W)[:, None] - bx[outbid]) + np.abs((c // W)[:, None] - by[outbid])) <= radius
            return c[~near.any(axis=1)].tolist()

        if current is not None and open_cells([current], ball.dist[current]):
            return current
        nearest = None
        for d, cells in ball.layers():
            if not cells:
                continue
            if nearest is None:
                nearest = min(cells)
            free = open_cells(cells, d)
            if free:
                return min(free)
        return nearest
