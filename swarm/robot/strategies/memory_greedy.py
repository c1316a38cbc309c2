"""``memory-greedy-v2``: a documented reconstruction of the memory-greedy baseline of the paper.

X. Yu, Y. Wu, X.-M. Sun, W. Zhou, "A memory-greedy policy with guaranteed convergence for accelerating
reinforcement learning", Journal of Autonomous Vehicles and Systems 1(1), 011005, 2021. Only its abstract is
public: tabular Q-learning whose exploration replaces epsilon-greedy's random actions by a *memory* of what
the agent already did. The paper under study (Latif et al. 2023) uses it as a baseline and says only that
robots "share only the current state and observed region with other robots" (Experimental Evaluation).
Everything below is therefore our reading, chosen so that each part can be switched off and measured.

Why a second version: in ``memory-greedy-v1`` the learned values never changed a decision (its candidates
were always untried actions, whose Q is always 0, so "greedy" was always the random tie-break; with the update
removed, 102 of 102 episodes were bit-identical). Here Q is what brings a robot back to unexplored ground.

Learning (tabular, state = cell, actions = N, E, S, W):

* **Eq. 1 on every real transition** (the paper's update, ``Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma
  max_a' Q(s',a'))``), reward ``new`` for entering a cell nobody it heard of had explored, ``revisit`` for
  entering an explored cell, ``refused`` for a move arbitration refused (then ``s' = s``).
* **Replay of the memory**: each tick ``replay`` sweeps of the same update over every transition the robot
  knows, i.e. every (cell, action) of a cell whose walls it has sensed or received (``share_walls``): a
  learned deterministic model, replayed as in Dyna-Q / Lin's experience replay. Rewards are those of the
  current map: ``new`` into an unexplored cell, ``revisit`` into an explored one, ``refused`` for a pair
  refused in the last ``block_ticks`` ticks or into a cell a teammate was heard in this tick. A cell the
  robot knows nothing of beyond the mark (unexplored, or explored by a teammate whose walls it was not sent)
  is terminal with value 0: what lies beyond is unknown. So Q(s, a) is the discounted value of the nearest
  new ground, or of the nearest cell it has yet to see, along known paths.

Policy (the memory is ``tried[s, a]``, the actions already taken in each state):

1. **memory**: among the open moves of ``s`` not yet tried in ``s`` that lead to a cell not known to be
   explored, the greedy one on Q (ties: the robot's own seeded stream). This is where epsilon-greedy would
   draw a random action; here randomness is confined to actions the memory says are new.
2. **greedy**: otherwise the greedy open move on Q (ties: own stream), which with learning is a shortest known
   path to the nearest unexplored (else unseen) cell. A robot whose map holds no such cell stays, or steps to
   a random open neighbour if a teammate was heard next to it (an idle robot must not plug a corridor); after
   ``escape_after`` refused moves in a row it makes one random open move (deadlock breaker).

With ``learn`` false Q stays 0: step 1 still walks into new cells (a randomised depth-first descent), but
step 2 is a random walk over tried moves. With ``planner=bfs`` nothing is learned either (no Eq. 1, no
replay), and Q in steps 1 and 2 is replaced by minus the BFS distance over the known map from the cell an action
enters to the nearest unexplored cell, else to the nearest cell not yet sensed (the replay's terminal cells):
the same policy planning without learning, which is the ablation that asks whether learning matters
(docs/strategies.md); ``learn=false`` removes the planning too.

Message (one broadcast per tick, as dfs): ``[x, y, walls]`` with ``share_walls`` (default, so that every
strategy of the paper's comparison sends the observed cell: docs/strategies.md, "Fair messages"), else
``[x, y]``; the receiver marks the cell explored (and learns its walls). 4 (3) bytes of msgpack on mazes up to
128 x 128, whatever the team size.

``share_intent`` (default false; swarm.robot.intent): the message is ``[x, y, walls, target x, target y,
cost]``, 7 bytes; memory-greedy has no goal cell of its own, so its target is the unexplored cell nearest (BFS
over the known map) to the cell its move enters, where its greedy values lead once they have converged. A
receiver treats the cells teammates of lower id claim as no new ground: the replay rewards entering them as a
revisit (``planner=bfs``: they are not goals), and its memory step prefers untried moves into unclaimed cells;
unless every unexplored cell is claimed.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from swarm.grid import BROADCAST, EAST, NORTH, SOUTH, STAY, WEST, move_target
from swarm.robot import kernels
from swarm.robot.intent import IntentMixin, nearest_unexplored, prefer_unclaimed_mask, share_intent_param
from swarm.robot.kernels import map_distances
from swarm.robot.search import TransitionModel, bfs, flat_arrays, random_open_move
from swarm.robot.strategies.commrl import PLANNER, q_update, stencil, sweep
from swarm.robot.strategies.policy_file import policy_param, weights
from swarm.robot.strategy import COMM, SHARE_WALLS, Outgoing, Param, Strategy

MOVES = (NORTH, EAST, SOUTH, WEST)  # action index a <-> move MOVES[a]
#: Q of an action a wall blocks (kept in the table so the max over a row needs no mask).
BIG = 1e9

PARAMS = {
    "share_walls": SHARE_WALLS,
    "learn": Param(bool, True, "apply Eq. 1 and the replay (false: Q stays 0, the ablation of learning)"),
    "alpha": Param(float, 0.5, "learning rate of Eq. 1", lo=0.0, hi=1.0),
    "gamma": Param(float, 0.9, "discount factor", lo=0.0, hi=0.999),
    "new": Param(float, 1.0, "reward for entering an unexplored cell", lo=-100, hi=100),
    "revisit": Param(float, -0.1, "reward for entering an explored cell", lo=-100, hi=100),
    "refused": Param(float, -0.5, "reward of a refused move, and of entering a teammate's cell",
                     lo=-100, hi=100),
    "replay": Param(int, 24, "replay sweeps of Eq. 1 over the known transitions per tick", lo=0, hi=1000),
    "block_ticks": Param(int, 3, "ticks a refused (cell, action) keeps the refused reward", lo=0, hi=1000),
    "escape_after": Param(int, 3, "refused moves in a row before one random open move", lo=1, hi=1000),
    "repel": Param(float, 0.0, "cost of entering a cell near a teammate heard within 2 ticks, times "
                               "(1/max(m, 1/2) - 1/3) at Manhattan distance m < 3 (a policy weight)",
                   lo=0.0, hi=100),
    "mate_land": Param(float, 0.0, "cost of entering a cell only teammates explored (a policy weight)",
                       lo=-100, hi=100),
    **COMM,
    "planner": PLANNER,
    "share_intent": share_intent_param(False),
}
#: The parameters a trained policy sets (swarm.robot.strategies.policy_file): the weights of the reward's terms.
POLICY_WEIGHTS = ("new", "revisit", "refused", "repel", "mate_land")
PARAMS["policy"] = policy_param("memory-greedy-v2", POLICY_WEIGHTS, PARAMS)


class MemoryGreedy(IntentMixin, Strategy):
    """Q-learning with replay of the known transitions, exploration driven by a memory of tried actions."""

    id = "memory-greedy-v2"
    PARAMS = PARAMS
    POLICY_WEIGHTS = POLICY_WEIGHTS
    #: The first version's policy (memory-greedy-v1): no replay; the stored path, then BFS (see below).
    _PATH: ClassVar[bool] = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.params.get("policy"):
            self.params.update(weights(self.params["policy"], self.id, POLICY_WEIGHTS, PARAMS))
        self._stencil = stencil(self.params.get("repel", 0.0), 3)
        n = self.map.width * self.map.height
        self.model = TransitionModel(self.map.width, self.map.height)
        self._Qa = np.zeros((4, n))  # action-major; Q[s, a] is the view below
        self.Q = self._Qa.T
        self.tried = np.zeros((n, 4), dtype=bool)
        self._blocked_until = np.zeros((4, n), dtype=np.int64)
        self._blocked_latest = 0  # the latest tick any pair stays blocked until
        self._last: tuple[int, int, int, bool] | None = None  # (s, a, s' expected, entered new ground)
        self._refused = 0
        # The first version's stored path (newest last) and last move (s, a, dst, new ground, kind).
        self.path: list[tuple[int, int]] = []
        self._pending: tuple[int, int, tuple[int, int], bool, str] | None = None
        #: planner=bfs: nothing is learned, and this tick's BFS values of the current cell's actions replace Q.
        self._plain = self.params.get("planner", "learned") == "bfs"
        self._bfs: np.ndarray | None = None
        #: The target it announces with share_intent: (cell, path cost in ticks), or (None, -1).
        self.heading: tuple[tuple[int, int] | None, int] = (None, -1)

    def _refresh(self) -> None:
        model = self.model
        parts = [getattr(model, a, None) for a in ("known", "_walls_seen", "inside", "_legal_a", "_nxt_a")]
        if type(model) is TransitionModel and all(isinstance(a, np.ndarray) for a in parts) \
                and BIG == kernels.BIG:
            # In C, the model's refresh and the Q rows of its new cells at once (the same writes); None: the
            # kernels are off, and the model refreshes itself.
            fast = kernels.commrl_refresh(self.map, *parts[:4], self._Qa, parts[4], self)
            if fast is not None:
                if fast is not False:
                    model.li, model.src_l, model.nxt_l = fast
                return
        new, rows = self.model.refresh(self.map)
        if new.size:
            q = self.Q[new]
            self.Q[new] = np.where(rows, np.where(q <= -BIG, 0.0, q), -BIG)

    def _learn(self, t: int, s: int) -> None:
        """Eq. 1 on last tick's transition, then the replay sweeps over the known transitions."""
        p = self.params
        alpha, gamma = p["alpha"], p["gamma"]
        model, m = self.model, self.map
        if self._last is not None:
            ps, pa, expected, new = self._last
            if s != expected:
                self._refused += 1
                self._blocked_until[pa, ps] = t + p["block_ticks"]
                self._blocked_latest = max(self._blocked_latest, t + p["block_ticks"])
                r, s2 = p["refused"], ps
            else:
                self._refused = 0
                r, s2 = (p["new"] if new else p["revisit"]), s
            if p["learn"] and not self._plain:
                nxt = float(self.Q[s2].max()) if model.known[s2] and m.visited.ravel()[s2] else 0.0
                self.Q[ps, pa] = (1.0 - alpha) * self.Q[ps, pa] + alpha * (r + gamma * nxt)
            self._last = None
        if not p["learn"] or not p["replay"] or self._plain:
            return
        li, nl = model.li, model.nxt_l
        visited = m.visited.ravel()
        W = m.width
        taken = self._taken(visited)
        occupied = [ty * W + tx for tx, ty, heard in self.teammates.values() if heard == t]
        occ = None
        if occupied:
            occ = np.zeros(visited.size, dtype=bool)
            occ[occupied] = True
        pen = None
        if p["repel"]:
            near = [(tx, ty) for tx, ty, heard in self.teammates.values() if t - heard <= 2]
            if near:
                pen = np.zeros(visited.size)
                dx, dy, val = self._stencil
                T = np.asarray(near)
                cx, cy = T[:, 0:1] + dx, T[:, 1:2] + dy
                ok = (cx >= 0) & (cx < W) & (cy >= 0) & (cy < m.height)
                np.add.at(pen, (cy * W + cx)[ok], np.broadcast_to(val, ok.shape)[ok])
        blocked = self._blocked_until.ravel() if self._blocked_latest > t else None
        own = m.own.ravel()
        # In C, the rewards below and the sweeps in one call (the same operations); False: numpy.
        if isinstance(model.known, np.ndarray) and kernels.mg_replay(
                self, self._Qa, li, nl, taken, occ, blocked, t, p["new"], p["revisit"], p["refused"],
                p["mate_land"], visited, own, model.known, pen, alpha, gamma, p["replay"]):
            return
        R = np.where(taken[nl], p["revisit"], p["new"])
        if occ is not None:
            R = np.where(occ[nl], p["refused"], R)
        if blocked is not None:  # else no pair is blocked and this would leave R as it is
            R = np.where(blocked[li] > t, p["refused"], R)
        if p["mate_land"]:
            R = R - p["mate_land"] * (visited & ~own)[nl]
        if pen is not None:
            R = R - pen[nl]
        # Terminal (value 0) where the robot knows nothing beyond the mark: unexplored or unsensed cells.
        cont = (visited & model.known)[nl]
        sweep(self._Qa, li, nl, R, alpha, gamma, p["replay"], cont)

    def _bfs_values(self, s: int) -> np.ndarray:
        """``planner=bfs``: the value of each action of ``s`` is minus the BFS distance over the known map from
        the cell it enters to the nearest unexplored cell, else (none reachable) to the nearest cell not yet
        sensed: the cells the replay treats as terminal (-1e9 where none is reachable or a wall blocks)."""
        m = self.map
        walls, sensed = flat_arrays(m)
        W, H = m.width, m.height
        dist = map_distances(m, np.flatnonzero(~self._taken(m.visited.ravel())))
        if dist[s] < 0:
            dist = map_distances(m, np.flatnonzero(~sensed))
        d = dist[self.model.nxt_all[s]]
        return np.where(self.model.legal[s] & (d >= 0), -d.astype(np.float64), -BIG)

    def _taken(self, visited: np.ndarray) -> np.ndarray:
        """The cells that are no new ground to head for: the explored ones and, with share_intent, those a
        teammate claims, unless every unexplored cell is claimed (swarm.robot.intent)."""
        claims = self.claims()
        if not claims:
            return visited
        return ~prefer_unclaimed_mask(~visited, claims)

    def _greedy(self, s: int, actions: list[int]) -> int:
        q = self._bfs[actions] if self._plain else self.Q[s, actions]
        best = np.flatnonzero(q == q.max())
        return actions[int(best[0]) if best.size == 1 else int(best[int(self.rng.integers(best.size))])]

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        if self._PATH:
            return self._path_decide(t, x, y)
        m = self.map
        W = m.width
        s = y * W + x
        self._refresh()
        if self._plain:
            self._bfs = self._bfs_values(s)
        self._learn(t, s)
        out: Outgoing = [(BROADCAST, self.cell_message(x, y))]
        legal = np.flatnonzero(self.model.legal[s]).tolist()
        move = STAY
        if legal:
            visited = m.visited.ravel()
            nxt = self.model.nxt_all[s]
            fresh = [a for a in legal if not visited[nxt[a]] and not self.tried[s, a]]
            if self.share_intent and len(fresh) > 1:  # the untried moves into cells no teammate claims
                taken = self._taken(visited)
                fresh = [a for a in fresh if not taken[nxt[a]]] or fresh
            # Anything left to find: a cell not known explored, or explored but not yet seen by this robot.
            todo = not (visited.all() and m.sensed.all())
            if self._refused >= self.params["escape_after"]:
                self._refused = 0
                move = random_open_move(self, x, y)
            elif fresh:
                move = MOVES[self._greedy(s, fresh)]
            elif todo:
                move = MOVES[self._greedy(s, legal)]
            elif any(heard == t and abs(tx - x) + abs(ty - y) == 1
                     for tx, ty, heard in self.teammates.values()):
                move = random_open_move(self, x, y)  # nothing to do: step out of a teammate's way
        if move != STAY:
            a = MOVES.index(move)
            self.tried[s, a] = True
            nx, ny = move_target(x, y, move)
            self._last = (s, a, ny * W + nx, not bool(m.visited[ny, nx]))
        if self.share_intent:
            # The target: the unexplored cell nearest to the cell it enters (where its greedy values lead).
            self.heading = (None, -1)
            if move != STAY:
                target, d = nearest_unexplored(self, ny * W + nx, self.claims())
                self.heading = (target, (d + 1) * self.me.speed) if target is not None else (None, -1)
            out = [(BROADCAST, self.announce(x, y, *self.heading))]
        return move, out


    # -- heterogeneous teams (swarm.team) -------------------------------------------------------------------
    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: learn last tick's transition and replay, say where it
        is, stay (no action is tried, so the memory sees only the ticks it may move on)."""
        if self._PATH:
            self._path_learn((x, y))
            return STAY, [(BROADCAST, self.cell_message(x, y))]
        self._refresh()
        self._learn(t, y * self.map.width + x)
        return STAY, [(BROADCAST, self.announce(x, y, *self.heading))]

    # -- memory-greedy-v1's policy (the stored path; Q learned only on real transitions) -----------------
    def _path_learn(self, here: tuple[int, int]) -> None:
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
        if p["learn"] and p.get("planner", "learned") == "learned":
            self.Q[s, a] = q_update(self.Q[s, a], r, nxt, p["alpha"], p["gamma"])

    def _path_go(self, s: int, move: int, here: tuple[int, int], kind: str) -> int:
        a = MOVES.index(move)
        dst = move_target(here[0], here[1], move)
        self.tried[s, a] = True
        self._pending = (s, a, dst, not bool(self.map.visited[dst[1], dst[0]]), kind)
        return move

    def _path_decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """memory-greedy-v1's decide: untried actions towards unexplored cells, greedy on Q; else the stored
        path backwards; else a shortest known path to the nearest unexplored (else unsensed) cell."""
        m = self.map
        W = m.width
        here = (x, y)
        s = y * W + x
        self._path_learn(here)
        out: Outgoing = [(BROADCAST, self.cell_message(x, y))]
        # 1. untried actions towards cells not known to be explored, greedy on Q, ties by the own stream.
        cand = [(mv, nx, ny) for mv, nx, ny in m.open_moves(x, y)
                if not m.visited[ny, nx] and not self.tried[s, MOVES.index(mv)]]
        if cand:
            q = np.array([self.Q[s, MOVES.index(mv)] for mv, _, _ in cand])
            best = np.flatnonzero(q == q.max())
            pick = int(best[0]) if best.size == 1 else int(best[int(self.rng.integers(best.size))])
            self.path.append(here)
            return self._path_go(s, cand[pick][0], here, "forward"), out
        # 2. replay the stored path backwards.
        if self.path:
            if self._refused >= self.params["escape_after"]:
                self._refused = 0
                move = random_open_move(self, x, y)
                if move != STAY:
                    self.path.append(here)
                    return self._path_go(s, move, here, "side"), out
            px, py = self.path.pop()
            move = _towards(here, (px, py))
            if move is None or not m.can_move(x, y, move):  # not adjacent (cannot happen): drop the path
                self.path.clear()
            else:
                return self._path_go(s, move, here, "back"), out
        # 3. greedy path to the nearest unexplored cell, else to the nearest unsensed one.
        walls, sensed = flat_arrays(m)
        occupied = {ty * W + tx for tx, ty, heard in self.teammates.values() if t - heard <= 1} - {s}
        d, first = bfs(walls, sensed, W, m.height, s, occupied)
        for goal in (~m.visited.ravel(), ~m.sensed.ravel()):
            cells = np.flatnonzero((d > 0) & goal)
            if cells.size:
                c = int(cells[int(np.argmin(d[cells]))])
                if self._refused >= self.params["escape_after"]:
                    self._refused = 0
                    move = random_open_move(self, x, y)
                else:
                    move = int(first[c])
                return (self._path_go(s, move, here, "greedy") if move != STAY else STAY), out
        mates = self.teammates.values()
        if any(t - heard <= 1 and abs(tx - x) + abs(ty - y) == 1 for tx, ty, heard in mates):
            move = random_open_move(self, x, y)  # nothing to do: step out of a teammate's way
            if move != STAY:
                return self._path_go(s, move, here, "greedy"), out
        return STAY, out


def _towards(a: tuple[int, int], b: tuple[int, int]) -> int | None:
    return {(0, -1): NORTH, (1, 0): EAST, (0, 1): SOUTH, (-1, 0): WEST}.get((b[0] - a[0], b[1] - a[1]))
