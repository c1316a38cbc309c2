"""``utility-v1``: coordinated multi-robot exploration by utility minus cost (Burgard et al. 2005).

After Burgard, Moors, Stachniss, Schneider 2005, "Coordinated multi-robot exploration" (IEEE Transactions on
Robotics 21(3)), its Table I: every frontier cell starts with utility ``U = 1``; while a robot is left without
a target, the pair (robot i, frontier t) maximising ``U(t) - beta * V_i(t)`` is assigned (``V_i``: robot i's
path cost) and the utility of the cells around ``t`` is lowered, ``U(t') <- U(t') - P(|t - t'|)`` with ``P``
the probability that ``t'`` is seen from ``t``; targets are recomputed when a robot reaches its target.

Burgard's loop runs on one computer that knows every robot. Here every robot runs it itself, on its own known
map, for the teammates it heard within ``recent_ticks`` ticks (its connected sub-team, as Burgard's robots
coordinate only within the team they can reach):

1. **Already assigned**: a teammate whose announced target (last message) is still an unexplored cell on this
   robot's map keeps it; the utility around each such target is lowered first.
2. **Sequential assignment**: the teammates without a live target and the robot itself enter Burgard's greedy
   loop with their path costs ``V_j`` (BFS moves from the cell they were last heard in, on this robot's map);
   each step assigns the best remaining (robot, frontier) pair and lowers the utility around its frontier,
   until this robot is assigned. Ties: the lower robot id, then the lower flat index ``y * W + x``.
3. **Keeping the target**: as Burgard's robots, a robot keeps its target until it is explored (by anyone it
   heard) or unreachable; then it runs the assignment again.

``P(d) = max(0, 1 - d / discount_radius)`` with ``d`` the Manhattan distance: with one-cell micromouse sensing a
cell is "seen" only when entered, so the probability that a robot sent to ``t`` explores ``t'`` is taken as
falling linearly with the distance (Manhattan, because beyond walls not yet seen nobody knows geodesic
distances); this is frontier-v1's discount. ``U`` may go negative.

**Message** (one broadcast per tick): ``[x, y, walls, target x, target y, path cost in ticks]`` (``-1, -1, -1``
without a target), 7 bytes of msgpack on 16x16 mazes while the cost stays below 128 (1 byte of list header,
1 byte per number below 128, 2 below 256); without ``share_walls`` ``[x, y, target x, target y, cost]``, 6 bytes.
Burgard's robots exchange their maps and the central assignment; here the cell and the own target is what the
others need to run the assignment.

**Deviations from Burgard et al. 2005**: decentralised (each robot runs the assignment on what it heard, so two
robots with different knowledge can pick overlapping targets; lost or stale messages make the assignment
disagree); frontier cells, not frontier regions of a laser's evidence grid; ``V`` is the BFS distance over
known-open edges, not the value iteration over occupancy probabilities; ``P`` as above rather than from a
sensor model; costs of teammates from the cell they were last heard in, possibly a few ticks old; the traffic
rules of swarm.robot.strategies.frontier_walker. It differs from ``frontier-v1`` (also after Burgard) in
running the sequential assignment for teammates without a target instead of yielding to a teammate with
priority near its own target, and in re-assigning only when its target is explored.

``share_intent`` (default true, recorded only when false): false is the ablation, the mark ``[x, y, walls]``
only (4 bytes), so no teammate's target is known.

Parameters (``PARAMS``): ``share_walls`` true, ``beta`` 0.1, ``discount_radius`` 4, ``recent_ticks`` 10 (the
values of frontier-v1, not tuned for this strategy), and the walker's ``near`` 1, ``avoid_ticks`` 3,
``escape_after`` 3, ``patience`` 8.
"""

from __future__ import annotations

import numpy as np

from swarm.robot.strategies.frontier_walker import TargetAnnouncer
from swarm.robot.strategy import Param

PARAMS = {
    **TargetAnnouncer.PARAMS,
    "beta": Param(float, 0.1, "cost weight: one move of path length is worth beta of utility", lo=0.0, hi=100),
    "discount_radius": Param(float, 4.0, "utility discount radius around an assigned target, cells "
                                         "(Manhattan)", lo=0.5, hi=1000),
    "recent_ticks": Param(int, 10, "a teammate heard within this many ticks takes part in the assignment",
                          lo=0, hi=100000),
}


