"""``memory-greedy-v1``: a documented reconstruction of the memory-greedy baseline of the paper.

Frozen first version, kept so that results naming ``memory-greedy-v1`` can be reproduced; its learned values
never change a decision (see memory_greedy.py, ``memory-greedy-v2``, for why and for the current version). Its
constants are declared parameters (``PARAMS``, lower-case names) with the values below as defaults.

X. Yu, Y. Wu, X.-M. Sun, W. Zhou, "A memory-greedy policy with guaranteed convergence for accelerating
reinforcement learning", Journal of Autonomous Vehicles and Systems 1(1), 011005, 2021. Only its abstract is
public: tabular Q-learning whose exploration replaces epsilon-greedy's random actions by a *memory* of what
the agent already did. The paper under study (Latif et al. 2023) uses it as a baseline and says only that
robots "share only the current state and observed region with other robots" (Experimental Evaluation).
Everything below is therefore our reading, chosen to be simple and checkable.

Learning (tabular, state = cell, actions = N, E, S, W): after each tick the transition just made is learned
with the same update as the paper's Eq. 1, ``Q(s,a) <- (1 - ALPHA) Q(s,a) + ALPHA (r + GAMMA max_a'
Q(s',a'))``, with reward ``NEW`` for entering a cell no robot it heard of had explored, ``REVISIT`` for
entering an explored cell and ``REFUSED`` for a move arbitration refused (then ``s' = s``).

Policy, in this order (the memory is ``tried[s, a]``, the actions already taken in each state, and the stored
path, the cells it came through since it last branched):

1. **prefer untried actions**: among the open moves of ``s`` not yet tried in ``s`` that lead to a cell not
   known to be explored, take the greedy one on Q; ties (the usual case: such actions have never been updated)
   go to the robot's own seeded stream. This is where epsilon-greedy would draw a random action; here
   randomness is confined to actions the memory says are new.
2. **replay the stored path**: when ``s`` has no such action, step back along the stored path (the states it
   came through, newest first) to the last state that may still have one; a refused step back is retried, and
   after ``ESCAPE_AFTER`` refusals in a row the robot makes one random open move (deadlock breaker).
3. **greedy path**: when the stored path is empty but its map still shows a reachable unexplored cell (cells
   skipped after refusals, cells whose teammate's mark was lost), it follows a shortest known path to the
   nearest one; when no unexplored cell is reachable it goes to the nearest cell it has not sensed (a cell a
   teammate explored, whose walls it does not know), so that no part of the maze stays hidden behind one.
   Otherwise it stays, or steps to a random open neighbour if a teammate was heard next to it (an idle robot
   must not plug a corridor). Cells where teammates were heard last tick are left out of this search, so
   robots do not queue for the same cell.

So within one episode, in a deterministic maze, the memory does most of the work (steps 1-2 make it a
randomised depth-first search that skips cells teammates marked) and Q only ranks untried actions; that is a
property of the reconstruction, not a claim about the original paper.

Message (one broadcast per tick, as the paper's baselines): ``[x, y]``, the robot's cell, which the receiver
marks explored: 3 bytes of msgpack on mazes up to 128 x 128, whatever the team size.

Parameters: ALPHA 0.5, GAMMA 0.9, NEW 1.0, REVISIT -0.1, REFUSED -0.5, ESCAPE_AFTER 3.
"""

from __future__ import annotations

import numpy as np

from swarm.grid import BROADCAST, EAST, NORTH, SOUTH, STAY, WEST, move_target
from swarm.robot.search import bfs_tree, first_move, flat_arrays, random_open_move
from swarm.robot.strategies.commrl import q_update
from swarm.robot.strategy import Outgoing, Param, Strategy

PARAMS = {
    "share_walls": Param(bool, False, "the broadcast carries the walls of the sender's cell"),
    "learn": Param(bool, True, "apply Eq. 1 (false: Q stays 0)"),
    "alpha": Param(float, 0.5, "learning rate", lo=0.0, hi=1.0),
    "gamma": Param(float, 0.9, "discount", lo=0.0, hi=0.999),
    "new": Param(float, 1.0, "reward for entering an unexplored cell", lo=-100, hi=100),
    "revisit": Param(float, -0.1, "reward for entering an explored cell", lo=-100, hi=100),
    "refused": Param(float, -0.5, "reward of a refused move", lo=-100, hi=100),
    "escape_after": Param(int, 3, "refusals in a row before a random open move", lo=1, hi=1000),
}

MOVES = (NORTH, EAST, SOUTH, WEST)


