"""Strategies whose move a policy picks from features of the robot's own knowledge (driven by ``swarm.env``).

:class:`PolicyStrategy` splits a strategy in two: the robot's side (what it remembers, the features it
computes, the messages it sends) and the policy (features -> move). ``swarm.env`` runs the robot's side of
every robot and hands the features to a learner as the agent's observation; a trained policy is deployed as a
subclass whose :meth:`PolicyStrategy.choose` applies it, and runs unchanged in ``swarm.sim`` and on the real
runtime, where each robot process computes the same features from the same bytes.

**Observation** (``observation()``, a dict as PettingZoo's action-masking convention has it):

* ``"observation"``: float32 array (5, len(FEATURES)), one row per move STAY, NORTH, EAST, SOUTH, WEST
  (swarm.grid), columns :data:`FEATURES`, all from this robot's own :class:`~swarm.robot.knowledge.KnownMap`
  and what it heard:

  - ``stay``: 1 on the STAY row;
  - ``unexplored``: the move leads to a cell that neither this robot nor any teammate it heard explored;
  - ``trail``: the move leads back to the cell this robot first entered its current cell from (its own
    depth-first trail: following ``trail`` when nothing is ``unexplored`` is DFS's backtrack);
  - ``own``: the move leads to a cell this robot itself explored;
  - ``teammate``: a teammate was heard standing in that cell this tick or the last;
  - ``back``: the move undoes the robot's last move;
  - ``refused``: the robot asked for this move last tick and did not move (the world gave the cell to
    another robot);
  - ``dice``: a uniform number in [0, 1) per move, drawn each tick from the robot's own seeded stream
    (swarm.seeding): a deterministic policy that weighs it breaks ties and jams at random, and reproducibly
    (the same seed gives the same draws in swarm.env, swarm.sim and the runtime).

  Rows of moves blocked by a wall are all zero (dice included).
* ``"action_mask"``: int8 (5,), 1 for STAY and for every move no wall blocks. A robot has always sensed the
  four walls of its own cell before it moves, so the mask is exact: a masked move is a move into a wall.

**Action**: a move, 0..4. A move into a wall becomes STAY (the world would refuse it anyway).

**Messages** (one broadcast per tick, the base class's protocol): ``[x, y, walls of the current cell]``, 4
bytes of msgpack while x, y < 128; receivers mark the cell explored and learn its walls.

The default :meth:`PolicyStrategy.choose` is a linear policy, the move with the highest ``features @ weights``
among the allowed ones (ties to the lowest move number), with the hand-set :attr:`PolicyStrategy.WEIGHTS`:
unexplored first, then back along its trail, keeping off teammates and moves just refused, a little dice.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from swarm.grid import BROADCAST, DIRS, STAY
from swarm.robot.strategy import Outgoing, Strategy

#: Columns of the observation, in order.
FEATURES: tuple[str, ...] = ("stay", "unexplored", "trail", "own", "teammate", "back", "refused", "dice")
#: Rows of the observation: STAY, NORTH, EAST, SOUTH, WEST.
N_MOVES = 5
_BLOCKED = [0.0] * len(FEATURES)


def linear_choice(obs: dict[str, np.ndarray], weights: np.ndarray) -> int:
    """The allowed move with the highest score ``obs["observation"] @ weights``; ties to the lowest move."""
    scores = obs["observation"].astype(np.float64) @ np.asarray(weights, dtype=np.float64)
    scores[obs["action_mask"] == 0] = -np.inf
    return int(np.argmax(scores))


class PolicyStrategy(Strategy):
    """A strategy as features of the robot's own knowledge plus a policy over them (module docstring)."""

    id = "policy-v1"
    #: Hand-set weights of the default linear policy, one per :data:`FEATURES` column.
    WEIGHTS: ClassVar[tuple[float, ...]] = (0.0, 4.0, 2.0, 0.0, -1.0, 0.0, -2.0, 0.5)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.weights = np.asarray(self.WEIGHTS, dtype=np.float64)
        self.trail: dict[int, int] = {}  # flat cell -> the flat cell this robot first entered it from
        self.cell: int | None = None  # flat cell at the last observation
        self.came_from: int | None = None  # flat cell before the last successful move
        self.intent = STAY
        self.refused = False
        self.dice = np.zeros(N_MOVES)
        self._steered: int | None = None

    def observe(self, t: int, x: int, y: int, walls: int) -> None:
        c = y * self.map.width + x
        if self.cell is not None:
            moved = c != self.cell
            self.refused = self.intent != STAY and not moved
            if moved:
                self.came_from = self.cell
                if not self.map.own[y, x]:
                    self.trail[c] = self.cell
            else:
                self.came_from = None
        self.cell = c
        super().observe(t, x, y, walls)
        self.dice = self.rng.random(N_MOVES)

    def receive(self, src: int, msg: Any) -> None:
        """The base class's ``[x, y, walls]`` merge (same checks, same errors, same state), inlined: swarm.env
        runs it for every robot and teammate every tick. Anything else goes to the base class."""
        if type(msg) is list and len(msg) == 3:
            x, y, walls = msg
            if type(x) is int and type(y) is int and type(walls) is int:
                m = self.map
                if not (0 <= x < m.width and 0 <= y < m.height and 0 <= walls <= 15):
                    raise ValueError("bad cell or walls")
                if m.sensed[y, x]:
                    if int(m.walls[y, x]) != walls:
                        raise ValueError("walls contradict what this robot knows of the cell")
                else:
                    m.sense(x, y, walls)
                m.visited[y, x] = True
                self.teammates[src] = (x, y, self.t)
                return
        super().receive(src, msg)

    def observation(self) -> dict[str, np.ndarray]:
        """The features of this tick (call after :meth:`observe` and the tick's :meth:`receive` calls)."""
        # Plain Python over the few cells around the robot, one array at the end: this runs for every robot
        # every tick of swarm.env, where numpy's per-element overhead would dominate.
        m = self.map
        w, h = m.width, m.height
        c = self.cell if self.cell is not None else 0
        x, y = c % w, c // w
        walls = int(m.walls[y, x])
        trail, came = self.trail.get(c), self.came_from
        recent = self.t - 1
        heard = {ty * w + tx for tx, ty, th in self.teammates.values() if th >= recent}
        refused = self.intent if self.refused else -1
        dice = self.dice.tolist()
        rows = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dice[STAY]]]
        mask = [1, 0, 0, 0, 0]
        for move, (dx, dy, bit) in DIRS.items():
            nx, ny = x + dx, y + dy
            if walls & bit or not (0 <= nx < w and 0 <= ny < h):
                rows.append(_BLOCKED)
                continue
            mask[move] = 1
            nc = ny * w + nx
            rows.append([0.0, float(not m.visited[ny, nx]), float(nc == trail), float(m.own[ny, nx]),
                         float(nc in heard), float(nc == came), float(move == refused), dice[move]])
        return {"observation": np.array(rows, dtype=np.float32), "action_mask": np.array(mask, dtype=np.int8)}

    def steer(self, move: int) -> None:
        """The next :meth:`decide` takes ``move`` instead of asking :meth:`choose` (swarm.env's actions)."""
        self._steered = int(move)

    def choose(self, obs: dict[str, np.ndarray]) -> int:
        """The policy: a move from this tick's observation. Default: linear in :attr:`weights`."""
        return linear_choice(obs, self.weights)

    def messages(self, t: int, x: int, y: int) -> Outgoing:
        """This tick's radio messages: ``[x, y, walls]`` to everyone."""
        return [(BROADCAST, [x, y, int(self.map.walls[y, x])])]

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        if self._steered is not None:
            move, self._steered = self._steered, None
        else:
            move = self.choose(self.observation())
        if move != STAY and not self.map.can_move(x, y, move):
            move = STAY
        self.intent = move
        return move, self.messages(t, x, y)
