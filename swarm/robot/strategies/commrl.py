"""``commrl-v2``: the paper's communication-efficient cooperative Q-learning (Latif, Song, Parasuraman 2023).

Where the paper is precise this follows it; where it is vague every choice is written down below with the
paragraph it interprets (section / subsection and a short quote). "the paper" is ``shared/paper/``. Parameter
names are in lower case (``--param sweeps=6``); upper-case names below are the same parameters.

What changed from ``commrl-v1`` (kept loadable, ``commrl_v1.py``): in v1 the received Q-values did nothing
measurable (the sweeps overwrite them: 12 sweeps with alpha 0.5 leave 2^-12 of any value; ignoring them
changed ticks to 99% by -1.0 [-2.6, +0.6], 51 episodes). v2 adds (a) the **intent** a teammate's Q-values
carry (item 6), the one thing in them a receiver that shares the walls cannot compute itself; (b)
``share_walls`` false, a message without walls, in which received Q-values are the receiver's only news of
the ground teammates explored (item 5; a robot then also walks into teammates' cells it has not seen when
nothing else is left, item 4); (c) policy weights for terms of the reward (item 3), zero by default, that
``python -m experiments.train`` learns over episodes (Algorithm 1) and ``--param policy=FILE`` loads.

What a robot does each tick
===========================

1. **Eq. 1, on the transition it just made.** State ``s`` = its cell, actions = N, E, S, W (only those its map
   knows to be open). After moving from ``s`` with action ``a`` to ``s'`` and receiving reward ``r``::

       Q(s, a) <- (1 - ALPHA) Q(s, a) + ALPHA (r + GAMMA max_a' Q(s', a'))

   (III "Reinforcement Learning", Eq. 1; the paper prints ``max Q_t(s_{t+1}, a_t)``, read as the usual
   ``max_a'``.) A refused move (arbitration, DESIGN section 3) is a transition ``s -> s`` with reward
   ``-COLLISION`` (III intro: "they receive rewards for discovering new areas and penalties for collisions").

2. **Learning iterations on the known map (Dyna-style replay of Eq. 1).** The paper says a sub-maze "only
   needs a few iterations to complete the learning" (III "Procedure") without saying what an iteration is.
   Here an iteration is one synchronous sweep of the *same* Eq. 1 update over every (cell, action) pair of the
   robot's known map, whose transitions the robot knows from sensed walls (a learned deterministic model, as
   in Sutton's Dyna-Q); ``SWEEPS`` sweeps per tick. Without them a single online Q-learner needs many episodes
   for one maze, and the paper's episode loop (Algorithm 1, "for each episode") has no counterpart in a
   one-shot exploration run. Cells not yet explored are terminal (value 0): reaching one ends the sub-task
   "get to new ground".

3. **Reward, Eq. 2 read for one robot and for exploration.**
   ``R_t = sum_i [alpha_i (1/d_{i,t} - 1/d_{i,t-1}) + beta_i (1 - 1/d_{i,t})]`` (III "Reinforcement
   Learning", Eq. 2). Choices:

   * *the goal* ("d_{i,t} is the distance of a robot i from the goal"): exploration has no single goal cell,
     so ``d`` is the geodesic distance on the robot's known map to the nearest cell not yet explored, counted
     in cells with the goal cell itself at 1 (``d = BFS moves + 1``, so ``1/d`` is defined on the goal, where
     it is 1; cells with no known path to a goal have ``1/d = 0``). While its own sub-maze still has a
     reachable unexplored cell, only those cells are goals (item 5).
   * *the sum over N robots*: each robot learns from its own term ``i = self``; the teammates' terms do not
     depend on its action. ``alpha_i = ALPHA_R``, ``beta_i = BETA_R`` for every robot ("constants that
     represent the reward for each robot"). ``BETA_R`` is negative, so ``beta (1 - 1/d)`` is a cost of
     standing away from the goal, 0 next to it; with a positive beta Eq. 2 would pay robots for staying far
     from the goal.
   * *looping back*: "This reward function produces a negative reward whenever the agent has looped back and
     no reward otherwise" (after Eq. 2). Moving away from the goal already makes the first term negative; on
     top, entering a cell already explored (by itself or a teammate it heard) costs ``REVISIT``.
   * *repelling*: "We integrate a repelling mechanism similar to potential field-based strategies to avoid
     inter-robot collisions" (Conclusion) and "avoiding inter-robot collisions and path overlaps" (Abstract).
     Entering a cell at Manhattan distance ``m`` of a teammate's last known cell (heard within ``REPEL_TICKS``
     ticks) costs ``KAPPA * max(0, 1/max(m, 1/2) - 1/RHO)`` (Khatib's repulsive potential, cut off at
     ``RHO``).
   * rewards of the replayed transitions (item 2) are computed on the current map; the reward of the real
     transition (item 1) on the map the robot had when it chose the action.
   * *policy weights* (zero unless a trained policy or ``--param`` sets them): ``OWN_BONUS`` for entering a
     cell of the own sub-maze, ``-MATE_LAND`` for entering a cell only teammates explored, ``GAIN / 4`` per
     unexplored known-open neighbour of the cell entered. Algorithm 1's "reward functions R_1, ..., R_n" are
     read as these terms, and its policy update as learning their weights (``POLICY_WEIGHTS``: ALPHA_R,
     BETA_R, REVISIT, KAPPA, INTENT, OWN_BONUS, MATE_LAND, GAIN) across episodes (experiments/train.py).

4. **Policy**: greedy on Q over the open actions (Algorithm 1, "Take action a according to the agent's policy
   pi"; the paper names no exploration rule), ties broken by the robot's own seeded stream, ``EPSILON`` = 0 so
   no random actions: exploration comes from the reward's goal being the unexplored cells. A robot whose map
   has no reachable unexplored cell left stays put, unless a teammate was heard next to it, then it steps to a
   random open neighbour (so an idle robot never plugs a corridor). After ``ESCAPE_AFTER`` refused moves in a
   row it makes one random open move (its own stream), which breaks head-on deadlocks. When no unexplored cell
   is reachable but the map holds cells teammates explored whose walls the robot was not sent (only with
   ``share_walls`` false), those cells are the goals: it goes to see them, as new ground may lie beyond.

5. **Sub-mazes and Q_cop** (III "Procedure": "Given the target maze M, it is divided into multiple sub-mazes",
   "Multiple robots use Q-learning to explore these sub-mazes at the same time", "Combine these Q tables as
   the initialized Q table of the target maze, called Q_cop", "based on Q_cop, the robot completes the
   exploration of the target maze M"). The division is not given; here each cell belongs to the robot whose
   start cell is nearest (squared Euclidean distance, ties to the lower id): the Voronoi cells of the start
   cells, which are the four quadrants for the four corner starts of the paper and generalise to any N. The
   start cells are the project's deterministic ones (``world.maze.start_cells``; the paper: "Initial positions
   ... are known"). Phase 1: the goals are the unexplored cells of the robot's own sub-maze; once none is
   reachable on its map it continues on the whole maze (phase 2, goals = every unexplored cell) with its
   table, which by then holds the Q-values received from the teammates: Q_cop. The combination is done as
   messages arrive (III "Swarm robot cooperation": "When another robot receives the information, it will
   update the received Q value in its Q table"): a received Q-vector replaces the entry of a cell outside the
   receiver's own sub-maze (the sender learned it) and is averaged with the receiver's own entry inside it.
   The sweeps then refine Q_cop. With the walls shared, the sweeps recompute those entries from the
   receiver's own map within a tick, so the merge has no lasting effect; without them (``share_walls``
   false) a merged row belongs to a cell the receiver has not sensed, which the sweeps never overwrite: its
   value (the sender's estimate of the way on from there) is what the receiver bootstraps from when it
   considers entering it.

6. **Intent** (Abstract: "avoiding inter-robot collisions and path overlaps"; III "Swarm robot cooperation":
   the message carries "its Q-Value for each direction"). A teammate's Q-values for its current cell say
   which way it is about to go: when their maximum is unique, the receiver takes the cell that action leads
   to as the teammate's next cell and adds the repelling potential of item 3 around it too, weighted
   ``INTENT``, for ``REPEL_TICKS``. This is what ``share_q`` switches besides the merge; it is the one part of
   a Q-vector a receiver with the same map cannot compute itself.

Message
=======

"we only share the current position of a robot_i, its Q-Value for each direction, and mark the current
situation as explored" (III "Swarm robot cooperation"). One broadcast per tick, a msgpack ``bin`` of 13 bytes
(15 on the wire): ``struct "<HHB4e"`` = x, y (uint16), the explored mark (uint8, 1 = "the cell at x, y is
explored"), and Q(s, N), Q(s, E), Q(s, S), Q(s, W) of the current cell quantised to IEEE float16 (3
significant digits; values clipped to +-65504). An action blocked by a wall has no Q-value; it is sent as
-inf, which is how the receiver "update[s] the local map" with that cell's walls, so cells teammates explored
can be planned through. The size is the same every tick, on every maze up to 65535 x 65535 and for any team
size: the message never grows with the maze (tests check 16x16 against 32x32).

With ``share_walls`` false the record is the same size but carries no walls: the mark is 2 (explored, walls
not given), -inf appears only for moves off the grid (which every robot knows), and an action a wall blocks
is sent with the value of the cell's best open action, so neither the values nor their pattern tell a wall.

With ``share_intent`` (default false; swarm.robot.intent) the record is 17 bytes (19 on the wire): it ends with
the target cell, x, y as uint16 (0xFFFF, 0xFFFF: none), the goal its distance field leads to from the cell it
enters; a receiver's goals (item 3) leave out the cells teammates of lower id claim, as long as an unclaimed
goal is reachable. (The intent of item 6, read from the Q-values, is the next cell; this is the goal.)

What is not followed
====================

* Algorithm 1 ("Update agent's policy pi using gradient ascent on R", per-episode reward functions
  ``R_i(s_0, s_T)``) describes an episodic policy-gradient loop beside the tabular Q-learning of Eq. 1 and
  the "Procedure" list. Within one run we follow Eq. 1 and "Procedure"; across runs the episode loop is
  ``python -m experiments.train`` (gradient ascent on the episode return, estimated by evolution
  strategies, over the reward's weights ``POLICY_WEIGHTS``), whose result is loaded with ``policy``.
* The objective ``max_pi {P_a^pi(t) - lambda E_t(a|pi)}`` (III "Reinforcement Learning", first equation) is
  not optimised directly; its per-step cost ``lambda`` is played by ``BETA_R`` and ``REVISIT``.
* Eq. 1's ``alpha`` ("controls the balance between the coverage and delay") is the learning rate ``ALPHA``;
  Eq. 2's ``alpha_i`` is a different constant, ``ALPHA_R``.
* Robots "of different types ... different speeds and sensor ranges" (III intro): all robots here are alike
  (one cell per tick, micromouse sensing of the current cell).
* Messages arrive one tick after they are sent (lockstep, DESIGN section 3), so teammates' cells used by the
  repelling term are one tick old.

Parameters (``PARAMS``; defaults): share_walls true, share_q true, alpha 0.5, gamma 0.95, sweeps 12,
alpha_r 1.0, beta_r -0.5, revisit 0.2, collision 1.0 (the collision memory lasts block_ticks = 3 ticks in
the model), kappa 0.5, rho 3, repel_ticks 2, intent 1.0, own_bonus 0, mate_land 0, gain 0, epsilon 0,
escape_after 3, policy "" (none), planner learned (``bfs``: no learning, the moves and the sent
values come from plain BFS distances over the known map, ``CommRL._bfs_decide``). The v1 constants were
chosen by the previous version's author on the 17 paper mazes; tuning them with the same budget as every
other strategy's, on training mazes only, kept them (docs/strategies.md, "Equal tuning").
"""