class MemoryGreedy(Strategy):
    """Q-learning whose exploration is driven by a memory of tried actions and of the path taken."""

    id = "memory-greedy-v1"
    PARAMS = PARAMS

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        n = self.map.width * self.map.height
        self.Q = np.zeros((n, 4))
        self.tried = np.zeros((n, 4), dtype=bool)
        self.path: list[tuple[int, int]] = []  # stored path, newest last
        self._pending: tuple[int, int, tuple[int, int], bool, str] | None = None  # (s, a, dst, new, kind)
        self._refused = 0

    def _learn(self, here: tuple[int, int]) -> None:
        """Eq. 1 on last tick's transition, and the bookkeeping of the stored path if the move was refused."""
        if self._pending is None:
            return
        s, a, dst, new, kind = self._pending
        self._pending = None
        p = self.params
        W = self.map.width
        if here == dst:
            self._refused = 0
            r, s2 = (p["new"] if new else p["revisit"]), here[1] * W + here[0]
        else:
            self._refused += 1
            r, s2 = p["refused"], s
            if kind == "forward":
                self.path.pop()
            elif kind == "back":
                self.path.append(dst)
            elif kind == "side":
                self.path.pop()
        legal = [self.map.can_move(s2 % W, s2 // W, m) for m in MOVES]
        nxt = max((self.Q[s2, i] for i in range(4) if legal[i]), default=0.0)
        if p["learn"]:
            self.Q[s, a] = q_update(self.Q[s, a], r, nxt, p["alpha"], p["gamma"])

    def _go(self, s: int, move: int, here: tuple[int, int], kind: str) -> int:
        a = MOVES.index(move)
        dst = move_target(here[0], here[1], move)
        self.tried[s, a] = True
        self._pending = (s, a, dst, not bool(self.map.visited[dst[1], dst[0]]), kind)
        return move

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        m = self.map
        W = m.width
        here = (x, y)
        s = y * W + x
        self._learn(here)
        out: Outgoing = [(BROADCAST, self.cell_message(x, y))]
        # 1. untried actions towards cells not known to be explored, greedy on Q, ties by the own stream.
        cand = [(mv, nx, ny) for mv, nx, ny in m.open_moves(x, y)
                if not m.visited[ny, nx] and not self.tried[s, MOVES.index(mv)]]
        if cand:
            q = np.array([self.Q[s, MOVES.index(mv)] for mv, _, _ in cand])
            best = np.flatnonzero(q == q.max())
            pick = int(best[0]) if best.size == 1 else int(best[int(self.rng.integers(best.size))])
            self.path.append(here)
            return self._go(s, cand[pick][0], here, "forward"), out
        # 2. replay the stored path backwards.
        if self.path:
            if self._refused >= self.params["escape_after"]:
                self._refused = 0
                move = random_open_move(self, x, y)
                if move != STAY:
                    self.path.append(here)
                    return self._go(s, move, here, "side"), out
            px, py = self.path.pop()
            move = _towards(here, (px, py))
            if move is None or not m.can_move(x, y, move):  # not adjacent (cannot happen): drop the path
                self.path.clear()
            else:
                return self._go(s, move, here, "back"), out
        # 3. greedy path to the nearest unexplored cell, else to the nearest unsensed one.
        walls, sensed = flat_arrays(m)
        occupied = {ty * W + tx for tx, ty, heard in self.teammates.values() if t - heard <= 1} - {s}
        d, tree = bfs_tree(walls, sensed, W, m.height, s, occupied)
        for goal in (~m.visited.ravel(), ~m.sensed.ravel()):
            cells = np.flatnonzero((d > 0) & goal)
            if cells.size:
                c = int(cells[int(np.argmin(d[cells]))])
                if self._refused >= self.params["escape_after"]:
                    self._refused = 0
                    move = random_open_move(self, x, y)
                else:
                    move = first_move(tree, s, c, W)
                return (self._go(s, move, here, "greedy") if move != STAY else STAY), out
        mates = self.teammates.values()
        if any(t - heard <= 1 and abs(tx - x) + abs(ty - y) == 1 for tx, ty, heard in mates):
            move = random_open_move(self, x, y)  # nothing to do: step out of a teammate's way
            if move != STAY:
                return self._go(s, move, here, "greedy"), out
        return STAY, out

    # -- heterogeneous teams (swarm.team) -------------------------------------------------------------------
    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: learn last tick's transition, say where it is, stay
        (no action is tried, so the memory and the stored path see only the ticks it may move on)."""
        self._learn((x, y))
        return STAY, [(BROADCAST, self.cell_message(x, y))]



def _towards(a: tuple[int, int], b: tuple[int, int]) -> int | None:
    return {(0, -1): NORTH, (1, 0): EAST, (0, 1): SOUTH, (-1, 0): WEST}.get((b[0] - a[0], b[1] - a[1]))
