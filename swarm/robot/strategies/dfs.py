"""``dfs-v2``: the reference code's multi-robot depth-first search.

Each robot runs DFS on its own stack, skipping cells marked explored by itself or by any teammate it heard
(every tick it broadcasts its current cell: the "explored" mark, with the cell's walls if ``share_walls``).
Neighbour order is left, up, right, down (west, north, east, south), as in herolab-uga/MazeCommRL. When no
unexplored neighbour is left it backtracks along its stack; with an empty stack it stays.

Arbitration can refuse a move (another robot holds or wins the cell). The DFS then undoes that step and tries
again; a forward move refused twice in a row is skipped for now (the cell is revisited on the way back), and a
backtrack refused three times in a row sidesteps to a random open neighbour (its own seeded stream) so two
robots backtracking into each other cannot deadlock.

Parameters (``PARAMS``): ``share_walls`` (default true: the message is ``[x, y, walls]``, 4 bytes of msgpack;
false: ``[x, y]``, 3 bytes, as ``dfs-v1``), ``skip_after`` 2 (refused forward moves in a row before that
neighbour is skipped), ``escape_after`` 3 (refused backtracks in a row before a random side step). DFS plans
nothing beyond its own cell's open moves, so the walls it receives never change its moves: ``dfs-v2`` and
``dfs-v1`` (``share_walls`` false by default) make identical trajectories and differ only in bytes sent. The
walls are sent so that every strategy of the paper's comparison sends the same information (see
docs/strategies.md, "Fair messages").

``share_intent`` (default false; swarm.robot.intent): the message becomes ``[x, y, walls, target x, target y,
cost]``, 7 bytes, the target being the unexplored neighbour its forward move enters (cost 1 move), none while
it backtracks; a receiver's forward move takes the first open unexplored neighbour, in its order, that no
teammate of lower id claims, else the first as before.
"""

from __future__ import annotations

from swarm.grid import BROADCAST, EAST, NORTH, SOUTH, STAY, WEST
from swarm.robot.intent import IntentMixin, share_intent_param
from swarm.robot.knowledge import ORDER_WNES
from swarm.robot.strategy import COMM, SHARE_WALLS, Outgoing, Param, Strategy


class DFS(IntentMixin, Strategy):
    id = "dfs-v2"
    PARAMS = {
        "share_walls": SHARE_WALLS,
        "skip_after": Param(int, 2, "refused forward moves in a row before that neighbour is skipped for now",
                            lo=1, hi=1000),
        "escape_after": Param(int, 3, "refused backtracks in a row before a random open side step",
                              lo=1, hi=1000),
        **COMM,
        "share_intent": share_intent_param(False),
    }

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.stack: list[tuple[int, int]] = []
        self._pending: tuple[tuple[int, int], tuple[int, int], str] | None = None  # (from, to, kind)
        self._refused = 0
        self._avoid: set[tuple[int, int]] = set()
        #: The target it announces with share_intent: (cell, path cost in ticks), or (None, -1).
        self.heading: tuple[tuple[int, int] | None, int] = (None, -1)

    def _settle(self, here: tuple[int, int]) -> None:
        """Reconcile the stack with whether last tick's move happened."""
        if self._pending is None:
            return
        src, dst, kind = self._pending
        self._pending = None
        if here == dst:
            self._refused = 0
            self._avoid.clear()
            return
        if here != src:  # cannot happen under the world's rules; start afresh rather than corrupt the stack
            self.stack.clear()
            self._refused = 0
            return
        self._refused += 1
        if kind == "forward":
            self.stack.pop()
            if self._refused >= self.params["skip_after"]:
                self._avoid.add(dst)
        elif kind == "back":
            self.stack.append(dst)
        elif kind == "side":
            self.stack.pop()

    def decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        self.heading = (None, -1)
        move, out = self._decide(t, x, y)
        if self.share_intent:
            out = [(BROADCAST, self.announce(x, y, *self.heading))]
        return move, out

    def _decide(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        here = (x, y)
        self._settle(here)
        out: Outgoing = [(BROADCAST, self.cell_message(x, y))]
        forward = [(move, nx, ny) for move, nx, ny in self.map.open_moves(x, y, ORDER_WNES)
                   if not self.map.visited[ny, nx] and (nx, ny) not in self._avoid]
        if forward:
            # share_intent: the first neighbour no teammate claims (the first in the order without it).
            move, nx, ny = self.first_unclaimed(forward)
            self.stack.append(here)
            self._pending = (here, (nx, ny), "forward")
            self.heading = ((nx, ny), self.me.speed)
            return move, out
        if self.stack:
            if self._refused >= self.params["escape_after"]:
                options = self.map.open_moves(x, y, ORDER_WNES)
                move, nx, ny = options[int(self.rng.integers(len(options)))]
                self.stack.append(here)
                self._pending = (here, (nx, ny), "side")
                self._refused = 0
                return move, out
            px, py = self.stack.pop()
            self._pending = (here, (px, py), "back")
            return _move_towards(here, (px, py)), out
        self._avoid.clear()
        return STAY, out


    # -- heterogeneous teams (swarm.team) -------------------------------------------------------------------
    def hold(self, t: int, x: int, y: int) -> tuple[int, Outgoing]:
        """A tick its speed period does not let it move: settle last tick's move, say where it is, stay.
        Nothing is pushed or popped, so the stack and the refusal counts see only the ticks it may move on."""
        self._settle((x, y))
        return STAY, [(BROADCAST, self.announce(x, y, *self.heading))]


def _move_towards(a: tuple[int, int], b: tuple[int, int]) -> int:
    dx, dy = b[0] - a[0], b[1] - a[1]
    return {(0, -1): NORTH, (1, 0): EAST, (0, 1): SOUTH, (-1, 0): WEST}[(dx, dy)]


class DFSv1(DFS):
    """``dfs-v1``: the same search with the position-only message of the first version (``[x, y]``)."""

    id = "dfs-v1"
    PARAMS = {**DFS.PARAMS, "share_walls": Param(bool, False, SHARE_WALLS.help)}