from __future__ import annotations

import functools
import struct
from itertools import compress, repeat
from typing import Any, ClassVar

import numpy as np

from swarm.grid import BROADCAST, DIRS, EAST, NORTH, SOUTH, STAY, WEST, move_target, start_cells
from swarm.robot import intent, kernels, kernels_commrl_c
from swarm.robot.kernels import map_distances
from swarm.robot.search import random_open_move
from swarm.robot.strategies.policy_file import policy_param, weights
from swarm.robot.strategy import COMM, SHARE_WALLS, Outgoing, Param, Strategy

#: How a learner picks its move: its learned values, or plain BFS distances over the known map (the ablation of
#: learning that keeps the planning; shared with memory_greedy.py).
PLANNER = Param(str, "learned", "learned: greedy on the learned Q-values; bfs: no learning, greedy on minus the "
                                "BFS distance (known map) from the cell entered to the nearest goal",
                choices=("learned", "bfs"), omit_default=True)
#: Declared parameters (``--param NAME=VALUE``).
PARAMS = {
    "share_walls": SHARE_WALLS,
    "share_q": Param(bool, True, "merge the Q-values teammates send into the own table (false: ignore them)"),
    "alpha": Param(float, 0.5, "learning rate of Eq. 1", lo=0.0, hi=1.0),
    "gamma": Param(float, 0.95, "discount factor of Eq. 1", lo=0.0, hi=0.999),
    "sweeps": Param(int, 12, "learning sweeps of Eq. 1 over the known map per tick", lo=0, hi=1000),
    "alpha_r": Param(float, 1.0, "Eq. 2's alpha_i: weight of getting closer to the goal", lo=-100, hi=100),
    "beta_r": Param(float, -0.5, "Eq. 2's beta_i: weight of (1 - 1/d), negative = a cost", lo=-100, hi=100),
    "revisit": Param(float, 0.2, "cost of entering a cell already explored", lo=0.0, hi=100),
    "collision": Param(float, 1.0, "cost of a refused move", lo=0.0, hi=100),
    "block_ticks": Param(int, 3, "ticks a refused (cell, action) keeps its cost in the model", lo=0, hi=1000),
    "kappa": Param(float, 0.5, "weight of the repelling potential around teammates", lo=0.0, hi=100),
    "rho": Param(int, 3, "cut-off of the repelling potential (Manhattan)", lo=1, hi=64),
    "repel_ticks": Param(int, 2, "teammates heard within this many ticks repel", lo=0, hi=1000),
    "intent": Param(float, 1.0, "weight of the repelling potential around the cell a teammate's received "
                                "Q-values say it enters next (needs share_q)", lo=0.0, hi=100),
    "own_bonus": Param(float, 0.0, "reward for entering a cell of the own sub-maze (a policy weight)",
                       lo=-100, hi=100),
    "mate_land": Param(float, 0.0, "cost of entering a cell only teammates explored (a policy weight)",
                       lo=-100, hi=100),
    "gain": Param(float, 0.0, "reward per unexplored known-open neighbour of the cell entered, / 4 (a policy "
                              "weight)", lo=-100, hi=100),
    "epsilon": Param(float, 0.0, "probability of a random open move (epsilon-greedy)", lo=0.0, hi=1.0),
    "escape_after": Param(int, 3, "refused moves in a row before one random open move", lo=1, hi=1000),
    **COMM,
    "planner": PLANNER,
    "share_intent": intent.share_intent_param(False),
}
#: The parameters a trained policy sets (swarm.robot.strategies.policy_file): the weights of the reward's terms.
POLICY_WEIGHTS = ("alpha_r", "beta_r", "revisit", "kappa", "intent", "own_bonus", "mate_land", "gain")
PARAMS["policy"] = policy_param("commrl-v2", POLICY_WEIGHTS, PARAMS)
ALPHA, GAMMA = PARAMS["alpha"].default, PARAMS["gamma"].default

#: Wire format of one message: x, y, explored mark, four float16 Q-values (N, E, S, W).
MESSAGE = struct.Struct("<HHB4e")
EXPLORED = 1  # explored, and -inf marks the walls
EXPLORED_NO_WALLS = 2  # explored, walls not given (-inf only off the grid)
F16_MAX = 65504.0
#: Q of an action a wall blocks (kept in the table so max over a row needs no mask).
BIG = 1e9
MOVES = (NORTH, EAST, SOUTH, WEST)  # action index a <-> move MOVES[a]
BITS = tuple(DIRS[m][2] for m in MOVES)


