"""``wallfollower-v1``: keep a hand on the wall while there is something new, else walk to the nearest gap.

An example of a mazeswarm strategy in its own package (see README.md); it uses only the public strategy API:
:class:`swarm.robot.strategy.Strategy`, :class:`~swarm.robot.strategy.Param` and the grid searches of
:mod:`swarm.robot.search`.

Each tick, on the robot's own map (:class:`swarm.robot.knowledge.KnownMap`, fed by its own sensing and its
teammates' messages):

1. **Hand on the wall.** Of the open moves into cells nobody it heard of has explored, take the first in the
   order of the chosen hand relative to the way it faces: left, ahead, right, back for ``hand=left`` (the
   mirror for ``right``). A pure wall follower loops forever around an island of walls; the "nobody
   explored" condition is what makes it leave.
2. **Nearest gap.** With no such move, the first move of a shortest known path to the nearest unexplored
   cell (:func:`swarm.robot.search.bfs_flat`: breadth-first over known-open edges; teammates' walls count,
   since every message carries them).
3. **Nothing left**: stay.

A move the world refused (a teammate held or won the cell) is retried once; refused twice in a row, the
robot makes one random open move from its own seeded stream, so two robots facing each other in a corridor
cannot deadlock.

**Message** (one broadcast per tick): ``[x, y, walls of the current cell]``, which the base class's
``receive`` merges; 4 bytes of msgpack while x, y < 128 (a fixarray header and three positive fixints).
"""

from __future__ import annotations

from swarm.grid import BROADCAST, EAST, NORTH, SOUTH, STAY, WEST, move_target
from swarm.robot.search import bfs_flat, flat_map, random_open_move
from swarm.robot.strategy import Outgoing, Param, Strategy

#: Clockwise order of the four headings; a left turn is one step back in it, a right turn one step forward.
_CLOCKWISE = (NORTH, EAST, SOUTH, WEST)
#: Turns tried in order, as steps clockwise from the heading: left, ahead, right, back (hand=left).
_LEFT_HAND = (-1, 0, 1, 2)
_RIGHT_HAND = (1, 0, -1, 2)
#: Refusals in a row after which one random open move breaks the jam.
ESCAPE_AFTER = 2


class WallFollower(Strategy):
    """Left- or right-hand wall following into unexplored cells; shortest known path to the nearest one."""

    id = "wallfollower-v1"
    PARAMS = {**Strategy.PARAMS,
              "hand": Param(str, "left", "which hand stays on the wall: left or right",
                            choices=("left", "right"))}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.turns = _LEFT_HAND if self.params["hand"] == "left" else _RIGHT_HAND
        self.heading = NORTH
        self.intent: tuple[int, int, int] | None = None  # (move, x, y) asked last tick
        self.refused = 0

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        out: Outgoing = [(BROADCAST, [x, y, int(self.map.walls[y, x])])]
        if self.intent is not None:
            move, px, py = self.intent
            if (px, py) == (x, y) and move != STAY:
                self.refused += 1
            else:
                self.refused = 0
                if move != STAY:
                    self.heading = move
        move = self._choose(x, y)
        if self.refused >= ESCAPE_AFTER:
            move, self.refused = random_open_move(self, x, y), 0
        self.intent = (move, x, y)
        return move, out

    def _choose(self, x: int, y: int) -> int:
        m = self.map
        h = _CLOCKWISE.index(self.heading)
        for turn in self.turns:
            move = _CLOCKWISE[(h + turn) % 4]
            if m.can_move(x, y, move):
                nx, ny = move_target(x, y, move)
                if not m.visited[ny, nx]:
                    return move
        walls, sensed = flat_map(m)
        dist, first = bfs_flat(walls, sensed, m.width, m.height, y * m.width + x)
        visited = m.visited.ravel().tolist()
        best = None
        for c, d in enumerate(dist):
            if d > 0 and not visited[c] and (best is None or d < dist[best]):
                best = c
        return first[best] if best is not None else STAY
