"""The world's pure logic: move arbitration, coverage bookkeeping and the metrics of DESIGN section 6.

No I/O here: the Zenoh process (``world.process``) and the in-process simulator (``swarm.sim``) both drive
:class:`World`, which is why a distributed run and a simulated run agree bit for bit.

Arbitration (one tick, all intents at once; the tie rule is fixed and documented in README):

1. A move through a wall (or off the grid) becomes "stay" (counted as ``blocked_wall``).
2. Repeat until nothing changes: if several robots end up targeting one cell, a robot already standing
   there (staying) keeps it, otherwise the **lowest robot id** wins; every loser stays. Two robots that
   would swap cells both stay. Losers are counted as ``blocked_robot``.
3. Robots whose targets survive move simultaneously (following a robot that moves away is allowed).

Speed (heterogeneous teams, swarm.team): a robot with period k may move only on ticks t with ``t % k == 0``.
On any other tick its intent to move becomes "stay" before step 1 (counted as ``blocked_speed``): it holds its
cell like any robot that stays. A move refused on one of its own ticks (a wall, another robot) is not retried
on the next tick: the turn is spent. Without periods (the default) every robot moves every tick, as before.

Failed robots leave the grid: their cell no longer blocks anyone; the cells they visited stay covered.

Sensing: ``World.observation`` is the micromouse rule, the four walls of the robot's own cell;
:func:`corridor_view` (and ``World.sense``) adds what a robot sees along its four straight lines of sight.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from swarm.grid import DIRS, EAST, NORTH, SOUTH, STAY, WEST
from world.maze import Maze, reachable

# Summary checkpoints of the paper (coverage/overlap after 100 and 400 iterations).
CHECKPOINTS = (100, 400)


@dataclass
class TickResult:
    """What happened in one arbitration."""

    moved: int
    blocked_wall: int
    blocked_robot: int
    #: Live robots that wanted to move on a tick their speed period does not allow (0 without periods).
    blocked_speed: int = 0


def arbitrate(walls: np.ndarray, positions: np.ndarray, alive: np.ndarray, intents: dict[int, int],
              periods: Sequence[int] | None = None, t: int = 0) -> tuple[np.ndarray, TickResult]:
    """Resolve one tick of simultaneous moves.

    Args:
        walls: uint8 (H, W) wall bitmask.
        positions: int (N, 2) current cells as (x, y).
        alive: bool (N); dead robots neither move nor block.
        intents: robot id -> move (STAY, NORTH, EAST, SOUTH, WEST); missing ids stay.
        periods: Each robot's speed period k >= 1 (robot k may move only when ``t % k == 0``), or None: every
            robot may move every tick (the default rule, and its code path).
        t: The tick the intents were made at (only read with ``periods``).

    Returns:
        The new positions (a new array) and counts of what happened.
    """
    H, W = walls.shape
    n = len(positions)
    pos = [tuple(p) for p in np.asarray(positions, dtype=np.int64).tolist()]  # Python ints, not numpy scalars
    target = list(pos)
    live = np.flatnonzero(alive).tolist()
    blocked_wall = blocked_robot = blocked_speed = 0
    for k in live:
        move = intents.get(k, STAY)
        if move == STAY:
            continue
        if periods is not None and t % periods[k]:
            blocked_speed += 1
            continue
        dx, dy, bit = DIRS[move]
        x, y = pos[k]
        nx, ny = x + dx, y + dy
        if walls[y, x] & bit or not (0 <= nx < W and 0 <= ny < H):
            blocked_wall += 1
            continue
        target[k] = (nx, ny)
    occupant = {pos[k]: k for k in live}
    if len(occupant) < len(live):  # live robots sharing a cell (never in a run): the passes as written
        blocked_robot += _resolve_by_passes(pos, target, live, occupant)
    else:
        blocked_robot += _resolve(pos, target, live, occupant)
    new = np.array(target, dtype=np.int64).reshape(n, 2)
    moved = sum(1 for k in live if target[k] != pos[k])
    return new, TickResult(moved=moved, blocked_wall=blocked_wall, blocked_robot=blocked_robot,
                           blocked_speed=blocked_speed)


def _losers(pos: list, target: list, live: list[int], occupant: dict) -> set[int]:
    """One pass of rule 2 over the current targets: every robot that loses a claim or a swap."""
    claims: dict[tuple[int, int], list[int]] = {}
    for k in live:
        claims.setdefault(target[k], []).append(k)
    losers: set[int] = set()
    for cell, ks in claims.items():
        if len(ks) > 1:
            stayers = [k for k in ks if target[k] == pos[k]]
            winner = stayers[0] if stayers else min(ks)
            losers.update(k for k in ks if k != winner)
    for k in live:
        if target[k] != pos[k]:
            j = occupant.get(target[k])
            if j is not None and j != k and target[j] == pos[k]:
                losers.update((k, j))
    return losers


def _resolve_by_passes(pos: list, target: list, live: list[int], occupant: dict) -> int:
    """Rule 2 as stated: passes until nothing changes, every pass's losers made stayers at once (at most N
    passes, each turning at least one mover into a stayer). Changes ``target``; returns blocked_robot."""
    blocked = 0
    changed = True
    while changed:
        changed = False
        for k in _losers(pos, target, live, occupant):
            if target[k] != pos[k]:
                target[k] = pos[k]
                blocked += 1
                changed = True
    return blocked


def _resolve(pos: list, target: list, live: list[int], occupant: dict) -> int:
    """:func:`_resolve_by_passes`' result for live robots in distinct cells, in O(N): after the first pass
    every cell has at most one mover claiming it, and no swap is left (movers' targets never change, so a
    later pass cannot make a new swap). A pass can then only find the cells that the previous pass's losers
    now stay in: the one mover still heading into such a cell loses to the stayer there, and stays in its
    own cell, which the next pass looks at. So the passes after the first follow chains of movers, each
    robot at most once. (A crowd of 256 robots made dozens of whole passes a tick.)"""
    blocked = 0
    frontier = []
    for k in _losers(pos, target, live, occupant):
        if target[k] != pos[k]:
            target[k] = pos[k]
            blocked += 1
            frontier.append(k)
    if not frontier:
        return blocked
    heading = {target[k]: k for k in live if target[k] != pos[k]}  # cell -> the one mover claiming it
    while frontier:  # one pass per round; a mover joins at most one round, as it then stays
        nxt = []
        for r in frontier:
            m = heading.pop(pos[r], None)
            if m is not None:
                target[m] = pos[m]
                blocked += 1
                nxt.append(m)
        frontier = nxt
    return blocked


#: One cell a robot sees: (x, y, its four wall bits).
Sighting = tuple[int, int, int]
# Lines of sight in the order a corridor view lists them.
_SIGHT_LINES = tuple(DIRS[m] for m in (NORTH, EAST, SOUTH, WEST))


def corridor_view(walls: np.ndarray | list[list[int]], x: int, y: int, depth: int) -> tuple[Sighting, ...]:
    """What a robot in (x, y) with corridor sensing of depth ``depth`` sees.

    The robot sees its own cell, then, along each straight line in the order N, E, S, W, the cells it can look
    into: the next cell while no wall is in between and the grid goes on, at most ``depth`` cells beyond its
    own. A seen cell is seen whole, all four walls (the robot looks down the corridor at its side walls and at
    the wall that ends it). Robots do not block the view: the sensor sees walls, and the true positions of the
    others are not the robot's to know.

    ``depth = 0`` is the ``cell`` rule: ``((x, y, walls[y, x]),)``.

    Args:
        walls: uint8 (H, W) wall bitmask, or the same as nested lists (``walls.tolist()``, faster to index;
            pass that when sensing every tick).
        x: Column of the robot's cell.
        y: Row of the robot's cell.
        depth: Cells seen beyond its own along each line, >= 0.

    Returns:
        Sightings (x, y, walls), the own cell first, then each line nearest first: at most 1 + 4 * depth,
        every cell at most once (two lines of one cell never meet).
    """
    rows = walls.tolist() if isinstance(walls, np.ndarray) else walls
    H, W = len(rows), len(rows[0])
    out = [(x, y, int(rows[y][x]))]
    for dx, dy, bit in _SIGHT_LINES:
        cx, cy = x, y
        for _ in range(depth):
            nx, ny = cx + dx, cy + dy
            if rows[cy][cx] & bit or not (0 <= nx < W and 0 <= ny < H):
                break
            cx, cy = nx, ny
            out.append((cx, cy, int(rows[cy][cx])))
    return tuple(out)


@dataclass
class World:
    """The true state of one episode and its metrics.

    ``positions[k]`` is robot k's cell (x, y); ``visited[k, y, x]`` whether robot k has stood in (x, y).
    Tick t is the state after t arbitrations; tick 0 holds the start cells (which count as visited).
    ``periods``: each robot's speed period (see :func:`arbitrate`), None = every robot moves every tick.
    """

    maze: Maze
    starts: list[tuple[int, int]]
    periods: tuple[int, ...] | None = None
    positions: np.ndarray = field(init=False)
    alive: np.ndarray = field(init=False)
    visited: np.ndarray = field(init=False)
    t: int = 0

    def __post_init__(self) -> None:
        n = len(self.starts)
        H, W = self.maze.walls.shape
        self.positions = np.array(self.starts, dtype=np.int64).reshape(n, 2)
        if self.periods is not None:
            self.periods = tuple(int(k) for k in self.periods)
            if len(self.periods) != n or min(self.periods) < 1:
                raise ValueError(f"periods must be {n} integers >= 1, got {self.periods}")
        # The maze never changes, nor does what a cell's view holds: each (cell, depth) is computed once.
        self._rows = self.maze.walls.tolist()
        self._views: dict[tuple[int, int, int], tuple[Sighting, ...]] = {}
        self.alive = np.ones(n, dtype=bool)
        self.visited = np.zeros((n, H, W), dtype=bool)
        self.reach = reachable(self.maze, self.starts)
        self.reach_count = int(self.reach.sum())
        self._visitors = np.zeros((H, W), dtype=np.int64)  # distinct robots that stood in each cell
        self.covered = 0
        self.overlapped = 0
        self.failed: dict[int, int] = {}  # robot -> tick at which it left the run
        self.thresholds: dict[str, int | None] = {"ticks_to_33": None, "ticks_to_66": None, "ticks_to_99": None}
        self._checkpoints: dict[int, tuple[float, float]] = {}
        self._mark_visits()

    @property
    def n_robots(self) -> int:
        return len(self.starts)

    def _mark_visits(self) -> None:
        # The whole team at once: a cell's first visitor covers it, its second overlaps it (robots sharing a
        # cell, which only coinciding starts could make, count one after another as a loop over them would).
        live = np.flatnonzero(self.alive)
        xs, ys = self.positions[live].T
        first = ~self.visited[live, ys, xs]
        if first.any():
            ks, xs, ys = live[first], xs[first], ys[first]
            self.visited[ks, ys, xs] = True
            W = self.maze.walls.shape[1]
            cells, arrivals = np.unique(ys * W + xs, return_counts=True)
            cy, cx = np.divmod(cells, W)
            before = self._visitors[cy, cx]
            self._visitors[cy, cx] = before + arrivals
            self.covered += int(np.count_nonzero(before == 0))
            self.overlapped += int(np.count_nonzero((before <= 1) & (before + arrivals >= 2)))
        self._record_levels()

    def _record_levels(self) -> None:
        # Integer comparisons: "coverage >= 1/3" must not depend on float rounding.
        r, c, t, th = self.reach_count, self.covered, self.t, self.thresholds
        for name, num, den in (("ticks_to_33", 1, 3), ("ticks_to_66", 2, 3), ("ticks_to_99", 99, 100)):
            if th[name] is None and c * den >= num * r:
                th[name] = t
        if t in CHECKPOINTS:
            self._checkpoints[t] = (self.coverage, self.overlap)

    @property
    def coverage(self) -> float:
        return self.covered / self.reach_count

    @property
    def overlap(self) -> float:
        return self.overlapped / self.reach_count

    @property
    def complete(self) -> bool:
        """Coverage >= 0.99 (the episode's stopping rule)."""
        return self.covered * 100 >= 99 * self.reach_count

    def observation(self, k: int) -> tuple[int, int, int]:
        """(x, y, walls of the cell) for robot k: micromouse sensing, only the cell it stands in."""
        x, y = (int(v) for v in self.positions[k])
        return x, y, int(self.maze.walls[y, x])

    def sense(self, k: int, depth: int = 0) -> tuple[Sighting, ...]:
        """Robot k's corridor view (:func:`corridor_view`); ``depth = 0`` is :meth:`observation`'s cell."""
        x, y = self.positions[k].tolist()
        key = (x, y, depth)
        view = self._views.get(key)
        if view is None:
            view = self._views[key] = corridor_view(self._rows, x, y, depth)
        return view

    def live_views(self) -> list[tuple[int, int, int, int]]:
        """(k, x, y, walls of the cell) of every live robot k, ascending: :meth:`observation` for the team,
        read out with one array index instead of one per robot."""
        live = np.flatnonzero(self.alive)
        xs, ys = self.positions[live].T
        return list(zip(live.tolist(), xs.tolist(), ys.tolist(), self.maze.walls[ys, xs].tolist()))

    def live_cells(self) -> dict[int, tuple[int, int]]:
        positions = self.positions.tolist()
        return {k: (positions[k][0], positions[k][1]) for k in np.flatnonzero(self.alive).tolist()}

    def fail(self, k: int) -> None:
        """Robot k leaves the run at the current tick (its visits stay counted)."""
        if self.alive[k]:
            self.alive[k] = False
            self.failed[k] = self.t

    def step(self, intents: dict[int, int]) -> TickResult:
        """Arbitrate one tick of intents and advance to tick t + 1."""
        self.positions, res = arbitrate(self.maze.walls, self.positions, self.alive, intents,
                                        self.periods, self.t)
        self.t += 1
        self._mark_visits()
        return res

    def summary(self) -> dict:
        """The section-6 metrics of the episode so far.

        A checkpoint past the episode's end carries the final state (the episode stopped at 99% coverage).
        """
        out: dict = {"ticks": self.t, "reachable": self.reach_count, "covered": self.covered,
                     "coverage": self.coverage, "overlap": self.overlap, **self.thresholds}
        for c in CHECKPOINTS:
            cov, ov = self._checkpoints.get(c, (self.coverage, self.overlap))
            out[f"coverage_at_{c}"] = cov
            out[f"overlap_at_{c}"] = ov
        out["failed"] = {str(k): v for k, v in sorted(self.failed.items())}
        return out