def stencil(kappa: float, rho: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets within Manhattan distance < rho and their repelling cost kappa * (1/max(m, 1/2) - 1/rho)."""
    offs = [(dx, dy) for dy in range(-rho, rho + 1) for dx in range(-rho, rho + 1) if abs(dx) + abs(dy) < rho]
    dx = np.array([o[0] for o in offs])
    dy = np.array([o[1] for o in offs])
    m = np.maximum(np.abs(dx) + np.abs(dy), 0.5)
    return dx, dy, kappa * (1.0 / m - 1.0 / rho)


@functools.lru_cache(maxsize=16)
def stencil_table(width: int, height: int, rho: int) -> np.ndarray:
    """Per cell of a width x height map, the cells of its stencil of cut-off ``rho`` (:func:`stencil`'s
    offsets; width * height where one is off the map): read-only, shared by every robot of a process with
    the same map and cut-off (the rows of the teammates' cells are then in cache for all of them)."""
    n = width * height
    dx, dy, _ = stencil(1.0, rho)
    ys, xs = np.divmod(np.arange(n), width)
    cx, cy = xs[:, None] + dx, ys[:, None] + dy
    ok = (cx >= 0) & (cx < width) & (cy >= 0) & (cy < height)
    table = np.where(ok, cy * width + cx, n)
    table.setflags(write=False)
    return table


def q_update(q: float, r: float, next_max: float, alpha: float = ALPHA, gamma: float = GAMMA) -> float:
    """Eq. 1 of the paper: ``(1 - alpha) q + alpha (r + gamma next_max)``."""
    return (1.0 - alpha) * q + alpha * (r + gamma * next_max)


def sweep(Qa: np.ndarray, li: np.ndarray, nl: np.ndarray, R: np.ndarray, alpha: float, gamma: float,
          sweeps: int, cont: np.ndarray | None = None) -> None:
    """``sweeps`` synchronous sweeps of Eq. 1 over the legal pairs, in place on the action-major table ``Qa``
    (pair k: flat index ``li[k] = a * n + cell``, leading to cell ``nl[k]``, reward ``R[k]``)::

        Q[li] = (1 - alpha) Q[li] + alpha (R + gamma V[nl]),  V = max(max(Q_N, Q_E), max(Q_S, Q_W))

    with ``V`` taken as 0 where ``cont`` is False (a terminal next cell). In C when the compiled kernels are
    on (swarm.robot.kernels says why the bits are the same), else :func:`sweep_numpy`.
    """
    n = Qa.shape[1]
    nxt = nl if cont is None else np.where(cont, nl, n)
    if not kernels.sweep(Qa, nxt, li, R, alpha, gamma, 1.0 - alpha, sweeps):
        sweep_numpy(Qa, li, nxt, R, alpha, gamma, sweeps)


def sweep_numpy(Qa: np.ndarray, li: np.ndarray, nxt: np.ndarray, R: np.ndarray, alpha: float, gamma: float,
                sweeps: int) -> None:
    """:func:`sweep` in numpy (``nxt``: the cell each pair leads to, ``n`` for a terminal one): the same
    operations in the same order as the line above, into buffers allocated once (the bits do not change); V
    has one extra cell, always 0, that terminal pairs read."""
    n = Qa.shape[1]
    Qf = Qa.reshape(-1)
    V = np.zeros(n + 1)
    Vn = V[:n]
    side = np.empty(n)
    k = li.size
    keep, new = np.empty(k), np.empty(k)
    stay = 1.0 - alpha
    for _ in range(sweeps):
        np.maximum(Qa[0], Qa[1], out=Vn)
        np.maximum(Qa[2], Qa[3], out=side)
        np.maximum(Vn, side, out=Vn)
        np.take(V, nxt, out=new)
        np.multiply(gamma, new, out=new)
        np.add(R, new, out=new)
        np.multiply(alpha, new, out=new)
        np.take(Qf, li, out=keep)
        np.multiply(stay, keep, out=keep)
        np.add(keep, new, out=keep)
        Qf[li] = keep


def sub_maze_owner(width: int, height: int, n_robots: int) -> np.ndarray:
    """Flat array: the robot whose start cell is nearest to each cell (the Voronoi sub-mazes); read-only,
    shared by every robot of a process that asks for the same split."""
    return _split(width, height, n_robots, None, None)


def owner_of_starts(width: int, height: int, starts, periods=None) -> np.ndarray:
    """:func:`sub_maze_owner` for given start cells (heterogeneous teams, swarm.team): each cell to the robot
    nearest to it, in ticks when ``periods`` (speed periods) are given: a robot with period k counts distances
    k times, so a slow robot gets a smaller sub-maze (a multiplicatively weighted Voronoi split). Integer
    arithmetic, ties to the lower robot id; the default starts without periods give sub_maze_owner's split."""
    return _split(width, height, len(starts), tuple((int(x), int(y)) for x, y in starts),
                  None if periods is None else tuple(int(k) for k in periods))


@functools.lru_cache(maxsize=16)
def _split(width: int, height: int, n: int, starts: tuple | None, periods: tuple | None) -> np.ndarray:
    """The split, computed once per process and team (a simulator's 256 robots all need the same one; each
    robot computing it took 0.1 s of a 256-robot episode's set-up, per robot). Cells in rows and robots in
    columns, so the first minimum along a row (ties to the lower robot id) reads contiguous memory."""
    if starts is None:
        starts = tuple(start_cells(width, height, n))
    ys, xs = np.divmod(np.arange(width * height), width)
    sx = np.array([x for x, _ in starts], dtype=np.int64)
    sy = np.array([y for _, y in starts], dtype=np.int64)
    k2 = np.ones(len(starts), dtype=np.int64) if periods is None else np.array(periods, dtype=np.int64) ** 2
    d2 = ((xs[:, None] - sx) ** 2 + (ys[:, None] - sy) ** 2) * k2
    owner = np.argmin(d2, axis=1)
    owner.setflags(write=False)
    return owner


#: The same record as a numpy dtype, to decode a tick's messages at once.
WIRE = np.dtype([("x", "<u2"), ("y", "<u2"), ("mark", "u1"), ("q", "<f2", (4,))])
#: With share_intent the record ends with the target cell (swarm.robot.intent): x, y (uint16); NO_CELL: none.
TARGET = struct.Struct("<HH")
NO_CELL = 0xFFFF
_BITS_I64 = np.array(BITS, dtype=np.int64)
_DX, _DY = np.array([0, 1, 0, -1]), np.array([-1, 0, 1, 0])  # the move of action a
#: Per walls byte, which of N, E, S, W it leaves open.
_OPEN = (np.arange(256)[:, None] & np.array(BITS)) == 0
#: The largest table of stencil cells (offsets x cells) _repel keeps; a wider cut-off stamps one by one.
STENCIL_TABLE_MAX = 1 << 20


def encode(x: int, y: int, q: np.ndarray, legal: np.ndarray, inside: np.ndarray | None = None) -> bytes:
    """The 13-byte message: position, explored mark, Q-values.

    With walls (``inside`` None): -inf where a wall or the border blocks the action, mark EXPLORED. Without
    (``inside`` = which moves stay on the grid): -inf only off the grid (which every robot knows), and an
    action a wall blocks is sent with the best open action's value, so the record says nothing about walls;
    mark EXPLORED_NO_WALLS.
    """
    ql, lg = q.tolist(), legal.tolist()
    if inside is None:
        vals = [_clip16(ql[a]) if lg[a] else float("-inf") for a in range(4)]
        return MESSAGE.pack(x, y, EXPLORED, *vals)
    best = max((ql[a] for a in range(4) if lg[a]), default=0.0)
    ins = inside.tolist()
    vals = [float("-inf") if not ins[a] else _clip16(ql[a] if lg[a] else best) for a in range(4)]
    return MESSAGE.pack(x, y, EXPLORED_NO_WALLS, *vals)


def _clip16(v: float) -> float:
    """``np.clip(v, -F16_MAX, F16_MAX)`` of a Python float (the same value, NaN and the sign of zero kept)."""
    return -F16_MAX if v < -F16_MAX else F16_MAX if v > F16_MAX else v


def encode_target(record: bytes, target: tuple[int, int] | None) -> bytes:
    """``record`` (:func:`encode`) followed by the target cell (share_intent): 17 bytes."""
    return record + (TARGET.pack(NO_CELL, NO_CELL) if target is None else TARGET.pack(*target))


def decode_target(payload: Any) -> tuple[int, int, int, list[float], tuple[int, int] | None]:
    """(x, y, mark, [qN, qE, qS, qW], target or None) of a 17-byte record with a target; ValueError/TypeError
    on anything else."""
    if not isinstance(payload, bytes):
        raise TypeError("commrl message must be bytes")
    if len(payload) != MESSAGE.size + TARGET.size:
        raise ValueError(f"commrl message with intent must be {MESSAGE.size + TARGET.size} bytes, got "
                         f"{len(payload)}")
    x, y, mark, q = decode(payload[:MESSAGE.size])
    tx, ty = TARGET.unpack(payload[MESSAGE.size:])
    return x, y, mark, q, (None if (tx, ty) == (NO_CELL, NO_CELL) else (tx, ty))


def decode(payload: Any) -> tuple[int, int, int, list[float]]:
    """(x, y, mark, [qN, qE, qS, qW]); ValueError/TypeError on anything else."""
    if not isinstance(payload, bytes):
        raise TypeError("commrl message must be bytes")
    if len(payload) != MESSAGE.size:
        raise ValueError(f"commrl message must be {MESSAGE.size} bytes, got {len(payload)}")
    x, y, mark, *q = MESSAGE.unpack(payload)
    return x, y, mark, q


class _Watched(dict):
    """A dict that notes when it is changed through its own methods (``stale``): the teammates' and intents'
    dicts, whose C mirrors (kernels_commrl_c) the receive kernel keeps as it updates the dicts; any other
    change (a message merged one by one, a test, a caller) makes the mirror stale, and it is rebuilt from the
    dict before it is read. ``dict.update`` etc. called on it as a plain dict do not note."""

    stale = True

    def __setitem__(self, key, value):
        self.stale = True
        dict.__setitem__(self, key, value)

    def __delitem__(self, key):
        self.stale = True
        dict.__delitem__(self, key)

    def __ior__(self, other):
        self.stale = True
        return dict.__ior__(self, other)

    def pop(self, *args):
        self.stale = True
        return dict.pop(self, *args)

    def popitem(self):
        self.stale = True
        return dict.popitem(self)

    def clear(self):
        self.stale = True
        dict.clear(self)

    def update(self, *args, **kwargs):
        self.stale = True
        dict.update(self, *args, **kwargs)

    def setdefault(self, key, default=None):
        self.stale = True
        return dict.setdefault(self, key, default)


def _mirror(d: dict, mr: np.ndarray, W: int, H: int) -> bool:
    """Rebuild ``mr`` (kernels_commrl_c's mirror layout) from ``d`` (robot -> (x, y, tick heard)): False when
    an entry does not fit one (a robot id off the team, a cell off the map: the repelling field is then
    computed from the dict)."""
    nrob = (mr.size - 1) // 3
    mr[2 * nrob:3 * nrob] = kernels_commrl_c.ABSENT
    mr[3 * nrob] = 0
    for j, (r, v) in enumerate(d.items()):
        if type(r) is not int or not 0 <= r < nrob or len(v) != 3:
            return False
        x, y, heard = v
        if not (type(x) is int and type(y) is int and type(heard) is int and 0 <= x < W and 0 <= y < H
                and -(1 << 62) < heard < 1 << 62):
            return False
        mr[j], mr[nrob + r], mr[2 * nrob + r] = r, y * W + x, heard
        mr[3 * nrob] = j + 1
    return True


class CommRL(Strategy):
    """Sub-maze Q-learning with Q_cop and 13-byte messages (the paper's proposed method)."""

    id = "commrl-v2"
    PARAMS = PARAMS
    POLICY_WEIGHTS = POLICY_WEIGHTS
    #: Whether a teammate's Q-values say which cell it enters next (item 6).
    _INTENT: ClassVar[bool] = True
    #: Whether, with nothing unexplored reachable, the cells teammates explored but whose walls it was not
    #: sent become the goals (item 4).
    _SEE_UNSEEN: ClassVar[bool] = True
    #: Whether a tick may run in the compiled tick kernels (kernels_commrl_c; tests compare both ways).
    _TICK_KERNELS: ClassVar[bool] = True

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.params.get("policy"):
            self.params.update(weights(self.params["policy"], self.id, POLICY_WEIGHTS, PARAMS))
        p = self.params
        self._alpha, self._gamma, self._sweeps = p["alpha"], p["gamma"], p["sweeps"]
        self._stencil = stencil(p["kappa"], p["rho"])
        self._stencil_cells: np.ndarray | None = None  # per cell, its stencil's cells (n: off the map)
        self._stencil_values: dict[tuple[int, int, float], np.ndarray] = {}  # the stencils' costs, by count
        self._stencil_w: dict[float, np.ndarray] = {}  # the stencil's costs times the intent weight
        W, H = self.map.width, self.map.height
        n = W * H
        # Q[s, a] is a view of an action-major array, so the sweeps' max over actions reads contiguous rows.
        self._Qa = np.zeros((4, n))
        self.Q = self._Qa.T
        self.mine = sub_maze_owner(W, H, self.n_robots) == self.robot_id
        self.phase = 1
        self._idx = np.arange(n)
        ys, xs = np.divmod(self._idx, W)
        inside = np.stack([ys > 0, xs < W - 1, ys < H - 1, xs > 0], axis=1)
        self._inside = inside
        self._nxt_all = np.where(inside, self._idx[:, None] + np.array([-W, 1, W, -1]), self._idx[:, None])
        self._blocked_until = np.zeros((4, n), dtype=np.int64).T  # action-major, as the pairs' list
        self._blocked_latest = 0  # the latest tick any pair stays blocked until
        self._legal_a = np.zeros((4, n), dtype=bool)  # action-major, so the legal pairs' list needs no copy
        self._legal = self._legal_a.T
        self._nxt_a = self._nxt_all.T.ravel()  # the cell pair a * n + c leads to
        self._known = np.zeros(n, dtype=bool)  # cells whose legal actions are in _legal
        self._walls_seen = np.zeros(n, dtype=np.uint8)  # the walls _legal was computed from
        self._li = np.zeros(0, dtype=np.int64)  # flat index (action * n + cell) of every legal pair
        self._nxt_l = np.zeros(0, dtype=np.int64)  # the cell each legal pair leads to
        self._src_l = np.zeros(0, dtype=np.int64)  # the cell each legal pair leaves
        self._last: tuple[int, int, int, float] | None = None  # (s, a, s' expected, reward)
        self._refused = 0
        # robot -> (cell it heads for, tick heard): the :attr:`_intents` dict, or None while its mirror
        # (kernels_commrl_c) holds them
        self._intents_dict: dict[int, tuple[int, int, int]] | None = None
        self._holding = False  # inside hold(): a tick its speed period does not let it move
        #: share_intent (swarm.robot.intent): teammates' announced targets, robot -> (tx, ty, 0, tick heard),
        #: and the target it announces itself.
        self.share_intent = bool(p.get("share_intent", False))
        self.targets: dict[int, tuple[int, int, int, int]] = {}
        self.heading: tuple[int, int] | None = None
        # The tick in three compiled calls (kernels_commrl_c) where the kernels are on and nothing it leaves
        # to Python is asked for: share_intent's claims, planner bfs, the policy weights' extra reward terms.
        self._fusable = (self._TICK_KERNELS and not self.share_intent
                         and p.get("planner", "learned") == "learned" and not p.get("own_bonus")
                         and not p.get("mate_land") and not p.get("gain")
                         and self.n_robots <= 256 and self._stencil[2].size * n <= STENCIL_TABLE_MAX)
        # The teammates' and intents' dicts, watched, and their mirrors (kernels_commrl_c).
        self.teammates = _Watched(self.teammates)
        self._mates_mr = np.empty(3 * self.n_robots + 1, dtype=np.int64)
        self._intents_mr = np.empty(3 * self.n_robots + 1, dtype=np.int64)
        _mirror({}, self._intents_mr, W, H)

    @property
    def _intents(self) -> dict[int, tuple[int, int, int]]:
        """Each teammate's next cell as its received Q-values say (item 6): robot -> (x, y, tick heard).

        While only the receive kernel changes them they live in their mirror alone (kernels_commrl_c: the
        dict cost a fifth of a tick's merge to keep); the first time anything asks for the dict it is made
        from the mirror and from then on is the truth (watched, and mirrored as the teammates' dict is)."""
        d = self._intents_dict
        if d is None:
            W = self.map.width
            mr = self._intents_mr
            nrob = (mr.size - 1) // 3
            d = _Watched()
            for r in mr[:int(mr[3 * nrob])].tolist():
                cell, heard = int(mr[nrob + r]), int(mr[2 * nrob + r])
                dict.__setitem__(d, r, (cell % W, cell // W, heard))
            d.stale = False
            self._intents_dict = d
        return d

    @_intents.setter
    def _intents(self, value: dict[int, tuple[int, int, int]]) -> None:
        self._intents_dict = value

    # -- model of the known map ----------------------------------------------------------------------------
    def _refresh_model(self) -> None:
        """Legal actions of newly sensed cells.

        True walls never change, so a row is fixed once sensed; it is recomputed only if the map's walls of a
        known cell change (a teammate's message contradicting what is known), so the table never holds a move
        through a known wall.
        """
        fast = kernels.commrl_refresh(self.map, self._known, self._walls_seen, self._inside, self._legal_a,
                                      self._Qa, self._nxt_a, self) if BIG == kernels.BIG else None
        if fast is not None:
            if fast is not False:
                self._li, self._src_l, self._nxt_l = fast
            return
        sensed = self.map.sensed.ravel()
        all_walls = self.map.walls.ravel()
        new = np.flatnonzero((sensed & ~self._known) | (self._known & (all_walls != self._walls_seen)))
        if new.size:
            walls = all_walls[new]
            self._walls_seen[new] = walls
            rows = _OPEN[walls] & self._inside[new]
            self._legal[new] = rows
            q = self.Q[new]
            # a blocked action is never the max; an open one that was blocked starts at 0
            self.Q[new] = np.where(rows, np.where(q <= -BIG, 0.0, q), -BIG)
            self._known[new] = True
            li = np.flatnonzero(self._legal_a)
            self._li = li
            self._src_l = li % self.Q.shape[0]
            self._nxt_l = self._nxt_a[li]

    # -- radio -----------------------------------------------------------------------------------------------
    def receive(self, src: int, msg: Any) -> None:
        if self.share_intent:
            x, y, mark, q, target = decode_target(msg)
            if target is not None and not self.map.inside(*target):
                raise ValueError("target outside the maze")
        else:
            x, y, mark, q = decode(msg)
        if mark not in (EXPLORED, EXPLORED_NO_WALLS):
            raise ValueError("bad explored mark")
        if not self.map.inside(x, y):
            raise ValueError("cell outside the maze")
        s = y * self.map.width + x
        walls = 0
        for a in range(4):
            if q[a] != q[a] or q[a] == float("inf"):
                raise ValueError("Q-value is NaN or +inf")
            if q[a] == float("-inf"):
                walls |= BITS[a]
                if mark == EXPLORED_NO_WALLS and self._inside[s, a]:
                    raise ValueError("-inf for a move on the grid in a message without walls")
            elif not self._inside[s, a]:
                raise ValueError("Q-value for a move off the grid")
        self.merge_cell(src, x, y, walls if mark == EXPLORED else None)
        if self.share_intent:
            if target is not None:
                self.targets[src] = (target[0], target[1], 0, self.t)
            else:
                self.targets.pop(src, None)
        if not self.params["share_q"]:
            return
        if self._INTENT:
            # The sender's greedy action (a unique maximum, else no intent): the cell it is about to enter.
            best = max(q)
            if best != float("-inf") and q.count(best) == 1:
                nx, ny = move_target(x, y, MOVES[q.index(best)])
                self._intents[src] = (nx, ny, self.t)
            else:
                self._intents.pop(src, None)
        for a in range(4):
            if walls & BITS[a] or (self._known[s] and not self._legal[s, a]):
                continue
            self.Q[s, a] = 0.5 * (self.Q[s, a] + q[a]) if self.mine[s] else q[a]

    def receive_packed(self, msgs: list[tuple[int, bytes]]) -> bool:
        """The tick's messages in one vectorised step, as :meth:`receive` one by one (see
        Strategy.receive_packed); a batch with two Q-vectors of one cell (their average depends on the order)
        goes one by one."""
        if type(self).receive is not CommRL.receive:
            return False
        if not msgs:
            return True
        payloads = [p for _, p in msgs]
        # msgpack bin 8 of the record's size: 0xc4, the size, the record (and the target with share_intent).
        size = MESSAGE.size + (TARGET.size if self.share_intent else 0)
        if set(map(len, payloads)) != {size + 2} or set(map(type, payloads)) != {bytes}:
            return False
        ctx = None if self.share_intent else kernels.commrl_context(
            self, self.map, self._inside, self._Qa, self._known, self._legal_a, self.mine, len(payloads))
        if ctx is not None:  # in C, one call: the checks, the map and the Q-vectors
            srcs = [src for src, _ in msgs]
            tick = self._tick() if self._fusable else None
            if tick is not None:
                try:
                    senders = bytes(srcs)
                except (TypeError, ValueError):  # (not robots of a team of at most 256)
                    tick = None
            raw = b"".join(payloads)
            if tick is None:
                got = kernels.commrl_receive(ctx, raw, len(payloads), size, self.params["share_q"])
                if got is None:
                    return False
                xs, ys, heads, nxs, nys = got
                self.teammates.update(zip(srcs, zip(xs, ys, repeat(self.t))))
                if self.params["share_q"] and self._INTENT:
                    self._set_intents(srcs, heads, nxs, nys)
                return True
            # and the mirrors of the dicts it updates below (the intents': while they have no dict, alone)
            clean = self._mirror_state()
            intents = self._intents_dict
            small = max(self.map.width, self.map.height) <= 256
            got = kernels.commrl_receive(ctx, raw, len(payloads), size, self.params["share_q"], tick, senders,
                                         self.t, intents is None and small)
            if got is None:
                return False
            if type(got) is tuple:  # x and y, one byte each (a map up to 256 wide), read from the records
                xs, ys = got
            else:
                xs, ys, heads, nxs, nys = got
            dict.update(self.teammates, zip(srcs, zip(xs, ys, repeat(self.t))))
            if intents is not None and self.params["share_q"] and self._INTENT:
                self._set_intents(srcs, heads, nxs, nys)
                if clean[1]:
                    intents.stale = False
            if not clean[0] and type(self.teammates) is _Watched:  # (dict.update leaves the mark as it was)
                self.teammates.stale = True
            return True
        raw = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), size + 2)
        fast = kernels.commrl_decode(raw, size, self.map.width, self.map.height, self._inside,
                                     self.params["share_q"])
        if fast is not None:
            return fast is not False and self._merge_decoded(msgs, raw, size, *fast)
        if not ((raw[:, 0] == 0xC4) & (raw[:, 1] == size)).all():
            return False
        rec = np.ascontiguousarray(raw[:, 2:2 + MESSAGE.size]).view(WIRE).reshape(-1)
        x, y, mark = rec["x"].astype(np.int64), rec["y"].astype(np.int64), rec["mark"]
        q = rec["q"].astype(np.float64)
        W, H = self.map.width, self.map.height
        if not (((mark == EXPLORED) | (mark == EXPLORED_NO_WALLS)) & (x < W) & (y < H)).all():
            return False
        if not (q < np.inf).all():
            return False  # NaN or +inf
        s = y * W + x
        inside = self._inside[s]
        wall = q == -np.inf
        explored = mark == EXPLORED
        # -inf only for walls or the border (EXPLORED), only for the border (EXPLORED_NO_WALLS)
        if ((wall & inside & ~explored[:, None]) | (~wall & ~inside)).any():
            return False
        walls = wall @ _BITS_I64
        share_q = self.params["share_q"]
        if share_q and np.bincount(s).max() > 1:
            return False
        srcs = [src for src, _ in msgs]
        if self.share_intent:
            has, tgt = self._announced(raw)
            if has is None:
                return False
        marks = np.stack([x, y, np.where(explored, walls, -1)], axis=1)
        if not self.merge_cells(srcs, marks):
            return False
        if self.share_intent:
            self._keep_targets(srcs, has, tgt)
        if not share_q:
            return True
        if self._INTENT:
            best = q.max(axis=1)
            ahead = (best != -np.inf) & ((q == best[:, None]).sum(axis=1) == 1)
            a = np.argmax(q == best[:, None], axis=1)
            self._set_intents(srcs, ahead.tolist(), (x + _DX[a]).tolist(), (y + _DY[a]).tolist())
        take = ~wall & ~(self._known[s][:, None] & ~self._legal[s])
        cur = self.Q[s]
        self.Q[s] = np.where(take, np.where(self.mine[s][:, None], 0.5 * (cur + q), q), cur)
        return True

    def _announced(self, raw: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        """The targets the records announce (share_intent: after the record's bytes, x and y as uint16,
        NO_CELL for none): which records carry one and the targets; ``None`` first if one lies off the map."""
        tgt = np.ascontiguousarray(raw[:, 2 + MESSAGE.size:]).view("<u2").astype(np.int64)
        has = (tgt[:, 0] != NO_CELL) | (tgt[:, 1] != NO_CELL)
        if (has & ((tgt[:, 0] >= self.map.width) | (tgt[:, 1] >= self.map.height))).any():
            return None, tgt
        return has, tgt

    def _keep_targets(self, srcs: list[int], has: np.ndarray, tgt: np.ndarray) -> None:
        """Each sender's announced target as its claim now, or none."""
        for src, h, (tx, ty) in zip(srcs, has.tolist(), tgt.tolist()):
            if h:
                self.targets[src] = (tx, ty, 0, self.t)
            else:
                self.targets.pop(src, None)

    def _merge_decoded(self, msgs: list[tuple[int, bytes]], raw: np.ndarray, size: int, marks: np.ndarray,
                       q: np.ndarray, wall: np.ndarray, s: np.ndarray, ahead: np.ndarray, nx: np.ndarray,
                       ny: np.ndarray) -> bool:
        """The rest of :meth:`receive_packed` once the compiled kernel checked and decoded the records: the
        same steps as the numpy path below its checks."""
        srcs = [src for src, _ in msgs]
        if self.share_intent:
            has, tgt = self._announced(raw)
            if has is None:
                return False
        if not self.merge_cells(srcs, marks.copy()):  # a copy: the kernel's buffers are reused
            return False
        if self.share_intent:
            self._keep_targets(srcs, has, tgt)
        if not self.params["share_q"]:
            return True
        if self._INTENT:
            self._set_intents(srcs, ahead.tolist(), nx.tolist(), ny.tolist())
        kernels.commrl_merge_q(self._Qa, s, q, wall, self._known, self._legal_a, self.mine)
        return True

    def _set_intents(self, srcs: list[int], heads: list[bool], nxs: list[int], nys: list[int]) -> None:
        """Each sender's next cell (``heads[i]``: its Q maximum is unique) or none, in the messages' order."""
        t, intents = self.t, self._intents
        if len(set(srcs)) == len(srcs):
            # One message per sender: dropping the ones without an intent first, then setting the others in
            # order, leaves the dict (and its order) as the loop below does.
            if not all(heads):
                for src, h in zip(srcs, heads):
                    if not h:
                        intents.pop(src, None)
                intents.update(compress(zip(srcs, zip(nxs, nys, repeat(t))), heads))
            else:
                intents.update(zip(srcs, zip(nxs, nys, repeat(t))))
        else:
            for src, h, x, y in zip(srcs, heads, nxs, nys):
                if h:
                    intents[src] = (x, y, t)
                else:
                    intents.pop(src, None)

    # -- one tick --------------------------------------------------------------------------------------------
    def _goal_distances(self, src: int) -> list[int]:
        """Distance field to the goals of the current phase (switching to phase 2 when phase 1 is done).

        Only unexplored cells next to a known-open edge can be reached first, so only they seed the search.
        """
        if not self.share_intent and self.mine.dtype == np.bool_ and self.mine.flags.c_contiguous:
            # In C: the frontier and the search in one call (the same distances); None: the kernels are off.
            nl = self._nxt_l
            dist = kernels.frontier_distances(self.map, nl, self.mine, self) if self.phase == 1 else None
            if dist is not None and dist[src] >= 0:
                return dist
            both = dist is not None or self.phase == 2
            full = kernels.frontier_distances(self.map, nl, None, self) if both else None
            if full is not None:
                self.phase = 2
                if full[src] < 0 and self._SEE_UNSEEN:
                    return self._unseen_distances(full)
                return full
        W, H = self.map.width, self.map.height
        frontier = np.zeros(W * H, dtype=bool)
        nl = self._nxt_l
        frontier[nl[~self.map.visited.ravel()[nl]]] = True
        claims = intent.claimed(self, self.targets) if self.share_intent else {}

        def to(goals: np.ndarray) -> np.ndarray:
            # share_intent: the goals no teammate claims, if one is reachable (swarm.robot.intent)
            free = intent.prefer_unclaimed_mask(goals, claims)
            if free is not goals:
                dist = map_distances(self.map, np.flatnonzero(free))
                if dist[src] >= 0:
                    return dist
            return map_distances(self.map, np.flatnonzero(goals))

        if self.phase == 1:
            dist = to(frontier & self.mine)
            if dist[src] >= 0:
                return dist
            self.phase = 2
        dist = to(frontier)
        if dist[src] < 0 and self._SEE_UNSEEN:
            return self._unseen_distances(dist)
        return dist

    def _unseen_distances(self, dist: np.ndarray) -> np.ndarray:
        """Nothing unexplored reachable on this map: the distances to the cells teammates explored whose walls
        this robot was not sent (only without share_walls), as the unexplored ground may lie beyond; ``dist``
        if there are none."""
        nl = self._nxt_l
        unseen = np.zeros(self.map.width * self.map.height, dtype=bool)
        unseen[nl[~self.map.sensed.ravel()[nl]]] = True
        if unseen.any():
            return map_distances(self.map, np.flatnonzero(unseen))
        return dist

    def _repel(self) -> np.ndarray:
        """Per-cell repelling cost from the teammates heard within REPEL_TICKS (a stencil per teammate).

        One bincount over each centre's row of a table of its stencil's cells (the cells off the map go to an
        extra bin that is dropped): every cell gets the same additions in the same order as
        :meth:`_repel_reference`, which stamps the clipped stencils one after the other."""
        recent = self.t - self.params["repel_ticks"]
        w = self.params.get("intent", 0.0)
        W, H = self.map.width, self.map.height
        # Flat cells of the centres, -1 for one off the map (none is: messages are checked, but the table
        # only knows cells on it).
        near = [y * W + x if 0 <= x < W and 0 <= y < H else -1
                for x, y, heard in self.teammates.values() if heard >= recent]
        ahead = [y * W + x if 0 <= x < W and 0 <= y < H else -1
                 for x, y, heard in self._intents.values() if heard >= recent] if w else []
        n = self.Q.shape[0]
        if not near and not ahead:
            return np.zeros(n)
        val = self._stencil[2]
        if val.size * n > STENCIL_TABLE_MAX or -1 in near or -1 in ahead:
            return self._repel_reference()
        self._stencil_table()
        wval = self._stencil_w.get(w)
        if wval is None:
            wval = self._stencil_w[w] = val if w == 1.0 else w * val
        fast = kernels.stamp(self._stencil_cells, near + ahead, len(near), val, wval)
        if fast is not None:
            return fast
        cells = self._stencil_cells[near + ahead].reshape(-1)
        key = (len(near), len(ahead), w)
        values = self._stencil_values.get(key)
        if values is None:
            if len(self._stencil_values) > 256:
                self._stencil_values.clear()
            values = self._stencil_values[key] = np.concatenate(
                [np.tile(val, len(near)), np.tile(val if w == 1.0 else w * val, len(ahead))])
        return np.bincount(cells, weights=values, minlength=n + 1)[:n]

    def _stencil_table(self) -> None:
        """Per cell, the cells of its stencil (n: off the map), made once (:func:`stencil_table`)."""
        if self._stencil_cells is None:
            self._stencil_cells = stencil_table(self.map.width, self.map.height, self.params["rho"])

    def _repel_reference(self) -> np.ndarray:
        """:meth:`_repel` by stamping the clipped stencils one teammate after the other."""
        recent = self.t - self.params["repel_ticks"]
        near = [(tx, ty) for tx, ty, heard in self.teammates.values() if heard >= recent]
        w = self.params.get("intent", 0.0)
        ahead = [(tx, ty) for tx, ty, heard in self._intents.values() if heard >= recent] if w else []
        n = self.Q.shape[0]
        if not near and not ahead:
            return np.zeros(n)
        # One bincount: the same additions, in the same order, as stamping near, then ahead, onto zeros.
        parts = [self._stamp(near, 1.0), self._stamp(ahead, w)]
        cells = np.concatenate([c for c, _ in parts])
        values = np.concatenate([v for _, v in parts])
        return np.bincount(cells, weights=values, minlength=n).astype(np.float64, copy=False)

    def _stamp(self, cells: list[tuple[int, int]], weight: float) -> tuple[np.ndarray, np.ndarray]:
        """The cells the stencils around ``cells`` cover, and their costs times ``weight``."""
        if not cells:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        W, H = self.map.width, self.map.height
        dx, dy, val = self._stencil
        T = np.asarray(cells)
        cx = T[:, 0:1] + dx
        cy = T[:, 1:2] + dy
        ok = (cx >= 0) & (cx < W) & (cy >= 0) & (cy < H)
        v = val if weight == 1.0 else weight * val
        return (cy * W + cx)[ok], np.broadcast_to(v, ok.shape)[ok]

    def _settle(self, t: int, s: int) -> tuple[int, int, float, int] | None:
        """Last tick's move, now at cell s: its pair, reward and next cell for Eq. 1 (a refused move is a
        transition s -> s with reward -COLLISION, and blocks the pair for BLOCK_TICKS); None if it stayed."""
        if self._last is None:
            return None
        p = self.params
        ps, pa, expected, r = self._last
        self._last = None
        if s != expected:
            self._refused += 1
            self._blocked_until[ps, pa] = t + p["block_ticks"]
            self._blocked_latest = max(self._blocked_latest, t + p["block_ticks"])
            return ps, pa, -p["collision"], ps
        self._refused = 0
        return ps, pa, r, s

    def _eq1(self, ps: int, pa: int, r: float, s2: int) -> None:
        """Eq. 1 on the real transition of last tick (the terminal value of an unexplored cell is 0)."""
        Q = self.Q
        nxt = float(Q[s2].max()) if self._known[s2] else 0.0
        Q[ps, pa] = q_update(Q[ps, pa], r, nxt, self._alpha, self._gamma)

    def _tick(self) -> tuple | None:
        """The compiled tick's context (swarm.robot.kernels.commrl_tick), or None with the kernels off."""
        return kernels.commrl_tick(self, (self.map, self.mine, self._Qa, self._blocked_until),
                                   self._tick_slots)

    def _tick_slots(self) -> dict[str, Any] | None:
        """The arrays and numbers of the compiled tick's context (kernels_commrl_c.CTX), or None if one is not
        as its kernels expect."""
        m, p = self.map, self.params
        W, H = m.width, m.height
        n = W * H
        self._stencil_table()
        w = p.get("intent", 0.0)
        val = self._stencil[2]
        wval = self._stencil_w.get(w)
        if wval is None:
            wval = self._stencil_w[w] = val if w == 1.0 else w * val
        blocked = self._blocked_until.T
        arrays = dict(walls=(m.walls, np.uint8, (H, W)), sensed=(m.sensed, np.bool_, (H, W)),
                      visited=(m.visited, np.bool_, (H, W)), known=(self._known, np.bool_, (n,)),
                      seen_walls=(self._walls_seen, np.uint8, (n,)), inside=(self._inside, np.bool_, (n, 4)),
                      legal=(self._legal_a, np.bool_, (4, n)), Qa=(self._Qa, np.float64, (4, n)),
                      nxt_a=(self._nxt_a, np.int64, (4 * n,)), mine=(self.mine, np.bool_, (n,)),
                      table=(self._stencil_cells, np.int64, (n, val.size)),
                      val=(val, np.float64, (val.size,)),
                      wval=(wval, np.float64, (val.size,)), blocked=(blocked, np.int64, (4, n)),
                      mates=(self._mates_mr, np.int64, None), intents=(self._intents_mr, np.int64, None))
        for a, dtype, shape in arrays.values():
            if a.dtype != dtype or (shape is not None and a.shape != shape) or not a.flags.c_contiguous:
                return None
        params = np.array([p["alpha_r"], p["beta_r"], p["revisit"], p["collision"], self._alpha, self._gamma,
                           1.0 - self._alpha])
        flags = ((kernels_commrl_c.UNSEEN if self._SEE_UNSEEN else 0) | (kernels_commrl_c.AHEAD if w else 0)
                 | (kernels_commrl_c.INTENTS if p["share_q"] and self._INTENT else 0))
        return dict({name: a for name, (a, _, _) in arrays.items()}, width=W, height=H, m=int(val.size),
                    nrob=self.n_robots, params=params, sweeps=int(self._sweeps),
                    repel_ticks=int(p["repel_ticks"]), flags=flags,
                    size=MESSAGE.size, share_q=int(bool(p["share_q"])),
                    pairs=(self._li, self._src_l, self._nxt_l))

    def _mirror_state(self) -> tuple[bool, bool]:
        """Whether the mirrors hold the teammates' and the intents' dicts (a stale one rebuilt first; the
        intents' mirror holds them while there is no dict)."""
        W, H = self.map.width, self.map.height
        ok = []
        for d, mr in ((self.teammates, self._mates_mr), (self._intents_dict, self._intents_mr)):
            if d is None:
                ok.append(True)
            elif type(d) is not _Watched:
                ok.append(False)
            elif d.stale and _mirror(d, mr, W, H):
                d.stale = False
                ok.append(True)
            else:
                ok.append(not d.stale)
        return ok[0], ok[1]

    def _mirrors_clean(self) -> bool:
        """Whether the mirrors hold the teammates' and the intents' dicts (the repelling field can be
        theirs)."""
        mates, intents = self.teammates, self._intents_dict
        if type(mates) is _Watched and not mates.stale and intents is None:  # (the usual tick)
            return True
        return self._mirror_state() == (True, True)

    def _decide_tick(self, t: int, x: int, y: int, tick: tuple) -> tuple[int, Outgoing]:
        """:meth:`decide` in two compiled calls (kernels_commrl_c; the third is the receive's): the model's
        refresh and Eq. 1 on last tick's move; the goal distances, the repelling field, the rewards, the
        sweeps and the greedy actions. The same steps in the same order; the policy's ties, the message and
        the bookkeeping of refusals stay here."""
        p = self.params
        W = self.map.width
        s = y * W + x
        last = self._settle(t, s)
        if self._li is not tick[9][0]:  # its lists come from its Python refresh (the kernels were off)
            kernels.commrl_tick_pairs(tick, self._li, self._src_l, self._nxt_l)
        got = kernels.commrl_tick_refresh(tick, *(last or (0, -1, 0.0, 0)))
        k = (got >> 1) - 1
        if k >= 0:
            li, src, nl = tick[4]
            self._li, self._src_l, self._nxt_l = li[:k], src[:k], nl[:k]
            tick[9][0] = self._li
        if got & 1:  # (numpy's max of the next cell's row)
            self._eq1(*last)
        given = not self._mirrors_clean()
        if given:  # a dict the mirrors cannot hold: its field from the dicts
            tick[6][:-1] = self._repel()
        got = kernels.commrl_tick_plan(tick, s, t, self.phase, given, self._blocked_latest > t)
        if got < 0:
            raise RuntimeError("commrl's tick kernel was given a cell off the map")
        self.phase = 2 if got & 4 else 1
        if got & 2:  # the compiled sweep declined these values (kernels.py says why): numpy's
            sweep_numpy(self._Qa, self._li, self._nxt_l, tick[5][:self._li.size], self._alpha, self._gamma,
                        self._sweeps)
        legal, Q = self._legal, self.Q
        hide = None if p["share_walls"] else self._inside[s]
        if self._holding:
            return STAY, [(BROADCAST, self._encode(x, y, Q[s], legal[s], hide))]
        if got & 129 == 129 and got & 120 and self._refused < p["escape_after"] and not p["epsilon"] > 0:
            # _policy's greedy move, from the kernel's greedy actions: ties broken by the own stream
            best = [a for a in range(4) if got >> 3 + a & 1]
            move = MOVES[best[0] if len(best) == 1 else best[int(self.rng.integers(len(best)))]]
        else:
            move = self._policy(t, x, y, legal[s], Q[s], bool(got & 1))
        if move != STAY:
            a = MOVES.index(move)
            nx, ny = move_target(x, y, move)
            self._last = (s, a, ny * W + nx, float(tick[7][a]))
        return move, [(BROADCAST, self._encode(x, y, Q[s], legal[s], hide))]

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        tick = self._tick() if self._fusable else None
        if tick is not None:
            return self._decide_tick(t, x, y, tick)
        p = self.params
        W = self.map.width
        s = y * W + x
        self._refresh_model()
        legal = self._legal
        Q = self.Q
        learned = p.get("planner", "learned") == "learned"
        # 1. Eq. 1 on the real transition of last tick.
        last = self._settle(t, s)
        if learned and last is not None:
            self._eq1(*last)

        # 2. Reward of every known transition on the current map, then the learning sweeps (Eq. 1 again).
        dist = np.asarray(self._goal_distances(s), dtype=np.float64)
        if not learned:
            return self._bfs_decide(t, x, y, s, dist)
        li, nl = self._li, self._nxt_l
        R = kernels.commrl_rewards(dist, nl, self._src_l, self.map.visited.ravel(), self._repel(),
                                   p["alpha_r"], p["beta_r"], p["revisit"])
        if R is None:
            inv = np.where(dist >= 0, 1.0 / np.maximum(dist + 1.0, 1.0), 0.0)
            inv_n = inv[nl]
            R = p["alpha_r"] * (inv_n - inv[self._src_l]) + p["beta_r"] * (1.0 - inv_n)
            R -= p["revisit"] * self.map.visited.ravel()[nl]
            R -= self._repel()[nl]
        if self._blocked_latest > t:  # else it would subtract collision * 0 = +0.0 from each R: no change
            R -= p["collision"] * (self._blocked_until.T.ravel()[li] > t)
        visited = self.map.visited.ravel()
        if p.get("own_bonus"):
            R += p["own_bonus"] * self.mine[nl]
        if p.get("mate_land"):
            R -= p["mate_land"] * (visited & ~self.map.own.ravel())[nl]
        if p.get("gain"):
            # Unexplored cells one known-open step beyond the cell entered (what entering it may reveal next).
            fresh = np.bincount(self._src_l[~visited[nl]], minlength=visited.size)
            R += p["gain"] * 0.25 * fresh[nl]
        # Cells not sensed yet have no legal pair, so their row stays 0: V = 0 there (terminal) for free.
        sweep(self._Qa, li, nl, R, self._alpha, self._gamma, self._sweeps)

        hide = None if p["share_walls"] else self._inside[s]
        if self._holding:  # a tick it may not move (hold): it learned above, broadcasts, commits nothing
            return STAY, [(BROADCAST, self._encode(x, y, Q[s], legal[s], hide))]

        # 3. Policy.
        move = self._policy(t, x, y, legal[s], Q[s], dist[s] >= 0)
        if move != STAY:
            a = MOVES.index(move)
            nx, ny = move_target(x, y, move)
            k = int(np.searchsorted(li, a * Q.shape[0] + s))
            self._last = (s, a, ny * W + nx, float(R[k]))
        self._head(move, x, y, dist)
        return move, [(BROADCAST, self._encode(x, y, Q[s], legal[s], hide))]

    def _head(self, move: int, x: int, y: int, dist: np.ndarray) -> None:
        """share_intent: the target it announces, the goal its distance field leads to from the cell it
        enters (down the field, first open side in the order N, E, S, W); None when it stays."""
        if not self.share_intent:
            return
        self.heading = None
        if move == STAY:
            return
        W = self.map.width
        nx, ny = move_target(x, y, move)
        c = ny * W + nx
        for _ in range(dist.size):
            if dist[c] <= 0:
                break
            step = [n for a, n in enumerate(self._nxt_all[c]) if self._legal[c, a] and dist[n] == dist[c] - 1]
            if not step:
                break
            c = int(step[0])
        if dist[c] == 0:
            self.heading = (c % W, c // W)

    def _encode(self, x: int, y: int, q: np.ndarray, legal: np.ndarray, inside: np.ndarray | None) -> bytes:
        """The broadcast: :func:`encode`'s record, with the target (:func:`encode_target`) under share_intent."""
        record = encode(x, y, q, legal, inside)
        return encode_target(record, self.heading) if self.share_intent else record

    def comm_intent(self, out: Outgoing) -> tuple[int, int] | None:
        """The announced target with share_intent (``comm=event``: a new target is news), else None."""
        return self.heading if self.share_intent else None

    def _bfs_decide(self, t: int, x: int, y: int, s: int, dist: np.ndarray) -> tuple[int, Outgoing]:
        """``planner=bfs``: decide's policy with the learned values replaced by plain BFS distances.

        The value of open action a is ``-dist(cell a enters)``, the BFS distance over the known map from that
        cell to the nearest goal of the current phase (the same goals and distance field the reward of Eq. 2
        uses; -1e9 if no goal is reachable from it). No Eq. 1, no sweeps, no reward: no repelling, revisit or
        collision cost either. The same policy otherwise (greedy, ties by the own stream, the escape after
        refusals, stepping out of a teammate's way), and the message carries these values in place of
        Q(s, .) (same format; their unique maximum is the cell entered next). A receiver still records that
        intent, but on bfs it only ever acted through the reward's repelling term, so it changes nothing.
        """
        p = self.params
        legal = self._legal
        nxt = self._nxt_all[s]
        d = dist[nxt]
        vals = np.where(legal[s], np.where(d >= 0, -d, -BIG), -BIG)
        hide = None if p["share_walls"] else self._inside[s]
        if self._holding:
            return STAY, [(BROADCAST, self._encode(x, y, vals, legal[s], hide))]
        move = self._policy(t, x, y, legal[s], vals, dist[s] >= 0)
        if move != STAY:
            nx, ny = move_target(x, y, move)
            self._last = (s, MOVES.index(move), ny * self.map.width + nx, 0.0)
        self._head(move, x, y, dist)
        return move, [(BROADCAST, self._encode(x, y, vals, legal[s], hide))]

    def _policy(self, t: int, x: int, y: int, legal: np.ndarray, values: np.ndarray,
                goal_reachable: bool) -> int:
        """The move from the current cell's action values (Q(s, .) or, with ``planner=bfs``, minus BFS
        distances): greedy with ties by the robot's own stream, epsilon-greedy, one random open move after
        ``escape_after`` refusals in a row; with no reachable goal, a step out of the way of a teammate heard
        next to it this tick, else STAY."""
        p = self.params
        lg = legal.tolist()
        actions = [a for a in range(4) if lg[a]]
        if goal_reachable and actions:
            if self._refused >= p["escape_after"]:
                self._refused = 0
                return random_open_move(self, x, y)
            if p["epsilon"] > 0 and self.rng.random() < p["epsilon"]:
                return MOVES[actions[int(self.rng.integers(len(actions)))]]
            vals = values.tolist()
            top = max(vals[a] for a in actions)
            best = [a for a in actions if vals[a] == top]
            a = best[0] if len(best) == 1 else best[int(self.rng.integers(len(best)))]
            return MOVES[a]
        if actions and any(heard == t and abs(tx - x) + abs(ty - y) == 1
                                for tx, ty, heard in self.teammates.values()):
            return random_open_move(self, x, y)  # nothing left to learn here: step out of a teammate's way
        return STAY

    # -- heterogeneous teams (swarm.team) -------------------------------------------------------------------
    def join_team(self, view) -> None:
        """The sub-mazes follow the actual start cells (always known: "initial positions ... are known"),
        weighted by the speed periods when every teammate's is known (``known = true``); without known
        speeds every robot splits by distance alone, so all robots compute the same split either way."""
        super().join_team(view)
        team = self.team
        periods = None
        if team is not None and all(r is not None for r in team):
            periods = [r.speed for r in team]
        W, H = self.map.width, self.map.height
        self.mine = owner_of_starts(W, H, self.starts, periods) == self.robot_id

    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: Eq. 1 on last tick's transition and the learning
        sweeps run as in decide, the message is sent, no action is chosen (nothing to settle next tick)."""
        self._holding = True
        try:
            return self.decide(t, x, y)
        finally:
            self._holding = False