class Utility(TargetAnnouncer):
    """Burgard et al. 2005: greedy sequential assignment by utility minus cost, run by every robot."""

    id = "utility-v1"
    PARAMS = PARAMS
    keeps_current = True

    def _discount(self, utility: np.ndarray, fx: np.ndarray, fy: np.ndarray, tx: int, ty: int) -> None:
        manhattan = np.abs(fx - tx) + np.abs(fy - ty)
        utility -= np.maximum(0.0, 1.0 - manhattan / self.params["discount_radius"])

    def _discount_all(self, utility: np.ndarray, fx: np.ndarray, fy: np.ndarray, targets: np.ndarray
                      ) -> np.ndarray:
        """:meth:`_discount` for each of ``targets`` (``(k, 2)``: x, y) in turn, in one step: the same
        elementwise numbers, subtracted in the same order (a reduction along the first axis of a
        row-per-target table is a left fold, element by element)."""
        manhattan = np.abs(fx[None, :] - targets[:, :1]) + np.abs(fy[None, :] - targets[:, 1:])
        drops = np.maximum(0.0, 1.0 - manhattan / self.params["discount_radius"])
        return np.subtract.reduce(np.concatenate([utility[None, :], drops]), axis=0)

    def choose(self, dist: np.ndarray, frontier: np.ndarray, current: int | None) -> int | None:
        """Burgard's loop, with each free teammate's path costs (a search from its cell) computed only once
        it could win a round: a path is never shorter than the Manhattan distance, so a teammate's best score
        is at most ``max(U) - beta * m`` with ``m`` its Manhattan distance to the nearest frontier cell; while
        that bound is below the best score of the robots whose costs are known, it cannot win (nor tie) the
        round, and the round goes as in the loop over every robot (``_choose_all``, the tests' reference)."""
        if current is not None:
            return current
        W = self.map.width
        visited = self.map.visited.tobytes()  # flat; a byte is read faster than an array element
        recent = self.params["recent_ticks"]
        fx, fy = frontier % W, frontier // W
        utility = np.ones(frontier.size)
        pending: list[tuple[int, int]] = []  # (robot, its cell): free teammates whose costs are not known yet
        assigned: list[tuple[int, int]] = []  # the live announced targets, in the order of the teammates' ids
        targets, me, oldest = self.targets, self.robot_id, self.t - recent
        for j, cell in self.recent_teammates(recent).items():
            if j == me:
                continue
            announced = targets.get(j)
            if announced is not None and announced[3] >= oldest and \
                    not visited[announced[1] * W + announced[0]]:
                assigned.append((announced[0], announced[1]))
                continue
            pending.append((j, cell))
        if assigned:
            utility = self._discount_all(utility, fx, fy, np.array(assigned, dtype=np.int64))
        # Costs in moves for every robot (teammates' speed periods are unknown without a team file). Each
        # free robot: [id, beta * its costs, its best score, where, the utility there]. A round lowers the
        # utility only (never raises it); where a robot's best cell kept its utility, its score there is the
        # same number and every other score is at most what it was, so that cell is still the first maximum
        # and the robot's best is not computed again.
        beta = self.params["beta"]
        free: list[list] = [[self.robot_id, beta * dist[frontier], None, 0, 0.0]]
        if pending:
            cells = np.array([c for _, c in pending], dtype=np.int64)
            near = (np.abs((cells % W)[:, None] - fx) + np.abs((cells // W)[:, None] - fy)).min(axis=1)
            reach = (beta * near).tolist()  # the least cost term each one's score can have
        while True:
            best = None
            for k, entry in enumerate(free):
                j, cost, top_k, i, u = entry
                if top_k is None or utility[i] != u:
                    score = utility - cost
                    i = int(np.argmax(score))  # first maximum: the lowest flat index
                    top_k = entry[2] = score[i]
                    entry[3], entry[4] = i, utility[i]
                if best is None or top_k > best[0] or (top_k == best[0] and j < free[best[1]][0]):
                    best = (top_k, k, i)
            if pending:
                top = float(utility.max())
                could = [k for k in range(len(pending)) if top - reach[k] >= best[0]]
                if could:  # these might win the round: their costs, then the round again
                    for k in could:
                        j, cell = pending[k]
                        d = self.distances_from(cell)[frontier]
                        if (d >= 0).any():
                            free.append([j, beta * np.where(d >= 0, d, np.iinfo(np.int64).max // 4), None, 0,
                                         0.0])
                    done = set(could)
                    keep = [k for k in range(len(pending)) if k not in done]
                    pending = [pending[k] for k in keep]
                    reach = [reach[k] for k in keep]
                    continue
            _, k, i = best
            j = free.pop(k)[0]
            if j == self.robot_id:
                return int(frontier[i])
            self._discount(utility, fx, fy, int(fx[i]), int(fy[i]))

    def _choose_all(self, dist: np.ndarray, frontier: np.ndarray, current: int | None) -> int | None:
        """Burgard's loop over every free robot's costs, as first written (the reference of
        :meth:`choose`)."""
        if current is not None:
            return current
        W = self.map.width
        visited = self.map.visited
        recent = self.params["recent_ticks"]
        fx, fy = frontier % W, frontier // W
        utility = np.ones(frontier.size)
        free: list[tuple[int, np.ndarray]] = []  # (robot, its path cost to each frontier cell, in ticks)
        for j, cell in self.recent_teammates(recent).items():
            if j == self.robot_id:
                continue
            announced = self.targets.get(j)
            if announced is not None and self.t - announced[3] <= recent and not visited[announced[1],
                                                                                          announced[0]]:
                self._discount(utility, fx, fy, announced[0], announced[1])
                continue
            d = self.distances_from(cell)[frontier]
            if (d >= 0).any():
                free.append((j, np.where(d >= 0, d, np.iinfo(np.int64).max // 4)))
        # Costs in moves for every robot (teammates' speed periods are unknown without a team file).
        free.append((self.robot_id, dist[frontier]))
        free.sort(key=lambda r: r[0])
        beta = self.params["beta"]
        while free:
            best = None
            for k, (j, cost) in enumerate(free):
                score = utility - beta * cost
                i = int(np.argmax(score))  # first maximum: the lowest flat index
                if best is None or score[i] > best[0]:  # strict: ties go to the lower robot id
                    best = (score[i], k, i)
            _, k, i = best
            j, _ = free.pop(k)
            if j == self.robot_id:
                return int(frontier[i])
            self._discount(utility, fx, fy, int(fx[i]), int(fy[i]))
        return None  # not reached: the robot itself is always in the loop
