"""One lockstep tick and one run summary, defined once for every engine (DESIGN section 3).

A tick, in the contract's order:

1. **decide and encode**: every live robot, having sensed tick t's cell and merged tick t's deliveries,
   chooses its move and its radio batch (msgpack bytes);
2. **radio**: the batches of tick t go to the radio, which decides every delivery (due at t + 1 and later) and
   counts the tick's messages;
3. **arbitration**: the world applies the intents (walls, no shared cells, no swaps) and advances to t + 1;
4. **sense and merge**: every live robot senses its new cell and merges the messages delivered at t + 1 (only
   while the episode goes on: a robot gets no observation after the last tick);
5. **metrics row**: the tick's row (world.metrics) and the robots' cells (it depends on the world alone, so
   engines take it before the robots sense: world writes it while they compute the next tick).

:class:`Lockstep` is the world's side of it (steps 3 and 5, what each robot senses, when the episode ends);
:func:`play_tick` is the whole tick for an engine that has its robots and its radio in process (swarm.sim,
swarm.env). world's process plays the same :class:`Lockstep` with Zenoh in between: it publishes what each
robot senses (its cell, and :meth:`Lockstep.sightings`) to the robots, the robots' replies over Zenoh are
"decide", netem's ``flush`` is "radio", and on the flush it calls :meth:`Lockstep.arbitrate`, publishes the
next tick (so the robots work while it writes) and then takes the tick's :meth:`Lockstep.row`.
:func:`run_summary` is summary.json's deterministic part, which every engine writes the same way.

An episode plays at least one tick: tick 0 hands every process its part of the configuration, so the stopping
rule (99% coverage, the horizon) is checked after each tick's arbitration, never before the first.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from swarm.config import RunConfig
from swarm.protocol import Observation, _observation
from world.core import TickResult, World
from world.maze import Maze
from world.metrics import metrics_row

Batches = dict[int, list[tuple[int, bytes]]]
Inbox = dict[int, list[tuple[int, bytes]]]


class Minds(Protocol):
    """The robots of an in-process engine."""

    def sense(self, observations: Mapping[int, Observation], inbox: Inbox, final: bool) -> None:
        """Step 4 (and tick 0's first sensing): each live robot senses its cell and merges its deliveries.
        ``final``: the episode just ended (an engine that reports final observations, the env, senses; the
        simulator does not, as no robot process gets an observation after the last tick)."""

    def decide(self, t: int, cells: Mapping[int, tuple[int, int]]) -> tuple[dict[int, int], Batches]:
        """Step 1: every live robot's (intent, encoded radio batch) for tick ``t``."""


class Air(Protocol):
    """The radio (netem.core.Radio has these two methods)."""

    def submit(self, t: int, cells: Mapping[int, tuple[int, int]], batches: Batches) -> dict[str, int]: ...

    def deliveries(self, t: int, receivers: set[int]) -> Inbox: ...


class Lockstep:
    """The world's side of one episode on the lockstep clock: true positions, what each robot senses, the
    arbitration, the metrics rows and when the episode ends.

    ``keep``: keep the metrics rows and trajectories in memory (``rows``, ``trajectories``); world's process
    writes each row as it goes instead.
    """

    def __init__(self, cfg: RunConfig, maze: Maze, keep: bool = True) -> None:
        self.cfg = cfg
        self.world = World(maze, list(cfg.starts), periods=cfg.periods)
        self.depths = cfg.depths  # corridor sensing depth per robot (0: its cell), None: all sense their cell
        self.height, self.width = maze.walls.shape
        self.keep = keep
        w = self.world
        self.first_row = metrics_row(w, None, {})
        self.rows: list[dict] = [self.first_row] if keep else []
        self.trajectories: list[tuple[int, int, int, int]] = (
            [(0, k, x, y) for k, (x, y) in w.live_cells().items()] if keep else [])

    @property
    def t(self) -> int:
        return self.world.t

    def end(self) -> str | None:
        """Why the episode is over after the tick just played (``"coverage"``, ``"max-ticks"``), or None."""
        w = self.world
        if w.complete and self.cfg.stop_on_coverage:
            return "coverage"
        if w.t >= self.cfg.max_ticks:
            return "max-ticks"
        return None

    def sightings(self, k: int) -> tuple:
        """The cells beyond its own that robot k sees this tick (corridor sensing; empty for cell sensing)."""
        depths = self.depths
        return self.world.sense(k, depths[k])[1:] if depths is not None and depths[k] else ()

    def observations(self) -> dict[int, Observation]:
        """Every live robot's observation of the current tick (what world publishes on ``obs/K``)."""
        w, H, W, n, t = self.world, self.height, self.width, self.cfg.robots, self.world.t
        depths = self.depths
        # Equal to Observation(...) field for field (swarm.protocol._observation skips the frozen dataclass's
        # per-field __init__): a large team's 256 observations a tick cost milliseconds the slow way.
        return {k: _observation(t=t, robot=k, x=x, y=y, walls=walls, width=W, height=H, n_robots=n,
                                setup=None, episode=0,
                                sightings=self.sightings(k) if depths is not None else ())
                for k, x, y, walls in w.live_views()}

    def arbitrate(self, intents: Mapping[int, int]) -> TickResult:
        """Step 3: apply the tick's intents (a live robot without one stays) and advance to t + 1."""
        return self.world.step(dict(intents))

    def row(self, res: TickResult, comm: Mapping[str, int], missed: int = 0) -> dict:
        """Step 5: the metrics row of the tick just arbitrated (``res``), with the radio's counts of it
        (``comm``) and the robots that missed its deadline (real-time clock); kept with ``keep``."""
        w = self.world
        row = metrics_row(w, res, comm, missed)
        if self.keep:
            self.rows.append(row)
            self.trajectories.extend((w.t, k, x, y) for k, (x, y) in w.live_cells().items())
        return row


def begin(lock: Lockstep, minds: Minds) -> None:
    """Tick 0's sensing: every robot senses its start cell (nothing delivered yet)."""
    minds.sense(lock.observations(), {}, False)


def play_tick(lock: Lockstep, minds: Minds, air: Air) -> str | None:
    """One tick of an in-process engine, in the contract's order (the module docstring); returns why the
    episode ended with it (:meth:`Lockstep.end`), or None."""
    t = lock.world.t
    cells = lock.world.live_cells()
    intents, batches = minds.decide(t, cells)
    comm = air.submit(t, cells, batches)
    inbox = air.deliveries(t + 1, set(cells))
    lock.row(lock.arbitrate(intents), comm)
    end = lock.end()
    minds.sense(lock.observations(), inbox, end is not None)
    return end


def play(lock: Lockstep, minds: Minds, air: Air) -> str:
    """A whole episode of an in-process engine: tick 0's sensing, then ticks until it ends; why it ended."""
    begin(lock, minds)
    while (end := play_tick(lock, minds, air)) is None:
        pass
    return end


def run_summary(cfg: RunConfig, world: World, run_id: str, wall: float, end: str) -> dict:
    """summary.json's part every engine writes alike: the section-6 metrics (World.summary), what ran
    (strategy, maze, team size, radio, seed, horizon, clock), why it ended, and the wall time it took.
    Each engine adds what only it has (world: latencies, missed deadlines, netem's statistics)."""
    s = world.summary()
    s.update({"run_id": run_id, "strategy": cfg.strategy, "strategy_id": cfg.strategy_id, "maze": cfg.maze,
              "maze_id": cfg.maze_id, "robots": cfg.robots, "loss": cfg.loss, "range": cfg.range,
              "seed": cfg.seed, "max_ticks": cfg.max_ticks, "profile": cfg.profile})
    if cfg.team_id is not None:  # only with a team: a default run's summary keeps the keys it always had
        s["team_id"] = cfg.team_id
    s["end"] = end
    s["wall_s"] = round(wall, 3)
    s["ticks_per_s"] = round(world.t / wall, 1) if wall > 0 else None
    s["clock"], s["tick_ms"] = cfg.clock, cfg.tick_ms
    s["deterministic"] = cfg.deterministic
    return s
